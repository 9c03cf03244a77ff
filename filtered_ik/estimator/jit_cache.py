"""Where the compiled kernels live on disk, and what happens when a cached kernel is bad.

numba's default on-disk cache sits next to the sources (``__pycache__``) and is shared by
every environment that imports them. Its index is keyed by the source file's timestamp and
numba's version only, so a kernel compiled where scipy was importable (numba's ``np.linalg``
calls LAPACK through scipy) is loaded where it is not, and aborts the process from inside
LAPACK. Here every environment gets its own cache directory, keyed by ``sys.prefix``, the
Python, numba, llvmlite, numpy and scipy versions and the machine; numba adds the source
directory and file below it. A cache that fails to load anyway (corrupted, truncated) is
deleted and the kernels compiled again, and if that fails too the caller falls back to
the numpy path with a one-line notice (:class:`CompiledPathWarning`).

The base directory is ``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME`` or
``~/.cache``, then ``filtered-ik/numba/<key>``; where that is not writable, a per-user
directory under the system temporary directory; where neither is, nothing is cached.

numba *unpickles* its index files, so a cache folder anyone else can write is code execution
as this user. Every folder the package creates is therefore made mode 0700 and checked on
every use (lstat: a real folder, owned by you, not writable by others; everything inside owned
by you; the folders above owned by you or root, writable by others only if sticky like
``/tmp``). A folder that exists but fails the check is never used: one
:class:`~filtered_ik.errors.KernelCacheWarning`, and the kernels are compiled in memory.
With no home folder at all (``HOME`` unset, no passwd entry) the temporary folder is used.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import shutil
import stat
import sys
import tempfile
import warnings
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

from ..errors import KernelCacheWarning


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "absent"


KERNEL_SOURCES = (
    "controllers/compiled.py",
    "estimator/compiled.py",
    "limits/compiled.py",
    "servo/compiled_box.py",
)
"""The package's modules that define compiled kernels (paths below the package). numba keys
each cached kernel by its own file's timestamp only, so a kernel calling one of another file
would be loaded stale after that file changed (an edit, or an upgrade that keeps a file's
time); their contents are part of :func:`environment_key`."""


def sources_digest(package: Path | None = None) -> str:
    """sha256 of :data:`KERNEL_SOURCES`' contents under ``package`` (default: this package)."""
    package = Path(__file__).resolve().parent.parent if package is None else package
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        try:
            digest.update((package / name).read_bytes())
        except OSError:  # an unreadable source: a key of its own, never a stale kernel
            digest.update(f"{name}: unreadable".encode())
    return digest.hexdigest()


def environment_key() -> str:
    """16 hex digits identifying this environment for compiled code: interpreter prefix and
    version, numba / llvmlite / numpy / scipy versions (scipy ``absent`` when missing), the
    machine and the contents of the kernels' sources (:data:`KERNEL_SOURCES`). Any change
    gives a fresh cache directory."""
    parts = [
        sys.prefix,
        sys.version,
        platform.machine(),
        *(f"{d}={_version(d)}" for d in ("numba", "llvmlite", "numpy", "scipy")),
        sources_digest(),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


_DIR_FLAGS = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0)


class _UnsafeError(Exception):
    """A cache folder exists but is not private to this user: it must not be used."""


def _euid() -> int:
    return os.geteuid() if hasattr(os, "geteuid") else -1


def _check_private(st: os.stat_result, where: str) -> None:
    """``st`` (from lstat) must be a real folder owned by this user that no one else can write."""
    if stat.S_ISLNK(st.st_mode):
        raise _UnsafeError(f"'{where}' is a symbolic link")
    if not stat.S_ISDIR(st.st_mode):
        raise _UnsafeError(f"'{where}' is not a folder")
    if hasattr(os, "geteuid") and st.st_uid != _euid():
        raise _UnsafeError(f"'{where}' is owned by uid {st.st_uid}, not by you (uid {_euid()})")
    if st.st_mode & 0o022:
        raise _UnsafeError(f"'{where}' is writable by other users (mode {stat.S_IMODE(st.st_mode):o})")


