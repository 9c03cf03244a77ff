"""Shared pieces of the servo tests: a fake clock and a deterministic servo on the ideal arm."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import filtered_ik as fi
from filtered_ik.servo import KinematicRobot, Servo, ServoStatus, servo_limits
from filtered_ik.servo.commands import Command

DT = 4e-3  # 250 Hz keeps the deterministic runs short


@dataclass
class FakeClock:
    t: float = 0.0

    def __call__(self) -> float:
        return self.t


@dataclass
class Run:
    """What a deterministic run recorded per tick."""

    status: list[ServoStatus] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    tip: list[np.ndarray] = field(default_factory=list)
    target: list[np.ndarray | None] = field(default_factory=list)
    accepted: list[bool] = field(default_factory=list)

    @property
    def U(self) -> np.ndarray:
        return np.array(self.u)

    @property
    def Q(self) -> np.ndarray:
        return np.array(self.q)

    @property
    def P(self) -> np.ndarray:
        return np.array([T[:3, 3] for T in self.tip])


def make_servo(
    robot: fi.Robot, *, controller: str = "filtered", task: str = "pose", dt: float = DT, **kwargs: object
) -> tuple[Servo, FakeClock, KinematicRobot]:
    cls = fi.controllers.registry.spec(controller).cls
    ctrl = cls(robot, dt, task=task, limits=servo_limits(robot))
    bot = KinematicRobot(robot, dt)
    clock = FakeClock()
    return Servo(ctrl, bot, clock=clock, **kwargs), clock, bot  # type: ignore[arg-type]


def drive(
    servo: Servo,
    clock: FakeClock,
    steps: int,
    command: Callable[[int, float], Command | None],
    run: Run | None = None,
) -> Run:
    """``steps`` ticks; before tick k, ``command(k, t)`` (None: nothing sent) is submitted."""
    run = Run() if run is None else run
    k0 = len(run.status)
    for i in range(steps):
        k = k0 + i
        clock.t = k * servo.dt
        cmd = command(k, clock.t)
        if cmd is not None:
            run.accepted.append(servo.submit(cmd))
        run.status.append(servo.step_once(clock.t))
        snap = servo.snapshot()
        run.u.append(snap.u)
        run.q.append(snap.q)
        run.tip.append(snap.tip)
        run.target.append(snap.target)
    return run


def push_direction(robot: fi.Robot, q: np.ndarray | None = None) -> np.ndarray:
    """Unit vector from the shoulder (second joint) to the tip: pushing along it stretches the arm."""
    import pinocchio as pin

    q = robot.default_q0 if q is None else q
    data = robot.create_data()
    pin.forwardKinematics(robot.model, data, robot.to_pinocchio(q))
    shoulder = data.oMi[2].translation
    d = robot.fk(q) - shoulder
    return d / np.linalg.norm(d)


def assert_within_limits(robot: fi.Robot, run: Run, dt: float, acceleration: float, rtol: float = 1e-6) -> None:
    """Every command inside the velocity and acceleration limits, every q inside the position limits."""
    U, Q = run.U, run.Q
    vmax = robot.velocity_limit
    assert (np.abs(U) <= vmax * (1 + rtol)).all(), f"velocity over the limit by {np.max(np.abs(U) - vmax):.3g}"
    dU = np.abs(np.diff(U, axis=0, prepend=np.zeros((1, U.shape[1])))) / dt
    assert dU.max() <= acceleration * (1 + rtol), f"acceleration {dU.max():.6g} > {acceleration}"
    span = robot.upper - robot.lower
    fin = np.isfinite(span)
    tol = rtol * np.where(fin, span, 1.0)
    assert (Q[:, fin] >= robot.lower[fin] - tol[fin]).all() and (Q[:, fin] <= robot.upper[fin] + tol[fin]).all()
