#!/usr/bin/env python3
"""Instructions per public ``step()`` (valgrind's callgrind), for comparing two installs of
filtered-ik on any machine: an instruction count does not depend on the load or the CPU's
clock, where this VM's microseconds move by ±50 % between runs.

    python scripts/step_instructions.py --out DIR PYTHON [PYTHON ...] [--steps 2500]

Each PYTHON (e.g. ``/tmp/venv_old/bin/python``, a venv with another filtered-ik installed)
builds the default ``FilteredInverseController`` on each case (Zebra position, Panda position,
Panda pose, UR5 pose), warms it up for 300 steps uninstrumented, then counts the instructions
of ``--steps`` more steps (``callgrind_control -i on/off`` around them). Writes
``step_instructions.json`` and ``step_instructions.md`` into ``--out`` and prints the table:
instructions per step, and each install's ratio to the first one's.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CASES = [("zebra_zero", "position"), ("panda", "position"), ("panda", "pose"), ("ur5", "pose")]

CHILD = """
import os, subprocess, sys, warnings
import numpy as np
import filtered_ik as fi
arm, task, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
robot = fi.load_robot(arm)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    ctrl = fi.FilteredInverseController(robot, 1e-3, task=task)
q = robot.default_q0.copy()
pose = robot.pose(q)
target = pose.translation.copy() + 0.01 if task == "position" else pose.homogeneous.copy()
if task == "pose":
    target[:3, 3] += 0.01
v = np.zeros(3 if task == "position" else 6)
ctrl.reset(q)
for _ in range(300):
    q = q + 1e-3 * ctrl.step(q, target, v)
subprocess.run(["callgrind_control", "-i", "on", str(os.getpid())], capture_output=True)
for _ in range(steps):
    q = q + 1e-3 * ctrl.step(q, target, v)
subprocess.run(["callgrind_control", "-i", "off", str(os.getpid())], capture_output=True)
"""


def count(python: str, arm: str, task: str, steps: int, work: Path) -> float:
    """Instructions per step of ``python`` on one case."""
    child = work / "child.py"
    child.write_text(CHILD, encoding="utf-8")
    warm = f"import filtered_ik as fi; fi.FilteredInverseController(fi.load_robot('{arm}'), 1e-3, task='{task}')"
    subprocess.run([python, "-c", warm], capture_output=True, check=False)  # compiles once, uncounted
    r = subprocess.run(
        ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={work / 'cg.out'}",
         python, str(child), arm, task, str(steps)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    found = re.search(r"Collected : (\d+)", r.stderr)
    if r.returncode != 0 or found is None:
        raise SystemExit(f"step_instructions: {python} on {arm}/{task} failed: {r.stderr.strip()[-300:]}")
    return int(found.group(1)) / steps


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pythons", nargs="+", help="Python executables of the installs to compare")
    parser.add_argument("--out", required=True, type=Path, help="folder for the JSON and Markdown")
    parser.add_argument("--steps", type=int, default=2500, help="steps counted per case [2500]")
    args = parser.parse_args()
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        print("step_instructions: needs valgrind (Debian package valgrind)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for python in args.pythons:
            rows[python] = {f"{a}/{t}": count(python, a, t, args.steps, Path(tmp)) for a, t in CASES}
    first = rows[args.pythons[0]]
    lines = ["| case | " + " | ".join(args.pythons) + " |", "|---" * (len(args.pythons) + 1) + "|"]
    for key in first:
        cells = [f"{rows[p][key]:,.0f} ({rows[p][key] / first[key]:.3f}×)" for p in args.pythons]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    table = "\n".join(lines) + "\n"
    (args.out / "step_instructions.json").write_text(json.dumps(rows, indent=1), encoding="utf-8")
    (args.out / "step_instructions.md").write_text(
        f"Instructions per public step() (callgrind, {args.steps} steps after 300 of warm-up)\n\n{table}",
        encoding="utf-8",
    )
    print(table, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
