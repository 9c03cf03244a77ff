"""Self-contained HTML replays: meshcat's viewer script, the scene and the overlay in one file.

No server and no network: the page carries meshcat's ``main.min.js`` and the scene's commands
as base64 MessagePack, applied in order (static scene first, animation last; see
:mod:`filtered_ik.viz.scene` for why the order matters).
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from pathlib import Path

from ..atomic import check_writable, write_atomic
from ..sim.log import SimulationLog
from .overlay import overlay_html, page_title
from .packing import packb
from .scene import Scene, build_scene

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>{mainjs}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function (cmds) {{
  for (var i = 0; i < cmds.length; i++) {{
    var s = atob(cmds[i]), b = new Uint8Array(s.length);
    for (var k = 0; k < s.length; k++) b[k] = s.charCodeAt(k);
    viewer.handle_command_bytearray(b);
  }}
}})([{commands}]);
</script>
{overlay}
</body>
</html>
"""


def _meshcat_js() -> str:
    import meshcat

    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


def scene_html(scene: Scene) -> str:
    """The HTML page of ``scene``."""
    blobs = [base64.b64encode(packb(c)).decode("ascii") for c in [*scene.commands, scene.animation]]
    return _PAGE.format(
        title=page_title(scene.overlay),
        mainjs=_meshcat_js().replace("</script", "<\\/script"),
        commands=",".join(f'"{b}"' for b in blobs),
        overlay=overlay_html(scene.overlay),
    )


def export_html(
    logs: Sequence[SimulationLog],
    path: str | Path,
    fps: float = 30.0,
    speed: float = 1.0,
    geometry: str = "auto",
    *,
    inside: str | Path | None = None,
) -> Path:
    """Write a self-contained HTML replay of ``logs`` (side by side) to ``path``, atomically
    (``inside``: the output folder the user named, when the tool picked the file name: no
    symbolic link below it is followed).

    ``fps`` [1/s]: animation frame rate; ``speed``: sim seconds per playback second;
    ``geometry``: ``"auto"``, ``"visual"`` or ``"collision"`` (see
    :func:`filtered_ik.viz.geometry.drawn_geometry`)."""
    if inside is None:
        check_writable(path, "HTML replay")
    page = scene_html(build_scene(logs, fps, speed, geometry=geometry))

    def writer(tmp: Path) -> None:
        tmp.write_text(page, encoding="utf-8")

    return write_atomic(path, writer, "HTML replay", inside=inside)


def preload() -> None:
    """Import what an export needs (meshcat's geometry, coal), e.g. before worker processes fork."""
    import coal  # noqa: F401
    import meshcat.commands
    import meshcat.geometry  # noqa: F401
