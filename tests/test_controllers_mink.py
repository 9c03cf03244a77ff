"""mink's differential IK as a peer: the same task as the package's (FrameTask with gain λ·dt and a
target led by the feed-forward), mink's own limits, the MuJoCo model compiled from the same URDF."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mink")

from filtered_ik.controllers.mink_ik import MinkController
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import InvalidParameterError
from filtered_ik.robot.bundled import load_robot

OFF = {"position_limits": False, "velocity_limits": False, "posture_gain": 0.0}


@pytest.mark.parametrize("arm", ["panda", "ur5"])
def test_without_limits_it_is_the_least_squares_step_of_our_task(arm):
    """No limits, damping 1e-12: mink's QP min ½‖J Δq − α e‖² is solved by Δq = J⁺ α e, and the
    led target makes α e / dt = λ (p_d − p) + ṗ_d: the pseudoinverse command of Eq. (8)."""
    robot = load_robot(arm)
    q = robot.default_q0 + 0.05
    ctrl = MinkController(robot, 1e-3, **OFF)
    ctrl.reset(q)
    p = robot.fk(q)
    p_d = p + np.array([0.004, -0.003, 0.002])
    v_d = np.array([0.05, 0.02, -0.03])
    u = ctrl.step(q, p_d, v_d)
    J = robot.jacobian(q, "position")
    expected = np.linalg.pinv(J) @ (ctrl.lam * (p_d - p) + v_d)
    # (DAQP solves to ~1e-5 relative: the QP tolerance, not a different law)
    np.testing.assert_allclose(u, expected, rtol=1e-4, atol=1e-4 * np.abs(expected).max())


def test_pose_task_tracks_like_the_pseudoinverse():
    robot = load_robot("ur5")
    q = robot.default_q0.copy()
    ctrl = MinkController(robot, 1e-3, task="pose", **OFF)
    ctrl.reset(q)
    T = robot.pose(q)
    v_d = np.array([0.02, 0.0, 0.01, 0.0, 0.05, 0.0])
    u = ctrl.step(q, T.homogeneous, v_d)  # on the target: only the feed-forward
    expected = np.linalg.pinv(robot.jacobian(q, "pose")) @ v_d
    # the SE(3) log of the led target equals v_d/λ to first order in v_d/λ (1 cm, 0.01 rad here)
    np.testing.assert_allclose(u, expected, rtol=0.02, atol=0.02 * np.abs(expected).max())


def test_its_own_limits_bound_the_command():
    robot = load_robot("panda")
    q = robot.default_q0.copy()
    ctrl = MinkController(robot, 1e-3, posture_gain=0.0)  # real arm: mink's limits on by default
    assert ctrl.mink_position_limits and ctrl.mink_velocity_limits
    assert not ctrl.position_limits and not ctrl.velocity_limits  # ours off: mink enforces its own
    ctrl.reset(q)
    u = ctrl.step(q, robot.fk(q), np.array([3.0, 0.0, 0.0]))  # asks for far more than the limits
    assert (np.abs(u) <= robot.velocity_limit * (1 + 1e-6)).all()
    assert np.abs(u).max() > 0.5 * robot.velocity_limit.min()
    unbounded = MinkController(robot, 1e-3, **OFF)
    unbounded.reset(q)
    assert np.abs(unbounded.step(q, robot.fk(q), np.array([3.0, 0.0, 0.0]))).max() > robot.velocity_limit.max()
    assert REGISTRY["mink"].cls is MinkController and ctrl.config()["solver"] == "daqp"


def test_bad_options_are_refused():
    from filtered_ik.limits import VelocityLimit

    robot = load_robot("panda")
    with pytest.raises(InvalidParameterError):
        MinkController(robot, 1e-3, damping=-1.0)
    # our limit objects are accepted and enforced on the peer's command, as on every controller's
    ctrl = MinkController(robot, 1e-3, limits=[VelocityLimit(robot, scale=0.1)])
    q = robot.default_q0.copy()
    ctrl.reset(q)
    u = ctrl.step(q, robot.fk(q) + np.array([0.3, 0.0, 0.0]), np.zeros(3))
    assert np.all(np.abs(u) <= 0.1 * robot.velocity_limit * (1 + 1e-9))


def test_a_user_task_is_refused_not_tracked_as_mink_frame_task():
    """mink builds its own FrameTask from the target: a task with its own rows would silently be
    tracked as the built-in position task, so it is refused with what to use instead."""
    from filtered_ik.tasks import PositionTask

    class Swapped(PositionTask):
        name = "swapped"

        def rows(self, J):
            return J[[1, 0, 2]]

    class Renamed(PositionTask):  # only a new name: the built-in task, accepted
        name = "renamed"

    robot = load_robot("panda")
    with pytest.raises(InvalidParameterError, match=r"cannot follow the task 'swapped'.*pink, dls"):
        MinkController(robot, task=Swapped())
    assert MinkController(robot, task=Renamed()).m == 3


def test_a_lam_set_after_building_is_the_lam_used():
    """mink's FrameTask gain is α = λ·dt: a λ set after building must reach it (config() records
    it), as for every controller."""
    robot = load_robot("panda")
    q = robot.default_q0 + 0.05
    built = MinkController(robot, 1e-3, lam=10.0, lm_damping=0.5, **OFF)
    changed = MinkController(robot, 1e-3, **OFF)
    changed.lam, changed.lm_damping = 10.0, 0.5
    target = robot.fk(q) + np.array([0.004, -0.003, 0.002])
    for c in (built, changed):
        c.reset(q)
    ub, uc = built.step(q, target, np.zeros(3)), changed.step(q, target, np.zeros(3))
    np.testing.assert_allclose(uc, ub, rtol=1e-9, atol=1e-9 * np.abs(ub).max())
