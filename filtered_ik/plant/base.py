"""The plant interface: what a controller's commands act on, and what it measures.

A plant is advanced one control period dt at a time. At tick k the loop reads the measured
configuration :meth:`Plant.measure` (the true q plus optional Gaussian sensor noise [rad]),
the controller computes u_k, and :meth:`Plant.apply` hands u_k to the plant, which applies the
command it received ``latency`` ticks earlier (a FIFO; zeros until it fills) over [t_k, t_k + dt].
Each plant records per tick what only it knows (true q, q̇, torque, its own tip pose) in a
:class:`PlantTrace`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InvalidParameterError
from ..resources import check_memory
from ..robot.model import Robot
from ..validation import MAX_LATENCY_TICKS, control_period, non_negative

_NOISE_BLOCK = 4096  # ticks of sensor noise drawn at once


@dataclass
class PlantTrace:
    """Per-tick record of a plant run; row k is tick t_k = k·dt, as in ``SimulationLog``.

    Attributes:
        q: True configuration at t_k (N, n) [rad or m].
        qd: True joint velocity at t_k (N, n) [rad/s or m/s].
        u: Command the plant applied over [t_k, t_k + dt] after the latency FIFO (N, n) [rad/s].
        tip: Tip position at t_k from the plant's own kinematics (N, 3), world frame [m].
        tip_rotation: Tip orientation at t_k from the plant's own kinematics (N, 3, 3).
        tau: Joint torque the actuators applied (N, n) [N·m or N]; empty (0, n) for plants
            without dynamics.
        saturated: A joint torque was at its limit during the period (N,); all False without
            dynamics.
        error: True position error ‖p_d − tip‖ (N,) [m], from ``tip`` (filled after the run).
        rot_error: True orientation error angle of R_dᵀ R_tip (N,) [rad]; zeros for position
            tasks (filled after the run).
        effort: Torque limit per joint (n,) [N·m or N], ``inf`` where the URDF gives none.
        meta: The plant's settings (interface, gains, noise, latency, substeps ...).
    """

    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    tip: np.ndarray
    tip_rotation: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    error: np.ndarray
    rot_error: np.ndarray
    effort: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def truncated(self, steps: int) -> PlantTrace:
        """The first ``steps`` rows."""
        return PlantTrace(
            **{name: getattr(self, name)[:steps] for name in PER_TICK_FIELDS},
            effort=self.effort,
            meta=dict(self.meta),
        )


def effort_limits(robot: Robot) -> np.ndarray:
    """Torque limit per controlled joint [N·m or N] from the URDF ``effort`` (as Pinocchio read
    it), ``inf`` where the URDF gives none (0, missing or non-finite)."""
    model = robot.model
    eff = np.array([model.effortLimit[model.joints[j].idx_v] for j in range(1, model.njoints)], dtype=float)
    return np.where(np.isfinite(eff) & (eff > 0), eff, np.inf)


#: Largest plant trace of one run [bytes] (checked before it is allocated).
MAX_TRACE_BYTES = 4 << 30

PER_TICK_FIELDS = ("q", "qd", "u", "tip", "tip_rotation", "tau", "saturated", "error", "rot_error")
"""The :class:`PlantTrace` arrays with one row per tick."""


class Plant(ABC):
    """A system driven by joint-velocity commands u [rad/s] at the control period ``dt`` [s].

    Args:
        robot: The arm (the controller's :class:`~filtered_ik.robot.model.Robot`).
        dt: Control period [s] (the controller's).
        noise: Standard deviation of the Gaussian sensor noise added to each measured joint
            coordinate [rad or m]; 0 for exact measurements.
        latency: Command latency [ticks]: the command given at tick k acts at tick k + latency;
            the plant holds still (u = 0) until the first command arrives.
        seed: Seed of the sensor-noise generator (runs are reproducible).
        record: Keep the per-tick :class:`PlantTrace` (true q, q̇, command, tip, torque) in
            :attr:`trace`; ``False`` for the ideal plant of a plain ``simulate`` run (the log
            already holds everything, and a long run streams in chunks).
    """

    name = "plant"

    def __init__(
        self,
        robot: Robot,
        dt: float,
        *,
        noise: float = 0.0,
        latency: int = 0,
        seed: int = 0,
        record: bool = True,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError(
                f"a plant needs a Robot (filtered_ik.load_robot(...)), got {type(robot).__name__}"
            )
        self.robot = robot
        self.dt = control_period(dt, "dt")
        self.noise = non_negative(noise, "sensor noise std", "rad")
        if (
            isinstance(latency, bool)
            or not isinstance(latency, (int, np.integer))
            or not 0 <= latency <= MAX_LATENCY_TICKS
        ):
            raise InvalidParameterError(
                f"latency must be a whole number of ticks in [0, {MAX_LATENCY_TICKS}], got {latency!r:.40}"
            )
        self.latency = int(latency)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32:
            raise InvalidParameterError(f"seed must be a whole number in [0, 2³²), got {seed!r:.40}")
        self.seed = int(seed)
        self.records = bool(record)
        """Whether :meth:`reset` allocates a per-tick :class:`PlantTrace`."""
        n = robot.dof
        self._fifo = np.zeros((max(self.latency, 1), n))
        self._measured = np.zeros(n)
        self._noise_block = np.zeros((0, n))
        self._k = 0
        self._rng = np.random.default_rng(self.seed)
        self.trace: PlantTrace | None = None

    # -- to implement -----------------------------------------------------------------------
    @abstractmethod
    def _reset(self, q0: np.ndarray) -> None:
        """Put the plant at rest at ``q0``."""

    @abstractmethod
    def true_q(self) -> np.ndarray:
        """The plant's true configuration now [rad or m] (a live view; don't modify)."""

    @abstractmethod
    def _advance(self, u: np.ndarray, k: int) -> None:
        """Apply ``u`` [rad/s] over one period dt, recording row ``k`` of the trace."""

    def _finish(self, trace: PlantTrace) -> None:  # noqa: B027 - optional hook
        """Fill what is cheaper to compute after the run (e.g. the tip of a kinematic plant)."""

    @property
    def has_dynamics(self) -> bool:
        """True when the plant produces joint torques."""
        return False

    def settings(self) -> dict[str, Any]:
        """The plant's settings, for the log's metadata."""
        return {"plant": self.name, "noise": self.noise, "latency": self.latency, "seed": self.seed}

    def effort_limits(self) -> np.ndarray:
        """Torque limit per joint [N·m or N] from the URDF ``effort``, ``inf`` where absent."""
        return effort_limits(self.robot)

    # -- the loop's interface ---------------------------------------------------------------
    def trace_bytes(self, steps: int) -> int:
        """Memory of the trace of a ``steps``-tick run [bytes] (what :meth:`reset` allocates;
        0 for a plant that keeps no trace)."""
        if not self.records:
            return 0
        n = self.robot.dof
        per_tick = 8 * (3 * n + 3 + 9 + (n if self.has_dynamics else 0) + 2) + 1
        return int(steps) * per_tick

    def check_run(self, steps: int, extra_bytes: int = 0) -> None:
        """Refuse a ``steps``-tick run before anything is allocated: a latency that the run
        never outlasts (no command would reach the plant), or a trace over
        :data:`MAX_TRACE_BYTES`, or the trace plus ``extra_bytes`` (the run's log and targets)
        over the memory bound (:class:`~filtered_ik.errors.ResourceLimitError`)."""
        if self.latency >= steps:
            raise InvalidParameterError(
                f"latency {self.latency} ticks ≥ the run's {steps} ticks: no command would reach the plant; "
                "give a shorter latency or a longer run"
            )
        what = f"a plant run of {steps} ticks × {self.robot.dof} joints (trace, log and targets)"
        advice = "use a shorter run or a larger dt"
        check_memory(self.trace_bytes(steps), what, advice, limit=MAX_TRACE_BYTES)
        check_memory(self.trace_bytes(steps) + int(extra_bytes), what, advice)

    def reset(self, q0: np.ndarray, steps: int) -> None:
        """Rest at ``q0`` [rad or m]; allocate a trace of ``steps`` ticks (checked first by
        :meth:`check_run`); empty the FIFO; reseed."""
        self.check_run(steps)
        n = self.robot.dof
        self._rng = np.random.default_rng(self.seed)
        self._noise_block = np.zeros((0, n))
        self._fifo[:] = 0.0
        self._k = 0
        dyn = self.has_dynamics
        if not self.records:
            steps = 0
        self.trace = PlantTrace(
            q=np.empty((steps, n)),
            qd=np.empty((steps, n)),
            u=np.empty((steps, n)),
            tip=np.empty((steps, 3)),
            tip_rotation=np.empty((steps, 3, 3)),
            tau=np.empty((steps if dyn else 0, n)),
            saturated=np.zeros(steps, dtype=bool),
            error=np.zeros(steps),
            rot_error=np.zeros(steps),
            effort=self.effort_limits(),
            meta=self.settings(),
        )
        self._reset(np.array(q0, dtype=float))

    def measure(self) -> np.ndarray:
        """The configuration the controller sees at this tick: true q + N(0, noise²) [rad or m]."""
        q = self.true_q()
        if self.noise == 0.0:
            return q
        i = self._k % _NOISE_BLOCK
        if i == 0 or self._noise_block.shape[0] == 0:
            self._noise_block = self._rng.standard_normal((_NOISE_BLOCK, q.shape[0])) * self.noise
            i = 0
        np.add(q, self._noise_block[i], out=self._measured)
        return self._measured

    def apply(self, u: np.ndarray) -> None:
        """Give the command u_k [rad/s] of this tick; the plant advances one period dt."""
        k = self._k
        if self.latency:
            slot = self._fifo[k % self.latency]
            applied = slot.copy()
            slot[:] = u
        else:
            applied = u
        self._advance(applied, k)
        self._k = k + 1

    def finish(self, steps: int) -> PlantTrace:
        """The trace of the first ``steps`` ticks (after a full or a partial run)."""
        if self.trace is None:
            raise InvalidParameterError("the plant was never reset: call reset(q0, steps) first")
        trace = self.trace.truncated(steps)
        self._finish(trace)
        return trace
