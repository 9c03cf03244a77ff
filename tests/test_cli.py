"""End-to-end runs of the `filtered-ik` console script and its error paths."""

import csv
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from filtered_ik.cli import main

EXE = shutil.which("filtered-ik")


def run_cli(*args, cwd=None):
    cmd = [EXE] if EXE else [sys.executable, "-m", "filtered_ik.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_run_paper_setup_writes_csv_and_plot(tmp_path):
    r = run_cli(
        "run",
        "--robot",
        "zebra_zero",
        "--trajectory",
        "paper-2",
        "--controller",
        "filtered",
        "--csv",
        str(tmp_path / "o.csv"),
        "--plot",
        str(tmp_path / "o.png"),
    )
    assert r.returncode == 0, r.stderr
    assert "final error" in r.stdout and "peak joint speed" in r.stdout
    with open(tmp_path / "o.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:9] == ["t", "q1", "q2", "q3", "dq1", "dq2", "dq3", "error", "manipulability"]
    assert len(rows) == 30002  # header + 30 s at 1 ms, both ends
    assert float(rows[1][2]) == pytest.approx(math.pi / 2, rel=1e-9)  # q(0) = [0, π/2, −π]; %.10g
    assert float(rows[-1][7]) < 1e-4
    assert (tmp_path / "o.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--robot", "nosuch"], "Available: zebra_zero"),
        (["--trajectory", "paper-9"], "Valid: paper-1"),
        (["--controller", "magic"], "Valid: filtered, dls, pinv"),
        (["--dt", "0"], "dt"),
        (["--dt", "-0.001"], "dt"),
        (["--gamma", "-1"], "gamma"),
        (["--lam", "0"], "lam"),
        (["--alpha0", "0", "--controller", "dls"], "alpha0"),
        (["--w0", "-1", "--controller", "dls"], "w0"),
        (["--urdf", "/nonexistent/arm.urdf"], "not found"),
        (["--duration", "0"], "duration"),
        (["--dt", "abc"], "invalid float"),
    ],
)
@pytest.mark.slow
def test_bad_arguments_give_one_line_and_nonzero_exit(args, needle, tmp_path):
    code = None
    try:
        code = main(["run", "--duration", "0.01", *args])
    except SystemExit as exc:  # argparse errors
        code = exc.code
    assert code not in (0, None)
    r = run_cli("run", "--duration", "0.01", *args)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert needle in lines[0] and "Traceback" not in r.stderr


@pytest.mark.slow
def test_paper_command_writes_everything(tmp_path):
    out = tmp_path / "res"
    r = run_cli("paper", "--out", str(out), "--no-html")
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    for k in (1, 2, 3):
        assert {f"trajectory_{k}.png", f"trajectory_{k}_filtered.csv", f"trajectory_{k}_dls.csv"} <= names
    table = (out / "summary.md").read_text()
    assert table.count("| filtered inverse |") == 3 and table.count("| DLS |") == 3


