"""The live viewer: serve a replay from a local meshcat server until Ctrl-C.

The page is meshcat's, with the same overlay as the HTML replay (legend, clock, readouts,
controls). The server listens on ``host`` only (loopback by default) and stops with this
process, however it ends.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time
from collections.abc import Iterator, Sequence

from ..sim.log import SimulationLog
from .meshcat_bridge import OVERLAY_COMMAND
from .scene import Scene, ViewerError, build_scene
from .server import MeshcatServer, check_host

#: Server-side node that keeps the animation; created last, so that a browser connecting later
#: receives it after every object and transform (see :mod:`filtered_ik.viz.scene`).
ANIMATION_NODE = "/filtered_ik_animation"


def send_scene(server: MeshcatServer, scene: Scene) -> None:
    """Send ``scene`` to a started server: overlay page, static commands, then the animation."""
    answer = server.send_raw(OVERLAY_COMMAND, json.dumps(scene.overlay, allow_nan=False).encode("utf-8"))
    if answer != b"ok":
        raise ViewerError(f"the meshcat server refused the overlay: {answer.decode(errors='replace')}")
    server.send({"type": "delete", "path": ""})
    for command in scene.commands:
        server.send(command)
    server.send(scene.animation, store_at=ANIMATION_NODE)


@contextlib.contextmanager
def live_scene(
    logs: Sequence[SimulationLog], host: str = "127.0.0.1", speed: float = 1.0, fps: float = 30.0
) -> Iterator[MeshcatServer]:
    """Serve the replay of ``logs`` on ``host``; the server stops when the block ends."""
    scene = build_scene(logs, fps, speed)  # errors in the logs show before a server starts
    server = MeshcatServer(host)
    server.start()
    try:
        send_scene(server, scene)
        yield server
    finally:
        server.stop()


def play_live(
    logs: Sequence[SimulationLog], host: str = "127.0.0.1", open_browser: bool = False, speed: float = 1.0
) -> None:
    """Serve the replay and wait for Ctrl-C (then KeyboardInterrupt propagates: the CLI exits
    130); on SIGTERM the server is stopped and the process exits 143."""
    check_host(host)
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        with live_scene(logs, host, speed) as server:
            print(f"meshcat viewer: {server.web_url}  (listening on {server.scope}; Ctrl-C to stop)")
            from .run_style import run_styles

            for i, style in enumerate(run_styles(logs)):
                print(f"  run{i}: {style.label}, colour {style.colour}")
            if open_browser:
                import webbrowser

                if not webbrowser.open(server.browser_url()):  # the secret stays off its command line
                    print("no browser found here; open the URL above yourself")
            sys.stdout.flush()
            while True:
                time.sleep(0.5)
    except KeyboardInterrupt:
        print("viewer stopped")
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
