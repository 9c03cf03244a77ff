"""The Pink QP adapter: same task velocity and Jacobian, Pink's QP (quadprog) and limits."""

import numpy as np
import pytest

pytest.importorskip("pink")
pytest.importorskip("quadprog")

from numeric import assert_close

from filtered_ik.controllers.pink_qp import PinkController
from filtered_ik.errors import InvalidParameterError


def test_without_limits_it_is_the_least_squares_solution(zebra):
    ctrl = PinkController(zebra, limits=False)
    q = np.array([0.2, 1.0, -2.0])
    ctrl.reset(q)
    target = zebra.fk(q) + np.array([0.01, -0.005, 0.002])
    u = ctrl.step(q, target, np.zeros(3))
    K = zebra.jacobian(q)
    assert_close(u, np.linalg.solve(K, 5.0 * (target - zebra.fk(q))), rtol=1e-6)  # QP solver tolerance


def test_limits_keep_the_next_configuration_inside(zebra):
    ctrl = PinkController(zebra, dt=1e-2)
    q = np.array([0.0, 1.0, zebra.upper[2] - 1e-3])  # joint 3 just below its upper limit
    ctrl.reset(q)
    K = zebra.jacobian(q)
    push = K @ np.array([0.0, 0.0, 1.0])  # a task motion that needs joint 3 to go up
    u = ctrl.step(q, zebra.fk(q) + 0.05 * push, np.zeros(3))
    assert q[2] + 1e-2 * u[2] <= zebra.upper[2] + 1e-9 * abs(zebra.upper[2])
    free = PinkController(zebra, dt=1e-2, limits=False)
    free.reset(q)
    assert q[2] + 1e-2 * free.step(q, zebra.fk(q) + 0.05 * push, np.zeros(3))[2] > zebra.upper[2]


def test_rejects_bad_damping(zebra):
    with pytest.raises(InvalidParameterError):
        PinkController(zebra, damping=-1.0)


def test_pink_limits_set_after_building_is_what_pink_solves_with():
    """pink_limits = False after building: Pink's QP runs without its own limits, as a controller
    built with pink_limits=False (the choice was fixed at construction while config() recorded
    the new one)."""
    from filtered_ik import load_robot
    from filtered_ik.controllers.registry import REGISTRY

    robot = load_robot("panda")
    q = np.clip(robot.upper - 1e-4, robot.lower, robot.upper)  # at the upper limits: Pink's own bind
    built = REGISTRY["pink"].cls(robot, pink_limits=False, posture_gain=0.0)
    changed = REGISTRY["pink"].cls(robot, posture_gain=0.0)
    changed.pink_limits = False
    target = robot.fk(q) + np.array([0.05, 0.05, 0.05])
    for c in (built, changed):
        c.reset()
    ub, uc = built.step(q, target, np.zeros(3)), changed.step(q, target, np.zeros(3))
    np.testing.assert_allclose(uc, ub, rtol=1e-9, atol=1e-9 * np.abs(ub).max())
    assert changed.config()["pink_limits"] is False
