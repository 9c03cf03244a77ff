#!/usr/bin/env python3
"""The numbers of docs/reproduction.md and docs/quickstart.md ("any arm"), through the public API.

python scripts/readme_figures.py

(The name is historical: these figures used to live in the README.)

Prints, for the paper's trajectory III (Zebra-ZERO, dt = 1 ms, 30 s): each method's peak joint
speed and when it happens; and, for the filtered inverse, the figures of the compiled (numba)
path next to the numpy path (min w, peak speed, the largest difference in q and when the two
paths first differ by more than 1e-9 rad), also on the Panda's singular pose trajectory, with
the real-arm defaults and with the paper's unconstrained law (Γ = 1.5e5, no limits). The
first line says the machine and whether numba is installed (without it only the numpy path runs).
"""

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import re  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import filtered_ik as fi  # noqa: E402
from filtered_ik.estimator import compiled  # noqa: E402
from filtered_ik.experiments.bench import machine  # noqa: E402
from filtered_ik.trajectories.scenarios import singular  # noqa: E402

Q0 = np.array([0.0, np.pi / 2, -np.pi])


def peak(log: fi.SimulationLog) -> tuple[float, float]:
    """(peak |dq_i| [rad/s], the time it happens [s])."""
    k = int(np.abs(log.dq).max(axis=1).argmax())
    return float(np.abs(log.dq[k]).max()), float(log.t[k])


def paths(robot: fi.Robot, traj: fi.Trajectory, q0: np.ndarray, task: str, what: str, **options: object) -> None:
    logs = {}
    for jit in (True, False):
        ctrl = fi.FilteredInverseController(robot, task=task, jit=jit, **options)  # type: ignore[arg-type]
        log = fi.simulate(robot, ctrl, traj, q0)
        logs[log.meta["config"]["path"]] = log
    for name, log in logs.items():
        s, at = peak(log)
        w = log.manipulability.min()
        print(f"  {what} filtered, {name:8s}: min w {w:.3g}, peak speed {s:.5g} rad/s at {at:.3f} s")
    if len(logs) == 2:
        a, b = logs.values()
        d = np.abs(a.q - b.q).max(axis=1)
        first = int(np.argmax(d > 1e-9)) if (d > 1e-9).any() else None
        when = f"first > 1e-9 rad at t = {a.t[first]:.3f} s" if first is not None else "never > 1e-9 rad"
        print(f"  {what}: compiled vs numpy max |Δq| = {d.max():.3g} rad at t = {a.t[d.argmax()]:.3f} s ({when})")


def any_arm_table() -> None:
    """The "any arm" table of docs/quickstart.md: the unconstrained laws (limits=[], Γ = 1.5e5) on a 10 s
    circle of radius 0.1 m (peak ‖e‖ after 2 s) and on each arm's singular trajectory (peak
    joint speed), filtered / DLS / pinv."""
    from filtered_ik.trajectories.scenarios import resolve_trajectory

    print("any arm (unconstrained laws: limits=[], filtered Γ = 1.5e5; dt = 1 ms)")
    head = "| arm / task | circle: peak ‖e‖ (t ≥ 2 s), filtered / DLS / pinv "
    print(head + "| singular: peak joint speed filtered / DLS / pinv |")
    print("|---|---|---|")
    for arm, task in (("panda", "position"), ("panda", "pose"), ("ur5", "pose")):
        robot = fi.load_robot(arm)
        ctrls = [
            fi.FilteredInverseController(robot, task=task, gamma=1.5e5, limits=[]),
            fi.DLSController(robot, task=task, limits=[]),
            fi.PseudoInverseController(robot, task=task, limits=[]),
        ]
        circ, q0 = resolve_trajectory("circle", robot, robot.default_q0, task=task)
        sing = singular(robot, task)
        errs, rots, speeds = [], [], []
        for c in ctrls:
            s = fi.simulate(c, circ, q0, 10.0).summary()
            errs.append(f"{s.peak_error:.2g} m")
            rots.append(f"{s.peak_rot_error:.2g} rad")
            speeds.append(f"{fi.simulate(c, sing.trajectory, sing.q0).summary().peak_joint_speed:.4g}")
        rot = f"; rotation {' / '.join(rots)}" if task == "pose" else ""
        print(f"| {arm} / {task} | {' / '.join(errs)}{rot} | {' / '.join(speeds)} rad/s |")


def main() -> None:
    print(f"machine: {machine()}; numba installed: {compiled.AVAILABLE}")
    zebra = fi.load_robot("zebra_zero")
    methods = (
        ("filtered", fi.FilteredInverseController),
        ("dls", fi.DLSController),
        ("pinv", fi.PseudoInverseController),
    )
    for number in (1, 2, 3):
        traj = fi.paper_trajectory(number)
        print(f"trajectory {'I' * number} (dt = 1 ms, 30 s): peak joint speed and when")
        for name, cls in methods:
            log = fi.simulate(zebra, cls(zebra), traj, Q0)
            s, at = peak(log)
            path = log.meta["config"]["path"]
            lost = ", ".join(f"{a:.1f}–{b:.1f} s" for a, b in log.summary().lost) or "never"
            print(f"  {name:8s} ({path}): peak {s:.4g} rad/s at t = {at:.3f} s; tracking lost: {lost}")
    paths(zebra, fi.paper_trajectory(3), Q0, "position", "III")
    panda = fi.load_robot("panda")
    sc = singular(panda, "pose")
    paths(panda, sc.trajectory, sc.q0, "pose", "panda singular pose (defaults)")
    paths(
        panda, sc.trajectory, sc.q0, "pose", "panda singular pose (Γ = 1.5e5, no limits)", gamma=1.5e5, limits=[]
    )
    any_arm_table()
    doc = Path(__file__).resolve().parents[1] / "docs" / "bad_input.md"
    rows = re.findall(r"^\| `([A-Za-z0-9-]+)` \|", doc.read_text(encoding="utf-8"), re.M)
    print(f"docs/bad_input.md: {len(rows)} rows")


if __name__ == "__main__":
    main()
