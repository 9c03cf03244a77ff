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
    paths = run_benchmark(
        a.out, METHODS, SCENARIOS, jobs=a.jobs, variants=VARIANTS, with_map=False, reuse=a.reuse_suite
    )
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
