"""The teleop session, its page's access check and its arm drawing, without a browser.

The session runs deterministically here (a fake clock, :meth:`Servo.step_once` on the lock-step
kinematic arm); the page's websocket gate is exercised with a plain websocket client.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from filtered_ik import load_robot
from filtered_ik.cli import main
from filtered_ik.errors import InvalidParameterError, NonFiniteError, OutputError, ShapeError
from filtered_ik.servo import ServoStatus
from filtered_ik.servo.teleop import TeleopSession, default_save_name, rotation_to_wxyz, wxyz_to_rotation
from filtered_ik.servo.teleop_access import AccessPolicy, check_bind_host, is_loopback
from filtered_ik.sim.io import load_npz
from filtered_ik.viz.geometry import UnsafeMeshPathError

ROOT = Path(__file__).resolve().parents[1]
REACHABLE = np.array([0.45, 0.12, 0.40])  # [m] Panda, in front of the base


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def run(session: TeleopSession, clock: FakeClock, seconds: float, keep_alive: bool = True):
    """Tick the servo for ``seconds`` of servo time, re-sending the target every 10 ticks (as
    the page does while connected); returns the log rows of these ticks (t, q, dq, p, p_des)."""
    ticks = round(seconds / session.dt)
    for k in range(ticks):
        clock.t += session.dt
        if keep_alive and k % 10 == 0:
            session.keep_alive()
        session.servo.step_once()
    log = session.servo.log()
    return {k: getattr(log, k)[-ticks:] for k in ("t", "q", "dq", "p", "p_des")}


def reach_bound(robot) -> tuple[np.ndarray, float]:
    """Shoulder (joint 2's origin) and an upper bound of the tip's distance from it: the sum of
    the rigid distances between consecutive joint origins, plus the tip's offset (triangle
    inequality: no configuration reaches further)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(robot.default_q0))
    points = [data.oMi[j].translation.copy() for j in range(2, robot.model.njoints)]
    points.append(data.oMf[robot.tip_frame_id].translation.copy())
    return points[0], float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))


# -- access ---------------------------------------------------------------------------------
def test_access_policy_admits_only_the_tokened_same_origin_loopback_page():
    pol = AccessPolicy(8123)
    good = {"Host": "127.0.0.1:8123", "Origin": "http://127.0.0.1:8123"}
    assert pol.refusal(f"/{pol.token}", good) is None
    assert pol.refusal(f"/{pol.token}", {"Host": "127.0.0.1:8123"}) is None  # a non-browser client
    assert pol.refusal(f"/{pol.token}", {"Host": "localhost:8123", "Origin": "http://localhost:8123"}) is None
    assert pol.refusal(f"/{pol.token}", {"Host": "[::1]:8123", "Origin": "http://[::1]:8123"}) is None
    for path in ("/", "", f"/{pol.token}x", f"/x{pol.token}", f"/{pol.token[:-1]}", "/" + "A" * len(pol.token)):
        assert "token" in pol.refusal(path, good)
    # DNS rebinding: a foreign name that resolves to 127.0.0.1
    assert "loopback" in pol.refusal(
        f"/{pol.token}", {"Host": "evil.example:8123", "Origin": "http://evil.example:8123"}
    )
    # cross-site websocket from another page
    assert "Origin" in pol.refusal(f"/{pol.token}", {**good, "Origin": "http://evil.example"})
    assert "Host" in pol.refusal(f"/{pol.token}", {"Origin": "http://127.0.0.1:8123"})
    remote = AccessPolicy(8123, loopback_only=False)
    lab = {"Host": "robot.lab:8123", "Origin": "http://robot.lab:8123"}
    assert remote.refusal(f"/{remote.token}", lab) is None
    assert remote.refusal("/", {"Host": "robot.lab:8123"}) is not None  # the token still applies


def test_tokens_are_random_and_in_the_page_url():
    a, b = AccessPolicy(1), AccessPolicy(1)
    assert a.token != b.token and len(a.token) >= 32
    assert a.page_url("127.0.0.1") == f"http://127.0.0.1:1/?websocket=ws://127.0.0.1:1/{a.token}"
    assert a.token not in repr(a)


