#!/usr/bin/env python3
"""Many paths per scenario: the benchmark's seeded families, into docs/benchmark_families/.

    python scripts/benchmark_families.py [--out docs/benchmark_families] [--paths 30] [--first-seed 0] [--jobs 2]

Each family (``filtered_ik.experiments.benchmark.scenarios.DEFAULT_FAMILIES``: UR5 wrist pass,
Panda and Kinova stretch, Panda out of reach) is ``--paths`` seeded random paths (random start,
direction, speed, beyond-reach depth); every method of ``sweep.FAMILY_METHODS`` runs on the same
paths with sensor noise σ = 5e-4 rad on the ideal plant (q̇ = u, limits off), and the filtered
inverse twice more with other noise seeds, which measures the tie band. Writes table.csv and
table.md: per family and method the median and 90th percentile of the RMS tip error in the
reachable window and of the peak joint speed, and wins/ties/losses against the filtered inverse.
Other seeds (``--first-seed``) give other paths of the same families.
"""

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from filtered_ik.errors import FilteredIKError, InvalidParameterError  # noqa: E402
from filtered_ik.experiments.benchmark import report, scenarios, sweep  # noqa: E402
from filtered_ik.experiments.benchmark.saved import read_family_table, read_run_info  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


FAMILY_SEEDS = sweep.FAMILY_RESEEDS + 1


def merge_rows(df: Any, previous: Path, reseeded: bool) -> tuple[Any, str]:
    """``df`` plus the rows of ``previous`` (a table.csv of the same family paths) for the methods
    ``df`` lacks (and its re-seeds when this run made none), and the sentence that says so.
    Refuses a file that is not a family results table (checked as data,
    :func:`~filtered_ik.experiments.benchmark.saved.read_family_table`) and a table of other paths."""
    import pandas as pd

    old = read_family_table(previous)
    key = ["scenario", "path_seed"]
    new_paths = set(map(tuple, df[key].drop_duplicates().to_numpy().tolist()))
    old_paths = set(map(tuple, old[key].drop_duplicates().to_numpy().tolist()))
    if new_paths != old_paths:
        raise InvalidParameterError(f"{previous} holds other paths than this run; not merged")
    have = set(df.loc[df["group"] == "family", "method"])
    keep = old[(old["group"] == "family") & ~old["method"].isin(have)]
    if not reseeded:
        keep = pd.concat([keep, old[old["group"] == "reseed"]])
    kept = sorted(set(keep["method"]) | ({"filtered re-seeds"} if not reseeded else set()))
    if keep.empty:  # merged already
        return df, ""
    return pd.concat([df, keep], ignore_index=True), (
        f"Rows of {', '.join(kept)} merged from an earlier run of the same paths (`--merge {previous}`), "
        f"made by the code of commit {_commit(previous)}."
    )


def _commit(path: Path) -> str:
    """The git commit of the run that wrote ``path`` (its run.json's ``commit``), or 'unknown'."""
    import json

    run = path.parent / "run.json"
    try:
        info = json.loads(run.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return "unknown"
    commit = info.get("commit") if isinstance(info, dict) else None
    return commit[:40] if isinstance(commit, str) else "unknown"


def save(out: Path, df: Any, info: dict[str, Any]) -> None:
    """table.csv and run.json into ``out``."""
    import json

    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "table.csv", index=False)
    (out / "run.json").write_text(json.dumps(info, indent=2), encoding="utf-8")


def main() -> int:
    """Run (or re-render) the family sweep [exit status]: a refused input (a bad ``--merge`` or
    saved table, a bad family name) is one line on stderr and exit 2."""
    try:
        _main()
    except FilteredIKError as exc:
        print(f"benchmark_families: {exc}", file=sys.stderr)
        return 2
    return 0


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out", type=Path, default=Path("results/benchmark_families"), help="[results/benchmark_families]"
    )
    ap.add_argument("--paths", type=int, default=30)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--families", default=",".join(scenarios.DEFAULT_FAMILIES))
    ap.add_argument("--methods", default=",".join(sweep.FAMILY_METHODS))
    ap.add_argument(
        "--reseeds",
        type=int,
        default=sweep.FAMILY_RESEEDS,
        help=f"extra noise seeds of the filtered inverse per path, the tie band [{sweep.FAMILY_RESEEDS}]",
    )
    ap.add_argument(
        "--merge",
        type=Path,
        default=None,
        help="a table.csv of the same paths: keep its rows of the methods (and re-seeds) this run does not make",
    )
    ap.add_argument(
        "--report-only", action="store_true", help="re-render table.md from the saved table.csv (and --merge)"
    )
    a = ap.parse_args()
    families = a.families.split(",")
    for fam in families:
        scenarios.family(fam, a.paths, a.first_seed)  # bad names fail before the sweep
    if a.report_only:
        df = read_family_table(a.out / "table.csv")
        info = read_run_info(a.out / "run.json")
        elapsed, merged = info["elapsed_s"], str(info.get("merged", ""))
    else:
        commit = sweep.code_commit()  # the code that runs: HEAD now, not when the results are written
        start = time.perf_counter()
        tasks = [m for fam in families for m in scenarios.family(fam, a.paths, a.first_seed)]
        results = sweep.run_families_tasks(tasks, a.methods.split(","), jobs=a.jobs, reseeds=a.reseeds)
        elapsed = time.perf_counter() - start
        df = sweep.tidy(results)
        merged = ""
        info = sweep.machine() | {"runs": len(df), "elapsed_s": elapsed}
        info |= {"paths": a.paths, "first_seed": a.first_seed, "commit": commit}
    if a.merge is not None:
        if not a.merge.exists() and not a.merge.is_symlink():  # keep this run's rows; merge later
            if not a.report_only:
                save(a.out, df, info | {"merged": ""})
            raise InvalidParameterError(
                f"--merge {a.merge} does not exist; this run's rows are in {a.out} "
                "(merge them later with --report-only --merge FILE)"
            )
        df, note = merge_rows(df, a.merge, bool((df["group"] == "reseed").any()))
        merged = note or merged
    if not a.report_only or a.merge is not None:
        save(a.out, df, info | {"merged": merged})
    runs = int(info.get("runs", len(df)))
    info = sweep.machine()
    lines = [
        "# Singularity benchmark: families of seeded paths",
        "",
        f"Generated by `python scripts/benchmark_families.py --paths {a.paths} --first-seed {a.first_seed} "
        f"--families {a.families} --methods {a.methods}` "
        f"({runs} runs in {elapsed:.0f} s on {info['machine']}, {info['cores']} cores; "
        f"Python {info['python']}, numpy {info['numpy']}, Pinocchio {info['pinocchio']}; "
        f"filtered inverse: {info['filtered_code_path']})." + (f" {merged}" if merged else ""),
        "",
        "Settings: ideal plant q̇ = u, sensor noise N(0, (5e-4 rad)²), every method's joint limits off, dt = 1 ms, "
        "λ = 5 1/s, each method at its source's defaults. A run that stopped counts as +∞. Tie band: the 90th "
        "percentile over the family's paths of the filtered inverse's relative spread (max − min)/median across "
        f"{FAMILY_SEEDS} noise seeds; two methods tie on a path when they differ by less than it.",
        "",
        "## RMS tip error in the reachable window [mm]",
        "",
        *report.family_table(df, "rms_error_m", 1e3),
        "",
        "## Peak joint speed [rad/s]",
        "",
        *report.family_table(df, "peak_joint_speed", 1.0),
    ]
    (a.out / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
