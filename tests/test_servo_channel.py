"""Commands from another process (filtered_ik.servo.channel, Servo.listen): the same acceptance
as submit(), refusals counted and never applied, a private endpoint by default, and a killed
sender process ends in the watchdog's stop. Real sockets; the process test runs in real time
with generous waits and asserts nothing about speed."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import zmq
from servo_helpers import DT, make_servo

from filtered_ik.errors import CommandError, InvalidParameterError
from filtered_ik.servo import (
    ChannelAddress,
    CommandChannel,
    CommandSender,
    JointJog,
    KinematicRobot,
    PoseTarget,
    Servo,
    ServoStatus,
    Twist,
    protocol,
    servo_limits,
)
from filtered_ik.servo.channel import MAX_COMMAND_BYTES, decode, encode


def step_until_read(servo: Servo, count: int, t: float, timeout: float = 10.0) -> ServoStatus:
    """Tick at ``t`` until the channel has read ``count`` messages (ZeroMQ delivers them
    asynchronously); the last tick's status."""
    channel = servo.channel
    assert channel is not None
    deadline = time.monotonic() + timeout
    status = servo.step_once(t)
    while channel.counts.received < count and time.monotonic() < deadline:
        channel.wait(0.01)
        status = servo.step_once(t)
    return status


def _commands(k: int, t: float, n: int) -> Twist | PoseTarget | JointJog:
    if k % 3 == 0:
        return Twist([0.03, -0.02, 0.01, 0.0, 0.1, 0.0], "tool" if k % 2 else "base", stamp=t, seq=k, source="a")
    if k % 3 == 1:
        return JointJog(np.full(n, 0.05 * (-1) ** k), stamp=t, seq=k, source="a")
    H = np.eye(4)
    H[:3, 3] = [0.4, 0.1, 0.5]
    return PoseTarget(H, stamp=t, seq=k, source="b")


def test_wire_round_trip_gives_the_same_command():
    for k in range(6):
        cmd = _commands(k, 12.5 + k, 7)
        back = decode(encode(cmd), 7)
        assert type(back) is type(cmd)
        assert (back.stamp, back.seq, back.source, back.finite) == (cmd.stamp, cmd.seq, cmd.source, True)
        for name in ("v", "pose", "dq"):
            if hasattr(cmd, name):
                np.testing.assert_array_equal(getattr(back, name), getattr(cmd, name))
    with pytest.raises(CommandError, match="kind"):
        decode({"kind": "wrench", "values": [0.0] * 6, "stamp": 0.0}, 7)
    with pytest.raises(CommandError, match="7 numbers"):
        decode({"kind": "jog", "values": [0.0] * 6, "stamp": 0.0}, 7)


