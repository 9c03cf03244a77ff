#!/usr/bin/env python3
"""The singularity benchmark on the MuJoCo physics plant: the "On the physics plant" tables of docs/benchmark.md.

    python scripts/benchmark_physics.py [--out results/benchmark_physics] [--jobs 2] [--page PAGE]
       [--reuse-suite docs/benchmark]
       (the docs' tables: --out docs/benchmark_physics --page docs/benchmark.md)

Runs the paper's methods and the deployed peers (filtered, DLS, pinv, SDLS, Pink, MoveIt Servo's
scaling, mink, Drake) on the stretch, wrist and elbow scenarios: clean on the ideal plant
(q̇ = u, limits off), and on the MuJoCo physics plant (servo with anti-windup and safety stops)
with every method at its real-arm defaults (limits on), and with every method's limits off
(``physics-nolimits``), through
``filtered_ik.experiments.benchmark.suite.run_benchmark``; writes the results folder (table.md
has the faults table), prints the RMS-error, measured-speed and faults tables, and puts them
between the ``benchmark-physics`` markers of ``--page`` when one is given (nothing in the source
tree is written by default).
"""

import argparse
import sys
from pathlib import Path

from doc_blocks import DOCS, MissingBlockError, replace_block

from filtered_ik.experiments.benchmark.suite import run_benchmark

METHODS = ("filtered", "dls", "pinv", "sdls", "pink", "servo-scaling", "mink", "drake")
SCENARIOS = ("panda:stretch", "kinova:stretch", "ur5:wrist-pass", "ur5:elbow-pass")
VARIANTS = ("clean", "physics", "physics-nolimits")  # (physics-noise/-delay: in the default suite)


def run_reusing(out: Path, suite: Path, jobs: int) -> dict[str, Path]:
    """The physics run with its ``clean`` and ``physics`` rows taken from the default suite's
    results in ``suite`` (the same specs: the same rows, bit for bit; only ``physics-nolimits`` is
    run), written to ``out`` as :func:`run_benchmark` would, run.json naming what was reused."""
    import json
    import time

    import pandas as pd

    from filtered_ik.experiments.benchmark.suite import write_report
    from filtered_ik.experiments.benchmark.sweep import RunResult, default_specs, run_sweep, write_results

    df = pd.read_parquet(suite / "table.parquet")
    series = json.loads((suite / "series.json").read_text(encoding="utf-8"))
    src = json.loads((suite / "run.json").read_text(encoding="utf-8"))
    rows = {(r["method"], r["scenario"], r["variant"]): r for r in df[df["group"] == "suite"].to_dict("records")}
    specs = default_specs(METHODS, SCENARIOS, variants=VARIANTS, with_map=False)
    todo = [sp for sp in specs if (sp.method, sp.scenario, sp.variant) not in rows]
    start = time.perf_counter()
    fresh = iter(run_sweep(todo, jobs=jobs))
    elapsed = time.perf_counter() - start
    results = []
    for sp in specs:
        key = (sp.method, sp.scenario, sp.variant)
        if key in rows:
            results.append(RunResult(rows[key], series.get(f"{sp.scenario}|{sp.method}|{sp.variant}")))
        else:
            results.append(next(fresh))
    out.mkdir(parents=True, exist_ok=True)
    paths = write_results(results, out, elapsed)
    info = json.loads(paths["run"].read_text(encoding="utf-8"))
    info["reused"] = (
        f"{len(specs) - len(todo)} rows (clean, physics) from the default suite's {suite.name}/ "
        f"(commit {src.get('commit', 'unknown')}); {len(todo)} runs made here in {elapsed:.0f} s"
    )
    paths["run"].write_text(json.dumps(info, indent=2), encoding="utf-8")
    return paths | write_report(out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/benchmark_physics", help="output folder [results/benchmark_physics]")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--page", type=Path, default=None, help=f"page with the markers, e.g. {DOCS / 'benchmark.md'}")
    ap.add_argument("--no-page", action="store_true", help="print the tables only (the default without --page)")
    ap.add_argument(
        "--reuse-suite",
        type=Path,
        default=None,
        help="take the clean and physics rows from this default-suite folder (e.g. docs/benchmark) instead of "
        "running them again",
    )
    a = ap.parse_args()
    if a.reuse_suite is not None:
        paths = run_reusing(Path(a.out), a.reuse_suite, a.jobs)
    else:
        paths = run_benchmark(a.out, METHODS, SCENARIOS, jobs=a.jobs, variants=VARIANTS, with_map=False)
    text = paths["table"].read_text(encoding="utf-8")
    keep = [text.split("\n\n")[1]]  # the machine / code-path line
    for title in (
        "## RMS tip error in the reachable window [mm]",
        "## Peak joint speed [rad/s] (physics: the arm's, measured)",
        "## Faults: runs a safety stop of the physics plant ended",
    ):
        block = text[text.index(title) :].split("\n\n")
        keep.append("#### " + title[3:] + "\n\n" + block[1])
    print("\n\n".join(keep))
    if a.page is not None and not a.no_page:
        try:
            replace_block(a.page, "benchmark-physics", "\n\n".join(keep))
        except MissingBlockError as exc:
            print(f"benchmark_physics: {exc}", file=sys.stderr)
            sys.exit(1)
        print(f"updated {a.page}")
