"""One decision for the compiled path: every kernel (the controllers' fused tick, the
estimator's update, the limits box) asks :func:`filtered_ik.estimator.compiled.usable` and loads
through :func:`filtered_ik.estimator.compiled.load`, so a process that gave the compiled path up
runs numpy everywhere, and a kernel that cannot load says so once."""

import warnings

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik.estimator import compiled
from filtered_ik.limits import PositionLimit, VelocityLimit, combine_bounds
from filtered_ik.limits import compiled as limits_compiled

pytestmark = pytest.mark.skipif(not compiled.usable(), reason="compiled kernels not usable here")


def test_a_process_that_gave_the_compiled_path_up_builds_no_compiled_box(panda, monkeypatch):
    limits = [PositionLimit(panda), VelocityLimit(panda)]
    assert limits_compiled.fused_box(limits, 7) is not None
    monkeypatch.setattr(compiled, "_FAILED", ["EOFError: truncated cache index"])
    assert limits_compiled.fused_box(limits, 7) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # given up already: no second notice
        ctrl = fi.DLSController(panda, task="position", limits=limits)
    assert ctrl.config()["path"] == "numpy"
    q = panda.default_q0
    ctrl.reset(q)
    u = ctrl.step(q, panda.fk(q) + 0.01, np.zeros(3))
    lo, hi = combine_bounds(limits, q, np.zeros(7), ctrl.dt)
    assert np.all(np.isfinite(u)) and np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)


def test_a_box_that_cannot_load_gives_one_warning_and_numpy_to_every_kernel(panda, monkeypatch):
    monkeypatch.setattr(compiled, "_FAILED", [])
    monkeypatch.setattr(compiled, "clear_disk_cache", lambda: None)

    def broken(*_args: object) -> int:
        raise ImportError("scipy 0.16+ is required for linear algebra")

    monkeypatch.setattr(limits_compiled, "_kernel", broken)
    with pytest.warns(compiled.CompiledPathWarning, match="numpy path"):
        assert limits_compiled.fused_box([PositionLimit(panda)], 7) is None
    assert not compiled.usable()  # the fused tick and the estimator follow the same decision
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fi.DLSController(panda, task="position").config()["path"] == "numpy"
