"""Ideal plant vs MuJoCo physics: Panda and UR5, circle and stretch, filtered / DLS / pinv.

For each arm, trajectory and controller: the ideal plant q̇ = u, the MuJoCo plant (feed-forward
servo, gravity, torque limits from the URDF effort, default armature) with exact sensors, and
with 1e-4 rad of sensor noise. Prints a Markdown table (docs/physics.md, between its
``physics-table`` markers, which a full run updates), the code path (numba-compiled estimator or
numpy), the machine, and the plant loop's overhead beyond the physics and controller steps.

    python scripts/physics_table.py [--quick] [--out table.md] [--page docs/physics.md] [--no-page]

A ``--quick`` run leaves the page alone unless ``--page`` is given.

Torque for ideal rows is what the logged motion would need (Pinocchio RNEA), ×limit.
Everything goes through the public API (load_robot, simulate, MujocoPlant).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from doc_blocks import DOCS, MissingBlockError, replace_block

from filtered_ik.controllers import CONTROLLERS
from filtered_ik.estimator import compiled
from filtered_ik.plant.mujoco import MujocoPlant
from filtered_ik.robot.bundled import load_robot
from filtered_ik.sim.log import SimulationError
from filtered_ik.sim.plant_metrics import chatter, flail_mask, required_torque
from filtered_ik.sim.runner import simulate
from filtered_ik.trajectories.base import WithOrientation
from filtered_ik.trajectories.scenarios import resolve_trajectory

DT = 1e-3
SCENARIOS = (  # (label, trajectory name, task); `singular` is the full stretch except the UR5 pose task
    ("circle, pose", "circle", "pose"),
    ("stretch, position", "singular", "position"),
    ("singular, pose", "singular", "pose"),
)
CONTROLLER_NAMES = ("filtered", "dls", "pinv")
VARIANTS = (("ideal", None), ("physics", 0.0), ("physics + noise 1e-4 rad", 1e-4))


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def _row(arm: str, label: str, ctrl: str, variant: str, log, robot) -> str:  # type: ignore[no-untyped-def]
    s = log.summary()
    ph = s.physics
    if ph is None:
        rt = required_torque(robot, log)
        torque = "—" if rt.ratio is None else f"{rt.ratio:.3g} (needed)"
        sat = "—"
        pose = log.meta.get("task") == "pose"
        mask = flail_mask(log.t, log.error, log.rot_error if pose else None, np.zeros(len(log), bool), log.p_des)
        mask &= log.t >= 2.0
        flail = f"{log.t[np.argmax(mask)]:.1f} s" if mask.any() else "none"
        err_rms, err_final, qd = s.rms_error, s.final_error, s.peak_joint_speed
        chat = float(chatter(log.dq, DT).max())
    else:
        torque = "—" if ph.peak_torque_ratio is None else f"{ph.peak_torque_ratio:.2f}"
        sat = f"{100 * ph.saturated_share:.1f} %"
        flail = "none" if ph.flail_time is None else f"{ph.flail_time:.1f} s"
        err_rms, err_final, qd = ph.true_rms_error, ph.true_final_error, ph.peak_true_joint_speed
        chat = ph.chatter
    partial = " (stopped)" if log.partial else ""
    return (
        f"| {arm} | {label} | {ctrl} | {variant}{partial} | {1e3 * err_rms:.3g} | {1e3 * err_final:.3g} | "
        f"{qd:.3g} | {torque} | {sat} | {flail} | {chat:.2f} |"
    )


def _run(robot, name: str, task: str, ctrl_name: str, noise: float | None, duration: float | None):  # type: ignore[no-untyped-def]
    ctrl = CONTROLLERS[ctrl_name](robot, DT, task=task)
    traj, q0 = resolve_trajectory(name, robot, robot.default_q0, task=task)
    plant = None if noise is None else MujocoPlant(robot, DT, noise=noise)
    try:
        return simulate(robot, ctrl, traj, q0, duration, meta={"trajectory": name}, plant=plant)
    except SimulationError as exc:  # keep what was run (marked "stopped")
        return exc.log


def overhead(robot, duration: float = 2.0, repeats: int = 9) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """CPU time per tick [µs] of a plant run (simulate with a MujocoPlant, logging everything),
    of the bare closed loop (controller step + physics step, nothing else: no plant object, no
    log), of the controller steps alone (replayed on the logged q) and of the physics steps alone
    (mj_step1 + mj_step2); the overhead is (plant run − bare loop)/bare loop. Best of
    ``repeats`` (the machine is shared)."""
    ctrl = CONTROLLERS["filtered"](robot, DT, task="pose")
    traj, q0 = resolve_trajectory("circle", robot, robot.default_q0, task="pose")
    traj = WithOrientation(traj, robot.pose(q0).rotation.copy())
    steps = round(duration / DT) + 1
    t = np.arange(steps) * DT
    P, Rd = traj.position(t), traj.orientation(t)
    V = np.hstack([traj.velocity(t), traj.angular_velocity(t)])
    best = {"total": math.inf, "controller": math.inf, "physics": math.inf, "ideal": math.inf, "bare": math.inf}
    for _ in range(repeats):
        plant = MujocoPlant(robot, DT)
        t0 = time.process_time()
        log = simulate(robot, ctrl, traj, q0, duration, plant=plant)
        best["total"] = min(best["total"], time.process_time() - t0)
        t0 = time.process_time()
        simulate(robot, ctrl, traj, q0, duration)
        best["ideal"] = min(best["ideal"], time.process_time() - t0)
        ctrl.reset(q0)
        step, Q = ctrl.step_unchecked, log.q
        t0 = time.process_time()
        for k in range(steps):
            step(Q[k], P[k], Rd[k], V[k])
        best["controller"] = min(best["controller"], time.process_time() - t0)
        plant.reset(q0, 1)
        m, d, ctrl_in, n = plant.model, plant.data, log.physics.u, robot.dof
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        t0 = time.process_time()
        for k in range(steps):
            d.ctrl[:n] = ctrl_in[k]
            step1(m, d)
            step2(m, d)
        best["physics"] = min(best["physics"], time.process_time() - t0)
        plant.reset(q0, 1)
        ctrl.reset(q0)
        qpos, ctrl_a, ctrl_b = d.qpos, d.ctrl[:n], d.ctrl[n:]
        t0 = time.process_time()
        for k in range(steps):
            u = step(qpos, P[k], Rd[k], V[k])
            ctrl_a[:] = u
            ctrl_b[:] = u
            step1(m, d)
            step2(m, d)
        best["bare"] = min(best["bare"], time.process_time() - t0)
    per_tick = {k: 1e6 * v / steps for k, v in best.items()}
    per_tick["overhead"] = (best["total"] - best["bare"]) / best["bare"]
    per_tick["overhead_vs_separate"] = (best["total"] - best["controller"] - best["physics"]) / (
        best["controller"] + best["physics"]
    )
    return per_tick


def unstable_share(robot, armature: float, samples: int = 500, seed: int = 0) -> float:  # type: ignore[no-untyped-def]
    """Share of uniformly random configurations (inside the limits, ±π where unlimited) where the
    default 10 Hz servo is unstable at dt = 1 ms by MujocoPlant's own criterion (margin 1)."""
    plant = MujocoPlant(robot, DT, armature=armature)
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    bad = 0
    for q in rng.uniform(lo, hi, (samples, robot.dof)):
        plant.data.qpos[:] = q
        mujoco.mj_forward(plant.model, plant.data)
        bad += plant.servo_stability(1.0) >= 1.0
    return bad / samples


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 s per run instead of the trajectories' own length")
    ap.add_argument("--out", type=Path, help="also write the Markdown here")
    ap.add_argument("--page", type=Path, help="docs page to update (default: docs/physics.md; none with --quick)")
    ap.add_argument("--no-page", action="store_true", help="leave the docs page alone")
    args = ap.parse_args(argv)
    duration = 5.0 if args.quick else None
    path = "numba-compiled" if compiled.AVAILABLE else "numpy (numba not installed)"
    lines = [
        f"Code path: estimator {path}; MuJoCo {mujoco.__version__}, servo interface at 10 Hz, "
        f"armature 0.1 kg·m², dt = {DT:g} s. Machine: {_machine()}.",
        "",
        "| arm | trajectory, task | controller | plant | rms error t≥2 s [mm] | final error [mm] "
        "| peak \\|q̇\\| [rad/s] | peak \\|τ\\|/limit, t≥2 s | torque saturated | flail from | chatter [flips/s] |",
        "|" + "---|" * 11,
    ]
    t_start = time.perf_counter()
    for arm in ("panda", "ur5"):
        robot = load_robot(arm)
        for label, name, task in SCENARIOS:
            for ctrl_name in CONTROLLER_NAMES:
                for variant, noise in VARIANTS:
                    log = _run(robot, name, task, ctrl_name, noise, duration)
                    lines.append(_row(arm, label, ctrl_name, variant, log, robot))
                    print(lines[-1], flush=True)
    lines.append("")
    lines.append(
        "Error = true tip error (the plant's own kinematics) for physics rows; peak |q̇| = measured joint "
        "speed on physics, commanded on ideal; ideal torque = what the motion needs (RNEA) ×limit; flail: "
        "see filtered_ik/sim/plant_metrics.py. `singular, pose` is the stretch on the Panda and the wrist "
        "singularity sweep on the UR5 (filtered_ik/trajectories/scenarios.py)."
    )
    for arm in ("panda", "ur5"):
        o = overhead(load_robot(arm))
        lines.append(
            f"Plant loop overhead ({arm}, filtered, pose circle, 2 s, CPU time, best of 9): plant run "
            f"{o['total']:.1f} µs/tick vs bare controller + physics loop {o['bare']:.1f} µs/tick → "
            f"overhead {100 * o['overhead']:.0f} %. Separately: controller {o['controller']:.1f} + physics "
            f"{o['physics']:.1f} µs/tick (overhead against their sum {100 * o['overhead_vs_separate']:.0f} %); "
            f"the ideal loop {o['ideal']:.1f} µs/tick."
        )
    for arm in ("panda", "ur5"):
        robot = load_robot(arm)
        shares = {a: unstable_share(robot, a) for a in (0.0, 0.01, 0.1)}
        lines.append(
            f"Default 10 Hz servo unstable at dt = 1 ms ({arm}, 500 random configurations): "
            + ", ".join(f"{100 * v:.0f} % with armature {a:g} kg·m²" for a, v in shares.items())
            + "."
        )
    lines.append(f"Produced by scripts/physics_table.py in {time.perf_counter() - t_start:.0f} s.")
    text = "\n".join(lines) + "\n"
    print()
    print(text)
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    page = args.page or (None if args.quick else DOCS / "physics.md")
    if page is not None and not args.no_page:
        try:
            replace_block(page, "physics-table", text)
        except MissingBlockError as exc:
            print(f"physics_table: {exc}", file=sys.stderr)
            return 1
        print(f"updated {page}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
