"""The servo's record: the last ``capacity`` logged ticks in a preallocated ring, as a
:class:`~filtered_ik.sim.log.SimulationLog` on demand (saved with :mod:`filtered_ik.sim.io`,
replayed by ``filtered-ik view``). Memory is fixed when the servo is built, however long it runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidParameterError
from ..sim.log import SimulationLog
from .status import ServoStatus

DEFAULT_LOG_CAPACITY = 120_000
"""Logged ticks kept (2 min at 1 kHz; about 25 MB for a 7-joint arm)."""
MAX_STATUS_RUNS = 10_000
"""Most status changes kept in the log's metadata."""


class SessionLog:
    """Ring of per-tick rows with the arrays of a :class:`SimulationLog` plus the status.

    Args:
        n: Joints.
        capacity: Rows kept (the oldest are overwritten).
        every: Log every ``every``-th tick.
    """

    def __init__(self, n: int, capacity: int = DEFAULT_LOG_CAPACITY, every: int = 1) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 2:
            raise InvalidParameterError(f"log capacity must be an integer >= 2 rows, got {capacity!r}")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise InvalidParameterError(f"log_every must be an integer >= 1, got {every!r}")
        self.capacity, self.every, self.n = capacity, every, n
        self.t = np.zeros(capacity)
        self.q = np.zeros((capacity, n))
        self.dq = np.zeros((capacity, n))
        self.p = np.zeros((capacity, 3))
        self.p_des = np.zeros((capacity, 3))
        self.error = np.zeros(capacity)
        self.rot_error = np.zeros(capacity)
        self.manipulability = np.zeros(capacity)
        self.position_limited = np.zeros(capacity, dtype=bool)
        self.velocity_limited = np.zeros(capacity, dtype=bool)
        self.status = np.zeros(capacity, dtype=np.int8)
        self.rows = 0  # rows written in total
        self._tick = 0
        self.status_runs: list[tuple[float, str]] = []  # (t, status) at every change

    def record(
        self,
        t: float,
        q: np.ndarray,
        u: np.ndarray,
        p: np.ndarray,
        p_des: np.ndarray,
        error: float,
        rot_error: float,
        manipulability: float,
        position_limited: bool,
        velocity_limited: bool,
        status: ServoStatus,
    ) -> None:
        """One tick (kept when it is an ``every``-th one)."""
        changed = not self.status_runs or self.status_runs[-1][1] != status.name
        if changed and len(self.status_runs) < MAX_STATUS_RUNS:
            self.status_runs.append((t, status.name))
        k = self._tick
        self._tick = k + 1
        if k % self.every:
            return
        i = self.rows % self.capacity
        self.t[i] = t
        self.q[i] = q
        self.dq[i] = u
        self.p[i] = p
        self.p_des[i] = p_des
        self.error[i] = error
        self.rot_error[i] = rot_error
        self.manipulability[i] = manipulability
        self.position_limited[i] = position_limited
        self.velocity_limited[i] = velocity_limited
        self.status[i] = status.value
        self.rows += 1

    def order(self) -> np.ndarray:
        """Indices of the kept rows, oldest first."""
        count = min(self.rows, self.capacity)
        end = self.rows % self.capacity
        return (np.arange(end - count, end)) % self.capacity

    def to_log(self, meta: dict[str, Any]) -> SimulationLog:
        """The kept rows as a :class:`SimulationLog` (copies) with ``meta``; the per-row status
        codes and the status changes go into ``meta["servo"]``."""
        idx = self.order()
        log = SimulationLog(
            t=self.t[idx],
            q=self.q[idx],
            dq=self.dq[idx],
            p=self.p[idx],
            p_des=self.p_des[idx],
            error=self.error[idx],
            rot_error=self.rot_error[idx],
            manipulability=self.manipulability[idx],
            position_limited=self.position_limited[idx],
            velocity_limited=self.velocity_limited[idx],
            meta=meta,
        )
        servo = dict(meta.get("servo", {}))
        servo["status_changes"] = [[t, name] for t, name in self.status_runs]
        servo["status_counts"] = {s.name: int(np.count_nonzero(self.status[idx] == s.value)) for s in ServoStatus}
        log.meta["servo"] = servo
        return log
