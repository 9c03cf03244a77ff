"""The servo: a controller run at a fixed rate against a robot, fed by streamed commands.

Each tick (:meth:`Servo.step_once`, or the real-time thread of :meth:`Servo.start`):

1. read the measured state from the robot interface (a fault or a dead interface → ``FAULT``);
2. take the newest accepted command; if none is fresh (``now − stamp > timeout``) decelerate to
   rest within the acceleration limits (``STOPPING_TIMEOUT``), then hold (``STOPPED``);
3. a :class:`~filtered_ik.servo.commands.Twist` moves the target pose by v·dt, a
   :class:`~filtered_ik.servo.commands.PoseTarget` sets it; either way the target is clamped to
   within ``max_lead`` [m] and ``max_lead_angle`` [rad] of the measured tip, so it never runs
   away from the arm (beyond reach or against a limit, reversing the command moves the arm
   back at once); the controller computes u from it, with the twist as feed-forward (less its
   outward part while clamped). A :class:`~filtered_ik.servo.commands.JointJog` is the command
   itself;
4. every command goes out inside the position, velocity and acceleration limits (the
   controller's ``limits``; an :class:`~filtered_ik.limits.AccelerationLimit` of
   :data:`DEFAULT_ACCELERATION` is added when the controller has none) and a
   :class:`~filtered_ik.servo.braking.BrakingLimit` (slow enough to stop before each position
   bound), so switching command kinds, resuming after a stop or switching controllers, or a
   jog into a joint limit never makes a jump;
5. write the command, stamped with the servo's clock; log the tick and its status.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..controllers.base import CompiledTick, Controller
from ..errors import CommandError, FilteredIKError, InvalidParameterError, RobotInterfaceError
from ..limits import AccelerationLimit, Limit, PositionLimit, VelocityLimit, combine_bounds
from ..robot.model import Robot
from ..validation import non_negative, positive
from .braking import BrakingLimit
from .channel import CommandChannel
from .commands import Command, JointJog, PoseTarget, Twist
from .compiled_box import (
    FLAG_KEEP,
    FLAG_READY,
    FUSED_ANGLE,
    FUSED_BAD_Q,
    FUSED_CONTROLLER,
    KIND_BASE,
    KIND_CLAMP,
    KIND_POSE,
    KIND_TOOL,
    P_SIZE,
    P_SKIP,
    PRE_ANGLE,
    PRE_BAD_Q,
    PRE_CLAMPED,
    PRE_NEED_TIP,
    STATUS_CODES,
    Kernels,
    entry_point,
    fused_arguments,
    joint_reach,
    kernels,
    layout,
    prev_size,
    write_box,
)
from .interface import RobotInterface, RobotState
from .realtime import set_fifo, set_timer_slack
from .session_log import DEFAULT_LOG_CAPACITY, Measured, SessionLog, fill_row, snap_width
from .stats import DEFAULT_CAPACITY, RealTimeStats, TickStats
from .status import STATUS_BY_CODE, ServoStatus

logger = logging.getLogger("filtered_ik.servo")

DEFAULT_ACCELERATION = 10.0
"""Default joint acceleration limit of a servo [rad/s² or m/s²], every joint: 2/3 of the Panda's
mean datasheet joint acceleration (15/7.5/10/12.5/15/20/20 rad/s²; give a real Panda its
per-joint values, its joint 2 allows only 7.5). From its 2.175 rad/s limit a Panda joint stops in
0.22 s. Measured (tests/test_servo.py push-out, 250 Hz, filtered inverse): with 5 rad/s² the
loop limit-cycles beyond reach (the joint-space gain ~1/σ² outruns the acceleration: |u| swings
±1.7 rad/s and a reversed command waits for the swing); from 10 rad/s² it settles (|u| < 0.1 rad/s)
and a reversed command moves the tip back in 1–2 ticks."""
DEFAULT_TIMEOUT = 0.1
"""Command timeout [s] (MoveIt Servo's ``incoming_command_timeout``)."""
DEFAULT_MAX_LEAD = 0.05
"""How far the target may lead the measured tip [m]."""
DEFAULT_MAX_LEAD_ANGLE = 0.3
"""How far the target's orientation may lead the tip's [rad]."""
DEFAULT_SINGULAR_SIGMA = 0.02
"""σ_min of the task Jacobian under which the status is ``NEAR_SINGULAR`` [SI: m/rad rows]."""
SIGMA_EVERY = 10
"""Ticks between σ_min evaluations for controllers that do not report their singular values."""
DEFAULT_SPIN = 3e-4
"""The real-time loop sleeps until this long before each deadline, then spins [s]: Linux wakes
a sleeping thread within tens of µs once its timer slack is 1 µs (:mod:`~filtered_ik.servo.realtime`)."""
SWITCH_INTERVAL = 1e-4
"""The interpreter's switch interval while the real-time loop runs [s]: a thread holding the GIL
when the loop wakes is asked to hand it back after this long (the wake-up is :data:`DEFAULT_SPIN`
before the deadline, so that wait is absorbed). The loop's own compiled calls keep the GIL."""
MAX_SOURCES = 256
"""Command sources whose sequence numbers are remembered."""
POLL_RESERVE = 5e-4
"""The real-time loop reads its command channel (:meth:`Servo.listen`) right after each tick,
and starts reading a message only while at least this long is left before the next deadline
[s]: reading never delays a tick (measured in the 1 kHz loop under load, where caches are cold
after each sleep: an empty read 40 µs, one with a twist 270 µs p50, 600 µs at most)."""


def servo_limits(robot: Robot, acceleration: float | np.ndarray = DEFAULT_ACCELERATION) -> list[Limit]:
    """The limits a servoed controller should enforce: the URDF position and velocity limits and
    an acceleration limit a_max [rad/s²] (default :data:`DEFAULT_ACCELERATION`), in priority order.
    Pass them as ``Controller(..., limits=servo_limits(robot))``."""
    return [PositionLimit(robot), VelocityLimit(robot), AccelerationLimit(robot, acceleration)]


@dataclass(frozen=True)
class DropCounts:
    """Commands refused by :meth:`Servo.submit`.

    Attributes:
        late: Stamp older than the newest accepted command, or not within ``timeout`` of now.
        out_of_order: ``seq`` not above the last accepted one of the same source.
        non_finite: NaN or infinity anywhere in the command.
    """

    late: int = 0
    out_of_order: int = 0
    non_finite: int = 0

    @property
    def total(self) -> int:
        return self.late + self.out_of_order + self.non_finite


#: Commands whose values have the types a tick's have (warm_up compiles for exactly those).
_WARM_COMMANDS = (Twist(np.zeros(6), stamp=0.0), PoseTarget(np.eye(4), stamp=0.0))


def _kind_and_values(cmd: Twist | PoseTarget) -> tuple[int, np.ndarray]:
    """The compiled kernels' command kind (base or tool twist, pose) and its numbers (the
    twist [m/s, rad/s], or the 4×4 pose flattened [m])."""
    if type(cmd) is Twist:
        return (KIND_TOOL if cmd.frame == "tool" else KIND_BASE), cmd.v
    return KIND_POSE, cmd.pose.ravel()  # type: ignore[union-attr]


@dataclass(frozen=True)
class ServoSnapshot:
    """The servo at its last tick (arrays are copies of that tick's values).

    Attributes:
        status: The tick's :class:`ServoStatus`.
        t: Servo time of the tick [s] (since the first tick).
        q: Measured configuration (n,) [rad or m].
        u: Joint-velocity command sent (n,) [rad/s or m/s].
        tip: Measured tip pose, 4×4 [m].
        target: Target pose the controller tracked, 4×4 [m] (``None`` when not tracking one).
        sigma_min: Latest σ_min of the task Jacobian [SI].
        fault: Why the servo is in ``FAULT`` (empty otherwise).
        ticks: Ticks run up to and including this one (the tick counter).
        accepted: Commands accepted.
        drops: Commands dropped, by reason.
        stats: Timing over the last 1000 ticks.
        applied_seq: ``seq`` of the command this tick applied (``None``: no fresh command, or
            one sent without a ``seq``).
    """

    status: ServoStatus
    t: float
    q: np.ndarray
    u: np.ndarray
    tip: np.ndarray
    target: np.ndarray | None
    sigma_min: float
    fault: str
    ticks: int
    accepted: int
    drops: DropCounts
    stats: RealTimeStats
    applied_seq: int | None = None


_CARTESIAN, _JOG = "cartesian", "jog"
_jacobian = pin.computeFrameJacobian
_FLOAT64 = np.dtype(np.float64)
_perf_ns = time.perf_counter_ns
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_C1 = (8,)  # the strides of a contiguous float64 vector
_QUIET = (ServoStatus.TRACKING, ServoStatus.NEAR_SINGULAR, ServoStatus.JOINT_LIMITED, ServoStatus.TARGET_CLAMPED)


class Servo:
    """Run ``controller`` against ``robot_interface`` at a fixed rate, fed by :meth:`submit`.

    Args:
        controller: The controller (pose or position task); its ``dt`` is the servo period. Give
            it ``limits=servo_limits(robot)`` for task-keeping smoothing; the servo enforces the
            same limits (plus an acceleration limit when missing) on every command it sends.
        robot_interface: A :class:`~filtered_ik.servo.interface.RobotInterface`.
        rate: Loop rate [Hz]; must be 1/controller.dt (default).
        timeout: A command is fresh for this long after its stamp [s]; then the servo stops.
        max_lead: How far the target may lead the measured tip [m].
        max_lead_angle: How far the target orientation may lead the tip's [rad].
        acceleration: a_max [rad/s²] of the servo's own limit when the controller has no
            :class:`~filtered_ik.limits.AccelerationLimit` (default :data:`DEFAULT_ACCELERATION`).
        singular_sigma: σ_min threshold of ``NEAR_SINGULAR`` [SI].
        log_capacity: Logged ticks kept (a ring: flat memory).
        log_every: Log every k-th tick.
        stats_capacity: Ticks kept for the timing percentiles.
        clock: Time source [s] for stamps and freshness (default ``time.monotonic``; a fake
            clock makes :meth:`step_once` runs deterministic).
        spin: The real-time loop sleeps until this long before a deadline, then spins [s]
            (default :data:`DEFAULT_SPIN`).
        priority: Run the loop thread under ``SCHED_FIFO`` at this priority (1–99; Linux, needs
            ``CAP_SYS_NICE``); ``None`` (default): the normal policy. Refused, the loop runs
            anyway and :attr:`scheduling` says why (:mod:`~filtered_ik.servo.realtime`).
        compiled: Run the servo's own per-tick work in compiled calls where numba is available
            (:mod:`~filtered_ik.servo.compiled_box`); ``False``: the numpy path (the same
            numbers, several times the cost). :attr:`backend` says which runs.
    """

    def __init__(
        self,
        controller: Controller,
        robot_interface: RobotInterface,
        *,
        rate: float | None = None,
        timeout: float = DEFAULT_TIMEOUT,
        max_lead: float = DEFAULT_MAX_LEAD,
        max_lead_angle: float = DEFAULT_MAX_LEAD_ANGLE,
        acceleration: float | np.ndarray = DEFAULT_ACCELERATION,
        singular_sigma: float = DEFAULT_SINGULAR_SIGMA,
        log_capacity: int = DEFAULT_LOG_CAPACITY,
        log_every: int = 1,
        stats_capacity: int = DEFAULT_CAPACITY,
        clock: Callable[[], float] = time.monotonic,
        spin: float | None = None,
        priority: int | None = None,
        compiled: bool = True,
    ) -> None:
        if not isinstance(controller, Controller):
            raise InvalidParameterError(f"Servo needs a filtered_ik Controller, got {type(controller).__name__}")
        for attr in ("read_state", "write_command", "close"):
            if not callable(getattr(robot_interface, attr, None)):
                raise InvalidParameterError(
                    f"robot_interface must have read_state(), write_command(t, u) and close(); "
                    f"{type(robot_interface).__name__} has no {attr}()"
                )
        self.robot = controller.robot
        iface_robot = getattr(robot_interface, "robot", None)
        if isinstance(iface_robot, Robot) and iface_robot.dof != self.robot.dof:
            raise InvalidParameterError(
                f"the robot interface drives {iface_robot.dof} joints, the controller {self.robot.dof}"
            )
        self.dt = controller.dt
        if rate is not None and abs(positive(rate, "rate", "Hz") * self.dt - 1.0) > 1e-9:
            raise InvalidParameterError(
                f"rate {rate:g} Hz does not match the controller's dt = {self.dt:g} s; build the "
                f"controller with dt = 1/rate = {1.0 / rate:g} s"
            )
        self.rate = 1.0 / self.dt
        self.interface = robot_interface
        self.timeout = positive(timeout, "timeout", "s")
        self.max_lead = positive(max_lead, "max_lead", "m")
        self.max_lead_angle = positive(max_lead_angle, "max_lead_angle", "rad")
        self._cos_lead = 1.0 + 2.0 * math.cos(min(self.max_lead_angle, math.pi)) + 1e-12  # trace at the lead
        self.singular_sigma = non_negative(singular_sigma, "singular_sigma", "SI")
        self.spin = non_negative(DEFAULT_SPIN if spin is None else spin, "spin", "s")
        if priority is not None and (
            isinstance(priority, bool) or not isinstance(priority, int) or not 1 <= priority <= 99
        ):
            raise InvalidParameterError(
                f"priority must be an integer 1..99 (SCHED_FIFO) or None, got {priority!r}"
            )
        self.priority = priority
        self.scheduling = "normal"
        """How the loop thread was scheduled: ``"normal"``, ``"SCHED_FIFO <priority>"``, or why
        the requested priority was refused."""
        self._clock = clock
        n = self.robot.dof
        self._n = n
        self._shape = (n,)
        self._acceleration = acceleration
        self._kernels: Kernels | None = kernels(n) if compiled else None  # the compiled per-tick calls
        self._compiled_box: Any = False if self._kernels is None else self._kernels.box  # False: numpy
        self._box_out = np.zeros(n)
        # one workspace (compiled_box.layout): the tick's vectors are views of it
        self._lay = lay = layout(n)
        self._W = W = np.zeros(lay.size)
        self._ff = W[lay.ff : lay.ff + 6]  # the tick's feed-forward twist [m/s, rad/s], world axes
        self._ff3 = self._ff[:3]
        self._P = W[lay.P : lay.P + P_SIZE]  # constants of the compiled target update (compiled_box.P_*)
        self._P[:] = (self.dt, self.max_lead, self.max_lead_angle, self._cos_lead, 0.0, 0.0)
        # the previous compiled tick's tip pose and q, and each joint's reach (compiled_box.prev_size)
        self._prev = W[lay.prev : lay.prev + prev_size(n)]
        self._u = W[lay.u : lay.u + n]  # the last command sent [rad/s]
        self._B = W[lay.B : lay.B + 14 * n].reshape(7, 2 * n)  # the one-pass box's constants
        W[lay.sigma] = self.singular_sigma
        self._target = W[lay.target : lay.target + 12]  # target pose: position [m], then rotation row-major
        reach = joint_reach(self.robot)
        if reach is not None:
            self._prev[13 + n :] = reach
        self._reach_known = reach is not None
        self._eye4 = np.eye(4)
        self._sigma_one = np.full(1, math.inf)  # σ_min for controllers that report no singular values
        self._controller = controller
        # command intake (any thread): guarded by _lock
        self._lock = threading.Lock()
        self._pending: tuple[Command | None, float] = (None, -math.inf)  # newest accepted, its stamp
        self._newest = -math.inf  # stamp of the newest accepted command
        self._seqs: dict[str, int] = {}
        self._accepted = 0
        self._late = self._out_of_order = self._non_finite = 0
        self._next_controller: Controller | None = None
        self._channel: CommandChannel | None = None  # commands from other processes (listen())
        # tick state (the tick's thread only), guarded by _tick_lock against concurrent ticks
        self._tick_lock = threading.Lock()
        self._mode: str | None = None
        self._target_p = self._target[:3]
        self._target_R = self._target[3:].reshape(3, 3)
        self._has_target = False
        self._fault = ""
        self._status = ServoStatus.STOPPED
        self._sigma = math.inf
        self._sigma_in_row = False
        self._sigma_countdown = 0
        self._t0: float | None = None
        self._last_now: float | None = None
        self._data = self.robot.create_data()
        self._qpin = pin.neutral(self.robot.model)
        self._tip_id = self.robot.tip_frame_id
        self._direct_q = self.robot.model.nq == self.robot.model.nv
        self._oMf = self._data.oMf[self._tip_id]  # a reference into the workspace: each forward pass updates it
        # the last ticks' snapshot rows (session_log.snap_width); a reader copies the newest one
        self._snaps = W[lay.snaps : lay.snaps + 4 * snap_width(n)].reshape(4, snap_width(n))
        self._snap_k = -1  # the newest complete row is _snaps[_snap_k % 4]; -1: none yet
        w = 2 * n
        self._col_status, self._col_w, self._col_tipR, self._col_target = w + 12, w + 9, w + 13, w + 22
        self._col_sigma, self._col_has, self._col_seq = w + 34, w + 35, w + 36
        self._stats = TickStats(self.rate, stats_capacity)
        self._log = SessionLog(n, log_capacity, log_every)
        self._counts = self._W[lay.counts : lay.counts + STATUS_CODES]  # ticks per status code
        self._at_clamped = lay.clamped
        self._configure_limits(controller)
        # real-time thread
        self._thread: threading.Thread | None = None
        self._stop_event = threading.Event()
        self._halting = False  # stop(): ignore commands, bring the arm to rest, then end the loop
        self._loop_error: BaseException | None = None
        self.rate_warnings = 0
        """How many times the loop warned that it could not hold its rate."""

    # -- configuration --------------------------------------------------------------------------
    def _configure_limits(self, controller: Controller) -> None:
        limits = list(controller.limits)
        acc = next((lim for lim in limits if isinstance(lim, AccelerationLimit)), None)
        if acc is None:
            acc = AccelerationLimit(self.robot, self._acceleration)
            limits.append(acc)
        self._a_step = acc.acceleration * self.dt  # per-tick |Δu| bound [rad/s]
        # room to brake before each position bound, ranked right after the position limits
        positions = [(i, lim) for i, lim in enumerate(limits) if isinstance(lim, PositionLimit)]
        gain = min((lim.gain for _, lim in positions), default=1.0)
        braking = BrakingLimit(self.robot, acc.acceleration, gain=gain)
        at = positions[-1][0] + 1 if positions else 0
        limits.insert(at, braking)
        self._limits = limits
        self._position_limits = [lim for lim in limits if isinstance(lim, (PositionLimit, BrakingLimit))]
        kinds = [type(lim) for lim in limits]
        self._fast: tuple[Any, ...] | None = None  # constants of the one-pass box (see _box)
        self._qq = np.zeros(2 * self._n)
        if kinds in ([PositionLimit, BrakingLimit, VelocityLimit, AccelerationLimit],
                     [PositionLimit, BrakingLimit, AccelerationLimit]):  # fmt: skip
            pos = positions[0][1]
            vel = next((lim for lim in limits if isinstance(lim, VelocityLimit)), None)
            a = acc.acceleration
            d = a * self.dt
            self._fast = (
                np.r_[pos.upper, -pos.lower],  # bounds on [q; −q]
                pos.gain / self.dt,
                np.r_[a, a],
                np.r_[d, d],
                np.r_[d, d] * self.dt / pos.gain**2,  # start of the geometric stretch x_g
                np.r_[d, d] / pos.gain,
                np.full(self._n, np.inf) if vel is None else vel.limit,
            )
            B = self._B
            bound, c, a2, d2, xg, cap, vmax = self._fast
            B[0], B[1], B[2], B[3], B[4] = bound, a2, d2, xg, cap
            B[5, : self._n], B[5, self._n :], B[6, 0] = vmax, self._a_step, c
        self._pose_task = controller.m == 6
        self._P[4] = float(self._pose_task)
        # the tip pose from the controller's report: pose tasks (their report has the rotation)
        self._skip_tip = self._pose_task and self._reach_known
        self._P[P_SKIP] = float(self._skip_tip)
        self._prev[0] = 0.0
        self._prev_ok = False  # mirrors _prev[0] (a Python bool is cheaper to test)
        est = getattr(controller, "estimator", None)
        self._sigma_from = est if est is not None and hasattr(est, "singular_values") else None
        # the whole cartesian tick in one compiled call (compiled_box.servo_tick) where the
        # controller's tick is its compiled kernel and σ are the ones that kernel writes
        self._ctick: CompiledTick | None = None
        self._ctrl_limited = True  # the controller's limit status is not known to be free
        kern = self._kernels
        self._compiled_tick = kern is not None and bool(self._compiled_box) and self._fast is not None
        if kern is not None and kern.fused is not None and self._fast is not None and self._sigma_from is not None:
            ctick = controller.compiled_tick()
            box = None if ctick is None else ctick.box
            if box is None:
                self._W[self._lay.box] = 0.0
            fits = box is None or write_box(self._W, self._n, box.codes, box.gains, box.params)
            if ctick is not None and fits and self._sigma_from.singular_values is ctick.sigma:
                self._ctick = ctick
                self._fused_call: Callable[..., int] = kern.fused
                self._fused_entry: Callable[..., int] | None = None  # resolved after the first fused tick
                self._fused_resolved = False
                self._fused_static = fused_arguments(self._W, ctick, self._log.ring)
                self._fused_keep = FLAG_KEEP if ctick.keep_u_prev else 0
                self._skip_tip = False  # the controller's forward pass gives the tip pose first
                self._P[P_SKIP] = 0.0

    @property
    def backend(self) -> str:
        """``"compiled"`` where the servo's per-tick work runs in compiled calls, else ``"numpy"``."""
        return "compiled" if self._kernels is not None and self._compiled_box else "numpy"

    @property
    def fused(self) -> bool:
        """Each tracking tick of a twist or pose is one compiled call after the controller's
        forward pass (:func:`~filtered_ik.servo.compiled_box.servo_tick`: the controller's
        compiled tick is fused into the servo's); else the controller's :meth:`~filtered_ik.Controller.tick`
        runs between the servo's compiled calls."""
        return self._ctick is not None

    @property
    def controller(self) -> Controller:
        """The controller in use."""
        return self._controller

    @property
    def acceleration(self) -> np.ndarray:
        """The acceleration limit every command keeps [rad/s² or m/s²], per joint."""
        return self._a_step / self.dt

    @property
    def deceleration_time(self) -> float:
        """Longest time from the velocity limits to rest at the acceleration limits [s]
        (v_max / a_max, worst joint): the watchdog's stop takes at most this after the timeout."""
        vmax = np.full(self._n, np.inf)
        for lim in self._limits:
            if isinstance(lim, VelocityLimit):
                vmax = np.minimum(vmax, lim.limit)
        return float(np.max(vmax / self.acceleration))

    def set_controller(self, controller: Controller) -> None:
        """Switch to ``controller`` (same robot and dt) at the next tick, without a jump: it is
        reset and starts from the current target; the first commands are kept within the
        acceleration limit of the last one sent."""
        if not isinstance(controller, Controller):
            raise InvalidParameterError(f"set_controller needs a Controller, got {type(controller).__name__}")
        if controller.robot.dof != self._n or abs(controller.dt - self.dt) > 1e-12 * self.dt:
            raise InvalidParameterError(
                f"the new controller must drive the same robot at dt = {self.dt:g} s; it has "
                f"{controller.robot.dof} joints at dt = {controller.dt:g} s"
            )
        with self._lock:
            self._next_controller = controller

    # -- commands (any thread) ------------------------------------------------------------------
    def submit(self, command: Command) -> bool:
        """Offer a command; returns True when accepted (applied from the next tick on), False
        when dropped and counted: non-finite, out of order (``seq`` not increasing for its
        ``source``), or late (stamp older than the newest accepted one, or more than
        ``timeout`` away from now). Thread-safe; any rate (the newest accepted command wins).

        Raises :class:`~filtered_ik.errors.CommandError` for something that is not a command,
        or a :class:`JointJog` of the wrong length."""
        kind = type(command)
        if kind is not Twist and kind is not PoseTarget:
            if not isinstance(command, (Twist, PoseTarget, JointJog)):
                raise CommandError(
                    "submit() takes a Twist, PoseTarget or JointJog (filtered_ik.servo), "
                    f"got {type(command).__name__}"
                )
            if isinstance(command, JointJog) and command.dq.shape[0] != self._n:
                raise CommandError(
                    f"JointJog.dq must have {self._n} values (one per joint), got {command.dq.shape[0]}"
                )
        now = self._clock()
        with self._lock:
            if not command.finite:
                self._non_finite += 1
                return False
            source, seq = command.source, command.seq
            if seq is not None:
                last = self._seqs.get(source)
                if last is not None and seq <= last:
                    self._out_of_order += 1
                    return False
            stamp = command.stamp
            if stamp < self._newest or abs(now - stamp) > self.timeout:
                self._late += 1
                return False
            if seq is not None:
                if source not in self._seqs and len(self._seqs) >= MAX_SOURCES:
                    self._seqs.pop(next(iter(self._seqs)))
                self._seqs[source] = seq
            self._pending = (command, stamp)  # one reference: the tick reads it without the lock
            self._newest = stamp
            self._accepted += 1
        return True

    @property
    def drops(self) -> DropCounts:
        """Commands dropped so far, by reason."""
        with self._lock:
            return DropCounts(self._late, self._out_of_order, self._non_finite)

    @property
    def accepted(self) -> int:
        """Commands accepted so far."""
        return self._accepted

    def listen(self, endpoint: str | None = None, *, allow_remote: bool = False) -> CommandChannel:
        """Take commands from other processes too: open a :class:`~filtered_ik.servo.channel.CommandChannel`
        (ZeroMQ, signed messages; by default a private ``ipc://`` socket) that the loop reads
        without blocking after each tick, for the next, while at least :data:`POLL_RESERVE` is
        left before the next deadline (:meth:`step_once` before its tick). Each command
        read is offered to :meth:`submit`: the same acceptance, drops and watchdog. Hand
        ``channel.address`` to the sending process (:class:`~filtered_ik.servo.channel.CommandSender`);
        :meth:`close` closes the channel. One channel per servo."""
        if self._channel is not None and not self._channel.closed:
            raise InvalidParameterError("the servo already listens (servo.channel); close that channel first")
        self._channel = CommandChannel(self._n, endpoint, allow_remote=allow_remote)
        return self._channel

    @property
    def channel(self) -> CommandChannel | None:
        """The channel of :meth:`listen` (``None``: not listening)."""
        return self._channel

    def _poll_channel(self, until_ns: int | None = None) -> None:
        """Offer the commands waiting on the channel to :meth:`submit` (never raises); start
        reading a message only before ``until_ns`` [ns, ``time.monotonic_ns``]."""
        channel = self._channel
        if channel is None:
            return
        for cmd in channel.poll(until_ns=until_ns):
            try:
                self.submit(cmd)
            except Exception as exc:  # submit() refusing a command the channel let through
                channel.note_error(exc)

    # -- the tick ------------------------------------------------------------------------------
    def step_once(self, now: float | None = None) -> ServoStatus:
        """Run one tick at time ``now`` [s, the servo's clock; default ``clock()``] and return
        its status. Deterministic with a fake clock and a lock-step robot interface; do not
        mix with :meth:`start`."""
        if self._thread is not None:
            raise InvalidParameterError("the real-time loop is running: stop() it before step_once()")
        if self._channel is not None:
            self._poll_channel()
        now = self._clock() if now is None else float(now)
        start = _perf_ns()
        with self._tick_lock:
            status = self._tick_locked(now)
        self._stats.record(round(now * 1e9), _perf_ns() - start)
        return status

    def _tick_locked(self, now: float) -> ServoStatus:
        if self._t0 is None:
            self._t0 = now
        t = now - self._t0
        cmd, newest = self._pending  # one reference, replaced whole by submit(): no lock needed
        fresh = cmd is not None and now - newest <= self.timeout and not self._halting
        if self._next_controller is not None:
            with self._lock:
                new_controller, self._next_controller = self._next_controller, None
            if new_controller is not None:
                self._switch_controller(new_controller)
        try:
            state = self.interface.read_state()
        except RobotInterfaceError as exc:
            return self._faulted(t, f"robot interface: {exc}", None)
        except Exception as exc:  # an adapter's own error: report it, never crash the loop
            return self._faulted(t, f"robot interface raised {type(exc).__name__}: {exc}", None)
        q = state.q
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.strides != _C1:
            q = np.asarray(q, dtype=float)
            if q.ndim == 1 and q.strides != _C1:  # a strided view: the compiled kernels take contiguous q
                q = q.copy()
        if (
            fresh
            and self._mode == _CARTESIAN
            and self._compiled_tick
            and not self._fault
            and not state.fault
            and type(cmd) is not JointJog
            and q.shape == self._shape
        ):
            if self._ctick is not None:
                status = self._cartesian_fused(now, t, cmd, state, q)  # type: ignore[arg-type]
            else:
                status = self._cartesian_compiled(now, t, cmd, state, q)  # type: ignore[arg-type]
            if status is not None:
                return status
        self._prev[0] = 0.0  # the next compiled tick starts from its own tip pose
        self._prev_ok = False
        self._ctrl_limited = True  # a tick here may leave the controller's limit status set
        self._refresh_sigma()
        if q.shape != self._shape or not np.isfinite(q).all():
            return self._faulted(t, f"robot reported a bad configuration {q.tolist()}", None)
        if state.fault:
            self._fault = self._fault or f"robot: {state.fault}"
        tip_p, tip_R = self._forward(q)
        if self._fault:
            return self._faulted(t, self._fault, state, tip_p, tip_R)
        clamped = position_limited = velocity_limited = False
        error = rot_error = 0.0
        w = self._log_w()
        if not fresh:
            u, status = self._decelerate(q)
            self._mode = None
        elif isinstance(cmd, JointJog):
            if self._mode != _JOG:
                self._mode = _JOG
                self._has_target = False
            u = np.asarray(cmd.dq, dtype=float)
            u, position_limited = self._clip(q, u)
            status = ServoStatus.JOINT_LIMITED if position_limited else ServoStatus.TRACKING
        else:
            assert cmd is not None
            if self._mode != _CARTESIAN:  # (re)enter from the tip: no jump
                self._mode = _CARTESIAN
                self._controller.reset()
                self._target_p[:] = tip_p
                self._target_R[:] = tip_R
                self._has_target = True
            v = self._target_update(cmd, tip_R)
            clamped, v = self._clamp(tip_p, tip_R, v)
            try:
                report = self._controller.tick(
                    q,
                    self._target_p,
                    self._target_R if self._pose_task else None,
                    v if self._pose_task else v[:3],
                )
            except Exception as exc:  # NonFiniteError, or anything a user's controller raises
                self._fault = f"controller {self._controller.name} raised {type(exc).__name__}: {exc}"
                return self._faulted(t, self._fault, state, tip_p, tip_R)
            u, position_limited = self._clip(q, report.u)
            position_limited = position_limited or report.position_limited
            velocity_limited = report.velocity_limited
            error, rot_error, w = report.position_error, report.rotation_error, report.manipulability
            self._update_sigma(q)
            if position_limited:
                status = ServoStatus.JOINT_LIMITED
            elif self._sigma < self.singular_sigma:
                status = ServoStatus.NEAR_SINGULAR
            elif clamped:
                status = ServoStatus.TARGET_CLAMPED
            else:
                status = ServoStatus.TRACKING
        if self._mode != _CARTESIAN:
            self._update_sigma(q)
        try:
            self.interface.write_command(now, u)
        except RobotInterfaceError as exc:
            return self._faulted(t, f"robot interface: {exc}", None)
        except Exception as exc:
            return self._faulted(t, f"robot interface raised {type(exc).__name__}: {exc}", None)
        self._u[:] = u
        p_des = self._target_p if self._has_target else tip_p
        seq = cmd.seq if fresh and cmd is not None else None
        measured = (error, rot_error, w, position_limited, velocity_limited)
        self._finish(status, t, q, u, (tip_p, tip_R), p_des, measured, seq)
        return status

    def _cartesian_compiled(
        self, now: float, t: float, cmd: Twist | PoseTarget, state: RobotState, q: np.ndarray
    ) -> ServoStatus | None:
        """A tracking tick of a twist or pose command in compiled calls around the controller's
        tick (the same numbers as the numpy path of :meth:`_tick_locked`); ``None`` (nothing
        done) for a non-finite q, which that path reports. The tip pose comes from the
        controller's own forward pass (its report) unless the lead clamp may act this tick
        (:func:`~filtered_ik.servo.compiled_box.cartesian_pre`): one forward pass per tick."""
        kern = self._kernels
        assert kern is not None
        kind, values = _kind_and_values(cmd)
        H = None
        if kind == KIND_TOOL or not (self._prev_ok and self._skip_tip):
            H = self._tip_pose(q)
        code = kern.pre(q, self._eye4 if H is None else H, values, kind, self._W)
        if code & PRE_BAD_Q:
            return None
        if code & PRE_NEED_TIP:
            H = self._tip_pose(q)
            code = kern.pre(q, H, values, KIND_CLAMP, self._W)
        clamped = code & PRE_CLAMPED
        if code & PRE_ANGLE and H is not None and self._clamp_angle(H[:3, :3], self._ff):
            clamped = 1
        ctrl = self._controller
        try:
            if self._pose_task:
                report = ctrl.tick(q, self._target_p, self._target_R, self._ff)
            else:
                report = ctrl.tick(q, self._target_p, None, self._ff3)
        except Exception as exc:  # NonFiniteError, or anything a user's controller raises
            self._fault = f"controller {ctrl.name} raised {type(exc).__name__}: {exc}"
            return self._faulted(t, self._fault, state)
        if H is None:  # the controller's forward pass at this q
            tp, tR = report.position, report.rotation
        else:
            tp, tR = H[:3, 3], H[:3, :3]
        est = self._sigma_from
        if est is not None:
            sv = est.singular_values
        else:
            self._update_sigma(q)
            self._sigma_one[0] = self._sigma
            sv = self._sigma_one
        log = self._log
        k = self._snap_k + 1
        seq = cmd.seq
        row = log.next_row()
        code = kern.post(
            q, report.u, sv, self._W, self._snaps, k & 3, log.ring, row, tp, tR, t,
            report.position_error, report.rotation_error, report.manipulability, report.position_limited,
            report.velocity_limited, clamped, math.nan if seq is None else float(seq),
        )  # fmt: skip
        status = STATUS_BY_CODE[code]
        try:
            self.interface.write_command(now, self._u)
        except Exception as exc:  # the tick becomes a FAULT tick, as on the numpy path
            log.retract(row)
            self._counts[code] -= 1.0
            self._prev[0] = 0.0
            why = f"robot interface: {exc}" if isinstance(exc, RobotInterfaceError) else (
                f"robot interface raised {type(exc).__name__}: {exc}"
            )  # fmt: skip
            return self._faulted(t, why, None)
        self._snap_k = k
        self._prev_ok = True  # post recorded this tick's tip pose and q in _prev
        self._sigma = self._snaps[k & 3, self._col_sigma]
        if status is not self._status or not log.runs:
            self._status_changed(t, status)
        return status

    def _cartesian_fused(
        self, now: float, t: float, cmd: Twist | PoseTarget, state: RobotState, q: np.ndarray
    ) -> ServoStatus | None:
        """:meth:`_cartesian_compiled` as one compiled call (:func:`~filtered_ik.servo.compiled_box.servo_tick`)
        after the controller's forward pass (the tick's only one): the target update and lead
        clamp, the controller's compiled tick and limits' box, the servo's box, σ_min, the
        status and the log rows. The rare cases it hands back (the orientation clamp, a
        refused controller tick, a command outside the controller's box) finish here, as
        :meth:`_cartesian_compiled` does."""
        ct = self._ctick
        assert ct is not None
        flags, values = _kind_and_values(cmd)
        J = _jacobian(ct.model, ct.data, q, ct.frame, _LWA)  # also the tip's placement
        H = ct.tip.homogeneous
        log = self._log
        k = self._snap_k + 1
        seq = cmd.seq
        row = log.next_row()
        seqf = math.nan if seq is None else float(seq)
        flags |= self._fused_keep
        static = self._fused_static
        entry = self._fused_entry
        if entry is not None and q.strides == _C1 and values.strides == _C1:  # the types it was resolved for
            fused = entry
            code = fused(J, H, q, values, flags, k & 3, row, t, seqf, *static)
        else:
            fused = self._fused_call
            code = fused(J, H, q, values, flags, k & 3, row, t, seqf, *static)
            if not self._fused_resolved and q.strides == values.strides == _C1:  # once, now compiled
                self._fused_resolved = True
                self._fused_entry = entry_point(fused, (J, H, q, values, flags, k & 3, row, t, seqf, *static))
        W = self._W
        if code == FUSED_ANGLE:
            if self._clamp_angle(H[:3, :3], self._ff):
                W[self._at_clamped] = 1.0
            code = fused(J, H, q, values, flags | FLAG_READY, k & 3, row, t, seqf, *static)
        ctrl = self._controller
        if code >= 0:
            if self._ctrl_limited:  # the tick before went through the controller's QP
                ctrl.adopt_compiled_tick()
                self._ctrl_limited = False
        elif code == FUSED_BAD_Q:
            log.retract(row)
            return None
        else:  # the controller's own Python path, then the servo's post as in _cartesian_compiled
            self._ctrl_limited = True  # its limit status may be set now
            try:
                if code == FUSED_CONTROLLER:  # refused: re-run through the public tick (it says why)
                    if self._pose_task:
                        report = ctrl.tick(q, self._target_p, self._target_R, self._ff)
                    else:
                        report = ctrl.tick(q, self._target_p, None, self._ff3)
                else:  # FUSED_LIMITS: the limits' QP
                    report = ctrl.limit_compiled_tick(q, J, H)
            except Exception as exc:  # NonFiniteError, or anything a user's controller raises
                log.retract(row)
                self._fault = f"controller {ctrl.name} raised {type(exc).__name__}: {exc}"
                return self._faulted(t, self._fault, state)
            assert self._kernels is not None
            code = self._kernels.post(
                q, report.u, ct.sigma, W, self._snaps, k & 3, log.ring, row, H[:3, 3], H[:3, :3], t,
                report.position_error, report.rotation_error, report.manipulability, report.position_limited,
                report.velocity_limited, int(W[self._at_clamped]), seqf,
            )  # fmt: skip
        try:
            self.interface.write_command(now, self._u)
        except Exception as exc:  # the tick becomes a FAULT tick, as on the numpy path
            log.retract(row)
            self._counts[code] -= 1.0
            why = f"robot interface: {exc}" if isinstance(exc, RobotInterfaceError) else (
                f"robot interface raised {type(exc).__name__}: {exc}"
            )  # fmt: skip
            return self._faulted(t, why, None)
        self._snap_k = k
        self._sigma_in_row = True  # σ_min is in the snapshot row (read by _refresh_sigma)
        status = STATUS_BY_CODE[code]
        if status is not self._status or not log.runs:
            self._status_changed(t, status)
        return status

    def _refresh_sigma(self) -> None:
        """After fused ticks, σ_min from the last snapshot row (the numpy path reads _sigma)."""
        if self._sigma_in_row:
            self._sigma = float(self._snaps[self._snap_k & 3, self._col_sigma])
            self._sigma_in_row = False

    def _tip_pose(self, q: np.ndarray) -> np.ndarray:
        """The tip pose at q as a fresh 4×4 [m] (the servo's own Pinocchio workspace)."""
        robot = self.robot
        qp = q if self._direct_q else robot.to_pinocchio(q, out=self._qpin)
        pin.forwardKinematics(robot.model, self._data, qp)
        pin.updateFramePlacement(robot.model, self._data, self._tip_id)
        return self._oMf.homogeneous

    def _log_w(self) -> float:
        if self._snap_k < 0:
            return 0.0
        w = float(self._snaps[self._snap_k & 3, self._col_w])
        return w if math.isfinite(w) else 0.0

    def _status_changed(self, t: float, status: ServoStatus) -> None:
        if status is not self._status:
            if status is ServoStatus.FAULT:
                level = logging.WARNING
            elif status in _QUIET and self._status in _QUIET:
                level = logging.DEBUG  # tracking-state flicker (near singular, clamped ...)
            else:
                level = logging.INFO  # starts, stops, recoveries
            logger.log(level, "servo t=%.3f s: %s -> %s%s", t, self._status.name, status.name,
                       f" ({self._fault})" if self._fault else "")  # fmt: skip
        self._status = status
        self._log.note_status(t, status)

    def _finish(
        self, status: ServoStatus, t: float, q: np.ndarray, u: np.ndarray, tip: tuple[np.ndarray, np.ndarray],
        p_des: np.ndarray, measured: Measured, seq: int | None = None,
    ) -> None:  # fmt: skip
        """Count, log and publish a tick of the numpy path (the arguments: see :func:`fill_row`)."""
        tip_p, tip_R = tip
        if status is not self._status or not self._log.runs:
            self._status_changed(t, status)
        self._counts[status.value] += 1.0
        k = self._snap_k + 1
        row = self._snaps[k & 3]
        fill_row(row, t, q, u, tip_p, tip_R, p_des, measured, status)
        row[self._col_target : self._col_target + 12] = self._target if self._has_target else 0.0
        row[self._col_sigma] = self._sigma
        row[self._col_has] = float(self._has_target)
        row[self._col_seq] = math.nan if seq is None else float(seq)
        i = self._log.next_row()
        if i >= 0:
            self._log.ring[i] = row[: self._log.ring.shape[1]]
        self._snap_k = k

    def _faulted(
        self,
        t: float,
        why: str,
        state: RobotState | None,
        tip_p: np.ndarray | None = None,
        tip_R: np.ndarray | None = None,
    ) -> ServoStatus:
        """A fault tick: latch the reason; if the robot is still reachable, bring the command to
        rest within the acceleration limits (a robot in its own protective stop ignores it)."""
        self._refresh_sigma()
        self._fault = why
        self._mode = None
        u = np.zeros(self._n)
        if state is not None:
            q = np.asarray(state.q, dtype=float)
            u, _ = self._decelerate(q)
            with contextlib.suppress(Exception):  # already faulted: the reason is kept
                self.interface.write_command(self._clock() if self._t0 is None else self._t0 + t, u)
        elif self._snap_k >= 0:
            q = self._snaps[self._snap_k & 3, 1 : 1 + self._n].copy()
        else:
            q = np.zeros(self._n)
        if tip_p is None or tip_R is None:
            tip_p, tip_R = self._forward(q)
        self._u[:] = u
        self._finish(ServoStatus.FAULT, t, q, u, (tip_p, tip_R), tip_p, (0.0, 0.0, 0.0, False, False))
        return ServoStatus.FAULT

    def recover(self) -> bool:
        """Clear a latched ``FAULT`` when the robot reads back fine without a fault; the servo
        is then ``STOPPED`` until the next fresh command. Returns True when recovered. An
        interface with a ``clear_fault()`` (a :class:`~filtered_ik.servo.robot_process.RobotProcess`)
        is asked to leave its protective stop first; that takes effect with its next state, so
        call again until it returns True."""
        clear = getattr(self.interface, "clear_fault", None)
        if callable(clear):
            with contextlib.suppress(Exception):
                clear()
        with self._tick_lock:
            try:
                state = self.interface.read_state()
            except Exception:  # still unreachable
                return False
            if state.fault:
                return False
            self._fault = ""
            self._mode = None
            self._u[:] = 0.0
            with self._lock:
                self._pending = (None, -math.inf)
            return True

    # -- tick helpers ---------------------------------------------------------------------------
    def _forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose at q (own Pinocchio workspace: safe while other threads use the Robot)."""
        robot = self.robot
        qp = q if robot.model.nq == robot.model.nv else robot.to_pinocchio(q, out=self._qpin)
        pin.framesForwardKinematics(robot.model, self._data, qp)
        oMf = self._data.oMf[self._tip_id]
        return oMf.translation.copy(), oMf.rotation.copy()

    def _update_sigma(self, q: np.ndarray) -> None:
        est = self._sigma_from
        if est is not None and self._mode == _CARTESIAN:
            s = est.singular_values
            self._sigma = float(s.min()) if len(s) else math.inf
            return
        self._sigma_countdown -= 1
        if self._sigma_countdown > 0:
            return
        self._sigma_countdown = SIGMA_EVERY
        robot = self.robot
        J = robot.frame_jacobian(self._data, q)[: self._controller.m]
        self._sigma = float(np.linalg.svd(J, compute_uv=False).min())

    def _target_update(self, cmd: Command, tip_R: np.ndarray) -> np.ndarray:
        """Move the target by the command; returns the feed-forward twist (6,) in world axes."""
        if isinstance(cmd, Twist):
            v = np.array(cmd.v, dtype=float)
            if cmd.frame == "tool":
                v[:3] = tip_R @ v[:3]
                v[3:] = tip_R @ v[3:]
            self._target_p += self.dt * v[:3]
            if self._pose_task and v[3:].any():
                self._target_R[:] = pin.exp3(self.dt * v[3:]) @ self._target_R
            return v
        assert isinstance(cmd, PoseTarget)
        self._target_p[:] = cmd.pose[:3, 3]
        self._target_R[:] = cmd.pose[:3, :3]
        return np.zeros(6)

    def _clamp(self, tip_p: np.ndarray, tip_R: np.ndarray, v: np.ndarray) -> tuple[bool, np.ndarray]:
        """Hold the target within max_lead / max_lead_angle of the tip; drop the outward part of
        the feed-forward where it was clamped."""
        clamped = False
        d = self._target_p - tip_p
        dist = math.sqrt(float(d @ d))
        if dist > self.max_lead:
            clamped = True
            d *= self.max_lead / dist
            self._target_p[:] = tip_p + d
            out = float(v[:3] @ d) / self.max_lead
            if out > 0.0:
                v[:3] -= out * d / self.max_lead
        # the lead angle from the trace: tr(R_t R_tipᵀ) = Σ R_t ⊙ R_tip = 1 + 2 cos θ (log₃ only when over)
        if self._pose_task and float(np.sum(self._target_R * tip_R)) < self._cos_lead:
            clamped = self._clamp_angle(tip_R, v) or clamped
        return clamped, v

    def _clamp_angle(self, tip_R: np.ndarray, v: np.ndarray) -> bool:
        """Hold the target orientation within max_lead_angle of the tip's (log₃); drop the
        outward part of the angular feed-forward v[3:] (in place). True when it clamped."""
        e = pin.log3(self._target_R @ tip_R.T)
        angle = math.sqrt(float(e @ e))
        if angle <= self.max_lead_angle:
            return False
        e *= self.max_lead_angle / angle
        self._target_R[:] = pin.exp3(e) @ tip_R
        out = float(v[3:] @ e) / self.max_lead_angle
        if out > 0.0:
            v[3:] -= out * e / self.max_lead_angle
        return True

    def _clip(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, bool]:
        """u inside the box of the servo's limits (the controller's, an acceleration limit and a
        :class:`~filtered_ik.servo.braking.BrakingLimit`) around the last command sent; and
        whether a position or braking bound cut it."""
        if self._fast is not None:
            return self._box(q, u)
        lo, hi = combine_bounds(self._limits, q, self._u, self.dt)
        out = np.minimum(np.maximum(u, lo), hi)
        position_limited = False
        for lim in self._position_limits:
            plo, phi = lim.bounds(q, self._u, self.dt)
            if bool(((u < plo - 1e-12) | (u > phi + 1e-12)).any()):
                position_limited = True
        return out, position_limited

    def _box(self, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, bool]:
        """:meth:`_clip` in one pass for [PositionLimit, BrakingLimit, VelocityLimit?,
        AccelerationLimit] — the same box as :func:`~filtered_ik.limits.combine_bounds` (each box
        holds 0 but the acceleration's, which is clipped into the others: the nearest point)."""
        assert self._fast is not None
        bound, c, a, d, xg, cap, vmax = self._fast
        if self._compiled_box:
            out = self._box_out
            limited = self._compiled_box(q, self._u, u, bound, c, a, d, xg, cap, vmax, self._a_step, out)
            return out.copy(), bool(limited)
        n = self._n
        qq = self._qq  # [q; −q]
        qq[:n] = q
        np.negative(q, out=qq[n:])
        x = bound - qq  # distance to the upper bounds, then to the lower ones
        xp = np.maximum(x, 0.0)
        brake = np.sqrt(0.25 * d * d + 2.0 * a * np.maximum(x - xg, 0.0)) - 0.5 * d
        cx = c * xp
        room = np.minimum(cx, np.maximum(brake, np.minimum(cx, cap)))  # position ∩ braking
        hi, lo = room[:n], -room[n:]
        position_limited = bool(((u > hi + 1e-12) | (u < lo - 1e-12)).any())
        hi = np.minimum(hi, vmax)
        lo = np.maximum(lo, -vmax)
        step, last = self._a_step, self._u
        hi, lo = np.minimum(np.maximum(last + step, lo), hi), np.minimum(np.maximum(last - step, lo), hi)
        return np.minimum(np.maximum(u, lo), hi), position_limited

    def _decelerate(self, q: np.ndarray) -> tuple[np.ndarray, ServoStatus]:
        """The last command scaled toward zero as fast as the acceleration limit allows, every
        joint reaching rest together (the joint-space path is kept); STOPPED at rest."""
        u = self._u
        mag = np.abs(u)
        if not bool((mag > 0.0).any()):
            return np.zeros(self._n), ServoStatus.STOPPED
        moving = mag > 0.0
        s = max(0.0, float(np.max(1.0 - self._a_step[moving] / mag[moving])))
        u = u * s
        lo, hi = combine_bounds(self._position_limits, q, self._u, self.dt) if self._position_limits else (u, u)
        u = np.minimum(np.maximum(u, lo), hi)
        if s == 0.0:
            return u, ServoStatus.STOPPED if not bool(u.any()) else ServoStatus.STOPPING_TIMEOUT
        return u, ServoStatus.STOPPING_TIMEOUT

    def _switch_controller(self, controller: Controller) -> None:
        controller.reset()
        self._controller = controller
        self._configure_limits(controller)

    # -- reading ------------------------------------------------------------------------------
    @property
    def status(self) -> ServoStatus:
        """Status of the last tick (``STOPPED`` before the first)."""
        return self._status

    @property
    def fault(self) -> str:
        """Why the servo is in ``FAULT`` (empty otherwise)."""
        return self._fault

    @property
    def status_counts(self) -> dict[ServoStatus, int]:
        """Ticks spent in each status (whole run)."""
        return {s: int(self._counts[s.value]) for s in ServoStatus}

    @property
    def ticks(self) -> int:
        """Ticks run (the tick counter; cheap to poll, unlike :meth:`snapshot`)."""
        return self._snap_k + 1

    @property
    def applied_seq(self) -> int | None:
        """``seq`` of the command the last tick applied (``None``: none, or sent without one)."""
        k = self._snap_k
        if k < 0:
            return None
        seq = float(self._snaps[k & 3, self._col_seq])
        return None if math.isnan(seq) else int(seq)

    def snapshot(self) -> ServoSnapshot:
        """The last tick's :class:`ServoSnapshot` (safe from any thread: the tick writes the
        next of four rows, so a copy taken while fewer than three ticks ran is whole)."""
        n = self._n
        while True:
            k = self._snap_k
            if k < 0:
                q = np.zeros(n)
                return ServoSnapshot(
                    ServoStatus.STOPPED, 0.0, q, q.copy(), np.eye(4), None, math.inf, self._fault, 0,
                    self._accepted, self.drops, self._stats.snapshot(1000),
                )  # fmt: skip
            r = self._snaps[k & 3].copy()
            if self._snap_k - k < 3:
                break
        o = 1 + 2 * n
        tip = np.eye(4)
        tip[:3, :3], tip[:3, 3] = r[self._col_tipR : self._col_tipR + 9].reshape(3, 3), r[o : o + 3]
        target_H = None
        if r[self._col_has] > 0.5:
            target_H = np.eye(4)
            c = self._col_target
            target_H[:3, :3], target_H[:3, 3] = r[c + 3 : c + 12].reshape(3, 3), r[c : c + 3]
        seq = r[self._col_seq]
        return ServoSnapshot(
            STATUS_BY_CODE[int(r[self._col_status])], float(r[0]), r[1 : 1 + n], r[1 + n : o], tip, target_H,
            float(r[self._col_sigma]), self._fault, k + 1, self._accepted, self.drops,
            self._stats.snapshot(1000), None if math.isnan(seq) else int(seq),
        )  # fmt: skip

    def stats(self, window: int | None = None) -> RealTimeStats:
        """Timing statistics over the last ``window`` ticks (default: all kept)."""
        return self._stats.snapshot(window)

    def log(self) -> Any:
        """The kept ticks as a :class:`~filtered_ik.sim.log.SimulationLog` (copies; safe while
        running, at the price of one tick's hiccup for the copy). Save it with
        :func:`filtered_ik.sim.io.save_npz` and replay it with ``filtered-ik view``."""
        robot, ctrl = self.robot, self._controller
        with self._tick_lock:
            meta: dict[str, Any] = {
                "robot": robot.name,
                "tip": robot.tip,
                "urdf": str(robot.urdf_path),
                "controller": ctrl.name,
                "task": ctrl.task,
                "dt": self.dt * self._log.every,
                "trajectory": "servo",
                "duration": float(self._snaps[self._snap_k & 3, 0]) if self._snap_k >= 0 else 0.0,
                "log_every": self._log.every,
                "joint_names": list(robot.joint_names),
                "lower": robot.lower.tolist(),
                "upper": robot.upper.tolist(),
                "velocity_limit": robot.velocity_limit.tolist(),
                "config": _json_safe(ctrl.config()),
                "servo": {
                    "rate": self.rate,
                    "timeout": self.timeout,
                    "max_lead": self.max_lead,
                    "max_lead_angle": self.max_lead_angle,
                    "acceleration": self.acceleration.tolist(),
                    "interface": _json_safe(_settings(self.interface)),
                    "scheduling": self.scheduling,
                    "accepted": self._accepted,
                    "drops": vars(self.drops),
                    "channel": None if self._channel is None else vars(self._channel.counts),
                    "fault": self._fault,
                    "stats": vars(self._stats.snapshot()),
                },
            }
            return self._log.to_log(meta)

    # -- real-time loop -------------------------------------------------------------------------
    def start(self) -> Servo:
        """Run the loop in a background thread at :attr:`rate` (absolute deadlines; sleep, then
        a short spin; no garbage collection inside ticks). Returns self."""
        if self._thread is not None:
            raise InvalidParameterError("the servo is already running")
        self.warm_up()
        self._stop_event.clear()
        self._loop_error = None
        self._thread = threading.Thread(target=self._loop, name="filtered-ik-servo", daemon=True)
        self._thread.start()
        return self

    def warm_up(self) -> None:
        """Run the controller and the limit box once at the measured state (whatever the first
        call compiles or loads happens now, not inside the first real tick), then reset the
        controller. :meth:`start` calls it; a robot that cannot be read is left to the first tick."""
        try:
            state = self.interface.read_state()
            q = np.asarray(state.q, dtype=float)
            if q.shape != (self._n,) or not np.isfinite(q).all():
                return
        except Exception:  # reported as a FAULT by the first tick
            return
        with self._tick_lock:
            p, R = self._forward(q)
            ctrl = self._controller
            report = None
            with contextlib.suppress(FilteredIKError):  # a failing controller faults the first tick
                report = ctrl.tick(q, p, R if self._pose_task else None, np.zeros(ctrl.m))
            kern = self._kernels
            if kern is not None and self._fast is not None and report is not None:  # same argument types as a tick
                H = self._tip_pose(q)
                W = self._W.copy()  # scratch: the same types as a tick's arguments
                for cmd in _WARM_COMMANDS:  # the values as a command hands them (read-only arrays)
                    kern.pre(q, H, _kind_and_values(cmd)[1], _kind_and_values(cmd)[0], W)
                est = self._sigma_from
                sv = est.singular_values if est is not None else self._sigma_one
                ring, snaps = np.zeros((2, self._log.ring.shape[1])), np.zeros_like(self._snaps)
                tips = [(H[:3, 3], H[:3, :3])]
                if report.rotation is not None:
                    tips.append((report.position, report.rotation))
                for tp, tR in tips:
                    kern.post(
                        q, report.u, sv, W, snaps, 0, ring, -1, tp, tR, 0.0, report.position_error,
                        report.rotation_error, report.manipulability, report.position_limited,
                        report.velocity_limited, 0, math.nan,
                    )  # fmt: skip
            ct = self._ctick
            if ct is not None and report is not None:  # the fused tick, on scratch copies of its arrays
                J = _jacobian(ct.model, ct.data, q, ct.frame, _LWA)
                W, state, arena, ring = (a.copy() for a in self._fused_static)
                for cmd in _WARM_COMMANDS:
                    kind, values = _kind_and_values(cmd)
                    self._fused_call(
                        J, ct.tip.homogeneous, q, values, kind, 0, 0, 0.0, math.nan, W, state, arena, ring
                    )
            ctrl.reset()
            self._clip(q, np.zeros(self._n))
            self._mode = None

    def stop(self, timeout: float = 5.0) -> None:
        """Bring the arm to rest (commands are ignored from now on; the watchdog's deceleration,
        at most :attr:`deceleration_time`), then end the loop thread; ``timeout`` [s] bounds the
        wait. Re-raises an exception that ended the loop."""
        thread = self._thread
        if thread is None:
            return
        self._halting = True
        deadline = time.monotonic() + min(timeout, self.deceleration_time + 1.0)
        while thread.is_alive() and time.monotonic() < deadline:
            if self._status in (ServoStatus.STOPPED, ServoStatus.FAULT) and not self._u.any():
                break
            time.sleep(min(0.01, 2 * self.dt))
        self._stop_event.set()
        thread.join(timeout)
        self._thread = None
        self._halting = False
        if self._loop_error is not None:
            err, self._loop_error = self._loop_error, None
            raise err

    @property
    def running(self) -> bool:
        """The real-time loop is running."""
        return self._thread is not None and self._thread.is_alive()

    def close(self) -> None:
        """Stop the loop and close the robot interface."""
        try:
            self.stop()
        finally:
            if self._channel is not None:
                self._channel.close()
            self.interface.close()

    def __enter__(self) -> Servo:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _loop(self) -> None:
        period = round(1e9 / self.rate)
        spin = round(self.spin * 1e9)
        reserve = round(POLL_RESERVE * 1e9)
        poll = self._poll_channel
        clock_ns, sleep, stats = time.monotonic_ns, time.sleep, self._stats
        tick, tick_lock = self._tick_locked, self._tick_lock
        gc_enabled = gc.isenabled()
        switch = sys.getswitchinterval()
        set_timer_slack()  # this thread's sleeps end within ~µs of their time
        if self.priority is not None:
            why = set_fifo(self.priority)
            self.scheduling = why or f"SCHED_FIFO {self.priority}"
            if why:
                logger.warning("servo loop runs at normal priority: %s", why)
        gc.collect()
        gc.freeze()  # what exists now is never scanned again
        gc.disable()
        sys.setswitchinterval(min(switch, SWITCH_INTERVAL))  # other threads hand back the GIL soon
        next_gc = next_check = clock_ns()
        checked_ticks = checked_misses = collections = 0
        deadline = clock_ns() + period
        try:
            while not self._stop_event.is_set():
                remaining = deadline - clock_ns()
                if remaining > spin:
                    sleep((remaining - spin) * 1e-9)
                while clock_ns() < deadline:
                    pass
                start = clock_ns()
                late = start - deadline
                with tick_lock:
                    tick(start * 1e-9)
                now = clock_ns()
                stats.record(start, now - start, late > period)
                deadline += period
                if self._channel is not None and deadline - now > reserve:  # commands, for the next tick
                    poll(deadline - reserve)
                    now = clock_ns()
                if now - deadline >= period:  # a whole period behind: skip, not burst
                    # the deadlines passed are missed (counted); the next tick keeps the
                    # phase, a period or less from now (back-to-back catch-up ticks would each
                    # be another period error, at one measured state)
                    skipped = (now - deadline) // period + 1
                    stats.skip(int(skipped))
                    deadline += skipped * period
                if now >= next_check:  # once a second: can the loop hold its rate?
                    ticks, misses = stats.deadlines - checked_ticks, stats.misses - checked_misses
                    if ticks and misses > 0.01 * ticks and self.rate_warnings < 1_000_000:
                        self.rate_warnings += 1
                        if self.rate_warnings <= 3 or self.rate_warnings % 60 == 0:
                            s = stats.snapshot(ticks)
                            logger.warning(
                                "servo cannot hold %g Hz: %d of %d deadlines missed in the last second "
                                "(compute p99 %.0f µs, period max %.0f µs); lower the rate or free a CPU core",
                                self.rate, misses, ticks, s.compute_p99 * 1e6, s.period_max * 1e6,
                            )  # fmt: skip
                    checked_ticks, checked_misses = stats.deadlines, stats.misses
                    next_check = now + 1_000_000_000
                if now >= next_gc and deadline - clock_ns() > period // 2:  # outside a tick
                    # young objects every second; every minute also what was made since start()
                    # (the frozen objects are not scanned: ~15 µs for a few thousand objects)
                    collections += 1
                    gc.collect(2 if collections % 60 == 0 else 1)
                    next_gc = now + 1_000_000_000
        except BaseException as exc:  # reported by stop()
            self._loop_error = exc
            self._fault = self._fault or f"servo loop stopped by {type(exc).__name__}: {exc}"
            self._status = ServoStatus.FAULT
            logger.error("servo loop stopped by %s: %s", type(exc).__name__, exc)
            with contextlib.suppress(Exception):  # last resort: no command may stay in force
                self.interface.write_command(self._clock(), np.zeros(self._n))
        finally:
            sys.setswitchinterval(switch)
            gc.unfreeze()
            if gc_enabled:
                gc.enable()


def _settings(interface: object) -> dict[str, Any]:
    settings = getattr(interface, "settings", None)
    if callable(settings):
        out = settings()
        if isinstance(out, dict):
            return out
    return {"interface": type(interface).__name__}


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)


def limit_list(limits: Sequence[Limit]) -> list[str]:
    """The limits as text (for reports)."""
    return [repr(lim) for lim in limits]