def test_commands_through_the_channel_drive_the_servo_as_submit_does(panda):
    """The same stream (every kind, some late, some out of order) through submit() and through
    the channel: the same commands sent, statuses and drop counts, tick by tick."""
    runs = []
    for via_channel in (False, True):
        servo, clock, _ = make_servo(panda)
        sender = None
        if via_channel:
            channel = servo.listen()
            sender = CommandSender(channel.address)
        u, status = [], []
        for k in range(90):
            clock.t = k * DT
            cmd = _commands(k // 10, clock.t, panda.dof)
            if k % 7 == 3:  # out of order: an old seq of the same source
                cmd = Twist(np.zeros(6), stamp=clock.t, seq=-1, source="a")
            elif k % 11 == 5:  # late: older than the newest accepted
                cmd = Twist(np.zeros(6), stamp=clock.t - 0.05, source="c")
            if sender is None:
                servo.submit(cmd)
            else:
                assert sender.send(cmd)
                assert servo.channel is not None and servo.channel.wait(10.0)  # one message a tick
            status.append(servo.step_once(clock.t))
            u.append(servo.snapshot().u)
        runs.append((np.array(u), status, servo.drops, servo.accepted))
        if via_channel:
            counts = servo.channel.counts  # type: ignore[union-attr]
            assert counts.received == counts.commands == 90 and counts.refused == 0
        servo.close()
        if sender is not None:
            sender.close()
    (u0, s0, d0, a0), (u1, s1, d1, a1) = runs
    assert s0 == s1 and d0 == d1 and a0 == a1
    assert d0.late > 0 and d0.out_of_order > 0
    np.testing.assert_allclose(u1, u0, rtol=1e-12, atol=0.0)
    assert ServoStatus.FAULT not in s1


def test_refused_messages_are_counted_never_applied(panda):
    servo, clock, _ = make_servo(panda)
    channel = servo.listen()
    raw = zmq.Context.instance().socket(zmq.PUSH)
    raw.setsockopt(zmq.LINGER, 0)
    raw.connect(channel.address.endpoint)
    key = channel.address.key
    good = encode(Twist([0.05, 0, 0, 0, 0, 0], stamp=0.0, seq=1))
    raw.send(b"\x00not msgpack")
    raw.send(protocol.pack("0" * 64, good))  # the wrong key: another session, or a forger
    raw.send(protocol.pack(key, {**good, "values": [0.0] * 5}))  # signed, not a command
    raw.send(protocol.pack(key, {**good, "frame": "elbow"}))
    raw.send(protocol.pack(key, {**good, "kind": "pose", "values": [2.0] * 16}))  # not a rotation
    raw.send(b"\x93" * (MAX_COMMAND_BYTES + 1))
    raw.send(protocol.pack(key, {**good, "values": [float("nan")] * 6}))  # well formed, not finite
    clock.t = 0.0
    status = step_until_read(servo, 7, 0.0)
    counts = channel.counts
    assert (counts.received, counts.unsigned, counts.malformed, counts.oversized) == (7, 2, 3, 1)
    assert counts.commands == 1 and servo.drops.non_finite == 1
    assert servo.accepted == 0 and status is ServoStatus.STOPPED and not servo.snapshot().u.any()
    assert channel.last_error
    raw.close(0)
    servo.close()


def test_the_default_endpoint_is_private_and_other_endpoints_are_loopback(panda):
    servo, _, _ = make_servo(panda)
    channel = servo.listen()
    endpoint = channel.address.endpoint
    assert endpoint.startswith("ipc://")
    folder = os.path.dirname(endpoint[len("ipc://") :])
    assert stat.S_IMODE(os.stat(folder).st_mode) == 0o700
    assert "key" not in repr(channel.address) or "<secret>" in repr(channel.address)
    assert channel.address.key not in repr(channel.address)
    with pytest.raises(InvalidParameterError, match="already listens"):
        servo.listen()
    servo.close()
    assert channel.closed and not os.path.exists(folder)
    with pytest.raises(InvalidParameterError, match="not loopback"):
        CommandChannel(7, "tcp://0.0.0.0:*")
    with pytest.raises(InvalidParameterError, match="ipc://PATH or tcp://"):
        CommandChannel(7, "udp://127.0.0.1:5")
    with CommandChannel(7, "tcp://127.0.0.1:*") as tcp:
        assert tcp.address.endpoint.startswith("tcp://127.0.0.1:")
        with CommandSender(tcp.address) as sender:
            assert sender.send(Twist(np.zeros(6)))
        assert ChannelAddress.from_dict(tcp.address.to_dict()) == tcp.address


SENDER = textwrap.dedent(
    """
    import json, sys, time
    from filtered_ik.servo import ChannelAddress, CommandSender, Twist
    address = ChannelAddress.from_dict(json.loads(sys.stdin.readline()))
    sender = CommandSender(address)
    k = 0
    while True:
        sender.send(Twist([0.0, 0.0, 0.15, 0.0, 0.0, 0.0], seq=k, source="child"))
        if k == 0:
            print("SENDING", flush=True)
        k += 1
        time.sleep(0.01)
    """
)


@pytest.mark.slow
def test_a_killed_sender_process_ends_in_the_watchdog_stop(panda):
    """A command source in another process streams twists at 100 Hz into the real-time loop;
    SIGKILL it mid-stream: the servo decelerates (STOPPING_TIMEOUT) and stops, no fault."""
    dt = 0.01
    ctrl_cls = type(make_servo(panda)[0].controller)
    servo = Servo(
        ctrl_cls(panda, dt, task="pose", limits=servo_limits(panda)),
        KinematicRobot(panda, dt, clock=time.monotonic),
    )
    channel = servo.listen()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    child = subprocess.Popen(
        [sys.executable, "-c", SENDER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        assert child.stdin is not None and child.stdout is not None
        child.stdin.write(json.dumps(channel.address.to_dict()) + "\n")  # the key on a pipe only
        child.stdin.flush()
        with servo:
            assert child.stdout.readline().strip() == "SENDING"
            deadline = time.monotonic() + 30.0
            while channel.counts.commands < 30 and time.monotonic() < deadline:  # ~0.3 s of streaming
                time.sleep(0.01)
            assert servo.status is ServoStatus.TRACKING and servo.snapshot().u.any()
            child.kill()
            child.wait(10)
            deadline = time.monotonic() + 30.0
            while servo.status is not ServoStatus.STOPPED and time.monotonic() < deadline:
                time.sleep(0.01)
            assert servo.status is ServoStatus.STOPPED and servo.status_counts[ServoStatus.STOPPING_TIMEOUT] > 0
            assert not servo.snapshot().u.any()
        counts = channel.counts
        assert counts.commands > 10 and counts.refused == 0
        assert servo.status_counts[ServoStatus.FAULT] == 0 and servo.applied_seq is None
        assert servo.log().meta["servo"]["channel"]["commands"] == counts.commands
    finally:
        child.kill()
        child.wait(10)
        servo.close()
