"""The servo's record: the last ``capacity`` logged ticks in a preallocated ring, as a
:class:`~filtered_ik.sim.log.SimulationLog` on demand (saved with :mod:`filtered_ik.sim.io`,
replayed by ``filtered-ik view``). Memory is fixed when the servo is built, however long it runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidParameterError
from ..sim.log import SimulationLog
from .status import STATUS_BY_CODE, ServoStatus

DEFAULT_LOG_CAPACITY = 120_000
"""Logged ticks kept (2 min at 1 kHz; about 25 MB for a 7-joint arm)."""
MAX_STATUS_RUNS = 10_000
"""Most status changes kept in the log's metadata."""


Measured = tuple[float, float, float, bool, bool]
"""What a tick's controller measured: position error [m], rotation error [rad], manipulability,
a position limit and a velocity limit changed the command."""


def log_width(n: int) -> int:
    """Values in a log row for n joints: t, q (n), u (n), p (3), p_des (3), error, rot_error,
    manipulability, position_limited, velocity_limited, status."""
    return 2 * n + 13


def snap_width(n: int) -> int:
    """Values in a snapshot row: the log row, the tip rotation (9, row-major), the target (12:
    position, then rotation row-major), σ_min, 1 when there is a target, and the applied
    command's seq (NaN: none)."""
    return 2 * n + 37


def fill_row(
    r: np.ndarray,
    t: float,
    q: np.ndarray,
    u: np.ndarray,
    tip_p: np.ndarray,
    tip_R: np.ndarray,
    p_des: np.ndarray,
    measured: Measured,
    status: ServoStatus,
) -> None:
    """Write one tick into a row of :func:`snap_width` values (the first :func:`log_width` are
    its log row); the caller writes the target, σ_min, the target flag and the seq.
    ``measured``: (error [m], rot_error [rad], manipulability, position_limited, velocity_limited)."""
    error, rot_error, w, position_limited, velocity_limited = measured
    n = q.shape[0]
    r[0] = t
    r[1 : 1 + n] = q
    r[1 + n : 1 + 2 * n] = u
    o = 1 + 2 * n
    r[o : o + 3] = tip_p
    r[o + 3 : o + 6] = p_des
    r[o + 6 : o + 12] = (error, rot_error, w, float(position_limited), float(velocity_limited), status.value)
    r[o + 12 : o + 21] = tip_R.ravel()


class SessionLog:
    """Ring of per-tick rows with the arrays of a :class:`SimulationLog` plus the status, packed
    in one preallocated array (:attr:`ring`, :func:`log_width` columns) so that a compiled
    tick writes a row in one go; :attr:`t`, :attr:`q` ... are views of its columns.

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
        self.ring = np.zeros((capacity, log_width(n)))
        self.ring.fill(0.0)  # touch every page now: no page fault (or huge-page zeroing) inside a tick
        o = 1 + 2 * n
        self.t = self.ring[:, 0]
        self.q = self.ring[:, 1 : 1 + n]
        self.dq = self.ring[:, 1 + n : o]
        self.p = self.ring[:, o : o + 3]
        self.p_des = self.ring[:, o + 3 : o + 6]
        self.error = self.ring[:, o + 6]
        self.rot_error = self.ring[:, o + 7]
        self.manipulability = self.ring[:, o + 8]
        self._flags = o + 9  # position_limited, velocity_limited, status
        self.rows = 0  # rows written in total
        self._tick = 0
        # (t, status code) at every change, the first MAX_STATUS_RUNS, preallocated
        self._run_t = np.zeros(MAX_STATUS_RUNS)
        self._run_code = np.full(MAX_STATUS_RUNS, -1, dtype=np.int8)
        self.runs = 0
        """Status changes kept (the first is the first tick's status)."""

    def next_row(self) -> int:
        """Count a tick; the ring row it is logged in, or -1 when it is not an ``every``-th one."""
        k = self._tick
        self._tick = k + 1
        if k % self.every:
            return -1
        i = self.rows % self.capacity
        self.rows += 1
        return i

    def retract(self, row: int) -> None:
        """Un-count the last :meth:`next_row` (``row``: what it returned); the next tick takes
        its place."""
        self._tick -= 1
        if row >= 0:
            self.rows -= 1

    def note_status(self, t: float, status: ServoStatus) -> None:
        """Remember a status change at time t [s] (the first :data:`MAX_STATUS_RUNS`)."""
        k = self.runs
        if k < MAX_STATUS_RUNS and (k == 0 or self._run_code[k - 1] != status.value):
            self._run_t[k], self._run_code[k] = t, status.value
            self.runs = k + 1

    @property
    def status_runs(self) -> list[tuple[float, str]]:
        """(t [s], status name) at every status change kept."""
        return [
            (float(t), STATUS_BY_CODE[int(c)].name)
            for t, c in zip(self._run_t[: self.runs], self._run_code[: self.runs], strict=True)
        ]

    def record_row(self, row: np.ndarray, t: float, status: ServoStatus) -> None:
        """One tick whose log row (the first :func:`log_width` values of ``row``) is filled."""
        self.note_status(t, status)
        i = self.next_row()
        if i >= 0:
            self.ring[i] = row[: self.ring.shape[1]]

    def order(self) -> np.ndarray:
        """Indices of the kept rows, oldest first."""
        count = min(self.rows, self.capacity)
        end = self.rows % self.capacity
        return (np.arange(end - count, end)) % self.capacity

    def to_log(self, meta: dict[str, Any]) -> SimulationLog:
        """The kept rows as a :class:`SimulationLog` (copies) with ``meta``; the per-row status
        codes and the status changes go into ``meta["servo"]``."""
        idx = self.order()
        flags = self.ring[idx, self._flags :]
        log = SimulationLog(
            t=self.t[idx],
            q=self.q[idx],
            dq=self.dq[idx],
            p=self.p[idx],
            p_des=self.p_des[idx],
            error=self.error[idx],
            rot_error=self.rot_error[idx],
            manipulability=self.manipulability[idx],
            position_limited=flags[:, 0] > 0.5,
            velocity_limited=flags[:, 1] > 0.5,
            meta=meta,
        )
        codes = flags[:, 2].astype(np.int8)
        servo = dict(meta.get("servo", {}))
        servo["status_changes"] = [[t, name] for t, name in self.status_runs]
        servo["status_counts"] = {s.name: int(np.count_nonzero(codes == s.value)) for s in ServoStatus}
        log.meta["servo"] = servo
        return log
