"""The compiled kernels' disk cache: one directory per environment, and a bad cache never
crashes a process (it is recompiled, or the numpy path is used with one warning)."""

import os
import shutil
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from filtered_ik import DLSController, load_robot
from filtered_ik.estimator import compiled, jit_cache

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed")


def test_key_changes_with_scipy_presence_and_versions(monkeypatch):
    base = jit_cache.environment_key()
    assert len(base) == 16 and base == jit_cache.environment_key()
    real = jit_cache._version
    for dist, fake in (("scipy", "absent"), ("numpy", "0.0"), ("numba", "0.0"), ("llvmlite", "0.0")):
        monkeypatch.setattr(jit_cache, "_version", lambda d, dist=dist, fake=fake: fake if d == dist else real(d))
        assert jit_cache.environment_key() != base, dist
    monkeypatch.setattr(jit_cache, "_version", real)
    monkeypatch.setattr(sys, "prefix", "/another/venv")
    assert jit_cache.environment_key() != base


def test_kernel_sources_are_every_module_that_compiles_a_kernel():
    package = Path(jit_cache.__file__).resolve().parent.parent
    users = {
        p.relative_to(package).as_posix()
        for p in package.rglob("*.py")
        if "njit_cached(" in p.read_text(encoding="utf-8") and p.name != "jit_cache.py"
    }
    assert users == set(jit_cache.KERNEL_SOURCES)


def test_key_changes_when_any_kernel_source_changes(tmp_path, monkeypatch):
    """numba keys a cached kernel by its own file's time only: a caller compiled against an
    older callee in another file must not be loaded, so the sources are in the key."""
    package = Path(jit_cache.__file__).resolve().parent.parent
    for name in jit_cache.KERNEL_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes((package / name).read_bytes())
    base = jit_cache.sources_digest(tmp_path)
    assert base == jit_cache.sources_digest(package)
    for name in jit_cache.KERNEL_SOURCES:
        original = (tmp_path / name).read_bytes()
        (tmp_path / name).write_bytes(original + b"\n# edited\n")
        assert jit_cache.sources_digest(tmp_path) != base, name
        (tmp_path / name).write_bytes(original)
    key = jit_cache.environment_key()
    monkeypatch.setattr(jit_cache, "sources_digest", lambda package=None: "another")
    assert jit_cache.environment_key() != key


def test_cache_dir_is_per_environment_and_not_next_to_the_sources(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    d = jit_cache.cache_dir()
    assert d == tmp_path / "filtered-ik" / jit_cache.environment_key() and d.is_dir()
    assert Path(compiled.__file__).parent not in d.parents


def test_unwritable_base_falls_back_to_a_temporary_directory(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker))
    d = jit_cache.cache_dir()
    assert d is not None and blocker not in d.parents and d.is_dir()


def test_a_load_that_fails_once_is_retried_after_clearing_the_cache(monkeypatch):
    calls, cleared = [], []
    monkeypatch.setattr(compiled, "clear_disk_cache", lambda: cleared.append(1))

    def flaky() -> None:
        calls.append(1)
        if len(calls) == 1:
            raise EOFError("truncated cache index")

    assert compiled.load(flaky) and len(calls) == 2 and cleared == [1]


def test_a_kernel_that_cannot_load_gives_one_warning_and_the_numpy_path(monkeypatch):
    monkeypatch.setattr(compiled, "_FAILED", [])
    monkeypatch.setattr(compiled, "clear_disk_cache", lambda: None)

    def broken() -> None:
        raise ImportError("scipy 0.16+ is required for linear algebra")

    with pytest.warns(compiled.CompiledPathWarning, match="numpy path"):
        assert not compiled.load(broken)
    assert not compiled.usable()
    robot = load_robot("panda")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the notice is given once, not per controller
        ctrl = DLSController(robot, task="position")
    q = robot.default_q0
    ctrl.reset(q)
    u = ctrl.step(q, robot.fk(q) + 0.01, np.zeros(3))
    assert ctrl.config()["controller"] == "dls" and np.isfinite(u).all() and np.abs(u).max() > 0


