"""Benchmark results read back from disk, corrupted: ``filtered-ik benchmark --reuse DIR`` and
``scripts/benchmark_families.py --merge FILE`` / ``--report-only`` with generated damage to a
real result set (truncated, non-UTF-8, wrong types, huge numbers, NaN, wrong or repeated
columns, repeated rows, symbolic links, FIFOs, folders and missing files in place of files).
Each is refused with exit 2 and one line on stderr, no traceback and nothing written — never a
table made of rows that could not have come from a run. The sweep is stubbed: a refusal must
come before it."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

from filtered_ik.cli import main
from filtered_ik.experiments.benchmark import suite, sweep
from filtered_ik.experiments.benchmark.saved import RESULT_COLUMNS, TEXT_COLUMNS

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

ARGS = ["--methods", "dls", "--scenarios", "zebra_zero:approach", "--variants", "clean", "--no-map"]
FILES = ("table.parquet", "series.json", "run.json")
NUMBER_COLUMNS = [c for c in RESULT_COLUMNS if c not in TEXT_COLUMNS]


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A real result set of the benchmark ARGS run, and the stub sweep that gives its results."""
    specs = sweep.default_specs(["dls"], ["zebra_zero:approach"], with_map=False, variants=("clean",))
    results = sweep.run_sweep(specs)
    folder = tmp_path_factory.mktemp("good")
    sweep.write_results(results, folder, 1.0, {"commit": "0123456789ab"})
    return folder, (lambda *a, **k: results)


def _call(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return code, out, err


def _refused(code, out, err, prefix="filtered-ik"):
    assert "Traceback" not in err + out, err[-2000:]
    lines = [ln for ln in err.strip().splitlines() if ln.strip() and not ln.startswith(f"{prefix}: warning:")]
    lines = [ln for ln in lines if "compiling" not in ln]  # the one-time compile notice
    assert code == 2 and len(lines) == 1 and lines[0].startswith(prefix), (code, err)


# -- the damage ------------------------------------------------------------------------------------
def _file_damage(path: Path, how: str, k: int, elsewhere: Path) -> None:
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: k % len(data)])
    elif how == "non_utf8":
        i = k % len(data)
        path.write_bytes(data[:i] + b"\xff\xfe" + data[i:])
    elif how == "garbage":
        path.write_bytes(b"\xff" + np.random.default_rng(k).bytes(k % 4000))
    elif how == "missing":
        path.unlink()
    elif how == "folder":
        path.unlink()
        path.mkdir()
    elif how == "fifo":
        path.unlink()
        os.mkfifo(path)
    else:  # symbolic links: to a good copy, to /dev/zero, dangling
        target = {"link_copy": elsewhere, "link_zero": Path("/dev/zero"), "link_dangling": elsewhere / "nothing"}[
            how
        ]
        if how == "link_copy":
            (elsewhere / "copies").mkdir(exist_ok=True)
            target = elsewhere / "copies" / path.name
            shutil.copy(path, target)
        path.unlink()
        path.symlink_to(target)


TABLE_DAMAGE = st.one_of(
    st.tuples(st.just("drop"), st.sampled_from(RESULT_COLUMNS)),
    st.tuples(st.just("extra"), st.sampled_from(["junk", "Unnamed: 0", "0"])),
    st.tuples(st.just("text_in_number"), st.sampled_from(NUMBER_COLUMNS)),
    st.tuples(st.just("bool_in_number"), st.sampled_from(NUMBER_COLUMNS)),
    st.tuples(st.just("number_in_text"), st.sampled_from(sorted(TEXT_COLUMNS))),
    st.tuples(
        st.just("bad_number"),
        st.tuples(st.sampled_from(NUMBER_COLUMNS), st.sampled_from([-1.0, 1e308, -np.inf, -1e-9, np.inf])),
    ),
    st.tuples(st.just("nan_required"), st.sampled_from(["dt", "lam", "noise_rad", "completed", "run_s"])),
    st.tuples(st.just("empty_text"), st.sampled_from(["group", "method", "scenario", "variant", "status"])),
    st.tuples(
        st.just("cell"), st.sampled_from([("completed", 1.5), ("dt", 0.0), ("dt", 10.0), ("delay_ticks", 0.5)])
    ),
    st.tuples(st.just("rows"), st.sampled_from(["repeat", "none"])),
    st.tuples(st.just("long_text"), st.sampled_from(["method", "status"])),
)


