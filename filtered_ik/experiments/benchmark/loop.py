"""The benchmark's runs: the plant each variant uses, on :func:`filtered_ik.simulate`'s loop.

Each tick k (t_k = k·dt) the controller sees the measured configuration
q̃_k = q_k + n_k, n_k ~ N(0, σ_q² I) drawn from a seeded ``numpy.random.Generator``, and its
command is applied ``delay`` ticks later (zeros until the first one arrives):
q_{k+1} = q_k + dt·u_{k−delay} — a :class:`~filtered_ik.plant.KinematicPlant` with that noise
and latency. Errors are measured at the true q_k (the plant's trace). With a ``plant`` (e.g.
the MuJoCo physics plant) that plant moves the arm instead (its own noise and latency apply;
``noise`` and ``delay`` must be 0), and ``Trace.u`` is the command it applied.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ...controllers.base import Controller
from ...errors import InvalidParameterError, SingularStartWarning
from ...plant.base import Plant
from ...plant.kinematic import KinematicPlant
from ...sim.log import SimulationError
from ...sim.runner import simulate
from .scenarios import Scenario

#: A run whose |q| exceeds this [rad] is stopped as diverged.
DIVERGED = 1e3


@dataclass
class Trace:
    """What a run did, tick by tick (N ticks; fewer when it stopped early).

    Attributes:
        t: Time (N,) [s].
        q: True configuration (N, n) [rad].
        u: Command applied over [t_k, t_k + dt] (N, n) [rad/s] (after the delay).
        error: True tip position error ‖p_d − p‖ (N,) [m].
        rot_error: True orientation error angle (N,) [rad] (zeros for position tasks).
        step_s: Wall time of each ``controller.step`` call (N,) [s].
        stop_reason: Empty when the run completed.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    error: np.ndarray
    rot_error: np.ndarray
    step_s: np.ndarray
    stop_reason: str = ""


def run_loop(
    controller: Controller,
    scenario: Scenario,
    noise: float = 0.0,
    delay: int = 0,
    seed: int = 0,
    plant: Plant | None = None,
) -> Trace:
    """Run ``controller`` on ``scenario`` (see the module doc); noise σ_q [rad], delay [ticks],
    or a ``plant`` that moves the arm (and brings its own noise and latency). The run is
    :func:`filtered_ik.simulate`'s closed loop (the only one): the benchmark only chooses the
    plant — a :class:`~filtered_ik.plant.KinematicPlant` with the variant's noise and latency
    that stops a run whose |q| passes :data:`DIVERGED` — and reads the plant's trace."""
    if plant is not None and (noise or delay):
        raise InvalidParameterError("with a plant, give noise and latency to the plant, not to run_loop")
    if plant is None:
        plant = KinematicPlant(
            scenario.robot, controller.dt, noise=noise, latency=delay, seed=seed, diverged_at=DIVERGED
        )
    stop = ""
    with warnings.catch_warnings():  # a scenario may start near its singularity on purpose
        warnings.simplefilter("ignore", SingularStartWarning)
        try:
            log = simulate(
                controller, scenario.trajectory, scenario.q0, scenario.duration, plant=plant, timing=True
            )
        except SimulationError as exc:
            log, stop = exc.log, exc.log.stop_reason
    trace = log.physics
    assert trace is not None and log.step_s is not None  # a recording plant, a timed run
    steps = len(trace)
    t = np.arange(steps) * controller.dt
    return Trace(t, trace.q, trace.u, trace.error, trace.rot_error, log.step_s[:steps], stop)
