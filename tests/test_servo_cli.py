"""`filtered-ik servo` end to end: a scripted stream runs, prints its statistics, writes a log
that `filtered-ik view` replays; bad input is one line on stderr and exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from filtered_ik.cli import main
from filtered_ik.sim.io import load_npz


@pytest.mark.slow
def test_push_out_in_lock_step_prints_the_statistics_and_saves_a_replayable_log(tmp_path, capsys):
    out = tmp_path / "push.npz"
    code = main(["servo", "--robot", "ur5", "--clock", "sim", "--rate", "250", "--speed", "0.4",
                 "--past", "0.1", "--npz", str(out)])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    assert "servo: ur5 / filtered / push-out on kinematic (sim clock, 250 Hz" in text
    assert "ticks at 250 Hz" in text and "missed deadlines" in text
    assert "final status: STOPPED" in text
    log = load_npz(out)
    assert log.meta["trajectory"] == "servo" and log.meta["servo"]["status_counts"]["STOPPED"] > 0
    assert (np.abs(log.dq) <= np.asarray(log.meta["velocity_limit"]) * (1 + 1e-9)).all()
    html = tmp_path / "replay.html"
    assert main(["view", str(out), "--html", str(html)]) == 0
    assert html.stat().st_size > 1000


@pytest.mark.slow
def test_a_stream_file_runs_on_the_real_clock(tmp_path, capsys):
    stream = tmp_path / "s.json"
    stream.write_text(
        json.dumps({"commands": [{"t": 0, "twist": [0.02, 0, 0, 0, 0, 0]}, {"t": 0.5, "stop": True}]})
    )
    code = main(["servo", "--robot", "panda", "--stream", str(stream), "--rate", "100", "--duration", "1.2"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "final status: STOPPED" in text  # the stream stopped at 0.5 s; the watchdog stopped the arm


@pytest.mark.slow
def test_the_robot_process_interface_with_loss(capsys):
    code = main(["servo", "--robot", "panda", "--interface", "process", "--stream", "circle", "--rate", "100",
                 "--duration", "1.5", "--drop", "0.2"])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    assert "on process" in text


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--interface", "ros"], "--interface"),
        (["--stream", "missing.json"], "cannot read"),
        (["--rate", "-5"], "--rate"),
        (["--interface", "process", "--clock", "sim"], "own clock"),
        (["--controller", "nope"], "unknown controller"),
        (["--drop", "1.5"], "--drop"),
        (["--priority", "0"], "--priority"),
        (["--priority", "2.5"], "--priority"),
        (["--npz", "/no/such/dir/x.npz"], "does not exist"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, match, capsys):
    try:
        code = main(["servo", "--clock", "sim", "--duration", "0.1", *argv])
    except SystemExit as exc:  # argparse's own errors exit from the parser
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert match in err and len(err.strip().splitlines()) == 1