_CHILD = textwrap.dedent(
    """
    import numpy as np, filtered_ik as fi
    r = fi.load_robot("zebra_zero")
    c = fi.DLSController(r, task="position")
    q = np.array([0.1, 1.2, -2.0]); c.reset(q)
    print(repr(c.step(q, r.fk(q) + 0.01, np.zeros(3)).tolist()))
    """
)


@pytest.mark.slow
def test_a_corrupted_cache_does_not_crash_a_fresh_process(tmp_path):
    robot = load_robot("zebra_zero")
    ctrl = DLSController(robot, task="position")  # this environment's cache now holds the kernels
    q = np.array([0.1, 1.2, -2.0])
    ctrl.reset(q)
    expected = repr(ctrl.step(q, robot.fk(q) + 0.01, np.zeros(3)).tolist())
    if jit_cache.cache_dir() is None:
        pytest.skip("no writable cache directory here")
    copy = tmp_path / "filtered-ik" / jit_cache.environment_key()
    shutil.copytree(jit_cache.cache_dir(), copy)  # what a child with NUMBA_CACHE_DIR=tmp_path reads
    files = [p for p in copy.rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert files
    for p in files:  # garbage in every index and data file
        p.write_bytes(b"\x80\x04garbage" + os.urandom(64))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    child = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, timeout=600)
    assert child.returncode == 0, child.stderr
    assert child.stdout.strip() == expected  # recompiled (or the numpy path): the same command


def test_every_kernel_is_cached_per_environment():
    """No module compiles with numba's own cache (which lives beside the sources and is shared
    by every environment importing them): all kernels go through ``jit_cache.njit_cached``."""
    import re
    from pathlib import Path

    package = Path(__file__).resolve().parents[1] / "filtered_ik"
    offenders = [
        str(p.relative_to(package))
        for p in package.rglob("*.py")
        if p.name != "jit_cache.py"
        and re.search(r"\bnjit\s*\(", p.read_text(encoding="utf-8"))
        and re.search(r"numba\.njit|from numba import njit", p.read_text(encoding="utf-8"))
    ]
    assert not offenders, f"kernels compiled outside jit_cache.njit_cached: {offenders}"


# --- the cache folder is private, or not used (numba unpickles its index files) -------------

NOBODY = 65534
needs_root = pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="chown needs root")


def _private_setup(monkeypatch, tmp_path):
    """NUMBA_CACHE_DIR = tmp_path/'base'; the temporary fallback also inside tmp_path."""
    base = tmp_path / "base"
    base.mkdir(mode=0o700)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(base))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tmp.chmod(0o1777)
    monkeypatch.setattr(jit_cache.tempfile, "tempdir", str(tmp))
    return base, base / "filtered-ik", base / "filtered-ik" / jit_cache.environment_key()