def _table_damage(path: Path, damage) -> None:
    kind, arg = damage
    df = pd.read_parquet(path)
    if kind == "drop":
        df = df.drop(columns=[arg])
    elif kind == "extra":
        df[arg] = 1.0
    elif kind == "text_in_number":
        df[arg] = "12"
    elif kind == "bool_in_number":
        df[arg] = True
    elif kind == "number_in_text":
        df[arg] = 7
    elif kind == "bad_number":
        column, value = arg
        if value == np.inf and column == "recovery_s":
            value = -np.inf  # +inf is what a never-recovered run writes there
        df[column] = df[column].astype(float)
        df.loc[0, column] = value
    elif kind == "nan_required":
        df[arg] = np.nan
    elif kind == "empty_text":
        df[arg] = ""
    elif kind == "cell":
        column, value = arg
        df[column] = df[column].astype(float)
        df.loc[0, column] = value
    elif kind == "rows":
        df = pd.concat([df, df], ignore_index=True) if arg == "repeat" else df.iloc[:0]
    else:
        df[arg] = "x" * 5000
    df.to_parquet(path, index=False)


SERIES_DAMAGE = st.sampled_from(["list", "nan", "negative", "lengths", "key", "nested", "text"])


def _series_damage(path: Path, how: str) -> None:
    series = json.loads(path.read_text(encoding="utf-8"))
    key = next(iter(series))
    entry = series[key]
    if how == "list":
        series = list(series.values())
    elif how == "nan":
        entry["error"][0] = float("nan")
    elif how == "negative":
        entry["joint_speed"][-1] = -1.0
    elif how == "lengths":
        entry["t"] = entry["t"][:-1]
    elif how == "key":
        series = {"no pipes": entry}
    elif how == "nested":
        entry["t"] = [[0.0]] * len(entry["t"])
    else:
        entry["error"] = "0.1"
    path.write_text(json.dumps(series), encoding="utf-8")


# -- filtered-ik benchmark --reuse ---------------------------------------------------------------------
@pytest.mark.slow
def test_a_good_result_set_is_reused_as_is(good, tmp_path, capsys, monkeypatch):
    folder, _ = good
    monkeypatch.setattr(suite, "run_sweep", lambda *a, **k: pytest.fail("a reused row was run again"))
    code, _, err = _call(["benchmark", "--out", str(tmp_path / "out"), *ARGS, "--reuse", str(folder)], capsys)
    assert code == 0, err
    a, b = (pd.read_parquet(p / "table.parquet") for p in (folder, tmp_path / "out"))
    pd.testing.assert_frame_equal(a, b)
    assert "1 rows reused" in (tmp_path / "out" / "table.md").read_text(encoding="utf-8")


@fuzz(quick=20, long=400)
@given(
    damage=st.one_of(
        st.tuples(
            st.just("file"),
            st.sampled_from(FILES),
            st.sampled_from(
                [
                    "truncate",
                    "non_utf8",
                    "garbage",
                    "missing",
                    "folder",
                    "fifo",
                    "link_copy",
                    "link_zero",
                    "link_dangling",
                ]
            ),
            st.integers(0, 10**6),
        ),
        st.tuples(st.just("table"), TABLE_DAMAGE),
        st.tuples(st.just("series"), SERIES_DAMAGE),
        st.tuples(st.just("run"), st.sampled_from(["[1, 2]", '"text"', '{"commit": 7}', "null"])),
    )
)
@pytest.mark.slow
def test_damaged_results_are_refused_by_reuse_in_one_line(good, tmp_path_factory, capsys, monkeypatch, damage):
    folder, stub = good
    monkeypatch.setattr(suite, "run_sweep", stub)
    work = tmp_path_factory.mktemp("reuse")
    saved = work / "saved"
    shutil.copytree(folder, saved)
    kind = damage[0]
    if kind == "file":
        if damage[2] == "non_utf8" and damage[1] == "table.parquet":
            damage = ("file", "table.parquet", "garbage", damage[3])  # Parquet is binary: garbage instead
        _file_damage(saved / damage[1], damage[2], damage[3], work)
    elif kind == "table":
        _table_damage(saved / "table.parquet", damage[1])
    elif kind == "series":
        _series_damage(saved / "series.json", damage[1])
    else:
        (saved / "run.json").write_text(damage[1], encoding="utf-8")
    out = work / "out"
    code, stdout, err = _call(["benchmark", "--out", str(out), *ARGS, "--reuse", str(saved)], capsys)
    _refused(code, stdout, err)
    assert not (out / "table.md").exists()  # nothing written


def test_rerun_needs_reuse_and_names_a_method_of_the_run(good, tmp_path, capsys, monkeypatch):
    folder, stub = good
    monkeypatch.setattr(suite, "run_sweep", stub)
    for extra in (["--rerun", "dls"], ["--reuse", str(folder), "--rerun", "nope"]):
        _refused(*_call(["benchmark", "--out", str(tmp_path / "out"), *ARGS, *extra], capsys))


