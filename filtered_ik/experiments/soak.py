"""Long runs at singularities: the controller stepped for hours of simulated time, memory flat.

The run is :func:`filtered_ik.simulate`'s loop with a log of two rows (an hour at 1 kHz is
3.6 M ticks, streamed in chunks); the extremes are taken at every tick by the controller.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..controllers import FilteredInverseController
from ..errors import NonFiniteError
from ..robot.bundled import PAPER_Q0, load_robot
from ..sim.runner import simulate
from ..trajectories.base import Harmonic, Trajectory
from ..trajectories.scenarios import singular


@dataclass(frozen=True)
class SoakReport:
    """Figures of one soak run (units in the names: [s], [rad/s], [MB])."""

    name: str
    steps: int
    simulated_s: float
    wall_s: float
    steps_per_s: float
    max_theta_norm: float
    peak_joint_speed: float
    max_error_m: float
    final_error_m: float
    rss_start_mb: float
    rss_end_mb: float

    def line(self) -> str:
        return (
            f"{self.name}: {self.steps} steps ({self.simulated_s:g} s simulated) in "
            f"{self.wall_s:.1f} s = {self.steps_per_s:,.0f} steps/s; max ‖Θ‖_F "
            f"{self.max_theta_norm:.4g}; peak joint speed {self.peak_joint_speed:.4g} rad/s; "
            f"max ‖e‖ {self.max_error_m:.3g} m, final {self.final_error_m:.3g} m; "
            f"RSS {self.rss_start_mb:.1f} → {self.rss_end_mb:.1f} MB"
        )


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
    except (OSError, ValueError, IndexError):
        return 0.0
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def zebra_oscillation() -> Harmonic:
    """x = 0.8 cos(2πt/20) m at y = 0, z = 0.25 m: through the shoulder singularity (the
    base axis, x = 0) twice per period and out of the workspace (reach ≈ 0.62 m there)."""
    return Harmonic(
        (0.0, 0.0, 0.25), (0.8, 0.0, 0.0), (0.0, 0.0, 0.0), 2 * math.pi / 20.0, label="zebra-oscillation"
    )


class _Watched(FilteredInverseController):
    """The filtered-inverse controller, keeping the run's peaks of ‖Θ‖_F, max |u| [rad/s]
    and the position error [m] at every tick (the soak's bounds)."""

    def __init__(self, robot: Any, dt: float) -> None:
        super().__init__(robot, dt)
        self.peaks = np.zeros(3)

    def tick(self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray | None, v_des: np.ndarray) -> Any:
        report = super().tick(q, position, rotation, v_des)
        theta = self.estimator.theta
        p = self.peaks
        p[0] = max(p[0], math.sqrt(float(np.vdot(theta, theta))))
        p[1] = max(p[1], float(np.abs(report.u).max()))
        p[2] = max(p[2], report.position_error)
        return report


def soak(
    robot_name: str,
    trajectory: Trajectory,
    q0: np.ndarray,
    simulated_s: float,
    dt: float = 1e-3,
    name: str = "",
) -> SoakReport:
    """Run the filtered-inverse controller (position task, paper gains) for ``simulated_s``."""
    robot = load_robot(robot_name)
    ctrl = _Watched(robot, dt)
    q = np.array(q0, dtype=float)
    # warm up first (loads or compiles the numba kernel once per process), so that the RSS
    # figures show the run, not the first call
    ctrl.reset(q0)
    for _ in range(10):
        ctrl.step_unchecked(q, trajectory.position(0.0), None, trajectory.velocity(0.0))
    ctrl.reset(q0)
    ctrl.peaks[:] = 0.0
    steps = round(simulated_s / dt)
    rss0 = rss_mb()
    t0 = time.perf_counter()
    # simulate()'s loop (the only one), logging two rows: the peaks are taken every tick
    log = simulate(ctrl, trajectory, q0, steps * dt, log_every=max(steps, 1))
    max_theta, peak, max_err = ctrl.peaks.tolist()
    if not (math.isfinite(max_theta) and np.isfinite(log.q).all()):
        raise NonFiniteError(f"soak {name}: non-finite state at t = {log.t[-1]:.3f} s")
    wall = time.perf_counter() - t0
    return SoakReport(
        name or robot_name,
        steps,
        steps * dt,
        wall,
        steps / wall,
        max_theta,
        peak,
        max_err,
        ctrl.position_error,
        rss0,
        rss_mb(),
    )


def standard_soaks(simulated_s: float) -> list[SoakReport]:
    """The two soaks of the hardening issue: Zebra-ZERO through the shoulder singularity and
    out of the workspace; Panda through full stretch (its singular trajectory)."""
    zebra = soak(
        "zebra_zero",
        zebra_oscillation(),
        PAPER_Q0.copy(),
        simulated_s,
        name="zebra_zero shoulder+workspace",
    )
    panda = load_robot("panda")
    sc = singular(panda, "position")
    return [zebra, soak("panda", sc.trajectory, sc.q0, simulated_s, name="panda stretch")]
