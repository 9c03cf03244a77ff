"""A robot in another process: a plant behind ZeroMQ, with its own clock and its own watchdog.

:class:`RobotProcess` starts ``python -m filtered_ik.servo.robot_process`` (the ideal plant or
the MuJoCo plant), hands it its settings and a random session key on stdin, and talks to it
through :mod:`filtered_ik.servo.protocol`. The child runs its plant at its own period on its own
clock, publishes its state every period and applies the newest command it received — the way a
servo meets a real arm's driver. Like a real arm's controller (a UR protective stop, a Franka
reflex) it **faults** and brakes to rest on its own when

* no fresh command arrived for ``command_timeout`` [s] (once commands have started),
* a command jumps by more than ``max_jump`` [rad/s] on a joint from the previous one, or
* a command exceeds the joint's velocity limit by more than 5 %,

and reports why in :attr:`RobotState.fault <filtered_ik.servo.interface.RobotState.fault>`
until a ``clear``. Injected faults for tests: ``drop`` (probability that each command and each
state message is lost), ``jitter`` (a random delay of up to that many seconds before each
state message) and ``latency`` (every message held that long, each way). The child exits
when its parent closes the stdin pipe (the parent died), on ``quit``, or when killed; the
parent sees a dead child as a
:class:`~filtered_ik.errors.RobotInterfaceError` within ``state_timeout`` (poll with timeouts,
LINGER 0: nothing blocks).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import selectors
import subprocess
import sys
import threading
import time
import weakref
from collections import deque
from typing import Any

import numpy as np
import zmq

from ..errors import InvalidParameterError, ProtocolMessageError, RobotInterfaceError
from ..robot.model import Robot
from ..validation import choice, non_negative, positive
from . import protocol
from .interface import ArmInterface, RobotState

PLANTS = ("kinematic", "mujoco")
"""Plants the robot process can run."""
READY = "READY "
"""Prefix of the child's one line on stdout: ``READY {"state": port, "command": port}``."""
MAX_CONFIG_BYTES = 64 * 1024
"""Largest settings line the child reads from stdin [bytes]."""


