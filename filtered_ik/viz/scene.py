"""The replay scene of one or more runs: meshcat commands, their animation, and overlay data.

Run i sits under node ``/meshcat/run{i}``, offset along a horizontal axis ``u`` (the arm's
reach direction, so that the side camera sees every arm from the side) with its robot (its
colour), the desired path (black), its tip trace (its colour, appearing as the run goes), the
current target (gold) and, for pose tasks, a triad at the tip.

Ordering matters for meshcat: its ``three.js`` mixer writes an animated property only when the
keyframe value *changes*, so a command that sets a transform after the animation was loaded
wins for every constant track (a Panda joint that does not move left links at the base's
height). :class:`Scene` therefore keeps the static commands (with every animated node already
at its frame-0 pose) apart from the animation, which is always sent last.

Playback time ``s`` [s] maps to sim time ``t = s·speed``; animation frame j is ``s = j/fps``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InvalidParameterError, ViewerError
from ..sim.log import SimulationLog
from ..validation import positive
from .geometry import DrawnGeometry, drawn_geometry
from .packing import float32_array
from .run_style import RunStyle, run_styles
from .singular import SINGULAR_W_FRACTION, singular_threshold

#: Most animation frames a replay may have (10 min of playback at 30 frames/s).
MAX_FRAMES = 18_000
_HIDDEN = np.array([0.0, 0.0, -1000.0])  # trace chunks wait out of sight until reached


@dataclass
class Scene:
    """A replay ready to send to meshcat or to embed in a page.

    Attributes:
        commands: Lowered meshcat commands (``set_object``, ``set_transform``,
            ``set_property``), in the order they must be applied.
        animation: The lowered ``set_animation`` command; apply it after :attr:`commands`.
        overlay: JSON-ready data of the page overlay (see :mod:`filtered_ik.viz.overlay`).
        styles: The runs' labels and colours.
    """

    commands: list[dict[str, Any]]
    animation: dict[str, Any]
    overlay: dict[str, Any]
    styles: list[RunStyle] = field(default_factory=list)


def robot_for(log: SimulationLog) -> Any:
    """The :class:`~filtered_ik.robot.model.Robot` a log was recorded with."""
    import warnings

    from ..errors import ChainWarning
    from ..robot.bundled import BUNDLED_ARMS, load_robot

    name = str(log.meta.get("robot", ""))
    tip = log.meta.get("tip")
    with warnings.catch_warnings():  # said when the run was made; a replay only draws it
        warnings.simplefilter("ignore", ChainWarning)
        if name in BUNDLED_ARMS:
            robot = load_robot(name, tip=tip)
        else:
            urdf = log.meta.get("urdf")
            if not urdf:
                raise ViewerError(f"the log does not say which robot it is (robot = {name!r})")
            robot = load_robot(str(urdf), tip=tip)
    n = log.q.shape[1] if log.q.ndim == 2 else -1
    if n != robot.dof:
        raise ViewerError(
            f"the log's q has {n} columns but its robot '{robot.name}' (tip '{robot.tip}') has {robot.dof} "
            "joints: the log was recorded with another URDF or tip"
        )
    for key in ("p", "p_des"):
        values = getattr(log, key)
        if not np.isfinite(values).all():
            row = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
            raise ViewerError(f"the log's {key} holds NaN or inf (first at row {row}): it cannot be drawn")
    return robot


def frame_indices(log: SimulationLog, fps: float, speed: float) -> np.ndarray:
    """Log rows shown at each animation frame: playback time j/fps ↔ sim time j·speed/fps.

    Raises :class:`InvalidParameterError` when the replay would need more than
    :data:`MAX_FRAMES` frames (say a log claiming t[-1] = 1e5 s)."""
    if not len(log):
        return np.zeros(0, dtype=int)
    t_end = float(log.t[-1])
    dt = float(log.meta.get("dt", log.t[1] - log.t[0] if len(log) > 1 else 1.0))
    if not (np.isfinite(t_end) and np.isfinite(dt) and dt > 0 and t_end >= 0):
        raise InvalidParameterError(f"log time axis is not usable (t[-1] = {t_end}, dt = {dt})")
    frames = t_end / (speed / fps)
    if frames + 1 > MAX_FRAMES:
        need = t_end * fps / (MAX_FRAMES - 1)
        raise InvalidParameterError(
            f"a replay of {t_end:g} s at speed {speed:g} and {fps:g} frames/s needs {frames:.0f} frames; "
            f"the limit is {MAX_FRAMES}: pass a speed ≥ {need:.3g} (--speed) or trim the log"
        )
    idx = np.round(np.arange(int(np.floor(frames)) + 1) * (speed / fps) / dt).astype(int)
    return np.clip(idx, 0, len(log) - 1)


def check_replayable(robot: Any, duration: float | None, fps: float = 30.0, speed: float = 1.0) -> None:
    """Raise the error a replay of a ``duration`` [s] run of ``robot`` would end in (geometry
    that cannot be drawn or is outside the URDF's folders, too many frames), before the run."""
    if duration is not None and np.isfinite(duration) and duration * fps / speed + 1 > MAX_FRAMES:
        raise InvalidParameterError(
            f"a replay of {duration:g} s at {fps:g} frames/s needs more than {MAX_FRAMES} frames; "
            "record a shorter run for --html/--view, or replay the saved log with `view --speed`"
        )
    drawn_geometry(robot)


def _layout_axis(logs: Sequence[SimulationLog]) -> np.ndarray:
    """Horizontal unit vector along which the runs sit: the arm's reach direction (mean tip
    position), else the main horizontal direction of the tip motion, else world y."""
    p = np.vstack([lg.p for lg in logs])[:, :2]
    mean = p.mean(axis=0)
    if np.linalg.norm(mean) > 0.05:
        return np.array([*(mean / np.linalg.norm(mean)), 0.0])
    centred = p - mean
    if np.abs(centred).max() > 1e-3:
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        return np.array([*vt[0], 0.0])
    return np.array([0.0, 1.0, 0.0])


def run_offsets(logs: Sequence[SimulationLog], spacing: float | None = None) -> np.ndarray:
    """World offsets [m] of the runs, side by side along :func:`_layout_axis`, centred.

    ``spacing`` default: 1.6 × the largest tip distance from the base seen in the logs.
    """
    reach = float(np.max(np.linalg.norm(np.vstack([lg.p for lg in logs]), axis=1)))
    step = 1.6 * max(reach, 0.2) if spacing is None else spacing
    s = (np.arange(len(logs)) - 0.5 * (len(logs) - 1)) * step
    return s[:, None] * _layout_axis(logs)[None, :]


def _to_rotated(p: np.ndarray) -> list[float]:
    """World point (z up) → meshcat's y-up camera frame (x, z, −y)."""
    return [float(p[0]), float(p[2]), float(-p[1])]


def side_camera(
    points: np.ndarray, axis: np.ndarray, fov_deg: float = 30.0, aspect: float = 1.6
) -> dict[str, Any]:
    """A camera [m] that frames ``points`` (world, (N, 3)) from the side: it looks across the
    layout ``axis`` u (so u runs left → right on screen), slightly from above, with a narrow
    field of view so that runs left and right of centre are not drawn as mirror images. The
    scene sits in the lower part of the picture, under the overlay."""
    u = axis
    v = np.cross([0.0, 0.0, 1.0], u)  # viewing direction; screen right = v × z = u
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (lo + hi)
    half_w = 0.5 * float(np.dot(hi - lo, np.abs(u))) + 0.15
    half_h = 0.5 * float(hi[2] - lo[2]) + 0.15
    tan = np.tan(np.radians(fov_deg) / 2)
    dist = 1.05 * max(1.3 * half_h / tan, half_w / (aspect * tan))
    elevation = np.radians(14.0)
    eye = centre - v * dist * np.cos(elevation) + np.array([0.0, 0.0, dist * np.sin(elevation)])
    target = centre + np.array([0.0, 0.0, 0.3 * dist * tan])  # content below the overlay
    eye = eye + (target - centre)
    return {"position": _to_rotated(eye), "target": _to_rotated(target), "fov": fov_deg}


def _safe(name: str) -> str:
    """A meshcat node name: letters, digits, ``_ . -`` only (URDF names reach the page)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "_"


def _set_transform(path: str, matrix: np.ndarray) -> dict[str, Any]:
    return {"type": "set_transform", "path": path, "matrix": [float(x) for x in matrix.T.ravel()]}


def _set_property(path: str, key: str, value: Any) -> dict[str, Any]:
    return {"type": "set_property", "path": path, "property": key, "value": value}


def _set_object(path: str, geometry: Any, material: Any = None) -> dict[str, Any]:
    from meshcat.commands import SetObject
    from meshcat.path import Path as MeshcatPath

    parts = tuple(p for p in path.split("/") if p)
    return dict(SetObject(geometry, material, MeshcatPath(parts)).lower())


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


class _Tracks:
    """Keyframe tracks per node, lowered to meshcat's set_animation format with flat
    ``times``/``values`` typed arrays (three.js reads them directly; no per-key maps)."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.clips: dict[str, list[dict[str, Any]]] = {}

    def add(
        self, path: str, frames: np.ndarray, position: np.ndarray, quaternion: np.ndarray | None = None
    ) -> None:
        tracks = [
            {
                "name": ".position",
                "type": "vector3",
                "times": float32_array(frames),
                "values": float32_array(position),
            }
        ]
        if quaternion is not None:
            tracks.append(
                {
                    "name": ".quaternion",
                    "type": "quaternion",
                    "times": float32_array(frames),
                    "values": float32_array(quaternion),
                }
            )
        self.clips[path] = tracks

    def lower(self) -> dict[str, Any]:
        return {
            "type": "set_animation",
            "path": "",
            "options": {"play": False, "repetitions": 1},
            "animations": [
                {"path": path, "clip": {"fps": self.fps, "name": "default", "tracks": tracks}}
                for path, tracks in self.clips.items()
            ],
        }


def _poses(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (F, 3) and three.js quaternions (x, y, z, w) (F, 4) of rigid transforms."""
    import pinocchio as pin

    quats = np.array([pin.Quaternion(m[:3, :3]).coeffs() for m in matrices])
    # keep consecutive quaternions in one hemisphere (three.js interpolates between keys)
    flips = np.cumsum(np.r_[0, (np.einsum("ij,ij->i", quats[1:], quats[:-1]) < 0).astype(int)]) % 2
    quats[flips == 1] *= -1.0
    return matrices[:, :3, 3], quats


def _running_peak(dq: np.ndarray) -> np.ndarray:
    return np.maximum.accumulate(np.abs(dq).max(axis=1)) if dq.size else np.zeros(len(dq))


def _round(a: np.ndarray, digits: int = 4) -> list[float | None]:
    """Values rounded to ``digits`` significant digits; NaN/inf become None (JSON null, shown
    as missing '–' by the overlay: a NaN error is not an error of 0)."""
    return [float(f"{x:.{digits}g}") if np.isfinite(x) else None for x in np.asarray(a, float)]


def build_scene(
    logs: Sequence[SimulationLog],
    fps: float = 30.0,
    speed: float = 1.0,
    trace_chunks: int = 40,
    spacing: float | None = None,
    geometry: str = "auto",
) -> Scene:
    """The :class:`Scene` of ``logs`` side by side (``spacing`` [m]; 0 overlays them).

    ``fps`` [1/s] is the animation frame rate, ``speed`` the playback speed-up (sim seconds per
    playback second). All runs must share one robot.
    """
    import meshcat.geometry as g

    if not logs:
        raise InvalidParameterError("nothing to show: give at least one log")
    fps = positive(fps, "fps", "1/s")
    speed = positive(speed, "speed")
    names = {str(log.meta.get("robot")) for log in logs}
    if len(names) > 1:
        raise InvalidParameterError(f"side-by-side runs must share one robot, got {sorted(names)}")
    longest = max(logs, key=len)
    idx0 = frame_indices(longest, fps, speed)
    robot = robot_for(logs[0])
    drawn: DrawnGeometry = drawn_geometry(robot, geometry)
    pose = any(lg.meta.get("task") == "pose" for lg in logs)
    styles = run_styles(logs)
    offsets = run_offsets(logs, spacing)
    frames = np.arange(len(idx0), dtype=float)

    cmds: list[dict[str, Any]] = [
        _set_property("/Background", "top_color", [0.93, 0.93, 0.93]),
        _set_property("/Background", "bottom_color", [0.62, 0.62, 0.65]),
        _set_property("/Grid", "visible", False),
        _set_property("/Axes", "visible", False),  # world axes would mix with the run colours
    ]
    tracks = _Tracks(fps)
    import pinocchio as pin

    data = drawn.model.createData()
    seen: list[np.ndarray] = []  # world points the camera must frame
    gdata = pin.GeometryData(drawn.geom_model)
    for i, (log, style) in enumerate(zip(logs, styles, strict=True)):
        node = f"/meshcat/run{i}"
        cmds.append(_set_transform(node, _translation(offsets[i])))
        ks = np.minimum(idx0, len(log) - 1)
        material = g.MeshPhongMaterial(color=style.hex_int, shininess=30)
        placements = np.array(
            [drawn.placements(robot.to_pinocchio(log.q[k]).copy(), data, gdata) for k in ks]
        ).reshape(len(ks), -1, 4, 4)  # (F, objects, 4, 4); an arm without geometry has 0 objects
        seen.append(placements[:: max(1, len(ks) // 100), :, :3, 3].reshape(-1, 3) + offsets[i])
        seen.append(np.vstack([log.p_des, log.p])[:: max(1, len(log) // 200)] + offsets[i])
        for o, name in enumerate(drawn.names):
            path = f"{node}/robot/{drawn.group}/{_safe(name)}"
            cmds.append(_set_object(f"{path}/shape", drawn.objects[o], material))
            cmds.append(_set_transform(f"{path}/shape", drawn.intrinsic[o]))
            cmds.append(_set_transform(path, placements[0, o]))
            tracks.add(path, frames, *_poses(placements[:, o]))
        step = max(1, len(log) // 2000)
        cmds.append(
            _set_object(
                f"{node}/path",
                g.Line(
                    g.PointsGeometry(log.p_des[::step].T.astype(np.float32)),
                    g.LineBasicMaterial(color=0x111111, linewidth=2),
                ),
            )
        )
        # WebGL draws lines 1 px wide whatever linewidth says: dots make the path visible
        dots = log.p_des[:: max(1, len(log) // 400)].T.astype(np.float32)
        cmds.append(
            _set_object(
                f"{node}/path_dots", g.Points(g.PointsGeometry(dots), g.PointsMaterial(size=0.006, color=0x111111))
            )
        )
        cmds.append(_set_object(f"{node}/target", g.Sphere(0.015), g.MeshLambertMaterial(color=0xFFC000)))
        cmds.append(_set_transform(f"{node}/target", _translation(log.p_des[ks[0]])))
        tracks.add(f"{node}/target", frames, log.p_des[ks])
        if pose:
            tips = np.array([robot.pose(log.q[k]).homogeneous for k in ks])
            cmds.append(_set_object(f"{node}/tip_frame", g.triad(0.1)))
            cmds.append(_set_transform(f"{node}/tip_frame", tips[0]))
            tracks.add(f"{node}/tip_frame", frames, *_poses(tips))
        # tip trace in chunks that jump into place when the run reaches them
        edges = np.linspace(0, len(log) - 1, trace_chunks + 1).astype(int)
        for c in range(trace_chunks):
            seg = log.p[edges[c] : edges[c + 1] + 1 : max(1, (edges[c + 1] - edges[c]) // 20)]
            seg = np.vstack([seg, log.p[edges[c + 1]]]).T.astype(np.float32)
            path = f"{node}/trace/{c:03d}"
            cmds.append(
                _set_object(
                    path, g.Line(g.PointsGeometry(seg), g.LineBasicMaterial(color=style.hex_int, linewidth=2))
                )
            )
            reached = np.nonzero(ks >= edges[c + 1])[0]
            j_c = int(reached[0]) if reached.size else None
            if j_c == 0:
                continue  # visible from the start: identity transform, no track
            cmds.append(_set_transform(path, _translation(_HIDDEN)))
            if j_c is None:
                continue
            tracks.add(path, np.array([0.0, j_c - 1.0, float(j_c)]), np.array([_HIDDEN, _HIDDEN, np.zeros(3)]))

    overlay = _overlay_data(
        logs, styles, idx0, longest.t[idx0], fps, speed, side_camera(np.vstack(seen), _layout_axis(logs)), pose
    )
    return Scene(cmds, tracks.lower(), overlay, styles)


def _overlay_data(
    logs: Sequence[SimulationLog],
    styles: Sequence[RunStyle],
    idx0: np.ndarray,
    sim_t: np.ndarray,
    fps: float,
    speed: float,
    camera: dict[str, Any],
    pose: bool,
) -> dict[str, Any]:
    """Per-frame readouts of every run (plain values; escaped where they enter the page)."""
    threshold = singular_threshold(logs)
    runs = []
    for log, style in zip(logs, styles, strict=True):
        ks = np.minimum(idx0, len(log) - 1)
        w = log.manipulability[ks]
        runs.append(
            {
                "label": style.label,
                "controller": str(log.meta.get("controller", "")),
                "colour": style.colour,
                "e": _round(log.error[ks]),
                "w": _round(w),
                "qd": _round(_running_peak(log.dq)[ks] if len(log) else np.zeros(len(ks))),
                "singular": [int(x) for x in (w < threshold)],
            }
        )
    meta = logs[0].meta
    return {
        "title": f"{meta.get('robot', '?')} · {meta.get('trajectory', '?')} · {meta.get('task', '?')} task",
        "order": "left to right: " + " | ".join(s.label for s in styles),
        "fps": fps,
        "speed": speed,
        "frames": len(idx0),
        "sim_t": _round(sim_t, 6),
        "threshold": float(f"{threshold:.3g}"),
        "threshold_text": f"near singular: w < {threshold:.2g} ({100 * SINGULAR_W_FRACTION:g} % of typical w)",
        "w_unit": "" if pose else " m³",
        "camera": camera,
        "runs": runs,
    }
