"""End to end: ``filtered-ik teleop`` in a subprocess, driven from a real headless Chromium.

Through the page only (its target inputs and buttons, its readouts): the arm follows a
reachable target to within 1 mm; a target 0.3 m beyond reach keeps every joint speed within
its URDF limit and the arm comes straight back when the target returns. The session's log
(``--npz``, written at Ctrl-C) is the independent record: every tick's joint speed is checked
against the URDF limits there, not only the page's 10 Hz readout.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import pinocchio as pin
import pytest

from filtered_ik import load_robot
from filtered_ik.sim.io import load_npz
from tests.browser import Browser, browser
from tests.teleop_driver import TeleopPageDriver, TeleopProcess, vec

pytestmark = pytest.mark.slow

REACHABLE = np.array([0.45, 0.12, 0.40])  # [m], Panda: in front of the base, well-conditioned
BEYOND = 0.3  # [m] past full stretch


def _beyond_reach(robot, reachable: np.ndarray, margin: float) -> tuple[np.ndarray, float]:
    """A point at least ``margin`` [m] beyond anything the tip can reach, on the ray from the
    shoulder (joint 2's origin) through ``reachable``; and the reach bound [m]: the sum of the
    (rigid) distances between consecutive joint origins from the shoulder on, plus the tip's
    offset from the last joint — by the triangle inequality no configuration reaches further."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(robot.default_q0))
    origins = [data.oMi[j].translation.copy() for j in range(2, robot.model.njoints)]
    tip = data.oMf[robot.tip_frame_id].translation.copy()
    points = [*origins, tip]
    reach = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))
    shoulder = origins[0]
    u = (reachable - shoulder) / np.linalg.norm(reachable - shoulder)
    return shoulder + u * (reach + margin), reach


@browser
def test_arm_follows_the_page_target_and_comes_straight_back_from_beyond_reach(tmp_path):
    robot = load_robot("panda")
    far, reach = _beyond_reach(robot, REACHABLE, BEYOND)
    npz = tmp_path / "session.npz"
    proc = TeleopProcess("--robot", "panda", "--npz", str(npz), "--duration", "900")
    try:
        with Browser(900, 600) as b:
            page = TeleopPageDriver(b, proc.url)
            tip0 = page.tip()
            # the readout is where the model puts the tip (readout resolution 1e-5 m on a ~1 m arm)
            np.testing.assert_allclose(tip0, robot.fk(robot.default_q0), rtol=0, atol=1e-5 * reach)

            # 1. a reachable target: the tip settles within 1 mm
            t_click = page.go(REACHABLE)
            received, applied = page.wait(
                lambda: page.last_command() if page.read("last command [unix s]") else None
            )
            latency = applied - t_click
            print(f"browser→servo latency: {1e3 * latency:.1f} ms (page event → first servo tick using it)")
            assert 0.0 <= received - t_click < 5.0 and applied >= received  # sanity only, not a timing test
            tip = page.settle(REACHABLE, tol=1e-3, timeout=60)
            assert np.linalg.norm(tip - REACHABLE) < 1e-3

            # 2. 0.3 m beyond reach: the arm stretches toward it, the target is held near the tip
            page.go(far)
            page.wait(lambda: "TARGET_CLAMPED" in (page.read("status") or "") or None, timeout=60)
            # ... until it is stretched out: the tip stops moving
            last = [page.tip()]

            def stretched() -> bool:
                time.sleep(1.0)
                tip, last[0] = page.tip(), last[0]
                still = float(np.linalg.norm(tip - last[0])) < 1e-3
                last[0] = tip
                return still

            page.wait(stretched, timeout=120, poll=0.0)
            peak = float(page.read("peak |q̇|/limit") or "nan")
            assert peak <= 1.0 + 1e-9, f"the page saw a joint speed over its limit: {peak}"

            # 3. the target returns: the arm comes straight back and settles within 1 mm
            page.go(REACHABLE)
            tip = page.settle(REACHABLE, tol=1e-3, timeout=90)
            assert np.linalg.norm(tip - REACHABLE) < 1e-3
    finally:
        code, out, err = proc.stop()
    assert code == 130, f"teleop ended with {code}: {err[-2000:]}"
    assert "wrote" in out

    log = load_npz(npz)
    vlim = np.array(log.meta["velocity_limit"])
    ratio = np.abs(log.dq) / vlim
    assert ratio.max() <= 1.0 + 1e-9, f"joint speed over its URDF limit: max |q̇|/limit = {ratio.max():.6f}"
    assert np.isfinite(log.q).all() and len(log) > 100

    # the push really stretched the arm out toward the far target
    dist_far = np.linalg.norm(log.p - far, axis=1)
    assert dist_far.min() < np.linalg.norm(REACHABLE - far) - 0.1
    # "straight back": after the return command the tip's distance to the reachable target never
    # grows by more than 2 mm over its running minimum (no dead travel, no swing away)
    d = np.linalg.norm(log.p - REACHABLE, axis=1)
    k_far = int(np.argmin(dist_far))
    # the return command: the first tick after the push whose (clamped) target lies nearer the
    # reachable point than the tip does
    nearer = np.linalg.norm(log.p_des - REACHABLE, axis=1) < d - 1e-3
    k_cmd = k_far + int(np.argmax(nearer[k_far:]))
    assert nearer[k_cmd], "the log has no return command"
    moved = d[k_cmd:] < d[k_cmd] - 1e-3  # the tip has come 1 mm back
    k_move = k_cmd + int(np.argmax(moved))
    assert moved.any() and log.t[k_move] - log.t[k_cmd] < 0.25, (
        f"the arm took {log.t[k_move] - log.t[k_cmd]:.3f} s (servo time) to start back: dead travel"
    )
    after = d[k_move:]
    assert (after - np.minimum.accumulate(after)).max() < 2e-3  # never swings away on the way back
    assert after[-1] < 1e-3


