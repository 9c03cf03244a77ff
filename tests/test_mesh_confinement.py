"""Mesh files are confined, by resolved real path, to the URDF's package roots, and the check
runs on the XML before Pinocchio or assimp opens anything (filtered_ik.robot.meshes)."""

import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.errors import RobotModelError, UnsafeMeshPathError
from filtered_ik.robot.meshes import MeshResolver, confined_urdf
from filtered_ik.viz.geometry import drawn_geometry

DATA = Path(__file__).parent / "data" / "meshed_arm"
BOX = (DATA / "meshes" / "box.stl").read_bytes()


def _layout(root: Path) -> Path:
    """root/ws/pkg/{urdf/arm.urdf, meshes/box.stl, meshes/link_out -> root/outside}, root/outside/secret.stl."""
    (root / "ws" / "pkg" / "urdf").mkdir(parents=True, exist_ok=True)
    (root / "ws" / "pkg" / "meshes").mkdir(exist_ok=True)
    (root / "ws" / "pkg" / "meshes" / "box.stl").write_bytes(BOX)
    (root / "outside").mkdir(exist_ok=True)
    (root / "outside" / "secret.stl").write_bytes(BOX)
    link = root / "ws" / "pkg" / "meshes" / "link_out"
    if not link.is_symlink():
        link.symlink_to(root / "outside")
    return root / "ws" / "pkg" / "urdf" / "arm.urdf"


def _urdf(path: Path, mesh: str, comment: str = "") -> Path:
    text = (DATA / "meshed_arm.urdf").read_text()
    text = text.replace("meshes/box.stl", mesh).replace("meshes/tetra.obj", mesh)
    text = text.replace("<robot name", f"<!-- {comment} --><robot name") if comment else text
    path.write_text(text)
    return path


def _spy(monkeypatch):
    """Record every URDF text / path Pinocchio's geometry builders receive."""
    seen: list[str] = []
    for name in ("buildGeomFromUrdfString", "buildGeomFromUrdf", "buildModelsFromUrdf"):
        real = getattr(pin, name)

        def spy(*args, _real=real, **kwargs):
            seen.append(" ".join(str(a) for a in args))
            return _real(*args, **kwargs)

        monkeypatch.setattr(pin, name, spy)
    return seen


def test_a_package_mesh_inside_its_package_draws_and_pinocchio_sees_only_checked_paths(tmp_path, monkeypatch):
    urdf = _urdf(_layout(tmp_path), "package://pkg/meshes/box.stl")
    seen = _spy(monkeypatch)
    drawn = drawn_geometry(fi.load_robot(urdf))
    assert len(drawn.names) == 6
    assert seen and all("package://" not in s for s in seen)
    for g in drawn.geom_model.geometryObjects:
        if g.meshPath.endswith(".stl"):  # primitives carry a name ('SPHERE') instead
            assert Path(g.meshPath).is_relative_to(tmp_path / "ws" / "pkg"), g.meshPath


@pytest.mark.parametrize(
    "mesh",
    [
        "../../../outside/secret.stl",  # relative, escaping
        "package://pkg/../../../outside/secret.stl",  # package, escaping
        "package://pkg/meshes/link_out/secret.stl",  # a symlink out of the root
        "meshes/../../../../outside/secret.stl",
        "model://pkg/../../outside/secret.stl",  # model:// refused outright
        "model://outside/secret.stl",
        "http://example.com/secret.stl",
        "PLACEHOLDER_ABS",  # absolute, outside
        "file://PLACEHOLDER_ABS",
        "package://outside/secret.stl",  # 'outside' is beside ws, not an ancestor: not admitted
    ],
)
def test_a_mesh_outside_the_roots_is_refused_before_pinocchio_opens_anything(tmp_path, monkeypatch, mesh):
    secret = str(tmp_path / "outside" / "secret.stl")
    urdf = _urdf(_layout(tmp_path), mesh.replace("PLACEHOLDER_ABS", secret), comment="package://outside/x")
    robot = fi.load_robot(urdf)  # the kinematics need no mesh
    seen = _spy(monkeypatch)
    with pytest.raises(UnsafeMeshPathError, match="refusing to embed"):
        drawn_geometry(robot)
    assert seen == []  # the geometry builders (and assimp) never ran


def test_a_package_named_like_a_top_level_folder_is_not_admitted(tmp_path, monkeypatch):
    """The old guessed package folders reached '/', so package://tmp/... read any file in /tmp."""
    secret_dir = Path(tempfile.mkdtemp(dir="/tmp"))
    try:
        (secret_dir / "secret.stl").write_bytes(BOX)
        deep = tmp_path / "a" / "b" / "c" / "d"
        deep.mkdir(parents=True)
        mesh = f"package://tmp/{secret_dir.name}/secret.stl"
        urdf = _urdf(deep / "arm.urdf", mesh)
        with pytest.raises(UnsafeMeshPathError):
            drawn_geometry(fi.load_robot(urdf))
        # also from a URDF that itself lives under /tmp: /tmp is top level, never a root
        inside = _urdf(secret_dir / "arm.urdf", f"package://tmp/{secret_dir.name}/secret.stl")
        with pytest.raises(UnsafeMeshPathError):
            drawn_geometry(fi.load_robot(inside))
    finally:
        shutil.rmtree(secret_dir)