def _check_ancestors(root: Path) -> None:
    """Every folder from ``/`` down to the resolved ``root`` must be owned by this user or by
    root, and writable by others only if sticky (``/tmp``): else someone else could rename our
    private folder away and put theirs in its place."""
    if not hasattr(os, "geteuid"):
        return
    for folder in (*reversed(root.parents), root):
        st = os.lstat(folder)
        if st.st_uid not in (0, _euid()):
            raise _UnsafeError(f"'{folder}' (above the cache) is owned by uid {st.st_uid}")
        if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
            raise _UnsafeError(f"'{folder}' (above the cache) is writable by other users and not sticky")


def _walk_private(root: Path, parts: tuple[str, ...], create: bool) -> Path:
    """``root/parts...`` with every component in ``parts`` a private folder (mode 0700, owned
    by this user, not a symbolic link), created where missing if ``create``. ``root`` is a
    folder the user chose (it may be a symbolic link: its resolved path is checked instead).
    Raises :class:`_UnsafeError` for a component that exists but is not private, :class:`OSError`
    where it cannot be created or opened."""
    real = Path(os.path.realpath(root))
    if create and not real.exists():  # a missing user-chosen root: made private too
        missing = [p for p in (real, *real.parents) if not p.exists()]
        for folder in reversed(missing):
            os.mkdir(folder, 0o700)
    _check_ancestors(real)
    fd = os.open(real, _DIR_FLAGS)
    try:
        where = real
        for part in parts:
            where = where / part
            if create:
                with contextlib.suppress(FileExistsError):
                    os.mkdir(part, 0o700, dir_fd=fd)
            _check_private(os.stat(part, dir_fd=fd, follow_symlinks=False), str(where))
            child = os.open(part, _DIR_FLAGS, dir_fd=fd)  # O_NOFOLLOW: a link swapped in now fails
            os.close(fd)
            fd = child
            st = os.fstat(fd)
            _check_private(st, str(where))
            if stat.S_IMODE(st.st_mode) & 0o077:
                os.fchmod(fd, 0o700)  # ours and not writable by others: tighten to 0700
        for dirpath, dirnames, filenames in os.walk(where):  # nothing inside planted by another user
            for name in (*dirnames, *filenames):
                st = os.lstat(os.path.join(dirpath, name))
                if stat.S_ISLNK(st.st_mode) or (hasattr(os, "geteuid") and st.st_uid != _euid()):
                    raise _UnsafeError(f"'{os.path.join(dirpath, name)}' in the cache is not yours or is a link")
        if create:
            tempfile.TemporaryFile(dir=where).close()
        return where
    finally:
        os.close(fd)


def _home() -> Path | None:
    """The user's home folder, or ``None`` where there is none (``HOME`` unset and a uid with
    no passwd entry, as under ``docker --user`` or OpenShift)."""
    try:
        return Path.home()
    except (RuntimeError, KeyError, OSError):
        return None


def _candidates(key: str) -> list[tuple[Path, tuple[str, ...]]]:
    """(user-chosen root, components the package creates) of each place to try, in order."""
    uid = _euid() if hasattr(os, "geteuid") else os.getpid()
    tmp = (Path(tempfile.gettempdir()), (f"filtered-ik-{uid}", "numba", key))
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return [(Path(env), ("filtered-ik", key)), tmp]
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):
        return [(Path(xdg), ("filtered-ik", "numba", key)), tmp]
    home = _home()
    if home is None:
        return [tmp]
    return [
        (home, (".cache", "filtered-ik", "numba", key))
        if not (home / ".cache").exists()
        else (home / ".cache", ("filtered-ik", "numba", key)),
        tmp,
    ]


def _warn(reason: str) -> None:
    warnings.warn(
        f"kernel cache not used: {reason}. Kernels are compiled in memory for this process "
        "(slower start); remove that folder or point NUMBA_CACHE_DIR at a private one",
        KernelCacheWarning,
        stacklevel=3,
    )


