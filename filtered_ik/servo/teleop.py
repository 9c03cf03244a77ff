"""A teleoperation session: a :class:`~filtered_ik.servo.Servo` driven by pose targets from a page.

:class:`TeleopSession` owns the servo, its robot interface and the target; the page
(:mod:`filtered_ik.servo.teleop_page`) calls :meth:`TeleopSession.set_target`,
:meth:`~TeleopSession.switch_controller` and :meth:`~TeleopSession.save`, re-sends the target
while a page is connected (:meth:`~TeleopSession.keep_alive`: the servo's watchdog stops the
arm within its timeout when the page goes away) and shows :meth:`~TeleopSession.readout`.
Everything here works without a browser (and is tested that way).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..controllers.base import Controller
from ..controllers.registry import REGISTRY, spec
from ..errors import InvalidParameterError, OutputError, ShapeError
from ..robot.model import Robot
from ..validation import as_finite_vector, positive
from .commands import PoseTarget, Twist
from .interface import KinematicRobot, RobotInterface
from .servo import Servo, servo_limits

DEFAULT_RATE = 500.0
"""Servo rate of a teleop session [Hz]: page events arrive at ≤ 60 Hz; 500 Hz leaves CPU for
the browser on a small machine (``--rate 1000`` for a real arm's 1 kHz interface)."""
PLANTS = ("kinematic", "mujoco")
"""Robot interfaces ``filtered-ik teleop --plant`` offers."""
SOURCE = "teleop-page"
"""``source`` of the commands a session submits (the servo checks ``seq`` per source)."""
TWIST_HOLD = 0.15
"""A twist stream stays live this long after its last command [s]: longer than the page's
30 Hz hold-button period, shorter than a reaction time."""
LATENCY_WINDOW = 1000
"""Commands whose receipt→apply latency the readout summarises."""


@dataclass(frozen=True)
class TeleopReadout:
    """What the page shows, at the servo's last tick.

    Attributes:
        status: The servo status name (``TRACKING``, ``TARGET_CLAMPED``, ...).
        controller: Name of the controller in use.
        t: Servo time [s].
        q: Measured configuration (n,) [rad or m].
        dq: Joint-velocity command (n,) [rad/s or m/s] (the kinematic plant's q̇).
        tip: Tip position (3,) [m]; ``tip_wxyz`` its orientation (unit quaternion w, x, y, z).
        target: The page's target position (3,) [m]; ``target_wxyz`` its orientation.
        sigma_min: σ_min of the task Jacobian [SI].
        error: ‖tip − target‖ [m] (the page's target, not the servo's clamped one).
        speed_ratio: |q̇_i| / q̇_max,i per joint (URDF velocity limits).
        peak_speed_ratio: Largest ``speed_ratio`` seen by :meth:`TeleopSession.readout` calls
            (sampled at the page's refresh rate; the saved log has every tick).
        latency: Median receipt→apply latency of the last commands [s] (``None`` before one).
        received, applied: Wall-clock times (``time.time()`` [s]) at which the last target
            was received from the page and first used by a servo tick.
        fault: Why the servo faulted (empty otherwise).
        applied_seq: ``seq`` of the command the servo's last tick applied (``None``: none).
        ticks: Servo ticks run (the tick counter).
    """

    status: str
    controller: str
    t: float
    q: np.ndarray
    dq: np.ndarray
    tip: np.ndarray
    tip_wxyz: np.ndarray
    target: np.ndarray
    target_wxyz: np.ndarray
    sigma_min: float
    error: float
    speed_ratio: np.ndarray
    peak_speed_ratio: float
    latency: float | None
    received: float
    applied: float
    fault: str = ""
    applied_seq: int | None = None
    ticks: int = 0


def rotation_to_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()
    return np.array([w, x, y, z])


def wxyz_to_rotation(wxyz: object) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z), normalised; a zero or non-finite one is an
    error (:class:`~filtered_ik.errors.NonFiniteError` / :class:`~filtered_ik.errors.ShapeError`)."""
    qv = as_finite_vector(wxyz, 4, "target orientation (w, x, y, z)")
    norm = float(np.linalg.norm(qv))
    if norm < 1e-9:
        raise ShapeError("target orientation quaternion (w, x, y, z) has zero length; give a unit quaternion")
    w, x, y, z = qv / norm
    return np.asarray(pin.Quaternion(w, x, y, z).toRotationMatrix())


def make_controller(name: str, robot: Robot, dt: float) -> Controller:
    """Controller ``name`` of the registry for servoing: pose task, the servo's limits
    (position, velocity, acceleration: :func:`~filtered_ik.servo.servo_limits`)."""
    entry = spec(name)
    return entry.cls(robot, dt, task="pose", limits=servo_limits(robot))


def make_interface(plant: str, robot: Robot, dt: float, q0: np.ndarray | None = None) -> RobotInterface:
    """The robot interface ``plant`` (:data:`PLANTS`): the ideal kinematic arm (lock-step,
    one period per command) or the MuJoCo plant against the wall clock."""
    if plant == "kinematic":
        return KinematicRobot(robot, dt, q0)
    if plant == "mujoco":
        try:
            from . import mujoco_robot
        except ImportError as exc:
            raise InvalidParameterError(
                f"--plant mujoco is not available ({exc}); pip install 'filtered-ik[mujoco]'"
            ) from exc
        return mujoco_robot.MujocoRobot(robot, dt, q0)
    raise InvalidParameterError(f"unknown plant '{plant}'. Valid: {', '.join(PLANTS)}")


def default_save_name(folder: Path) -> Path:
    """A file name ``teleop-YYYYmmdd-HHMMSS[-k].npz`` in ``folder`` that does not exist yet."""
    stem = time.strftime("teleop-%Y%m%d-%H%M%S")
    path = folder / f"{stem}.npz"
    for k in itertools.count(1):
        if not path.exists():
            break
        path = folder / f"{stem}-{k}.npz"
    return path


class TeleopSession:
    """A servo, its robot interface and the page's target.

    Args:
        robot: The arm.
        plant: ``"kinematic"`` or ``"mujoco"`` (:func:`make_interface`), or a ready
            :class:`~filtered_ik.servo.RobotInterface` (e.g. a real arm's adapter).
        controller: Registry name of the first controller.
        rate: Servo rate [Hz] (the controllers' dt is 1/rate).
        save_dir: Folder the page's "save log" button writes into (``None``: no saving from the
            page). The page never names the file: :func:`default_save_name` does.
        q0: Start configuration [rad or m] (default ``robot.default_q0``).
        clock: Time source [s] of the command stamps and the servo (a fake clock makes
            :meth:`Servo.step_once` runs deterministic).
        servo_options: More :class:`~filtered_ik.servo.Servo` keyword arguments (timeout,
            max_lead, acceleration, log_capacity, ...).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        plant: str | RobotInterface = "kinematic",
        controller: str = "filtered",
        rate: float = DEFAULT_RATE,
        save_dir: Path | None = None,
        q0: np.ndarray | None = None,
        clock: Callable[[], float] = time.monotonic,
        **servo_options: Any,
    ) -> None:
        self.robot = robot
        self.dt = 1.0 / positive(rate, "rate", "Hz")
        if save_dir is not None:
            save_dir = Path(save_dir).expanduser()
            if not save_dir.is_dir():
                raise OutputError(f"save folder '{save_dir}' does not exist; create it or pick another")
        self.save_dir = save_dir
        first = make_controller(controller, robot, self.dt)
        self.controllers = list(REGISTRY)
        """Controller names the page offers."""
        self.controller_name = controller
        self.interface = make_interface(plant, robot, self.dt, q0) if isinstance(plant, str) else plant
        self.clock = clock
        self.servo = Servo(first, self.interface, clock=clock, **servo_options)
        state = self.interface.read_state()
        T = robot.pose(state.q)
        self._lock = threading.Lock()
        self._target_p = np.array(T.translation, dtype=float)
        self._target_R = np.array(T.rotation, dtype=float)
        self._seq = 0
        self._twist_until = -math.inf  # a twist stream is live until then [s, clock]
        self._received = self._applied = 0.0
        self._latencies: deque[float] = deque(maxlen=LATENCY_WINDOW)
        self._peak = 0.0
        self._save_lock = threading.Lock()

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> TeleopSession:
        """Start the servo's real-time loop (the arm holds until the first command)."""
        self.servo.start()
        return self

    def close(self) -> None:
        """Stop the servo and close the robot interface (idempotent)."""
        self.servo.close()

    def __enter__(self) -> TeleopSession:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- commands ----------------------------------------------------------------------------
    @property
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """The page's target: position (3,) [m] and orientation (w, x, y, z)."""
        with self._lock:
            return self._target_p.copy(), rotation_to_wxyz(self._target_R)

    def _submit_locked(self, received: float) -> bool:
        H = np.eye(4)
        H[:3, :3], H[:3, 3] = self._target_R, self._target_p
        self._seq += 1
        return self.servo.submit(PoseTarget(H, stamp=self.clock(), seq=self._seq, source=SOURCE))

    def set_target(self, position: object, wxyz: object | None = None, *, received: float | None = None) -> bool:
        """Move the target to ``position`` (3,) [m] (and orientation ``wxyz`` (w, x, y, z) if
        given; else the orientation is kept). Returns whether the servo accepted it.

        ``received``: wall-clock time [s, ``time.time()``] the page event arrived; the session
        measures from it to the first servo tick that uses the target (the readout's latency).
        Non-finite or misshapen input raises (:class:`~filtered_ik.errors.NonFiniteError`,
        :class:`~filtered_ik.errors.ShapeError`) and leaves the target as it was.
        """
        p = as_finite_vector(position, 3, "target position [m]")
        R = None if wxyz is None else wxyz_to_rotation(wxyz)
        received = time.time() if received is None else float(received)
        ticks = self._ticks()
        with self._lock:
            self._twist_until = -math.inf  # a pose target ends a twist stream
            self._target_p = p.copy()
            if R is not None:
                self._target_R = R
            ok = self._submit_locked(received)
            seq = self._seq
        if ok and self.servo.running:
            applied = self._wait_for_tick(ticks, seq)
            with self._lock:
                self._received, self._applied = received, applied
                self._latencies.append(applied - received)
        return ok

    def keep_alive(self) -> bool:
        """Re-send the current target with a fresh stamp (call faster than the servo's timeout
        while a page is connected). Returns whether the servo accepted it. While a twist
        stream is live it sends nothing (the stream is the command); once the stream ends the
        target becomes where the twist had taken it (the servo's target), which is then held."""
        now = self.clock()
        with self._lock:
            if now < self._twist_until:
                return True
            if self._twist_until > -math.inf:  # the stream just ended: hold where it got to
                self._twist_until = -math.inf
                target = self.servo.snapshot().target
                if target is not None:
                    self._target_p, self._target_R = target[:3, 3].copy(), target[:3, :3].copy()
            return self._submit_locked(time.time())

    def twist(self, v: object, frame: str = "base", *, hold: float = TWIST_HOLD) -> bool:
        """Send a twist ``v`` = [v_x, v_y, v_z, ω_x, ω_y, ω_z] (6,) [m/s, rad/s] in the base or
        tool ``frame`` (a held button or key of the page streams these). The stream counts as
        live for ``hold`` [s] after each call; when it ends, :meth:`keep_alive` holds the arm
        where the twist took it. Returns whether the servo accepted it."""
        vv = as_finite_vector(v, 6, "twist [m/s, rad/s]")
        now = self.clock()
        with self._lock:
            self._seq += 1
            ok = self.servo.submit(Twist(vv, frame=frame, stamp=now, seq=self._seq, source=SOURCE))
            if ok:
                self._twist_until = now + positive(hold, "hold", "s")
        return ok

    @property
    def twisting(self) -> bool:
        """A twist stream is live."""
        return self.clock() < self._twist_until

    def _ticks(self) -> int:
        return self.servo.ticks

    def _wait_for_tick(self, before: int, seq: int, periods: float = 20.0) -> float:
        """Wall time once a servo tick has applied command ``seq`` (or a newer one; two ticks
        after ``before`` if another source's command is in the way), or after ``periods``."""
        end = time.monotonic() + periods * self.dt
        servo = self.servo
        while time.monotonic() < end:
            applied = servo.applied_seq
            if (applied is not None and applied >= seq) or servo.ticks >= before + 2:
                break
            time.sleep(min(1e-4, self.dt / 4))
        return time.time()

    def switch_controller(self, name: str) -> None:
        """Switch the servo to registry controller ``name`` at its next tick (no jump)."""
        if name not in REGISTRY:
            raise InvalidParameterError(f"unknown controller '{name}'. Valid: {', '.join(REGISTRY)}")
        self.servo.set_controller(make_controller(name, self.robot, self.dt))
        self.controller_name = name

    # -- reading -----------------------------------------------------------------------------
    def readout(self) -> TeleopReadout:
        """The servo's last tick, for the page."""
        snap = self.servo.snapshot()
        with self._lock:
            target_p, target_R = self._target_p.copy(), self._target_R.copy()
            if self.clock() < self._twist_until and snap.target is not None:  # the twist's target
                target_p, target_R = snap.target[:3, 3].copy(), snap.target[:3, :3].copy()
            received, applied = self._received, self._applied
            latency = float(np.median(self._latencies)) if self._latencies else None
        if snap.ticks == 0:  # before the first tick: what the robot reports
            q = np.asarray(self.interface.read_state().q, dtype=float)
            with self._lock:  # the Robot's own workspace: one caller at a time
                T = self.robot.pose(q)
            tip_p, tip_R = np.array(T.translation), np.array(T.rotation)
            dq = np.zeros(self.robot.dof)
        else:
            q, dq = snap.q, snap.u
            tip_p, tip_R = snap.tip[:3, 3], snap.tip[:3, :3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(self.robot.velocity_limit), np.abs(dq) / self.robot.velocity_limit, 0.0)
        peak = float(ratio.max()) if ratio.size else 0.0
        with self._lock:
            self._peak = max(self._peak, peak)
            peak = self._peak
        return TeleopReadout(
            status=snap.status.name,
            controller=self.controller_name,
            t=snap.t,
            q=q,
            dq=dq,
            tip=tip_p,
            tip_wxyz=rotation_to_wxyz(tip_R),
            target=target_p,
            target_wxyz=rotation_to_wxyz(target_R),
            sigma_min=snap.sigma_min if math.isfinite(snap.sigma_min) else self._sigma_min(q),
            error=float(np.linalg.norm(tip_p - target_p)),
            speed_ratio=ratio,
            peak_speed_ratio=peak,
            latency=latency,
            received=received,
            applied=applied,
            fault=snap.fault,
            applied_seq=snap.applied_seq,
            ticks=snap.ticks,
        )

    def _sigma_min(self, q: np.ndarray) -> float:
        with self._lock:
            return float(self.robot.sigma_min(q))

    def log(self) -> Any:
        """The servo's log (:class:`~filtered_ik.sim.log.SimulationLog`), teleop settings in its meta."""
        log = self.servo.log()
        log.meta["teleop"] = {"controller_last": self.controller_name, "rate": 1.0 / self.dt}
        return log

    def save(self, path: str | Path | None = None) -> Path:
        """Write the log as ``.npz`` (replay: ``filtered-ik view``) to ``path``, or (the page's
        button) to a new :func:`default_save_name` in :attr:`save_dir`. Returns the path."""
        from ..sim.io import save_npz

        if path is None:
            if self.save_dir is None:
                raise OutputError("no save folder: start the session with --save-dir DIR to save from the page")
            with self._save_lock:  # two clicks never pick the same name
                return save_npz(self.log(), default_save_name(self.save_dir))
        return save_npz(self.log(), path)
