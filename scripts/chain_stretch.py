"""The stretch with the real-arm limits on, on example-robot-data chains the issue-19 survey
named (limits-step chatter, arms pinned far from a reachable target), for filtered-inverse
settings given on the command line.

Each chain: ``load_robot(urdf, tip)`` (its default pose: the best-conditioned candidate), the
package's stretch (:func:`~filtered_ik.trajectories.scenarios.singular`: reach 10 % beyond
full stretch and back, the target back at the start at t = 10 s), position task, dt = 1 ms,
λ = 5, limits on. Columns: chatter (sign flips per joint per second over the run), peak |u|,
ticks with a velocity-limited command, and the error at the end (t = ``--duration``, the
start pose, reachable) [mm].

``--all``: every distinct arm chain of the example-robot-data URDFs instead of the ten named
ones (:func:`all_chains`); a chain that fails to load or run is listed with the reason.
The verdict columns of ``--all``: chatter ≤ 5 flips/s and an end error ≤ 1 mm.

Run:  PYTHONPATH=. python scripts/chain_stretch.py [--duration 10] [--setting NAME:key=value,...] [--all]
"""

from __future__ import annotations

import argparse
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import filtered_ik as fi  # noqa: E402
from filtered_ik.controllers.filtered import FilteredInverseController  # noqa: E402
from filtered_ik.experiments.benchmark.loop import run_loop  # noqa: E402
from filtered_ik.experiments.benchmark.scenarios import Scenario  # noqa: E402
from filtered_ik.robot.bundled import example_robot_data_share  # noqa: E402
from filtered_ik.trajectories.base import WithOrientation  # noqa: E402
from filtered_ik.trajectories.scenarios import singular  # noqa: E402

sys.path.insert(0, str(HERE))
from method_study import parse_candidate  # noqa: E402

ERD = example_robot_data_share() / "example-robot-data" / "robots"
CHAINS: tuple[tuple[str, str, str], ...] = (
    ("PR2 left arm", "pr2_description/urdf/pr2.urdf", "l_gripper_tool_frame"),
    ("PR2 left wrist", "pr2_description/urdf/pr2.urdf", "l_wrist_roll_link"),
    ("Talos left", "talos_data/robots/talos_reduced.urdf", "gripper_left_base_link"),
    ("Talos right", "talos_data/robots/talos_reduced.urdf", "gripper_right_base_link"),
    ("G1 left hand", "g1_description/urdf/g1_29dof_rev_1_0.urdf", "left_rubber_hand"),
    ("G1 right hand", "g1_description/urdf/g1_29dof_rev_1_0.urdf", "right_rubber_hand"),
    ("Alex right wrist", "alex_description/urdf/alex_nub_hands.urdf", "RightWristRollLink"),
    ("human left leg", "human_description/robots/human.urdf", "left_foot"),
    ("human right arm", "human_description/robots/human.urdf", "right_hand"),
    ("TIAGo arm", "tiago_description/robots/tiago.urdf", "arm_tool_link"),
)


def all_chains() -> list[tuple[str, str, str]]:
    """(label, URDF path under ERD, tip) of every distinct arm chain of the example-robot-data
    URDFs: the chain from the root to each leaf link (a link that is no joint's parent), kept
    when it has ≥ 3 moving joints (revolute, continuous, prismatic; mimic joints excluded) and
    its moving joints' names are not those of a chain already listed (URDF variants of one
    robot and sensor frames on one link repeat chains)."""
    out, seen = [], set()
    for path in sorted(ERD.rglob("*.urdf")):
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError:
            continue
        joint_of: dict[str, ET.Element] = {}  # child link → its joint
        parents = set()
        for j in root.iter("joint"):
            child, parent = j.find("child"), j.find("parent")
            if child is not None and parent is not None:
                joint_of[str(child.get("link"))] = j
                parents.add(str(parent.get("link")))
        for leaf in (str(el.get("name")) for el in root.iter("link")):
            if leaf in parents:
                continue
            moving, link = [], leaf
            while link in joint_of:
                j = joint_of[link]
                if j.get("type") in ("revolute", "continuous", "prismatic") and j.find("mimic") is None:
                    moving.append(j.get("name"))
                link = str(j.find("parent").get("link"))  # type: ignore[union-attr]
            key = tuple(moving)
            if len(moving) >= 3 and key not in seen:
                seen.add(key)
                out.append((f"{path.stem}:{leaf}", str(path.relative_to(ERD)), leaf))
    return out


def run(chain: tuple[str, str, str], options: dict[str, object], duration: float) -> str:
    label, urdf, tip = chain
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = fi.load_robot(ERD / urdf, tip)
        if robot.dof < 3:
            raise ValueError(f"{robot.dof} joints: not an arm chain for a position task")
        base = singular(robot, "position")
        R0 = robot.pose(base.q0).rotation.copy()
        sc = Scenario(
            label, robot, "position", WithOrientation(base.trajectory, R0), base.q0, duration, 0.0,
            np.array([0.0]), np.array([True]), "",
        )  # fmt: skip
        ctrl = FilteredInverseController(robot, 1e-3, task="position", lam=5.0, **options)  # type: ignore[arg-type]
        tr = run_loop(ctrl, sc)
    u = tr.u
    signs = np.sign(np.where(np.abs(u) > 1e-6, u, 0.0))
    flips = int((signs[1:] * signs[:-1] < 0).sum())
    limited = int((np.abs(u) >= robot.velocity_limit * (1 - 1e-9)).any(axis=1).sum())
    return (
        f"| {label} | {robot.dof} | {flips / (robot.dof * u.shape[0] * 1e-3):.3g} | {np.abs(u).max():.3g} | "
        f"{limited} | {tr.error[-1] * 1e3:.3g} |{' ' + tr.stop_reason if tr.stop_reason else ''}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--setting", action="append", default=[], help="NAME:key=value,... (default: the defaults)")
    ap.add_argument("--chains", default="", help="only chains whose label contains one of these (comma-separated)")
    ap.add_argument("--all", action="store_true", help="every leaf-link chain of every example-robot-data URDF")
    args = ap.parse_args(argv)
    settings = [parse_candidate(s) for s in args.setting] or [("default", {})]
    pool = all_chains() if args.all else list(CHAINS)
    chains = [c for c in pool if not args.chains or any(w in c[0] for w in args.chains.split(","))]
    for name, opts in settings:
        print(
            f"\n{name}: {opts}\n\n"
            "| chain | n | chatter [1/s] | peak [rad/s] | velocity-limited ticks | end error [mm] |"
        )
        print("|---|---|---|---|---|---|")
        for chain in chains:
            try:
                print(run(chain, opts, args.duration), flush=True)
            except Exception as exc:  # a chain that cannot load or run is listed, not fatal
                why = f"{type(exc).__name__}: {str(exc).splitlines()[0][:90]}"
                print(f"| {chain[0]} | — | not run: {why} |||", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