def test_bind_host_is_loopback_unless_remote_is_allowed():
    for host in ("127.0.0.1", "::1", "localhost", "127.0.0.2"):
        assert is_loopback(host) and check_bind_host(host, False) == host
    for host in ("0.0.0.0", "192.168.1.5", "example.org"):
        with pytest.raises(InvalidParameterError, match="--allow-remote"):
            check_bind_host(host, False)
    assert check_bind_host("0.0.0.0", True) == "0.0.0.0"
    with pytest.raises(InvalidParameterError):
        check_bind_host("", False)


@pytest.mark.slow
def test_page_gate_closes_unchecked_websockets_before_any_message(panda):
    pytest.importorskip("viser")
    import viser
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    from filtered_ik.servo.teleop_page import TeleopPage

    session = TeleopSession(panda)
    page = TeleopPage(session, port=0)
    try:
        port, token = page.policy.port, page.policy.token
        proto = [f"viser-v{viser.__version__}"]
        origin = f"http://127.0.0.1:{port}"
        for path, org in (("/", origin), ("/wrong", origin), (f"/{token}", "http://evil.example")):
            with connect(f"ws://127.0.0.1:{port}{path}", subprotocols=proto, origin=org, open_timeout=20) as ws:
                with pytest.raises(ConnectionClosed) as info:
                    ws.recv(timeout=20)
                assert info.value.rcvd is not None and info.value.rcvd.code == 1008
        assert page.refused == 3 and page.controlling_clients == 0
        good = f"ws://127.0.0.1:{port}/{token}"
        with connect(good, subprotocols=proto, origin=origin, open_timeout=20, max_size=None) as ws:
            assert ws.recv(timeout=20)  # the scene arrives
            assert page.controlling_clients == 1
        assert not page.authorised(None)  # the server's own assignments never count as control
    finally:
        page.close()
        session.close()


# -- the arm drawing ---------------------------------------------------------------------------
@pytest.mark.slow
def test_drawn_links_are_where_pinocchio_puts_them(panda):
    pytest.importorskip("viser")
    import viser

    from filtered_ik.servo.teleop_arm import ArmDrawing

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        arm = ArmDrawing(server, panda)
        assert (arm.source >= 0).sum() == panda.dof  # the fingers are locked (drawn at 0)
        rng = np.random.default_rng(3)
        data = panda.model.createData()
        for _ in range(3):
            q = rng.uniform(panda.lower, panda.upper)
            arm.update(q)
            pin.framesForwardKinematics(panda.model, data, panda.to_pinocchio(q))
            for link in ("panda_link4", "panda_link7", "panda_hand"):
                T = arm.urdf.get_transform(link)  # world ← link, as drawn
                expect = data.oMf[panda.model.getFrameId(link)].homogeneous
                np.testing.assert_allclose(T, expect, rtol=0, atol=1e-9)  # scale ~1 m
    finally:
        server.stop()


def test_mesh_resolver_confines_meshes_to_the_package_roots(panda, tmp_path):
    from filtered_ik.servo.teleop_arm import mesh_resolver

    resolve = mesh_resolver(panda)
    ok = resolve("package://example-robot-data/robots/panda_description/meshes/visual/link0.dae")
    assert Path(ok).is_file()
    secret = tmp_path / "secret.stl"
    secret.write_text("solid x\nendsolid x\n")
    for bad in (
        str(secret),
        f"file://{secret}",
        "package://example-robot-data/../../../../../../../../etc/passwd",
        "../../../../../../../../etc/passwd",
    ):
        with pytest.raises(UnsafeMeshPathError):
            resolve(bad)


