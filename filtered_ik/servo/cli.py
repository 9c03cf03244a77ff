"""``filtered-ik servo``: run a scripted command stream through the servo against a robot
interface and print the loop's statistics (the top-level CLI adds this sub-command)."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidParameterError, OutputError
from ..validation import choice
from .servo import DEFAULT_ACCELERATION, DEFAULT_TIMEOUT, Servo, servo_limits
from .status import ServoStatus
from .streams import GENERATORS, CommandStream, generator, load_stream

INTERFACES = ("kinematic", "mujoco", "process")
"""Robot interfaces the CLI can drive."""
CLOCKS = ("real", "sim")
"""``real``: the real-time loop on the wall clock; ``sim``: lock-step as fast as possible."""


def _number(accept: Callable[[float], bool], want: str) -> Callable[[str], float]:
    """An argparse type: a number that ``accept`` takes; else "expected ``want``"."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not accept(x):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return x

    return parse


_positive = _number(lambda x: math.isfinite(x) and x > 0, "a finite number > 0")
_fraction = _number(lambda x: 0.0 <= x < 1.0, "a probability in [0, 1)")
_non_negative = _number(lambda x: math.isfinite(x) and x >= 0, "a finite number >= 0")


def add_parser(sub: Any) -> None:
    """Add the ``servo`` sub-command to the top-level sub-parsers ``sub``."""
    p = sub.add_parser(
        "servo", help="drive an arm from a scripted command stream in real time; print the statistics"
    )
    p.add_argument("--robot", default="panda", help="bundled arm or URDF path [panda]")
    p.add_argument("--interface", default="kinematic", help=f"{', '.join(INTERFACES)} [kinematic]")
    p.add_argument(
        "--plant", default="kinematic", help="plant inside --interface process: kinematic or mujoco [kinematic]"
    )
    p.add_argument("--controller", default="filtered", help="a registered controller [filtered]")
    p.add_argument("--task", default="pose", help="pose or position [pose]")
    p.add_argument(
        "--stream", default="push-out", help=f"{', '.join(GENERATORS)}, or a JSON command-stream file [push-out]"
    )
    p.add_argument("--speed", type=_positive, default=0.2, help="push-out tool speed [m/s] [0.2]")
    p.add_argument("--past", type=_non_negative, default=0.3, help="push-out: how far past full reach [m] [0.3]")
    p.add_argument("--duration", type=_positive, help="run time [s] [the stream's, plus the stop]")
    p.add_argument("--rate", type=_positive, default=1000.0, help="servo rate [Hz] [1000]")
    p.add_argument("--command-rate", type=_positive, default=100.0, help="commands sent per second [100]")
    p.add_argument("--timeout", type=_positive, default=DEFAULT_TIMEOUT, help="command timeout [s] [0.1]")
    p.add_argument(
        "--acceleration",
        type=_positive,
        default=DEFAULT_ACCELERATION,
        help=f"joint acceleration limit [rad/s²] [{DEFAULT_ACCELERATION:g}]",
    )
    p.add_argument("--clock", default="real", help="real (real-time loop) or sim (lock-step, fast) [real]")
    p.add_argument("--drop", type=_fraction, default=0.0, help="process: injected message loss [0]")
    p.add_argument("--jitter", type=_non_negative, default=0.0, help="process: injected state jitter [s] [0]")
    p.add_argument("--latency", type=_non_negative, default=0.0, help="process: injected latency each way [s] [0]")
    p.add_argument(
        "--robot-timeout", type=_positive, default=0.1, help="process: the robot's own command watchdog [s] [0.1]"
    )
    p.add_argument(
        "--priority",
        type=_number(lambda x: x == int(x) and 1 <= x <= 99, "an integer priority 1..99"),
        help="run the real-time loop under SCHED_FIFO at this priority (Linux, needs CAP_SYS_NICE) [off]",
    )
    p.add_argument("--npz", type=Path, help="write the session log as NPZ (for `filtered-ik view`)")


def build_interface(args: argparse.Namespace, robot: Any, dt: float) -> Any:
    """The robot interface the flags ask for."""
    interface = choice(args.interface, INTERFACES, "--interface")
    clock = choice(args.clock, CLOCKS, "--clock")
    if interface == "process" and clock == "sim":
        raise InvalidParameterError("--interface process runs on its own clock: use --clock real")
    wall = time.monotonic if clock == "real" else None
    if interface == "kinematic":
        from .interface import KinematicRobot

        return KinematicRobot(robot, dt, clock=wall)
    if interface == "mujoco":
        from .mujoco_robot import MujocoRobot

        return MujocoRobot(robot, dt, clock=wall)
    from .robot_process import RobotProcess

    plant = choice(args.plant, ("kinematic", "mujoco"), "--plant")
    return RobotProcess(
        robot,
        dt,
        plant=plant,
        drop=args.drop,
        jitter=args.jitter,
        latency=args.latency,
        command_timeout=args.robot_timeout,
    )


