"""File output that never turns something else into a regular file, and never loses data.

* A **regular file** (or a path that does not exist yet) is written atomically: a temporary
  file beside it, then a rename over it. An existing file keeps its permission bits (a 600
  file stays 600); a new file gets the usual ``0666 & ~umask``.
* A **symbolic link** is followed: its (final) target is written as above and the link stays
  a link. A dangling link is refused (:class:`~filtered_ik.errors.OutputError`): writing it
  would create a file somewhere the user did not name; so is a link owned by another user
  (not root), the classic ``/tmp`` trap.
* A **character device** (``/dev/null``, a terminal) and a stream alias (``/dev/stdout``,
  ``/dev/stderr``, ``/dev/fd/N``, even when it is a pipe) are *written through*: opened and
  appended to in place (never truncated, never replaced), so ``--csv /dev/null`` discards
  the output and ``--csv /dev/stdout > f`` keeps what was printed before.
* A **named FIFO**, a socket or a block device is refused: a FIFO write blocks until a
  reader appears, and a block device is a disk.

Names the *tool* picks inside an output folder (``benchmark --out``'s ``table.csv``,
``paper --out``'s figures, ``plots/``) are different: whoever can write into that folder could
plant ``table.csv -> ~/.bashrc``. Given ``inside=<the folder the user named>``, every
component below it is opened through a directory file descriptor with ``O_NOFOLLOW``: a
symbolic link (or anything but a regular file / folder) planted there is refused with one
:class:`~filtered_ik.errors.OutputError`, never followed; the temporary file is created with
``O_CREAT | O_EXCL | O_NOFOLLOW`` in that folder, written through its own descriptor
(``/proc/self/fd/N`` on Linux, so a swapped name cannot redirect it) and renamed over the
name (a rename replaces a link planted meanwhile, never its target).

:func:`check_distinct` refuses an output that is one of the inputs or another output (same
resolved path or same inode), before anything runs.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

from .errors import OutputError

#: Longest file name component most file systems accept [bytes] (Linux NAME_MAX).
NAME_MAX = 255
_TMP_SUFFIX = ".tmp"
_STREAMS = itertools.count()


def _is_stream_alias(p: Path) -> bool:
    """``/dev/stdout``, ``/dev/fd/1``, ``/proc/self/fd/1``…: a link to an open stream."""
    a = str(p.absolute())
    return p.is_symlink() and (a.startswith("/dev/") or a.startswith("/proc/"))


def _target_kind(p: Path) -> tuple[str, Path]:
    """(kind, path to write) for output path ``p``: kind ``new``, ``file`` or ``through``."""
    try:
        mode = os.stat(p).st_mode  # follows symbolic links
    except NotADirectoryError:
        raise OutputError(f"cannot write '{p}': folder '{p.parent}' does not exist (it is a file)") from None
    except FileNotFoundError:
        if p.is_symlink():
            raise OutputError(
                f"output path '{p}' is a dangling symbolic link (to '{os.readlink(p)}'); "
                "remove it or give another path"
            ) from None
        return "new", p
    except OSError as exc:
        raise OutputError(f"cannot inspect output path '{p}': {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise OutputError(f"output path '{p}' is a folder; give a file name")
    if stat.S_ISBLK(mode) or stat.S_ISSOCK(mode):
        what = "a block device" if stat.S_ISBLK(mode) else "a socket"
        raise OutputError(f"output path '{p}' is {what}: refused (write a regular file or /dev/null)")
    if stat.S_ISCHR(mode) or _is_stream_alias(p):
        return "through", p
    if stat.S_ISFIFO(mode):
        raise OutputError(
            f"output path '{p}' is a FIFO (named pipe): refused, a write would block until a reader "
            "opens it; write a regular file (or /dev/stdout to pipe the output)"
        )
    return "file", p.resolve()  # a symbolic link's final target: the link stays a link


def _check_foreign_link(p: Path, what: str) -> None:
    """A symbolic link the user names is followed, unless another user made it (``/tmp/x.csv ->
    ~victim/.bashrc`` planted before the victim writes ``--csv /tmp/x.csv``)."""
    try:
        st = os.lstat(p)
    except OSError:
        return
    if stat.S_ISLNK(st.st_mode) and hasattr(os, "geteuid") and st.st_uid not in (0, os.geteuid()):
        raise OutputError(
            f"{what} '{p}' is a symbolic link (to '{os.readlink(p)}') owned by uid {st.st_uid}, another "
            "user: refused, it could point anywhere; give another path"
        )


def check_writable(path: str | Path, what: str = "output") -> Path:
    """``path`` as a Path that can be written (see the module doc), else :class:`OutputError`."""
    if isinstance(path, str) and path.endswith(("/", os.sep)) and not os.path.isdir(path):
        raise OutputError(f"{what} '{path}' ends in '/', i.e. names a folder; give a file name")
    p = Path(path).expanduser()
    if len(os.fsencode(p.name)) > NAME_MAX:
        raise OutputError(f"{what} file name '{p.name[:40]}…' is longer than {NAME_MAX} bytes")
    _check_foreign_link(p, what)
    kind, real = _target_kind(p)
    if kind == "through":
        if not os.access(p, os.W_OK):
            raise OutputError(f"cannot write {what} '{p}': not writable")
        return p
    folder = real.parent if str(real.parent) else Path(".")
    if len(os.fsencode(real.name)) > NAME_MAX:
        raise OutputError(f"{what} file name '{real.name[:40]}…' is longer than {NAME_MAX} bytes")
    if not folder.is_dir():
        raise OutputError(f"cannot write {what} '{p}': folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK):
        raise OutputError(f"cannot write {what} '{p}': folder '{folder}' is not writable")
    _probe_folder(folder, p, what)
    return p


def _probe_folder(folder: Path, p: Path, what: str) -> None:
    """Create and remove a temporary file in ``folder``: ``os.access`` says yes for root on
    /sys or /proc, and on read-only mounts that only refuse the real write."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".filtered-ik-probe.", suffix=_TMP_SUFFIX, dir=folder)
    except OSError as exc:
        raise OutputError(
            f"cannot write {what} '{p}': folder '{folder}' refuses new files ({exc.strerror})"
        ) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def _tmp_prefix(name: str) -> str:
    """A temporary-name prefix that keeps ``.<prefix><8 random chars>.tmp`` within NAME_MAX."""
    room = NAME_MAX - 1 - 1 - 8 - len(_TMP_SUFFIX)  # leading dot, separating dot, random part
    raw = os.fsencode(name)[:room]
    return "." + os.fsdecode(raw) + "."  # a cut multibyte character round-trips as surrogates


