"""What the summaries read from a run: :class:`RunRecord`, its per-step arrays and the
quantities derived from them. :class:`~filtered_ik.sim.log.SimulationLog` is a
:class:`RunRecord` that also records, truncates and summarises itself; the metrics modules
depend on this module, not on the log module (the log computes its summary; the summary never
imports the log)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from . import metrics

if TYPE_CHECKING:
    from ..plant.base import PlantTrace


@dataclass
class RunRecord:
    """The per-step arrays of a run (N rows) and what follows from them; row k is tick
    t_k = k·dt (the command dq[k] acts on [t_k, t_k+dt]).

    Attributes:
        t: Time (N,) [s].
        q: Joint configuration (N, n) [rad or m].
        dq: Joint-velocity command (N, n) [rad/s or m/s].
        p: Tip position (N, 3), world frame [m].
        p_des: Desired tip position (N, 3) [m].
        error: Position tracking error ‖p_d − p‖ (N,) [m].
        rot_error: Orientation error angle (N,) [rad] (zeros for position tasks).
        manipulability: w = sqrt(det(J Jᵀ)) of the task Jacobian (N,) [m³ for position].
        position_limited: A position-type limit changed the command (N,)
            (:attr:`Limit.logged_as <filtered_ik.limits.Limit.logged_as>`).
        velocity_limited: A velocity-type limit changed the command (N,).
        meta: Robot, controller, task, trajectory, dt, gains, joint names.
        partial: True when the run stopped early (see ``stop_reason``).
        stop_reason: Why a partial run stopped (empty when complete).
        physics: What the plant recorded (true q, q̇, torque, its own tip pose) when the run was
            on a :class:`~filtered_ik.plant.base.Plant`; None on the built-in q̇ = u loop.
        other_limited: Another kind of limit (acceleration, a user's kind) changed the command
            (N,); all False when not given (records made before this flag existed).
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
    other_limited: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __post_init__(self) -> None:
        if self.other_limited.shape != self.t.shape[:1] and self.other_limited.size == 0:
            self.other_limited = np.zeros(self.t.shape[:1], dtype=bool)  # a record without the flag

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
