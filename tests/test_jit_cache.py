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