_DIR_FLAGS = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0)
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def _below(path: Path, inside: Path) -> tuple[str, ...]:
    """The components of ``path`` below the folder ``inside`` (compared as written, then
    absolute), else :class:`OutputError`."""
    for a, b in ((path, inside), (Path(os.path.abspath(path)), Path(os.path.abspath(inside)))):
        try:
            parts = a.relative_to(b).parts
        except ValueError:
            continue
        if parts and ".." not in parts:
            return parts
    raise OutputError(f"'{path}' is not inside the output folder '{inside}'")


def _planted(where: Path, st: os.stat_result, what: str) -> OutputError:
    kind = (
        "a symbolic link"
        if stat.S_ISLNK(st.st_mode)
        else "a folder, not a file"
        if stat.S_ISDIR(st.st_mode)
        else "not a regular file"
    )
    target = f" (to '{os.readlink(where)}')" if stat.S_ISLNK(st.st_mode) else ""
    return OutputError(
        f"cannot write {what} '{where}': it is {kind}{target}, and names filtered-ik picks inside an "
        "output folder are never followed; remove it, or choose a folder only you can write"
    )


def _check_named_folder(base: Path) -> None:
    """The output folder the user named may be a symbolic link, but not one another user made
    (a link ``/tmp/results -> ~victim/...`` planted before the victim names ``/tmp/results``)."""
    try:
        st = os.lstat(base)
    except OSError:
        return  # opening it reports the problem
    if stat.S_ISLNK(st.st_mode) and hasattr(os, "geteuid") and st.st_uid not in (0, os.geteuid()):
        raise OutputError(
            f"output folder '{base}' is a symbolic link (to '{os.readlink(base)}') owned by uid {st.st_uid}, "
            "another user: refused; give the real folder"
        )


