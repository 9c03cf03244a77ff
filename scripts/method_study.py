"""Method study of issue 19: the filtered inverse against every registered method, on a tuning
set (the default suite's real-arm scenarios) and a held-out set (other arms, passes, stretches,
steps, pose and position tasks), with the real-arm limits on and off.

Every run is ``sweep``'s closed loop (q ← q + dt·u, dt = 1 ms, λ = 5, clean measurements) on a
scenario built by :func:`~filtered_ik.experiments.benchmark.scenarios.build` (the
reachability oracle decides the error window), metrics from
:func:`~filtered_ik.experiments.benchmark.metrics.compute`: reachable-window RMS error [m], peak
joint speed [rad/s], chatter (sign flips per joint per second) and recovery time [s]. Runs are
deterministic (no noise, no timing in the tables).

Judgement (issue 19) of each candidate on each scenario and limits setting:

* ``dom``: another method is > 10 % more accurate (rms < rms_c / 1.1) and no worse in peak
  joint speed and in chatter (Pareto-dominated);
* ``x_best``: rms_c / (the most accurate method's rms); the rules: ≤ 2 on ≥ 80 % of the
  scenarios, ≤ 5 on all;
* speed: limits on, no time above the URDF velocity limits; limits off, peak ≤ 2× the gentlest
  method's peak;
* chatter ≤ 1 flip per joint per second.

Run:  PYTHONPATH=. python scripts/method_study.py --out /tmp/study
      [--set tuning|heldout|both|third|fourth|fifth|sixth|all]
      [--jobs 2] [--candidate NAME:key=value,key=value ...] [--methods filtered,sdls,...] [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from filtered_ik.controllers.registry import REGISTRY  # noqa: E402
from filtered_ik.experiments.benchmark import metrics, scenarios  # noqa: E402
from filtered_ik.experiments.benchmark.loop import run_loop  # noqa: E402
from filtered_ik.robot.bundled import example_robot_data_share  # noqa: E402

ERD = example_robot_data_share() / "example-robot-data" / "robots"
PLANAR_2R = str(HERE / "urdf" / "planar_2r.urdf")
ELBOW_3R = str(HERE / "urdf" / "elbow_3r.urdf")
XARM7 = str(ERD / "xarm_description/urdf/xarm7.urdf")
Z1 = str(ERD / "z1_description/urdf/z1.urdf")


@dataclass(frozen=True)
class Case:
    """A scenario: its id, an optional task override and scenario parameters."""

    label: str
    scenario: str
    task: str | None = None
    params: tuple[tuple[str, float], ...] = ()


#: The tuning set: the default suite's real-arm scenarios (the Zebra keeps the paper profile).
TUNING: tuple[Case, ...] = (
    Case("ur5:wrist-pass", "ur5:wrist-pass"),
    Case("ur5:elbow-pass", "ur5:elbow-pass"),
    Case("ur5:shoulder-pass", "ur5:shoulder-pass"),
    Case("ur5:approach", "ur5:approach"),
    Case("panda:stretch", "panda:stretch"),
    Case("kinova:stretch", "kinova:stretch"),
    Case("panda:out-of-reach", "panda:out-of-reach"),
)

#: The held-out set: never used to choose a setting.
HELDOUT: tuple[Case, ...] = (
    Case("ur10:wrist-pass", "ur10:wrist-pass"),
    Case("ur10:elbow-pass", "ur10:elbow-pass"),
    Case("ur10:approach", "ur10:approach"),
    Case("ur10:stretch", "ur10:stretch"),
    Case("ur10:step-out", "ur10:out-of-reach", None, (("move", 0.1), ("overshoot", 0.5))),
    Case("ur5:wrist-pass-fast", "ur5:wrist-pass", None, (("amplitude", 0.1), ("period", 2.0))),
    Case("ur5:stretch-pose", "ur5:stretch", "pose"),
    Case("panda:stretch-pose", "panda:stretch", "pose"),
    Case("kinova:out-of-reach", "kinova:out-of-reach"),
    Case("kinova:step-pose", "kinova:out-of-reach", "pose", (("move", 0.1), ("overshoot", 0.3))),
    Case("xarm7:stretch", f"{XARM7}:stretch"),
    Case("xarm7:out-of-reach-pose", f"{XARM7}:out-of-reach", "pose"),
    Case("z1:stretch", f"{Z1}:stretch"),
    Case("3R:stretch", f"{ELBOW_3R}:stretch"),
    Case("3R:step-out", f"{ELBOW_3R}:out-of-reach", None, (("move", 0.1),)),
    Case("2R:stretch", f"{PLANAR_2R}:stretch"),
)

#: The third set (a second held-out set, never used before the floor law was chosen and ported):
#: new arms (SO-100, Unitree Z1), seeded members of the stretch, pass and out-of-reach families
#: (turned directions, other speeds and depths), a step, a fast elbow pass and a pose task.
SO100 = str(ERD / "so_arm_description/urdf/so100.urdf")
THIRD: tuple[Case, ...] = (
    Case("so100:stretch", f"{SO100}:stretch"),
    Case("z1:step-pose", f"{Z1}:out-of-reach", "pose", (("move", 0.1), ("overshoot", 0.4))),
    Case("ur10:wrist-pass-s7", "ur10:wrist-pass", None, (("seed", 7.0),)),
    Case("panda:stretch-pose-s3", "panda:stretch", "pose", (("seed", 3.0),)),
    Case("kinova:out-of-reach-s5", "kinova:out-of-reach", None, (("seed", 5.0),)),
    Case("ur5:elbow-pass-fast", "ur5:elbow-pass", None, (("amplitude", 0.1), ("period", 2.0))),
    Case("xarm7:step-out", f"{XARM7}:out-of-reach", None, (("move", 0.1), ("overshoot", 1.0))),
)

#: The fourth set (held out from every earlier choice; first run when the demand floor's β was
#: reconsidered, round four session 5): new seeds of the stretch, pass and
#: out-of-reach families, slower/faster passes and a shoulder pass variant, steps and pose tasks.
FOURTH: tuple[Case, ...] = (
    Case("ur5:out-of-reach", "ur5:out-of-reach"),
    Case("ur5:stretch-s4", "ur5:stretch", None, (("seed", 4.0),)),
    Case("ur10:step-out-s3", "ur10:out-of-reach", None, (("seed", 3.0), ("move", 0.1), ("overshoot", 0.6))),
    Case("kinova:out-of-reach-pose-s9", "kinova:out-of-reach", "pose", (("seed", 9.0),)),
    Case("kinova:stretch-s11", "kinova:stretch", None, (("seed", 11.0),)),
    Case("panda:out-of-reach-s8", "panda:out-of-reach", None, (("seed", 8.0),)),
    Case("panda:stretch-s9", "panda:stretch", None, (("seed", 9.0),)),
    Case("ur5:wrist-pass-s13", "ur5:wrist-pass", None, (("seed", 13.0),)),
    Case("ur10:wrist-pass-s21", "ur10:wrist-pass", None, (("seed", 21.0),)),
    Case("ur5:elbow-pass-slow", "ur5:elbow-pass", None, (("amplitude", 0.07), ("period", 3.0))),
    Case("ur5:shoulder-pass-wide", "ur5:shoulder-pass", None, (("amplitude", 0.07), ("period", 3.0))),
    Case("ur10:stretch-s6", "ur10:stretch", None, (("seed", 6.0),)),
    Case("z1:out-of-reach", f"{Z1}:out-of-reach"),
    Case("so100:out-of-reach-pose", f"{SO100}:out-of-reach", "pose"),
    Case("xarm7:step-pose", f"{XARM7}:out-of-reach", "pose", (("move", 0.1), ("overshoot", 0.5))),
    Case("3R:out-of-reach", f"{ELBOW_3R}:out-of-reach"),
    Case("2R:out-of-reach", f"{PLANAR_2R}:out-of-reach"),
)

#: A fifth held-out set, run once after the curvature-sized departure (docs/method.md §11) was
#: chosen: new seeds of the families (the xArm7, Z1 and SO-100 among them), a quicker elbow pass
#: and a gentler shoulder pass, and steps.
FIFTH: tuple[Case, ...] = (
    Case("ur5:stretch-s17", "ur5:stretch", None, (("seed", 17.0),)),
    Case("ur10:out-of-reach-s12", "ur10:out-of-reach", None, (("seed", 12.0),)),
    Case("kinova:out-of-reach-s23", "kinova:out-of-reach", None, (("seed", 23.0),)),
    Case("panda:stretch-pose-s14", "panda:stretch", "pose", (("seed", 14.0),)),
    Case("ur10:wrist-pass-s30", "ur10:wrist-pass", None, (("seed", 30.0),)),
    Case("ur5:wrist-pass-s31", "ur5:wrist-pass", None, (("seed", 31.0),)),
    Case("ur10:elbow-pass-quick", "ur10:elbow-pass", None, (("amplitude", 0.09), ("period", 2.5))),
    Case("ur5:shoulder-pass-gentle", "ur5:shoulder-pass", None, (("amplitude", 0.04), ("period", 5.0))),
    Case("xarm7:stretch-s3", f"{XARM7}:stretch", None, (("seed", 3.0),)),
    Case("xarm7:out-of-reach-s7", f"{XARM7}:out-of-reach", None, (("seed", 7.0),)),
    Case("z1:stretch-s5", f"{Z1}:stretch", None, (("seed", 5.0),)),
    Case("so100:stretch-s2", f"{SO100}:stretch", None, (("seed", 2.0),)),
    Case("z1:out-of-reach-pose-s3", f"{Z1}:out-of-reach", "pose", (("seed", 3.0),)),
    Case("so100:out-of-reach-s4", f"{SO100}:out-of-reach", None, (("seed", 4.0),)),
    Case("3R:stretch-s8", f"{ELBOW_3R}:stretch", None, (("seed", 8.0),)),
    Case("3R:out-of-reach-s4", f"{ELBOW_3R}:out-of-reach", None, (("seed", 4.0),)),
    Case("2R:out-of-reach-s6", f"{PLANAR_2R}:out-of-reach", None, (("seed", 6.0),)),
    Case("panda:step-out", "panda:out-of-reach", None, (("move", 0.1), ("overshoot", 0.5))),
    Case("kinova:step-pose-s", "kinova:out-of-reach", "pose", (("move", 0.1), ("overshoot", 0.4))),
)

#: A sixth held-out set, of steps, made after the fold-step bound (docs/method.md §16) was chosen
#: on the 3R and xArm7 step-outs of the sets above: a target that leaves reach (or comes back)
#: within 50-200 ms, on every family arm, position and pose, new seeds, depths and speeds.
SIXTH: tuple[Case, ...] = (
    Case("ur5:step-out", "ur5:out-of-reach", None, (("move", 0.1), ("overshoot", 0.5))),
    Case("ur5:step-pose", "ur5:out-of-reach", "pose", (("move", 0.1), ("overshoot", 0.4))),
    Case("kinova:step-out", "kinova:out-of-reach", None, (("move", 0.1), ("overshoot", 0.5))),
    Case("kinova:step-out-s12", "kinova:out-of-reach", None, (("seed", 12.0), ("move", 0.2), ("overshoot", 0.5))),
    Case("panda:step-pose", "panda:out-of-reach", "pose", (("move", 0.1), ("overshoot", 0.4))),
    Case("panda:step-out-quick", "panda:out-of-reach", None, (("move", 0.05), ("overshoot", 1.0))),
    Case("ur10:step-pose-s5", "ur10:out-of-reach", "pose", (("seed", 5.0), ("move", 0.1), ("overshoot", 0.5))),
    Case("z1:step-out", f"{Z1}:out-of-reach", None, (("move", 0.1), ("overshoot", 0.6))),
    Case("so100:step-out", f"{SO100}:out-of-reach", None, (("move", 0.1), ("overshoot", 0.5))),
    Case("xarm7:step-out-s4", f"{XARM7}:out-of-reach", None, (("seed", 4.0), ("move", 0.05), ("overshoot", 0.8))),
    Case("3R:step-out-s9", f"{ELBOW_3R}:out-of-reach", None, (("seed", 9.0), ("move", 0.05))),
    Case("2R:step-out", f"{PLANAR_2R}:out-of-reach", None, (("move", 0.1),)),
)

#: The held-out cases run when CPU is short (``--core``).
CORE = frozenset(
    {
        "ur10:wrist-pass", "ur10:elbow-pass", "ur10:stretch", "ur10:step-out", "ur5:wrist-pass-fast",
        "panda:stretch-pose", "kinova:step-pose", "xarm7:stretch", "3R:stretch", "2R:stretch",
    }
)  # fmt: skip

#: The baselines, each with its defaults.
BASELINES: tuple[str, ...] = tuple(REGISTRY)


def parse_candidate(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME:key=value,key=value`` → (NAME, options) of a filtered-inverse candidate."""
    name, _, rest = text.partition(":")
    opts: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        try:
            opts[key] = float(value)
        except ValueError:
            opts[key] = {"true": True, "false": False}.get(value.lower(), value)
    return name, opts


