"""What the summaries read from a run: the shape of a :class:`~filtered_ik.sim.log.SimulationLog`
as a protocol, so that the metrics modules depend on this description, not on the log module
(the log computes its summary; the summary never imports the log)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class RunRecord(Protocol):
    """A logged run (N rows): the attributes :mod:`~filtered_ik.sim.summary` and
    :mod:`~filtered_ik.sim.plant_metrics` read. :class:`~filtered_ik.sim.log.SimulationLog`
    is one. Units as there: t [s], q [rad], dq [rad/s], errors [m, rad]."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    p_des: np.ndarray
    error: np.ndarray
    rot_error: np.ndarray
    manipulability: np.ndarray
    position_limited: np.ndarray
    velocity_limited: np.ndarray
    meta: dict[str, Any]
    physics: Any

    def __len__(self) -> int: ...

    @property
    def acceleration(self) -> np.ndarray: ...

    @property
    def log_period(self) -> float: ...

    @property
    def position_margin(self) -> np.ndarray: ...

    @property
    def velocity_margin(self) -> np.ndarray: ...
