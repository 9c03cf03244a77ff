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
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import sys
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any


class CompiledPathWarning(RuntimeWarning):
    """The compiled kernels could not be loaded or compiled; the numpy path is used."""


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "absent"


def environment_key() -> str:
    """16 hex digits identifying this environment for compiled code: interpreter prefix and
    version, numba / llvmlite / numpy / scipy versions (scipy ``absent`` when missing), and
    the machine. Any change gives a fresh cache directory."""
    parts = [
        sys.prefix,
        sys.version,
        platform.machine(),
        *(f"{d}={_version(d)}" for d in ("numba", "llvmlite", "numpy", "scipy")),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def cache_dir() -> Path | None:
    """This environment's kernel cache directory (created), or ``None`` where none is writable."""
    key = environment_key()
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        base = Path(env) / "filtered-ik"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "filtered-ik" / "numba"
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    for candidate in (base / key, Path(tempfile.gettempdir()) / f"filtered-ik-{uid}" / "numba" / key):
        if _writable(candidate):
            return candidate
    return None


_DIR = cache_dir() if os.environ.get("FILTERED_IK_JIT", "1") != "0" else None


def njit_cached(fn: Callable[..., Any]) -> Any:
    """``numba.njit(nogil=True)`` with the on-disk cache in this environment's directory
    (:func:`cache_dir`); not cached where there is none. numba fixes the cache location when
    the decorator runs, so ``numba.config.CACHE_DIR`` is set only around it."""
    import numba

    config: Any = numba.config
    if _DIR is None:
        disp = numba.njit(nogil=True)(fn)
    else:
        saved = config.CACHE_DIR
        config.CACHE_DIR = str(_DIR)
        try:
            disp = numba.njit(cache=True, nogil=True)(fn)
        finally:
            config.CACHE_DIR = saved
    return disp


def clear_disk_cache() -> None:
    """Delete this environment's kernel cache (after a bad load): the next call compiles the
    kernels again and writes fresh entries. Only :func:`cache_dir`'s own keyed directory is
    touched."""
    if _DIR is not None:
        shutil.rmtree(_DIR, ignore_errors=True)
        _writable(_DIR)


#: Rough first-compile time of all kernels on a laptop core [s] (for the notice only).
COMPILE_ESTIMATE_S = 120
_NOTICE_SHOWN = False


def cold_kernel_dirs(sources: tuple[str, ...] = ("estimator", "controllers", "limits")) -> list[str]:
    """The package folders whose kernels have no cache entry (numba ``.nbi`` index) in this
    environment's cache: their first call compiles (numba keys its cache subfolder by the
    source folder: ``<name>_<sha1 of its path>``). All of them when nothing is cached."""
    package = Path(__file__).resolve().parent.parent
    if _DIR is None:
        return list(sources)
    cold = []
    for name in sources:
        folder = package / name
        sub = _DIR / f"{name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"
        if not any(sub.glob("*.nbi")):
            cold.append(name)
    return cold


def compile_notice(stream: Any = None) -> bool:
    """Print one line (once per process) when kernels are about to be compiled because the
    cache has no entry for them: the first run otherwise sits silent for minutes. Returns
    whether the notice was printed."""
    global _NOTICE_SHOWN
    if _NOTICE_SHOWN or os.environ.get("FILTERED_IK_JIT", "1") == "0":
        return False
    cold = cold_kernel_dirs()
    if not cold:
        return False
    _NOTICE_SHOWN = True
    where = f"cached in {_DIR}" if _DIR is not None else "no writable cache folder: every run compiles"
    print(
        f"filtered-ik: compiling kernels once for this environment (~{COMPILE_ESTIMATE_S // 60} min; {where})…",
        file=stream if stream is not None else sys.stderr,
        flush=True,
    )
    return True
