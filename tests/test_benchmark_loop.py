"""The benchmark loop: delay shifts the command, noise is seeded, errors at the true q."""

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
    plant = MujocoPlant(sc.robot, 1e-3)
    phys = run_loop(PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, plant=plant)
    assert phys.stop_reason == "" and phys.q.shape == ideal.q.shape
    assert_close(phys.q[0], sc.q0, rtol=1e-12)
    # a servo does not integrate u exactly: the trajectories differ, but stay close on a sweep
    assert 0.0 < np.abs(phys.q - ideal.q).max() < 0.05
    row = run_one(RunSpec("pinv", "ur5:wrist-pass", "physics", scenario_params=PARAMS)).row
    assert row["plant"] == "mujoco" and row["variant"] == "physics"


def test_plant_and_loop_noise_are_not_mixed():
    import pytest

    from filtered_ik.errors import InvalidParameterError
    from filtered_ik.plant.mujoco import MujocoPlant

    sc = _sc()
    with pytest.raises(InvalidParameterError, match="give noise and latency to the plant"):
        run_loop(
            PseudoInverseController(sc.robot, 1e-3, task="pose"), sc, noise=1e-4, plant=MujocoPlant(sc.robot, 1e-3)
        )
