"""MujocoRobot (filtered_ik.servo.mujoco_robot): the physics plant as a servo interface, lock-step
for determinism and against a clock; and the MuJoCo plant inside the robot process."""

from __future__ import annotations

import numpy as np
import pytest
from servo_helpers import DT, FakeClock, Run, drive, push_direction

import filtered_ik as fi
from filtered_ik.servo import Servo, ServoStatus, Twist, servo_limits

pytest.importorskip("mujoco")
from filtered_ik.servo.mujoco_robot import MujocoRobot

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("arm", ["panda", "ur5", "kinova"])
def test_push_out_on_the_physics_plant_keeps_the_limits_and_stops(arm):
    import filtered_ik as fi

    arm_robot = fi.load_robot(arm)
    robot = MujocoRobot(arm_robot, DT, clock=None)
    ctrl = fi.FilteredInverseController(arm_robot, DT, task="pose", limits=servo_limits(arm_robot))
    clock = FakeClock()
    servo = Servo(ctrl, robot, clock=clock)
    d = push_direction(arm_robot)
    measured = []

    def out_and_back(k, t):
        measured.append(np.abs(robot.read_state().dq))
        if k < 500:
            return Twist(np.r_[(0.3 if k < 300 else -0.3) * d, 0, 0, 0], stamp=t)
        return None

    run = drive(servo, clock, 500 + int((servo.timeout + servo.deceleration_time) / DT) + 60, out_and_back)
    assert ServoStatus.FAULT not in run.status and run.status[-1] is ServoStatus.STOPPED
    vmax = arm_robot.velocity_limit
    assert (np.abs(run.U) <= vmax * (1 + 1e-9)).all()  # commands within the URDF limits
    assert (np.array(measured) <= 1.1 * vmax).all()  # the physics follows them (servo overshoot < 10 %)
    dq = robot.read_state().dq  # the physics settles once the command is zero
    assert np.abs(dq).max() < 0.05 * vmax.max()
    assert np.linalg.norm(run.P[300] - run.P[0]) > 0.03  # it moved


def test_against_a_clock_the_physics_catches_up(panda):
    t = FakeClock()
    robot = MujocoRobot(panda, DT, clock=t)
    u = np.zeros(7)
    u[0] = 0.2
    t.t = 10 * DT + 1e-9
    robot.write_command(t.t, u)  # the held zero command over 9 periods, then one period of u
    s = robot.read_state()
    assert s.t == pytest.approx(10 * DT, rel=1e-9)
    assert robot.caught_up == 9
    assert 0.0 < s.q[0] - panda.default_q0[0] < 0.2 * DT  # servo lag: below the ideal step


def test_mujoco_in_the_robot_process(panda):
    from filtered_ik.servo.robot_process import RobotProcess

    with RobotProcess(panda, 0.01, plant="mujoco", command_timeout=2.0, state_timeout=2.0) as rp:
        ctrl = fi.DLSController(panda, 0.01, task="pose", limits=servo_limits(panda))
        servo = Servo(ctrl, rp)
        run = Run()
        import time

        for _ in range(50):
            servo.submit(Twist([0.03, 0, 0, 0, 0, 0]))
            run.status.append(servo.step_once())
            time.sleep(0.01)
        assert ServoStatus.FAULT not in run.status, servo.fault
        assert rp.read_state().fault == ""
        assert rp.settings()["plant"] == "mujoco"
