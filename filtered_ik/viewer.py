"""Browser viewer (meshcat, through ``pinocchio.visualize.MeshcatVisualizer``).

Draws each run's robot from its URDF visuals in its own colour, the desired path (white
polyline), each run's tip trace (appearing as the run goes), a marker at the current target
and, for pose tasks, a frame triad at the target. Several runs of the same robot share one
scene, overlaid, semi-transparent. Playback is a meshcat animation sub-sampled to ``fps``.

* :func:`export_html` writes a self-contained HTML file (no server, no network needed).
* :func:`play_live` serves the scene on ``host`` (loopback unless asked otherwise).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_atomic
from .errors import FilteredIKError, InvalidParameterError
from .simulation import SimulationLog
from .validation import positive

#: RGBA colour per controller (blue, red, green: countable against meshcat's background).
RUN_COLOURS = {"filtered": (0.15, 0.35, 1.0, 0.75), "dls": (1.0, 0.15, 0.1, 0.75),
               "pinv": (0.1, 0.85, 0.2, 0.75)}
_FALLBACK = [(0.9, 0.6, 0.1, 0.75), (0.7, 0.2, 0.9, 0.75), (0.1, 0.8, 0.8, 0.75)]
LABELS = {"filtered": "filtered inverse", "dls": "DLS", "pinv": "pseudoinverse"}


class ViewerError(FilteredIKError):
    """The meshcat viewer could not be started or used."""


# -- server --------------------------------------------------------------------------------------
def _drain(stream: Any) -> None:
    for _ in iter(lambda: stream.read1(65536), b""):
        pass


class MeshcatServer:
    """A meshcat server subprocess with its web port on ``host`` only; a context manager.

    The server is stopped on exit from the ``with`` block, at interpreter exit, and on
    Ctrl-C. Its output pipes are drained (meshcat's own launcher never reads them and hangs
    after a few hundred browser connections).
    """

    def __init__(self, host: str = "127.0.0.1", timeout: float = 20.0) -> None:
        self.host = host
        self.timeout = timeout
        self.proc: subprocess.Popen[bytes] | None = None
        self.zmq_url = ""
        self.web_url = ""
        self.visualizer: Any = None

    def start(self) -> Any:
        import meshcat

        cmd = [sys.executable, "-u", "-m", "filtered_ik.meshcat_server", "--host", self.host]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True)
        atexit.register(self.stop)
        deadline = time.monotonic() + self.timeout
        assert self.proc.stdout is not None and self.proc.stderr is not None
        while not (self.zmq_url and self.web_url):
            line = self.proc.stdout.readline().decode(errors="replace").strip()
            if line.startswith("zmq_url="):
                self.zmq_url = line.split("=", 1)[1]
            elif line.startswith("web_url="):
                self.web_url = line.split("=", 1)[1]
            if self.proc.poll() is not None or time.monotonic() > deadline:
                err = self.proc.stderr.read().decode(errors="replace").strip().splitlines()
                self.stop()
                raise ViewerError(f"the meshcat server did not start on '{self.host}': "
                                  f"{err[-1] if err else 'no output'}")
        for s in (self.proc.stdout, self.proc.stderr):
            threading.Thread(target=_drain, args=(s,), daemon=True).start()
        with contextlib.redirect_stdout(None):  # meshcat prints its URL on connect
            self.visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        return self.visualizer

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        with contextlib.suppress(Exception):
            atexit.unregister(self.stop)

    def __enter__(self) -> Any:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


# -- scene ---------------------------------------------------------------------------------------
def _meshcat_visualizer_class() -> Any:
    """``pinocchio.visualize.MeshcatVisualizer``, imported without the 1.4 s detour through
    trimesh that ``pinocchio.visualize`` takes (for its Viser viewer) when viser is absent."""
    import importlib.util

    if "pinocchio.visualize" not in sys.modules and importlib.util.find_spec("viser") is None \
            and "trimesh" not in sys.modules:
        sys.modules["trimesh"] = None  # type: ignore[assignment]  # ImportError inside pinocchio
        try:
            from pinocchio.visualize import MeshcatVisualizer
        finally:
            del sys.modules["trimesh"]
        return MeshcatVisualizer
    from pinocchio.visualize import MeshcatVisualizer

    return MeshcatVisualizer


def _colour(log: SimulationLog, index: int) -> tuple[float, float, float, float]:
    name = str(log.meta.get("controller", ""))
    return RUN_COLOURS.get(name, _FALLBACK[index % len(_FALLBACK)])


def _hex(rgba: Sequence[float]) -> int:
    r, g, b = (round(255 * c) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _robot_for(log: SimulationLog) -> Any:
    from .bundled import BUNDLED_ARMS, load_robot

    name = str(log.meta.get("robot", ""))
    tip = log.meta.get("tip")
    if name in BUNDLED_ARMS:
        return load_robot(name, tip=tip)
    urdf = log.meta.get("urdf")
    if not urdf:
        raise ViewerError(f"the log does not say which robot it is (robot = '{name}')")
    return load_robot(str(urdf), tip=tip)


def _visual_model(robot: Any) -> tuple[Any, Any]:
    import pinocchio as pin

    full, collision, visual = pin.buildModelsFromUrdf(str(robot.urdf_path),
                                                      list(robot.package_dirs))
    if robot.full_model_lock_ids:
        model, (visual, collision) = pin.buildReducedModel(
            full, [visual, collision], list(robot.full_model_lock_ids),
            robot.full_model_reference)
    else:
        model = full
    return model, (collision, visual)


def frame_indices(log: SimulationLog, fps: float, speed: float) -> np.ndarray:
    """Log rows shown at each animation frame: playback time j/fps ↔ sim time j·speed/fps."""
    dt = float(log.meta.get("dt", log.t[1] - log.t[0] if len(log) > 1 else 1.0))
    frames = int(np.floor(float(log.t[-1]) / (speed / fps))) + 1 if len(log) else 0
    idx = np.round(np.arange(frames) * (speed / fps) / dt).astype(int)
    return np.clip(idx, 0, len(log) - 1)


def build_scene(vis: Any, logs: Sequence[SimulationLog], fps: float = 30.0,
                speed: float = 1.0, trace_chunks: int = 40) -> Any:
    """Load every run into ``vis`` and return the meshcat ``Animation`` of the replay."""
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from meshcat.animation import Animation

    MeshcatVisualizer = _meshcat_visualizer_class()

    if not logs:
        raise InvalidParameterError("nothing to show: give at least one log")
    fps = positive(fps, "fps", "1/s")
    speed = positive(speed, "speed")
    names = {str(log.meta.get("robot")) for log in logs}
    if len(names) > 1:
        raise InvalidParameterError(f"side-by-side runs must share one robot, got {sorted(names)}")
    robot = _robot_for(logs[0])
    model, (collision, visual) = _visual_model(robot)

    vis.delete()
    vis["/Background"].set_property("top_color", [0.55, 0.7, 0.9])
    vis["/Background"].set_property("bottom_color", [0.12, 0.15, 0.3])
    reach = float(np.max(np.linalg.norm(np.vstack([lg.p for lg in logs]), axis=1))) + 0.2
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [1.1 * reach, 0.75 * reach, 0.95 * reach])

    path = logs[0].p_des[:: max(1, len(logs[0]) // 2000)].T.astype(np.float32)
    vis["path"].set_object(g.Line(g.PointsGeometry(path),
                                  g.LineBasicMaterial(color=0xFFFFFF, linewidth=2)))
    vis["target"].set_object(g.Sphere(0.012), g.MeshLambertMaterial(color=0xFFD700))
    pose = any(lg.meta.get("task") == "pose" for lg in logs)
    if pose:
        vis["target_frame"].set_object(g.triad(0.08))

    vizs = []
    for i, log in enumerate(logs):
        rgba = _colour(log, i)
        root = f"run{i}_{log.meta.get('controller', 'run')}"
        viz = MeshcatVisualizer(model, collision, visual)
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName=root, visual_color=list(rgba))
        vizs.append(viz)
        # tip trace in chunks that appear as the run reaches them
        edges = np.linspace(0, len(log) - 1, trace_chunks + 1).astype(int)
        for c in range(trace_chunks):
            seg = log.p[edges[c]: edges[c + 1] + 1: max(1, (edges[c + 1] - edges[c]) // 20)]
            seg = np.vstack([seg, log.p[edges[c + 1]]]).T.astype(np.float32)
            vis[f"traces/{root}/{c:03d}"].set_object(
                g.Line(g.PointsGeometry(seg), g.LineBasicMaterial(color=_hex(rgba), linewidth=2)))

    anim = Animation(default_framerate=round(fps))
    base = logs[0]
    idx0 = frame_indices(base, fps, speed)
    shown = [0] * len(logs)  # trace chunks made visible so far, per run
    for j, k0 in enumerate(idx0):
        with anim.at_frame(vis, j) as frame:
            frame["target"].set_transform(tf.translation_matrix(base.p_des[k0]))
            if pose:
                frame["target_frame"].set_transform(tf.translation_matrix(base.p_des[k0]))
            for i, (log, viz) in enumerate(zip(logs, vizs, strict=True)):
                k = min(int(k0), len(log) - 1)
                viz.viewer = frame
                try:
                    viz.display(robot.to_pinocchio(log.q[k]).copy())
                finally:
                    viz.viewer = vis
                root = f"run{i}_{log.meta.get('controller', 'run')}"
                reached = int(np.floor(k / max(1, len(log) - 1) * trace_chunks))
                for c in range(shown[i], reached) if j else range(trace_chunks):
                    frame[f"traces/{root}/{c:03d}"].set_property(
                        "visible", "boolean", bool(c < reached))
                shown[i] = max(shown[i], reached)
    return anim


def legend_html(logs: Sequence[SimulationLog]) -> str:
    """An HTML overlay naming each run in its colour."""
    items = []
    for i, log in enumerate(logs):
        r, g, b, _ = _colour(log, i)
        name = LABELS.get(str(log.meta.get("controller")), str(log.meta.get("controller")))
        items.append(f'<div><span style="display:inline-block;width:12px;height:12px;'
                     f'background:rgb({int(255 * r)},{int(255 * g)},{int(255 * b)});'
                     f'margin-right:6px"></span>{name}</div>')
    meta = logs[0].meta
    title = f"{meta.get('robot')} · {meta.get('trajectory')} · {meta.get('task')} task"
    return ('<div id="filtered-ik-legend" style="position:fixed;left:10px;top:10px;'
            'font:13px sans-serif;color:#fff;background:rgba(0,0,0,0.45);padding:6px 10px;'
            f'border-radius:4px;z-index:10"><b>{title}</b>'
            + "".join(items) + '<div style="opacity:0.8">white: desired path, '
            'gold: target</div></div>')


def export_html(logs: Sequence[SimulationLog], path: str | Path, fps: float = 30.0,
                speed: float = 1.0) -> Path:
    """Write a self-contained HTML replay of ``logs`` (side by side) to ``path``, atomically."""
    from .atomic import check_writable

    check_writable(path, "HTML replay")
    with MeshcatServer("127.0.0.1") as vis:
        anim = build_scene(vis, logs, fps, speed)
        vis.set_animation(anim, play=True, repetitions=1)
        html = vis.static_html()
    html = html.replace("</body>", legend_html(logs) + "</body>", 1)
    return write_atomic(path, lambda p: p.write_text(html, encoding="utf-8"), "HTML replay")


@contextlib.contextmanager
def live_scene(logs: Sequence[SimulationLog], host: str = "127.0.0.1", speed: float = 1.0,
               fps: float = 30.0) -> Iterator[MeshcatServer]:
    """Serve the replay of ``logs`` on ``host``; the server stops when the block ends."""
    server = MeshcatServer(host)
    vis = server.start()
    try:
        anim = build_scene(vis, logs, fps, speed)
        vis.set_animation(anim, play=True, repetitions=1)
        yield server
    finally:
        server.stop()


def play_live(logs: Sequence[SimulationLog], host: str = "127.0.0.1", open_browser: bool = False,
              speed: float = 1.0) -> None:
    """Serve the replay and wait for Ctrl-C (the server is stopped on exit or on SIGTERM)."""
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        with live_scene(logs, host, speed) as server:
            scope = "this machine only (loopback)" if host in ("127.0.0.1", "localhost", "::1") \
                else f"address {host}: reachable from the network"
            print(f"meshcat viewer: {server.web_url}  (listening on {scope}; Ctrl-C to stop)")
            for i, log in enumerate(logs):
                print(f"  run{i}: {LABELS.get(str(log.meta.get('controller')), '?')}, colour "
                      f"{_colour(log, i)[:3]}")
            if open_browser:
                import webbrowser

                if not webbrowser.open(server.web_url):
                    print("no browser found here; open the URL above yourself")
            while True:
                time.sleep(0.5)
    except KeyboardInterrupt:
        print("viewer stopped")
    finally:
        signal.signal(signal.SIGTERM, previous)
