"""The servo's command channel (filtered_ik.servo.channel) with generated messages: raw bytes,
signed msgpack of any shape, and well-formed commands with one field broken. Every message is
either a command handed to submit() or refused and counted once; nothing raises, the servo keeps
ticking and never faults."""

from __future__ import annotations

import hashlib
import hmac
import time

import msgpack
import numpy as np
import zmq
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.servo import KinematicRobot, Servo, ServoStatus, Twist, protocol, servo_limits
from filtered_ik.servo.channel import MAX_COMMAND_BYTES, encode

DT = 0.01
LEAF = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.booleans(),
    st.none(),
    st.text(max_size=80),
    st.binary(max_size=20),
)
VALUE = st.recursive(
    LEAF,
    lambda inner: st.lists(inner, max_size=20) | st.dictionaries(st.text(max_size=8), inner, max_size=6),
    max_leaves=40,
)
GOOD = {
    "twist": encode(Twist([0.01, 0.0, 0.0, 0.0, 0.0, 0.0], stamp=0.0, seq=1)),
    "pose": {"kind": "pose", "values": np.eye(4).ravel().tolist(), "stamp": 0.0, "seq": 1, "source": ""},
    "jog": {"kind": "jog", "values": [0.0] * 7, "stamp": 0.0, "seq": 1, "source": ""},
}
FIELDS = ("kind", "values", "frame", "stamp", "seq", "source", "extra")


def _broken(kind: str, field: str, value: object, drop: bool) -> dict[str, object]:
    msg = dict(GOOD[kind])
    if drop:
        msg.pop(field, None)
    else:
        msg[field] = value
    return msg


MESSAGES = st.lists(
    st.one_of(
        st.binary(max_size=200).map(lambda b: ("raw", b)),
        st.binary(min_size=MAX_COMMAND_BYTES + 1, max_size=MAX_COMMAND_BYTES + 64).map(lambda b: ("raw", b)),
        VALUE.map(lambda v: ("signed", v)),
        st.builds(_broken, st.sampled_from(sorted(GOOD)), st.sampled_from(FIELDS), VALUE, st.booleans()).map(
            lambda m: ("signed", m)
        ),
        VALUE.map(lambda v: ("wrong key", {**GOOD["twist"], "values": v})),
    ),
    min_size=1,
    max_size=8,
)


def test_generated_messages_are_commands_or_counted_refusals(panda: fi.Robot) -> None:
    clock = [0.0]
    servo = Servo(
        fi.FilteredInverseController(panda, DT, task="pose", limits=servo_limits(panda)),
        KinematicRobot(panda, DT),
        clock=lambda: clock[0],
    )
    channel = servo.listen()
    key = channel.address.key
    raw = zmq.Context.instance().socket(zmq.PUSH)
    raw.setsockopt(zmq.LINGER, 0)
    raw.connect(channel.address.endpoint)

    @fuzz(quick=8, long=400)
    @given(MESSAGES)
    def check(messages: list[tuple[str, object]]) -> None:
        before = channel.counts
        accepted, drops = servo.accepted, servo.drops.total
        for how, body in messages:
            if how == "raw":
                data = body
            else:
                try:
                    packed = msgpack.packb(body, use_bin_type=True)
                except (OverflowError, TypeError, ValueError):  # not packable: send it raw
                    packed = b"\xc1"
                sign_with = "f" * 64 if how == "wrong key" else key
                data = msgpack.packb(
                    {"body": packed, "mac": hmac.new(sign_with.encode(), packed, hashlib.sha256).digest()}
                )
            raw.send(data)
        deadline = time.monotonic() + 10.0
        while channel.counts.received - before.received < len(messages) and time.monotonic() < deadline:
            channel.wait(0.01)
            status = servo.step_once(clock[0])
            assert status is not ServoStatus.FAULT
        after = channel.counts
        got = after.received - before.received
        assert got == len(messages)
        assert after.errors == 0
        assert got == (after.commands - before.commands) + (after.refused - before.refused)
        handed = after.commands - before.commands
        assert (servo.accepted - accepted) + (servo.drops.total - drops) == handed
        clock[0] += DT

    try:
        check()
        # the channel still works after all of it
        clock[0] += 1.0
        raw.send(protocol.pack(key, encode(Twist([0.02, 0, 0, 0, 0, 0], stamp=clock[0], seq=2**40))))
        assert channel.wait(10.0)
        assert servo.step_once(clock[0]) is not ServoStatus.FAULT and servo.applied_seq == 2**40
    finally:
        raw.close(0)
        servo.close()
