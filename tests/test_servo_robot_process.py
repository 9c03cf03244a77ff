"""The robot process (filtered_ik.servo.robot_process): a plant behind ZeroMQ with its own clock
and watchdog. A killed process, lost packets, jitter, a command timeout and a command jump each
end in a clean, reported state; nothing hangs. Real processes and real time: generous timing,
nothing about speed is asserted."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from servo_helpers import push_direction

import filtered_ik as fi
from filtered_ik.errors import ProtocolMessageError, RobotInterfaceError
from filtered_ik.servo import Servo, ServoStatus, Twist, protocol, servo_limits
from filtered_ik.servo.robot_process import RobotProcess

pytestmark = pytest.mark.slow  # each test starts a Python process (a few seconds on a loaded machine)

DT = 0.01  # 100 Hz: real time on a shared machine


def wait_for(predicate, timeout: float = 10.0, step: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return False


def paced(servo: Servo, seconds: float, command=None) -> list[ServoStatus]:
    """Tick the servo on the real clock at its rate for ``seconds``, submitting ``command(k)``."""
    out = []
    k = 0
    t_end = time.monotonic() + seconds
    next_tick = time.monotonic()
    while time.monotonic() < t_end:
        if command is not None:
            servo.submit(command(k))
        out.append(servo.step_once())
        k += 1
        next_tick += servo.dt
        time.sleep(max(0.0, next_tick - time.monotonic()))
    return out


def test_process_runs_the_plant_and_reports_its_state(panda):
    with RobotProcess(panda, DT) as rp:
        s0 = rp.read_state()
        np.testing.assert_allclose(s0.q, panda.default_q0, rtol=0, atol=1e-12)
        u = np.zeros(7)
        u[0] = 0.1
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            rp.write_command(time.monotonic(), u)
            time.sleep(DT / 2)
        s1 = rp.read_state()
        assert s1.fault == ""
        assert 0.1 * 0.2 < s1.q[0] - s0.q[0] < 0.1 * 2.0  # moved about 0.05 rad on its own clock
        np.testing.assert_allclose(s1.q[1:], s0.q[1:], rtol=0, atol=1e-12)
        assert s1.t > s0.t


def test_robot_faults_when_commands_stop_and_when_they_jump(panda):
    with RobotProcess(panda, DT, command_timeout=0.05, max_jump=0.5) as rp:
        for _ in range(10):
            rp.write_command(time.monotonic(), np.zeros(7))
            time.sleep(DT)
        assert rp.read_state().fault == ""
        assert wait_for(lambda: "no command" in rp.read_state().fault, 5.0)  # commands stopped
        ctrl = fi.DLSController(panda, DT, task="pose", limits=servo_limits(panda))
        servo = Servo(ctrl, rp)
        assert servo.step_once() is ServoStatus.FAULT and "no command" in servo.fault
        assert wait_for(servo.recover, 5.0)  # asks the robot to clear, then sees it cleared
        assert servo.step_once() is ServoStatus.STOPPED
        rp.clear_fault()
        assert wait_for(lambda: rp.read_state().fault == "", 5.0)
        u = np.zeros(7)
        rp.write_command(time.monotonic(), u)
        u[2] = 1.0
        rp.write_command(time.monotonic(), u)  # 1 rad/s in one step
        assert wait_for(lambda: "jump" in rp.read_state().fault, 5.0)
        assert "joint 3" in rp.read_state().fault


def test_killed_robot_process_is_a_clean_fault_without_a_hang(panda):
    rp = RobotProcess(panda, DT, state_timeout=0.2)
    ctrl = fi.DLSController(panda, DT, task="pose", limits=servo_limits(panda))
    servo = Servo(ctrl, rp)
    try:
        paced(servo, 0.3, lambda k: Twist([0.02, 0, 0, 0, 0, 0]))
        rp.kill()
        t0 = time.monotonic()
        statuses = paced(servo, 1.0, lambda k: Twist([0.02, 0, 0, 0, 0, 0]))
        assert time.monotonic() - t0 < 10.0  # no tick blocked
        assert statuses[-1] is ServoStatus.FAULT
        assert "gone" in servo.fault and "code" in servo.fault
    finally:
        servo.close()
    with pytest.raises(RobotInterfaceError, match="closed"):
        rp.read_state()


@pytest.mark.parametrize(
    "faults", [{"drop": 0.2}, {"jitter": 0.005}, {"latency": 0.02}], ids=["loss20", "jitter5ms", "latency20ms"]
)
def test_push_out_through_loss_or_jitter_ends_in_a_clean_stop(panda, faults):
    """Through the robot process with 20 % of the messages lost (both ways), 5 ms of jitter or
    20 ms of latency each way:
    the push-out stream runs without a robot fault, the measured joint speeds stay within the
    URDF limits, and a stopped stream ends at rest (STOPPED)."""
    # timeouts generous for a loaded machine (stalls of 0.3 s were seen): what is tested is the loss
    rp = RobotProcess(panda, DT, command_timeout=2.0, state_timeout=2.0, seed=3, **faults)
    ctrl = fi.FilteredInverseController(panda, DT, task="pose", limits=servo_limits(panda))
    servo = Servo(ctrl, rp, timeout=0.3)
    d = push_direction(panda)
    speeds = []
    try:
        with servo:
            for sign, seconds in ((1, 2.0), (-1, 1.0)):
                t_end = time.monotonic() + seconds
                while time.monotonic() < t_end:
                    servo.submit(Twist(np.r_[sign * 0.15 * d, 0, 0, 0]))
                    speeds.append(np.abs(rp.read_state().dq))
                    time.sleep(DT)
            assert rp.read_state().fault == "", rp.read_state().fault
            assert wait_for(lambda: servo.status is ServoStatus.STOPPED, 10.0)
            state = rp.read_state()
            assert state.fault == ""
            assert wait_for(lambda: float(np.abs(rp.read_state().dq).max()) == 0.0, 5.0)
        assert servo.fault == ""
        assert (np.array(speeds) <= panda.velocity_limit * (1 + 1e-9)).all()
    finally:
        servo.close()


def test_killed_command_source_stops_the_arm_without_a_robot_fault(panda):
    rp = RobotProcess(panda, DT, command_timeout=2.0, state_timeout=2.0)
    ctrl = fi.DLSController(panda, DT, task="pose", limits=servo_limits(panda))
    servo = Servo(ctrl, rp)
    alive = threading.Event()
    alive.set()

    def source() -> None:  # a teleop thread that dies mid-stream
        while alive.is_set():
            servo.submit(Twist([0.03, 0.02, 0, 0, 0, 0]))
            time.sleep(DT)

    try:
        with servo:
            th = threading.Thread(target=source, daemon=True)
            th.start()
            assert wait_for(lambda: servo.status is ServoStatus.TRACKING, 10.0)
            alive.clear()  # the source is gone
            th.join()
            assert wait_for(lambda: servo.status is ServoStatus.STOPPED, 10.0)
            time.sleep(0.3)  # the servo keeps streaming zeros: the robot's watchdog stays quiet
            assert rp.read_state().fault == ""
            assert servo.status is ServoStatus.STOPPED
    finally:
        servo.close()


def test_messages_not_signed_with_the_session_key_are_refused():
    key = "a" * 64
    msg = protocol.pack(key, {"u": [0.0]})
    assert protocol.unpack(msg, key)["u"] == [0.0]
    assert key.encode() not in msg  # the key never goes on the wire
    with pytest.raises(ProtocolMessageError, match="signature"):
        protocol.unpack(msg, "b" * 64)
    import msgpack

    outer = msgpack.unpackb(msg)
    forged = msgpack.packb({"body": msgpack.packb({"u": [9.0]}), "mac": outer["mac"]})
    with pytest.raises(ProtocolMessageError, match="signature"):
        protocol.unpack(forged, key)  # another body under a captured MAC
    with pytest.raises(ProtocolMessageError, match="signed"):
        protocol.unpack(msgpack.packb({"u": [0.0]}), key)
    with pytest.raises(ProtocolMessageError, match="msgpack"):
        protocol.unpack(b"\xc1garbage", key)
    with pytest.raises(ProtocolMessageError, match="finite"):
        protocol.vector({"u": [float("nan")]}, "u", 1)
    with pytest.raises(ProtocolMessageError, match="bytes"):
        protocol.unpack(b"\x00" * (protocol.MAX_MESSAGE_BYTES + 1), key)


def test_a_forged_command_from_another_local_process_is_ignored(panda):
    """A process that finds the command port cannot move the arm: unsigned or wrongly signed
    commands are refused and counted."""
    import zmq

    with RobotProcess(panda, DT) as rp:
        port = rp.ports["command"]
        ctx = zmq.Context()
        push = ctx.socket(zmq.PUSH)
        push.setsockopt(zmq.LINGER, 0)
        push.connect(f"tcp://127.0.0.1:{port}")
        u = [1.0] * 7
        for _ in range(5):
            push.send(protocol.pack("c" * 64, {"seq": 10**9, "t": time.monotonic(), "u": u}))
            time.sleep(0.02)
        push.close()
        ctx.term()
        time.sleep(0.1)
        s = rp.read_state()
        np.testing.assert_array_equal(s.q, panda.default_q0)
        assert rp.rejected >= 5 and s.fault == ""


@pytest.mark.parametrize("arm", ["panda", "ur5", "kinova"])
def test_push_out_through_the_robot_process_on_each_arm(arm):
    """The push-out stream through the robot process: no robot fault, commands within the URDF
    limits, and the arm at rest (measured) soon after the stream stops — within the servo's
    timeout + deceleration time plus the loaded machine's slack."""
    from filtered_ik.servo.streams import push_out

    robot = fi.load_robot(arm)
    rp = RobotProcess(robot, DT, command_timeout=2.0, state_timeout=2.0)
    ctrl = fi.FilteredInverseController(robot, DT, task="pose", limits=servo_limits(robot))
    servo = Servo(ctrl, rp, timeout=0.2)
    stream = push_out(robot, speed=0.5, past=0.1)
    try:
        with servo:
            t0 = time.monotonic()
            while (t := time.monotonic() - t0) < stream.duration:
                cmd = stream.command(t, stamp=time.monotonic())
                if cmd is not None:
                    servo.submit(cmd)
                time.sleep(DT)
            t_stop = time.monotonic()
            assert wait_for(lambda: float(np.abs(rp.read_state().dq).max()) == 0.0, 10.0)
            at_rest = time.monotonic() - t_stop
            assert rp.read_state().fault == ""
        log = servo.log()
        assert (np.abs(log.dq) <= robot.velocity_limit * (1 + 1e-9)).all()
        assert at_rest < servo.timeout + servo.deceleration_time + 2.0
        assert servo.fault == ""
    finally:
        servo.close()
