"""What the servo drives: one protocol to read the measured state and write a stamped command.

A robot interface is anything with ``robot``, ``dt``, :meth:`RobotInterface.read_state`,
:meth:`RobotInterface.write_command` and :meth:`RobotInterface.close` — the ideal
:class:`KinematicRobot` here, :class:`~filtered_ik.servo.mujoco_robot.MujocoRobot` (physics
against the wall clock), :class:`~filtered_ik.servo.robot_process.RobotProcess` (a plant in
another process behind ZeroMQ) or an adapter around a real arm's SDK (docs/servo.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol, TypeVar, runtime_checkable

import numpy as np

from ..errors import InvalidParameterError
from ..robot.model import Robot
from ..validation import positive
from .compiled_box import entry_point, hold_and_step


class RobotState(NamedTuple):
    """What the robot measured (immutable: a named tuple, cheap to build at every tick).

    Attributes:
        t: Time of the measurement on the robot's clock [s].
        q: Measured joint configuration (n,) [rad or m].
        dq: Measured joint velocity (n,) [rad/s or m/s].
        fault: Empty when the robot is fine; otherwise it is in a protective stop and the text
            says why (the servo then reports ``FAULT`` and stops commanding motion).
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    fault: str = ""


@runtime_checkable
class RobotInterface(Protocol):
    """A robot the servo can drive (see the module docstring)."""

    robot: Robot
    dt: float

    def read_state(self) -> RobotState:
        """The latest measured state (must not block longer than about one period; raise
        :class:`~filtered_ik.errors.RobotInterfaceError` when the robot is unreachable)."""
        ...

    def write_command(self, t: float, u: np.ndarray) -> None:
        """Command joint velocities ``u`` (n,) [rad/s], stamped ``t`` on the servo's clock [s];
        held until the next command."""
        ...

    def close(self) -> None:
        """Release the robot (idempotent)."""
        ...


_A = TypeVar("_A", bound="ArmInterface")
_new_tuple = tuple.__new__
_FLOAT64 = np.dtype(np.float64)
_C1 = (8,)  # the strides of a contiguous float64 vector
Clock = Callable[[], float]
"""A time source [s]."""


class ArmInterface:
    """What the bundled robot interfaces share: the arm, its period ``dt`` [s] and its checked
    start configuration ``q0`` [rad or m] (default ``robot.default_q0``), ``close()``,
    ``settings()`` for the log and the context manager, and the ``clock`` the arm steps against
    [s] (``None``: lock-step, where the interface has one). Subclasses add ``read_state`` and
    ``write_command`` and set up their own state in :meth:`_start` (an adapter for a real arm
    need not derive from it: the protocol is enough)."""

    name = "interface"

    def __init__(
        self, robot: Robot, dt: float, q0: np.ndarray | None = None, *, clock: Clock | None = None
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError(
                f"{type(self).__name__} needs a Robot (filtered_ik.load_robot), got {robot!r}"
            )
        self.robot = robot
        self.dt = positive(dt, "dt", "s")
        self.q0 = robot.check_configuration(robot.default_q0 if q0 is None else q0, what="q0").copy()
        self._clock = clock
        self._start()

    def _start(self) -> None:
        """The subclass's own state, after the checked ``robot``, ``dt``, ``q0`` and ``clock``."""

    def close(self) -> None:
        """Release the robot (idempotent)."""

    def settings(self) -> dict[str, Any]:
        """For the log's metadata."""
        return {"interface": self.name}

    def __enter__(self: _A) -> _A:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class KinematicRobot(ArmInterface):
    """The ideal arm q̇ = u.

    Lock-step (default, ``clock=None``): each :meth:`write_command` advances the arm by exactly
    one period, q ← q + dt·u, as :func:`filtered_ik.simulate` does, so a servo run is
    deterministic and comparable with an offline simulation. With a ``clock`` (e.g.
    ``time.monotonic``) the arm integrates the held command over the real time between calls.

    Args:
        robot: The arm.
        dt: Period [s] (the servo's).
        q0: Start configuration [rad or m], default ``robot.default_q0``.
        clock: ``None`` for lock-step, else a function returning the time [s].
    """

    name = "kinematic"

    def _start(self) -> None:
        self._q = self.q0.copy()
        self._u = np.zeros(self.robot.dof)
        self._t = 0.0 if self._clock is None else self._clock()
        self._t0 = self._t
        z = np.zeros(self.robot.dof)
        # the compiled entry of the lock-step period for its (contiguous float64) arguments:
        # numba's dispatcher would type all four on every call
        self._step = entry_point(hold_and_step, (z, z, z, 1.0)) or hold_and_step

    def _advance_to(self, now: float) -> None:
        elapsed = now - self._t
        if elapsed > 0.0:
            self._q += elapsed * self._u
            self._t = now

    def read_state(self) -> RobotState:
        if self._clock is not None:
            self._advance_to(self._clock())
        # the named tuple built directly (its generated __new__ is a Python call: ~1 µs a tick)
        return _new_tuple(RobotState, (self._t - self._t0, self._q.copy(), self._u.copy(), ""))

    def write_command(self, t: float, u: np.ndarray) -> None:
        if self._clock is None:
            if type(u) is np.ndarray and u.dtype is _FLOAT64 and u.shape == self._u.shape and u.strides == _C1:
                self._step(self._q, self._u, u, self.dt)
            else:
                self._u[:] = u
                self._q += self.dt * self._u
            self._t += self.dt
        else:
            self._advance_to(self._clock())
            self._u[:] = u

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), "clock": "lock-step" if self._clock is None else "wall"}


def monotonic() -> float:
    """The servo's default clock [s] (``time.monotonic``: system-wide on Linux, so stamps of
    commands from other processes on the same machine compare)."""
    return time.monotonic()
