"""The joint limits of a URDF arm: position, velocity and (user-given) acceleration bounds."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from ..errors import InvalidParameterError, ShapeError
from ..robot.model import Robot
from ..validation import frozen, non_negative
from .base import Limit


class _FixedOnceBuilt:
    """A built-in limit is fixed once built: the compiled box (:mod:`filtered_ik.limits.compiled`)
    copies its values when a controller is made, so a later ``lim.gain = …`` would change the
    command only on the numpy path. Setting an attribute after ``__init__`` is refused, and its
    arrays are read-only (:func:`_frozen`): ``lim.limit[:] = nan`` would pass the constructor's
    checks by (NaN, negative or crossed bounds used silently)."""

    _built = False

    def __setattr__(self, name: str, value: object) -> None:
        if self._built:
            raise InvalidParameterError(
                f"{type(self).__name__} is fixed once built (the controllers' compiled box holds its values); "
                f"build a new {type(self).__name__}(robot, ...) and controller instead of setting {name!r}"
            )
        super().__setattr__(name, value)

    def _done(self) -> None:
        object.__setattr__(self, "_built", True)

    def _frozen(self, value: np.ndarray, what: str) -> np.ndarray:
        """A read-only copy of the validated ``value`` (:func:`~filtered_ik.validation.frozen`)
        whose write error says how to change it."""
        name = type(self).__name__
        return frozen(
            value,
            f"{name}.{what} is read-only (its constructor checked it, the controllers' compiled box holds it); "
            f"build a new {name}(robot, ...) and controller to change the limit",
        )


def _per_joint(value: float | np.ndarray, n: int, what: str, unit: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 else None
    if arr is None:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (n,):
            raise ShapeError(f"{what} must be a scalar or have one value per joint ({n},), got {arr.shape}")
    if np.isnan(arr).any() or (arr <= 0).any():
        raise InvalidParameterError(f"{what} must be > 0 [{unit}] on every joint, got {arr.tolist()}")
    return arr


class PositionLimit(_FixedOnceBuilt, Limit):
    """Joint position bounds lower ≤ q ≤ upper (the URDF's, shrunk by ``margin``).

    The box on the command covers only a fraction ``gain`` of the remaining distance per tick:

        lo = gain · (lower + margin − q) / dt,   hi = gain · (upper − margin − q) / dt

    so q approaches a bound geometrically (the distance shrinks at least by (1 − gain) per tick)
    instead of hitting it at full speed; ``gain = 1`` is the plain one-step bound. The box always
    contains u = 0 (a joint found outside its bounds may stop but is never pushed), so the box
    of position and velocity limits is never empty. Continuous joints are unbounded.

    Args:
        robot: The arm (bounds from its URDF: ``robot.lower``, ``robot.upper``).
        margin: Distance kept from each bound [rad or m], ≥ 0.
        gain: Fraction of the remaining distance one tick may cover, in (0, 1] (default 0.5,
            like Pink's configuration-limit gain).
    """

    name: ClassVar[str] = "position"
    logged_as: ClassVar[Literal["position", "velocity", "other"]] = "position"

    def __init__(self, robot: Robot, *, margin: float = 0.0, gain: float = 0.5) -> None:
        margin = non_negative(margin, "margin", "rad or m")
        if not 0.0 < gain <= 1.0:
            raise InvalidParameterError(f"gain must be in (0, 1] (fraction of the distance per tick), got {gain}")
        lower = robot.lower + margin
        upper = robot.upper - margin
        if np.isnan(lower).any() or np.isnan(upper).any() or np.any(lower > upper):
            raise InvalidParameterError(
                f"margin {margin} is more than half the range of a joint of {robot.name} "
                "(or its URDF bounds are NaN); give a margin below half the smallest range"
            )
        self.lower = self._frozen(lower, "lower")
        self.upper = self._frozen(upper, "upper")
        # plain read-only views for the per-tick arithmetic (no subclass dispatch per ufunc)
        self._plain = (self.lower.view(np.ndarray), self.upper.view(np.ndarray))
        self.gain = float(gain)
        self.margin_value = margin
        self._done()

    def bounds(self, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.gain / dt
        lower, upper = self._plain
        lo = np.minimum(c * (lower - q), 0.0)
        hi = np.maximum(c * (upper - q), 0.0)
        return lo, hi

    def __repr__(self) -> str:
        return f"PositionLimit(margin={self.margin_value:g}, gain={self.gain:g})"


class VelocityLimit(_FixedOnceBuilt, Limit):
    """|u_i| ≤ scale · v_max,i, v_max the URDF velocity limits [rad/s or m/s].

    Args:
        robot: The arm (``robot.velocity_limit``; joints without one are unbounded).
        scale: Fraction of the URDF limit to allow, in (0, 1].
        limit: Explicit limits instead of the URDF's [rad/s or m/s] (scalar or per joint).
    """

    name: ClassVar[str] = "velocity"
    logged_as: ClassVar[Literal["position", "velocity", "other"]] = "velocity"

    def __init__(self, robot: Robot, *, scale: float = 1.0, limit: float | np.ndarray | None = None) -> None:
        if not 0.0 < scale <= 1.0:
            raise InvalidParameterError(f"scale must be in (0, 1], got {scale}")
        base = robot.velocity_limit if limit is None else _per_joint(limit, robot.dof, "velocity limit", "rad/s")
        limit = scale * np.asarray(base, dtype=float)
        if limit.shape != (robot.dof,) or np.isnan(limit).any() or (limit < 0).any():
            raise InvalidParameterError(
                f"velocity limits must be ≥ 0 [rad/s or m/s] on each of the {robot.dof} joints "
                f"(inf where a joint has none), got {limit.tolist()!r:.80}"
            )
        self.limit = self._frozen(limit, "limit")
        self._lo = self._frozen(-limit, "limit")
        self._plain = (self._lo.view(np.ndarray), self.limit.view(np.ndarray))
        self.scale = float(scale)
        self._done()

    def bounds(self, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self._plain
        return lo.copy(), hi.copy()  # plain writable copies (e.g. for DAQP)

    def __repr__(self) -> str:
        return f"VelocityLimit(scale={self.scale:g})"


class AccelerationLimit(_FixedOnceBuilt, Limit):
    """|u − u_prev| / dt ≤ a_max: the command changes by at most a_max·dt per tick.

    URDFs carry no acceleration limits, so the user gives them. After a reset the arm is
    assumed at rest (u_prev = 0). Put it after :class:`PositionLimit` in the list: where it
    cannot stop a joint before its position bound, the position bound wins
    (:func:`~filtered_ik.limits.combine_bounds`).

    Args:
        robot: The arm.
        acceleration: a_max [rad/s² or m/s²], scalar or per joint.
    """

    name: ClassVar[str] = "acceleration"

    def __init__(self, robot: Robot, acceleration: float | np.ndarray) -> None:
        a_max = _per_joint(acceleration, robot.dof, "acceleration", "rad/s²")
        self.acceleration = self._frozen(a_max, "acceleration")
        self._plain = self.acceleration.view(np.ndarray)
        self._done()

    def bounds(self, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        step = self._plain * dt
        return u_prev - step, u_prev + step

    def __repr__(self) -> str:
        return f"AccelerationLimit(acceleration={self.acceleration.tolist()})"
