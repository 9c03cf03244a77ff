"""End-to-end runs of the `filtered-ik` console script and its error paths."""

import csv
import shutil
import subprocess
import sys

import pytest

from filtered_ik.cli import main

EXE = shutil.which("filtered-ik")


def run_cli(*args, cwd=None):
    cmd = [EXE] if EXE else [sys.executable, "-m", "filtered_ik.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_run_paper_setup_writes_csv_and_plot(tmp_path):
    r = run_cli("run", "--robot", "zebra_zero", "--trajectory", "paper-2", "--controller",
                "filtered", "--csv", str(tmp_path / "o.csv"), "--plot", str(tmp_path / "o.png"))
    assert r.returncode == 0, r.stderr
    assert "final error" in r.stdout and "peak joint speed" in r.stdout
    with open(tmp_path / "o.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:9] == ["t", "q1", "q2", "q3", "dq1", "dq2", "dq3", "error", "manipulability"]
    assert len(rows) == 30002  # header + 30 s at 1 ms, both ends
    assert float(rows[1][2]) == pytest.approx(1.5707963, abs=1e-6)  # q(0) = [0, π/2, −π]
    assert float(rows[-1][7]) < 1e-4
    assert (tmp_path / "o.png").stat().st_size > 10_000


@pytest.mark.parametrize("args, needle", [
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
])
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


def test_paper_command_writes_everything(tmp_path):
    out = tmp_path / "res"
    r = run_cli("paper", "--out", str(out), "--no-html")
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    for k in (1, 2, 3):
        assert {f"trajectory_{k}.png", f"trajectory_{k}_filtered.csv",
                f"trajectory_{k}_dls.csv"} <= names
    table = (out / "summary.md").read_text()
    assert table.count("| filtered inverse |") == 3 and table.count("| DLS |") == 3