def _locate() -> tuple[Path, tuple[str, ...]] | None:
    """The first candidate that is (or can be made) a private folder. A candidate that exists
    but is not private stops the search (one warning, no cache): it is never trusted."""
    for root, parts in _candidates(environment_key()):
        try:
            _walk_private(root, parts, create=True)
        except _UnsafeError as exc:
            _warn(str(exc))
            return None
        except OSError:
            continue  # not writable here (read-only, a file in the way of the root): try the next
        return root, parts
    return None


def cache_dir() -> Path | None:
    """This environment's kernel cache directory (created private, mode 0700, owned by you),
    or ``None`` where none can be made private (see the module doc)."""
    found = _locate()
    return None if found is None else Path(os.path.realpath(found[0])).joinpath(*found[1])


def _verified() -> Path | None:
    """:data:`_PLACE`'s folder if it is still private (checked on every use), else ``None``."""
    if _PLACE is None:
        return None
    try:
        return _walk_private(*_PLACE, create=False)
    except (_UnsafeError, OSError) as exc:
        if _PLACE not in _REFUSED:
            _REFUSED.append(_PLACE)
            _warn(str(exc))
        return None


_PLACE = _locate() if os.environ.get("FILTERED_IK_JIT", "1") != "0" else None
_REFUSED: list[tuple[Path, tuple[str, ...]]] = []
_DIR = None if _PLACE is None else Path(os.path.realpath(_PLACE[0])).joinpath(*_PLACE[1])


def njit_cached(fn: Callable[..., Any], *, nogil: bool = True) -> Any:
    """``numba.njit(nogil=nogil)`` with the on-disk cache in this environment's directory
    (:func:`cache_dir`); not cached where there is none. numba fixes the cache location when
    the decorator runs, so ``numba.config.CACHE_DIR`` is set only around it. ``nogil=False``
    keeps the GIL through the call (a real-time thread's kernel: releasing it lets another
    thread take it mid-tick, and the tick then waits for that thread)."""
    import numba

    config: Any = numba.config
    where = _verified()
    if where is None:
        disp = numba.njit(nogil=nogil)(fn)
    else:
        saved = config.CACHE_DIR
        config.CACHE_DIR = str(where)
        try:
            disp = numba.njit(cache=True, nogil=nogil)(fn)
        finally:
            config.CACHE_DIR = saved
    return disp


def clear_disk_cache() -> None:
    """Delete this environment's kernel cache (after a bad load): the next call compiles the
    kernels again and writes fresh entries. Only :func:`cache_dir`'s own keyed directory is
    touched."""
    where = _verified()
    if where is not None:
        shutil.rmtree(where, ignore_errors=True)
        with contextlib.suppress(_UnsafeError, OSError):
            assert _PLACE is not None
            _walk_private(*_PLACE, create=True)


#: Rough first-compile time of all kernels on a laptop core [s] (for the notice only).
COMPILE_ESTIMATE_S = 120
_NOTICE_ARMED = False


def compile_notice(stream: Any = None) -> bool:
    """Arm a one-line notice on ``stream`` (default stderr), printed once per process at the
    moment numba starts compiling a kernel — only on a cache miss, so a warm cache prints
    nothing and a cold one says so before the minutes of compiling, not after. Returns whether
    this call armed it (False: already armed, or the compiled path is off)."""
    global _NOTICE_ARMED
    if _NOTICE_ARMED or os.environ.get("FILTERED_IK_JIT", "1") == "0":
        return False
    from numba.core import event

    where = f"cached in {_DIR}" if _DIR is not None else "no writable cache folder: every run compiles"
    line = f"filtered-ik: compiling kernels once for this environment (~{COMPILE_ESTIMATE_S // 60} min; {where})…"

    class _FirstCompile(event.Listener):
        shown = False

        def on_start(self, _event: Any) -> None:
            if not self.shown:
                self.shown = True
                print(line, file=stream if stream is not None else sys.stderr, flush=True)

        def on_end(self, _event: Any) -> None:
            pass

    event.register("numba:compile", _FirstCompile())
    _NOTICE_ARMED = True
    return True
