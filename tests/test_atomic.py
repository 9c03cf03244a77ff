"""filtered_ik.atomic: what each kind of output path gets (as root the tests make device nodes)."""

import os
import socket
import stat
import subprocess
import sys

import pytest

from filtered_ik.atomic import NAME_MAX, check_distinct, write_atomic
from filtered_ik.errors import OutputError


def text(s):
    return lambda p: p.write_text(s)


def test_new_and_regular_files_are_replaced_atomically(tmp_path):
    out = tmp_path / "a.txt"
    write_atomic(out, text("one"))
    inode = out.stat().st_ino
    write_atomic(out, text("two"))
    assert out.read_text() == "two" and out.stat().st_ino != inode  # renamed over, not rewritten
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o444])
def test_existing_mode_is_kept(tmp_path, mode):
    out = tmp_path / "m.txt"
    out.write_text("old")
    out.chmod(mode)
    write_atomic(out, text("new"))
    assert stat.S_IMODE(out.stat().st_mode) == mode and out.read_text() == "new"


def test_failed_writer_leaves_target_and_no_temporary(tmp_path):
    out = tmp_path / "keep.txt"
    out.write_text("precious")

    def boom(p):
        p.write_text("half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        write_atomic(out, boom)
    assert out.read_text() == "precious" and os.listdir(tmp_path) == ["keep.txt"]


@pytest.mark.parametrize("length", [NAME_MAX - 3, NAME_MAX])
def test_longest_names_fit_with_their_temporary(tmp_path, length):
    out = tmp_path / ("é" * ((length - 4) // 2) + "x" * ((length - 4) % 2) + ".csv")  # multibyte too
    assert len(os.fsencode(out.name)) == length
    write_atomic(out, text("ok"))
    assert out.read_text() == "ok" and os.listdir(tmp_path) == [out.name]


@pytest.mark.skipif(os.geteuid() != 0, reason="mknod needs root")
def test_character_device_is_written_through_and_stays_a_device(tmp_path):
    dev = tmp_path / "null"
    os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    write_atomic(dev, text("discarded"))
    assert stat.S_ISCHR(dev.stat().st_mode) and os.listdir(tmp_path) == ["null"]


@pytest.mark.skipif(os.geteuid() != 0, reason="mknod needs root")
def test_block_device_is_refused_untouched(tmp_path):
    dev = tmp_path / "disk"
    os.mknod(dev, 0o600 | stat.S_IFBLK, os.makedev(7, 200))
    with pytest.raises(OutputError, match="block device: refused"):
        write_atomic(dev, text("x"))
    assert stat.S_ISBLK(dev.stat().st_mode)


def test_fifo_and_socket_are_refused_untouched(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="FIFO"):
        write_atomic(fifo, text("x"))
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    sock_path = tmp_path / "s"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        with pytest.raises(OutputError, match="socket"):
            write_atomic(sock_path, text("x"))


def test_symlink_chain_writes_the_final_target_and_keeps_the_links(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("old")
    real.chmod(0o600)
    (tmp_path / "l1").symlink_to(real)
    (tmp_path / "l2").symlink_to(tmp_path / "l1")
    write_atomic(tmp_path / "l2", text("new"))
    assert (tmp_path / "l1").is_symlink() and (tmp_path / "l2").is_symlink()
    assert real.read_text() == "new" and stat.S_IMODE(real.stat().st_mode) == 0o600


def test_dangling_and_looping_links_are_refused(tmp_path):
    (tmp_path / "d").symlink_to(tmp_path / "missing")
    with pytest.raises(OutputError, match="dangling"):
        write_atomic(tmp_path / "d", text("x"))
    assert not (tmp_path / "missing").exists()
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    with pytest.raises(OutputError):
        write_atomic(tmp_path / "a", text("x"))


@pytest.mark.slow
@pytest.mark.parametrize("target", ["pipe", "file"])
def test_dev_stdout_is_written_through_after_what_was_printed(tmp_path, target):
    code = (
        "from filtered_ik.atomic import write_atomic\n"
        "print('before')\n"
        "write_atomic('/dev/stdout', lambda p: p.write_text('through\\n'))\n"
        "print('after')\n"
    )
    if target == "pipe":
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    else:
        with open(tmp_path / "o.txt", "w") as fh:
            subprocess.run([sys.executable, "-c", code], stdout=fh, timeout=60, check=True)
        out = (tmp_path / "o.txt").read_text()
    assert out == "before\nthrough\nafter\n"


def test_check_distinct_compares_files_not_spellings(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a.npz").write_text("log")
    (tmp_path / "sub").mkdir()
    (tmp_path / "alias").symlink_to(tmp_path / "a.npz")
    os.link(tmp_path / "a.npz", tmp_path / "hard.npz")
    for spelling in ("a.npz", "./a.npz", "sub/../a.npz", str(tmp_path / "a.npz"), "alias", "hard.npz"):
        with pytest.raises(OutputError, match="same file as input"):
            check_distinct([("--html", spelling)], [("log", "a.npz")])
    with pytest.raises(OutputError, match="same file as output"):
        check_distinct([("--csv", "new.csv"), ("--npz", "./new.csv")])  # neither exists yet
    check_distinct([("--csv", "b.csv"), ("--npz", "b.npz")], [("log", "a.npz")])  # distinct: fine
    check_distinct([("--csv", "/dev/null"), ("--npz", "/dev/null")])  # nothing is stored there
