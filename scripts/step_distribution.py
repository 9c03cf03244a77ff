"""Steps out of reach as a distribution: every method (or filtered-inverse setting) on the
``out-of-reach`` scenario of each family arm, seeds 1–6, the target leaving reach within
``--moves`` seconds (docs/method.md §16: a step's outcome depends on where the arm waited
beyond reach, so one run per case says little).

Writes ``rows.json`` (one row per case: RMS error [mm], peak joint speed [rad/s], chatter
[flips/s] per method) and ``summary.md`` into ``--out`` (atomically; a link planted at either
name is refused before any run, docs/threat-model.md), and prints the summary. Run from
the repository root::

    python scripts/step_distribution.py --out /tmp/steps --limits off \\
        --methods filtered,filtered:fold_step=0,dls-const
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import method_study as ms  # noqa: E402

from filtered_ik import atomic  # noqa: E402
from filtered_ik.controllers.registry import REGISTRY  # noqa: E402
from filtered_ik.errors import FilteredIKError  # noqa: E402
from filtered_ik.experiments.benchmark import metrics, scenarios  # noqa: E402
from filtered_ik.experiments.benchmark.loop import run_loop  # noqa: E402
from filtered_ik.robot.bundled import load_robot  # noqa: E402

ARMS = {
    "3R": ms.ELBOW_3R, "2R": ms.PLANAR_2R, "xarm7": ms.XARM7, "ur5": "ur5", "panda": "panda",
    "kinova": "kinova", "z1": ms.Z1, "so100": ms.SO100,
}  # fmt: skip


def run_case(job: tuple[str, int, float, tuple[str, ...], bool]) -> dict[str, Any]:
    """One arm, seed and move time: each method's (RMS [mm], peak [rad/s], chatter [1/s])."""
    arm, seed, move, methods, limits = job
    warnings.simplefilter("ignore")
    sc = scenarios.build(f"{ARMS[arm]}:out-of-reach", None, tuple(sorted((("move", move), ("seed", float(seed))))))
    row: dict[str, Any] = {"arm": arm, "seed": seed, "move": move}
    for label in methods:
        name, options = ms.parse_candidate(label if ":" in label else label + ":")
        ctrl = REGISTRY[name].cls(
            sc.robot, 1e-3, task=sc.task, lam=5.0, position_limits=limits, velocity_limits=limits, **options
        )
        m = metrics.compute(run_loop(ctrl, sc, 0.0, 0, 0), sc, 1e-3)
        row[label] = (m["rms_error_m"] * 1e3, m["peak_joint_speed"], m["chatter_hz"])
    return row


def summary(rows: list[dict[str, Any]], methods: tuple[str, ...], limits: bool) -> str:
    """The summary table: per method, cases above 1 flip/s, median and max chatter, median
    RMS and peak; then each method's RMS and peak relative to the first one's."""
    lines = [
        f"{len(rows)} steps out of reach, limits {'on' if limits else 'off'}",
        "",
        "| method | chatter > 1 [cases] | chatter median / max [1/s] | RMS median [mm] | peak median [rad/s] |",
        "|---|---|---|---|---|",
    ]
    for label in methods:
        a = np.array([r[label] for r in rows])
        lines.append(
            f"| {label} | {int((a[:, 2] > 1).sum())} | {np.median(a[:, 2]):.2f} / {a[:, 2].max():.2f} "
            f"| {np.median(a[:, 0]):.3g} | {np.median(a[:, 1]):.3g} |"
        )
    first = methods[0]
    lines += [
        "",
        f"| method | RMS ÷ {first}: median (10th–90th pct; min–max) | peak ÷ {first}: median (10th pct) |",
    ]
    lines.append("|---|---|---|")
    for label in methods[1:]:
        r = np.array([[x[label][0] / x[first][0], x[label][1] / x[first][1]] for x in rows])
        p10, p90 = np.percentile(r[:, 0], [10, 90])
        lines.append(
            f"| {label} | {np.median(r[:, 0]):.3f} ({p10:.3f}–{p90:.3f}; {r[:, 0].min():.2f}–{r[:, 0].max():.2f}) "
            f"| {np.median(r[:, 1]):.2f} ({np.percentile(r[:, 1], 10):.2f}) |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="output folder (rows.json, summary.md)")
    ap.add_argument("--limits", choices=("on", "off"), default="off")
    ap.add_argument("--methods", default="filtered,filtered:fold_step=0", help="NAME or NAME:key=value,...")
    ap.add_argument("--moves", default="0.05,0.1", help="seconds for the target to leave reach, comma-separated")
    ap.add_argument("--seeds", type=int, default=6, help="seeds 1..N of each arm's path")
    ap.add_argument("--arms", default=",".join(ARMS), help=f"a subset of {', '.join(ARMS)}, comma-separated")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (≤ 2 on a shared machine)")
    args = ap.parse_args(argv)
    methods = tuple(m for m in args.methods.split(",") if m)
    for label in methods:
        if label.partition(":")[0] not in REGISTRY:
            print(f"step_distribution: unknown method {label!r}; known: {', '.join(REGISTRY)}", file=sys.stderr)
            return 2
        try:  # an option the method refuses, before any worker starts
            name, options = ms.parse_candidate(label if ":" in label else label + ":")
            REGISTRY[name].cls(load_robot("ur5"), 1e-3, **options)
        except (FilteredIKError, ValueError, TypeError) as exc:
            print(f"step_distribution: {label!r}: {exc}".splitlines()[0], file=sys.stderr)
            return 2
    arms = [a for a in args.arms.split(",") if a]
    unknown = [a for a in arms if a not in ARMS]
    if unknown or not arms:
        print(f"step_distribution: unknown arm {unknown!r}; known: {', '.join(ARMS)}", file=sys.stderr)
        return 2
    try:
        moves = [float(x) for x in args.moves.split(",")]
    except ValueError:
        print(f"step_distribution: --moves must be seconds, comma-separated, got {args.moves!r}", file=sys.stderr)
        return 2
    if not moves or not all(0.0 < mv < 1.0 for mv in moves) or args.seeds < 1:
        print("step_distribution: --moves must be in (0, 1) s and --seeds >= 1", file=sys.stderr)
        return 2
    limits = args.limits == "on"
    jobs = [(a, s, mv, methods, limits) for a, s, mv in itertools.product(arms, range(1, args.seeds + 1), moves)]
    names = ("rows.json", "summary.md")
    try:  # a link or non-file planted at a name this script picks: refused before any run
        atomic.check_names(args.out, names)
    except FilteredIKError as exc:
        print(f"step_distribution: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    if args.jobs > 1:
        with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
            rows = pool.map(run_case, jobs)
    else:
        rows = [run_case(j) for j in jobs]
    text = summary(rows, methods, limits)
    contents = dict(zip(names, (json.dumps(rows, indent=1), text), strict=True))
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        for name, body in contents.items():
            write = lambda p, b=body: p.write_text(b, encoding="utf-8")  # noqa: E731
            atomic.write_atomic(args.out / name, write, inside=args.out)
    except (FilteredIKError, OSError) as exc:
        print(f"step_distribution: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
