"""Plant metrics: chatter, flail detection, and the inverse-dynamics torque check (RNEA)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numeric import assert_close

from filtered_ik.robot.bundled import load_robot
from filtered_ik.sim.log import SimulationLog
from filtered_ik.sim.plant_metrics import RequiredTorque, chatter, flail_mask, following_error, required_torque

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


def test_flail_is_a_following_error_or_a_runaway():
    dt, n = 1e-3, 1000
    t = np.arange(n) * dt
    vlim = np.array([2.0, 2.0])
    q = np.zeros((n, 2))
    u = np.zeros((n, 2))
    u[:, 0] = 0.5  # commanded 0.5 rad/s, the arm does not move: q_c − q = 0.5 t
    lag = flail_mask(q, np.zeros((n, 2)), u, dt, vlim)
    assert np.array_equal(lag, 0.5 * t > 0.2 + 1e-12)  # from t ≈ 0.4 s
    follows = np.vstack([np.zeros((1, 2)), np.cumsum(u[:-1] * dt, axis=0)])  # q = q_c: no lag
    assert not flail_mask(follows, u, u, dt, vlim).any()
    fast = np.zeros((n, 2))
    fast[600:, 1] = 2.5  # measured 1.25 × the limit
    none = np.zeros((n, 2))
    assert np.array_equal(flail_mask(none, fast, none, dt, vlim), t >= 0.6 - 1e-12)
    assert not flail_mask(none, fast, none, dt, np.full(2, np.inf)).any()  # no URDF limits
    rot = np.where(t > 0.5, 2.5, 0.1)
    assert np.array_equal(flail_mask(none, none, none, dt, vlim, rot), t > 0.5)  # pose task upside down


# -- the flail detector on labelled physics runs ------------------------------------------------
def _physics_run(robot, ctrl, traj, q0, duration, **plant_options):
    pytest.importorskip("mujoco")
    from filtered_ik.plant.mujoco import MujocoPlant
    from filtered_ik.sim.runner import simulate

    return simulate(robot, ctrl, traj, q0, duration, plant=MujocoPlant(robot, 1e-3, **plant_options))


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["panda", "kinova"])
def test_flail_is_silent_on_normal_tracking(arm):
    """The filtered inverse with the real-arm limits on tracks the stretch (reach 10 % beyond
    full stretch and back): no flail, with the stops off so the whole run is seen."""
    from filtered_ik.controllers import FilteredInverseController
    from filtered_ik.experiments.benchmark import scenarios

    sc = scenarios.build(f"{arm}:stretch")
    ctrl = FilteredInverseController(sc.robot, 1e-3)
    log = _physics_run(sc.robot, ctrl, sc.trajectory, sc.q0, sc.duration, faults=False)
    ph = log.summary().physics
    assert not log.partial and ph.flail_time is None and ph.flail_share == 0.0
    assert ph.true_final_error < 0.02  # it came back onto the path


@pytest.mark.slow
def test_flail_fires_on_a_lift_that_cannot_hold_its_weight(tmp_path):
    from filtered_ik.controllers import FilteredInverseController
    from filtered_ik.trajectories.base import Line

    data = Path(__file__).parent / "data" / "three_link_arm.urdf"
    text = data.read_text()  # the shoulder gets 2 N·m; holding the stretched arm needs ≈ 4.2 N·m
    start = text.index('<joint name="shoulder"')
    i = text.index('effort="', start)
    j = text.index('"', i + 8)
    (tmp_path / "weak.urdf").write_text(text[:i] + 'effort="2' + text[j:])
    weak = load_robot(str(tmp_path / "weak.urdf"), tip="tool")
    q0 = np.array([0.0, 0.2, -0.4])  # near the horizontal stretch, off its singularity
    p0 = weak.fk(q0)
    lift = Line(p0, p0 + np.array([0.0, 0.0, 0.05]), duration=1.0)
    log = _physics_run(weak, FilteredInverseController(weak, 1e-3), lift, q0, 3.0, faults=False)
    ph = log.summary(settle_time=0.5).physics
    assert ph.saturated_share > 0.5 and ph.true_final_error > 0.05  # it sags instead of lifting
    assert ph.flail_time is not None and ph.flail_time == pytest.approx(0.5, abs=2e-3)
    assert following_error(log.physics.q, log.physics.u, 1e-3).max() > 0.2


@pytest.mark.slow
def test_flail_fires_on_a_runaway_windup():
    """DLS without limits on the Panda stretch, anti-windup and stops off: q_ref runs radians
    ahead and the arm whips far above its speed limit."""
    from filtered_ik.controllers import DLSController
    from filtered_ik.experiments.benchmark import scenarios

    sc = scenarios.build("panda:stretch")
    ctrl = DLSController(sc.robot, 1e-3, position_limits=False, velocity_limits=False)
    log = _physics_run(sc.robot, ctrl, sc.trajectory, sc.q0, sc.duration, faults=False, anti_windup=False)
    ph = log.summary().physics
    assert ph.peak_true_joint_speed > 5 * sc.robot.velocity_limit.max()
    assert ph.flail_time is not None and 2.0 <= ph.flail_time < 4.0