def open_folder(inside: str | Path, parts: Iterable[str] = (), *, create: bool = False) -> int:
    """A directory descriptor for ``inside/parts...``: ``inside`` (the folder the user named)
    as it is, each of ``parts`` (names the tool picks) with ``O_NOFOLLOW``, created (mode
    ``0777 & ~umask``) if missing when ``create``. A symbolic link or a non-folder among
    ``parts`` is refused (:class:`OutputError`). The caller closes the descriptor."""
    base = Path(inside)
    _check_named_folder(base)
    try:
        fd = os.open(base, _DIR_FLAGS)
    except OSError as exc:
        raise OutputError(f"cannot open output folder '{base}': {exc.strerror}") from None
    where = base
    try:
        for part in parts:
            where = where / part
            if create:
                with contextlib.suppress(FileExistsError):
                    os.mkdir(part, 0o777, dir_fd=fd)
            try:
                child = os.open(part, _DIR_FLAGS | _NOFOLLOW, dir_fd=fd)
            except OSError as exc:
                try:
                    st = os.stat(part, dir_fd=fd, follow_symlinks=False)
                except OSError:
                    raise OutputError(f"cannot open output folder '{where}': {exc.strerror}") from None
                raise _planted(where, st, "into") from None
            os.close(fd)
            fd = child
    except BaseException:
        os.close(fd)
        raise
    return fd


def check_names(
    inside: str | Path, names: Iterable[str], what: str = "output", folders: Iterable[str] = ()
) -> None:
    """Before any work: refuse (:class:`OutputError`) a symbolic link, or anything but a
    regular file (a folder for the names in ``folders``), at any of ``names`` in the output
    folder ``inside`` (the names the tool will pick there). A folder that does not exist yet
    holds nothing."""
    folders = set(folders)
    base = Path(inside)
    _check_named_folder(base)
    if not base.is_dir():
        return
    for name in names:
        try:
            st = os.lstat(base / name)
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise OutputError(f"cannot inspect {what} '{base / name}': {exc.strerror}") from None
        if not (stat.S_ISDIR(st.st_mode) if name in folders else stat.S_ISREG(st.st_mode)):
            raise _planted(base / name, st, what)


def make_folder(inside: str | Path, path: str | Path) -> Path:
    """Create the folder ``path`` below the output folder ``inside`` (each component the
    tool picks, :func:`open_folder`), refusing planted links; returns ``path``."""
    os.close(open_folder(inside, _below(Path(path), Path(inside)), create=True))
    return Path(path)


def move_into(src: str | Path, inside: str | Path, path: str | Path) -> Path:
    """Rename the file ``src`` to ``path`` below the output folder ``inside`` (e.g. a staged
    result set published into place): the folders below ``inside`` are created and opened
    with ``O_NOFOLLOW`` (a planted link refused), and the rename replaces whatever entry is
    at the name (a planted link is replaced, never followed). Same file system only."""
    parts = _below(Path(path), Path(inside))
    with _folder_descriptor(inside, parts[:-1], f"cannot move '{src}' to '{path}'", create=True) as fd:
        st = None
        with contextlib.suppress(FileNotFoundError):
            st = os.stat(parts[-1], dir_fd=fd, follow_symlinks=False)
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise OutputError(f"cannot write '{path}': it is a folder")
        os.replace(src, parts[-1], dst_dir_fd=fd)
    return Path(path)


@contextlib.contextmanager
def _folder_descriptor(
    inside: str | Path, parts: Sequence[str], failure: str, *, create: bool = False
) -> Iterator[int]:
    """:func:`open_folder`'s descriptor for the block, closed after it; an ``OSError`` in the
    block becomes one :class:`OutputError` ``"<failure>: <reason>"`` (an ``OutputError``
    passes as it is)."""
    fd = open_folder(inside, parts, create=create)
    try:
        yield fd
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"{failure}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


@contextlib.contextmanager
def _atomic_inside(p: Path, inside: Path, what: str) -> Iterator[Path]:
    """:func:`atomic_path` for a name the tool picks inside ``inside`` (see the module doc)."""
    parts = _below(p, inside)
    name = parts[-1]
    if len(os.fsencode(name)) > NAME_MAX:
        raise OutputError(f"{what} file name '{name[:40]}…' is longer than {NAME_MAX} bytes")
    with _folder_descriptor(inside, parts[:-1], f"cannot write {what} '{p}'") as dfd:
        try:
            st: os.stat_result | None = os.stat(name, dir_fd=dfd, follow_symlinks=False)
        except FileNotFoundError:
            st = None
        if st is not None and not stat.S_ISREG(st.st_mode):
            raise _planted(p, st, what)
        mode = stat.S_IMODE(st.st_mode) if st is not None else 0o666 & ~_umask()
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
        for _ in range(100):
            tmp = f"{_tmp_prefix(name)}{os.urandom(4).hex()}{_TMP_SUFFIX}"
            try:
                fd = os.open(tmp, flags, 0o600, dir_fd=dfd)
                break
            except FileExistsError:
                continue
        else:  # pragma: no cover - 100 collisions of 32 random bits
            raise OutputError(f"cannot create a temporary file in '{p.parent}'")
        try:
            proc = Path(f"/proc/self/fd/{fd}")
            yield proc if proc.exists() else p.parent / tmp
            ours, now = os.fstat(fd), os.stat(tmp, dir_fd=dfd, follow_symlinks=False)
            if (ours.st_dev, ours.st_ino) != (now.st_dev, now.st_ino):
                raise OutputError(
                    f"cannot write {what} '{p}': the temporary file was replaced while it was written "
                    "(someone else writes into this folder); choose a folder only you can write"
                )
            os.fchmod(fd, mode)
            os.close(fd)
            fd = -1
            os.replace(tmp, name, src_dir_fd=dfd, dst_dir_fd=dfd)
        except BaseException:
            if fd >= 0:
                os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(tmp, dir_fd=dfd)
            raise