# -- scripts/benchmark_families.py --merge / --report-only -------------------------------------------------
def _families_script():
    root = Path(__file__).resolve().parents[2]
    sys.path.insert(0, str(root / "scripts"))
    spec = importlib.util.spec_from_file_location(
        "benchmark_families_fuzzed", root / "scripts" / "benchmark_families.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def families(good, tmp_path_factory):
    """A family results folder (table.csv, run.json) made from the good rows, and the script."""
    folder = tmp_path_factory.mktemp("families")
    df = pd.read_parquet(good[0] / "table.parquet")
    rows = []
    for seed in (0, 1):
        for method in ("filtered", "dls"):
            rows.append(df.iloc[0].to_dict() | {"group": "family", "method": method, "path_seed": seed})
    pd.DataFrame(rows).to_csv(folder / "table.csv", index=False)
    (folder / "run.json").write_text(json.dumps({"elapsed_s": 1.0, "commit": "abc", "runs": 4}), encoding="utf-8")
    return folder, _families_script()


def _run_script(script, argv, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["benchmark_families.py", *argv])
    code = script.main()
    out, err = capsys.readouterr()
    return code, out, err


def test_a_good_family_table_is_merged_and_rendered(families, tmp_path, monkeypatch, capsys):
    folder, script = families
    out = tmp_path / "out"
    shutil.copytree(folder, out)
    code, _, err = _run_script(
        script, ["--out", str(out), "--report-only", "--families", "ur5:wrist-pass"], monkeypatch, capsys
    )
    assert code == 0, err
    assert "Singularity benchmark" in (out / "table.md").read_text(encoding="utf-8")


CSV_DAMAGE = st.one_of(
    st.tuples(
        st.just("file"),
        st.sampled_from(
            ["truncate", "non_utf8", "garbage", "missing", "folder", "fifo", "link_copy", "link_zero"]
        ),
        st.integers(0, 10**6),
    ),
    st.tuples(
        st.just("cell"),
        st.sampled_from([*NUMBER_COLUMNS, "path_seed"]),
        st.sampled_from(["x", "1e400", "-5", "nan", "1e308", "[1]"]),
    ),
    st.tuples(st.just("header"), st.sampled_from(["drop", "junk", "repeat"]), st.sampled_from(RESULT_COLUMNS)),
    st.tuples(st.just("group"), st.sampled_from(["suite", "map", "", "famil y"]), st.just("")),
)


@pytest.mark.slow
@fuzz(quick=15, long=300)
@given(damage=CSV_DAMAGE, where=st.sampled_from(["merge", "report"]))
def test_damaged_family_tables_are_refused_by_merge_and_report_only(
    families, tmp_path_factory, monkeypatch, capsys, damage, where
):
    folder, script = families
    work = tmp_path_factory.mktemp("merge")
    out = work / "out"
    shutil.copytree(folder, out)
    target = out / "table.csv" if where == "report" else work / "previous.csv"
    if where == "merge":
        shutil.copy(folder / "table.csv", target)
    kind, a, b = damage
    if kind == "file":
        if a == "truncate" and b % 3 == 0:
            b = len(target.read_bytes()) // 2  # cut inside a row, not only at a line end
        _file_damage(target, a, b, work)
    elif kind == "cell":
        if b == "1e400" and a == "recovery_s":
            b = "-5"  # +inf is what a never-recovered run writes there
        df = pd.read_csv(target, keep_default_na=False, na_values=[""], dtype=str)
        df.loc[1, a] = b
        df.to_csv(target, index=False)
    elif kind == "header":
        lines = target.read_text(encoding="utf-8").splitlines()
        head = lines[0].split(",")
        i = head.index(b)
        if a == "drop":
            lines = [",".join(x for j, x in enumerate(ln.split(",")) if j != i) for ln in lines]
        elif a == "junk":
            lines = [lines[0] + ",junk", *(ln + ",1" for ln in lines[1:])]
        else:
            lines = [lines[0] + f",{b}", *(ln + ",1" for ln in lines[1:])]
        target.write_text("\n".join(lines) + "\n", encoding="utf-8")
    else:
        df = pd.read_csv(target, keep_default_na=False, na_values=[""])
        df.loc[0, "group"] = a
        df.to_csv(target, index=False)
    argv = ["--out", str(out), "--report-only", "--families", "ur5:wrist-pass"]
    if where == "merge":
        argv += ["--merge", str(target)]
    before = (
        (out / "table.csv").read_bytes()
        if (out / "table.csv").is_file() and not (out / "table.csv").is_symlink()
        else None
    )
    code, stdout, err = _run_script(script, argv, monkeypatch, capsys)
    _refused(code, stdout, err, prefix="benchmark_families")
    assert not (out / "table.md").exists()
    if before is not None:
        assert (out / "table.csv").read_bytes() == before  # the saved table was not rewritten
