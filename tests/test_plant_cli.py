"""The CLI's plant flags end to end: run/compare on MuJoCo, paper --plant mujoco, bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from filtered_ik.cli import main
from filtered_ik.sim.io import load_npz

pytest.importorskip("mujoco")

pytestmark = pytest.mark.slow  # MuJoCo runs through the CLI
ARM = str(Path(__file__).parent / "data" / "three_link_arm.urdf")


def test_run_on_mujoco_writes_the_plant_columns(tmp_path, capsys):
    code = main(
        ["run", "--urdf", ARM, "--tip", "tool", "--trajectory", "circle", "--radius", "0.03", "--period", "2",
         "--duration", "2.5", "--plant", "mujoco", "--noise", "1e-4", "--latency", "2",
         "--csv", str(tmp_path / "o.csv"), "--npz", str(tmp_path / "o.npz")]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    for text in ("plant                mujoco (servo)", "true error", "torque", "flail", "command chatter"):
        assert text in out
    with open(tmp_path / "o.csv") as fh:
        rows = list(csv.reader(fh))
    assert {"qt1", "tau3", "saturated", "error_true"} <= set(rows[0]) and len(rows) == 2502
    log = load_npz(tmp_path / "o.npz")
    assert log.physics is not None and log.physics.meta["latency"] == 2
    assert np.array_equal(log.physics.u[2:], log.dq[:-2])  # the latency, end to end


def test_ideal_run_reports_the_torque_the_motion_needs(capsys):
    assert main(["run", "--urdf", ARM, "--tip", "tool", "--trajectory", "line", "--duration", "3"]) == 0
    out = capsys.readouterr().out
    assert "required torque" in out and "× limit" in out
    assert "plant                " not in out


def test_ideal_run_of_an_arm_without_inertias_says_so(tmp_path, capsys):
    text = Path(ARM).read_text()
    while "<inertial>" in text:
        a = text.index("<inertial>")
        text = text[:a] + text[text.index("</inertial>") + len("</inertial>") :]
    path = tmp_path / "massless.urdf"
    path.write_text(text)
    assert main(["run", "--urdf", str(path), "--tip", "tool", "--trajectory", "line", "--duration", "2.5"]) == 0
    out = capsys.readouterr().out
    assert "required torque      not computed: the URDF gives no inertias" in out
    assert "nan" not in out.lower()


def test_compare_on_the_velocity_interface(capsys):
    code = main(
        ["compare", "--urdf", ARM, "--tip", "tool", "--trajectory", "line", "--duration", "2.5",
         "--controllers", "filtered,dls", "--plant", "mujoco", "--interface", "velocity"]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0 and out.count("mujoco (velocity)") == 2


def test_noise_without_a_plant_uses_the_kinematic_plant(capsys):
    assert (
        main(
            ["run", "--urdf", ARM, "--tip", "tool", "--trajectory", "line", "--duration", "2.5", "--noise", "1e-4"]
        )
        == 0
    )
    assert "plant                kinematic" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--plant", "bullet"], "unknown plant 'bullet'"),
        (["--plant", "mujoco", "--interface", "torque"], "unknown actuator interface"),
        (["--plant", "mujoco", "--latency", "-1"], "latency"),
        (["--plant", "mujoco", "--noise", "-1"], "noise"),
        (["--plant", "mujoco", "--substeps", "0"], "substeps"),
        (["--plant", "mujoco", "--interface", "velocity", "--bandwidth", "400"], "unstable"),
    ],
)
def test_bad_plant_flags_exit_2_with_one_line(args, message, capsys):
    code = main(["run", "--urdf", ARM, "--tip", "tool", "--trajectory", "line", "--duration", "0.1", *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_paper_on_mujoco(tmp_path, capsys, monkeypatch):
    import filtered_ik.experiments.paper as paper

    real = paper.run_method
    monkeypatch.setattr(paper, "run_method", lambda n, m, dt, duration, plant: real(n, m, dt, 1.0, plant))
    assert main(["paper", "--plant", "mujoco", "--out", str(tmp_path), "--no-html"]) == 0
    summary = (tmp_path / "summary.md").read_text()
    assert "dynamics (MuJoCo" in summary and "peak \\|τ\\|/limit" in summary
    assert summary.count("| none |") + summary.count("| from ") == 6  # a flail cell on every row
    assert main(["paper", "--plant", "bullet", "--out", str(tmp_path)]) == 2


def test_a_servo_fault_ends_the_run_with_exit_1_and_the_stops_can_be_switched_off(tmp_path, capsys):
    text = Path(ARM).read_text()  # the shoulder gets 2 N·m: the stretched arm sags
    start = text.index('<joint name="shoulder"')
    i = text.index('effort="', start)
    weak = tmp_path / "weak.urdf"
    weak.write_text(text[:i] + 'effort="2' + text[text.index('"', i + 8) :])
    args = ["run", "--urdf", str(weak), "--tip", "tool", "--trajectory", "line", "--duration", "1.5",
            "--plant", "mujoco", "--q0", "0,0.2,-0.4"]  # fmt: skip
    assert main([*args, "--stops", "on"]) == 1
    err = capsys.readouterr().err
    assert "fault: following error on joint shoulder at t = " in err
    assert main([*args, "--stops", "off", "--anti-windup", "off"]) == 0
    assert main([*args, "--stops", "maybe"]) == 2  # argparse: one line, exit 2


def test_a_deliberately_saturated_stretch_faults_in_one_line(capsys):
    # the Panda's full stretch, DLS with its limits off, torque limits halved: a real arm stops
    args = ["run", "--robot", "panda", "--trajectory", "singular", "--controller", "dls", "--limits", "off",
            "--plant", "mujoco", "--effort-scale", "0.5", "--duration", "4"]  # fmt: skip
    assert main(args) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("filtered-ik: error:")]
    assert len(err) == 1 and err[0].startswith("filtered-ik: error: fault: joint speed on joint panda_joint")
    assert main([*args[:-2], "--effort-scale", "0"]) == 2  # a torque limit must be positive
