"""Joint limits as objects, and their enforcement that keeps the task (uses the redundancy).

* :class:`Limit` — the interface: state (q, u_prev, dt) → box bounds on the next command.
* :class:`PositionLimit`, :class:`VelocityLimit`, :class:`AccelerationLimit` — the kinds.
* :func:`combine_bounds` — the box of a list of limits (earlier limits take priority).
* :func:`enforce` — the command inside the box that keeps the task: a damped least-squares
  QP (what controllers use) or an exact one that scales the task along its direction.
* :mod:`filtered_ik.limits.compiled` — the box of the built-in kinds and the damped QP, compiled.
"""

from .base import LOGGED_AS, Limit, combine_bounds, combine_constraints, limit_box
from .enforcement import LimitStatus, enforce
from .joint import AccelerationLimit, PositionLimit, VelocityLimit

__all__ = [
    "LOGGED_AS",
    "AccelerationLimit",
    "Limit",
    "LimitStatus",
    "PositionLimit",
    "VelocityLimit",
    "combine_bounds",
    "combine_constraints",
    "enforce",
    "limit_box",
]