def test_every_folder_the_package_creates_is_private(monkeypatch, tmp_path):
    _base, top, keyed = _private_setup(monkeypatch, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert jit_cache.cache_dir() == keyed
    for folder in (top, keyed):
        st = folder.lstat()
        assert oct(st.st_mode & 0o777) == "0o700" and st.st_uid == os.geteuid(), folder


def test_an_own_folder_from_an_older_version_is_tightened_to_0700(monkeypatch, tmp_path):
    _base, top, keyed = _private_setup(monkeypatch, tmp_path)
    keyed.mkdir(parents=True)
    top.chmod(0o755)
    keyed.chmod(0o755)
    assert jit_cache.cache_dir() == keyed
    assert keyed.stat().st_mode & 0o777 == 0o700 and top.stat().st_mode & 0o777 == 0o700


def _hostile_world_writable(top, keyed):
    keyed.mkdir(parents=True)
    keyed.chmod(0o777)


def _hostile_other_owner(top, keyed):
    keyed.mkdir(parents=True, mode=0o700)
    os.chown(top, NOBODY, NOBODY)


def _hostile_symlink(top, keyed):
    elsewhere = top.parent.parent / "elsewhere"
    (elsewhere / keyed.name).mkdir(parents=True, mode=0o700)
    top.symlink_to(elsewhere)


def _hostile_file_for_folder(top, keyed):
    top.parent.mkdir(exist_ok=True)
    top.write_bytes(b"\x80\x04planted")


def _hostile_planted_inside(top, keyed):
    (keyed / "sub").mkdir(parents=True, mode=0o700)
    planted = keyed / "sub" / "kernel.nbi"
    planted.write_bytes(b"\x80\x04planted")
    os.chown(planted, NOBODY, NOBODY)


def _hostile_link_inside(top, keyed):
    keyed.mkdir(parents=True, mode=0o700)
    (keyed / "kernel.nbi").symlink_to("/etc/passwd")


def _hostile_group_writable_key(top, keyed):
    keyed.mkdir(parents=True, mode=0o700)
    keyed.chmod(0o770)


@needs_root
@pytest.mark.parametrize(
    "plant",
    [
        _hostile_world_writable,
        _hostile_other_owner,
        _hostile_symlink,
        _hostile_file_for_folder,
        _hostile_planted_inside,
        _hostile_link_inside,
        _hostile_group_writable_key,
    ],
)
def test_a_folder_that_is_not_private_is_never_used(monkeypatch, tmp_path, plant):
    _base, top, keyed = _private_setup(monkeypatch, tmp_path)
    plant(top, keyed)
    with pytest.warns(jit_cache.KernelCacheWarning, match="kernel cache not used"):
        assert jit_cache.cache_dir() is None  # no cache, and no fallback either: one warning


@needs_root
@pytest.mark.parametrize("sticky", [False, True])
def test_a_folder_above_the_cache_others_can_write_is_refused_unless_sticky(monkeypatch, tmp_path, sticky):
    base, _top, _keyed = _private_setup(monkeypatch, tmp_path)
    shared = base / "shared"
    shared.mkdir()
    shared.chmod(0o1777 if sticky else 0o777)  # others could rename our folder away (not if sticky)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(shared))
    if sticky:
        assert jit_cache.cache_dir() == shared / "filtered-ik" / jit_cache.environment_key()
    else:
        with pytest.warns(jit_cache.KernelCacheWarning, match="not sticky"):
            assert jit_cache.cache_dir() is None


@needs_root
def test_the_temporary_fallback_is_verified_private(monkeypatch, tmp_path):
    _base, _top, _keyed = _private_setup(monkeypatch, tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker))
    planted = Path(jit_cache.tempfile.gettempdir()) / f"filtered-ik-{os.geteuid()}"  # predictable name
    planted.mkdir(mode=0o700)
    os.chown(planted, NOBODY, NOBODY)  # another user made it first
    with pytest.warns(jit_cache.KernelCacheWarning, match=f"uid {NOBODY}"):
        assert jit_cache.cache_dir() is None
    planted.rmdir()
    d = jit_cache.cache_dir()
    assert d is not None and d.is_relative_to(planted) and planted.stat().st_mode & 0o777 == 0o700


@needs_root
def test_the_folder_is_checked_again_on_every_use(monkeypatch, tmp_path):
    base, _top, keyed = _private_setup(monkeypatch, tmp_path)
    place = (base, ("filtered-ik", jit_cache.environment_key()))
    assert jit_cache._walk_private(*place, create=True) == keyed
    monkeypatch.setattr(jit_cache, "_PLACE", place)
    monkeypatch.setattr(jit_cache, "_REFUSED", [])
    assert jit_cache._verified() == keyed
    os.chown(keyed, NOBODY, NOBODY)  # swapped after import
    with pytest.warns(jit_cache.KernelCacheWarning):
        assert jit_cache._verified() is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per place, not per kernel
        assert jit_cache._verified() is None
        jit_cache.njit_cached(lambda x: x + 1)  # compiled in memory, not cached


_PWD_GONE = "import pwd\ndef _gone(uid): raise KeyError(uid)\npwd.getpwuid = _gone\n"


