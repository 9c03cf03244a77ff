"""What the servo is doing at a tick: one :class:`ServoStatus` per tick, readable and logged."""

from __future__ import annotations

import enum


class ServoStatus(enum.Enum):
    """The servo's state at a tick, most important first when several apply.

    * ``FAULT`` — the robot reported a protective stop, the interface failed (dead peer), or
      the controller failed; no motion is commanded until :meth:`~filtered_ik.servo.Servo.recover`.
    * ``STOPPING_TIMEOUT`` — no fresh command within the timeout: decelerating to rest within
      the acceleration limits.
    * ``STOPPED`` — at rest, holding (before the first command, and after a timeout stop).
    * ``JOINT_LIMITED`` — a joint position limit changed the command.
    * ``NEAR_SINGULAR`` — σ_min of the task Jacobian is below the servo's threshold.
    * ``TARGET_CLAMPED`` — the target was held within ``max_lead`` of the tip (beyond reach,
      against a limit, or commanded faster than the arm follows).
    * ``TRACKING`` — following the command.
    """

    TRACKING = 0
    NEAR_SINGULAR = 1
    JOINT_LIMITED = 2
    TARGET_CLAMPED = 3
    STOPPING_TIMEOUT = 4
    STOPPED = 5
    FAULT = 6


STATUS_BY_CODE = {s.value: s for s in ServoStatus}
"""Status from its integer code (as logged)."""
