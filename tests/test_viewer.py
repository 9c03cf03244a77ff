"""The meshcat viewer: scene building, HTML export (self-contained, escaped), mesh-path safety,
frame and log-size bounds, the loopback-only live server tied to its parent, host checks."""

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time
import urllib.request
import zipfile
from pathlib import Path

import msgpack
import numpy as np
import pytest
from browser import Browser, assert_rendered, browser, diff_pixels
from numeric import assert_close, close

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.errors import FilteredIKError, InvalidParameterError, LogSizeError
from filtered_ik.robot.model import build_robot
from filtered_ik.sim.io import check_npz, save_npz
from filtered_ik.viz.export import export_html
from filtered_ik.viz.geometry import UnsafeMeshPathError, drawn_geometry
from filtered_ik.viz.overlay import script_json
from filtered_ik.viz.scene import MAX_FRAMES, build_scene, frame_indices
from filtered_ik.viz.server import MeshcatServer, check_host, host_scope

DATA = Path(__file__).parent / "data" / "meshed_arm"
XSS = "<img src=x onerror=alert(1)>"


@pytest.fixture(scope="module")
def paper2_logs():
    robot = fi.load_robot("zebra_zero")
    q0 = [0.0, math.pi / 2, -math.pi]
    return [
        fi.simulate(robot, c, fi.paper_trajectory(2), q0, 10.0)
        for c in (fi.FilteredInverseController(robot), fi.DLSController(robot))
    ]


@pytest.mark.slow
def test_frame_subsampling(paper2_logs):
    idx = frame_indices(paper2_logs[0], fps=30, speed=1.0)
    assert idx.size == 301 and idx[0] == 0 and idx[-1] == 10000
    assert np.all(np.diff(idx) == np.round(np.diff(idx)))  # whole rows
    assert frame_indices(paper2_logs[0], fps=30, speed=2.0).size == 151


def test_frame_count_is_bounded(paper2_logs):
    log = paper2_logs[0].truncated(len(paper2_logs[0]))
    log.t = log.t.copy()
    log.t[-1] = 1e5
    log.meta = dict(log.meta, dt=1.0)
    with pytest.raises(InvalidParameterError, match="frames") as exc:
        frame_indices(log, fps=30, speed=1.0)
    assert str(MAX_FRAMES) in str(exc.value) and "--speed" in str(exc.value)


def test_view_refuses_a_log_that_would_need_millions_of_frames(paper2_logs, tmp_path, capsys):
    log = paper2_logs[0].truncated(len(paper2_logs[0]))
    log.t = np.linspace(0.0, 1e5, len(log))
    log.meta = dict(log.meta, dt=float(log.t[1]))
    path = save_npz(log, tmp_path / "long.npz")
    assert main(["view", str(path), "--html", str(tmp_path / "x.html")]) == 2
    assert not (tmp_path / "x.html").exists()  # refused before a frame was drawn
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "frames" in err
    assert not (tmp_path / "x.html").exists()


def _scene_paths(scene):
    return [c["path"] for c in scene.commands]


def test_scene_sends_the_animation_after_every_static_command(paper2_logs):
    scene = build_scene(paper2_logs)
    assert all(c["type"] != "set_animation" for c in scene.commands)
    assert scene.animation["type"] == "set_animation"
    animated = {a["path"] for a in scene.animation["animations"]}
    static = {c["path"] for c in scene.commands if c["type"] == "set_transform"}
    # every animated node also gets its frame-0 pose statically (never meshcat's identity)
    assert animated - {p for p in animated if "/trace/" in p} <= static
    # one group per robot: the same URDF objects are not drawn twice (visuals + collisions)
    groups = {p.split("/robot/")[1].split("/")[0] for p in _scene_paths(scene) if "/robot/" in p}
    assert groups == {"visuals"}


