#!/usr/bin/env python3
"""The singularity benchmark on the MuJoCo physics plant: the README's "On the physics plant" table.

    python scripts/benchmark_physics.py [--out results/benchmark_physics] [--jobs 2]
       (the README's table: --out docs/benchmark_physics)

Runs filtered, DLS, pinv, SDLS and Pink on the stretch and wrist scenarios, clean (q̇ = u)
and on the physics plant (``--variants clean,physics``, what ``filtered-ik benchmark`` runs),
through ``filtered_ik.experiments.benchmark.suite.run_benchmark``, writes the results folder,
and prints the RMS-error and peak-speed tables with the machine and the code path.
"""

import argparse

from filtered_ik.experiments.benchmark.suite import run_benchmark

METHODS = ("filtered", "dls", "pinv", "sdls", "pink")
SCENARIOS = ("panda:stretch", "kinova:stretch", "ur5:wrist-pass")

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/benchmark_physics", help="output folder [results/benchmark_physics]")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    paths = run_benchmark(a.out, METHODS, SCENARIOS, jobs=a.jobs, variants=("clean", "physics"), with_map=False)
    text = paths["table"].read_text(encoding="utf-8")
    keep = [text.split("\n\n")[1]]  # the machine / code-path line
    for title in ("## RMS tip error in the reachable window [mm]", "## Peak joint speed [rad/s]"):
        block = text[text.index(title) :].split("\n\n")
        keep.append("#### " + title[3:] + "\n\n" + block[1])
    print("\n\n".join(keep))