def run(job: tuple[str, str, dict[str, Any], Case, bool, float | None]) -> dict[str, Any]:
    """One run: (label, registered method, options, case, limits on, duration override)."""
    label, method, options, case, limits, duration = job
    params = dict(case.params)
    if duration is not None:
        params["duration"] = duration
        if "cycles" in params or case.scenario.endswith("pass"):
            params.setdefault("cycles", 1.0)
    opts = dict(options)
    opts.setdefault("position_limits", limits)
    opts.setdefault("velocity_limits", limits)
    row: dict[str, Any] = {"method": label, "case": case.label, "limits": limits}
    try:
        sc = scenarios.build(case.scenario, case.task, tuple(sorted(params.items())))
        row |= {"task": sc.task, "n": sc.robot.dof}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ctrl = REGISTRY[method].cls(sc.robot, 1e-3, task=sc.task, lam=5.0, **opts)
            trace = run_loop(ctrl, sc, 0.0, 0, 0)
    except Exception as exc:  # a method that cannot run a case is reported, not fatal
        return row | {"status": f"error: {type(exc).__name__}: {exc}"[:200]}
    m = metrics.compute(trace, sc, 1e-3)
    m.pop("us_per_step", None)
    return row | m


def judge(rows: list[dict[str, Any]], candidates: list[str]) -> list[dict[str, Any]]:
    """Per (case, limits) and candidate: the issue's rules (module doc)."""
    out = []
    keys = sorted({(r["case"], r["limits"]) for r in rows}, key=lambda k: (k[1], k[0]))
    for case, lim in keys:
        group = [r for r in rows if r["case"] == case and r["limits"] == lim and _ok(r)]
        if not group:
            continue
        for c in candidates:
            me = next((r for r in group if r["method"] == c), None)
            if me is None:
                continue
            # judged against the registered methods only (the other candidates are not there)
            field = [
                r for r in group if r["method"] == c or r["method"] not in candidates or r["method"] == "filtered"
            ]
            best = min(r["rms_error_m"] for r in field)
            gentlest = min(r["peak_joint_speed"] for r in field)
            dominators = [
                r["method"]
                for r in group
                if r["method"] != c
                and r["method"] not in candidates
                and r["rms_error_m"] < me["rms_error_m"] / 1.1
                and r["peak_joint_speed"] <= me["peak_joint_speed"]
                and r["chatter_hz"] <= me["chatter_hz"]
            ]
            speed_ok = me["velocity_violation_s"] == 0.0 if lim else me["peak_joint_speed"] <= 2.0 * gentlest
            out.append(
                {
                    "case": case,
                    "limits": lim,
                    "method": c,
                    "rms_mm": me["rms_error_m"] * 1e3,
                    "best_mm": best * 1e3,
                    "best_by": min(field, key=lambda r: r["rms_error_m"])["method"],
                    "x_best": me["rms_error_m"] / best if best > 0 else math.inf,
                    "peak": me["peak_joint_speed"],
                    "gentlest": gentlest,
                    "chatter": me["chatter_hz"],
                    "recovery_s": me["recovery_s"],
                    "dominated_by": ",".join(dominators),
                    "speed_ok": speed_ok,
                }
            )
    return out


