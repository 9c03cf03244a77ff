"""The benchmark runs on any row, checks the compiled path against the numpy path first, and
its plain-numpy DLS anchor computes the DLS law. Speed itself is measured by
scripts/benchmark.py, never asserted."""

import numpy as np
import pytest
from numeric import assert_close
from oracles import reference_command

from filtered_ik import DLSController, FilteredIKError, load_robot
from filtered_ik.controllers import CONTROLLERS
from filtered_ik.experiments import bench
from filtered_ik.experiments.bench import (
    ROWS,
    TIMED,
    bench_inputs,
    bench_rows,
    format_table,
    numpy_dls_tick,
    parse_row,
)


def test_bench_rows_run_on_given_rows():
    rows = bench_rows([("zebra_zero", "position"), ("ur5", "pose")], calls=5, repeats=1)
    assert [(r["robot"], r["task"]) for r in rows] == [("zebra_zero", "position"), ("ur5", "pose")]
    for r in rows:
        for key in ("floor_us", "filtered_us", "filtered_unchecked_us", "dls_us", "pinv_us", "numpy_dls_us"):
            assert r[key] > 0
        assert r["filtered_path"] in ("compiled", "numpy") and r["filtered_numpy_path"] == "numpy"
    table = format_table(rows)
    assert "| zebra_zero / position |" in table and "code path:" in table
    assert table.index("filtered step()") < table.index("filtered step_unchecked")  # what users call first


def test_default_rows_are_the_issue_rows():
    assert ROWS == (("zebra_zero", "position"), ("panda", "position"), ("panda", "pose"), ("ur5", "pose"))


def test_bench_refuses_a_compiled_path_that_disagrees(monkeypatch):
    real = CONTROLLERS["filtered"].step

    def wrong(self, q, p, v):
        u = real(self, q, p, v)
        return u + 1e-3 if bench.code_path(self) == "compiled" else u  # a wrong compiled kernel

    monkeypatch.setattr(CONTROLLERS["filtered"], "step", wrong)
    from filtered_ik.estimator import compiled

    if not compiled.usable():
        pytest.skip("numba not usable here: both sides are the numpy path")
    with pytest.raises(FilteredIKError, match="disagrees with the numpy path"):
        bench_rows([("zebra_zero", "position")], calls=1, repeats=1)


@pytest.mark.parametrize(("robot_name", "task"), [("panda", "position"), ("ur5", "pose")])
def test_numpy_dls_anchor_is_the_dls_law(robot_name, task):
    robot = load_robot(robot_name)
    q, target, _, _, v = bench_inputs(robot, task)
    ctrl = DLSController(robot, task=task, posture_gain=0.0)
    ctrl.reset(q)
    assert_close(numpy_dls_tick(robot, task)(q, target, v), ctrl.step(q, target, v), rtol=1e-9)


@pytest.mark.parametrize("name", TIMED)
@pytest.mark.parametrize(("robot_name", "task"), ROWS)
def test_controllers_match_the_numpy_oracle_on_the_bench_input(name, robot_name, task):
    robot = load_robot(robot_name)
    q, target, R, p, v = bench_inputs(robot, task)
    ctrl = CONTROLLERS[name](robot, 1e-3, task=task)
    ctrl.reset(q)
    theta_prev = ctrl.theta.copy() if name == "filtered" else None
    u = ctrl.step(q, target, v)
    assert_close(u, reference_command(ctrl, q, p, R, v, theta_prev), rtol=1e-7)


@pytest.mark.parametrize("text", ["panda", "panda:orientation", ":pose", "panda:"])
def test_parse_row_rejects_malformed_rows(text):
    with pytest.raises(FilteredIKError, match="ROBOT:TASK"):
        parse_row(text)


def test_parse_row_accepts_paths_with_colons():
    assert parse_row("C:/arms/x.urdf:pose") == ("C:/arms/x.urdf", "pose")


def test_bench_main_rejects_bad_counts():
    with pytest.raises(FilteredIKError, match="calls and repeats"):
        bench.main(calls=0)


def test_transient_bytes_sees_allocations():
    assert bench.transient_bytes(lambda: np.zeros(10_000)) >= 80_000
