"""MujocoPlant: built from the Robot's URDF, kinematics = Pinocchio, torque limits, noise, latency,
the stability check of its servos (and that the check predicts real divergence)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numeric import assert_close

from filtered_ik.controllers import FilteredInverseController
from filtered_ik.errors import InvalidParameterError, NonFiniteError, PlantError, ShapeError, UnstableServoError
from filtered_ik.robot.bundled import load_robot
from filtered_ik.sim.io import csv_columns, load_npz, save_npz
from filtered_ik.sim.log import SimulationError
from filtered_ik.sim.runner import simulate
from filtered_ik.trajectories.base import circle

mujoco = pytest.importorskip("mujoco")
from filtered_ik.plant import mujoco as plant_module  # noqa: E402
from filtered_ik.plant.mujoco import MujocoPlant  # noqa: E402

DATA = Path(__file__).parent / "data" / "three_link_arm.urdf"
Q1 = np.array([0.3, 0.4, -0.5])


@pytest.fixture(scope="module")
def arm():
    return load_robot(str(DATA), tip="tool")


def _hold(plant, q0, ticks, u=None):
    plant.reset(np.asarray(q0, float), ticks)
    u = np.zeros(plant.robot.dof) if u is None else np.asarray(u, float)
    for _ in range(ticks):
        plant.apply(u)
    return plant.finish(ticks)


def _effort_urdf(tmp_path, joint, effort):
    text = DATA.read_text()
    start = text.index(f'<joint name="{joint}"')
    end = text.index("</joint>", start)
    block = text[start:end]
    i = block.index('effort="')
    j = block.index('"', i + 8)
    path = tmp_path / "arm.urdf"
    path.write_text(text[:start] + block[:i] + f'effort="{effort}' + block[j:] + text[end:])
    return load_robot(str(path), tip="tool")


@pytest.mark.parametrize("name", ["three_link", "panda"])
def test_kinematics_agree_with_pinocchio(arm, name):
    robot = arm if name == "three_link" else load_robot("panda")
    plant = MujocoPlant(robot, 1e-3)
    m, d = plant.model, plant.data
    assert m.nq == m.nv == robot.dof  # off-chain joints (finger, panda fingers) are locked
    rng = np.random.default_rng(1)
    tip = m.body(robot.tip).id
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    for _ in range(25):
        q = rng.uniform(lo, hi)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        pose = robot.pose(q)
        assert_close(d.xpos[tip], pose.translation, rtol=1e-9)
        assert_close(d.xmat[tip].reshape(3, 3), pose.rotation, rtol=1e-9)
    if name == "three_link":  # the locked finger sits where the reduced model puts it
        fid = robot.model.getFrameId("finger")
        data = robot.create_data()
        import pinocchio as pin

        pin.framesForwardKinematics(robot.model, data, q)
        assert_close(d.xpos[m.body("finger").id], data.oMf[fid].translation, rtol=1e-9)


def test_gravity_feedforward_holds_the_arm(arm):
    still = _hold(MujocoPlant(arm, 1e-3), Q1, 500)
    assert np.abs(still.q[-1] - Q1).max() < 1e-6
    sag = _hold(MujocoPlant(arm, 1e-3, feedforward=False), Q1, 500)
    assert np.abs(sag.q[-1] - Q1).max() > 1e-3
    free = _hold(MujocoPlant(arm, 1e-3, feedforward=False, gravity=False), Q1, 500)
    assert_close(free.q[-1], Q1, rtol=1e-9)  # nothing acts: q stays to rounding


def test_torque_limit_is_honoured(tmp_path):
    # stretched out horizontally the shoulder needs ≈ 4.2 N·m against gravity; give it 2 N·m
    weak = _effort_urdf(tmp_path, "shoulder", 2)
    tr = _hold(MujocoPlant(weak, 1e-3, faults=False), np.zeros(3), 300)  # (it faults: test_servo_faults)
    assert tr.effort[1] == 2.0
    assert np.abs(tr.tau[:, 1]).max() <= 2.0 * (1 + 1e-12)
    assert np.abs(tr.tau[:, 1]).max() == pytest.approx(2.0)
    assert tr.saturated.mean() > 0.9
    assert tr.q[-1, 1] < -0.05  # the arm sags (q2 about −y lifts it)
    unclipped = _hold(MujocoPlant(weak, 1e-3, torque_limits=False, faults=False), np.zeros(3), 300)
    assert np.abs(unclipped.tau[:, 1]).max() > 4.0 and not unclipped.saturated.any()
    assert np.abs(unclipped.q[-1]).max() < 1e-6


def test_velocity_servo_tracks_a_constant_speed(arm):
    tr = _hold(MujocoPlant(arm, 1e-3, interface="velocity"), Q1, 500, u=[0.2, -0.1, 0.15])
    np.testing.assert_allclose(tr.qd[-1], [0.2, -0.1, 0.15], atol=2e-3)
    servo = _hold(MujocoPlant(arm, 1e-3, interface="servo"), Q1, 500, u=[0.2, -0.1, 0.15])
    np.testing.assert_allclose(servo.q[-1], Q1 + 0.499 * np.array([0.2, -0.1, 0.15]), atol=1e-3)


def test_latency_and_noise_on_physics(arm):
    ticks, lat = 60, 4
    plant = MujocoPlant(arm, 1e-3, latency=lat, noise=1e-3, seed=3)
    plant.reset(Q1, ticks)
    given = 0.01 * np.sin(np.arange(ticks * 3, dtype=float)).reshape(ticks, 3)
    dev = []
    for k in range(ticks):
        dev.append(plant.measure() - plant.true_q())
        plant.apply(given[k])
    tr = plant.finish(ticks)
    assert np.array_equal(tr.u[:lat], np.zeros((lat, 3)))
    assert np.array_equal(tr.u[lat:], given[:-lat])
    assert 0.7e-3 < np.std(dev) < 1.3e-3


def test_unstable_velocity_servo_is_refused(arm):
    plant = MujocoPlant(arm, 1e-3, interface="velocity", kd=50.0, armature=0.0)  # elbow: kd/M ≈ 3000/s
    with pytest.raises(UnstableServoError, match="substeps"):
        plant.reset(Q1, 10)
    ctrl = FilteredInverseController(arm, 1e-3)
    with pytest.raises(UnstableServoError):
        simulate(arm, ctrl, circle(arm.fk(Q1), 0.02), Q1, 0.1, plant=plant)
    # the same gains with a finer physics step are accepted
    MujocoPlant(arm, 1e-3, interface="velocity", kd=50.0, armature=0.0, substeps=16).reset(Q1, 10)


def _critical_scale(plant):
    lo, hi = 1e-3, 1e3
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if plant.servo_stability(mid) < 1.0 else (lo, mid)
    return lo


@pytest.mark.filterwarnings("ignore:MuJoCo:RuntimeWarning")  # the diverging case, on purpose
@pytest.mark.parametrize("interface", ["velocity", "servo"])
def test_stability_criterion_predicts_divergence(arm, interface, monkeypatch):
    # the linear loop (no gravity, damping or torque clipping, which would bound it in a limit cycle)
    opts = {"gravity": False, "feedforward": False, "joint_damping": 0.0, "torque_limits": False}
    probe = MujocoPlant(arm, 1e-3, interface=interface, **opts)
    probe.reset(Q1, 1)
    s_crit = _critical_scale(probe)
    for factor, diverges in ((1.25, True), (0.8, False)):
        s = factor * s_crit
        kp = None if interface == "velocity" else s * probe.kp
        plant = MujocoPlant(arm, 1e-3, interface=interface, kp=kp, kd=s * probe.kd, **opts)
        if diverges:
            with pytest.raises(UnstableServoError):
                plant.reset(Q1, 1)
        monkeypatch.setattr(plant, "_check_stability", lambda margin: None)
        plant.reset(Q1, 400)
        plant.data.qvel[:] = 1e-4
        peak = 0.0
        try:
            for _ in range(400):
                plant.apply(np.zeros(3))
                peak = max(peak, float(np.abs(plant.data.qvel).max()))
        except Exception:
            peak = math.inf
        assert (peak > 1.0) == diverges, (factor, peak)


def test_instability_mid_run_stops_with_the_log_so_far(arm, monkeypatch):
    # checks every 0.1 s = 100 ticks; the stops off: this is the stability check's test (the real-arm
    # default's first tick toward the circle's start, 2 cm away, trips the torque-rate stop of this arm)
    plant = MujocoPlant(arm, 1e-3, faults=False)
    monkeypatch.setattr(plant, "servo_stability", lambda margin=None: 0.1 if plant._k < 150 else 5.0)
    ctrl = FilteredInverseController(arm, 1e-3)
    with pytest.raises(SimulationError, match=r"unstable at t = 0\.199 s") as info:
        simulate(arm, ctrl, circle(arm.fk(Q1), 0.02), Q1, 1.0, plant=plant)
    part = info.value.log
    # tick 199 ran and was applied (the plant stepped, then found itself unstable): it is kept
    assert part.partial and len(part) == 200 and len(part.physics) == 200
    assert np.isfinite(part.physics.tau).all()


def test_a_plant_needs_a_robot():
    with pytest.raises(InvalidParameterError, match="Robot"):
        MujocoPlant(str(DATA), 1e-3)


@pytest.mark.slow
def test_closed_loop_run_on_physics(arm, tmp_path):
    ctrl = FilteredInverseController(arm, 1e-3)
    traj = circle(arm.fk(Q1) - np.array([0.03, 0.0, 0.0]), 0.03, period=2.0)
    ideal = simulate(arm, ctrl, traj, Q1, 2.0)
    log = simulate(arm, ctrl, traj, Q1, 2.0, plant=MujocoPlant(arm, 1e-3, noise=1e-5, latency=1))
    s = log.summary()
    assert s.physics is not None and s.physics.plant == "mujoco (servo)"
    assert s.physics.true_rms_error < 2e-3 and s.physics.flail_time is None
    assert s.physics.peak_torque_ratio is not None and 0 < s.physics.peak_torque_ratio <= 1.0
    assert abs(s.physics.true_rms_error - ideal.summary().rms_error) < 2e-3
    assert "tau3" in csv_columns(log)
    back = load_npz(save_npz(log, tmp_path / "p.npz"))
    assert np.array_equal(back.physics.tau, log.physics.tau)
    assert back.summary().physics == s.physics
    assert any("torque" in line for line in s.lines())
    from filtered_ik.viz.viewer import export_html  # a plant run replays in the viewer

    html = export_html([log, ideal], tmp_path / "replay.html")
    assert html.stat().st_size > 10_000


def test_urdf_without_inertias_is_refused(tmp_path):
    text = DATA.read_text()
    while "<inertial>" in text:
        a = text.index("<inertial>")
        text = text[:a] + text[text.index("</inertial>") + len("</inertial>") :]
    path = tmp_path / "massless.urdf"
    path.write_text(text)
    robot = load_robot(str(path), tip="tool")
    with pytest.raises(PlantError, match="inertial"):
        MujocoPlant(robot, 1e-3)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"interface": "torque"},
        {"interface": "velocity", "kp": 10.0},
        {"substeps": 0},
        {"substeps": 2.5},
        {"stability_margin": 0.5},
        {"kd": -1.0},
        {"kd": [1.0, 2.0]},
        {"kd": "stiff"},
        {"kp": [1.0, math.nan, 1.0]},
        {"bandwidth": 0.0},
        {"armature": -1.0},
    ],
)
def test_bad_options_are_refused(arm, kwargs):
    with pytest.raises((InvalidParameterError, ShapeError, NonFiniteError, PlantError)):
        MujocoPlant(arm, 1e-3, **kwargs)


def test_missing_mujoco_says_how_to_install(arm, monkeypatch):
    monkeypatch.setattr(plant_module, "mujoco", None)
    with pytest.raises(PlantError, match=r"filtered-ik\[mujoco\]"):
        MujocoPlant(arm, 1e-3)


def test_a_run_stopped_at_its_first_tick_still_has_a_summary():
    """The UR5 wrist sweep starts 24.6 mm from the tip: the first command is a velocity step and
    the torque-rate stop ends the run at its first tick. The one-sample log's summary raised an
    IndexError (the period was read from t[1] even when the meta had dt)."""
    from filtered_ik.trajectories.scenarios import singular

    ur5 = load_robot("ur5")
    sc = singular(ur5, "pose")
    with pytest.raises(SimulationError, match="torque rate") as info:
        simulate(
            ur5,
            FilteredInverseController(ur5, 1e-3, task="pose"),
            sc.trajectory,
            sc.q0,
            1.0,
            plant=MujocoPlant(ur5, 1e-3),
        )
    part = info.value.log
    assert len(part) == 1
    s = part.summary()
    assert s.physics is not None and s.physics.chatter == 0.0
