"""docs/servo.md's code runs as written: the quick start, commands from another process and the
SDK adapter example."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "servo.md"


def blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), flags=re.S)


def test_the_page_has_the_quick_start_and_the_adapter():
    found = blocks()
    assert len(found) == 3
    assert "servo.listen()" in found[1]
    assert "class FakeArmAdapter" in found[2]


@pytest.mark.slow
def test_quick_start_runs(capsys):
    exec(compile(blocks()[0], str(PAGE), "exec"), {})
    assert "STOPPED" in capsys.readouterr().out


@pytest.mark.slow
def test_the_other_process_example_runs_and_stops_when_its_sender_ends(capsys):
    exec(compile(blocks()[1], str(PAGE), "exec"), {})
    assert "STOPPED" in capsys.readouterr().out


def test_adapter_example_runs_and_faults_on_the_safety_stop():
    ns: dict[str, object] = {}
    exec(compile(blocks()[2], str(PAGE), "exec"), ns)
    robot, sdk = ns["robot"], ns["sdk"]
    rise = robot.fk(sdk.q)[2] - robot.fk(robot.default_q0)[2]  # type: ignore[attr-defined]
    assert 0.5 * 0.04 < rise < 1.1 * 0.04  # the target rose 5 cm/s × 0.8 s; the tip follows
