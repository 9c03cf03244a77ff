#!/usr/bin/env python3
"""The singularity benchmark on the MuJoCo physics plant: the README's "On the physics plant" table.

    python scripts/benchmark_physics.py [--out docs/benchmark_physics] [--jobs 2]

Runs the paper's methods and the deployed peers (filtered, DLS, pinv, SDLS, Pink, MoveIt Servo's
scaling, mink, Drake) on the stretch, wrist and elbow scenarios: clean on the ideal plant
(q̇ = u, limits off), and on the MuJoCo physics plant (servo with anti-windup and safety stops)
with every method at its real-arm defaults (limits on), and with every method's limits off
(``physics-nolimits``), through
``filtered_ik.experiments.benchmark.suite.run_benchmark``; writes the results folder (table.md
has the faults table) and prints the RMS-error, measured-speed and faults tables.
"""

import argparse
from pathlib import Path

from filtered_ik.experiments.benchmark.suite import run_benchmark

METHODS = ("filtered", "dls", "pinv", "sdls", "pink", "servo-scaling", "mink", "drake")
SCENARIOS = ("panda:stretch", "kinova:stretch", "ur5:wrist-pass", "ur5:elbow-pass")
VARIANTS = ("clean", "physics", "physics-nolimits")  # (physics-noise/-delay: in the default suite)

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "benchmark_physics"))
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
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
