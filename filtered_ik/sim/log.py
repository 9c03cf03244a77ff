"""The record of a run: :class:`SimulationLog` (one row per logged tick) and its file layout
(:data:`LOG_ARRAYS`). The exceptions that carry a partial log (:class:`SimulationError`,
:class:`SimulationInterrupted`) live in :mod:`filtered_ik.errors`, re-exported here."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..controllers.base import StepReport
from ..errors import SimulationError, SimulationInterrupted
from . import metrics

if TYPE_CHECKING:
    from ..plant.base import PlantTrace
    from .summary import Summary

__all__ = ["LOG_ARRAYS", "SimulationError", "SimulationInterrupted", "SimulationLog"]


@dataclass
class SimulationLog:
    """Per-step record of a run; row k is tick t_k = k·dt (the command dq[k] acts on [t_k, t_k+dt]).

    Attributes:
        t: Time (N,) [s].
        q: Joint configuration (N, n) [rad or m].
        dq: Joint-velocity command (N, n) [rad/s or m/s].
        p: Tip position (N, 3), world frame [m].
        p_des: Desired tip position (N, 3) [m].
        error: Position tracking error ‖p_d − p‖ (N,) [m].
        rot_error: Orientation error angle (N,) [rad] (zeros for position tasks).
        manipulability: w = sqrt(det(J Jᵀ)) of the task Jacobian (N,) [m³ for position].
        position_limited: A joint position limit changed the command (N,).
        velocity_limited: The joint velocity limits scaled the command (N,).
        meta: Robot, controller, task, trajectory, dt, gains, joint names.
        partial: True when the run stopped early (see ``stop_reason``).
        stop_reason: Why a partial run stopped (empty when complete).
        physics: What the plant recorded (true q, q̇, torque, its own tip pose) when the run was
            on a :class:`~filtered_ik.plant.base.Plant`; None on the built-in q̇ = u loop.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    p: np.ndarray
    p_des: np.ndarray
    error: np.ndarray
    rot_error: np.ndarray
    manipulability: np.ndarray
    position_limited: np.ndarray
    velocity_limited: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    partial: bool = False
    stop_reason: str = ""
    physics: PlantTrace | None = None
    step_s: np.ndarray | None = None
    """Controller time of each tick (N,) [s] when the run was timed (``simulate(timing=True)``)."""

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dof(self) -> int:
        return int(self.q.shape[1])

    @property
    def acceleration(self) -> np.ndarray:
        """Joint acceleration of the command q̈_k = (u_k − u_{k−1})/Δt between logged ticks
        (N, n) [rad/s²], q̈_0 = 0 (Δt = dt when every tick is logged)."""
        return metrics.joint_acceleration(self.dq, self.log_period)

    @property
    def log_period(self) -> float:
        """Time between logged rows [s]: dt, or a multiple of it for decimated logs."""
        if len(self) > 1:
            return float(self.t[1] - self.t[0])
        return float(self.meta.get("dt", 1.0))

    def _limit(self, key: str) -> np.ndarray:
        value = self.meta.get(key)
        if value is None:
            return np.full(self.dof, np.nan)
        return np.asarray(value, dtype=float)

    @property
    def position_margin(self) -> np.ndarray:
        """Per step, min over joints of the distance to a position limit (N,) [rad or m];
        negative = outside the limits; NaN when the log has no limits in ``meta``."""
        return metrics.position_margin(self.q, self._limit("lower"), self._limit("upper"))

    @property
    def velocity_margin(self) -> np.ndarray:
        """Per step, min over joints of v_max − |u| (N,) [rad/s or m/s]; negative = over the limit."""
        return metrics.velocity_margin(self.dq, self._limit("velocity_limit"))

    def record(self, k: int, q: np.ndarray, report: StepReport) -> None:
        """Write row ``k``: the configuration ``q`` the tick saw and its :class:`StepReport`."""
        self.q[k] = q
        self.dq[k] = report.u
        self.p[k] = report.position
        self.error[k] = report.position_error
        self.manipulability[k] = report.manipulability
        self.rot_error[k] = report.rotation_error
        self.position_limited[k] = report.position_limited
        self.velocity_limited[k] = report.velocity_limited

    def truncated(self, steps: int) -> SimulationLog:
        """The first ``steps`` rows (used for partial runs)."""
        arrays = {name: getattr(self, name)[:steps] for name in LOG_ARRAYS}
        physics = None if self.physics is None else self.physics.truncated(steps)
        step_s = None if self.step_s is None else self.step_s[:steps]
        return SimulationLog(
            **arrays,
            meta=dict(self.meta),
            partial=self.partial,
            stop_reason=self.stop_reason,
            physics=physics,
            step_s=step_s,
        )

    def summary(
        self, lost_threshold: float = 0.01, settle_time: float = 2.0, rot_threshold: float = 0.05
    ) -> Summary:
        """Headline metrics of the run (see :class:`Summary`)."""
        from .summary import Summary

        return Summary.of(self, lost_threshold, settle_time, rot_threshold)


#: The per-step arrays of a :class:`SimulationLog`, in file order (CSV columns, NPZ keys).
LOG_ARRAYS = (
    "t",
    "q",
    "dq",
    "p",
    "p_des",
    "error",
    "rot_error",
    "manipulability",
    "position_limited",
    "velocity_limited",
)
