"""The commands a :class:`~filtered_ik.servo.Servo` takes: a twist, a pose target, a joint jog.

Every command carries a ``stamp`` (the sender's ``time.monotonic()`` [s] when it was made) and
a ``seq`` (an increasing integer per ``source``, or ``None`` to skip the order check). A
command is *fresh* while ``now − stamp ≤ timeout``; the servo drops late, out-of-order and
non-finite commands (:meth:`~filtered_ik.servo.Servo.submit` returns False and counts them).

Commands are checked for shape and kind when built (:class:`~filtered_ik.errors.CommandError`:
a programming error), not for finiteness: a NaN from a sensor or a network is data the servo
must survive, so it is counted and dropped at :meth:`~filtered_ik.servo.Servo.submit`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import CommandError
from ..validation import ROTATION_TOLERANCE, as_rotation

FRAMES = ("base", "tool")
"""Frames a :class:`Twist` may be expressed in."""


def _vector(value: object, size: int | None, what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CommandError(f"{what} must be a vector of numbers, got {value!r}") from exc
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size):
        want = f"({size},)" if size is not None else "(n,)"
        raise CommandError(f"{what} must have shape {want}, got shape {arr.shape}")
    return arr


def _stamp(value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise CommandError(f"stamp must be a number [s, time.monotonic()], got {value!r}") from exc


def _seq(value: object) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise CommandError(f"seq must be an integer (increasing per source) or None, got {value!r}")
    return int(value)


def _finite(stamp: float, values: np.ndarray) -> bool:
    """All of the command's numbers are finite (a Python walk over the few values: a third of
    ``np.isfinite(values).all()``'s cost at these sizes)."""
    return math.isfinite(stamp) and all(map(math.isfinite, values.ravel().tolist()))


def _rotation_ok(m: list[float]) -> bool:
    """The rotation block of a finite row-major 4×4 ``m`` is orthonormal with det +1 within
    :data:`~filtered_ik.validation.ROTATION_TOLERANCE` (the test of
    :func:`~filtered_ik.validation.as_rotation`, in scalar arithmetic: a tenth of its cost)."""
    a, b, c, _, d, e, f, _, g, h, i, _, *_ = m
    ortho = max(
        abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0), abs(c * c + f * f + i * i - 1.0),
        abs(a * b + d * e + g * h), abs(a * c + d * f + g * i), abs(b * c + e * f + h * i),
    )  # fmt: skip
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return ortho <= ROTATION_TOLERANCE and abs(det - 1.0) <= ROTATION_TOLERANCE


def _fill(
    cmd: Twist | PoseTarget | JointJog,
    name: str,
    values: np.ndarray,
    stamp: object,
    seq: object,
    source: object,
    finite: bool | None = None,
) -> None:
    """Store a command's checked (read-only) array under ``name``, its stamp, seq and source,
    and whether all its numbers are finite (once, here: the servo reads it at every submit;
    ``finite``: already known for the values).
    The frozen instance's ``__dict__`` is written directly: the sender holds the GIL while it
    builds a command, and this is the cheapest way to make one."""
    values.flags.writeable = False
    st = time.monotonic() if stamp is None else _stamp(stamp)
    if not isinstance(source, str):
        raise CommandError(f"source must be a str (who sent the command), got {source!r}")
    d = cmd.__dict__
    d[name] = values
    d["stamp"] = st
    d["seq"] = _seq(seq)
    d["source"] = source
    d["finite"] = _finite(st, values) if finite is None else finite and math.isfinite(st)


@dataclass(frozen=True, kw_only=True)
class Stamped:
    """What every command carries beside its values (keyword-only).

    Attributes:
        stamp: Sender's ``time.monotonic()`` when the command was made [s] (``None``,
            the default: now).
        seq: Increasing integer per ``source`` (``None``: no order check).
        source: Who sent it; sequence numbers are checked per source.
        finite: All its numbers are finite (set when built; the servo drops it otherwise).
    """

    stamp: float = field(default_factory=time.monotonic)
    seq: int | None = None
    source: str = ""
    finite: bool = field(init=False, repr=False, compare=False)


@dataclass(frozen=True, init=False)
class Twist(Stamped):
    """An end-effector twist: hold this velocity until the next command or the timeout.

    Attributes:
        v: [v_x, v_y, v_z, ω_x, ω_y, ω_z] (6,) [m/s, rad/s]: the tool point's linear velocity
            and the tool's angular velocity.
        frame: ``"base"`` (components in the robot's base/world axes) or ``"tool"`` (in the
            tool frame's axes, rotated into the base at each tick).
        stamp, seq, source, finite: As :class:`Stamped` (keyword-only).
    """

    v: np.ndarray
    frame: str = "base"

    def __init__(
        self,
        v: object,
        frame: str = "base",
        *,
        stamp: float | None = None,
        seq: int | None = None,
        source: str = "",
    ) -> None:
        if frame not in FRAMES:
            raise CommandError(f"Twist.frame must be one of {', '.join(FRAMES)}, got {frame!r}")
        self.__dict__["frame"] = frame
        _fill(self, "v", _vector(v, 6, "Twist.v [m/s, rad/s]"), stamp, seq, source)


@dataclass(frozen=True, init=False)
class PoseTarget(Stamped):
    """A tip pose to go to and hold (world frame).

    Attributes:
        pose: 4×4 homogeneous transform [m] (a ``pinocchio.SE3`` is converted); the rotation
            must be orthonormal with det 1 (checked when finite).
        stamp, seq, source, finite: As :class:`Stamped` (keyword-only).
    """

    pose: np.ndarray

    def __init__(
        self, pose: object, *, stamp: float | None = None, seq: int | None = None, source: str = ""
    ) -> None:
        value = pose
        if hasattr(value, "homogeneous"):
            value = value.homogeneous
        try:
            T = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise CommandError(f"PoseTarget.pose must be a 4×4 matrix or a pinocchio.SE3, got {value!r}") from exc
        if T.shape != (4, 4):
            raise CommandError(f"PoseTarget.pose must be a 4×4 homogeneous matrix, got shape {T.shape}")
        m = T.ravel().tolist()
        finite = all(map(math.isfinite, m))
        if finite:
            if max(abs(m[12]), abs(m[13]), abs(m[14]), abs(m[15] - 1.0)) > 1e-6:
                raise CommandError(f"PoseTarget.pose must have bottom row [0, 0, 0, 1], got {m[12:]}")
            if not _rotation_ok(m):  # as_rotation says why (or, within rounding at the tolerance, accepts)
                try:
                    as_rotation(T[:3, :3], "the rotation of PoseTarget.pose")
                except ValueError as exc:
                    raise CommandError(str(exc)) from exc
        _fill(self, "pose", T, stamp, seq, source, finite)


@dataclass(frozen=True, init=False)
class JointJog(Stamped):
    """Joint velocities to hold: dq (n,) [rad/s or m/s], one per controlled joint.

    Attributes:
        dq: Joint-velocity command (n,) [rad/s or m/s] (length checked at submit).
        stamp, seq, source, finite: As :class:`Stamped` (keyword-only).
    """

    dq: np.ndarray

    def __init__(
        self, dq: object, *, stamp: float | None = None, seq: int | None = None, source: str = ""
    ) -> None:
        _fill(self, "dq", _vector(dq, None, "JointJog.dq [rad/s]"), stamp, seq, source)


Command = Twist | PoseTarget | JointJog
"""Any servo command."""
