#!/usr/bin/env python3
"""Regenerate the paper figures of docs/reproduction.md (trajectory II is also the README's):
the paper's trajectories II and III, filtered inverse vs DLS (docs/trajectory_2.png,
docs/trajectory_3.png), with filtered_ik.viz.plotting.plot_logs.

    python scripts/figures.py [--out-dir results]

Prints the code path (compiled numba kernel or numpy) and the machine, and the headline
numbers each figure shows.
"""

import argparse
from pathlib import Path

import numpy as np

from filtered_ik.experiments.bench import machine
from filtered_ik.experiments.paper import PAPER_TITLES, run_method
from filtered_ik.viz.plotting import plot_logs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default="results", help="output folder [results] (docs for the README)")
    a = ap.parse_args()
    out = Path(a.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    print(f"machine and code path: {machine()}")
    for number in (2, 3):
        logs = [run_method(number, method) for method in ("filtered", "dls")]
        png = out / f"trajectory_{number}.png"
        plot_logs(logs, png, PAPER_TITLES[number])
        for log in logs:
            after = log.t > 2.0
            print(
                f"  trajectory {number} {log.meta['controller']}: "
                f"peak ‖e‖ after 2 s {log.error[after].max():.2g} m, "
                f"min w {log.manipulability.min():.2g}, peak |q̇| {np.abs(log.dq).max():.3g} rad/s"
            )
        print(f"wrote {png}")


if __name__ == "__main__":
    main()
