"""Scripted command streams (filtered_ik.servo.streams): the JSON format, strictly parsed and
size-capped, and the push-out and circle generators."""

from __future__ import annotations

import json

import numpy as np
import pytest

from filtered_ik.errors import CommandStreamError
from filtered_ik.servo import JointJog, PoseTarget, Twist
from filtered_ik.servo.streams import (
    MAX_STREAM_BYTES,
    circle,
    load_stream,
    parse_stream,
    push_direction,
    push_out,
    reach,
)

GOOD = {
    "version": 1,
    "commands": [
        {"t": 0.0, "twist": [0.1, 0, 0, 0, 0, 0]},
        {"t": 1.0, "twist": [0, 0, 0, 0, 0, 0.2], "frame": "tool"},
        {"t": 2.0, "pose": [[1, 0, 0, 0.4], [0, 1, 0, 0], [0, 0, 1, 0.5], [0, 0, 0, 1]]},
        {"t": 3.0, "jog": [0, 0.2, 0, 0, 0, 0, 0]},
        {"t": 4.0, "stop": True},
    ],
}


def test_a_stream_file_gives_each_command_in_its_time(panda, tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(GOOD))
    s = load_stream(path, panda)
    assert s.duration == 4.0 and s.label == "s"
    assert s.command(-0.1, 0.0) is None
    c = s.command(0.5, stamp=7.0, seq=3)
    assert isinstance(c, Twist) and c.frame == "base" and c.stamp == 7.0 and c.seq == 3
    assert isinstance(s.command(1.0, 0.0), Twist) and s.command(1.0, 0.0).frame == "tool"
    assert isinstance(s.command(2.5, 0.0), PoseTarget)
    assert isinstance(s.command(3.5, 0.0), JointJog)
    assert s.command(4.0, 0.0) is None and s.command(99.0, 0.0) is None


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"version": 2}, "version"),
        ({"extra": 1}, "JSON object"),
        ({"commands": []}, "non-empty"),
        ({"commands": [{"t": 0, "twist": [0] * 5}]}, "shape"),
        ({"commands": [{"t": 0, "twist": [float("nan")] * 6}]}, "finite"),
        ({"commands": [{"t": 1, "stop": True}, {"t": 0.5, "stop": True}]}, "non-decreasing"),
        ({"commands": [{"t": 0, "twist": [0] * 6, "jog": [0] * 7}]}, "exactly one"),
        ({"commands": [{"t": 0, "twist": [0] * 6, "speed": 1}]}, "unknown keys"),
        ({"commands": [{"t": 0, "jog": [0] * 6}]}, "shape"),
        ({"commands": [{"t": 0, "pose": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]}, "rotation"),
        ({"commands": [{"t": 0, "twist": [0] * 6, "frame": "world"}]}, "frame"),
        ({"commands": [{"t": "0", "stop": True}]}, "finite number"),
        ({"commands": [{"t": 0, "stop": 1}]}, "stop must be true"),
    ],
)
def test_malformed_streams_are_refused_with_the_reason(panda, change, match):
    with pytest.raises(CommandStreamError, match=match):
        parse_stream({**GOOD, **change}, panda)


def test_stream_files_are_size_capped_and_must_be_json(panda, tmp_path):
    big = tmp_path / "big.json"
    big.write_bytes(b" " * (MAX_STREAM_BYTES + 1))
    with pytest.raises(CommandStreamError, match="bytes"):
        load_stream(big, panda)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CommandStreamError, match="not a JSON"):
        load_stream(bad, panda)
    with pytest.raises(CommandStreamError, match="cannot read"):
        load_stream(tmp_path / "missing.json", panda)


def test_push_out_goes_past_reach_then_back_then_stops(panda):
    s = push_out(panda, speed=0.2, past=0.3)
    d = push_direction(panda)
    out, back, stop = s.segments
    np.testing.assert_allclose(out.value[:3], 0.2 * d, rtol=1e-12)
    np.testing.assert_allclose(back.value, -out.value, rtol=1e-12)
    assert stop.kind == "stop"
    shoulder_to_tip = reach(panda) - 0.2 * (stop.t - back.t)  # the back phase spans the travel to reach
    np.testing.assert_allclose(shoulder_to_tip, 0.3433, rtol=0.01)  # |tip − shoulder| at q0
    assert back.t == pytest.approx((reach(panda) - shoulder_to_tip + 0.3) / 0.2, rel=1e-9)  # 0.3 m past reach
    assert 0.75 < reach(panda) < 1.0  # the Panda: about 0.95 m from shoulder to TCP


def test_circle_twists_integrate_to_a_closed_circle(panda):
    s = circle(panda, radius=0.05, period=2.0, turns=1.0)
    dt = 0.01
    v = np.array([s.command(t, 0.0).v[:3] for t in np.arange(0, 2.0, dt)])
    path = np.cumsum(v * dt, axis=0)
    assert np.linalg.norm(path[-1]) < 0.05 * 0.02  # closed
    assert np.ptp(path[:, 1]) == pytest.approx(0.1, rel=0.02)  # diameter 2r
    assert s.command(2.0, 0.0) is None
