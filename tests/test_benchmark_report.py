"""Reports: table.md (best in bold, failures, escaping), figures, and the CLI end to end."""

import math

import pandas as pd
import pytest

from filtered_ik.cli import main
from filtered_ik.experiments.benchmark import report


def _df():
    rows = []
    for m, e, status in (("filtered", 1e-3, "ok"), ("dls", 2e-3, "ok"), ("pinv", math.nan, "diverged at t = 1 s")):
        rows.append(
            {
                "group": "suite",
                "method": m,
                "scenario": "a|b:paper-2",
                "variant": "clean",
                "rms_error_m": e,
                "status": status,
            }
        )
    return pd.DataFrame(rows)


def test_best_is_bold_failures_marked_and_text_escaped():
    lines = report.metric_table(_df(), "rms_error_m", 1e3, "{:.3g}", ("clean",))
    assert lines[0].startswith("| scenario | variant | filtered inverse | DLS | pseudoinverse |")
    assert lines[2] == "| a\\|b:paper-2 | clean | **1** | 2 | fail |"


@pytest.mark.slow
def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(
        [
            "benchmark",
            "--out",
            str(out),
            "--methods",
            "dls,nf",
            "--scenarios",
            "zebra_zero:approach",
            "--variants",
            "clean",
            "--no-map",
        ]
    )
    assert code == 0
    table = (out / "table.md").read_text()
    assert "zebra_zero:approach" in table and "numerical filtering" in table
    df = pd.read_parquet(out / "table.parquet")
    assert list(df["method"]) == ["dls", "nf"] and (df["status"] == "ok").all()
    assert pd.read_csv(out / "table.csv").shape == df.shape
    assert (out / "plots" / "zebra_zero_approach.png").stat().st_size > 1000


def test_cli_bad_input_exits_2(tmp_path, capsys):
    assert main(["benchmark", "--out", str(tmp_path), "--scenarios", "ur5:nope"]) == 2
    assert "unknown scenario kind" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["benchmark", "--out", str(f), "--methods", "dls", "--scenarios", "ur5:wrist-pass"]) == 2
