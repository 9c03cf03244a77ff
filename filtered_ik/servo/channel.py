"""Commands from another process: a ZeroMQ channel the servo's loop polls without blocking.

A command source in the servo's own process — a Python thread — shares the servo loop's GIL:
each time it runs, the loop may wait for it (docs/servo.md, "Real time"). In another process it
shares nothing. :meth:`Servo.listen <filtered_ik.servo.Servo.listen>` opens a
:class:`CommandChannel` (a ZeroMQ PULL socket); a :class:`CommandSender` (a PUSH socket) in any
process sends it :class:`~filtered_ik.servo.commands.Twist`, :class:`~filtered_ik.servo.commands.PoseTarget`
and :class:`~filtered_ik.servo.commands.JointJog` commands. The servo's loop reads the channel
right after each tick, for the next (:meth:`CommandChannel.poll`: non-blocking, at most
:data:`MAX_PER_POLL` messages, none started too close to the next deadline) and offers each
command to :meth:`Servo.submit <filtered_ik.servo.Servo.submit>`, so a command from the
channel is accepted or dropped (late, out of order, non-finite) exactly as one submitted in the
process, and a sender that dies or stops sending is a watchdog stop after ``timeout``. :meth:`Servo.step_once
<filtered_ik.servo.Servo.step_once>` polls it before each tick too.

The wire format is :mod:`~filtered_ik.servo.protocol`'s: a msgpack map signed with
HMAC-SHA256 under a 256-bit key drawn per channel, carrying ``{"kind": "twist" | "pose" |
"jog", "values": [...], "frame": "base" | "tool", "stamp" [s, the sender's time.monotonic()],
"seq": int | None, "source": str}``. ``time.monotonic`` is system-wide on Linux, so the stamps
of another process compare with the servo's clock.

Exposure (docs/threat-model.md): by default the socket is an ``ipc://`` path inside a fresh
0700 folder (other users cannot connect), ``tcp://127.0.0.1`` on a random port where ipc is
missing; an endpoint that is not loopback is refused unless ``allow_remote``. Every message must
carry a valid signature (whoever lacks :attr:`CommandChannel.address`'s key cannot command the
arm, on any endpoint). A message over :data:`MAX_COMMAND_BYTES`, unsigned, or not a well-formed
command is refused and counted (:attr:`CommandChannel.counts`), never applied, and never raises
into the loop; ZeroMQ itself drops a connection that sends a message over its 64 KiB cap. The
queue holds at most :data:`QUEUE_LENGTH` messages each way: a flooding sender is held back
(:meth:`CommandSender.send` returns False), the loop never waits.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
import time
from dataclasses import dataclass
from typing import Any

import zmq

from ..errors import CommandError, InvalidParameterError, ProtocolMessageError
from . import protocol
from .commands import Command, JointJog, PoseTarget, Twist

MAX_COMMAND_BYTES = 4096
"""Largest command message the channel accepts [bytes] (a 64-joint jog is ~700)."""
MAX_PER_POLL = 32
"""Most messages one :meth:`CommandChannel.poll` reads (the rest wait for the next tick)."""
QUEUE_LENGTH = 256
"""Messages queued at most on each side (ZeroMQ's high-water marks)."""
MAX_SOURCE_CHARS = 64
"""Longest ``source`` name a message may carry."""
KINDS = {"twist": 6, "pose": 16}
"""Command kinds on the wire and their number of values (a ``"jog"`` has one per joint)."""
LOOPBACK = ("tcp://127.0.0.1:", "tcp://localhost:", "tcp://[::1]:")
"""Endpoint prefixes that are loopback."""


@dataclass(frozen=True)
class ChannelAddress:
    """Where a :class:`CommandSender` connects, and the key it signs with (picklable: hand it
    to the sending process through a pipe, its stdin or ``multiprocessing``; never on a command
    line, where other users can read it).

    Attributes:
        endpoint: The ZeroMQ endpoint (``ipc://...`` or ``tcp://127.0.0.1:PORT``).
        key: The channel's signing key (hex).
        dof: Joints of the servoed arm (a :class:`~filtered_ik.servo.commands.JointJog` has this many values).
    """

    endpoint: str
    key: str
    dof: int

    def __repr__(self) -> str:  # the key stays out of logs and tracebacks
        return f"ChannelAddress(endpoint={self.endpoint!r}, key=<secret>, dof={self.dof})"

    def to_dict(self) -> dict[str, Any]:
        """The address as JSON-able data (for a child's stdin)."""
        return {"endpoint": self.endpoint, "key": self.key, "dof": self.dof}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ChannelAddress:
        """The inverse of :meth:`to_dict`."""
        try:
            return cls(str(data["endpoint"]), str(data["key"]), int(data["dof"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidParameterError(
                f"a channel address needs endpoint, key and dof, got {sorted(data)!r}"
            ) from exc


@dataclass(frozen=True)
class ChannelCounts:
    """Messages the channel read, and those it refused (never applied), by reason.

    Attributes:
        received: Messages read (refused ones included).
        commands: Well-formed commands handed to the servo (which may still drop them as late,
            out of order or non-finite: :attr:`Servo.drops <filtered_ik.servo.Servo.drops>`).
        oversized: Longer than :data:`MAX_COMMAND_BYTES`.
        unsigned: Not a msgpack map signed with the channel's key.
        malformed: Signed, but not a command (kind, value count, types, a rotation that is not one).
        errors: Anything else the poll survived (the socket failing); the loop kept running.
    """

    received: int = 0
    commands: int = 0
    oversized: int = 0
    unsigned: int = 0
    malformed: int = 0
    errors: int = 0

    @property
    def refused(self) -> int:
        return self.oversized + self.unsigned + self.malformed


def encode(command: Command) -> dict[str, Any]:
    """The wire fields of a command (see the module docstring)."""
    base = {"stamp": command.stamp, "seq": command.seq, "source": command.source}
    if type(command) is Twist:
        return {"kind": "twist", "values": command.v.tolist(), "frame": command.frame, **base}
    if type(command) is PoseTarget:
        return {"kind": "pose", "values": command.pose.ravel().tolist(), **base}
    if type(command) is JointJog:
        return {"kind": "jog", "values": command.dq.tolist(), **base}
    raise CommandError(f"a channel carries a Twist, PoseTarget or JointJog, got {type(command).__name__}")


def decode(fields: dict[str, Any], dof: int) -> Command:
    """The command the wire fields describe, checked as the command's own constructor checks
    it; :class:`~filtered_ik.errors.CommandError` says what is wrong."""
    kind = fields.get("kind")
    size = dof if kind == "jog" else KINDS.get(kind) if isinstance(kind, str) else None
    if size is None:
        raise CommandError(f"kind must be one of twist, pose, jog, got {kind!r}")
    values = fields.get("values")
    if (
        not isinstance(values, list)
        or len(values) != size
        or not all(type(x) is float or (type(x) is int and abs(x) < 2**53) for x in values)
    ):
        raise CommandError(f"a {kind} needs values: a list of {size} numbers")
    stamp = fields.get("stamp")
    if type(stamp) is not float and type(stamp) is not int:
        raise CommandError("stamp must be a number [s, time.monotonic()]")
    seq = fields.get("seq")
    if seq is not None and (type(seq) is not int or not -(2**63) <= seq < 2**63):
        raise CommandError("seq must be a 64-bit integer or nil")
    source = fields.get("source", "")
    if not isinstance(source, str) or len(source) > MAX_SOURCE_CHARS:
        raise CommandError(f"source must be a text of at most {MAX_SOURCE_CHARS} characters")
    if kind == "twist":
        frame = fields.get("frame", "base")
        if not isinstance(frame, str):
            raise CommandError("frame must be base or tool")
        return Twist(values, frame, stamp=float(stamp), seq=seq, source=source)
    if kind == "pose":
        return PoseTarget([values[0:4], values[4:8], values[8:12], values[12:16]], stamp=float(stamp), seq=seq,
                          source=source)  # fmt: skip
    return JointJog(values, stamp=float(stamp), seq=seq, source=source)


def _check_endpoint(endpoint: str, allow_remote: bool) -> str:
    if not isinstance(endpoint, str) or not endpoint.startswith(("ipc://", "tcp://")):
        raise InvalidParameterError(f"endpoint must be ipc://PATH or tcp://HOST:PORT, got {endpoint!r}")
    if endpoint.startswith("tcp://") and not endpoint.startswith(LOOPBACK) and not allow_remote:
        raise InvalidParameterError(
            f"endpoint {endpoint!r} is not loopback: other machines could reach it; use "
            "tcp://127.0.0.1:PORT or ipc://, or pass allow_remote=True (messages are still signed)"
        )
    return endpoint


class CommandChannel:
    """The servo's end of a command channel (usually made by :meth:`Servo.listen
    <filtered_ik.servo.Servo.listen>`): a bound ZeroMQ PULL socket, read without blocking.

    Args:
        dof: Joints of the servoed arm.
        endpoint: Where to bind (``None``: a private ``ipc://`` path, else ``tcp://127.0.0.1``
            on a random port). ``tcp://127.0.0.1:0``-style wildcards (``:*``) pick a free port.
        allow_remote: Accept a non-loopback ``tcp://`` endpoint.
    """

    def __init__(self, dof: int, endpoint: str | None = None, *, allow_remote: bool = False) -> None:
        if isinstance(dof, bool) or not isinstance(dof, int) or not 1 <= dof <= protocol.MAX_JOINTS:
            raise InvalidParameterError(f"dof must be an integer 1..{protocol.MAX_JOINTS}, got {dof!r}")
        self.dof = dof
        self._key = secrets.token_hex(32)
        self._folder: str | None = None
        self._ctx = zmq.Context()
        sock = self._ctx.socket(zmq.PULL)
        protocol.configure(sock)  # LINGER 0, ZeroMQ's own 64 KiB cap
        sock.setsockopt(zmq.RCVHWM, QUEUE_LENGTH)
        try:
            if endpoint is None:
                if zmq.has("ipc"):
                    self._folder = tempfile.mkdtemp(prefix="filtered-ik-servo-")  # 0700
                    endpoint = f"ipc://{os.path.join(self._folder, 'commands')}"
                else:
                    endpoint = f"{protocol.HOST}:*"
            sock.bind(_check_endpoint(endpoint, allow_remote))
            bound = sock.getsockopt_string(zmq.LAST_ENDPOINT)
        except BaseException:
            sock.close(0)
            self._ctx.term()
            self._remove_folder()
            raise
        self._sock: zmq.Socket[Any] | None = sock
        self.address = ChannelAddress(bound, self._key, dof)
        """Where senders connect and the key they sign with (:class:`ChannelAddress`)."""
        self._received = self._commands = self._oversized = self._unsigned = self._malformed = self._errors = 0
        self.last_error = ""
        """The last message refused or error survived, and why (empty: none)."""

    @property
    def counts(self) -> ChannelCounts:
        """Messages read and refused so far (:class:`ChannelCounts`)."""
        return ChannelCounts(
            self._received, self._commands, self._oversized, self._unsigned, self._malformed, self._errors
        )

    @property
    def closed(self) -> bool:
        return self._sock is None

    def wait(self, timeout: float) -> bool:
        """Block until a message is waiting or ``timeout`` [s] passed; True when one is (for
        lock-step use with :meth:`Servo.step_once <filtered_ik.servo.Servo.step_once>`; the
        real-time loop never waits)."""
        sock = self._sock
        if sock is None:
            return False
        return bool(sock.poll(max(0, round(timeout * 1000)), zmq.POLLIN))

    def poll(self, limit: int = MAX_PER_POLL, until_ns: int | None = None) -> list[Command]:
        """The well-formed commands waiting (at most ``limit`` messages read, and none started
        at or after ``until_ns`` [ns, ``time.monotonic_ns()``]), oldest first; never blocks and
        never raises: refused messages and socket errors are counted."""
        sock = self._sock
        out: list[Command] = []
        if sock is None:
            return out
        try:
            for _ in range(limit):
                events = sock.get(zmq.EVENTS)  # cheaper than a recv that raises when empty
                if not (isinstance(events, int) and events & zmq.POLLIN):
                    break
                if until_ns is not None and time.monotonic_ns() >= until_ns:
                    break
                data = sock.recv(zmq.NOBLOCK)
                self._received += 1
                cmd = self._decode(data)
                if cmd is not None:
                    out.append(cmd)
        except Exception as exc:  # the socket itself failed (or raced empty): count it, keep the loop alive
            self._errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
        return out

    def _decode(self, data: bytes) -> Command | None:
        if len(data) > MAX_COMMAND_BYTES:
            self._oversized += 1
            self.last_error = f"message of {len(data)} bytes > {MAX_COMMAND_BYTES}"
            return None
        try:
            fields = protocol.unpack(data, self._key)
        except ProtocolMessageError as exc:
            self._unsigned += 1
            self.last_error = str(exc)
            return None
        try:
            cmd = decode(fields, self.dof)
        except (CommandError, ValueError, TypeError, OverflowError) as exc:
            self._malformed += 1
            self.last_error = f"not a command: {exc}"
            return None
        self._commands += 1
        return cmd

    def note_error(self, exc: BaseException) -> None:
        """Count an error survived while handling the channel's commands (the servo's loop)."""
        self._errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"

    def _remove_folder(self) -> None:
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None

    def close(self) -> None:
        """Close the socket (idempotent); queued messages are discarded."""
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close(0)
            self._ctx.term()
        self._remove_folder()

    def __enter__(self) -> CommandChannel:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CommandSender:
    """The sending end of a :class:`CommandChannel`, for any process (a PUSH socket).

    Args:
        address: The channel's :class:`ChannelAddress` (``servo.listen().address``).
    """

    def __init__(self, address: ChannelAddress) -> None:
        if not isinstance(address, ChannelAddress):
            raise InvalidParameterError(f"CommandSender needs a ChannelAddress, got {type(address).__name__}")
        self.address = address
        self._ctx = zmq.Context()
        sock = self._ctx.socket(zmq.PUSH)
        protocol.configure(sock)
        sock.setsockopt(zmq.SNDHWM, QUEUE_LENGTH)
        try:
            sock.connect(address.endpoint)
        except BaseException:
            sock.close(0)
            self._ctx.term()
            raise
        self._sock: zmq.Socket[Any] | None = sock
        self.sent = 0
        """Messages handed to ZeroMQ."""
        self.send_drops = 0
        """Commands not sent because the queue was full (the servo not reading, or gone)."""

    def send(self, command: Command) -> bool:
        """Queue ``command`` for the servo without blocking; False (counted) when the queue is
        full. Acceptance is the servo's (late, out-of-order and non-finite commands are dropped
        there, as by :meth:`Servo.submit <filtered_ik.servo.Servo.submit>`)."""
        sock = self._sock
        if sock is None:
            raise InvalidParameterError("the command sender is closed")
        data = protocol.pack(self.address.key, encode(command))
        try:
            sock.send(data, zmq.NOBLOCK)
        except zmq.Again:
            self.send_drops += 1
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        """Close the socket (idempotent; LINGER 0: unsent messages are discarded)."""
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close(0)
            self._ctx.term()

    def __enter__(self) -> CommandSender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
