"""The MuJoCo physics plant as a servo robot interface, stepped against the wall clock.

:class:`MujocoRobot` wraps :class:`~filtered_ik.plant.mujoco.MujocoPlant` (the arm's own URDF
dynamics behind joint servos): the servo's joint-velocity command is the servo reference, the
measured state is the simulated q and q̇. With a ``clock`` the physics catches up with real time
at every command (as many control periods as have elapsed, holding the previous command), so a
servo that misses deadlines sees the arm move on meanwhile, like a real one; without a clock it
is lock-step (one period per command: deterministic, for tests).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..errors import FilteredIKError, RobotInterfaceError
from ..plant.mujoco import MujocoPlant
from ..robot.model import Robot
from .interface import ArmInterface, Clock, RobotState
from .plant_stepper import PlantStepper

MAX_CATCH_UP = 100
"""Most control periods simulated at one command when the caller fell behind the clock."""


def physics_substeps(dt: float) -> int:
    """Physics steps per control period for a physics step of about 1 ms (the default servo
    gains are stable there; at 10 ms in one step they are not)."""
    return max(1, round(dt / 1e-3))


class MujocoRobot(ArmInterface):
    """The MuJoCo plant behind the :class:`~filtered_ik.servo.interface.RobotInterface` protocol.

    Args:
        robot: The arm.
        dt: Control period [s] (the servo's).
        q0: Start configuration [rad or m], default ``robot.default_q0``.
        clock: Wall clock [s] to step against (default ``time.monotonic``); ``None``: lock-step.
        **plant_options: Options of :class:`~filtered_ik.plant.mujoco.MujocoPlant` (interface,
            bandwidth, armature, ...); ``substeps`` defaults to :func:`physics_substeps`.
    """

    name = "mujoco"

    def __init__(
        self,
        robot: Robot,
        dt: float,
        q0: np.ndarray | None = None,
        *,
        clock: Clock | None = time.monotonic,
        **plant_options: Any,
    ) -> None:
        super().__init__(robot, dt, q0, clock=clock)
        plant_options.setdefault("substeps", physics_substeps(dt))
        self.plant = MujocoPlant(robot, dt, **plant_options)
        self.dt = self.plant.dt
        self._stepper = PlantStepper(self.plant, self.q0)
        self._u = np.zeros(robot.dof)
        self._t = 0.0  # simulated time [s]
        self._wall = None if clock is None else clock()
        self._fault = ""
        self.caught_up = 0
        """Control periods simulated beyond one per command (the caller fell behind real time)."""

    def _advance(self, periods: int) -> None:
        try:
            for _ in range(periods):
                self._stepper.step(self._u)
                self._t += self.dt
        except FilteredIKError as exc:  # diverged or unstable: the arm is in a protective stop
            self._fault = f"physics: {exc}"

    def read_state(self) -> RobotState:
        s = self._stepper
        return RobotState(self._t, s.q, s.dq, self._fault)

    def write_command(self, t: float, u: np.ndarray) -> None:
        if self._fault:
            return
        u = np.asarray(u, dtype=float)
        if u.shape != (self.robot.dof,) or not np.isfinite(u).all():
            raise RobotInterfaceError(f"MujocoRobot got a bad command {u!r}")
        if self._clock is None:
            self._u = u.copy()
            self._advance(1)
            return
        now = self._clock()
        assert self._wall is not None
        due = int((now - self._wall) / self.dt)
        if due > 0:  # catch up on the held command first, then take the new one
            periods = min(due, MAX_CATCH_UP)
            self.caught_up += max(0, periods - 1)
            self._advance(periods - 1)
            self._wall += due * self.dt
            self._u = u.copy()
            self._advance(1)
        else:
            self._u = u.copy()

    def settings(self) -> dict[str, Any]:
        return {
            **super().settings(),
            "clock": "lock-step" if self._clock is None else "wall",
            **self.plant.settings(),
        }