class RobotProcess(ArmInterface):
    """A plant in a child process, as a :class:`~filtered_ik.servo.interface.RobotInterface`.

    Args:
        robot: The arm (the child loads the same model: bundled name or URDF path + tip).
        dt: The robot's own control period [s].
        q0: Start configuration [rad or m], default ``robot.default_q0``.
        plant: ``"kinematic"`` (q̇ = u) or ``"mujoco"`` (physics).
        plant_options: Options of :class:`~filtered_ik.plant.mujoco.MujocoPlant`.
        command_timeout: The robot faults when no fresh command arrived for this long [s].
        max_jump: The robot faults when a command differs from the previous one by more [rad/s].
        stop_acceleration: How hard the robot brakes in a protective stop [rad/s²].
        state_timeout: :meth:`read_state` raises when no state arrived for this long [s].
        startup_timeout: Longest wait for the child to start and send its first state [s].
        drop: Injected loss: probability of losing each command and each state message.
        jitter: Injected jitter: up to this random delay before each state message [s].
        latency: Injected latency: every command and every state is held this long [s] (a
            round trip of twice that).
        seed: Seed of the injected faults.
    """

    name = "process"

    def __init__(
        self,
        robot: Robot,
        dt: float,
        q0: np.ndarray | None = None,
        *,
        plant: str = "kinematic",
        plant_options: dict[str, Any] | None = None,
        command_timeout: float = 0.1,
        max_jump: float = 0.5,
        stop_acceleration: float = 50.0,
        state_timeout: float = 0.1,
        startup_timeout: float = 60.0,
        drop: float = 0.0,
        jitter: float = 0.0,
        latency: float = 0.0,
        seed: int = 0,
    ) -> None:
        super().__init__(robot, dt, q0)
        self.plant = choice(plant, PLANTS, "robot process plant")
        q0a = self.q0
        self.state_timeout = positive(state_timeout, "state_timeout", "s")
        if not 0.0 <= float(drop) < 1.0:
            raise InvalidParameterError(f"drop must be a probability in [0, 1), got {drop!r}")
        self._token = secrets.token_hex(32)  # the session's 256-bit signing key (stdin only)
        self._state_seq = -1
        from ..robot.bundled import BUNDLED_ARMS

        bundled = robot.name in BUNDLED_ARMS and BUNDLED_ARMS[robot.name].tip == robot.tip
        self.config: dict[str, Any] = {
            "robot": robot.name if bundled else str(robot.urdf_path),
            "tip": robot.tip,
            "q0": q0a.tolist(),
            "dt": self.dt,
            "plant": self.plant,
            "plant_options": dict(plant_options or {}),
            "command_timeout": positive(command_timeout, "command_timeout", "s"),
            "max_jump": positive(max_jump, "max_jump", "rad/s"),
            "stop_acceleration": positive(stop_acceleration, "stop_acceleration", "rad/s²"),
            "drop": float(drop),
            "jitter": non_negative(jitter, "jitter", "s"),
            "latency": non_negative(latency, "latency", "s"),
            "seed": int(seed),
        }
        self._seq = 0
        self.send_drops = 0
        """Commands not sent because the send queue was full (peer gone or stalled)."""
        self._state: RobotState | None = None
        self.ports: dict[str, int] = {}
        self.rejected = 0
        """Messages the robot refused (bad signature or fields), from its latest state."""
        self._last_rx = 0.0
        self._closed = False
        self._stderr: deque[str] = deque(maxlen=20)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "filtered_ik.servo.robot_process"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
        )
        self._finalizer = weakref.finalize(self, _kill, self._proc)
        threading.Thread(target=_drain, args=(self._proc.stderr, self._stderr), daemon=True).start()
        self._ctx = zmq.Context()
        try:
            assert self._proc.stdin is not None
            self._proc.stdin.write(json.dumps({"token": self._token, **self.config}) + "\n")
            self._proc.stdin.flush()  # the pipe stays open: the child exits when it closes
            ports = self._wait_ready(positive(startup_timeout, "startup_timeout", "s"))
            self.ports = ports  # the child's ports on 127.0.0.1
            self._sub = self._ctx.socket(zmq.SUB)
            protocol.configure(self._sub)
            self._sub.setsockopt(zmq.CONFLATE, 1)  # newest state only
            self._sub.setsockopt(zmq.SUBSCRIBE, b"")
            self._sub.connect(f"{protocol.HOST}:{ports['state']}")
            self._push = self._ctx.socket(zmq.PUSH)
            protocol.configure(self._push)
            self._push.setsockopt(zmq.SNDHWM, 16)
            self._push.connect(f"{protocol.HOST}:{ports['command']}")
            self._wait_first_state(startup_timeout)
        except BaseException:
            self.close()
            raise

    # -- start-up ------------------------------------------------------------------------------
    def _child_failed(self, what: str) -> RobotInterfaceError:
        time.sleep(0.05)  # let the stderr reader catch the last lines
        tail = " | ".join(line.strip() for line in self._stderr if line.strip())[-600:]
        code = self._proc.poll()
        status = f"exited with code {code}" if code is not None else "still running"
        return RobotInterfaceError(f"robot process {what} ({status}){': ' + tail if tail else ''}")

    def _wait_ready(self, timeout: float) -> dict[str, int]:
        assert self._proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self._proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout
        try:
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise self._child_failed(f"did not start within {timeout:g} s")
                if sel.select(min(left, 0.5)):
                    line = self._proc.stdout.readline()
                    if not line:
                        raise self._child_failed("closed its output before it was ready")
                    if line.startswith(READY):
                        ports = json.loads(line[len(READY) :])
                        if not all(isinstance(ports.get(k), int) for k in ("state", "command")):
                            raise self._child_failed(f"sent a bad ready line {line!r}")
                        return {"state": int(ports["state"]), "command": int(ports["command"])}
                elif self._proc.poll() is not None:
                    raise self._child_failed("died while starting")
        finally:
            sel.close()

    def _wait_first_state(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._sub.poll(100) and self._receive():
                return
            if self._proc.poll() is not None:
                raise self._child_failed("died before its first state")
        raise self._child_failed(f"sent no state within {timeout:g} s")

    # -- the interface -------------------------------------------------------------------------
    def _receive(self) -> bool:
        got = False
        n = self.robot.dof
        while True:
            try:
                data = self._sub.recv(zmq.NOBLOCK)
            except zmq.Again:
                return got
            try:
                msg = protocol.unpack(data, self._token)
                seq = int(protocol.number(msg, "seq"))
                if seq <= self._state_seq:  # replayed or reordered: not newer
                    continue
                fault = msg.get("fault", "")
                state = RobotState(
                    protocol.number(msg, "t"),
                    np.array(protocol.vector(msg, "q", n)),
                    np.array(protocol.vector(msg, "dq", n)),
                    fault if isinstance(fault, str) else "bad fault field",
                )
            except ProtocolMessageError:
                continue
            self._state, self._state_seq = state, seq
            rejected = msg.get("rejected")
            if isinstance(rejected, int) and not isinstance(rejected, bool):
                self.rejected = rejected
            self._last_rx = time.monotonic()
            got = True

    def read_state(self) -> RobotState:
        """The newest state the robot published; raises
        :class:`~filtered_ik.errors.RobotInterfaceError` when none came for ``state_timeout``
        (the process died or hangs)."""
        if self._closed:
            raise RobotInterfaceError("the robot process was closed")
        if not self._receive() and time.monotonic() - self._last_rx > self.state_timeout:
            silent = time.monotonic() - self._last_rx
            if self._proc.poll() is not None:
                raise self._child_failed(f"is gone: no state for {silent:.3f} s")
            raise RobotInterfaceError(
                f"robot process sent no state for {silent:.3f} s (state_timeout {self.state_timeout:g} s)"
            )
        assert self._state is not None
        return self._state

    def write_command(self, t: float, u: np.ndarray) -> None:
        """Send ``u`` [rad/s] stamped ``t`` [s]; never blocks (a full queue drops and counts it)."""
        if self._closed:
            raise RobotInterfaceError("the robot process was closed")
        self._seq += 1
        msg = protocol.pack(
            self._token, {"seq": self._seq, "t": float(t), "u": np.asarray(u, dtype=float).tolist()}
        )
        try:
            self._push.send(msg, zmq.NOBLOCK)
        except zmq.Again:
            self.send_drops += 1

    def _op(self, op: str) -> None:
        with contextlib.suppress(zmq.ZMQError):
            self._push.send(protocol.pack(self._token, {"op": op}), zmq.NOBLOCK)

    def clear_fault(self) -> None:
        """Ask the robot to leave its protective stop (it then waits at rest for commands)."""
        self._op("clear")

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self._proc.pid

    def kill(self) -> None:
        """Kill the child at once (SIGKILL), as a crash would (for tests)."""
        self._proc.kill()

    def close(self) -> None:
        """Stop the child (``quit``, then kill after 2 s) and release the sockets (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if hasattr(self, "_push"):
            self._op("quit")
        with contextlib.suppress(OSError, ValueError):
            if self._proc.stdin is not None:
                self._proc.stdin.close()
        try:
            self._proc.wait(2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(2.0)
        for name in ("_sub", "_push"):
            sock = getattr(self, name, None)
            if sock is not None:
                sock.close(0)
        self._ctx.term()
        self._finalizer.detach()
        for stream in (self._proc.stdout, self._proc.stderr):
            if stream is not None:
                with contextlib.suppress(OSError, ValueError):
                    stream.close()

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), **{k: v for k, v in self.config.items() if k != "q0"}}


def _kill(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()


def _drain(stream: Any, into: deque[str]) -> None:
    with contextlib.suppress(ValueError, OSError):
        for line in stream:
            into.append(line)


# -- the child -------------------------------------------------------------------------------------
def serve(config: dict[str, Any], out: Any = sys.stdout) -> int:
    """Run the robot: bind, say ``READY``, then step the plant every period until told to quit
    (or the stdin pipe closes). Returns the exit code."""
    from ..plant.kinematic import KinematicPlant
    from ..robot.bundled import load_robot
    from .plant_stepper import PlantStepper

    token = str(config["token"])
    robot = load_robot(config["robot"], tip=config.get("tip"))
    n = robot.dof
    dt = float(config["dt"])
    if config["plant"] == "mujoco":
        from ..plant.mujoco import MujocoPlant
        from .mujoco_robot import physics_substeps

        options = {"substeps": physics_substeps(dt), **config.get("plant_options", {})}
        plant: Any = MujocoPlant(robot, dt, **options)
    else:
        plant = KinematicPlant(robot, dt)
    stepper = PlantStepper(plant, np.array(config["q0"], dtype=float))
    timeout, max_jump = float(config["command_timeout"]), float(config["max_jump"])
    brake = float(config["stop_acceleration"]) * dt
    vmax = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit * 1.05, np.inf)
    drop, jitter, latency = float(config["drop"]), float(config["jitter"]), float(config.get("latency", 0.0))
    inbox: deque[tuple[float, bytes]] = deque(maxlen=4096)  # (due time, message)
    outbox: deque[tuple[float, bytes]] = deque(maxlen=4096)
    rng = np.random.default_rng(int(config["seed"]))

    ctx = zmq.Context()
    pub, pull = ctx.socket(zmq.PUB), ctx.socket(zmq.PULL)
    for sock in (pub, pull):
        protocol.configure(sock)
    pull.setsockopt(zmq.RCVHWM, 64)
    state_port = pub.bind_to_random_port(protocol.HOST)
    command_port = pull.bind_to_random_port(protocol.HOST)
    out.write(READY + json.dumps({"state": state_port, "command": command_port}) + "\n")
    out.flush()

    quit_event = threading.Event()
    threading.Thread(target=_watch_parent, args=(quit_event,), daemon=True).start()
    u_cmd = np.zeros(n)  # newest accepted command
    u = np.zeros(n)  # what the plant gets
    last_seq = -1
    last_cmd: float | None = None  # when the last fresh command arrived [s, monotonic]
    fault = ""
    rejected = 0
    seq = 0
    t0 = time.monotonic()
    deadline = t0 + dt
    try:
        while not quit_event.is_set():
            now = time.monotonic()
            while True:  # drain the socket into the inbox (held `latency` before it is read)
                try:
                    inbox.append((now + latency, pull.recv(zmq.NOBLOCK)))
                except zmq.Again:
                    break
            while inbox and inbox[0][0] <= now:  # the due commands, oldest first; the newest wins
                data = inbox.popleft()[1]
                try:
                    msg = protocol.unpack(data, token)
                except ProtocolMessageError:
                    rejected += 1
                    continue
                op = msg.get("op")
                if op == "quit":
                    return 0
                if op == "clear":
                    fault, last_cmd, u_cmd = "", None, np.zeros(n)
                    continue
                if drop and rng.random() < drop:
                    continue
                try:
                    k, t_cmd = int(protocol.number(msg, "seq")), protocol.number(msg, "t")
                    new = np.array(protocol.vector(msg, "u", n))
                except ProtocolMessageError:
                    rejected += 1
                    continue
                if k <= last_seq or now - t_cmd > timeout:  # out of order or stale
                    continue
                last_seq = k
                if fault:
                    continue
                jump = np.abs(new - u_cmd)
                if float(jump.max()) > max_jump:
                    j = int(np.argmax(jump))
                    fault = f"command jump: |Δu| = {jump[j]:.3g} rad/s on joint {j + 1} > {max_jump:g}"
                elif bool((np.abs(new) > vmax).any()):
                    j = int(np.argmax(np.abs(new) - vmax))
                    fault = f"velocity limit: |u| = {abs(new[j]):.3g} rad/s on joint {j + 1} > {vmax[j]:.3g}"
                else:
                    u_cmd, last_cmd = new, now
            if not fault and last_cmd is not None and now - last_cmd > timeout:
                fault = f"no command for {now - last_cmd:.3f} s (timeout {timeout:g} s)"
            if fault:  # protective stop: brake to rest, every joint together
                mag = float(np.abs(u).max())
                u = u * (max(0.0, 1.0 - brake / mag) if mag > 0 else 0.0)
            else:
                u = u_cmd
            try:
                stepper.step(u)
            except Exception as exc:  # the physics diverged: stop for good
                fault = f"physics: {exc}"
                u = np.zeros(n)
            seq += 1
            if jitter:
                time.sleep(float(rng.uniform(0.0, jitter)))
            if not (drop and rng.random() < drop):
                state = {"seq": seq, "t": time.monotonic() - t0, "q": stepper.q.tolist(),
                         "dq": stepper.dq.tolist(), "fault": fault, "rejected": rejected}  # fmt: skip
                outbox.append((time.monotonic() + latency, protocol.pack(token, state)))
            while outbox and outbox[0][0] <= time.monotonic():
                with contextlib.suppress(zmq.Again):
                    pub.send(outbox.popleft()[1], zmq.NOBLOCK)
            left = deadline - time.monotonic()
            if left > 0:
                time.sleep(left)
            deadline += dt
            if time.monotonic() - deadline > 10 * dt:  # far behind: re-anchor
                deadline = time.monotonic() + dt
    finally:
        pub.close(0)
        pull.close(0)
        ctx.term()
    return 0


def _watch_parent(quit_event: threading.Event) -> None:
    """Set ``quit_event`` when stdin reaches EOF: the parent closed it or died."""
    with contextlib.suppress(OSError, ValueError):
        while sys.stdin.readline():
            pass
    quit_event.set()


def main() -> int:
    """Entry point of ``python -m filtered_ik.servo.robot_process``: settings on the first stdin line."""
    line = sys.stdin.readline(MAX_CONFIG_BYTES)
    try:
        config = json.loads(line)
        if not isinstance(config, dict) or not isinstance(config.get("token"), str):
            raise ValueError("the settings must be a JSON object with a token")
    except ValueError as exc:
        sys.stderr.write(f"robot process: bad settings on stdin: {exc}\n")
        return 2
    try:
        return serve(config)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:
        sys.stderr.write(f"robot process failed: {type(exc).__name__}: {exc}\n")
        return 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
