#!/usr/bin/env python3
"""Regenerate the viewer screenshots of docs/viewer.md (HTML replays shot in headless Chromium).

* ``docs/viewer.png``: the paper's trajectory II (Zebra Zero), filtered inverse vs DLS, at the
  first shoulder singularity (t = 8 s): the overlay names the runs, shows the clock, each run's
  ‖e‖, w and peak |q̇|, and the near-singular cue.
* ``docs/viewer_panda_singular.png``: Panda full stretch (``--trajectory singular``), filtered
  inverse, DLS and pseudoinverse, at the moment of least manipulability of the filtered run.

    python scripts/screenshot.py [--out-dir results]

Prints the code path (compiled numba kernel or numpy) and the machine. Needs chromium.
"""

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

import filtered_ik as fi
from filtered_ik.experiments.bench import machine
from filtered_ik.trajectories.scenarios import singular
from filtered_ik.viz.export import export_html
from filtered_ik.viz.screenshot import screenshot


def _shoot(logs, out: Path, at: float, width: int = 1000, height: int = 620) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        html = export_html(logs, Path(tmp) / "replay.html")
        took = time.perf_counter() - t0
        screenshot(html, out, width=width, height=height, budget_ms=4000, fragment=f"t={at:.3f}")
        print(f"wrote {out} (t = {at:.2f} s; replay {html.stat().st_size / 1e6:.2f} MB, exported in {took:.2f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default="results", help="output folder [results] (docs for the README)")
    a = ap.parse_args()
    out = Path(a.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    print(f"machine and code path: {machine()}")

    zebra = fi.load_robot("zebra_zero")
    q0 = [0.0, math.pi / 2, -math.pi]
    logs = [
        fi.simulate(zebra, c, fi.paper_trajectory(2), q0, 30.0)
        for c in (fi.FilteredInverseController(zebra), fi.DLSController(zebra))
    ]
    _shoot(logs, out / "viewer.png", at=8.0)

    panda = fi.load_robot("panda")
    scenario = singular(panda, task="position")
    logs = [
        fi.simulate(panda, c, scenario.trajectory, scenario.q0, 10.0)
        for c in (fi.FilteredInverseController(panda), fi.DLSController(panda), fi.PseudoInverseController(panda))
    ]
    k = int(np.argmin(logs[0].manipulability[1000:])) + 1000  # after the start transient
    _shoot(logs, out / "viewer_panda_singular.png", at=float(logs[0].t[k]))


if __name__ == "__main__":
    main()