@pytest.mark.slow
def test_run_panda_pose_circle_columns(tmp_path):
    out = tmp_path / "p.csv"
    r = run_cli(
        "run",
        "--robot",
        "panda",
        "--task",
        "pose",
        "--trajectory",
        "circle",
        "--radius",
        "0.1",
        "--duration",
        "3",
        "--controller",
        "dls",
        "--csv",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    with open(out) as fh:
        header = next(csv.reader(fh))
    for col in (
        "t",
        "q7",
        "dq7",
        "error",
        "manipulability",
        "p_x",
        "p_y",
        "p_z",
        "pd_x",
        "pd_y",
        "pd_z",
        "rot_error",
        "position_limited",
        "velocity_limited",
    ):
        assert col in header
    assert "final rot. error" in r.stdout


@pytest.mark.slow
def test_run_urdf_with_tip_q0_and_limits(tmp_path):
    from filtered_ik.robot.bundled import BUNDLED_ARMS, bundled_urdf_path

    urdf = bundled_urdf_path(BUNDLED_ARMS["panda"])
    r = run_cli(
        "run",
        "--urdf",
        str(urdf),
        "--tip",
        "panda_link8",
        "--trajectory",
        "line",
        "--duration",
        "1",
        "--q0",
        "0,-0.785,0,-2.356,0,1.571,0.785",
        "--limits",
        "on",
    )
    assert r.returncode == 0, r.stderr
    assert "panda / filtered / line" in r.stdout


@pytest.mark.slow
def test_out_of_workspace_run_reports_where_tracking_was_lost():
    r = run_cli("run", "--trajectory", "paper-3", "--duration", "20")
    assert r.returncode == 0, r.stderr
    assert "tracking lost" in r.stdout and "6.08" in r.stdout


@pytest.mark.slow
def test_robots_lists_bundled_arms():
    r = run_cli("robots")
    assert r.returncode == 0
    for name, dof in (("zebra_zero", 3), ("panda", 7), ("ur5", 6), ("kinova", 6)):
        line = next(ln for ln in r.stdout.splitlines() if ln.startswith(name))
        assert f" {dof} " in line


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--robot", "panda", "--tip", "nope"], "Valid frames:"),
        (["--robot", "panda", "--q0", "0.1,0.2"], "shape (7,)"),
        (["--robot", "panda", "--q0", "0,0,0,0,0,0,0"], "panda_joint4 = 0 not in"),
        (["--q0", "0,nan,0"], "finite"),
        (["--q0", "a,b,c"], "comma-separated numbers"),
        (["--task", "wrench"], "Valid: position, pose"),
        (["--limits", "maybe"], "on or off"),
        (["--trajectory", "missing.csv"], "not found"),
        (["--radius", "-1", "--trajectory", "circle"], "radius"),
        (["--csv", "/nonexistent/dir/x.csv"], "does not exist"),
    ],
)
@pytest.mark.slow
def test_any_arm_bad_input(args, needle):
    r = run_cli("run", "--duration", "0.01", *args)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