def test_a_sibling_ros_package_is_a_root_only_with_its_package_xml(tmp_path):
    urdf = _urdf(_layout(tmp_path), "package://meshes_pkg/box.stl")
    sibling = tmp_path / "ws" / "meshes_pkg"
    sibling.mkdir()
    (sibling / "box.stl").write_bytes(BOX)
    with pytest.raises(UnsafeMeshPathError):
        confined_urdf(urdf)
    (sibling / "package.xml").write_text("<package/>")
    text, roots, meshes = confined_urdf(urdf)
    assert (
        meshes == [(sibling / "box.stl").resolve()]
        and sibling.resolve() in roots
        and str((sibling / "box.stl").resolve()) in text
    )


def test_comments_and_text_admit_nothing(tmp_path):
    urdf = _layout(tmp_path)
    text = (DATA / "meshed_arm.urdf").read_text().replace("meshes/box.stl", "package://outside/secret.stl")
    text = text.replace("<robot name", "<!-- package://outside/secret.stl --><robot name")
    text = text.replace("</robot>", "<extra>package://outside/secret.stl</extra></robot>")
    urdf.write_text(text.replace("meshes/tetra.obj", "package://pkg/meshes/box.stl"))
    with pytest.raises(UnsafeMeshPathError):
        confined_urdf(urdf)


def test_the_explicit_package_dirs_are_roots_and_bound_the_walk(tmp_path):
    urdf = _urdf(_layout(tmp_path), "package://pkg/meshes/box.stl")
    text, roots, _ = confined_urdf(urdf, [str(tmp_path / "ws")])
    assert (tmp_path / "ws").resolve() in roots and str((tmp_path / "ws/pkg/meshes/box.stl").resolve()) in text
    # a walk never climbs above a package_dirs folder the user gave
    r = MeshResolver(urdf, [str(tmp_path / "ws" / "pkg")])
    assert (tmp_path / "ws").resolve() not in r.roots(["ws"])  # 'ws' lies above the user's root
    with pytest.raises(RobotModelError, match="not found"):
        r.resolve("package://ws/pkg/meshes/box.stl")


_FIFO_CHILD = textwrap.dedent(
    """
    import sys, filtered_ik as fi
    from filtered_ik.viz.geometry import drawn_geometry
    try:
        drawn_geometry(fi.load_robot(sys.argv[1]))
    except fi.FilteredIKError as exc:
        print(type(exc).__name__)
    """
)


@pytest.mark.slow
@pytest.mark.parametrize("mesh", ["../../../outside/fifo.stl", "model://pkg/../../../outside/fifo.stl"])
def test_assimp_never_opens_a_refused_path(tmp_path, mesh):
    """A FIFO at the refused path: opening it would block forever (no reader/writer)."""
    urdf = _urdf(_layout(tmp_path), mesh)
    os.mkfifo(tmp_path / "outside" / "fifo.stl")
    child = subprocess.run(
        [sys.executable, "-c", _FIFO_CHILD, str(urdf)], capture_output=True, text=True, timeout=180
    )
    assert child.stdout.strip() == "UnsafeMeshPathError", child.stderr[-2000:]


def test_view_html_of_a_shared_log_pointing_at_a_hostile_urdf_exits_2(tmp_path, capsys):
    urdf = _urdf(_layout(tmp_path), "package://pkg/meshes/link_out/secret.stl")
    robot = fi.load_robot(urdf)
    log = fi.simulate(robot, fi.DLSController(robot), fi.Harmonic(robot.fk(robot.default_q0)), None, 0.05)
    path = fi.save_npz(log, tmp_path / "run.npz")
    assert main(["view", str(path), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "refusing to embed" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.html").exists()


_SEGMENTS = st.sampled_from(
    ["..", ".", "", "meshes", "box.stl", "outside", "secret.stl", "link_out", "pkg", "ws", "urdf",
     "ü", "\u202e", "%2e%2e", "..\\..", "~", "tmp", "etc", "passwd", "\x00", " "]
)  # fmt: skip
_PREFIXES = st.sampled_from(
    ["", "/", "./", "package://", "package://pkg/", "package://ws/", "package://tmp/", "package://../",
     "package://outside/", "package:///", "PACKAGE://pkg/", "model://pkg/", "file://", "file:///", "file:",
     "http://x/", "C:/", "\\\\host/", "~/", "//"]
)  # fmt: skip


@pytest.mark.slow
@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(prefix=_PREFIXES, parts=st.lists(_SEGMENTS, max_size=7), absolute_to=st.booleans())
def test_generated_mesh_paths_resolve_inside_a_root_or_are_refused(tmp_path, prefix, parts, absolute_to):
    urdf = _layout(tmp_path)
    name = prefix + "/".join(parts)
    if absolute_to and not prefix:
        name = str(tmp_path) + "/" + name
    resolver = MeshResolver(urdf, [])
    roots = resolver.roots(["pkg", "ws", "tmp", "outside", "urdf", ".."])
    try:
        real = resolver.resolve(name)
    except UnsafeMeshPathError as exc:
        assert "refusing to embed" in str(exc) and "\n" not in str(exc)
        return
    except RobotModelError as exc:
        assert "not found" in str(exc) or "no filename" in str(exc)
        return
    assert real.is_file() and any(real == r or r in real.parents for r in roots), (name, real)
    assert not real.is_relative_to((tmp_path / "outside").resolve()), (name, real)
    assert not real.is_relative_to(Path("/etc")), (name, real)
    assert np.isfinite(len(str(real)))