def test_animation_keyframes_match_pinocchio_fk(paper2_logs):
    """The packed and decoded animation places each geometry where Pinocchio puts it."""
    import pinocchio as pin

    scene = build_scene(paper2_logs, fps=10)
    decoded = msgpack.unpackb(
        msgpack.packb(scene.animation, default=lambda o: o), strict_map_key=False
    )  # ExtType passes through
    robot = fi.load_robot("zebra_zero")
    drawn = drawn_geometry(robot)
    log = paper2_logs[1]
    idx = frame_indices(log, 10, 1.0)
    j = 55  # 5.5 s
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_pinocchio(log.q[idx[j]]))
    clips = {a["path"]: a["clip"] for a in decoded["animations"]}
    for obj, name in zip(drawn.geom_model.geometryObjects, drawn.names, strict=True):
        clip = clips[f"/meshcat/run1/robot/visuals/{name}"]
        pos = np.frombuffer(clip["tracks"][0]["values"].data, dtype="<f4").reshape(-1, 3)
        joint = robot.model.getJointId(drawn.model.names[obj.parentJoint])  # placement is joint-relative
        expected = (data.oMi[joint] * obj.placement).translation
        # stored as float32 (6e-8 relative): relative to the scene's size, the tip's distance
        assert_close(pos[j], expected, rtol=1e-6, scale=np.linalg.norm(log.p[idx[j]]))


def test_export_is_self_contained_small_and_escaped(paper2_logs, tmp_path):
    hostile = [lg.truncated(len(lg)) for lg in paper2_logs]
    for lg in hostile:
        lg.meta = dict(lg.meta, trajectory=XSS, task="</script><script>alert(2)</script>")
    hostile[0].meta["label"] = "<b>bold</b> & co"
    html = export_html(hostile, tmp_path / "replay.html").read_text()
    assert XSS not in html and "<b>bold</b>" not in html and "alert(2)</script>" not in html
    assert "\\u003cimg src=x onerror=alert(1)\\u003e" in html  # kept, as JSON-escaped text
    assert not re.search(r"(src|href)=[\"']?(https?:)?//", html)  # nothing fetched from the network
    data = json.loads(re.search(r'id="filtered-ik-data">(.*?)</script>', html, re.S).group(1))
    assert data["runs"][0]["label"] == "<b>bold</b> & co" and data["runs"][1]["label"] == "DLS"
    assert XSS in data["title"]


def test_script_json_cannot_close_its_script():
    text = script_json({"a": "</script><!--", "b": "\u2028"})
    assert "<" not in text and ">" not in text and "\u2028" not in text
    assert json.loads(text) == {"a": "</script><!--", "b": "\u2028"}


def test_labels_and_colours_come_from_the_registry_and_meta(paper2_logs):
    from filtered_ik.controllers.registry import spec

    twins = [lg.truncated(len(lg)) for lg in (paper2_logs[0], paper2_logs[0])]
    twins[1].meta = dict(twins[1].meta, label="filtered γ=2")
    scene = build_scene(twins)
    runs = scene.overlay["runs"]
    assert runs[0]["label"] == spec("filtered").label and runs[0]["colour"] == spec("filtered").colour
    assert runs[1]["label"] == "filtered γ=2" and runs[1]["colour"] != runs[0]["colour"]


def _write_urdf(folder: Path, mesh: str) -> Path:
    text = (DATA / "meshed_arm.urdf").read_text().replace("meshes/box.stl", mesh).replace("meshes/tetra.obj", mesh)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "arm.urdf"
    path.write_text(text)
    return path


def test_meshes_outside_the_urdf_packages_are_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.stl").write_bytes((DATA / "meshes" / "box.stl").read_bytes())
    (tmp_path / "robot" / "pkgs" / "arm").mkdir(parents=True)
    for mesh in (str(outside / "secret.stl"), "package://arm/../../../outside/secret.stl"):
        robot = build_robot(_write_urdf(tmp_path / "robot", mesh), package_dirs=[str(tmp_path / "robot" / "pkgs")])
        with pytest.raises(UnsafeMeshPathError, match="outside the URDF's folder"):
            drawn_geometry(robot)
    # inside the package folder is fine
    (tmp_path / "robot" / "pkgs" / "arm" / "box.stl").write_bytes((DATA / "meshes" / "box.stl").read_bytes())
    robot = build_robot(
        _write_urdf(tmp_path / "robot", "package://arm/box.stl"), package_dirs=[str(tmp_path / "robot" / "pkgs")]
    )
    assert len(drawn_geometry(robot).names) == 6


