"""KinematicPlant and the plant loop: identical to simulate's own q̇ = u loop, noise and latency."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numeric import assert_close

from filtered_ik.controllers import DLSController, FilteredInverseController
from filtered_ik.errors import InvalidParameterError
from filtered_ik.plant import KinematicPlant, make_plant
from filtered_ik.sim.io import csv_columns, load_npz, save_csv, save_npz
from filtered_ik.sim.log import SimulationError
from filtered_ik.sim.runner import simulate
from filtered_ik.trajectories.base import Harmonic, paper_trajectory

PAPER_Q0 = np.array([0.0, math.pi / 2, -math.pi])


@pytest.mark.slow
@pytest.mark.parametrize(("cls", "number"), [(FilteredInverseController, 2), (DLSController, 3)])
def test_kinematic_plant_is_bit_identical_to_simulate(zebra, cls, number):
    ctrl = cls(zebra, 1e-3)
    ref = simulate(zebra, ctrl, paper_trajectory(number), PAPER_Q0, 3.0)
    log = simulate(zebra, ctrl, paper_trajectory(number), PAPER_Q0, 3.0, plant=KinematicPlant(zebra, 1e-3))
    for name in ("q", "dq", "p", "error", "manipulability", "position_limited", "velocity_limited"):
        assert np.array_equal(getattr(ref, name), getattr(log, name)), name
    assert ref.physics is None
    tr = log.physics
    assert tr is not None and len(tr) == len(log)
    assert np.array_equal(tr.q, log.q)  # no noise: the controller saw the true q
    assert np.array_equal(tr.u, log.dq)  # no latency: the command acts at once
    # the plant's own tip is Pinocchio FK of the true q: the same error the controller saw
    assert_close(tr.error, log.error, rtol=1e-12, scale=np.abs(log.p).max())  # a difference of positions
    assert ref.summary().physics is None and log.summary().physics is not None


@pytest.mark.slow
def test_sensor_noise_has_the_stated_statistics_and_is_seeded(zebra):
    sigma, ticks = 1e-3, 20_000
    samples = []
    for seed in (7, 7, 8):
        plant = KinematicPlant(zebra, 1e-3, noise=sigma, seed=seed)
        plant.reset(PAPER_Q0, ticks)
        dev = np.empty((ticks, zebra.dof))
        for k in range(ticks):
            dev[k] = plant.measure() - plant.true_q()
            plant.apply(np.zeros(zebra.dof))
        samples.append(dev)
    dev = samples[0]
    # std within 3 % (≈ 6 standard errors for 20 000 samples), mean within 5 standard errors
    np.testing.assert_allclose(dev.std(axis=0), sigma, rtol=0.03)
    assert np.all(np.abs(dev.mean(axis=0)) < 5 * sigma / math.sqrt(ticks))
    # independent joints: correlation near zero
    assert abs(np.corrcoef(dev.T)[0, 1]) < 0.05
    assert np.array_equal(samples[0], samples[1])  # same seed, same noise
    assert not np.array_equal(samples[0], samples[2])
    # the plant itself did not move
    assert np.array_equal(plant.true_q(), PAPER_Q0)


def test_noise_reaches_the_controller_but_not_the_true_state(zebra):
    ctrl = FilteredInverseController(zebra, 1e-3)
    log = simulate(zebra, ctrl, paper_trajectory(1), PAPER_Q0, 1.0, plant=KinematicPlant(zebra, 1e-3, noise=1e-4))
    tr = log.physics
    diff = log.q - tr.q
    assert 0.5e-4 < diff.std() < 2e-4
    assert tr.meta["noise"] == 1e-4


@pytest.mark.parametrize("latency", [1, 3, 10])
def test_latency_delays_commands_by_exactly_n_ticks(zebra, latency):
    ticks, n = 40, zebra.dof
    plant = KinematicPlant(zebra, 1e-3, latency=latency)
    plant.reset(PAPER_Q0, ticks)
    given = np.arange(1, ticks * n + 1, dtype=float).reshape(ticks, n) * 1e-3
    for k in range(ticks):
        plant.apply(given[k])
    tr = plant.finish(ticks)
    assert np.array_equal(tr.u[:latency], np.zeros((latency, n)))
    assert np.array_equal(tr.u[latency:], given[: ticks - latency])
    # and the true q integrates the delayed commands
    # summed in another order than the plant's running sum: relative to |q|
    assert_close(plant.true_q(), PAPER_Q0 + 1e-3 * given[: ticks - latency].sum(axis=0), rtol=1e-12)


def test_latency_in_closed_loop(zebra):
    ctrl = FilteredInverseController(zebra, 1e-3)
    log = simulate(zebra, ctrl, paper_trajectory(1), PAPER_Q0, 0.5, plant=KinematicPlant(zebra, 1e-3, latency=5))
    assert np.array_equal(log.physics.u[5:], log.dq[:-5])
    assert not np.any(log.physics.u[:5])


def test_plant_log_round_trips_through_csv_and_npz(zebra, tmp_path):
    ctrl = FilteredInverseController(zebra, 1e-3)
    log = simulate(zebra, ctrl, paper_trajectory(1), PAPER_Q0, 0.2, plant=KinematicPlant(zebra, 1e-3, noise=1e-5))
    back = load_npz(save_npz(log, tmp_path / "run.npz"))
    for name in ("q", "qd", "u", "tip", "tip_rotation", "error", "saturated"):
        assert np.array_equal(getattr(back.physics, name), getattr(log.physics, name)), name
    assert back.physics.meta == log.physics.meta
    assert back.summary() == log.summary()
    cols = csv_columns(log)
    assert {"qt1", "qdt3", "ua2", "saturated", "tip_z", "error_true"} <= set(cols)
    assert "tau1" not in cols  # the kinematic plant has no torque
    path = save_csv(log, tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert header == cols and table.shape == (len(log), len(cols))
    np.testing.assert_allclose(table[:, header.index("error_true")], log.physics.error, rtol=1e-9)
    np.testing.assert_allclose(table[:, header.index("qt2")], log.physics.q[:, 1], rtol=1e-9)


def test_an_ideal_log_is_written_exactly_as_before(zebra):
    ctrl = FilteredInverseController(zebra, 1e-3)
    log = simulate(zebra, ctrl, paper_trajectory(1), PAPER_Q0, 0.1)
    cols = csv_columns(log)
    assert cols[-1] == "velocity_margin" and not any(c.startswith(("qt", "tau")) for c in cols)  # no plant columns


def test_non_finite_target_keeps_the_plant_trace(zebra):
    class Broken(Harmonic):
        def position(self, t):
            p = super().position(t)
            p[np.asarray(t) >= 0.5] = np.nan
            return p

    ctrl = DLSController(zebra, 1e-3)
    with pytest.raises(SimulationError, match=r"non-finite target at t = 0\.5") as info:
        simulate(
            zebra, ctrl, Broken((0.3, 0.0, 0.1), label="broken"), PAPER_Q0, 1.0, plant=KinematicPlant(zebra, 1e-3)
        )
    part = info.value.log
    assert part.partial and len(part) == 500
    assert part.physics is not None and len(part.physics) == 500 and np.isfinite(part.physics.tip).all()


@pytest.mark.parametrize(
    "kwargs",
    [{"latency": -1}, {"latency": 1.5}, {"latency": True}, {"noise": -1e-3}, {"noise": math.nan}, {"dt": 0.0}],
)
def test_bad_plant_settings_are_refused(zebra, kwargs):
    args = {"dt": 1e-3, **kwargs}
    with pytest.raises(InvalidParameterError):
        KinematicPlant(zebra, **args)


def test_plant_must_match_the_controller(zebra):
    ctrl = FilteredInverseController(zebra, 1e-3)
    with pytest.raises(InvalidParameterError, match="dt"):
        simulate(zebra, ctrl, paper_trajectory(1), PAPER_Q0, 0.1, plant=KinematicPlant(zebra, 2e-3))
    with pytest.raises(InvalidParameterError, match="plant"):
        make_plant("bogus", zebra, 1e-3)
    assert make_plant("ideal", zebra, 1e-3) is None
    assert isinstance(make_plant("kinematic", zebra, 1e-3, latency=2), KinematicPlant)