# -- the session ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_session_follows_goes_beyond_reach_within_limits_and_comes_straight_back(panda):
    clock = FakeClock()
    s = TeleopSession(panda, clock=clock)
    assert s.set_target(REACHABLE)
    run(s, clock, 3.0)
    assert s.readout().error < 1e-3

    shoulder, reach = reach_bound(panda)
    u = (REACHABLE - shoulder) / np.linalg.norm(REACHABLE - shoulder)
    far = shoulder + u * (reach + 0.3)
    assert s.set_target(far)
    out = run(s, clock, 4.0)
    vlim = panda.velocity_limit
    assert float(np.max(np.abs(out["dq"]) / vlim)) <= 1.0 + 1e-9
    assert s.servo.status_counts[ServoStatus.TARGET_CLAMPED] > 0
    # the servo's target never leads the tip by more than its max_lead
    lead = np.linalg.norm(out["p_des"] - out["p"], axis=1).max()
    assert lead <= s.servo.max_lead * (1 + 1e-9)
    assert np.linalg.norm(out["p"][-1] - shoulder) > 0.6 * reach  # stretched out toward it

    assert s.set_target(REACHABLE)
    back = run(s, clock, 6.0)
    d = np.linalg.norm(back["p"] - REACHABLE, axis=1)
    k_move = int(np.argmax(d < d[0] - 1e-3))
    assert k_move > 0 and k_move * s.dt < 0.25  # no dead travel
    after = d[k_move:]
    assert (after - np.minimum.accumulate(after)).max() < 2e-3
    assert d[-1] < 1e-3
    assert float(np.max(np.abs(back["dq"]) / vlim)) <= 1.0 + 1e-9
    s.close()


@pytest.mark.slow
def test_session_drives_the_mujoco_plant(panda):
    pytest.importorskip("mujoco")
    from filtered_ik.servo.mujoco_robot import MujocoRobot

    clock = FakeClock()
    s = TeleopSession(panda, plant=MujocoRobot(panda, 1 / 500, clock=None), clock=clock)  # lock-step physics
    assert s.set_target(REACHABLE)
    out = run(s, clock, 3.0)
    assert s.readout().error < 1e-3
    assert float(np.max(np.abs(out["dq"]) / panda.velocity_limit)) <= 1.0 + 1e-9
    s.close()


def test_the_arm_stops_when_the_page_stops_sending(panda):
    clock = FakeClock()
    s = TeleopSession(panda, clock=clock)
    s.set_target(REACHABLE)
    run(s, clock, 0.3)
    assert s.servo.status in (ServoStatus.TRACKING, ServoStatus.TARGET_CLAMPED)
    run(s, clock, 2.0, keep_alive=False)  # the page closed: no more keep-alives
    snap = s.servo.snapshot()
    assert snap.status is ServoStatus.STOPPED and not snap.u.any()
    s.close()


def test_readout_carries_the_applied_seq_and_the_tick_counter(panda):
    clock = FakeClock()
    s = TeleopSession(panda, clock=clock)
    assert s.readout().applied_seq is None and s.readout().ticks == 0
    s.set_target(REACHABLE)
    run(s, clock, 0.05, keep_alive=False)
    r = s.readout()
    ticks = round(0.05 / s.dt)
    assert r.ticks == ticks == s.servo.ticks
    assert r.applied_seq == s.servo.applied_seq is not None  # the set_target's command, still fresh
    s.keep_alive()
    clock.t += s.dt
    s.servo.step_once()
    assert s.readout().applied_seq == r.applied_seq + 1 and s.readout().ticks == ticks + 1
    s.close()


def test_a_held_twist_moves_the_tip_and_release_holds_it_where_it_got_to(panda):
    clock = FakeClock()
    s = TeleopSession(panda, clock=clock)
    s.set_target(REACHABLE)
    run(s, clock, 2.0)
    start = s.readout().tip.copy()
    speed, seconds = 0.05, 1.0
    period = 1 / 30  # the page's hold button
    ticks_per_msg = round(period / s.dt)
    for k in range(round(seconds / s.dt)):
        clock.t += s.dt
        if k % ticks_per_msg == 0:
            assert s.twist([speed, 0, 0, 0, 0, 0])
        s.keep_alive()  # the page keeps calling it: it must not fight the stream
        s.servo.step_once()
    assert s.twisting
    moved = s.readout().tip - start
    # ~speed·seconds along x, less the acceleration ramp; barely anything sideways
    assert 0.6 * speed * seconds < moved[0] < speed * seconds + 1e-3
    assert np.abs(moved[1:]).max() < 0.05 * moved[0]
    rest = run(s, clock, 1.5)  # released: keep-alive holds the twist's end point
    assert not s.twisting
    # the tip at rest (the 7-DoF arm's joints may still drift in the null space, toward its posture)
    assert np.linalg.norm(rest["p"][-1] - rest["p"][-50]) < 1e-5
    final = s.readout()
    assert final.error < 1e-3 and np.linalg.norm(final.target - final.tip) < 1e-3
    assert np.linalg.norm(final.tip - (start + moved)) < 0.02  # stopped near where it was released
    with pytest.raises(NonFiniteError):
        s.twist([np.nan, 0, 0, 0, 0, 0])
    s.close()


