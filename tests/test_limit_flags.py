"""The log's limit flags say which kind of limit changed the command: a user's Limit kind is
marked by its ``logged_as`` (``position`` / ``velocity`` / ``other``, the default), an
acceleration limit as ``other``; the same on the compiled box's path and the numpy path; the
``other_limited`` column reaches the CSV and NPZ of such a run, and logs without it (older
files, the paper's runs) load and write as before."""

from __future__ import annotations

import numpy as np
import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import InvalidParameterError
from filtered_ik.limits import AccelerationLimit, Limit, PositionLimit
from filtered_ik.sim.io import csv_columns, load_npz, save_csv, save_npz


class SpeedCap(Limit):
    """|u_i| ≤ cap on every joint, a user's kind; ``logged_as`` set per test."""

    name = "speed-cap"

    def __init__(self, n: int, cap: float) -> None:
        self.n, self.cap = n, cap

    def bounds(self, q, u_prev, dt):
        return np.full(self.n, -self.cap), np.full(self.n, self.cap)


def _cap_kind(logged_as: str | None) -> type[SpeedCap]:
    if logged_as is None:
        return SpeedCap  # the default: "other"
    return type(f"SpeedCap_{logged_as}", (SpeedCap,), {"logged_as": logged_as})


class NumpyAcceleration(AccelerationLimit):
    """An acceleration limit without the compiled box (a subclass): the numpy path's twin."""


FLAGS = ("position", "velocity", "other")


def _flags(report) -> set[str]:
    return {k for k in FLAGS if getattr(report, f"{k}_limited")}


@fuzz(quick=12, long=200)
@given(
    logged_as=st.sampled_from([None, "position", "velocity", "other"]),
    cap=st.floats(1e-4, 0.05),
    push=st.tuples(*[st.floats(-0.3, 0.3)] * 3).filter(lambda v: np.linalg.norm(v) > 0.05),
    controller=st.sampled_from(["dls", "filtered"]),
)
def test_a_user_limit_that_changes_the_command_marks_its_own_flag(panda, logged_as, cap, push, controller):
    lim = _cap_kind(logged_as)(panda.dof, cap)
    ctrl = REGISTRY[controller].cls(panda, task="position", limits=[lim])
    q = panda.default_q0.copy()
    ctrl.reset(q)
    r = ctrl.tick(q, panda.fk(q) + np.asarray(push), None, np.zeros(3))
    assert np.all(np.abs(r.u) <= cap * (1 + 1e-9))
    if ctrl.limited_by:  # it changed the command: exactly its flag is set
        assert _flags(r) == {logged_as or "other"}
    else:
        assert _flags(r) == set()


def test_an_acceleration_limit_is_other_on_the_compiled_and_the_numpy_path_alike(panda):
    goal = panda.fk(panda.default_q0) + np.array([0.15, -0.1, 0.05])
    rows = []
    for kind in (AccelerationLimit, NumpyAcceleration):
        ctrl = REGISTRY["filtered"].cls(panda, task="position", limits=[PositionLimit(panda), kind(panda, 2.0)])
        q = panda.default_q0.copy()
        ctrl.reset(q)
        seen = []
        for _ in range(60):
            r = ctrl.tick(q, goal, None, np.zeros(3))
            seen.append((r.position_limited, r.velocity_limited, r.other_limited))
            q = q + ctrl.dt * r.u
        rows.append(np.array(seen))
    np.testing.assert_array_equal(rows[0], rows[1])
    assert rows[0][:, 2].any() and not rows[0][:, 1].any()  # the acceleration limit bound; never "velocity"


def test_a_run_with_another_kind_of_limit_logs_it_in_csv_and_npz(panda, tmp_path):
    ctrl = REGISTRY["dls"].cls(panda, task="position", limits=[SpeedCap(panda.dof, 0.02)])
    q0 = panda.default_q0
    traj = fi.trajectories.Line(panda.fk(q0), panda.fk(q0) + np.array([0.1, 0.0, 0.0]), 0.3)
    log = fi.simulate(ctrl, traj, duration=0.3, q0=q0)
    assert log.other_limited.any() and not log.velocity_limited.any()
    assert log.meta["other_limits"] == ["speed-cap"]
    assert log.summary().other_limited_steps == int(log.other_limited.sum())
    assert any("other" in line for line in log.summary().lines())
    path = save_csv(log, tmp_path / "x.csv")
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header == csv_columns(log) and "other_limited" in header
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, header.index("other_limited")] > 0.5, log.other_limited)
    back = load_npz(save_npz(log, tmp_path / "x.npz"))
    np.testing.assert_array_equal(back.other_limited, log.other_limited)


def test_a_run_without_such_a_limit_keeps_its_columns_and_an_old_npz_loads(panda, tmp_path):
    ctrl = REGISTRY["dls"].cls(panda, task="position", limits=[PositionLimit(panda)])
    q0 = panda.default_q0
    log = fi.simulate(ctrl, fi.trajectories.Line(panda.fk(q0), panda.fk(q0) + 0.05, 0.1), duration=0.1, q0=q0)
    assert "other_limited" not in csv_columns(log) and "other_limits" not in log.meta
    path = save_npz(log, tmp_path / "new.npz")
    with np.load(path) as data:  # as a log written before the flag existed
        old = {k: data[k] for k in data.files if k != "other_limited"}
    np.savez_compressed(tmp_path / "old.npz", **old)
    back = load_npz(tmp_path / "old.npz")
    assert back.other_limited.shape == (len(log),) and not back.other_limited.any()


def test_a_limit_with_an_unknown_flag_is_refused_when_the_controller_is_built(panda):
    with pytest.raises(InvalidParameterError, match="logged_as must be one of position, velocity, other"):
        REGISTRY["dls"].cls(panda, task="position", limits=[_cap_kind("acceleration")(panda.dof, 1.0)])


def test_the_servos_braking_limit_is_logged_as_a_position_limit(panda):
    from filtered_ik.servo.braking import BrakingLimit

    q = panda.upper - 0.02  # next to the upper bounds: braking bounds the speed toward them
    q[~np.isfinite(q)] = 0.0
    ctrl = REGISTRY["dls"].cls(panda, task="position", limits=[BrakingLimit(panda, 2.0)])
    ctrl.reset(np.clip(q, panda.lower, panda.upper))
    hit = False
    for goal in (np.array([0.3, 0.0, 0.0]), np.array([-0.3, 0.0, 0.0]), np.array([0.0, 0.0, 0.3])):
        r = ctrl.tick(q, panda.fk(q) + goal, None, np.zeros(3))
        if ctrl.limited_by:
            hit = True
            assert _flags(r) == {"position"}
    assert hit