def test_view_of_a_log_whose_urdf_embeds_a_foreign_file_exits_2(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.stl").write_bytes((DATA / "meshes" / "box.stl").read_bytes())
    urdf = _write_urdf(tmp_path / "robot", str(outside / "secret.stl"))
    robot = fi.load_robot(urdf)
    log = fi.simulate(robot, fi.DLSController(robot), fi.Harmonic(robot.fk(robot.default_q0)), None, 0.05)
    path = save_npz(log, tmp_path / "run.npz")
    assert main(["view", str(path), "--html", str(tmp_path / "x.html")]) == 2
    assert "refusing to embed" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.slow
def test_check_npz_refuses_bombs_and_lying_headers(paper2_logs, tmp_path):
    good = save_npz(paper2_logs[0], tmp_path / "good.npz")
    assert 0 < check_npz(good) < 10_000_000
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf, zf.open("t.npy", "w", force_zip64=True) as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (6_250_000,)})
        fh.write(bytes(50_000_000))
    assert bomb.stat().st_size < 200_000
    with pytest.raises(LogSizeError, match="would unpack to 50 MB"):
        check_npz(bomb, max_bytes=10_000_000)
    liar = tmp_path / "liar.npz"
    with zipfile.ZipFile(liar, "w") as zf, zf.open("t.npy", "w") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 3)})
        fh.write(bytes(64))
    with pytest.raises(LogSizeError, match="claims shape"):
        check_npz(liar)
    assert main(["view", str(liar), "--html", str(tmp_path / "x.html")]) == 2


def test_view_rejects_bad_logs(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["view", str(bad), "--html", str(tmp_path / "x.html")]) == 2
    assert main(["view", str(tmp_path / "missing.npz")]) == 2
    assert not (tmp_path / "x.html").exists()


def test_view_refuses_to_overwrite_its_input(paper2_logs, tmp_path):
    path = save_npz(paper2_logs[0], tmp_path / "a.npz")
    before = path.read_bytes()
    assert main(["view", str(path), "--html", str(path)]) == 2
    assert path.read_bytes() == before


def test_viewer_rejects_mixed_robots(paper2_logs):
    panda = fi.load_robot("panda")
    other = fi.simulate(panda, fi.DLSController(panda), fi.Harmonic(panda.fk(panda.default_q0)), None, 0.1)
    with pytest.raises(InvalidParameterError, match="share one robot"):
        build_scene([paper2_logs[0], other])
    with pytest.raises(InvalidParameterError, match="at least one log"):
        build_scene([])
    assert np.isfinite(other.q).all()


# -- hosts and the server ------------------------------------------------------------------------
@pytest.mark.parametrize("host", ["999.1.1.1", "", "   ", "example.invalid", "10.255.255.254", "1.2.3"])
def test_bad_hosts_fail_fast(host, monkeypatch):
    import socket

    def no_lookup(*args, **kwargs):
        raise AssertionError("check_host looked a name up (a DNS lookup can hang)")

    for name in ("getaddrinfo", "gethostbyname", "gethostbyname_ex", "create_connection"):
        monkeypatch.setattr(socket, name, no_lookup)
    with pytest.raises(InvalidParameterError):  # refused from the text (and a local bind) alone
        check_host(host)


def test_host_scope_wording():
    assert check_host("localhost") == "127.0.0.1"
    assert "loopback" in host_scope("127.0.0.2") and "loopback" in host_scope("::1")
    assert "every network interface" in host_scope("0.0.0.0")


def test_cli_refuses_bad_host_before_running(tmp_path, capsys):
    code = main(["run", "--robot", "zebra_zero", "--trajectory", "circle", "--view", "--host", "999.1.1.1",
                 "--csv", str(tmp_path / "x.csv")])  # fmt: skip
    out = capsys.readouterr()
    assert code == 2 and "simulating" not in out.out  # refused before the run
    assert "999.1.1.1" in out.err
    assert not (tmp_path / "x.csv").exists()  # refused before the run wrote anything
    assert main(["view", "nothing.npz", "--host", ""]) == 2


def _port(url):
    return int(url.rsplit(":", 1)[1].split("/")[0])


