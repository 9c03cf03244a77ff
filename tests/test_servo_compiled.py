"""The servo's compiled per-tick path (filtered_ik.servo.compiled_box) against its numpy path:
the same commands, statuses, targets and logs tick by tick, on streams that exercise every
branch (base and tool twists with rotation, far pose targets clamped in position and angle,
a jog in between, a timeout stop), and the tip-pose bound that lets a tick skip its own
forward pass."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from numeric import assert_close
from servo_helpers import drive, make_servo

from filtered_ik.servo import JointJog, PoseTarget, ServoStatus, Twist
from filtered_ik.servo.compiled_box import joint_reach, kernels

pytestmark = pytest.mark.skipif(kernels(7) is None, reason="numba unavailable: no compiled path to compare")


def _stream(robot):
    """A command per tick covering every branch of the cartesian tick."""
    start = robot.pose(robot.default_q0)
    far = start.homogeneous.copy()
    far[:3, 3] += np.array([0.4, -0.3, 0.2])  # beyond the lead: position clamp
    turned = far.copy()
    turned[:3, :3] = pin.exp3(np.array([0.0, 1.2, 0.4])) @ start.rotation  # and the angle clamp

    def command(k, t):
        if k < 120:
            return Twist([0.05, -0.02, 0.03, 0.2, -0.1, 0.3], stamp=t, seq=k)
        if k < 220:
            return Twist([0.0, 0.0, 0.08, 0.0, 0.4, 0.0], "tool", stamp=t, seq=k)
        if k < 320:
            return PoseTarget(far, stamp=t, seq=k)
        if k < 420:
            return PoseTarget(turned, stamp=t, seq=k)
        if k < 460:
            return JointJog(np.full(robot.dof, 0.3), stamp=t, seq=k)
        if k < 600:
            return Twist([0.6, 0.0, 0.0, 0.0, 0.0, 0.0], stamp=t, seq=k)  # outrun the arm: clamped
        return None  # the watchdog stops the arm

    return command


@pytest.mark.slow
@pytest.mark.parametrize(("controller", "task"), [("filtered", "pose"), ("filtered", "position"), ("dls", "pose")])
def test_compiled_and_numpy_paths_send_the_same_commands(panda, controller, task):
    runs, logs, counts = [], [], []
    for compiled in (True, False):
        servo, clock, _ = make_servo(panda, controller=controller, task=task, compiled=compiled)
        assert servo.backend == ("compiled" if compiled else "numpy")
        runs.append(drive(servo, clock, 700, _stream(panda)))
        logs.append(servo.log())
        counts.append(servo.status_counts)
    fast, slow = runs
    assert fast.status == slow.status
    assert counts[0] == counts[1] and sum(counts[0].values()) == 700
    assert ServoStatus.TARGET_CLAMPED in fast.status and ServoStatus.STOPPED in fast.status
    assert_close(fast.U, slow.U, rtol=1e-9, scale=float(np.abs(slow.U).max()))
    assert_close(fast.Q, slow.Q, rtol=1e-9, scale=float(np.abs(slow.Q).max()))
    assert_close(fast.P, slow.P, rtol=1e-9, scale=1.0)
    for a, b in zip(fast.target, slow.target, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert_close(a, b, rtol=1e-9, scale=1.0)
    for name in ("q", "dq", "p", "p_des", "error", "rot_error", "manipulability"):
        a, b = getattr(logs[0], name), getattr(logs[1], name)
        assert_close(a, b, rtol=1e-9, scale=max(1.0, float(np.abs(b).max())))
    np.testing.assert_array_equal(logs[0].position_limited, logs[1].position_limited)
    assert logs[0].meta["servo"]["status_changes"] == logs[1].meta["servo"]["status_changes"]


def test_snapshot_reports_the_applied_seq_and_the_tick_counter(panda):
    servo, clock, _ = make_servo(panda)
    drive(servo, clock, 5, lambda k, t: Twist([0.01, 0, 0, 0, 0, 0], stamp=t, seq=100 + k))
    snap = servo.snapshot()
    assert snap.applied_seq == 104 and snap.ticks == 5
    clock.t = 1.0  # no fresh command: nothing applied
    servo.step_once(clock.t)
    assert servo.snapshot().applied_seq is None and servo.snapshot().ticks == 6


def test_joint_reach_bounds_how_far_the_tip_moves(panda, ur5, kinova):
    """|p(q') − p(q)| ≤ Σ rᵢ|Δqᵢ| and the turn ≤ Σ|Δqᵢ| (random pairs of configurations): the
    bound that lets a tick take its tip pose from the controller."""
    rng = np.random.default_rng(3)
    for robot in (panda, ur5, kinova):
        r = joint_reach(robot)
        assert r is not None and r.shape == (robot.dof,) and (r >= 0).all()
        lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
        for _ in range(200):
            q = rng.uniform(lo, hi)
            dq = rng.normal(size=robot.dof) * rng.choice([1e-3, 1e-1, 1.0])
            a, b = robot.pose(q), robot.pose(q + dq)
            moved = np.linalg.norm(b.translation - a.translation)
            turned = np.linalg.norm(pin.log3(b.rotation @ a.rotation.T))
            assert moved <= r @ np.abs(dq) * (1 + 1e-12) + 1e-15
            assert turned <= np.abs(dq).sum() * (1 + 1e-12) + 1e-15


@pytest.fixture
def kinova():
    import filtered_ik as fi

    return fi.load_robot("kinova")


def test_a_failed_write_is_one_fault_tick_on_both_paths(panda):
    """The interface raising inside write_command ends the tick in FAULT, logged once, on the
    compiled path as on the numpy path."""
    import filtered_ik as fi
    from filtered_ik.errors import RobotInterfaceError
    from filtered_ik.servo import KinematicRobot, Servo, servo_limits

    class DropsOut(KinematicRobot):
        writes = 0

        def write_command(self, t, u):
            self.writes += 1
            if self.writes == 30:
                raise RobotInterfaceError("link lost")
            super().write_command(t, u)

    results = []
    for compiled in (True, False):
        dt = 4e-3
        ctrl = fi.FilteredInverseController(panda, dt, task="pose", limits=servo_limits(panda))
        servo = Servo(ctrl, DropsOut(panda, dt), clock=lambda: 0.0, compiled=compiled)
        statuses = []
        for k in range(40):
            servo.submit(Twist([0.02, 0, 0, 0, 0, 0], stamp=0.0, seq=k))
            statuses.append(servo.step_once(0.0))
        log = servo.log()
        results.append((statuses, servo.status_counts, len(log.t), log.meta["servo"]["status_changes"]))
    assert results[0] == results[1]
    statuses, counts, rows, _ = results[0]
    assert statuses[29] is ServoStatus.FAULT and rows == 40 and sum(counts.values()) == 40


@pytest.mark.slow
def test_compiled_servo_path_around_the_numpy_controller_path(panda):
    """The controller on its numpy path (its report's arrays are copies, not views): the same
    commands and statuses on both servo paths."""
    from servo_helpers import FakeClock

    import filtered_ik as fi
    from filtered_ik.servo import KinematicRobot, Servo, servo_limits

    dt = 4e-3
    runs = []
    for compiled in (True, False):
        ctrl = fi.FilteredInverseController(panda, dt, task="pose", limits=servo_limits(panda), jit=False)
        assert ctrl.backend == "numpy"
        clock = FakeClock()
        servo = Servo(ctrl, KinematicRobot(panda, dt), clock=clock, compiled=compiled)
        runs.append(drive(servo, clock, 500, _stream(panda)))
    fast, slow = runs
    assert fast.status == slow.status
    assert_close(fast.U, slow.U, rtol=1e-9, scale=float(np.abs(slow.U).max()))
    assert_close(fast.P, slow.P, rtol=1e-9, scale=1.0)


def _short_stream(robot):
    """Twists with rotation, a tool twist, a far turned pose (position and angle clamps, the
    controller's acceleration limit met), then a twist that outruns the arm."""
    start = robot.pose(robot.default_q0)
    far = start.homogeneous.copy()
    far[:3, 3] += np.array([0.3, -0.2, 0.1])
    far[:3, :3] = pin.exp3(np.array([0.0, 1.0, 0.3])) @ start.rotation

    def command(k, t):
        if k < 40:
            return Twist([0.05, -0.02, 0.03, 0.2, -0.1, 0.3], stamp=t, seq=k)
        if k < 70:
            return Twist([0.0, 0.0, 0.08, 0.0, 0.4, 0.0], "tool", stamp=t, seq=k)
        if k < 130:
            return PoseTarget(far, stamp=t, seq=k)
        return Twist([0.6, 0.0, 0.0, 0.0, 0.0, 0.0], stamp=t, seq=k)

    return command


@pytest.mark.parametrize("task", ["pose", "position"])
def test_the_fused_tick_sends_what_the_numpy_path_sends_and_keeps_the_controller_report(panda, task):
    """One compiled call per tick (Servo.fused) against the numpy path, tick by tick: commands,
    statuses, and the controller's own report and limit status (which the fused tick records
    without a Python call)."""
    runs = []
    for compiled in (True, False):
        servo, clock, _ = make_servo(panda, task=task, compiled=compiled)
        assert servo.fused is compiled
        command = _short_stream(panda)
        U, status, report_u, report_err, limited = [], [], [], [], []
        for k in range(170):
            clock.t = k * servo.dt
            servo.submit(command(k, clock.t))
            status.append(servo.step_once(clock.t))
            U.append(servo.snapshot().u)
            rep = servo.controller.report
            report_u.append(rep.u)
            report_err.append((rep.position_error, rep.rotation_error, rep.manipulability))
            limited.append(servo.controller.limited_by)
        runs.append((np.array(U), status, np.array(report_u), np.array(report_err), limited))
    (U1, s1, r1, e1, l1), (U0, s0, r0, e0, l0) = runs
    assert s1 == s0 and ServoStatus.TARGET_CLAMPED in s1
    assert l1 == l0 and any(l1) and not all(l1)  # the controller's limits were met, then left
    assert_close(U1, U0, rtol=1e-9, scale=float(np.abs(U0).max()))
    assert_close(r1, r0, rtol=1e-9, scale=float(np.abs(r0).max()))
    assert_close(e1, e0, rtol=1e-9, scale=float(np.abs(e0).max()))


def test_a_dls_servo_is_not_fused_and_still_compiled(panda):
    servo, _, _ = make_servo(panda, controller="dls")
    assert servo.backend == "compiled" and not servo.fused


@pytest.mark.slow
def test_no_kernel_compiles_inside_the_loop_on_a_cold_cache(tmp_path):
    """On a fresh install (nothing cached) the real-time loop thread compiles nothing: the
    limits' QP, the fused tick and the pre-tick kernel (for the read-only arrays commands carry)
    are compiled before the loop starts. They compiled inside it, and the docs' servo quick
    start ran 1 tick in 3 s on a clean CI machine."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import threading, time\n"
        "from numba.core import event\n"
        "import filtered_ik as fi\n"
        "from filtered_ik.servo import KinematicRobot, Servo, ServoStatus, Twist, servo_limits\n"
        "in_loop = []\n"
        "class Spy(event.Listener):\n"
        "    def on_start(self, e):\n"
        "        if threading.current_thread() is not threading.main_thread():\n"
        "            in_loop.append(e.data['dispatcher'].py_func.__name__)\n"
        "    def on_end(self, e): pass\n"
        "event.register('numba:compile', Spy())\n"
        "robot = fi.load_robot('panda')\n"
        "ctrl = fi.FilteredInverseController(robot, 0.01, task='pose', limits=servo_limits(robot))\n"
        "servo = Servo(ctrl, KinematicRobot(robot, 0.01, clock=time.monotonic))\n"
        "with servo:\n"
        "    for k in range(40):\n"
        "        servo.submit(Twist([0.3, 0.0, 0.0, 0.0, 0.0, 0.5], frame='tool' if k > 20 else 'base'))\n"
        "        time.sleep(0.01)\n"
        "    deadline = time.monotonic() + 30.0\n"
        "    while servo.status is not ServoStatus.STOPPED and time.monotonic() < deadline:\n"
        "        time.sleep(0.05)\n"
        "print('compiled in the loop:', in_loop, servo.status.name)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "cache"), PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1200)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "compiled in the loop: [] STOPPED" in r.stdout, r.stdout


class _StridedQ:
    """The ideal arm, but its q handed out as a non-contiguous view (an adapter may do that):
    the fused tick's resolved entry point takes contiguous vectors only."""

    def __init__(self, arm):
        self.arm, self.robot, self.dt = arm, arm.robot, arm.dt
        self.big = np.zeros(2 * arm.robot.dof)

    def read_state(self):
        s = self.arm.read_state()
        self.big[::2] = s.q
        return s._replace(q=self.big[::2])

    def write_command(self, t, u):
        self.arm.write_command(t, u)

    def close(self):
        self.arm.close()


def test_a_strided_q_gives_the_commands_a_contiguous_one_gives(panda):
    runs = []
    for strided in (False, True):
        servo, clock, arm = make_servo(panda)
        if strided:
            servo = type(servo)(servo.controller, _StridedQ(arm), clock=clock)
        run = drive(servo, clock, 150, _stream(panda))
        assert servo.fused
        runs.append(np.array(run.u))
    assert_close(runs[1], runs[0], rtol=1e-12)