def _ok(r: dict[str, Any]) -> bool:
    return r.get("status") == "ok" and math.isfinite(r.get("rms_error_m", math.nan))


def summary(verdicts: list[dict[str, Any]], candidates: list[str]) -> list[str]:
    """One line per candidate and limits setting: how many rules it meets."""
    lines = []
    for c in candidates:
        for lim in (True, False):
            vs = [v for v in verdicts if v["method"] == c and v["limits"] == lim]
            if not vs:
                continue
            n = len(vs)
            x = np.array([v["x_best"] for v in vs])
            free = sum(not v["dominated_by"] for v in vs)
            calm = sum(v["chatter"] <= 1 for v in vs)
            lines.append(
                f"{c:28s} limits {'on ' if lim else 'off'}: {n} cases; not dominated {free}/{n}; "
                f"≤2× best {int((x <= 2).sum())}/{n}; ≤5× {int((x <= 5).sum())}/{n}; "
                f"speed ok {sum(v['speed_ok'] for v in vs)}/{n}; chatter ≤1 {calm}/{n}; "
                f"geo-mean x_best {float(np.exp(np.mean(np.log(np.maximum(x, 1e-12))))):.2f}"
            )
    return lines


def table(rows: list[dict[str, Any]], methods: list[str], lim: bool) -> list[str]:
    """Markdown: per case, rms [mm] / peak [rad/s] / chatter [1/s] of each method."""
    cases = list(dict.fromkeys(r["case"] for r in rows if r["limits"] == lim))
    head = "| case | " + " | ".join(methods) + " |"
    lines = [head, "|" + "---|" * (len(methods) + 1)]
    for case in cases:
        cells = []
        for mth in methods:
            r = next((r for r in rows if r["case"] == case and r["limits"] == lim and r["method"] == mth), None)
            if r is None:
                cells.append("")
            elif not _ok(r):
                cells.append(str(r.get("status", "?"))[:20])
            else:
                cells.append(f"{r['rms_error_m'] * 1e3:.3g} / {r['peak_joint_speed']:.3g} / {r['chatter_hz']:.2g}")
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return lines


