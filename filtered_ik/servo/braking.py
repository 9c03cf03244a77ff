"""A joint limit that leaves room to brake: toward a position bound at distance x the speed is
at most what the acceleration limit can stop within x.

:class:`~filtered_ik.limits.PositionLimit` alone lets a joint run at full speed until a few ticks
before its bound and then stops it in those ticks — an acceleration far above any
:class:`~filtered_ik.limits.AccelerationLimit` (a joint jog at 2 rad/s into the Panda's joint-4
bound: 198 rad/s² at 250 Hz). :class:`BrakingLimit` bounds the speed by the discrete stopping
distance instead, so a command that keeps it, and the acceleration limit, comes to rest at the
bound without a spike.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from ..errors import InvalidParameterError
from ..limits import Limit
from ..robot.model import Robot
from ..validation import frozen, non_negative


class BrakingLimit(Limit):
    """|u| toward a bound ≤ the largest speed that braking at a_max stops within the distance.

    With d = a_max·dt (the speed change of one tick) and x the distance to the bound (less
    ``margin``), a joint braking from speed v covers dt·(v + (v − d) + (v − 2d) + …) ≈
    v²/(2a) + v·dt/2, so braking alone allows b(x) = −d/2 + sqrt(d²/4 + 2·a·x). The last stretch
    is the :class:`~filtered_ik.limits.PositionLimit`'s geometric approach (speed g·x/dt, which
    slows by g·v per tick: within a_max while v ≤ d/g), so the bound brakes to the start of it,
    x_g = d·dt/g², and then allows min(g·x/dt, d/g):

        v_max(x) = max(b(x − x_g), min(g·x/dt, d/g)).

    Continuous joints are unbounded; a joint outside its bounds may stop, never be pushed
    further out.

    Args:
        robot: The arm (URDF bounds).
        acceleration: a_max [rad/s² or m/s²], scalar or per joint (the servo's).
        gain: The position limit's gain g (:class:`~filtered_ik.limits.PositionLimit`, 0.5).
        margin: Distance kept from each bound [rad or m].
    """

    name: ClassVar[str] = "braking"
    logged_as: ClassVar[Literal["position", "velocity", "other"]] = "position"  # it keeps the position bounds

    def __init__(
        self, robot: Robot, acceleration: float | np.ndarray, *, gain: float = 0.5, margin: float = 0.0
    ) -> None:
        a_max = np.broadcast_to(np.asarray(acceleration, dtype=float), (robot.dof,))
        if not (np.isfinite(a_max).all() and (a_max > 0).all()):
            raise InvalidParameterError(
                f"BrakingLimit acceleration must be finite and > 0 [rad/s² or m/s²] on every joint, "
                f"got {a_max.tolist()}"
            )
        if not 0.0 < gain <= 1.0:
            raise InvalidParameterError(f"BrakingLimit gain must be in (0, 1] (the position limit's), got {gain}")
        self.gain = float(gain)
        m = non_negative(margin, "margin", "rad or m")
        if np.any(robot.lower + m > robot.upper - m):
            raise InvalidParameterError(f"margin {m} is more than half the range of a joint of {robot.name}")
        advice = "BrakingLimit arrays are read-only (checked when built); build a new BrakingLimit(robot, ...)"
        self.acceleration = frozen(a_max, advice)
        self.lower = frozen(robot.lower + m, advice)
        self.upper = frozen(robot.upper - m, advice)
        # plain read-only views for the per-tick arithmetic (no subclass dispatch per ufunc)
        self._a, self._lower, self._upper = (
            x.view(np.ndarray) for x in (self.acceleration, self.lower, self.upper)
        )

    def _speed(self, x: np.ndarray, dt: float) -> np.ndarray:
        d = self._a * dt
        g = self.gain
        xb = np.maximum(x - d * dt / (g * g), 0.0)
        brake = -0.5 * d + np.sqrt(0.25 * d * d + 2.0 * self._a * xb)
        return np.maximum(brake, np.minimum(g * np.maximum(x, 0.0) / dt, d / g))

    def bounds(self, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(invalid="ignore"):  # inf − inf on unbounded joints
            hi = self._speed(self._upper - q, dt)
            lo = -self._speed(q - self._lower, dt)
        hi = np.where(np.isfinite(self._upper), hi, np.inf)
        lo = np.where(np.isfinite(self._lower), lo, -np.inf)
        return lo, hi

    def margin(self, q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """min over joints of the braking speed left [rad/s] per step (negative: too fast to stop)."""
        lo, hi = self.bounds(q, u, dt)
        return np.minimum(hi - u, u - lo).min(axis=-1)

    def __repr__(self) -> str:
        return f"BrakingLimit(acceleration={self.acceleration.tolist()})"