def _listening_addresses(port):
    """Local addresses of listening TCP sockets on ``port`` (from /proc/net/tcp and tcp6)."""
    found = []
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(name):
            continue
        with open(name) as fh:
            next(fh)
            for line in fh:
                local, state = line.split()[1], line.split()[3]
                addr, p = local.split(":")
                if int(p, 16) == port and state == "0A":  # LISTEN
                    found.append(addr)
    return found


@pytest.mark.slow
def test_live_server_listens_on_loopback_only():
    server = MeshcatServer("127.0.0.1")
    server.start()
    try:
        port = _port(server.web_url)
        assert server.web_url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(server.web_url, timeout=10) as r:  # the URL carries the token
            assert r.status == 200
        # bound to 127.0.0.1 only: another loopback address of this machine is refused
        with pytest.raises(OSError), socket.create_connection(("127.0.0.2", port), timeout=3):
            pass
        assert _listening_addresses(port) == ["0100007F"]  # 127.0.0.1, nothing else
    finally:
        server.stop()
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=3):
        pass


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is dead
        return fh.read().split(")")[1].split()[0] != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGHUP])
def test_server_dies_with_its_parent(sig):
    script = textwrap.dedent(
        """
        import signal, time
        signal.signal(signal.SIGHUP, signal.SIG_DFL)  # the parent may inherit SIG_IGN (nohup)
        from filtered_ik.viz.server import MeshcatServer
        s = MeshcatServer("127.0.0.1"); s.start()
        print(s.proc.pid, s.web_url, flush=True)
        time.sleep(120)
        """
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid_text, url = parent.stdout.readline().split()
        child = int(pid_text)
        assert _alive(child)
        parent.send_signal(sig)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), "the meshcat server outlived its parent"
        assert url.startswith("http://127.0.0.1:")
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