def load_rows(folder: Path) -> list[dict[str, Any]]:
    """The rows of an earlier run: rows.json, or rows.jsonl of a run that did not finish."""
    done = folder / "rows.json"
    if done.exists():
        return list(json.loads(done.read_text(encoding="utf-8")))
    lines = (folder / "rows.jsonl").read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="output folder (rows.json, verdicts.json, report.md)")
    sets_named = ("tuning", "heldout", "both", "third", "fourth", "fifth", "sixth", "all")
    ap.add_argument("--set", choices=sets_named, default="both")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (≤ 2 on a shared machine)")
    ap.add_argument("--candidate", action="append", default=[], help="NAME:key=value,... filtered options")
    ap.add_argument("--methods", default=",".join(BASELINES), help="baselines (registered names), comma-separated")
    ap.add_argument("--cases", default="", help="only these case labels (comma-separated)")
    ap.add_argument("--show", default="", help="only these methods in the report's tables (comma-separated)")
    ap.add_argument("--core", action="store_true", help="the held-out core (10 cases) for a shared machine")
    ap.add_argument("--limits", choices=("on", "off", "both"), default="both")
    ap.add_argument("--duration", type=float, default=None, help="shorter scenarios while exploring [s]")
    ap.add_argument(
        "--baseline", type=Path, action="append", default=[], help="reuse the rows of earlier runs (repeatable)"
    )
    args = ap.parse_args(argv)

    sets = {"tuning": TUNING, "heldout": HELDOUT, "third": THIRD, "fourth": FOURTH, "fifth": FIFTH, "sixth": SIXTH}
    sets |= {"both": TUNING + HELDOUT, "all": TUNING + HELDOUT + THIRD}  # "all": the sets before the fourth
    cases = sets[args.set]
    if args.core:
        cases = tuple(c for c in cases if c.label in CORE or c in TUNING or c in THIRD)
    if args.cases:
        want = set(args.cases.split(","))
        cases = tuple(c for c in cases if c.label in want)
    lims = {"on": (True,), "off": (False,), "both": (True, False)}[args.limits]
    methods: list[tuple[str, str, dict[str, Any]]] = [(m, m, {}) for m in filter(None, args.methods.split(","))]
    cands = [parse_candidate(c) for c in args.candidate]
    methods += [(name, "filtered", opts) for name, opts in cands]
    cand_names = [name for name, _ in cands] + (["filtered"] if any(m[0] == "filtered" for m in methods) else [])
    jobs = [
        (label, mth, opts, case, lim, args.duration)
        for case in cases
        for lim in lims
        for label, mth, opts in methods
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with open(args.out / "rows.jsonl", "w", encoding="utf-8") as log:  # as they come: a crash keeps them
        if args.jobs > 1:
            with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
                for row in pool.imap(run, jobs, chunksize=1):
                    rows.append(row)
                    log.write(json.dumps(row, default=float) + "\n")
                    log.flush()
        else:
            for job in jobs:
                rows.append(run(job))
                log.write(json.dumps(rows[-1], default=float) + "\n")
                log.flush()
    for folder in args.baseline:
        ran = {(r["method"], r["case"], r["limits"]) for r in rows}
        wanted = {(c.label, lim) for c in cases for lim in lims}
        old = load_rows(folder)
        old = [
            r
            for r in old
            if (r["case"], r["limits"]) in wanted and (r["method"], r["case"], r["limits"]) not in ran
        ]
        rows = old + rows
        methods = [(m, m, {}) for m in dict.fromkeys(r["method"] for r in old)] + methods
        for name in dict.fromkeys(r["method"] for r in old):
            if (name not in REGISTRY or name == "filtered") and name not in cand_names:
                cand_names.append(name)  # earlier candidates and the old default are judged too
    verdicts = judge(rows, cand_names)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "rows.json").write_text(json.dumps(rows, indent=1, default=float), encoding="utf-8")
    (args.out / "verdicts.json").write_text(json.dumps(verdicts, indent=1, default=float), encoding="utf-8")
    names = list(dict.fromkeys(m[0] for m in methods))
    if args.show:
        names = [n for n in args.show.split(",") if n in names]
    report = [
        "# method study",
        "",
        f"cases: {', '.join(c.label for c in cases)}",
        "",
        *summary(verdicts, cand_names),
        "",
    ]
    for lim in lims:
        report += ["", f"## limits {'on' if lim else 'off'}: rms [mm] / peak speed [rad/s] / chatter [1/s]", ""]
        report += table(rows, names, lim)
    report += ["", "## verdicts", ""]
    for v in verdicts:
        report.append(
            f"{v['method']:24s} {v['case']:26s} lim={'on ' if v['limits'] else 'off'} rms {v['rms_mm']:.3g} mm "
            f"(best {v['best_mm']:.3g} {v['best_by']}, x{v['x_best']:.2f}) peak {v['peak']:.3g} "
            f"(gentlest {v['gentlest']:.3g}) chatter {v['chatter']:.2g} rec {v['recovery_s']:.2g}"
            + (f"  DOMINATED by {v['dominated_by']}" if v["dominated_by"] else "")
            + ("" if v["speed_ok"] else "  SPEED")
        )
    (args.out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    print("\n".join(summary(verdicts, cand_names)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