def test_bad_targets_are_refused_and_leave_the_target_alone(panda):
    s = TeleopSession(panda)
    p0, w0 = s.target
    for bad, err in (
        ([np.nan, 0.0, 0.3], NonFiniteError),
        ([0.1, 0.2], ShapeError),
        ("x", InvalidParameterError),  # not numbers: refused as such
    ):
        with pytest.raises(err):
            s.set_target(bad)
    with pytest.raises(ShapeError, match="zero length"):
        s.set_target(REACHABLE, [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(NonFiniteError):
        s.set_target(REACHABLE, [np.inf, 0.0, 0.0, 1.0])
    p, w = s.target
    assert np.array_equal(p, p0) and np.allclose(w, w0)
    s.close()


def test_quaternion_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(5):
        R = pin.exp3(rng.normal(size=3))
        np.testing.assert_allclose(wxyz_to_rotation(rotation_to_wxyz(R)), R, atol=1e-12)
    np.testing.assert_allclose(wxyz_to_rotation([2.0, 0, 0, 0]), np.eye(3), atol=1e-12)  # normalised


def test_controller_switch_is_live_and_without_a_jump(panda):
    clock = FakeClock()
    s = TeleopSession(panda, clock=clock)
    s.set_target(REACHABLE)
    before = run(s, clock, 0.5)
    s.switch_controller("dls")
    after = run(s, clock, 2.5)
    assert s.servo.controller.name == "dls" and s.readout().controller == "dls"
    us = np.concatenate([before["dq"], after["dq"]])
    step = np.abs(np.diff(us, axis=0)).max()
    assert step <= float(s.servo.acceleration.max()) * s.dt * (1 + 1e-9)
    assert s.readout().error < 1e-3
    with pytest.raises(InvalidParameterError, match="Valid"):
        s.switch_controller("nope")
    s.close()


def test_save_writes_only_into_the_save_folder_with_fresh_names(panda, tmp_path):
    clock = FakeClock()
    s = TeleopSession(panda, clock=clock)
    with pytest.raises(OutputError, match="--save-dir"):
        s.save()
    s.close()
    with pytest.raises(OutputError, match="does not exist"):
        TeleopSession(panda, save_dir=tmp_path / "missing")
    s = TeleopSession(panda, clock=clock, save_dir=tmp_path)
    s.set_target(REACHABLE)
    run(s, clock, 0.2)
    a, b = s.save(), s.save()
    assert a != b and a.parent == tmp_path and b.parent == tmp_path
    log = load_npz(a)
    assert log.meta["controller"] == "filtered" and log.meta["teleop"]["rate"] == pytest.approx(500.0)
    assert len(log) == 100
    assert default_save_name(tmp_path).name not in {a.name, b.name}
    s.close()


# -- CLI -------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "args, message",
    [
        (["--host", "0.0.0.0"], "--allow-remote"),
        (["--plant", "physics"], "--plant"),
        (["--controller", "nope"], "unknown controller"),
        (["--save-dir", "/nonexistent/folder"], "does not exist"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(capsys, args, message):
    assert main(["teleop", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err


def test_cli_rejects_a_bad_rate_when_parsing(capsys):
    assert main(["teleop", "--rate", "-5"]) == 2  # refused while parsing, before any page opens
    assert "--rate" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_session_ends_on_duration_and_writes_a_replayable_log(tmp_path):
    npz = tmp_path / "s.npz"
    cmd = [sys.executable, "-m", "filtered_ik.cli", "teleop", "--duration", "1.5", "--npz", str(npz)]
    t0 = time.monotonic()
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    url = next(line for line in out.stdout.splitlines() if line.startswith("http://127.0.0.1:"))
    assert "?websocket=ws://127.0.0.1:" in url and "servo:" in out.stdout
    log = load_npz(npz)
    assert 0 < log.t[-1] <= time.monotonic() - t0
    html = tmp_path / "s.html"
    view = subprocess.run(
        [sys.executable, "-m", "filtered_ik.cli", "view", str(npz), "--html", str(html)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert view.returncode == 0, view.stderr
    assert html.stat().st_size > 1000
