"""Plant metrics: chatter, flail detection, and the inverse-dynamics torque check (RNEA)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numeric import assert_close

from filtered_ik.robot.bundled import load_robot
from filtered_ik.sim.log import SimulationLog
from filtered_ik.sim.plant_metrics import RequiredTorque, chatter, flail_mask, required_torque

ARM = Path(__file__).parent / "data" / "three_link_arm.urdf"
G = 9.81


def _static_log(robot, q: np.ndarray, steps: int = 3001, dt: float = 1e-3) -> SimulationLog:
    n = robot.dof
    z = np.zeros(steps)
    return SimulationLog(
        t=np.arange(steps) * dt, q=np.tile(q, (steps, 1)), dq=np.zeros((steps, n)), p=np.zeros((steps, 3)),
        p_des=np.zeros((steps, 3)), error=z, rot_error=z, manipulability=z,
        position_limited=z.astype(bool), velocity_limited=z.astype(bool), meta={"dt": dt},
    )  # fmt: skip


def test_required_torque_of_a_held_pose_is_the_gravity_torque():
    robot = load_robot(str(ARM), tip="tool")
    rt = required_torque(robot, _static_log(robot, np.zeros(3)))
    # stretched out horizontally: shoulder carries upper (1 kg at 0.15 m), fore (0.6 kg at
    # 0.425 m) and the locked finger (0.05 kg at 0.5 m); the elbow fore and finger, about an
    # axis the URDF tilts by roll 0.1 rad
    shoulder = G * (1.0 * 0.15 + 0.6 * 0.425 + 0.05 * 0.5)
    elbow = G * (0.6 * 0.125 + 0.05 * 0.2) * math.cos(0.1)
    assert_close(rt.peak, [0.0, shoulder, elbow], rtol=1e-9)
    assert rt.effort == (10.0, 8.0, 3.0)
    assert rt.ratio == pytest.approx(max(shoulder / 8.0, elbow / 3.0))
    assert RequiredTorque.from_meta(rt.to_meta()) == rt


def test_required_torque_includes_inertia():
    robot = load_robot(str(ARM), tip="tool")
    log = _static_log(robot, np.zeros(3))
    log.dq[:, 0] = 0.5 * np.sin(2 * math.pi * log.t)  # yaw back and forth: τ₁ = I_zz(q) q̈₁
    rt = required_torque(robot, log)
    import pinocchio as pin

    izz = pin.crba(robot.model, robot.model.createData(), np.zeros(3))[0, 0]
    assert rt.peak[0] == pytest.approx(izz * 0.5 * 2 * math.pi, rel=1e-3)


def test_required_torque_guards():
    robot = load_robot("zebra_zero")
    short = _static_log(robot, np.zeros(3), steps=1)
    assert required_torque(robot, short).ratio is None
    assert "fewer than 2" in required_torque(robot, short).note


def test_chatter_counts_sign_flips_per_second():
    dt = 1e-3
    t = np.arange(2001) * dt
    dq = np.stack(
        [np.sin(2 * math.pi * 3.0 * t + 0.1), np.zeros_like(t), np.sign(np.sin(2 * math.pi * 50 * t))], 1
    )
    c = chatter(dq, dt)
    assert c[0] == pytest.approx(6.0, abs=0.5)  # two flips per period
    assert c[1] == 0.0  # below the dead band
    assert c[2] == pytest.approx(100.0, abs=1.0)


def test_flail_is_a_saturated_arm_moving_away_from_the_target():
    dt, n = 1e-3, 1000
    t = np.arange(n) * dt
    sat = np.ones(n, bool)
    still = np.zeros((n, 3))
    away = np.zeros((n, 3))
    away[:, 0] = 0.5 * t  # the target moving at 0.5 m/s
    growing = 0.02 + 0.5 * t
    assert flail_mask(t, growing, None, sat, still)[200:].all()  # error grows, target still
    assert not flail_mask(t, growing, None, sat, away).any()  # target out of reach, moving away
    assert not flail_mask(t, growing, None, ~sat, still).any()  # not saturated
    assert not flail_mask(t, np.full(n, 0.05), None, sat, still).any()  # large but not growing
    rot = np.where(t > 0.5, 2.5, 0.1)
    assert np.array_equal(flail_mask(t, np.zeros(n), rot, ~sat, still), t > 0.5)  # pose task upside down
