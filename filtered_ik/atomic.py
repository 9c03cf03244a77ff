"""File output that never turns something else into a regular file, and never loses data.

* A **regular file** (or a path that does not exist yet) is written atomically: a temporary
  file beside it, then a rename over it. An existing file keeps its permission bits (a 600
  file stays 600); a new file gets the usual ``0666 & ~umask``.
* A **symbolic link** is followed: its (final) target is written as above and the link stays
  a link. A dangling link is refused (:class:`~filtered_ik.errors.OutputError`): writing it
  would create a file somewhere the user did not name.
* A **character device** (``/dev/null``, a terminal) and a stream alias (``/dev/stdout``,
  ``/dev/stderr``, ``/dev/fd/N``, even when it is a pipe) are *written through*: opened and
  appended to in place (never truncated, never replaced), so ``--csv /dev/null`` discards
  the output and ``--csv /dev/stdout > f`` keeps what was printed before.
* A **named FIFO**, a socket or a block device is refused: a FIFO write blocks until a
  reader appears, and a block device is a disk.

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
from collections.abc import Callable, Iterable, Iterator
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


def check_writable(path: str | Path, what: str = "output") -> Path:
    """``path`` as a Path that can be written (see the module doc), else :class:`OutputError`."""
    if isinstance(path, str) and path.endswith(("/", os.sep)) and not os.path.isdir(path):
        raise OutputError(f"{what} '{path}' ends in '/', i.e. names a folder; give a file name")
    p = Path(path).expanduser()
    if len(os.fsencode(p.name)) > NAME_MAX:
        raise OutputError(f"{what} file name '{p.name[:40]}…' is longer than {NAME_MAX} bytes")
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


@contextlib.contextmanager
def atomic_path(path: str | Path, what: str = "output") -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` (see the module doc).

    On any error the temporary file is removed and ``path`` is left as it was. For a
    character device the written bytes are copied into the device instead of renaming.
    """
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


def write_atomic(path: str | Path, writer: Callable[[Path], object], what: str = "output") -> Path:
    """Call ``writer(tmp)`` and move ``tmp`` onto ``path`` atomically; returns ``path``."""
    with atomic_path(path, what) as tmp:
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
