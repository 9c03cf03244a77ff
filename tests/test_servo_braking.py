"""BrakingLimit (filtered_ik.servo.braking): a joint driven at its bound stops there within the
acceleration limit, at any speed and period."""

from __future__ import annotations

import numpy as np
import pytest

from filtered_ik.limits import AccelerationLimit, PositionLimit, VelocityLimit, combine_bounds
from filtered_ik.servo.braking import BrakingLimit


@pytest.mark.slow
@pytest.mark.parametrize("dt", [1e-3, 4e-3, 1e-2])
@pytest.mark.parametrize("speed", [0.05, 0.5, 2.0])
def test_a_joint_pushed_at_its_bound_stops_there_within_the_acceleration(panda, dt, speed):
    a = 10.0
    limits = [PositionLimit(panda), BrakingLimit(panda, a), VelocityLimit(panda), AccelerationLimit(panda, a)]
    q = panda.default_q0.copy()
    q[3] = panda.upper[3] - 0.3
    u = np.zeros(7)
    want = np.zeros(7)
    want[3] = speed  # joint 4 toward its upper bound
    us = []
    for _ in range(int((0.3 / speed + 1.0) / dt)):
        lo, hi = combine_bounds(limits, q, u, dt)
        u = np.clip(want, lo, hi)
        us.append(u.copy())
        q = q + dt * u
    U = np.array(us)
    acc = np.abs(np.diff(U, axis=0, prepend=np.zeros((1, 7)))).max() / dt
    assert acc <= a * (1 + 1e-9)
    assert q[3] <= panda.upper[3] + 1e-12
    assert panda.upper[3] - q[3] < 1e-3 * (panda.upper[3] - panda.lower[3])  # it gets there


def test_outside_the_bounds_a_joint_may_only_come_back(panda):
    lim = BrakingLimit(panda, 10.0)
    q = panda.default_q0.copy()
    q[3] = panda.upper[3] + 0.1
    lo, hi = lim.bounds(q, np.zeros(7), 1e-3)
    assert hi[3] == 0.0 and lo[3] < 0.0


def test_continuous_joints_are_unbounded(kinova_robot):
    lim = BrakingLimit(kinova_robot, 10.0)
    lo, hi = lim.bounds(kinova_robot.default_q0, np.zeros(kinova_robot.dof), 1e-3)
    cont = kinova_robot.continuous
    assert cont.any() and np.isinf(hi[cont]).all() and np.isinf(lo[cont]).all()
    assert np.isfinite(hi[~cont]).all()


@pytest.fixture(scope="module")
def kinova_robot():
    import filtered_ik as fi

    return fi.load_robot("kinova")


@pytest.mark.slow
def test_the_servos_one_pass_box_is_the_generic_intersection(panda):
    """The servo's one-pass box (usual limits; compiled, and its numpy fallback) and the generic
    combine_bounds path (an extra, redundant limit forces it) send the same commands for the
    same random jogs."""
    import filtered_ik as fi
    from filtered_ik.servo import JointJog, KinematicRobot, Servo

    dt = 4e-3
    fast_limits = [PositionLimit(panda), VelocityLimit(panda), AccelerationLimit(panda, 10.0)]
    slow_limits = [*fast_limits, VelocityLimit(panda, scale=1.0)]
    servos = []
    for limits in (fast_limits, fast_limits, slow_limits):
        ctrl = fi.DLSController(panda, dt, task="pose", limits=limits)
        servos.append(Servo(ctrl, KinematicRobot(panda, dt), clock=lambda: 0.0))
    servos[1]._compiled_box = False  # the numpy one-pass path
    rng = np.random.default_rng(1)
    for k in range(400):
        dq = rng.uniform(-3, 3, 7) if k % 50 < 40 else np.full(7, 3.0)  # also into the bounds
        outs = []
        for servo in servos:
            servo.submit(JointJog(dq, stamp=0.0))
            servo.step_once(0.0)
            outs.append(servo.snapshot().u)
        np.testing.assert_allclose(outs[0], outs[2], rtol=1e-12, atol=1e-12 * 3.0)
        np.testing.assert_allclose(outs[1], outs[2], rtol=1e-12, atol=1e-12 * 3.0)