@browser
def test_page_switches_controller_saves_a_log_and_refuses_unchecked_connections(tmp_path):
    saves = tmp_path / "saves"
    saves.mkdir()
    proc = TeleopProcess("--robot", "panda", "--save-dir", str(saves), "--duration", "900")
    try:
        with Browser(900, 600) as b:
            page = TeleopPageDriver(b, proc.url)
            target = np.array([0.40, -0.10, 0.45])
            page.go(target)
            page.settle(target, tol=1e-3, timeout=60)

            # controller dropdown → the servo runs DLS; the arm still tracks
            page.choose("controller", "dls")
            page.wait(lambda: "dls" in (page.read("status") or "") or None, timeout=30)
            target2 = np.array([0.42, 0.05, 0.42])
            page.go(target2)
            page.settle(target2, tol=1e-3, timeout=60)

            # a held "+x" twist button: the browser streams a twist, the tip moves along +x,
            # release → it holds where it got to
            before = page.tip()
            page.hold("+x", 1.5)
            page.wait(lambda: "TRACKING" in (page.read("status") or "") or None, timeout=30)
            moved = np.array(page.wait(lambda: (d := page.tip() - before)[0] > 0.01 and tuple(d), timeout=30))
            assert np.abs(moved[1:]).max() < 0.2 * moved[0]

            # keyboard jog: "u" moves the target up by one jog step (5 mm); the first key press
            # of a page may only focus it, so press until the target moves
            def steady_target() -> tuple | None:  # the twist's end point, once the page shows it
                a = page.read("target [m]")
                time.sleep(1.0)
                return tuple(vec(a)) if a == page.read("target [m]") else None

            z0 = np.array(page.wait(steady_target, timeout=30, poll=0.0))

            def jogged() -> bool:
                page.key("u")
                time.sleep(0.3)
                return bool(vec(page.read("target [m]"))[2] > z0[2] + 1e-4)

            page.wait(jogged, timeout=30, poll=0.0)
            delta = page.wait(lambda: tuple(vec(page.read("target [m]")) - z0))
            steps = delta[2] / 0.005
            assert abs(delta[0]) < 1e-5 and abs(delta[1]) < 1e-5 and abs(steps - round(steps)) < 1e-3

            # save into the folder given on the command line (the page never names a path)
            page.click("save log")
            saved = page.wait(
                lambda: (page.read("saved") or "").endswith(".npz") and page.read("saved"), timeout=60
            )
            assert saved.startswith(str(saves))
            log = load_npz(saved)
            assert log.meta["controller"] == "dls" and len(log) > 10

            # a page without the token in its websocket URL gets nothing: no GUI ever arrives
            port = proc.url.split(":")[2].split("/")[0]
            b.driver.get(f"http://127.0.0.1:{port}/")
            with pytest.raises(AssertionError):
                page.wait(lambda: page.read("tip [m]"), timeout=8)
    finally:
        proc.stop()
    assert [p.suffix for p in saves.iterdir()] == [".npz"]
