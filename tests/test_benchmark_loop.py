"""The benchmark loop: delay shifts the command, noise is seeded, errors at the true q."""

import math

import numpy as np
from numeric import assert_close

from filtered_ik.controllers.pinv import PseudoInverseController
from filtered_ik.experiments.benchmark import scenarios
from filtered_ik.experiments.benchmark.loop import run_loop
from filtered_ik.sim.runner import simulate

PARAMS = (("period", 1.0), ("cycles", 0.25))


def _sc():
    return scenarios.build("ur5:wrist-pass", None, PARAMS)


def test_clean_run_matches_simulate():
    sc = _sc()
    trace = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc)
    log = simulate(
        sc.robot, PseudoInverseController(sc.robot, 1e-3, task="pose"), sc.trajectory, sc.q0, sc.duration
    )
    assert_close(trace.q, log.q, rtol=1e-9)
    # the error is a difference of positions: its rounding scales with the tip's distance
    assert_close(trace.error, log.error, rtol=1e-9, scale=np.linalg.norm(sc.robot.fk(sc.q0)))
    assert trace.stop_reason == ""


def test_delay_applies_the_command_late():
    sc = _sc()
    ref = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc)
    late = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, delay=3)
    assert np.all(late.u[:3] == 0.0)
    # the first command (computed at q0, same in both runs) arrives 3 ticks later
    assert_close(late.u[3], ref.u[0], rtol=1e-12)
    assert not np.allclose(late.q[10:], ref.q[10:])


def test_noise_is_seeded_and_errors_use_the_true_configuration():
    sc = _sc()
    a = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, noise=1e-3, seed=4)
    b = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, noise=1e-3, seed=4)
    c = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, noise=1e-3, seed=5)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)
    k = 200
    true = np.linalg.norm(sc.trajectory.position(k * 1e-3) - sc.robot.fk(a.q[k]))
    assert a.error[k] == true


def test_physics_variant_runs_on_the_mujoco_plant():
    """The ``physics`` variant drives the arm with the MuJoCo plant: the true configuration is
    the plant's (it lags the command q̇ = u), errors are measured there, and its row says so."""
    from filtered_ik.experiments.benchmark.sweep import RunSpec, run_one
    from filtered_ik.plant.mujoco import MujocoPlant

    sc = _sc()
    ideal = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc)
    plant = MujocoPlant(sc.robot, 1e-3, faults=False)  # (the pinv's command jumps trip the torque-rate stop)
    phys = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, plant=plant)
    assert phys.stop_reason == "" and phys.q.shape == ideal.q.shape
    assert phys.physics is not None and len(phys.physics) == len(phys.t)  # the plant's own record
    assert_close(phys.q[0], sc.q0, rtol=1e-12)
    # a servo does not integrate u exactly: the trajectories differ, but stay close on a sweep
    assert 0.0 < np.abs(phys.q - ideal.q).max() < 0.05
    row = run_one(RunSpec("pinv", "ur5:wrist-pass", "physics", scenario_params=PARAMS)).row
    assert row["plant"] == "mujoco" and row["variant"] == "physics"
    assert (row["limits"], row["stops"]) == ("on", "on")  # the real-arm defaults
    if row["fault"]:
        assert row["status"].startswith(f"fault: {row['fault']} on joint {row['fault_joint']} at t = ")
    off = run_one(RunSpec("pinv", "ur5:wrist-pass", "physics-nolimits", scenario_params=PARAMS)).row
    assert off["limits"] == "off" and off["plant"] == "mujoco"


def test_physics_rows_measure_the_arm():
    """On physics the peak joint speed is the arm's (measured), the command's its own column; on
    the ideal plant they agree (q̇ = u); a fault is parsed into cause, joint and time."""
    from filtered_ik.experiments.benchmark.metrics import fault_fields
    from filtered_ik.experiments.benchmark.sweep import RunSpec, run_one

    ideal = run_one(RunSpec("filtered", "ur5:wrist-pass", "clean", scenario_params=PARAMS)).row
    assert ideal["peak_joint_speed"] == ideal["peak_command_speed"] and math.isnan(ideal["saturated_share"])
    phys = run_one(RunSpec("filtered", "ur5:wrist-pass", "physics", scenario_params=PARAMS)).row
    assert phys["status"] == "ok" and phys["peak_joint_speed"] != phys["peak_command_speed"]
    assert abs(phys["peak_joint_speed"] / phys["peak_command_speed"] - 1) < 0.2
    assert fault_fields("fault: joint speed on joint j 4 at t = 3.219 s") == {
        "fault": "joint speed",
        "fault_joint": "j 4",
        "fault_time_s": 3.219,
    }
    assert fault_fields("stopped at t = 1 s: diverged")["fault"] == ""


def test_plant_and_loop_noise_are_not_mixed():
    import pytest

    from filtered_ik.errors import InvalidParameterError
    from filtered_ik.plant.mujoco import MujocoPlant

    sc = _sc()
    with pytest.raises(InvalidParameterError, match="give noise and latency to the plant"):
        run_loop(
            PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, noise=1e-4, plant=MujocoPlant(sc.robot, 1e-3)
        )
