"""A user's Task subclass works on every path: any name, its own rows and error, the same
command whether numba is installed or not (the compiled ticks only run the built-in tasks)."""

import math

import numpy as np
import pytest

from filtered_ik import load_robot
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import InvalidParameterError
from filtered_ik.sim.runner import simulate
from filtered_ik.tasks import PoseTask, PositionTask, Task, builtin_kernel_applies
from filtered_ik.trajectories.base import Trajectory


class HorizontalTask(PositionTask):
    """Track only x and y of the tip (m = 2): a user's task with its own name, rows and error."""

    name = "horizontal"
    m = 2

    def rows(self, J):
        return J[:2]

    def target(self, p_des):
        p = np.asarray(p_des, dtype=float)
        return np.array([p[0], p[1], 0.0]), None

    def error(self, position, rotation, p, R, out):
        out[0] = position[0] - p[0]
        out[1] = position[1] - p[1]
        return math.hypot(out[0], out[1]), 0.0


class ScaledRows(PositionTask):
    """Keeps the built-in name but weights the rows: must not be run by the built-in kernel."""

    def rows(self, J):
        return 2.0 * J[:3]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_only_unmodified_builtin_tasks_take_the_compiled_tick():
    assert builtin_kernel_applies(PositionTask()) and builtin_kernel_applies(PoseTask())
    assert not builtin_kernel_applies(HorizontalTask())
    assert not builtin_kernel_applies(ScaledRows())


@pytest.mark.parametrize("name", ["filtered", "dls", "pinv", "sdls", "nf", "dls-const"])
@pytest.mark.parametrize("task_cls", [HorizontalTask, ScaledRows])
def test_a_user_task_gives_the_same_command_on_both_paths(panda, name, task_cls):
    cls = REGISTRY[name].cls
    kw_fast = {"jit": True} if name == "filtered" else {}
    kw_slow = {"jit": False} if name == "filtered" else {}
    a = cls(panda, task=task_cls(), **kw_fast)
    b = cls(panda, task=task_cls(), **kw_slow)
    assert a.backend == "numpy" or name == "filtered"  # never the built-in kernel
    q = panda.default_q0.copy()
    target = panda.fk(q) + np.array([0.02, -0.01, 0.03])
    for c in (a, b):
        c.reset(q)
    v = np.zeros(task_cls.m)
    for _ in range(3):
        ua, ub = a.step(q, target, v), b.step(q, target, v)
        np.testing.assert_allclose(ua, ub, rtol=1e-9, atol=1e-9 * np.abs(ub).max())
        q = q + 1e-3 * ua


def test_the_user_rows_are_the_ones_inverted(panda):
    """DLS far from singularities: K u = v for the task's own K (2 rows), not the built-in 3."""
    ctrl = REGISTRY["dls"].cls(panda, task=HorizontalTask(), posture_gain=0.0)
    q = panda.default_q0.copy()
    ctrl.reset(q)
    target = panda.fk(q) + np.array([0.01, 0.02, 0.5])
    u = ctrl.step(q, target, np.zeros(2))
    K = panda.jacobian(q, HorizontalTask())
    assert K.shape == (2, panda.dof)
    np.testing.assert_allclose(K @ u, 5.0 * np.array([0.01, 0.02]), rtol=1e-9)


@pytest.mark.slow
def test_a_user_task_tracks_in_a_simulation(panda):
    class Still(Trajectory):
        duration = 2.0

        def __init__(self, p):
            self.p = p

        def position(self, t):
            return np.broadcast_to(self.p, (np.size(t), 3)).copy()

        def velocity(self, t):
            return np.zeros((np.size(t), 3))

    ctrl = REGISTRY["filtered"].cls(panda, task=HorizontalTask())
    goal = panda.fk(panda.default_q0) + np.array([0.05, -0.04, 0.0])
    log = simulate(ctrl, Still(goal))
    xy = log.p[-1, :2]
    assert np.linalg.norm(xy - goal[:2]) < 1e-3 * np.linalg.norm(goal[:2])


def test_a_task_without_a_valid_dimension_is_refused(panda):
    class NoRows(Task):
        name = "bad"
        m = 0

        def target(self, p_des):
            return np.zeros(3), None

        def error(self, position, rotation, p, R, out):
            return 0.0, 0.0

    with pytest.raises(InvalidParameterError, match="m"):
        REGISTRY["dls"].cls(panda, task=NoRows())


class HeightTask(Task):
    """One row: the tip's height z only (m = 1)."""

    name = "height"
    m = 1

    def rows(self, J):
        return J[2:3]

    def target(self, p_des):
        return np.asarray(p_des, dtype=float).reshape(3), None

    def error(self, position, rotation, p, R, out):
        out[0] = position[2] - p[2]
        return abs(out[0]), 0.0


@pytest.mark.parametrize("name", [n for n in REGISTRY if n not in ("mink", "drake")])
def test_a_one_row_task_runs_on_every_controller_that_inverts_k(panda, name):
    """m = 1 (K is 1×n): each controller gives a finite command that moves the tip up, K u > 0
    (the thin SVD's factors used to come back 1-D and break every SVD-based inverse)."""
    if name == "pink":
        pytest.importorskip("pink")
    if name == "jparse":
        pytest.importorskip("jparse_robotics")
    ctrl = REGISTRY[name].cls(panda, task=HeightTask(), limits=[], posture_gain=0.0)
    q = panda.default_q0.copy()
    ctrl.reset(q)
    u = ctrl.step(q, panda.fk(q) + np.array([0.0, 0.0, 0.02]), np.zeros(1))
    assert u.shape == (panda.dof,) and np.isfinite(u).all()
    assert float(panda.jacobian(q, HeightTask())[0] @ u) > 0.0


def test_task_rows_of_the_wrong_shape_are_refused_when_built(panda):
    """rows() giving 2 rows for a declared m = 3: one error at construction naming the task (it
    was a matmul broadcasting error in DLS and a misleading non-finite command in the filter)."""

    class TwoRowsOfThree(PositionTask):
        name = "two-of-three"

        def rows(self, J):
            return J[:2]

    for name in ("dls", "filtered", "pink"):
        if name == "pink":
            pytest.importorskip("pink")
        with pytest.raises(
            InvalidParameterError, match=r"'two-of-three'.*rows\(J\) must give.*got shape \(2, 7\)"
        ):
            REGISTRY[name].cls(panda, task=TwoRowsOfThree())


def test_a_method_set_on_the_object_also_leaves_the_built_in_kernel(panda):
    """task.rows = f on a PositionTask object: the Python tick calls f, so the compiled tick
    (which hard-codes the built-in rows) must not run it; both paths give the same command."""
    task = PositionTask()
    task.rows = lambda J: 2.0 * J[:3]
    assert not builtin_kernel_applies(task)
    fast = REGISTRY["dls"].cls(panda, task=task)
    assert fast.backend == "numpy"
    q = panda.default_q0.copy()
    fast.reset(q)
    target = panda.fk(q) + np.array([0.02, -0.01, 0.03])
    u = fast.step(q, target, np.zeros(3))
    K = 2.0 * panda.jacobian(q)
    np.testing.assert_allclose(K @ u, 5.0 * (target - panda.fk(q)), rtol=1e-6)
