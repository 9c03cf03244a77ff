"""The docs' worked example runs as written: a controller added as one class plus one
registry line is usable from the API and the CLI, and computes its formula."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from numeric import assert_close

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.controllers import registry

PAGE = Path(__file__).resolve().parents[1] / "docs" / "adding-a-controller.md"


@pytest.fixture
def example_controller():
    blocks = re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) == 2, "the page shows the module and its registry line"
    ns: dict[str, object] = {}
    exec(compile(blocks[0], str(PAGE), "exec"), ns)
    entry = eval(blocks[1].strip().rstrip(","), {**ns, "ControllerSpec": registry.ControllerSpec})
    registry.REGISTRY[entry.name] = entry
    try:
        yield entry
    finally:
        del registry.REGISTRY[entry.name]


def test_example_matches_its_formula(example_controller, panda):
    ctrl = example_controller.cls(panda, 1e-3, damping=0.05, posture_gain=0.0)
    q = panda.default_q0
    J = panda.jacobian(q)
    v = np.array([0.01, -0.02, 0.03])
    expected = J.T @ np.linalg.solve(J @ J.T + 0.05**2 * np.eye(3), v)
    target = panda.fk(q) + v / ctrl.lam  # v_des = 0: v = λ e
    assert_close(ctrl.step(q, target, np.zeros(3)), expected, rtol=1e-9)
    assert ctrl.config()["damping"] == 0.05


@pytest.mark.slow
def test_example_runs_from_the_cli_and_tracks(example_controller, panda, capsys):
    code = main(["run", "--robot", "panda", "--trajectory", "circle", "--duration", "3",
                 "--controller", example_controller.name])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0 and f"panda / {example_controller.name} / circle" in out
    start = panda.fk(panda.default_q0)
    log = fi.simulate(
        example_controller.cls(panda, 1e-3), fi.circle(start - [0.05, 0, 0], 0.05, period=5), duration=3
    )
    assert log.summary().peak_error < 5e-3  # constant damping tracks a reachable circle