@pytest.mark.slow
def test_live_view_stops_server_on_ctrl_c_with_exit_130(paper2_logs, tmp_path):
    log_path = save_npz(paper2_logs[0], tmp_path / "run.npz")
    proc = subprocess.Popen(
        [sys.executable, "-m", "filtered_ik.cli", "view", str(log_path), "--host", "127.0.0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    port = None
    try:
        deadline = time.monotonic() + 60
        line = ""
        while "meshcat viewer:" not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
        assert "meshcat viewer: http://127.0.0.2:" in line, proc.stderr.read()
        assert "this machine only (loopback)" in line  # 127.0.0.0/8 is loopback
        port = _port(line.split()[2])
        assert port and "?token=" in line
        with urllib.request.urlopen(line.split()[2], timeout=10) as r:
            page = r.read().decode()
        assert 'id="fik-overlay"' in page and "filtered-ik-data" in page  # legend/overlay live too
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with pytest.raises(OSError), socket.create_connection(("127.0.0.2", port), timeout=3):
        pass


# -- in the browser ------------------------------------------------------------------------------
@browser
def test_html_replay_renders_moves_and_escapes(paper2_logs, tmp_path):
    hostile = [lg.truncated(len(lg)) for lg in paper2_logs]
    for lg in hostile:
        lg.meta = dict(lg.meta, trajectory=XSS)
    html = export_html(hostile, tmp_path / "replay.html")
    assert html.stat().st_size < 5_000_000
    with Browser() as b:
        b.load(html)
        b.driver.execute_script("window.alerted = false; window.alert = function () { window.alerted = true; };")
        assert b.driver.execute_script("return document.querySelectorAll('img').length") == 0
        assert XSS in b.text("#fik-overlay .fik-title")
        shots = []
        for t in (1.5, 8.0):
            state = b.seek(t)
            assert close(state["time"], t, 1e-6) and not state["playing"]
            assert f"t = {t:.2f} s" in b.text("#fik-overlay .fik-clock")
            b.driver.execute_script("document.getElementById('fik-banner').style.visibility = 'hidden'")
            shots.append(b.screenshot(tmp_path / f"at{t}.png"))  # (banner hidden: it is red)
        assert not b.driver.execute_script("return window.alerted")
        readouts = b.text("#fik-overlay table")
        assert "‖e‖" in readouts and "w " in readouts and "peak |q̇|" in readouts
        # t = 8 s of trajectory II is the singular moment: the cue is on for both runs
        assert b.driver.execute_script("return document.querySelectorAll('.fik-sing.on').length") == 2
        assert "near singularity" in b.text("#fik-banner")
        assert (
            b.driver.execute_script("return getComputedStyle(document.getElementById('fik-banner')).display")
            == "block"
        )
        b.seek(3.0)
        assert b.driver.execute_script("return document.querySelectorAll('.fik-sing.on').length") == 0
    below = 200  # rows of the overlay, which has colour swatches too
    for png in shots:
        s = assert_rendered(png, below=below)
        assert s["blue"] > 500 and s["red"] > 500  # both robots drawn
        assert s["blue_bbox"][2] < s["red_bbox"][0]  # filtered left of DLS
    assert diff_pixels(*shots, below=below) > 300  # the robots moved (under the overlay)


def _wait_state(b, predicate, timeout=15.0):
    deadline = time.monotonic() + timeout
    while True:
        state = b.driver.execute_script("return window.filteredIK.state()")
        if predicate(state) or time.monotonic() > deadline:
            return state
        time.sleep(0.05)


@browser
def test_overlay_controls_loop_and_speed(paper2_logs, tmp_path):
    html = export_html([lg.truncated(2000) for lg in paper2_logs], tmp_path / "short.html")
    with Browser() as b:
        b.load(html)
        b.driver.execute_script("window.filteredIK.seek(1.9); window.filteredIK.play();")
        state = _wait_state(b, lambda st: st["time"] < 1.9)
        assert state["playing"] and state["loop"] and state["time"] < 1.9  # wrapped around, still playing
        b.driver.execute_script(
            "var s = document.querySelector('#fik-overlay select'); s.value = '4';"
            "s.dispatchEvent(new Event('change'));"
        )
        assert b.driver.execute_script("return window.filteredIK.state().rate") == 4
        b.driver.execute_script("document.querySelector('#fik-overlay input[type=checkbox]').click()")
        b.driver.execute_script("window.filteredIK.seek(1.5); window.filteredIK.play();")
        state = _wait_state(b, lambda st: not st["playing"])
        assert (
            not state["playing"] and not state["loop"] and close(state["time"], 59 / 30, 1e-9)
        )  # at the last frame


def test_errors_are_filtered_ik_errors():
    assert issubclass(UnsafeMeshPathError, FilteredIKError) and issubclass(LogSizeError, FilteredIKError)


def test_run_refuses_an_undrawable_replay_before_running(tmp_path, capsys):
    code = main(["run", "--robot", "zebra_zero", "--trajectory", "circle", "--duration", "1000",
                 "--html", str(tmp_path / "x.html"), "--csv", str(tmp_path / "x.csv")])  # fmt: skip
    assert code == 2 and "frames" in capsys.readouterr().err
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.stl").write_bytes((DATA / "meshes" / "box.stl").read_bytes())
    urdf = _write_urdf(tmp_path / "robot", str(outside / "secret.stl"))
    code = main(["run", "--robot", str(urdf), "--trajectory", "circle", "--duration", "0.1",
                 "--html", str(tmp_path / "x.html"), "--csv", str(tmp_path / "x.csv")])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 2 and "refusing to embed" in err and "simulating" not in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outside", "robot"]  # nothing written


@pytest.mark.slow
@pytest.mark.parametrize("geometry", ["visual", "collision"])
def test_visual_and_collision_geometry_both_drawn(geometry):
    robot = fi.load_robot("ur5")
    log = fi.simulate(robot, fi.DLSController(robot), fi.Harmonic(robot.fk(robot.default_q0)), None, 0.1)
    scene = build_scene([log], geometry=geometry)
    group = "visuals" if geometry == "visual" else "collisions"
    drawn = drawn_geometry(robot, geometry)
    objects = [c for c in scene.commands if c["type"] == "set_object" and f"/robot/{group}/" in c["path"]]
    assert len(objects) == len(drawn.names) > 0
    kinds = {c["object"]["geometries"][0]["type"] for c in objects}
    assert "BufferGeometry" in kinds and "_meshfile" not in kinds  # meshes sent as triangles, not file text
    with pytest.raises(InvalidParameterError):
        drawn_geometry(robot, "wireframe")
