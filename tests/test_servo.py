"""The servo (filtered_ik.servo.servo) on the ideal arm, with a fake clock: each command kind,
switching without a jump, the target clamp, the watchdog stop, dropped commands, every status."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pinocchio as pin
import pytest
from servo_helpers import DT, FakeClock, Run, assert_within_limits, drive, make_servo, push_direction

import filtered_ik as fi
from filtered_ik.errors import CommandError, InvalidParameterError, RobotInterfaceError
from filtered_ik.servo import (
    DEFAULT_ACCELERATION,
    JointJog,
    KinematicRobot,
    PoseTarget,
    RobotState,
    Servo,
    ServoStatus,
    Twist,
    servo_limits,
)
from filtered_ik.sim.io import load_npz, save_npz

A = DEFAULT_ACCELERATION


def twist(v, frame="base"):
    return lambda k, t: Twist(np.asarray(v, dtype=float), frame, stamp=t, seq=k)


@pytest.mark.slow
def test_pose_target_is_reached_as_forward_kinematics_says(panda):
    servo, clock, _ = make_servo(panda)
    goal = panda.pose(panda.default_q0)
    goal.translation += np.array([0.03, -0.02, 0.02])  # reachable, within max_lead
    run = drive(servo, clock, 600, lambda k, t: PoseTarget(goal.homogeneous, stamp=t))
    q = run.q[-1]
    err = np.linalg.norm(panda.fk(q) - goal.translation)  # independent of the servo's own tip
    assert err < 1e-4 * 0.03 / 0.03 * 1.0  # 0.1 mm on a 36 mm move
    assert run.status[-1] is ServoStatus.TRACKING
    assert_within_limits(panda, run, DT, A)


@pytest.mark.slow
def test_base_twist_moves_the_tip_at_the_commanded_velocity(panda):
    servo, clock, _ = make_servo(panda)
    v = np.array([0.0, 0.05, -0.03, 0.0, 0.0, 0.0])
    run = drive(servo, clock, 300, twist(v))
    P = run.P
    measured = (P[-1] - P[-51]) / (50 * DT)
    np.testing.assert_allclose(measured, v[:3], rtol=0, atol=0.02 * np.linalg.norm(v[:3]))


@pytest.mark.slow
def test_tool_twist_moves_along_the_tool_axis(panda):
    servo, clock, _ = make_servo(panda)
    run = drive(servo, clock, 300, twist([0, 0, 0.04, 0, 0, 0], "tool"))
    z_tool = run.tip[-1][:3, 2]
    measured = (run.P[-1] - run.P[-51]) / (50 * DT)
    np.testing.assert_allclose(measured, 0.04 * z_tool, rtol=0, atol=0.02 * 0.04)


@pytest.mark.slow
def test_angular_twist_turns_the_tool(panda):
    servo, clock, _ = make_servo(panda)
    w = np.array([0.0, 0.0, 0.3])
    run = drive(servo, clock, 300, twist(np.r_[0, 0, 0, w]))
    R0, R1 = run.tip[-51][:3, :3], run.tip[-1][:3, :3]
    omega = pin.log3(R1 @ R0.T) / (50 * DT)
    np.testing.assert_allclose(omega, w, rtol=0, atol=0.03 * 0.3)
    assert np.linalg.norm(run.P[-1] - run.P[0]) < 2e-3  # the tool point stays


def test_joint_jog_is_the_command_after_the_acceleration_ramp(panda):
    servo, clock, _ = make_servo(panda)
    dq = np.array([0.2, -0.1, 0.0, 0.15, 0.0, 0.0, -0.3])
    run = drive(servo, clock, 100, lambda k, t: JointJog(dq, stamp=t))
    ramp = math.ceil(0.3 / (A * DT))  # ticks to reach the largest |dq| at a_max
    np.testing.assert_allclose(run.U[ramp + 1 :], np.broadcast_to(dq, run.U[ramp + 1 :].shape), rtol=1e-12)
    np.testing.assert_allclose(run.U[0], np.clip(dq, -A * DT, A * DT), rtol=1e-12)
    assert_within_limits(panda, run, DT, A)


@pytest.mark.slow
def test_position_task_controller_follows_a_twist(panda):
    servo, clock, _ = make_servo(panda, controller="dls", task="position")
    v = np.array([0.03, 0.0, 0.03, 0.0, 0.0, 0.0])
    run = drive(servo, clock, 300, twist(v))
    measured = (run.P[-1] - run.P[-51]) / (50 * DT)
    np.testing.assert_allclose(measured, v[:3], rtol=0, atol=0.02 * np.linalg.norm(v[:3]))


@pytest.mark.slow
def test_switching_command_kinds_never_jumps(panda):
    """twist → pose target → jog → tool twist → pose: |Δu| ≤ a_max·dt at every tick and the
    target starts where the arm is."""
    servo, clock, _ = make_servo(panda)
    goal = panda.pose(panda.default_q0)
    goal.translation += np.array([-0.05, 0.05, 0.0])
    dq = np.array([0.0, 0.3, 0.0, -0.3, 0.0, 0.2, 0.0])

    def command(k, t):
        if k < 100:
            return Twist([0.1, 0.0, 0.0, 0.0, 0.0, 0.2], stamp=t)
        if k < 200:
            return PoseTarget(goal.homogeneous, stamp=t)
        if k < 300:
            return JointJog(dq, stamp=t)
        if k < 400:
            return Twist([0.0, 0.0, -0.1, 0.0, 0.3, 0.0], "tool", stamp=t)
        return PoseTarget(goal.homogeneous, stamp=t)

    run = drive(servo, clock, 500, command)
    assert_within_limits(panda, run, DT, A)
    # jog → twist: the target restarts at the tip (no leftover lead)
    np.testing.assert_allclose(run.target[300][:3, 3], run.P[300], rtol=0, atol=0.2 * 0.1 * DT * 10)


@pytest.mark.slow
def test_target_never_leads_the_tip_by_more_than_max_lead(panda):
    servo, clock, _ = make_servo(panda, max_lead=0.03, max_lead_angle=0.2)
    run = drive(servo, clock, 400, twist([0.4, 0.3, 0.0, 1.0, 0.0, 0.0]))  # faster than the arm follows
    lead = [np.linalg.norm(T[:3, 3] - P[:3, 3]) for T, P in zip(run.target, run.tip, strict=True)]
    # the tip moves up to |v|·dt after the clamp of its tick
    assert max(lead) <= 0.03 + 0.5 * DT * 2
    assert ServoStatus.TARGET_CLAMPED in run.status
    servo, clock, _ = make_servo(panda, max_lead_angle=0.2)
    run = drive(servo, clock, 200, twist([0, 0, 0, 0, 0, 8.0]))  # 8 rad/s: faster than the wrist
    angles = [np.linalg.norm(pin.log3(T[:3, :3] @ P[:3, :3].T)) for T, P in zip(run.target, run.tip, strict=True)]
    assert 0.19 < max(angles) <= 0.2 + 2.61 * DT  # held at the lead (the tip turns after its tick's clamp)


@pytest.mark.slow
def test_push_past_reach_then_reverse_comes_back_at_once(panda):
    """The Panda tool pushed 0.3 m past full reach for 2 s, then reversed: the tip moves back
    within a few ticks (no dead travel), joint speeds stay within the URDF limits."""
    servo, clock, _ = make_servo(panda)
    d = push_direction(panda)
    speed = 0.25
    reach = 0.855 - 0.333 * d[2]  # the Panda's reach from the shoulder, roughly
    start = float(panda.fk(panda.default_q0) @ d)
    steps_out = round(((reach - start + 0.3) / speed + 2.0) / DT)  # 0.3 m past reach, then 2 s more
    run = drive(servo, clock, steps_out, twist(np.r_[speed * d, 0, 0, 0]))
    radial_out = run.P @ d
    beyond = np.flatnonzero(np.array([s is ServoStatus.NEAR_SINGULAR for s in run.status]))
    assert beyond.size and (steps_out - beyond[0]) * DT > 2.0  # pushed beyond reach for over 2 s
    assert ServoStatus.NEAR_SINGULAR in run.status or ServoStatus.TARGET_CLAMPED in run.status
    drive(servo, clock, 200, twist(np.r_[-speed * d, 0, 0, 0]), run)
    radial = run.P @ d
    k = steps_out
    back = np.flatnonzero(radial[k:] < radial[k - 1] - 1e-6)
    assert back.size and back[0] <= 5, f"the tip came back only after {back[:1]} ticks"
    assert radial[-1] < radial_out.max() - 0.05  # and keeps coming back (|v| 0.25 m/s over 0.8 s)
    assert_within_limits(panda, run, DT, A)


@pytest.mark.slow
def test_watchdog_stops_within_the_deceleration_time_and_resumes(panda):
    servo, clock, _ = make_servo(panda)
    d = push_direction(panda)
    run = drive(servo, clock, 150, twist(np.r_[-0.3 * d, 0.0, 0.0, 0.5]))  # fast, mid-workspace
    moving = np.abs(run.U[-1]).max()
    assert moving > 0.1
    t_last = run_t = (len(run.status) - 1) * DT
    limit = servo.timeout + servo.deceleration_time
    drive(servo, clock, int(limit / DT) + 10, lambda k, t: None, run)
    statuses = run.status[150:]
    first_stop = statuses.index(ServoStatus.STOPPING_TIMEOUT)
    rest = statuses.index(ServoStatus.STOPPED)
    assert first_stop < rest and all(s is ServoStatus.STOPPING_TIMEOUT for s in statuses[first_stop:rest])
    t_rest = (150 + rest) * DT
    assert t_rest - t_last <= limit + DT
    assert not run.U[150 + rest :].any()  # holds at rest
    assert_within_limits(panda, run, DT, A)
    # arm at rest: q constant while stopped
    np.testing.assert_array_equal(run.Q[-1], run.Q[150 + rest + 1])
    assert run_t >= 0
    drive(servo, clock, 20, twist([0.02, 0, 0, 0, 0, 0]), run)
    assert run.status[-1] is ServoStatus.TRACKING


def test_late_out_of_order_and_non_finite_commands_are_dropped(panda):
    servo, clock, _ = make_servo(panda)
    clock.t = 1.0
    assert servo.submit(Twist([0.01, 0, 0, 0, 0, 0], stamp=1.0, seq=5, source="pad"))
    assert not servo.submit(Twist([1, 0, 0, 0, 0, 0], stamp=0.99, seq=6, source="pad"))  # older than newest
    assert not servo.submit(Twist([1, 0, 0, 0, 0, 0], stamp=1.0, seq=5, source="pad"))  # seq repeated
    assert not servo.submit(Twist([1, 0, 0, 0, 0, 0], stamp=1.0, seq=4, source="pad"))  # seq back
    assert not servo.submit(Twist([np.nan, 0, 0, 0, 0, 0], stamp=1.0, seq=7, source="pad"))
    assert not servo.submit(PoseTarget(np.full((4, 4), np.inf), stamp=1.0))
    assert not servo.submit(JointJog(np.full(7, np.nan), stamp=1.0))
    clock.t = 1.5
    assert not servo.submit(Twist([1, 0, 0, 0, 0, 0], stamp=1.3, seq=8, source="pad"))  # older than timeout
    assert not servo.submit(Twist([1, 0, 0, 0, 0, 0], stamp=2.0, seq=9, source="pad"))  # from the future
    assert servo.submit(Twist([0.01, 0, 0, 0, 0, 0], stamp=1.45, seq=6, source="other"))  # seq is per source
    d = servo.drops
    assert (d.late, d.out_of_order, d.non_finite) == (3, 2, 3)
    assert servo.accepted == 2
    servo.step_once(1.5)
    assert np.abs(servo.snapshot().u).max() <= A * DT * (1 + 1e-9)  # the 1 m/s twists never applied


def test_nan_burst_ends_in_a_clean_stop(panda):
    servo, clock, _ = make_servo(panda)

    def command(k, t):
        if k < 100:
            return Twist([0.05, 0, 0, 0, 0, 0], stamp=t, seq=k)
        return Twist([np.nan] * 6, stamp=t, seq=k)

    run = drive(servo, clock, 100 + int((servo.timeout + servo.deceleration_time) / DT) + 5, command)
    assert run.accepted[:100] == [True] * 100 and not any(run.accepted[100:])
    assert run.status[-1] is ServoStatus.STOPPED
    assert np.isfinite(run.U).all() and np.isfinite(run.Q).all()
    assert servo.drops.non_finite == len(run.accepted) - 100


class FaultingRobot(KinematicRobot):
    """The ideal arm with a protective stop or a dead link on demand."""

    fault = ""
    dead = False

    def read_state(self) -> RobotState:
        if self.dead:
            raise RobotInterfaceError("no state for 0.1 s")
        s = super().read_state()
        return RobotState(s.t, s.q, s.dq, self.fault)


@pytest.mark.slow
def test_every_status_is_reached(panda):
    ctrl = fi.FilteredInverseController(panda, DT, task="pose", limits=servo_limits(panda))
    bot = FaultingRobot(panda, DT)
    clock = FakeClock()
    servo = Servo(ctrl, bot, clock=clock)
    seen: set[ServoStatus] = set()
    run = Run()
    seen |= set(drive(servo, clock, 3, lambda k, t: None, run).status)  # STOPPED
    seen |= set(drive(servo, clock, 20, twist([0.02, 0, 0, 0, 0, 0]), run).status)  # TRACKING
    seen |= set(drive(servo, clock, 30, twist([2.0, 0, 0, 0, 0, 0]), run).status)  # TARGET_CLAMPED
    seen |= set(drive(servo, clock, 40, lambda k, t: None, run).status)  # STOPPING_TIMEOUT
    d = push_direction(panda)
    seen |= set(drive(servo, clock, 900, twist(np.r_[0.3 * d, 0, 0, 0]), run).status)  # NEAR_SINGULAR
    drive(servo, clock, 200, lambda k, t: None, run)
    jog = np.zeros(7)
    jog[3] = 2.0  # joint 4 toward its upper limit −0.07 rad
    seen |= set(drive(servo, clock, 600, lambda k, t: JointJog(jog, stamp=t), run).status)  # JOINT_LIMITED
    bot.fault = "reflex: joint 4 velocity discontinuity"
    seen |= set(drive(servo, clock, 2, lambda k, t: None, run).status)  # FAULT
    assert seen == set(ServoStatus), f"missing {set(ServoStatus) - seen}"
    assert "reflex" in servo.fault and servo.status is ServoStatus.FAULT
    assert_within_limits(panda, run, DT, A)


def test_dead_interface_faults_and_recovers(panda):
    ctrl = fi.FilteredInverseController(panda, DT, task="pose", limits=servo_limits(panda))
    bot = FaultingRobot(panda, DT)
    clock = FakeClock()
    servo = Servo(ctrl, bot, clock=clock)
    drive(servo, clock, 20, twist([0.02, 0, 0, 0, 0, 0]))
    bot.dead = True
    run = drive(servo, clock, 3, twist([0.02, 0, 0, 0, 0, 0]))
    assert run.status == [ServoStatus.FAULT] * 3 and "no state" in servo.fault
    assert not servo.recover()
    bot.dead = False
    assert servo.recover() and servo.fault == ""
    assert drive(servo, clock, 3, lambda k, t: None).status[-1] is ServoStatus.STOPPED


class _Boom(KinematicRobot):
    def write_command(self, t, u):
        raise OSError("driver crashed")


def test_an_adapter_exception_is_a_fault_not_a_crash(panda):
    ctrl = fi.DLSController(panda, DT, task="pose")
    servo = Servo(ctrl, _Boom(panda, DT), clock=FakeClock())
    assert servo.step_once(0.0) is ServoStatus.FAULT
    assert "OSError" in servo.fault


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["panda", "ur5", "kinova"])
def test_push_out_stream_keeps_every_limit(arm):
    """The CLI's push-out stream (out past full reach, back, stop) on each arm: no limit
    violation, no fault, and at rest after the stop within the deceleration time."""
    from filtered_ik.servo.streams import push_out

    robot = fi.load_robot(arm)
    servo, clock, _ = make_servo(robot)
    stream = push_out(robot, speed=0.4, past=0.2)
    stop_tick = math.ceil(stream.duration / DT)
    rest = int((servo.timeout + servo.deceleration_time) / DT) + 3
    run = drive(servo, clock, stop_tick + rest, lambda k, t: stream.command(t, stamp=t, seq=k))
    assert_within_limits(robot, run, DT, A)
    assert ServoStatus.FAULT not in run.status
    assert ServoStatus.NEAR_SINGULAR in run.status or ServoStatus.TARGET_CLAMPED in run.status
    assert run.status[-1] is ServoStatus.STOPPED


@pytest.mark.slow
def test_switching_controllers_keeps_the_command_continuous(panda):
    servo, clock, _ = make_servo(panda)
    run = drive(servo, clock, 100, twist([0.1, 0.05, 0, 0, 0, 0]))
    servo.set_controller(fi.DLSController(panda, DT, task="pose", limits=servo_limits(panda)))
    drive(servo, clock, 100, twist([0.1, 0.05, 0, 0, 0, 0]), run)
    assert servo.controller.name == "dls"
    assert_within_limits(panda, run, DT, A)
    with pytest.raises(InvalidParameterError, match="same robot"):
        servo.set_controller(fi.DLSController(panda, 2 * DT, task="pose"))


@pytest.mark.slow
def test_log_is_a_replayable_simulation_log(panda, tmp_path):
    servo, clock, _ = make_servo(panda, log_capacity=150)
    drive(servo, clock, 200, twist([0.02, 0, 0, 0, 0, 0]))
    log = servo.log()
    assert len(log) == 150  # a ring: the oldest 50 ticks are gone
    np.testing.assert_allclose(np.diff(log.t), DT, rtol=1e-9)
    assert log.meta["servo"]["status_counts"]["TRACKING"] > 0
    back = load_npz(save_npz(log, tmp_path / "s.npz"))
    np.testing.assert_array_equal(back.q, log.q)
    assert back.meta["trajectory"] == "servo"


def test_stats_count_ticks_in_a_fixed_ring(panda):
    servo, clock, _ = make_servo(panda, stats_capacity=64)
    drive(servo, clock, 100, twist([0.01, 0, 0, 0, 0, 0]))
    s = servo.stats()
    assert s.ticks == 100 and s.window == 64
    assert s.period_p50 == pytest.approx(DT, rel=1e-6)
    assert s.compute_max >= s.compute_p50 > 0
    assert "ticks at 250 Hz" in s.line()


@pytest.mark.slow
def test_real_time_thread_takes_commands_from_another_thread(panda):
    """The loop runs, takes a command stream from a second thread and stops when it ends (no
    timing asserted: the machine may be loaded)."""
    dt = 0.01
    ctrl = fi.DLSController(panda, dt, task="pose", limits=servo_limits(panda))
    servo = Servo(ctrl, KinematicRobot(panda, dt, clock=time.monotonic), timeout=0.3)
    stop = threading.Event()

    def sender() -> None:
        k = 0
        while not stop.is_set():
            servo.submit(Twist([0.02, 0, 0, 0, 0, 0], seq=k))
            k += 1
            time.sleep(0.01)

    th = threading.Thread(target=sender)
    with servo:
        th.start()
        time.sleep(1.0)
        tracking = servo.snapshot().status
        stop.set()
        th.join()
        deadline = time.monotonic() + 10
        while servo.status is not ServoStatus.STOPPED and time.monotonic() < deadline:
            time.sleep(0.05)
    assert tracking in (ServoStatus.TRACKING, ServoStatus.TARGET_CLAMPED)
    assert servo.status is ServoStatus.STOPPED
    assert servo.stats().ticks > 10 and servo.accepted > 10
    assert not servo.running


def test_bad_input_is_refused_with_a_clear_error(panda):
    ctrl = fi.DLSController(panda, DT, task="pose")
    bot = KinematicRobot(panda, DT)
    with pytest.raises(InvalidParameterError, match="rate 100 Hz does not match"):
        Servo(ctrl, bot, rate=100)
    with pytest.raises(InvalidParameterError, match="read_state"):
        Servo(ctrl, object())  # type: ignore[arg-type]
    servo = Servo(ctrl, bot)
    with pytest.raises(CommandError, match="Twist, PoseTarget or JointJog"):
        servo.submit(np.zeros(6))  # type: ignore[arg-type]
    with pytest.raises(CommandError, match="7 values"):
        servo.submit(JointJog(np.zeros(6)))
    with pytest.raises(CommandError, match=r"shape \(6,\)"):
        Twist(np.zeros(3))
    with pytest.raises(CommandError, match="frame"):
        Twist(np.zeros(6), frame="world")
    with pytest.raises(CommandError, match="bottom row"):
        PoseTarget(np.ones((4, 4)))
    with pytest.raises(CommandError, match="seq"):
        Twist(np.zeros(6), seq=1.5)  # type: ignore[arg-type]


def test_watchdog_stops_a_jog_with_joints_at_rest(panda):
    """A joint already at rest must not hold the others at speed (the scaling skips it)."""
    servo, clock, _ = make_servo(panda)
    dq = np.zeros(7)
    dq[0] = 1.0
    run = drive(servo, clock, 60, lambda k, t: JointJog(dq, stamp=t))
    assert run.U[-1][0] == pytest.approx(1.0) and not run.U[-1][1:].any()
    drive(servo, clock, int((servo.timeout + 1.0 / A) / DT) + 3, lambda k, t: None, run)
    assert run.status[-1] is ServoStatus.STOPPED and not run.U[-1].any()
    assert_within_limits(panda, run, DT, A)


@pytest.mark.slow
def test_stop_brings_a_moving_arm_to_rest_before_the_loop_ends(panda):
    dt = 0.01
    ctrl = fi.DLSController(panda, dt, task="pose", limits=servo_limits(panda))
    bot = KinematicRobot(panda, dt, clock=time.monotonic)
    servo = Servo(ctrl, bot, timeout=5.0)  # a long timeout: only stop() halts it
    servo.start()
    t_end = time.monotonic() + 0.6
    while time.monotonic() < t_end:
        servo.submit(Twist([0.1, 0, 0, 0, 0, 0]))
        time.sleep(0.01)
    servo.stop()
    q1 = bot.read_state().q
    time.sleep(0.1)
    np.testing.assert_array_equal(bot.read_state().q, q1)  # the wall-clock arm no longer moves
    assert servo.status is ServoStatus.STOPPED and not servo.running


class _SlowRobot(KinematicRobot):
    """A driver whose every write takes two servo periods."""

    def write_command(self, t, u):
        time.sleep(2 * self.dt)
        super().write_command(t, u)


@pytest.mark.slow
def test_a_loop_that_cannot_hold_its_rate_says_so_in_one_line(panda, caplog):
    dt = 0.005
    ctrl = fi.DLSController(panda, dt, task="pose", limits=servo_limits(panda))
    servo = Servo(ctrl, _SlowRobot(panda, dt))
    with caplog.at_level("WARNING", logger="filtered_ik.servo"), servo:
        deadline = time.monotonic() + 10.0
        while servo.rate_warnings == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
    s = servo.stats()
    assert s.deadline_misses > 0 and s.miss_fraction > 0.01
    lines = [r.getMessage() for r in caplog.records if "cannot hold" in r.getMessage()]
    assert lines and "200 Hz" in lines[0] and "\n" not in lines[0]


class _BrokenController(fi.DLSController):
    def tick(self, q, position, rotation, v_des):
        raise np.linalg.LinAlgError("SVD did not converge")


def test_a_controller_that_raises_anything_is_a_fault_and_the_arm_brakes(panda):
    servo, clock, _ = make_servo(panda)
    run = drive(servo, clock, 60, twist([0.1, 0, 0, 0, 0, 0]))
    servo.set_controller(_BrokenController(panda, DT, task="pose", limits=servo_limits(panda)))
    drive(servo, clock, int(servo.deceleration_time / DT) + 5, twist([0.1, 0, 0, 0, 0, 0]), run)
    assert run.status[-1] is ServoStatus.FAULT and "LinAlgError" in servo.fault
    assert not run.U[-1].any()  # brought to rest within the acceleration limits
    assert_within_limits(panda, run, DT, A)


def test_skipped_deadlines_count_as_missed_deadlines():
    from filtered_ik.servo.stats import TickStats

    stats = TickStats(1000.0, capacity=64)
    for k in range(8):
        stats.record(k * 1_000_000, 100_000, missed=k == 3)
    stats.skip(2)
    s = stats.snapshot()
    assert (s.ticks, s.skipped, s.deadline_misses) == (8, 2, 3)
    assert s.miss_fraction == pytest.approx(3 / 10, rel=1e-12)