def build_stream(args: argparse.Namespace, robot: Any) -> CommandStream:
    if args.stream in GENERATORS:
        return generator(args.stream, robot, speed=args.speed, past=args.past)
    return load_stream(args.stream, robot)


class FakeClock:
    """A clock [s] that reads what it is set to (lock-step runs)."""

    t = 0.0

    def __call__(self) -> float:
        return self.t


def run_sim(servo: Servo, clock: FakeClock, stream: CommandStream, duration: float, command_rate: float) -> None:
    """Lock-step: tick k at t = k·dt on the servo's fake ``clock``, commands every 1/command_rate."""
    every = max(1, round(servo.rate / command_rate))
    for k in range(round(duration / servo.dt) + 1):
        t = k * servo.dt
        clock.t = t
        if k % every == 0:
            cmd = stream.command(t, stamp=t, seq=k)
            if cmd is not None:
                servo.submit(cmd)
        servo.step_once(t)


def run_real(servo: Servo, stream: CommandStream, duration: float, command_rate: float) -> None:
    """The real-time loop in its thread; this thread sends the stream at ``command_rate``."""
    period = 1.0 / command_rate
    with servo:
        t0 = time.monotonic()
        k = 0
        while True:
            now = time.monotonic()
            t = now - t0
            if t >= duration:
                break
            cmd = stream.command(t, stamp=now, seq=k)
            if cmd is not None:
                servo.submit(cmd)
            k += 1
            time.sleep(max(0.0, t0 + k * period - time.monotonic()))


def report(servo: Servo) -> list[str]:
    """The run's summary lines."""
    log = servo.log()
    robot = servo.robot
    lines = [servo.stats().line() + ("" if servo.scheduling == "normal" else f" [{servo.scheduling}]")]
    counts = {s.name: c for s, c in servo.status_counts.items() if c}
    lines.append("status ticks: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    d = servo.drops
    lines.append(
        f"commands: {servo.accepted} accepted, dropped {d.late} late, {d.out_of_order} out of order, "
        f"{d.non_finite} non-finite"
    )
    if len(log):
        ratio = np.abs(log.dq) / robot.velocity_limit
        j = int(np.argmax(ratio.max(axis=0)))
        acc = float(np.abs(np.diff(log.dq, axis=0)).max() / log.log_period) if len(log) > 1 else 0.0
        lines.append(
            f"peak joint speed {100 * ratio.max():.1f} % of its URDF limit (joint {j + 1}); peak |Δu|/dt "
            f"{acc:.3g} rad/s² (limit {float(servo.acceleration.max()):g}); peak tracking error "
            f"{float(log.error.max()) * 1e3:.2f} mm"
        )
    lines.append(f"final status: {servo.status.name}" + (f" — {servo.fault}" if servo.fault else ""))
    return lines


def cmd_servo(args: argparse.Namespace) -> int:
    """Run the ``servo`` sub-command; 0 when it ends without a fault, 1 with one."""
    from ..controllers import registry
    from ..robot.bundled import load_robot

    robot = load_robot(args.robot)
    choice(args.task, ("pose", "position"), "--task")
    if args.npz is not None and not Path(args.npz).resolve().parent.is_dir():
        raise OutputError(f"cannot write {args.npz}: its folder does not exist")
    dt = 1.0 / args.rate
    entry = registry.spec(args.controller)
    stream = build_stream(args, robot)
    interface = build_interface(args, robot, dt)
    try:
        ctrl = entry.cls(robot, dt, task=args.task, limits=servo_limits(robot, args.acceleration))
        fake = FakeClock()
        sim = args.clock == "sim"
        servo = Servo(
            ctrl,
            interface,
            timeout=args.timeout,
            acceleration=args.acceleration,
            clock=fake if sim else time.monotonic,
            priority=None if args.priority is None else int(args.priority),
        )
        duration = args.duration or stream.duration + args.timeout + servo.deceleration_time + 0.2
        print(
            f"servo: {robot.name} / {ctrl.name} / {stream.label} on {args.interface} "
            f"({args.clock} clock, {args.rate:g} Hz, {duration:.2f} s)"
        )
        if sim:
            run_sim(servo, fake, stream, duration, args.command_rate)
        else:
            run_real(servo, stream, duration, args.command_rate)
        for line in report(servo):
            print(line)
        if args.npz is not None:
            from ..sim.io import save_npz

            print(f"log: {save_npz(servo.log(), args.npz)}")
        return 1 if servo.status is ServoStatus.FAULT else 0
    finally:
        interface.close()
