"""Timed waypoints from a CSV or JSON file, interpolated smoothly (C¹).

Positions: piecewise cubic Hermite with Catmull–Rom tangents (finite differences of the
neighbours), zero velocity at the first and last waypoint, held after the last one.
Orientations (optional): per segment the SO(3) geodesic between consecutive waypoints with
minimum-jerk timing, so ω is continuous and zero at every waypoint.

File formats (times in [s], positions in [m], quaternions x, y, z, w):

* CSV with a header row: ``t,x,y,z`` and optionally ``qx,qy,qz,qw``.
* JSON: ``{"waypoints": [{"t": 0.0, "p": [x, y, z], "quat": [qx, qy, qz, qw]}, ...]}``
  (``quat`` optional, all or none), or a bare list of such objects.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import FilteredIKError, TrajectoryError
from ..validation import as_rotations, parse_number, real_number, shorten_numbers
from .base import ArrayLike, Trajectory, as_times, min_jerk


def _clip(text: str, limit: int = 80) -> str:
    text = shorten_numbers(text)
    return text if len(text) <= limit else text[: limit - 1] + "…"


@dataclass(frozen=True, eq=False)
class Waypoints(Trajectory):
    """Interpolated timed waypoints (see module doc). ``times`` strictly increasing [s],
    ``points`` (K, 3) [m], ``rotations`` (K, 3, 3) or ``None``."""

    times: np.ndarray
    points: np.ndarray
    rotations: np.ndarray | None = None
    label: str = "waypoints"

    def __post_init__(self) -> None:
        t = np.asarray(self.times, float)
        p = np.asarray(self.points, float)
        if t.ndim != 1 or t.size < 2:
            raise TrajectoryError(f"need at least 2 waypoints, got {t.size}")
        if p.shape != (t.size, 3):
            raise TrajectoryError(f"points must have shape ({t.size}, 3), got {p.shape}")
        if not (np.isfinite(t).all() and np.isfinite(p).all()):
            raise TrajectoryError("waypoint times and positions must be finite")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0])
            raise TrajectoryError(
                f"waypoint times must be strictly increasing: t[{i}] = {t[i]:g} s, "
                f"t[{i + 1}] = {t[i + 1]:g} s. Sort the rows or fix the times."
            )
        if self.rotations is not None:
            try:
                R = as_rotations(self.rotations, t.size, "waypoint rotations")
            except FilteredIKError as exc:
                raise TrajectoryError(str(exc)) from None
            object.__setattr__(self, "rotations", R)
            object.__setattr__(self, "has_orientation", True)
            xis = np.array([pin.log3(R[i].T @ R[i + 1]) for i in range(t.size - 1)])
            object.__setattr__(self, "_xis", xis)
        # Catmull–Rom tangents, zero at the ends
        m = np.zeros_like(p)
        m[1:-1] = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "_tangents", m)
        object.__setattr__(self, "duration", float(t[-1]))

    def _segment(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        ts, scalar = as_times(t)
        T = self.times
        tc = np.clip(ts, T[0], T[-1])
        i = np.clip(np.searchsorted(T, tc, side="right") - 1, 0, T.size - 2)
        h = T[i + 1] - T[i]
        tau = (tc - T[i]) / h
        moving = (ts >= T[0]) & (ts <= T[-1])
        return i, tau, np.where(moving, h, np.inf), scalar

    def position(self, t: ArrayLike) -> np.ndarray:
        i, s, h, scalar = self._segment(t)
        hh = np.where(np.isfinite(h), h, self.times[i + 1] - self.times[i])[:, None]
        s = s[:, None]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        P, M = self.points, self._tangents  # type: ignore[attr-defined]
        p = h00 * P[i] + h10 * hh * M[i] + h01 * P[i + 1] + h11 * hh * M[i + 1]
        return p[0] if scalar else p

    def velocity(self, t: ArrayLike) -> np.ndarray:
        i, s, h, scalar = self._segment(t)
        hh = h[:, None]
        s = s[:, None]
        d00, d10 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1
        d01, d11 = -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
        P, M = self.points, self._tangents  # type: ignore[attr-defined]
        hf = np.where(np.isfinite(hh), hh, 1.0)
        v = (d00 * P[i] + d01 * P[i + 1]) / hf + d10 * M[i] + d11 * M[i + 1]
        v = np.where(np.isfinite(hh), v, 0.0)
        return v[0] if scalar else v

    def _geodesic(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """(segment index, fraction s of the segment's SO(3) geodesic covered, its rate ṡ [1/s],
        scalar input?) at times ``t``: minimum-jerk timing within each segment, ṡ = 0 while held
        before the first waypoint and after the last."""
        i, tau, h, scalar = self._segment(t)
        s, ds = min_jerk(tau)
        rate = np.where(np.isfinite(h), ds / np.where(np.isfinite(h), h, 1.0), 0.0)
        return i, s, rate, scalar

    def orientation(self, t: ArrayLike) -> np.ndarray:
        if self.rotations is None:
            return super().orientation(t)
        i, s, _, scalar = self._geodesic(t)
        R = np.array(
            [
                self.rotations[k] @ pin.exp3(sk * self._xis[k])  # type: ignore[attr-defined]
                for k, sk in zip(i, s, strict=True)
            ]
        )
        return R[0] if scalar else R

    def angular_velocity(self, t: ArrayLike) -> np.ndarray:
        if self.rotations is None:
            return super().angular_velocity(t)
        i, _, rate, scalar = self._geodesic(t)
        axes = np.einsum("kij,kj->ki", self.rotations[i], self._xis[i])  # type: ignore[attr-defined]
        w = rate[:, None] * axes
        return w[0] if scalar else w


def _quat_rotations(quats: np.ndarray, source: str) -> np.ndarray:
    norms = np.linalg.norm(quats, axis=1)
    if np.any(norms < 1e-9) or not np.isfinite(quats).all():
        raise TrajectoryError(f"{source}: quaternions must be finite and non-zero (x, y, z, w)")
    q = quats / norms[:, None]
    return np.array([pin.Quaternion(w, x, y, z).toRotationMatrix() for x, y, z, w in q])


def load_waypoints(path: str | Path) -> Waypoints:
    """Read timed waypoints from a ``.csv`` or ``.json`` file (see module doc)."""
    p = Path(path)
    if not p.is_file():
        raise TrajectoryError(f"waypoint file not found: '{p}'")
    try:
        size = p.stat().st_size
        if size > MAX_WAYPOINT_BYTES:
            raise TrajectoryError(
                f"waypoint file '{p}' is {size / 1e6:.0f} MB, over the {MAX_WAYPOINT_BYTES // 2**20} MiB limit "
                "(a waypoint is ~50 bytes: that is over 300 000 waypoints); thin it out"
            )
        with open(p, "rb") as fh:
            raw = fh.read(MAX_WAYPOINT_BYTES + 1)  # a file that grew since stat() is still bounded
        if len(raw) > MAX_WAYPOINT_BYTES:
            raise TrajectoryError(f"waypoint file '{p}' is over the {MAX_WAYPOINT_BYTES // 2**20} MiB limit")
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark (Excel's CSV) is not part of the header
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"cannot read waypoint file '{p}': {exc}") from exc
    if not text.strip():
        raise TrajectoryError(f"waypoint file '{p}' is empty: give at least 2 timed waypoints")
    if p.suffix.lower() == ".json":
        rows = _json_rows(text, p)
    elif p.suffix.lower() == ".csv":
        rows = _csv_rows(text, p)
    else:
        raise TrajectoryError(f"waypoint file '{p}' must end in .csv or .json")
    t = np.array([r[0] for r in rows], float)
    pts = np.array([r[1] for r in rows], float)
    quats = [r[2] for r in rows]
    if any(qq is not None for qq in quats) and any(qq is None for qq in quats):
        raise TrajectoryError(f"{p}: give a quaternion for every waypoint or for none")
    R = _quat_rotations(np.array(quats, float), str(p)) if quats and quats[0] is not None else None
    return Waypoints(t, pts, R, label=p.name)


Row = tuple[float, list[float], list[float] | None]

#: Largest waypoint file read [bytes], checked before reading.
MAX_WAYPOINT_BYTES = 16 * 2**20


def _json_number(text: str) -> float:
    """A JSON number literal as float, refusing what cannot be one (a 400-digit integer)."""
    try:
        return parse_number(text, "number")
    except FilteredIKError as exc:
        raise ValueError(str(exc)) from None


def _json_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows (waypoints must be finite)")


def _real(value: object, what: str) -> float:
    try:
        return real_number(value, what)
    except FilteredIKError as exc:
        raise ValueError(str(exc)) from None


def _json_rows(text: str, p: Path) -> list[Row]:
    try:
        data = json.loads(text, parse_int=_json_number, parse_float=_json_number, parse_constant=_json_constant)
    except ValueError as exc:  # JSONDecodeError too
        raise TrajectoryError(f"malformed JSON in '{p}': {shorten_numbers(str(exc))[:300]}") from None
    except RecursionError:
        raise TrajectoryError(
            f'\'{p}\': JSON nested too deeply; waypoints are a flat list of {{"t", "p", "quat"}} objects'
        ) from None
    items = data.get("waypoints") if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise TrajectoryError(f"'{p}': expected a list of waypoints or {{\"waypoints\": [...]}}")
    rows: list[Row] = []
    for k, it in enumerate(items):
        try:
            t = _real(it["t"], "t")
            pos = [_real(x, "p") for x in it["p"]]
            quat = [_real(x, "quat") for x in it["quat"]] if "quat" in it else None
        except (KeyError, TypeError, ValueError) as exc:
            raise TrajectoryError(
                f'\'{p}\' waypoint {k}: needs "t" (s) and "p" ([x, y, z] m), optional '
                f'"quat" ([x, y, z, w]), all numbers; {shorten_numbers(str(exc))[:200] or type(exc).__name__}'
            ) from None
        if len(pos) != 3 or (quat is not None and len(quat) != 4):
            raise TrajectoryError(f"'{p}' waypoint {k}: p needs 3 numbers, quat 4")
        rows.append((t, pos, quat))
    return rows


def _csv_rows(text: str, p: Path) -> list[Row]:
    try:
        return _csv_records(text, p)
    except csv.Error as exc:  # e.g. a field over csv.field_size_limit() (128 KiB)
        raise TrajectoryError(f"'{p}': not a waypoint CSV ({exc})") from None


def _csv_records(text: str, p: Path) -> list[Row]:
    reader = csv.reader(line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#"))
    header = [h.strip() for h in next(reader, [])]
    need = ["t", "x", "y", "z"]
    if header[:4] != need:
        raise TrajectoryError(
            f"'{p}': the header must start with t,x,y,z (optionally qx,qy,qz,qw), got {_clip(','.join(header))}"
        )
    if header[4:] not in ([], ["qx", "qy", "qz", "qw"]):
        raise TrajectoryError(
            f"'{p}': the header must be t,x,y,z or t,x,y,z,qx,qy,qz,qw (a full quaternion), "
            f"got {_clip(','.join(header))}"
        )
    has_q = len(header) == 8
    rows: list[Row] = []
    for k, rec in enumerate(reader, start=2):
        try:
            vals = [parse_number(x, "value") for x in rec]
        except FilteredIKError as exc:
            raise TrajectoryError(f"'{p}' line {k}: {exc}") from None
        if len(vals) != len(header):
            raise TrajectoryError(f"'{p}' line {k}: {len(vals)} values, header has {len(header)}")
        rows.append((vals[0], vals[1:4], vals[4:8] if has_q else None))
    if len(rows) < 2:
        raise TrajectoryError(f"'{p}' has {len(rows)} waypoint(s): give at least 2")
    return rows