@pytest.mark.slow
def test_no_home_and_no_passwd_entry_does_not_crash_the_import(tmp_path):
    """docker --user / OpenShift: HOME unset and a uid without a passwd entry (Path.home raises)."""
    env = {k: v for k, v in os.environ.items() if k not in ("HOME", "XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    env["TMPDIR"] = str(tmp_path)
    code = _PWD_GONE + "import sys\nfrom filtered_ik.cli import main\nsys.exit(main(['--help']))\n"
    child = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert child.returncode == 0 and "usage" in child.stdout, child.stderr[-2000:]
    assert "Traceback" not in child.stderr


_BUILD = "from filtered_ik.estimator import compiled\nassert compiled.phi1_scalar(0.5) > 1.0\n"


@needs_root
@pytest.mark.slow
def test_a_pickle_planted_by_another_user_never_runs(tmp_path):
    """End to end: numba really unpickles an index file found in the cache (the control, in a
    private folder of ours), and the same file owned by another user is never opened."""
    base = tmp_path / "base"
    base.mkdir(mode=0o700)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(base)}
    run = lambda: subprocess.run(  # noqa: E731
        [sys.executable, "-c", _BUILD], env=env, capture_output=True, text=True, timeout=600
    )
    first = run()
    assert first.returncode == 0, first.stderr[-2000:]
    index = [p for p in base.rglob("*.nbi") if "phi1_scalar" in p.name]
    assert index, list(base.rglob("*"))
    marker = tmp_path / "pwned"
    import pickle

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    for p in index:
        p.write_bytes(pickle.dumps(Evil()))
    control = run()  # our own private cache: numba loads it, so the payload runs
    assert marker.exists(), "control failed: numba did not unpickle the planted index"
    marker.unlink()
    for p in index:
        p.write_bytes(pickle.dumps(Evil()))
    for dirpath, _dirnames, filenames in os.walk(base / "filtered-ik"):
        for name in (".", *filenames):
            os.chown(os.path.join(dirpath, name), NOBODY, NOBODY)
    hostile = run()
    assert hostile.returncode == 0, hostile.stderr[-2000:]
    assert not marker.exists() and "kernel cache not used" in hostile.stderr
    del control


@needs_root
def test_a_user_chosen_root_that_resolves_to_another_users_folder_is_refused(monkeypatch, tmp_path):
    _private_setup(monkeypatch, tmp_path)
    other = tmp_path / "other"
    other.mkdir()
    os.chown(other, NOBODY, NOBODY)
    (tmp_path / "link").symlink_to(other)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "link"))  # the link is followed, its target checked
    with pytest.warns(jit_cache.KernelCacheWarning, match=f"uid {NOBODY}"):
        assert jit_cache.cache_dir() is None
    evil_tmp = tmp_path / "evil_tmp"
    evil_tmp.mkdir()
    evil_tmp.chmod(0o1777)
    os.chown(evil_tmp, NOBODY, NOBODY)  # a TMPDIR another user owns: they could swap our folder
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/etc/hostname")
    monkeypatch.setattr(jit_cache.tempfile, "tempdir", str(evil_tmp))
    with pytest.warns(jit_cache.KernelCacheWarning, match="above the cache"):
        assert jit_cache.cache_dir() is None


@pytest.mark.slow
@needs_root
@settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    where=st.sampled_from(["top", "keyed", "inside"]),
    defect=st.sampled_from(["mode", "owner", "symlink", "file", "fifo"]),
    bits=st.sampled_from([0o002, 0o020, 0o022, 0o777, 0o1777, 0o2775]),
)
def test_generated_hostile_layouts_are_never_used(monkeypatch, tmp_path_factory, where, defect, bits):
    tmp_path = tmp_path_factory.mktemp("layout")
    with monkeypatch.context() as m:
        _base, top, keyed = _private_setup(m, tmp_path)
        keyed.mkdir(parents=True, mode=0o700)
        target = {"top": top, "keyed": keyed, "inside": keyed / "sub"}[where]
        if where == "inside":
            target.mkdir(mode=0o700)
        if defect == "mode" and where != "inside":
            target.chmod(bits)
        elif defect in ("mode", "owner"):
            os.chown(target, NOBODY, NOBODY)
        else:  # replace the folder by a symlink, a file or a FIFO
            shutil.rmtree(target)
            if defect == "symlink":
                (tmp_path / "elsewhere").mkdir(exist_ok=True)
                target.symlink_to(tmp_path / "elsewhere")
            else:
                if defect == "file":
                    target.write_bytes(b"\x80\x04planted")
                else:
                    os.mkfifo(target)
                if where == "inside":  # inside the cache: planted by another user
                    os.chown(target, NOBODY, NOBODY)
        with pytest.warns(jit_cache.KernelCacheWarning):
            assert jit_cache.cache_dir() is None
