"""Seeded path families: reproducible, distinct, through the singular region; the tie band and the
win/tie/loss count against the filtered inverse."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from filtered_ik.errors import InvalidParameterError
from filtered_ik.experiments.benchmark import report, scenarios
from filtered_ik.experiments.benchmark.sweep import RunSpec, run_family_path


@pytest.mark.slow
def test_a_family_is_reproducible_and_its_paths_differ():
    members = scenarios.family("ur5:wrist-pass", 3)
    assert [dict(p)["seed"] for _, p in members] == [0.0, 1.0, 2.0]
    a = scenarios.build(*members[0][:1], None, members[0][1])
    again = scenarios.build.__wrapped__(members[0][0], None, members[0][1])  # rebuilt, not cached
    t = np.linspace(0.0, a.duration, 7)
    np.testing.assert_array_equal(a.trajectory.position(t), again.trajectory.position(t))
    b = scenarios.build(members[1][0], None, members[1][1])
    assert not np.allclose(a.trajectory.position(t), b.trajectory.position(t))
    hand = scenarios.build("ur5:wrist-pass")
    assert not np.allclose(hand.trajectory.position(t), a.trajectory.position(t))
    assert scenarios.family("panda:stretch", 2, first_seed=40)[1][1] == (("seed", 41.0),)


@pytest.mark.slow
def test_a_seeded_pass_goes_through_the_singularity():
    sc = scenarios.build("ur5:wrist-pass", None, (("seed", 5.0),))
    robot = sc.robot
    # the sweep passes through the singular pose T_s: the arm's σ_min there is ~0 (IK of the
    # pose at the sweep's centre, s = 0 at t = period/4)
    period = sc.duration / 1.5
    p_mid = sc.trajectory.position(period / 4)
    R_mid = sc.trajectory.orientation(period / 4)
    q, ep, er = scenarios.solve_ik(robot, "pose", sc.q0, p_mid, R_mid)
    assert ep < 1e-6 and er < 1e-6
    assert np.linalg.svd(robot.jacobian(q, "pose"), compute_uv=False)[-1] < 1e-3


@pytest.mark.slow
def test_a_seeded_stretch_reaches_beyond_the_arm():
    for k in range(3):
        sc = scenarios.build("kinova:stretch", None, (("seed", float(k)),))
        ok = sc.oracle_reachable
        assert ok[0] and not ok.all()  # starts reachable, leaves the workspace, comes back
        assert ok[-1]


def test_seed_on_a_kind_without_family_and_reseed_change_only_the_noise():
    with pytest.raises(InvalidParameterError, match="no seeded family"):
        scenarios.build("ur5:approach", None, (("seed", 1.0),))
    with pytest.raises(InvalidParameterError):
        scenarios.family("ur5:approach", 3)
    with pytest.raises(InvalidParameterError):
        scenarios.family("ur5:wrist-pass", 0)
    p = (("seed", 1.0),)
    a = scenarios.build("ur5:wrist-pass", None, p)
    b = scenarios.build("ur5:wrist-pass", None, (*p, ("reseed", 1.0)))
    np.testing.assert_array_equal(a.trajectory.position(np.arange(5.0)), b.trajectory.position(np.arange(5.0)))
    assert (
        RunSpec("dls", "ur5:wrist-pass", "noise", scenario_params=p).seed
        != RunSpec("dls", "ur5:wrist-pass", "noise", scenario_params=(*p, ("reseed", 1.0))).seed
    )


@pytest.mark.slow
def test_family_path_runs_every_method_on_the_same_path():
    params = (("seed", 2.0), ("cycles", 0.25))
    rows = [r.row for r in run_family_path("ur5:wrist-pass", params, ("filtered", "dls"), "noise", reseeds=2)]
    assert [(r["method"], r["group"]) for r in rows] == [
        ("filtered", "family"),
        ("dls", "family"),
        ("filtered", "reseed"),
        ("filtered", "reseed"),
    ]
    assert {r["path_seed"] for r in rows} == {2.0}
    assert rows[0]["seed"] == rows[1]["seed"] != rows[2]["seed"]  # common noise; re-seeds differ
    assert rows[0]["rms_error_m"] != rows[2]["rms_error_m"]


def _family_df():
    rows = []
    for seed, (f, fr1, fr2, d, p) in enumerate(
        [(1.0, 1.05, 0.95, 0.5, 1.02), (2.0, 2.1, 1.9, 3.0, math.nan), (1.0, 1.0, 1.1, 1.04, 5.0)]
    ):
        for method, value, group in (
            ("filtered", f, "family"),
            ("filtered", fr1, "reseed"),
            ("filtered", fr2, "reseed"),
            ("dls", d, "family"),
            ("pinv", p, "family"),
        ):
            status = "ok" if math.isfinite(value) else "stopped"
            rows.append(
                {
                    "group": group,
                    "scenario": "ur5:wrist-pass",
                    "method": method,
                    "path_seed": float(seed),
                    "rms_error_m": value / 1e3,
                    "status": status,
                }
            )
    return pd.DataFrame(rows)


def test_tie_band_and_wins_ties_losses():
    df = _family_df()
    # spreads per path: 0.1/1 = 0.1, 0.2/2 = 0.1, 0.1/1.0 = 0.1 → the 90th percentile 0.1
    assert report.tie_band(df, "ur5:wrist-pass") == pytest.approx(0.1)
    lines = report.family_table(df)
    dls = next(line for line in lines if "| DLS |" in line)
    pinv = next(line for line in lines if "| pseudoinverse |" in line)
    # DLS: 0.5 vs 1 (win), 3 vs 2 (loss), 1.04 vs 1 (tie: 4 % < 10 %)
    assert dls.endswith("| 1 / 1 / 1 |") and "| 10 % |" in dls
    # pinv: 1.02 vs 1 (tie), stopped = +inf vs 2 (loss), 5 vs 1 (loss); its p90 is +inf
    assert pinv.endswith("| 0 / 1 / 2 |") and "| inf |" in pinv


def _families_script():
    import importlib.util
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / "scripts"))
    spec = importlib.util.spec_from_file_location(
        "benchmark_families_script", root / "scripts" / "benchmark_families.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_merge_keeps_only_missing_methods_of_the_same_paths_and_refuses_other_paths(tmp_path):
    """--merge reads a table someone else made (threat model: data only): it adds the methods this
    run lacks, on the same paths, says so, and refuses a table of other paths."""
    pd = pytest.importorskip("pandas")
    from filtered_ik.errors import InvalidParameterError
    from filtered_ik.experiments.benchmark.saved import RESULT_COLUMNS, TEXT_COLUMNS

    script = _families_script()
    # a complete row (the merged file is checked as a results table: every column, typed)
    base = {c: ("x" if c in TEXT_COLUMNS else 1.0) for c in RESULT_COLUMNS} | {"dt": 1e-3, "completed": 1.0}
    rows = lambda methods, seeds: pd.DataFrame(  # noqa: E731
        [
            base | {"group": "family", "method": m, "scenario": "ur5:wrist-pass", "path_seed": s}
            for m in methods
            for s in seeds
        ]
    )
    previous = tmp_path / "table.csv"
    rows(["filtered", "dls"], [0, 1]).to_csv(previous, index=False)
    merged, sentence = script.merge_rows(rows(["filtered"], [0, 1]), previous, reseeded=True)
    assert sorted(set(merged["method"])) == ["dls", "filtered"] and len(merged) == 4
    assert "dls" in sentence and "--merge" in sentence
    with pytest.raises(InvalidParameterError, match="other paths"):
        script.merge_rows(rows(["filtered"], [0, 2]), previous, reseeded=True)
