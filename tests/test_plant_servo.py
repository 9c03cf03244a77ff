"""The MuJoCo plant's joint servo as a real arm's: anti-windup and the safety stops (following
error, joint speed, torque rate) that end a run as a fault with its time, joint and cause."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from filtered_ik.controllers import DLSController
from filtered_ik.errors import InvalidParameterError, PlantError, ServoFaultError
from filtered_ik.robot.bundled import load_robot
from filtered_ik.sim.log import SimulationError
from filtered_ik.sim.runner import simulate

pytest.importorskip("mujoco")
from filtered_ik.plant.mujoco import MujocoPlant

DATA = Path(__file__).parent / "data" / "three_link_arm.urdf"
Q1 = np.array([0.3, 0.4, -0.5])


@pytest.fixture(scope="module")
def arm():
    return load_robot(str(DATA), tip="tool")


def _weak(tmp_path, joint="shoulder", effort=2.0):
    text = DATA.read_text()
    start = text.index(f'<joint name="{joint}"')
    i = text.index('effort="', start)
    j = text.index('"', i + 8)
    path = tmp_path / "weak.urdf"
    path.write_text(text[:i] + f'effort="{effort}' + text[j:])
    return load_robot(str(path), tip="tool")


def _drive(plant, q0, ticks, u):
    """Apply u (n,) or (ticks, n); return (trace, fault or None, measured following errors)."""
    plant.reset(np.asarray(q0, float), ticks)
    U = np.broadcast_to(np.asarray(u, float), (ticks, plant.robot.dof))
    fault, k = None, 0
    try:
        for k in range(ticks):
            plant.apply(U[k])
        k = ticks
    except ServoFaultError as exc:
        fault = exc
    return plant.finish(k), fault


def test_anti_windup_keeps_the_reference_near_the_arm(tmp_path):
    # the shoulder (2 N·m) cannot lift the stretched arm (it needs ≈ 4.2 N·m): the command asks it to
    weak = _weak(tmp_path)
    u = np.array([0.0, 0.5, 0.0])  # q2 about −y: positive lifts, the arm sags to q2 < 0
    on = MujocoPlant(weak, 1e-3, faults=False)
    _drive(on, np.zeros(3), 1000, u)
    assert on.max_windup <= on.windup_window * (1 + 1e-9)
    np.testing.assert_array_less(np.abs(on.data.act - on.data.qpos), on.windup_window * (1 + 1e-9))
    off = MujocoPlant(weak, 1e-3, faults=False, anti_windup=False)
    _drive(off, np.zeros(3), 1000, u)
    assert np.abs(off.data.act - off.data.qpos).max() > 0.4  # q_ref ran 0.5 rad/s × 1 s ahead
    assert off.max_windup == 0.0  # (only measured with anti-windup)
    # the commanded position q_c integrates u regardless: the following error shows the lag
    assert on.max_following_error > 0.4 and off.max_following_error > 0.4


def test_conditional_integration_holds_the_reference_while_saturated(tmp_path):
    weak = _weak(tmp_path)
    plant = MujocoPlant(weak, 1e-3, faults=False, windup_window=10.0)  # the window out of the way
    tr, _ = _drive(plant, np.zeros(3), 500, [0.0, 0.5, 0.0])
    assert tr.saturated.mean() > 0.9
    # the saturated shoulder's q_ref did not integrate the command (it would be at +0.25 rad)
    assert abs(plant.data.act[1]) < 0.05 * 0.25


def test_following_error_stop(tmp_path):
    weak = _weak(tmp_path)  # holding still, the arm sags: |q_c − q| = |q0 − q| grows
    free, none = _drive(MujocoPlant(weak, 1e-3, faults=False), np.zeros(3), 800, np.zeros(3))
    assert none is None
    first = int(np.argmax(np.abs(free.q[:, 1]) > 0.2))  # row k holds q at t_k
    assert first > 0
    _, fault = _drive(MujocoPlant(weak, 1e-3, faults=True), np.zeros(3), 800, np.zeros(3))
    assert fault is not None and fault.cause == "following error" and fault.joint == "shoulder"
    assert abs(fault.time - first * 1e-3) <= 1.5e-3
    assert fault.value > 0.2 and fault.limit == 0.2
    assert fault.stop_reason == f"fault: following error on joint shoulder at t = {fault.time:.3f} s"
    # widened, the same sag runs longer before it stops
    wide = MujocoPlant(weak, 1e-3, faults=True, following_error_limit=0.4)
    _, later = _drive(wide, np.zeros(3), 800, np.zeros(3))
    assert later is not None and later.time > fault.time + 0.01


def test_joint_speed_stop(arm):
    # the velocity servo without torque limits follows a command of 1.5 × the 4 rad/s limit
    u = np.array([0.0, 0.0, 6.0])
    opts = {"interface": "velocity", "torque_limits": False, "gravity": False}
    free, _ = _drive(MujocoPlant(arm, 1e-3, faults=False, **opts), Q1, 300, u)
    first = int(np.argmax(np.abs(free.qd[:, 2]) > 1.2 * 4.0))
    assert first > 0 and np.abs(free.qd[:, 2]).max() > 5.5
    _, fault = _drive(MujocoPlant(arm, 1e-3, faults=True, torque_rate_limit=math.inf, **opts), Q1, 300, u)
    assert fault is not None and (fault.cause, fault.joint) == ("joint speed", "elbow")
    assert abs(fault.time - first * 1e-3) <= 1.5e-3 and fault.limit == pytest.approx(4.8)
    # 1.4 × the limit is allowed with the factor widened to 1.6
    _, ok = _drive(
        MujocoPlant(arm, 1e-3, faults=True, torque_rate_limit=math.inf, speed_limit_factor=1.6, **opts),
        Q1,
        300,
        u * 1.4 / 1.5,
    )
    assert ok is None


def test_torque_rate_stop(arm):
    # bang-bang: the elbow's command flips between ±3 rad/s every 5 ms; its torque swings between
    # the ±3 N·m limits, a 6 N·m step in one 1 ms physics step (the stop: 1000/s × 3 N·m × 1 ms)
    u = np.zeros((60, 3))
    u[20:, 2] = 3.0 * np.where((np.arange(40) // 5) % 2 == 0, 1.0, -1.0)
    free, _ = _drive(MujocoPlant(arm, 1e-3, faults=False), Q1, 60, u)
    jump = np.abs(np.diff(free.tau[:, 2]))
    first = int(np.argmax(jump > 3.0)) + 1  # row k: the torque over [t_k, t_k + dt]
    assert first > 20
    tr, fault = _drive(MujocoPlant(arm, 1e-3, faults=True), Q1, 60, u)
    assert fault is not None and (fault.cause, fault.joint) == ("torque rate", "elbow")
    assert fault.time == pytest.approx((first + 1) * 1e-3)  # the end of the physics step that jumped
    assert fault.limit == pytest.approx(1000.0 * 3.0)  # N·m/s: rate × effort
    assert fault.value == pytest.approx(jump[first - 1] / 1e-3)
    assert len(tr) == first
    # a slow ramp to the same speed does not trip it
    ramp = np.zeros((400, 3))
    ramp[:, 2] = np.linspace(0.0, 3.0, 400)
    _, none = _drive(MujocoPlant(arm, 1e-3, faults=True), Q1, 400, ramp)
    assert none is None


def test_faults_default_on_for_real_arms_only():
    assert MujocoPlant(load_robot("panda"), 1e-3).faults
    assert not MujocoPlant(load_robot("zebra_zero"), 1e-3).faults
    s = MujocoPlant(load_robot("panda"), 1e-3, speed_limit_factor=math.inf).settings()
    assert s["faults"] and s["anti_windup"] and s["speed_limit_factor"] == math.inf


def test_fault_error_is_a_plant_error_and_pickles():
    exc = ServoFaultError(1.25, "j4", "joint speed", 9.0, 2.6, "hint")
    assert isinstance(exc, PlantError)
    back = pickle.loads(pickle.dumps(exc))
    assert (back.time, back.joint, back.cause, back.value, back.limit) == (1.25, "j4", "joint speed", 9.0, 2.6)
    assert str(back) == str(exc) and str(exc).startswith("fault: joint speed on joint j4 at t = 1.250 s")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"following_error_limit": 0.0},
        {"following_error_limit": -1.0},
        {"speed_limit_factor": math.nan},
        {"torque_rate_limit": "fast"},
        {"torque_rate_limit": True},
        {"windup_window": 0.0},
        {"effort_scale": 0.0},
    ],
)
def test_bad_stop_limits_are_refused(arm, kwargs):
    with pytest.raises(InvalidParameterError, match="must be"):
        MujocoPlant(arm, 1e-3, **kwargs)


@pytest.mark.slow
def test_saturated_stretch_faults_instead_of_flailing():
    """The judge's case: Panda stretch, DLS with its limits off, torque limits tightened to half
    the URDF effort. With the stops (default) it faults cleanly; without, it runs far above its
    speed limit."""
    from filtered_ik.experiments.benchmark import scenarios

    sc = scenarios.build("panda:stretch")
    robot = sc.robot
    vlim = robot.velocity_limit

    def run(**opts):
        ctrl = DLSController(robot, 1e-3, position_limits=False, velocity_limits=False)
        plant = MujocoPlant(robot, 1e-3, effort_scale=0.5, **opts)
        return simulate(robot, ctrl, sc.trajectory, sc.q0, sc.duration, plant=plant)

    with pytest.raises(SimulationError) as info:
        run()
    log = info.value.log
    assert log.partial and log.stop_reason.startswith("fault: ")
    assert " on joint panda_joint" in log.stop_reason and log.stop_reason.endswith(" s")
    t_fault = float(log.stop_reason.rsplit("t = ", 1)[1].split()[0])
    assert abs(t_fault - len(log) * 1e-3) <= 1e-3 + 1e-9  # the log ends at the fault
    speed = np.abs(log.physics.qd) / vlim
    assert speed.max() <= 1.2 * 1.05  # stopped within one tick of crossing 1.2 × the limit
    assert np.abs(log.physics.tau).max() <= 0.5 * 87.0 + 1e-9  # the halved Panda limits clip
    free = run(faults=False, anti_windup=False)
    assert (np.abs(free.physics.qd) / vlim).max() > 5.0
    assert free.physics.saturated.mean() > 0.3