@contextlib.contextmanager
def atomic_path(path: str | Path, what: str = "output", *, inside: str | Path | None = None) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` (see the module doc).

    On any error the temporary file is removed and ``path`` is left as it was. For a
    character device the written bytes are copied into the device instead of renaming.
    ``inside``: the output folder the user named, when ``path``'s name below it was picked by
    the tool: no symbolic link below ``inside`` is followed (see the module doc).
    """
    if inside is not None:
        with _atomic_inside(Path(path), Path(inside), what) as inner:
            yield inner
        return
    p = check_writable(path, what)
    kind, real = _target_kind(p)
    folder = real.parent if str(real.parent) else Path(".")
    tmp_dir = folder if kind != "through" else None
    fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(real.name), suffix=_TMP_SUFFIX, dir=tmp_dir)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if kind == "through":
            _write_through(tmp_path, p)
            tmp_path.unlink()
            return
        mode = stat.S_IMODE(real.stat().st_mode) if kind == "file" else 0o666 & ~_umask()
        os.chmod(tmp_path, mode)
        os.replace(tmp_path, real)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


_OWN_STREAMS = {"/dev/stdout": 1, "/dev/fd/1": 1, "/proc/self/fd/1": 1, "/dev/stderr": 2, "/dev/fd/2": 2}


def _write_through(tmp: Path, p: Path) -> None:
    """Copy ``tmp`` into the device or stream ``p`` in place (our own stdout/stderr through
    their Python objects, so the bytes land after what was printed)."""
    own = _OWN_STREAMS.get(str(p))
    with open(tmp, "rb") as src:
        if own is not None:
            stream = sys.stdout if own == 1 else sys.stderr
            stream.flush()
            shutil.copyfileobj(src, stream.buffer)
            stream.buffer.flush()
            return
        with open(p, "ab") as dst:  # append: never truncate what is there
            shutil.copyfileobj(src, dst)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(
    path: str | Path, writer: Callable[[Path], object], what: str = "output", *, inside: str | Path | None = None
) -> Path:
    """Call ``writer(tmp)`` and move ``tmp`` onto ``path`` atomically; returns ``path``.
    ``inside``: see :func:`atomic_path` (names the tool picks inside an output folder)."""
    with atomic_path(path, what, inside=inside) as tmp:
        try:
            writer(tmp)
        except OSError as exc:
            raise OutputError(f"cannot write {what} '{path}': {exc}") from exc
    return Path(path)


def _identity(p: Path) -> tuple[object, ...]:
    """What makes two paths the same file: (device, inode) if it exists, else the resolved path."""
    try:
        st = p.stat()
        if not stat.S_ISREG(st.st_mode):  # /dev/null or /dev/stdout twice is fine: nothing is stored
            return ("stream", next(_STREAMS))
        return ("inode", st.st_dev, st.st_ino)
    except OSError:
        return ("path", str(p.expanduser().resolve()))


def check_distinct(
    outputs: Iterable[tuple[str, str | Path]], inputs: Iterable[tuple[str, str | Path]] = ()
) -> None:
    """Refuse an output that is an input or another output (:class:`OutputError`).

    Args:
        outputs: (what, path) of each output, e.g. ``("--csv", "x.csv")``.
        inputs: (what, path) of each input file read by the same command.

    Paths are compared by inode when they exist and by resolved path otherwise, so
    ``./a.npz``, ``a.npz`` and a symlink to it are the same file.
    """
    seen: dict[tuple[object, ...], str] = {}
    for what, path in inputs:
        seen.setdefault(_identity(Path(path)), f"input {what} '{path}'")
    for what, path in outputs:
        key = _identity(Path(path))
        if key in seen:
            raise OutputError(f"output {what} '{path}' is the same file as {seen[key]}: give a different path")
        seen[key] = f"output {what} '{path}'"
