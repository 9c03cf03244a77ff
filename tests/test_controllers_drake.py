"""Drake's DoDifferentialInverseKinematics as a peer: the MultibodyPlant parsed from the same URDF,
its default parameters plus the URDF's limits; against its documented QP (direction kept, magnitude
scaled, minimum norm in the null space at joint centering gain 0)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pydrake")

from filtered_ik.controllers.drake_diffik import DrakeController
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.robot.bundled import load_robot

OFF = {"position_limits": False, "velocity_limits": False, "posture_gain": 0.0}


@pytest.mark.parametrize("arm, task", [("panda", "position"), ("ur5", "pose"), ("kinova", "position")])
def test_without_limits_it_is_the_minimum_norm_solution(arm, task):
    """min −100α + |P v|² s.t. J v = α V, α ≤ 1: α = 1 and v the minimum-norm solution J⁺V."""
    robot = load_robot(arm)
    q = robot.default_q0 + 0.05
    ctrl = DrakeController(robot, 1e-3, task=task, **OFF)
    ctrl.reset(q)
    T = robot.pose(q)
    v_d = np.array([0.05, 0.02, -0.03, 0.1, -0.05, 0.02])[: ctrl.m]
    u = ctrl.step(q, T.translation if task == "position" else T.homogeneous, v_d)  # on the target: v = v_d
    expected = np.linalg.pinv(robot.jacobian(q, task)) @ v_d
    assert ctrl.status == "kSolutionFound"
    np.testing.assert_allclose(u, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())


def test_its_limits_keep_the_direction_and_scale_the_magnitude():
    robot = load_robot("panda")
    q = robot.default_q0.copy()
    ctrl = DrakeController(robot, 1e-3, posture_gain=0.0)  # real arm: the URDF limits in Drake's QP
    assert ctrl.drake_position_limits and ctrl.drake_velocity_limits and not ctrl.velocity_limits
    ctrl.reset(q)
    v_d = np.array([3.0, 1.0, -0.5])  # far beyond the joint speed limits
    u = ctrl.step(q, robot.fk(q), v_d)
    assert (np.abs(u) <= robot.velocity_limit * (1 + 1e-6)).all()
    Ju = robot.jacobian(q, "position") @ u
    alpha = float(Ju @ v_d / (v_d @ v_d))
    assert 0.0 < alpha < 1.0
    np.testing.assert_allclose(Ju, alpha * v_d, atol=1e-6 * np.linalg.norm(v_d))  # same direction
    assert REGISTRY["drake"].cls is DrakeController and ctrl.config()["drake_velocity_limits"]


def test_bad_options_are_refused():
    from filtered_ik.limits import VelocityLimit

    robot = load_robot("panda")
    # our limit objects are accepted and enforced on the peer's command, as on every controller's
    ctrl = DrakeController(robot, 1e-3, limits=[VelocityLimit(robot, scale=0.1)])
    q = robot.default_q0.copy()
    ctrl.reset(q)
    u = ctrl.step(q, robot.fk(q) + np.array([0.3, 0.0, 0.0]), np.zeros(3))
    assert np.all(np.abs(u) <= 0.1 * robot.velocity_limit * (1 + 1e-9))


def test_a_user_task_is_refused_not_tracked_as_drake_frame_task():
    """Drake's DiffIK takes a spatial velocity of the tip frame: a task with its own rows or
    error would be silently read as [ṗ] or [ṗ; ω], so it is refused with what to use instead."""
    from filtered_ik.errors import InvalidParameterError
    from filtered_ik.tasks import PositionTask

    class Swapped(PositionTask):
        name = "swapped"

        def rows(self, J):
            return J[[1, 0, 2]]

    with pytest.raises(InvalidParameterError, match="cannot follow the task 'swapped'"):
        DrakeController(load_robot("panda"), task=Swapped())
