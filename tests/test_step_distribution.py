"""scripts/step_distribution.py (docs/method.md §16): steps out of reach as a distribution."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "step_distribution.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("step_distribution", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["step_distribution"] = module
    spec.loader.exec_module(module)
    return module


def test_the_3r_step_rows_and_summary(script, tmp_path):
    """One arm, seed and move: rows.json has each label's (RMS [mm], peak [rad/s], chatter
    [1/s]), the summary counts the case, and on the 3R step-out (limits off) the fold-step
    bound's run flips less and peaks lower than the one without it (§16)."""
    out = tmp_path / "steps"
    code = script.main(
        ["--out", str(out), "--arms", "3R", "--seeds", "1", "--moves", "0.05",
         "--methods", "filtered,filtered:fold_step=0"]
    )  # fmt: skip
    assert code == 0
    rows = json.loads((out / "rows.json").read_text(encoding="utf-8"))
    assert len(rows) == 1 and rows[0]["arm"] == "3R"
    on, off = rows[0]["filtered"], rows[0]["filtered:fold_step=0"]
    assert all(x > 0 for x in on[:2]) and on[2] < off[2]
    text = (out / "summary.md").read_text(encoding="utf-8")
    assert text.startswith("1 steps out of reach, limits off") and "| filtered:fold_step=0 |" in text


@pytest.mark.parametrize(
    "argv",
    [
        ["--methods", "bogus"],
        ["--methods", "filtered:bogus=1"],
        ["--methods", "filtered:fold_step=-1"],
        ["--arms", "r2d2"],
        ["--moves", "fast"],
        ["--moves", "2"],
        ["--seeds", "0"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(script, tmp_path, capsys, argv):
    assert script.main(["--out", str(tmp_path / "x"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("step_distribution: ")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("name", ["rows.json", "summary.md"])
def test_a_link_planted_in_the_output_folder_is_refused_before_any_run(script, tmp_path, capsys, name):
    """docs/threat-model.md: a symbolic link at a name the script picks in ``--out`` is refused
    with one line and exit 2 before any run, and its target is left as it was."""
    out, target = tmp_path / "out", tmp_path / "victim"
    out.mkdir()
    target.write_text("keep", encoding="utf-8")
    (out / name).symlink_to(target)
    argv = ["--out", str(out), "--arms", "3R", "--seeds", "1", "--moves", "0.05", "--methods", "filtered"]
    assert script.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("step_distribution: ") and name in err[0]
    assert target.read_text(encoding="utf-8") == "keep"
