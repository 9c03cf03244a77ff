#!/usr/bin/env python3
"""The servo with the filtered inverse next to MoveIt Servo's rule (pinv + condition-number
scaling, halting at κ = 30) on the same push-out streams: Panda, UR5, Kinova.

    python scripts/servo_vs_moveit.py --out DIR [--rate 250] [--speed 0.2] [--arms panda,ur5,kinova]

Each arm gets the out leg of the ``push-out`` stream (``filtered_ik.servo.streams.push_out``: the
tool straight out from the shoulder at ``--speed`` until the target would be 0.3 m past full
reach), then the start pose as a goal, run lock-step on the ideal arm through
``filtered_ik.servo.Servo`` with the same limits (URDF position and velocity, 10 rad/s²) and the
same clamp, once with the filtered inverse and once with the pseudoinverse scaled by
``filtered_ik.servo.moveit_rule.moveit_velocity_scale`` (MoveIt Servo's defaults 17 / 30 / 2).
Reported per run:

* how far out it gets: the largest shoulder-to-tip distance along the push direction [m], the
  smallest σ_min and the largest κ of the 6×n Jacobian on the way;
* ``halted``: time the MoveIt rule held the command at zero (κ ≥ 30) [s];
* time-to-goal: at the reversal the stream switches to a pose target at the start pose (the
  goal, resent for 6 s); the time until the tip is within 1 cm of it [s] ("never" if not);
* the peak joint speed as a fraction of the URDF limit.

Writes ``servo_vs_moveit.json`` and ``servo_vs_moveit.md`` into ``--out`` and prints the table.
Deterministic (a fake clock), so not a timing benchmark.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import filtered_ik as fi
from filtered_ik.controllers.base import StepReport
from filtered_ik.servo import KinematicRobot, Servo, servo_limits
from filtered_ik.servo.moveit_rule import moveit_velocity_scale
from filtered_ik.servo.streams import CommandStream, Segment, push_direction, push_out

GOAL_RADIUS = 0.01
"""The back leg's goal: the tip within this of its start [m]."""


class MoveItRuleController(fi.PseudoInverseController):
    """The pseudoinverse command scaled by MoveIt Servo's singularity rule each tick."""

    name = "pinv+moveit"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.scale = 1.0
        self.rule = "ok"

    def tick(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray | None, v_des: np.ndarray
    ) -> StepReport:
        report = super().tick(q, position, rotation, v_des)
        v = v_des + self.lam * self.error  # the task velocity this tick commands
        J = self.robot.jacobian(q, self.task)
        self.scale, self.rule = moveit_velocity_scale(
            J, v, jacobian_after=lambda dq: self.robot.jacobian(q + dq, self.task)
        )
        return report._replace(u=report.u * self.scale)


def run(robot: fi.Robot, method: str, rate: float, speed: float) -> dict[str, Any]:
    dt = 1.0 / rate
    limits = servo_limits(robot)
    if method == "filtered":
        ctrl: fi.Controller = fi.FilteredInverseController(robot, dt, task="pose", limits=limits)
    else:
        ctrl = MoveItRuleController(robot, dt, task="pose", limits=limits)
    clock = [0.0]
    servo = Servo(ctrl, KinematicRobot(robot, dt), clock=lambda: clock[0])
    out = push_out(robot, speed=speed)  # its out leg, then the start pose as the goal
    reverse = out.segments[1].t
    start = robot.pose(robot.default_q0)
    stream = CommandStream(
        [out.segments[0], Segment(reverse, "pose", start.homogeneous.copy()), Segment(reverse + 6.0, "stop", None)]
    )
    d = push_direction(robot)
    start_tip = start.translation.copy()
    steps = round((stream.duration + servo.timeout + servo.deceleration_time + 0.5) / dt)
    radial, sigma, kappa, speeds, halted = [], [], [], [], 0
    goal_time: float | None = None
    for k in range(steps):
        t = k * dt
        clock[0] = t
        cmd = stream.command(t, stamp=t, seq=k)
        if cmd is not None:
            servo.submit(cmd)
        servo.step_once(t)
        snap = servo.snapshot()
        tip = snap.tip[:3, 3]
        radial.append(float((tip - start_tip) @ d))  # progress along the push
        s = np.linalg.svd(robot.jacobian(snap.q, "pose"), compute_uv=False)
        sigma.append(float(s[-1]))
        kappa.append(float(s[0] / s[-1]) if s[-1] > 0 else np.inf)
        speeds.append(float(np.max(np.abs(snap.u) / robot.velocity_limit)))
        if isinstance(ctrl, MoveItRuleController) and ctrl.rule == "halt":
            halted += 1
        if goal_time is None and t > reverse and np.linalg.norm(tip - start_tip) < GOAL_RADIUS:
            goal_time = t - reverse
    return {
        "arm": robot.name,
        "method": method,
        "max_out_m": max(radial),
        "min_sigma": min(sigma),
        "max_kappa": max(kappa),
        "halted_s": halted * dt,
        "time_to_goal_s": goal_time,
        "peak_speed_fraction": max(speeds),
        "final_status": servo.status.name,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--rate", type=float, default=250.0, help="servo rate [Hz] [250]")
    ap.add_argument("--speed", type=float, default=0.2, help="push-out speed [m/s] [0.2]")
    ap.add_argument("--arms", default="panda,ur5,kinova", help="comma-separated bundled arms")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for arm in a.arms.split(","):
        robot = fi.load_robot(arm.strip())
        for method in ("filtered", "pinv+moveit"):
            rows.append(run(robot, method, a.rate, a.speed))
            print(f"{arm} {method}: done", file=sys.stderr)
    (a.out / "servo_vs_moveit.json").write_text(json.dumps(rows, indent=2))
    lines = [
        f"Push-out at {a.speed:g} m/s to 0.3 m past reach, then the start pose as the goal; "
        f"{a.rate:g} Hz lock-step on the ideal arm.",
        "",
        "| arm | method | out [m] | min σ | max κ | halted [s] | time to goal [s] | peak speed / limit | end |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        goal = "never" if r["time_to_goal_s"] is None else f"{r['time_to_goal_s']:.2f}"
        lines.append(
            f"| {r['arm']} | {r['method']} | {r['max_out_m']:.3f} | {r['min_sigma']:.4f} | {r['max_kappa']:.0f} | "
            f"{r['halted_s']:.2f} | {goal} | {r['peak_speed_fraction']:.2f} | {r['final_status']} |"
        )
    text = "\n".join(lines) + "\n"
    (a.out / "servo_vs_moveit.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
