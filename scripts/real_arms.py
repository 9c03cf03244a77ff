"""Real arms with limits: filtered inverse (limits on / off), DLS and Pink on redundant chains.

For each case (a URDF chain, a task) the arm starts at its default pose (``load_robot``: the
best-conditioned of a deterministic candidate set) with two joints moved to 0.03 rad (or m)
from a position limit, and tracks a reachable circle (radius 0.08 m, 5 s per turn, in the
plane normal to world x through the tip; pose tasks hold the start orientation) for 10 s at
dt = 1 ms. Every controller runs the same closed loop q ← q + dt·u:

* ``filtered`` — :class:`FilteredInverseController` with the real-arm defaults (URDF position +
  velocity limits by the task-keeping QP, the floor law of docs/method.md), posture pull off (k₀ = 0);
* ``filtered (no limits)`` — the same with ``limits=[]``;
* ``DLS`` — :class:`DLSController` with its defaults (limits on), k₀ = 0;
* ``Pink`` — ``pink.FrameTask`` (position cost 1, orientation cost 1 for pose / 0 for position,
  gain tuned once on the Panda over {0.1, 0.3, 1.0} for the lowest error) with Pink's default
  limits (configuration + velocity, from the same reduced Pinocchio model), solver quadprog,
  one ``Configuration`` reused and integrated in place, same dt.

Columns: rms / peak position error for t ≥ 2 s [m], peak |q̇_i|/v_max,i, peak |q̈| [rad/s²], command
sign flips per joint per second (max over joints), steps with a limit violated (position beyond
[lower, upper] by > 1e-9, or |q̇_i| > v_max,i + 1e-9), and µs per step: our ``step()`` (the
validated public call, FK + Jacobian included) vs Pink's ``set_target`` + ``solve_ik`` +
``integrate_inplace`` (its FK + Jacobian), medians over the run's steps, same process; and
``step_unchecked`` (the same tick without input validation) at the start pose, for reference.

Run:  PYTHONPATH=. python scripts/real_arms.py [--duration 10] [--out results/real_arms.md]
      [--page docs/real-arms.md]

The table goes to ``--out`` and, with ``--page``, between the ``real-arms-table`` markers of that
docs page (nothing in the source tree is written by default).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
from doc_blocks import DOCS, MissingBlockError, replace_block

import filtered_ik as fi
from filtered_ik.robot.bundled import example_robot_data_share
from filtered_ik.sim import metrics

HERE = Path(__file__).resolve().parent
ERD = example_robot_data_share() / "example-robot-data" / "robots"

CASES: list[tuple[str, str | Path, str | None, str]] = [
    ("Panda", "panda", None, "pose"),
    ("Panda", "panda", None, "position"),
    ("xArm7", ERD / "xarm_description/urdf/xarm7.urdf", None, "pose"),
    ("Talos torso + left arm", ERD / "talos_data/robots/talos_reduced.urdf", "gripper_left_base_link", "pose"),
    (
        "Talos torso + right arm",
        ERD / "talos_data/robots/talos_reduced.urdf",
        "gripper_right_base_link",
        "position",
    ),
    ("TIAGo (prismatic torso)", ERD / "tiago_description/robots/tiago.urdf", "arm_tool_link", "pose"),
    ("TIAGo (prismatic torso)", ERD / "tiago_description/robots/tiago.urdf", "arm_tool_link", "position"),
    ("TIAGo dual, left", ERD / "tiago_description/robots/tiago_dual.urdf", "arm_left_tool_link", "pose"),
    ("TIAGo Pro, right", ERD / "tiago_pro_description/robots/tiago_pro.urdf", "arm_right_tool_link", "pose"),
    ("PR2 right (lift, continuous)", ERD / "pr2_description/urdf/pr2.urdf", "r_gripper_tool_frame", "pose"),
    ("PR2 left (lift, continuous)", ERD / "pr2_description/urdf/pr2.urdf", "l_gripper_tool_frame", "position"),
    ("Romeo left arm + torso", ERD / "romeo_description/urdf/romeo.urdf", "l_wrist", "pose"),
    ("iCub torso + left arm", ERD / "icub_description/robots/icub.urdf", "l_hand", "pose"),
    ("G1 waist + left arm", ERD / "g1_description/urdf/g1_29dof_rev_1_0.urdf", "left_wrist_yaw_link", "pose"),
    ("Alex torso + left arm", ERD / "alex_description/urdf/alex_nub_hands.urdf", "LeftWristYaw", "pose"),
    (
        "simple humanoid left arm",
        ERD / "simple_humanoid_description/urdf/simple_humanoid.urdf",
        "LARM_LINK6",
        "pose",
    ),
    ("Kinova Jaco2 (continuous)", "kinova", None, "position"),
    ("UR5", "ur5", None, "position"),
    ("7R on a lift (hand-written)", HERE / "urdf/arm7_on_lift.urdf", None, "pose"),
    ("7R continuous (hand-written)", HERE / "urdf/arm7_continuous.urdf", None, "pose"),
    ("7R continuous on a lift (hand-written)", HERE / "urdf/arm7_continuous_on_lift.urdf", None, "pose"),
]

DT = 1e-3
SETTLE = 2.0  # errors count from this time on [s]
PINK_GAINS = (0.1, 0.3, 1.0)


def start_near_limits(robot: fi.Robot) -> np.ndarray:
    """The default pose with the two joints of largest range moved to 0.03 from their upper limit."""
    q0 = robot.default_q0.copy()
    span = np.where(np.isfinite(robot.upper - robot.lower), robot.upper - robot.lower, -1.0)
    for j in np.argsort(-span)[:2]:
        if span[j] > 0:
            q0[j] = robot.upper[j] - 0.03
    return q0


def targets(robot: fi.Robot, q0: np.ndarray, task: str, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    T0 = robot.pose(q0)
    first = fi.circle(np.zeros(3), 0.08, normal=(1, 0, 0), period=5.0)
    traj = fi.circle(T0.translation - first.position(0.0), 0.08, normal=(1, 0, 0), period=5.0)  # starts at the tip
    t = np.arange(steps) * DT
    P, V = traj.position(t), traj.velocity(t)
    if task == "pose":
        V = np.hstack([V, np.zeros_like(V)])
    return P, V, T0.rotation.copy()


def joint_coordinates(robot: fi.Robot, qp: np.ndarray) -> np.ndarray:
    """Our joint coordinates from a Pinocchio configuration (angle for continuous joints)."""
    out = np.empty(robot.dof)
    for k in range(robot.dof):
        jm = robot.model.joints[k + 1]
        iq = jm.idx_q
        out[k] = np.arctan2(qp[iq + 1], qp[iq]) if jm.nq == 2 else qp[iq]
    return out


def run_ours(robot, ctrl, q0, P, V, R0, task):
    steps = P.shape[0]
    Q, U, E, T = np.empty((steps, robot.dof)), np.empty((steps, robot.dof)), np.empty(steps), np.empty(steps)
    q = q0.copy()
    ctrl.reset(q)
    H = np.eye(4)
    H[:3, :3] = R0
    for k in range(steps):
        if task == "pose":
            H[:3, 3] = P[k]
            target = H
        else:
            target = P[k]
        Q[k] = q
        t0 = time.perf_counter()
        u = ctrl.step(q, target, V[k])
        T[k] = time.perf_counter() - t0
        E[k] = ctrl.position_error
        U[k] = u
        q = q + DT * u
    return Q, U, E, T


def unchecked_us(robot, ctrl, q, P, V, R0, task, calls=2000):
    """Median µs of ``step_unchecked`` (no input validation) at q, for reference."""
    rot = R0 if task == "pose" else None
    ctrl.reset(q)
    times = np.empty(calls)
    for k in range(calls):
        t0 = time.perf_counter()
        ctrl.step_unchecked(q, P[k], rot, V[k])
        times[k] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def run_pink(robot, q0, P, R0, task, gain):
    import pink
    from pink.tasks import FrameTask

    steps = P.shape[0]
    config = pink.Configuration(robot.model, robot.model.createData(), robot.to_pinocchio(q0).copy())
    ft = FrameTask(robot.tip, position_cost=1.0, orientation_cost=1.0 if task == "pose" else 0.0, gain=gain)
    Q, U, E, T = np.empty((steps, robot.dof)), np.empty((steps, robot.dof)), np.empty(steps), np.empty(steps)
    for k in range(steps):
        Q[k] = joint_coordinates(robot, config.q)
        E[k] = np.linalg.norm(P[k] - config.get_transform_frame_to_world(robot.tip).translation)
        t0 = time.perf_counter()
        ft.set_target(pin.SE3(R0, P[k]))
        v = pink.solve_ik(config, [ft], DT, solver="quadprog", safety_break=False)
        config.integrate_inplace(v, DT)
        T[k] = time.perf_counter() - t0
        U[k] = v
    return Q, U, E, T


def row(robot, Q, U, E, T):
    after = np.arange(len(E)) * DT >= SETTLE
    viol = (robot.lower - 1e-9 > Q) | (robot.upper + 1e-9 < Q) | (np.abs(U) > robot.velocity_limit + 1e-9)
    return {
        "rms": float(np.sqrt(np.mean(E[after] ** 2))),
        "peak": float(E[after].max()),
        "speed": float(np.max(np.abs(U) / robot.velocity_limit)),
        "acc": float(np.abs(metrics.joint_acceleration(U, DT)).max()),
        "flips": metrics.sign_flip_rate(U, DT),
        "violations": int(viol.any(axis=1).sum()),
        "us": float(np.median(T) * 1e6),
    }


def stretch_table() -> list[str]:
    """The Panda pose stretch (``scenarios.singular``): default settings vs the unconstrained law."""
    from filtered_ik.trajectories.scenarios import singular

    panda = fi.load_robot("panda")
    sc = singular(panda, "pose")
    runs = {
        "filtered, defaults (limits on, floor law)": fi.FilteredInverseController(panda, DT, task="pose"),
        "filtered, earlier real-arm law (limits on, Γ = 10/dt)": fi.FilteredInverseController(
            panda, DT, task="pose", gamma=10.0 / DT, limit_demand=0.0
        ),
        "filtered, paper Γ = 1.5e5, no limits": fi.FilteredInverseController(
            panda, DT, task="pose", gamma=1.5e5, limits=[]
        ),
        "filtered, paper Γ, limits on": fi.FilteredInverseController(panda, DT, task="pose", gamma=1.5e5),
        "DLS, defaults (limits on)": fi.DLSController(panda, DT, task="pose"),
    }
    out = [
        "",
        "Panda pose stretch (`filtered-ik run --robot panda --task pose --trajectory singular`, 20 s, "
        "10 % beyond reach twice; URDF velocity limit 2.175–2.61 rad/s):",
        "",
        "| controller | peak q̇/v_max | peak q̈ [rad/s²] | flips/s (max joint) | tracking lost (‖e‖ > 1 cm) "
        "| final ‖e‖ [m] |",
        "|---|---|---|---|---|---|",
    ]
    for label, ctrl in runs.items():
        log = fi.simulate(panda, ctrl, sc.trajectory, sc.q0)
        s = log.summary()
        lost = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in s.lost)
        out.append(
            f"| {label} | {np.max(np.abs(log.dq) / panda.velocity_limit):.2f} | {s.peak_joint_acceleration:.3g} "
            f"| {s.sign_flip_rate:.1f} | {lost} | {s.final_error:.1e} |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--out", default="results/real_arms.md")
    ap.add_argument("--page", type=Path, default=None, help=f"page with the markers, e.g. {DOCS / 'real-arms.md'}")
    ap.add_argument("--no-page", action="store_true", help="write --out only (the default without --page)")
    args = ap.parse_args()
    if not args.duration > SETTLE:
        ap.error(f"--duration must exceed the {SETTLE:g} s the errors are measured after (got {args.duration:g})")
    warnings.simplefilter("ignore", fi.errors.FilteredIKWarning)
    steps = round(args.duration / DT) + 1

    panda = fi.load_robot("panda")
    q0 = start_near_limits(panda)
    P, V, R0 = targets(panda, q0, "pose", steps)
    tuned = {g: row(panda, *run_pink(panda, q0, P, R0, "pose", g))["rms"] for g in PINK_GAINS}
    gain = min(tuned, key=tuned.get)

    backend = fi.FilteredInverseController(panda).estimator.backend
    lines = [
        f"Machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"{platform.system()} {platform.release()}, Python {platform.python_version()}; "
        f"load average {os.getloadavg()[0]:.1f} (shared machine). Code path: filtered inverse `{backend}`; "
        f"Pink {__import__('pink').__version__} with quadprog, FrameTask gain {gain:g} "
        f"(rms error on the Panda: " + ", ".join(f"{g:g}: {e:.1e} m" for g, e in tuned.items()) + "). "
        f"dt = 1 ms, {args.duration:g} s, circle r = 0.08 m, start 0.03 from two position limits.",
        "",
        "| arm (n joints) | task | method | rms ‖e‖ [m] | peak ‖e‖ [m] | peak q̇/v_max | peak q̈ [rad/s²] "
        "| flips/s | steps violating a limit | µs/step | µs/step unchecked |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    summary = []
    for label, source, tip, task in CASES:
        robot = fi.load_robot(source, tip=tip)
        q0 = start_near_limits(robot)
        P, V, R0 = targets(robot, q0, task, steps)
        controllers = {
            "filtered": fi.FilteredInverseController(robot, DT, task=task, posture_gain=0.0),
            "filtered (no limits)": fi.FilteredInverseController(
                robot, DT, task=task, posture_gain=0.0, limits=[]
            ),
            "DLS": fi.DLSController(robot, DT, task=task, posture_gain=0.0),
        }
        results = {}
        for method, ctrl in controllers.items():
            results[method] = row(robot, *run_ours(robot, ctrl, q0, P, V, R0, task))
            results[method]["unchecked"] = unchecked_us(robot, ctrl, q0, P, V, R0, task)
        results["Pink"] = row(robot, *run_pink(robot, q0, P, R0, task, gain))
        for method, r in results.items():
            unchecked = f"{r['unchecked']:.0f}" if "unchecked" in r else "–"
            lines.append(
                f"| {label} ({robot.dof}) | {task} | {method} | {r['rms']:.1e} | {r['peak']:.1e} "
                f"| {r['speed']:.2f} | {r['acc']:.3g} | {r['flips']:.1f} | {r['violations']} "
                f"| {r['us']:.0f} | {unchecked} |"
            )
        f, p = results["filtered"], results["Pink"]
        summary.append(
            (label, task, f["violations"], f["rms"] / p["rms"], p["us"] / f["us"], p["us"] / f["unchecked"])
        )
        print(
            f"{label:40s} {task:8s} filtered rms {f['rms']:.1e} viol {f['violations']}  Pink rms {p['rms']:.1e}  "
            f"error ratio {f['rms'] / p['rms']:.2f}  speed-up {p['us'] / f['us']:.1f}×",
            flush=True,
        )
    worst_err = max(s[3] for s in summary)
    min_speed = min(s[4] for s in summary)
    min_speed_unchecked = min(s[5] for s in summary)
    lines += [
        "",
        f"{len(summary)} cases. Filtered with limits: steps violating a limit "
        f"{sum(s[2] for s in summary)} in total; "
        f"rms error / Pink's ≤ {worst_err:.2f}; Pink's µs/step / ours ≥ {min_speed:.1f}× with `step()`, "
        f"≥ {min_speed_unchecked:.1f}× with `step_unchecked`.",
    ]
    lines += stretch_table()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    if args.page is not None and not args.no_page:
        try:
            replace_block(args.page, "real-arms-table", "\n".join(lines))
        except MissingBlockError as exc:
            raise SystemExit(f"real_arms: {exc}") from None
        print(f"updated {args.page}")


if __name__ == "__main__":
    main()
