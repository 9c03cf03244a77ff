"""The wire format between a servo and a robot process: msgpack over ZeroMQ, every message
signed with a session key that never goes on the wire.

Two one-way streams, so that neither side ever waits on the other (a lost packet costs one
sample, never a stuck request):

* **state** (robot → servo), PUB → SUB with ``CONFLATE``: the servo always reads the newest
  state and never a backlog — ``{"seq", "t" [s, robot clock], "q" [rad], "dq" [rad/s],
  "fault" (text, empty when fine), "rejected" (messages refused so far)}``;
* **command** (servo → robot), PUSH → PULL: ``{"seq", "t" [s, servo clock], "u" [rad/s]}``, or
  ``{"op": "clear" | "quit"}``; the robot drains its queue every period and applies the newest
  command.

A message is the msgpack map ``{"body": <msgpack of the fields>, "mac": HMAC-SHA256(key, body)}``.
The 256-bit key is drawn per session by the parent and handed to the child on its stdin pipe
only, so a local process that connects to a port can neither forge a command nor learn the key
from the state it may read; the receiver checks the MAC in constant time, then ``seq`` (a
replayed message is not newer). Both sockets bind to 127.0.0.1 on random free ports, with
``LINGER`` 0 (closing never blocks) and a 64 KiB message cap (``MAXMSGSIZE``: a larger message
drops the connection).
"""

from __future__ import annotations

import hashlib
import hmac
import math
from typing import Any

import msgpack
import zmq

from ..errors import ProtocolMessageError

MAX_MESSAGE_BYTES = 64 * 1024
"""Largest message either side accepts [bytes]."""
MAX_JOINTS = 64
"""Most joints a message may carry."""
HOST = "tcp://127.0.0.1"
"""Where the robot process binds: the loopback interface only."""


def configure(sock: zmq.Socket[Any]) -> None:
    """LINGER 0 and the message cap on a socket (before bind/connect)."""
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.MAXMSGSIZE, MAX_MESSAGE_BYTES)


def pack(key: str, fields: dict[str, Any]) -> bytes:
    """A signed message carrying ``fields``."""
    body = msgpack.packb(fields, use_bin_type=True)
    mac = hmac.new(key.encode(), body, hashlib.sha256).digest()
    out: bytes = msgpack.packb({"body": body, "mac": mac}, use_bin_type=True)
    return out


def unpack(data: bytes, key: str) -> dict[str, Any]:
    """The fields of a message, checked to be signed with ``key`` and to be a map."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise ProtocolMessageError(f"message of {len(data)} bytes > {MAX_MESSAGE_BYTES}")
    outer = _decode(data)
    body, mac = outer.get("body"), outer.get("mac")
    if not isinstance(body, bytes) or not isinstance(mac, bytes):
        raise ProtocolMessageError("not a signed message (no body and mac)")
    if not hmac.compare_digest(mac, hmac.new(key.encode(), body, hashlib.sha256).digest()):
        raise ProtocolMessageError("bad signature: not from this session (wrong key)")
    return _decode(body)


def _decode(data: bytes) -> dict[str, Any]:
    try:
        msg = msgpack.unpackb(data, raw=False, strict_map_key=True, max_array_len=MAX_JOINTS, max_map_len=32)
    except (ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as exc:
        raise ProtocolMessageError(f"not a msgpack message: {exc}") from exc
    if not isinstance(msg, dict):
        raise ProtocolMessageError("not a map")
    return msg


def vector(msg: dict[str, Any], key: str, n: int) -> list[float]:
    """Field ``key``: n finite numbers."""
    v = msg.get(key)
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
        raise ProtocolMessageError(f"{key} must be a list of {n} numbers")
    out = [float(x) for x in v]
    if not all(math.isfinite(x) for x in out):
        raise ProtocolMessageError(f"{key} must be finite")
    return out


def number(msg: dict[str, Any], key: str) -> float:
    """Field ``key``: a finite number."""
    v = msg.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ProtocolMessageError(f"{key} must be a finite number")
    return float(v)