@pytest.mark.slow
def test_ctrl_c_saves_partial_log_and_exits_130(tmp_path):
    import signal
    import time

    import numpy as np

    from filtered_ik.sim.io import load_npz

    cmd = [EXE] if EXE else [sys.executable, "-m", "filtered_ik.cli"]
    proc = subprocess.Popen(
        [
            *cmd,
            "run",
            "--trajectory",
            "paper-2",
            "--duration",
            "600",
            "--csv",
            str(tmp_path / "o.csv"),
            "--npz",
            str(tmp_path / "o.npz"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started = proc.stdout.readline()  # printed just before the run starts
    assert started.startswith("simulating zebra_zero / filtered / paper-2: 600 s"), started
    time.sleep(2.0)  # trajectory sampling (0.1 s), then stepping
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    said = [ln for ln in err.strip().splitlines() if "warning:" not in ln]  # (paper-2 past 30 s leaves the reach)
    assert "partial log saved" in err and len(said) == 1
    text = (tmp_path / "o.csv").read_text()
    assert text.rstrip().splitlines()[-1].startswith("# partial: interrupted at t = ")
    log = load_npz(tmp_path / "o.npz")
    assert log.partial and 100 < len(log) < 600_001 and np.isfinite(log.q).all()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_negative_option_values_parse_with_a_space_or_an_equals_sign():
    from filtered_ik.cli import build_parser, join_negative_values, value_options

    parser = build_parser()
    opts = value_options(parser)
    for argv in (
        ["run", "--q0", "-1,1.5,-3", "--center", "-0.1,0,0.2", "--end", "-.5,0,0"],
        ["run", "--q0=-1,1.5,-3", "--center=-0.1,0,0.2", "--end=-.5,0,0"],
    ):
        args = parser.parse_args(join_negative_values(argv, opts))
        assert args.q0 == [-1.0, 1.5, -3.0] and args.center == [-0.1, 0.0, 0.2] and args.end == [-0.5, 0, 0]
    # a flag followed by something negative-looking is not joined
    assert join_negative_values(["run", "--view", "-1"], opts) == ["run", "--view", "-1"]
    # a negative gain reaches the range check (not "expected one argument")
    assert join_negative_values(["run", "--gamma", "-1e3"], opts) == ["run", "--gamma=-1e3"]


@pytest.mark.slow
def test_run_with_negative_q0_end_to_end(tmp_path):
    r = run_cli("run", "--q0", "-0.2,1.5,-3", "--duration", "0.05", "--csv", str(tmp_path / "n.csv"))
    assert r.returncode == 0, r.stderr
    first = (tmp_path / "n.csv").read_text().splitlines()[1].split(",")
    assert float(first[1]) == pytest.approx(-0.2)


def test_version_and_help_have_no_raw_rst_and_show_examples_and_defaults(capsys):
    from filtered_ik import __version__

    assert main(["--version"]) == 0  # argparse's exits are return codes of main()
    assert capsys.readouterr().out.strip() == f"filtered-ik {__version__}"
    assert main(["run", "--help"]) == 0
    text = capsys.readouterr().out
    assert "``" not in text and "examples:" in text and "filtered-ik run --q0 -0.5" in text
    flat = " ".join(text.split())
    assert "[composite]" in flat and "[exact]" in flat and "[the arm's default q0" in flat


@pytest.mark.slow
def test_compare_same_controller_twice_with_per_run_gains(tmp_path):
    from filtered_ik.sim.io import load_npz  # noqa: F401 (labels are checked on the printed summary)

    r = run_cli(
        "compare", "--controllers", "filtered,filtered:gamma=1e3,filtered", "--duration", "0.2",
        "--trajectory", "paper-1", "--plot", str(tmp_path / "c.png"),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    heads = [line for line in r.stdout.splitlines() if line.startswith("zebra_zero / ")]
    assert [h.split(" / ")[1] for h in heads] == ["filtered", "filtered (gamma=1e3)", "filtered #2"]
    finals = [float(line.split()[2]) for line in r.stdout.splitlines() if line.strip().startswith("final error")]
    assert finals[0] == finals[2] != finals[1]  # the gain really changed the second run


def test_compare_labels_and_config_reach_meta():
    import argparse

    from filtered_ik.cli import _simulate_runs, build_parser

    args = build_parser().parse_args(
        ["compare", "--controllers", "dls:alpha0=0.01,filtered:law=right", "--duration", "0.01"]
    )
    assert isinstance(args, argparse.Namespace)
    _, logs = _simulate_runs(args, args.controllers.split(","))
    assert [lg.meta["label"] for lg in logs] == ["dls (alpha0=0.01)", "filtered (law=right)"]
    assert logs[0].meta["config"]["alpha0"] == 0.01 and logs[1].meta["config"]["law"] == "right"


@pytest.mark.slow
def test_log_every_decimates_the_csv(tmp_path):
    r = run_cli("run", "--duration", "1", "--log-every", "10", "--csv", str(tmp_path / "d.csv"))
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "d.csv").read_text().splitlines()
    assert len(rows) == 1 + 101 and rows[2].startswith("0.010000,")


def test_progress_goes_to_stderr_for_long_runs(capsys, monkeypatch):
    import filtered_ik.cli as cli

    monkeypatch.setattr(cli._Progress, "__init__", lambda self, label, dt, quiet=0.0: _init(self, label, dt))

    def _init(self, label, dt):
        self.label, self.dt, self.quiet = label, dt, 0.0
        self.t0 = self.last = -1e9  # as if the run had been going for a long time
        self.tty, self.shown = False, False

    assert main(["run", "--duration", "0.05"]) == 0
    err = capsys.readouterr().err
    assert "filtered: 100.0% (0.05 of 0.05 s simulated" in err


def test_broken_pipe_ends_quietly(capsys, monkeypatch):
    class Closed:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["robots"]) == 141
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_broken_pipe_through_a_real_pipe():
    cmd = " ".join([EXE] if EXE else [sys.executable, "-m", "filtered_ik.cli"])
    r = subprocess.run(f"{cmd} robots | head -1", shell=True, capture_output=True, text=True, timeout=120)
    assert r.stdout.startswith("name") and "Traceback" not in r.stderr and r.stderr == ""


@pytest.mark.slow
def test_ctrl_c_during_paper_is_one_line_and_130(tmp_path):
    import signal
    import time

    cmd = [EXE] if EXE else [sys.executable, "-m", "filtered_ik.cli"]
    proc = subprocess.Popen(
        [*cmd, "paper", "--out", str(tmp_path / "res"), "--dt", "1e-4", "--no-html"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # wait for the pool's workers (a fixed 4 s sleep sent the signal while the workers were still
    # being forked on a loaded machine), then let them simulate (300 000 steps each)
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and children.exists() and not children.read_text().split():
        time.sleep(0.1)
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["filtered-ik: interrupted"], err


def test_options_joined_by_a_comma_are_refused_with_the_colon_form(capsys):
    """NAME:a=1,b=2 used to hand '1,b=2' to the constructor as text (a user's class got a
    string for its gain); options are separated by ':' and the refusal says so."""
    from tests.cli_helpers import cli, one_line_error

    common = ["run", "--robot", "panda", "--trajectory", "circle", "--duration", "0.01"]
    for extra in (["--limit", "position:margin=0.05,gain=0.5"], ["--controller", "dls:alpha0=0.01,w0=1e-3"]):
        assert cli([*common, *extra]) == 2
        assert "separated by ':'" in one_line_error(capsys)


def test_a_user_controller_refusing_a_value_is_one_line(tmp_path, monkeypatch, capsys):
    """A user's class (pkg.module.Class) that raises its own ValueError on a bad gain: exit 2 and
    one line naming the controller, not a traceback."""
    from tests.cli_helpers import cli, one_line_error

    (tmp_path / "judge_ctrl.py").write_text(
        "import numpy as np\n"
        "from filtered_ik.controllers.base import Controller\n"
        "class Picky(Controller):\n"
        "    name = 'picky'\n"
        "    def __init__(self, robot, dt=1e-3, *, mu=1e-3, **kw):\n"
        "        super().__init__(robot, dt, **kw)\n"
        "        if mu <= 0:\n"
        "            raise ValueError('mu must be > 0')\n"
        "        self.mu = mu\n"
        "    def _inverse_and_command(self, K, v):\n"
        "        X = np.linalg.pinv(K)\n"
        "        return X @ v, X, 1.0\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["run", "--robot", "panda", "--trajectory", "circle", "--duration", "0.01"]
    assert cli([*argv, "--controller", "judge_ctrl.Picky:mu=-1"]) == 2
    line = one_line_error(capsys)
    assert "judge_ctrl.Picky" in line and "mu must be > 0" in line
    assert cli([*argv, "--controller", "judge_ctrl.Picky:mu=0.01"]) == 0


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the swallowed interrupt
def test_an_interrupt_python_swallowed_still_ends_with_130(monkeypatch, capsys):
    """A Ctrl-C raised inside a finalizer is only printed by Python ("Exception ignored") and the
    run goes on; the command must still end as interrupted, not with status 0."""
    import gc
    import os
    import signal

    from filtered_ik import cli as cli_module

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)  # delivered while Python runs this finalizer
            for _ in range(1000):  # the handler runs between these bytecodes, in the finalizer
                pass

    def robots_with_a_swallowed_interrupt(args):
        Finalized()
        gc.collect()
        return 0

    monkeypatch.setitem(cli_module.COMMANDS, "robots", robots_with_a_swallowed_interrupt)
    assert cli_module.main(["robots"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "filtered-ik: interrupted"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
