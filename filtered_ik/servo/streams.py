"""Scripted command streams: a timed list of commands (from a JSON file or a generator), each
held until the next one starts.

File format (JSON, at most :data:`MAX_STREAM_BYTES`, :data:`MAX_SEGMENTS` entries; unknown keys
are refused)::

    {"version": 1,
     "commands": [
       {"t": 0.0, "twist": [0.1, 0, 0, 0, 0, 0], "frame": "base"},
       {"t": 2.0, "pose": [[1,0,0,0.4],[0,1,0,0],[0,0,1,0.5],[0,0,0,1]]},
       {"t": 4.0, "jog": [0, 0.2, 0, 0, 0, 0, 0]},
       {"t": 5.0, "stop": true}
     ]}

``t`` [s] from the start of the stream, non-decreasing; ``twist`` [m/s, rad/s] in ``frame``
(``base`` or ``tool``, default ``base``); ``pose`` a 4×4 homogeneous matrix [m]; ``jog`` joint
velocities [rad/s]; ``stop`` sends nothing from then on (the servo's watchdog stops the arm).
The stream ends at the last entry's ``t`` (or runs on with the last command until the duration).

Generators: ``push-out`` (the tool straight out from the shoulder, past full reach, then back)
and ``circle`` (a twist that traces a horizontal circle).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import CommandStreamError
from ..robot.model import Robot
from .commands import FRAMES, Command, JointJog, PoseTarget, Twist

MAX_STREAM_BYTES = 4 * 1024 * 1024
"""Largest command-stream file read [bytes]."""
MAX_SEGMENTS = 100_000
"""Most entries in a command stream."""
GENERATORS = ("push-out", "circle")
"""Built-in streams."""
_KEYS = {"t", "twist", "frame", "pose", "jog", "stop"}


@dataclass(frozen=True)
class Segment:
    """One entry: from ``t`` [s] on, send ``kind`` (``twist``, ``pose``, ``jog``, ``stop``) with
    ``value`` (twist (6,), pose (4, 4), jog (n,), or None) in ``frame``."""

    t: float
    kind: str
    value: np.ndarray | None
    frame: str = "base"


class CommandStream:
    """Timed segments; :meth:`command` gives the command for time t (None: send nothing).

    Args:
        segments: Entries in time order.
        duration: Length of the stream [s] (default: the last entry's t).
        label: Name for reports.
    """

    def __init__(self, segments: list[Segment], duration: float | None = None, label: str = "stream") -> None:
        if not segments:
            raise CommandStreamError("a command stream needs at least one entry")
        self.segments = segments
        self._times = np.array([s.t for s in segments])
        self.duration = float(segments[-1].t if duration is None else duration)
        self.label = label

    def segment(self, t: float) -> Segment | None:
        """The entry in force at time t [s] (None before the first)."""
        i = int(np.searchsorted(self._times, t, side="right")) - 1
        return self.segments[i] if i >= 0 else None

    def command(self, t: float, stamp: float, seq: int | None = None) -> Command | None:
        """The command to send at stream time ``t`` [s], stamped ``stamp`` [s, servo clock]."""
        seg = self.segment(t)
        if seg is None or seg.kind == "stop" or seg.value is None:
            return None
        if seg.kind == "twist":
            return Twist(seg.value, seg.frame, stamp=stamp, seq=seq, source=self.label)
        if seg.kind == "pose":
            return PoseTarget(seg.value, stamp=stamp, seq=seq, source=self.label)
        return JointJog(seg.value, stamp=stamp, seq=seq, source=self.label)


def _number(value: object, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CommandStreamError(f"{what} must be a finite number, got {value!r}")
    return float(value)


def _numbers(value: object, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CommandStreamError(f"{what} must be numbers of shape {shape}, got {value!r}"[:300]) from exc
    if arr.shape != shape or not np.isfinite(arr).all():
        raise CommandStreamError(f"{what} must be finite numbers of shape {shape}, got shape {arr.shape}")
    return arr


def parse_stream(data: object, robot: Robot, label: str = "file") -> CommandStream:
    """A :class:`CommandStream` from the decoded JSON document (see the module docstring)."""
    if not isinstance(data, dict) or set(data) - {"version", "commands"}:
        raise CommandStreamError('a command stream is a JSON object {"version": 1, "commands": [...]}')
    if data.get("version", 1) != 1:
        raise CommandStreamError(
            f"unsupported command-stream version {data.get('version')!r}; this reads version 1"
        )
    entries = data.get("commands")
    if not isinstance(entries, list) or not entries:
        raise CommandStreamError('"commands" must be a non-empty list of entries')
    if len(entries) > MAX_SEGMENTS:
        raise CommandStreamError(f"{len(entries)} entries > {MAX_SEGMENTS}, the most a stream may hold")
    segments: list[Segment] = []
    last = -math.inf
    for i, e in enumerate(entries):
        where = f"commands[{i}]"
        if not isinstance(e, dict):
            raise CommandStreamError(f"{where} must be an object")
        unknown = set(e) - _KEYS
        if unknown:
            raise CommandStreamError(f"{where} has unknown keys {sorted(unknown)}; valid: {sorted(_KEYS)}")
        t = _number(e.get("t"), f"{where}.t [s]")
        if t < 0 or t < last:
            raise CommandStreamError(f"{where}.t = {t:g} s: times must be >= 0 and non-decreasing")
        last = t
        kinds = [k for k in ("twist", "pose", "jog", "stop") if k in e]
        if len(kinds) != 1:
            raise CommandStreamError(f"{where} must have exactly one of twist, pose, jog, stop")
        kind = kinds[0]
        frame = e.get("frame", "base")
        if frame not in FRAMES or (kind != "twist" and "frame" in e):
            raise CommandStreamError(f"{where}.frame must be one of {FRAMES} and only on a twist")
        value: np.ndarray | None
        if kind == "twist":
            value = _numbers(e["twist"], (6,), f"{where}.twist [m/s, rad/s]")
        elif kind == "pose":
            value = _numbers(e["pose"], (4, 4), f"{where}.pose")
            try:
                PoseTarget(value)
            except ValueError as exc:
                raise CommandStreamError(f"{where}.pose: {exc}") from exc
        elif kind == "jog":
            value = _numbers(e["jog"], (robot.dof,), f"{where}.jog [rad/s]")
        else:
            if e["stop"] is not True:
                raise CommandStreamError(f"{where}.stop must be true")
            value = None
        segments.append(Segment(t, kind, value, frame))
    return CommandStream(segments, label=label)


def load_stream(path: str | Path, robot: Robot) -> CommandStream:
    """Read a command-stream JSON file (size-capped, strictly checked)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_STREAM_BYTES:
            raise CommandStreamError(f"{p}: {size} bytes > {MAX_STREAM_BYTES}, the largest stream file read")
        with p.open("rb") as fh:
            raw = fh.read(MAX_STREAM_BYTES + 1)
    except OSError as exc:
        raise CommandStreamError(f"cannot read command stream {p}: {exc.strerror or exc}") from exc
    if len(raw) > MAX_STREAM_BYTES:
        raise CommandStreamError(f"{p}: larger than {MAX_STREAM_BYTES} bytes")
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise CommandStreamError(f"{p} is not a JSON command stream: {exc}"[:300]) from exc
    return parse_stream(data, robot, label=p.stem)


def _shoulder(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Origin of the second joint (the first for single-joint chains) at q [m]."""
    data = robot.create_data()
    pin.forwardKinematics(robot.model, data, robot.to_pinocchio(np.asarray(q, dtype=float)))
    return np.array(data.oMi[2 if robot.model.njoints > 2 else 1].translation)


def push_direction(robot: Robot, q: np.ndarray | None = None) -> np.ndarray:
    """Unit vector from the shoulder (the second joint's origin) to the tip at q (default
    ``robot.default_q0``): a twist along it stretches the arm toward full reach."""
    q = robot.default_q0 if q is None else q
    d = robot.fk(q) - _shoulder(robot, q)
    norm = float(np.linalg.norm(d))
    if norm < 1e-9:
        raise CommandStreamError(f"{robot.name}: the tip is at the shoulder; no push-out direction")
    return d / norm


def reach(robot: Robot, samples: int = 4096) -> float:
    """Full reach from the shoulder [m], estimated as the largest shoulder-to-tip distance over
    ``samples`` configurations drawn (seeded) inside the joint limits (within a few mm of the
    true reach for the bundled arms)."""
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    data = robot.create_data()
    first = 2 if robot.model.njoints > 2 else 1
    best = 0.0
    for q in rng.uniform(lo, hi, size=(samples, robot.dof)):
        pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q))
        d = data.oMf[robot.tip_frame_id].translation - data.oMi[first].translation
        best = max(best, float(np.sqrt(d @ d)))
    return best


def push_out(robot: Robot, speed: float = 0.2, past: float = 0.3, back: float | None = None) -> CommandStream:
    """The tool straight out from the shoulder at ``speed`` [m/s] until the target would be
    ``past`` [m] beyond full reach (:func:`reach`), then back at the same speed for ``back`` [s]
    (default: the time from the start to full reach, so the tip returns near its start), then
    stop."""
    if not (math.isfinite(speed) and speed > 0) or not (math.isfinite(past) and past >= 0):
        raise CommandStreamError(f"push-out needs speed > 0 [m/s] and past >= 0 [m], got {speed}, {past}")
    d = push_direction(robot)
    q0 = robot.default_q0
    travel = max(reach(robot) - float(np.linalg.norm(robot.fk(q0) - _shoulder(robot, q0))), 0.0)
    out_time = (travel + past) / speed
    back_time = travel / speed if back is None else back
    v = np.r_[speed * d, 0.0, 0.0, 0.0]
    segments = [
        Segment(0.0, "twist", v),
        Segment(out_time, "twist", -v),
        Segment(out_time + back_time, "stop", None),
    ]
    return CommandStream(segments, label="push-out")


def circle(robot: Robot, radius: float = 0.05, period: float = 4.0, turns: float = 2.0) -> CommandStream:
    """A base-frame twist that traces a horizontal circle of ``radius`` [m] in ``period`` [s]
    (sampled every 10 ms), ``turns`` times, then stop."""
    if not all(math.isfinite(x) and x > 0 for x in (radius, period, turns)):
        raise CommandStreamError("circle needs radius [m], period [s] and turns > 0")
    w = 2 * math.pi / period
    times = np.arange(0.0, turns * period, 0.01)
    segments = [
        Segment(float(t), "twist", radius * w * np.array([-math.sin(w * t), math.cos(w * t), 0, 0, 0, 0]))
        for t in times
    ]
    segments.append(Segment(turns * period, "stop", None))
    return CommandStream(segments, label="circle")


def generator(name: str, robot: Robot, **options: Any) -> CommandStream:
    """A built-in stream by name (:data:`GENERATORS`)."""
    if name == "push-out":
        return push_out(robot, **options)
    if name == "circle":
        return circle(robot, **{k: v for k, v in options.items() if k in ("radius", "period", "turns")})
    raise CommandStreamError(f"unknown stream {name!r}; valid: {', '.join(GENERATORS)}, or a .json file")
