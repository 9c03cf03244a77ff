"""The record of a run: :class:`SimulationLog` (one row per logged tick) and its file layout
(:data:`LOG_ARRAYS`). The exceptions that carry a partial log (:class:`SimulationError`,
:class:`SimulationInterrupted`) live in :mod:`filtered_ik.errors`, re-exported here."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..controllers.base import StepReport
from ..errors import SimulationError, SimulationInterrupted
from .record import RunRecord

if TYPE_CHECKING:
    from .summary import Summary

__all__ = ["LOG_ARRAYS", "SimulationError", "SimulationInterrupted", "SimulationLog"]


@dataclass
class SimulationLog(RunRecord):
    """Per-step record of a run (its arrays and their units:
    :class:`~filtered_ik.sim.record.RunRecord`), written row by row (:meth:`record`) and
    summarised (:meth:`summary`)."""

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
        self.other_limited[k] = report.other_limited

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
    "other_limited",
)
"""``other_limited`` is last and optional on load: logs written before it existed have none
(read as all False, :func:`~filtered_ik.sim.io.load_npz`)."""
