"""Metrics of one benchmark run (one row of the results table).

Definitions (t_k = k·dt, N ticks, n joints, T = N·dt):

* window: ticks with t ≥ ``settle`` whose target the reachability oracle calls reachable
  (:mod:`~filtered_ik.experiments.benchmark.scenarios`);
* ``rms_error_m`` / ``max_error_m``: RMS and max of the true tip position error over the
  window [m]; ``rms_rot_error_rad`` likewise for the orientation (pose tasks) [rad];
* ``peak_joint_speed``: max |q̇_i| over joints and ticks t ≥ ``settle`` [rad/s], the arm's
  speed: measured by the plant on the physics variants, = u on the ideal plant (q̇ = u); this
  and the next five metrics also skip the start-up transient;
* ``peak_command_speed``: max |u_i| over the same ticks [rad/s], u the applied command;
* ``peak_speed_ratio``: max_i of the peak |q̇_i| / URDF velocity limit_i [1];
* ``peak_joint_accel``: max |u_i(t_k) − u_i(t_{k−1})| / dt [rad/s²];
* ``chatter_hz``: sign flips of u_i between consecutive ticks (both |u_i| > 1e-6 rad/s),
  summed over joints, divided by n·T [1/s per joint];
* ``position_violation_s`` / ``velocity_violation_s``: time with some joint outside its URDF
  position limits / with its speed (as ``peak_joint_speed``) above its URDF velocity limit [s];
* ``fault`` / ``fault_joint`` / ``fault_time_s``: the cause (``following error``, ``joint speed``,
  ``torque rate``), joint and time [s] of the plant's safety stop that ended the run (empty /
  NaN when none; see :class:`~filtered_ik.plant.mujoco.MujocoPlant`);
* ``saturated_share``: share of ticks with a joint at its torque limit (physics; NaN on the
  ideal plant);
* ``recovery_s``: the longest, over the times t_e where the target re-enters the reachable
  set, of the time until the error is back below 5 mm (and 0.05 rad) and stays so for
  0.25 s [s]; ``inf`` if it never does, NaN when the target never leaves the reachable set;
* ``us_per_step``: median wall time of ``controller.step`` [µs] (timing: excluded from
  determinism checks);
* ``run_s``: wall time of the whole run, scenario and oracle build included [s] (timing; set by
  :func:`~filtered_ik.experiments.benchmark.sweep.run_one`);
* ``completed``: fraction of the scenario simulated (< 1 when the run diverged or stopped).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from .loop import Trace
from .scenarios import Scenario

#: Error below which a run counts as recovered [m], [rad], and for how long it must stay [s].
RECOVERED = (5e-3, 5e-2, 0.25)
#: Commands smaller than this do not count as a sign [rad/s].
CHATTER_FLOOR = 1e-6
#: Columns that are wall-clock timings (not deterministic).
TIMING_COLUMNS = ("us_per_step", "run_s")


def recovery_time(t: np.ndarray, ok: np.ndarray, good: np.ndarray, hold: float) -> float:
    """Longest time from a re-entry of the reachable set (``ok`` rising) until ``good`` holds
    for ``hold`` [s]; ``inf`` if it never does, NaN without re-entries."""
    rises = np.flatnonzero(ok[1:] & ~ok[:-1]) + 1
    if rises.size == 0:
        return math.nan
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    need = max(1, round(hold / dt))
    worst = 0.0
    for r in rises:
        g = good[r:]
        if g.size < need:
            return math.inf
        run = np.convolve(g.astype(np.int32), np.ones(need, dtype=np.int32), mode="valid")
        hit = np.flatnonzero(run == need)
        if hit.size == 0:
            return math.inf
        worst = max(worst, float(hit[0]) * dt)
    return worst


def fault_fields(stop_reason: str) -> dict[str, Any]:
    """``fault``, ``fault_joint``, ``fault_time_s`` from a stop reason
    ``"fault: <cause> on joint <name> at t = <time> s"`` (empty and NaN for other stops)."""
    m = re.fullmatch(r"fault: (.+) on joint (.+) at t = ([0-9.eE+-]+) s", stop_reason)
    if m is None:
        return {"fault": "", "fault_joint": "", "fault_time_s": math.nan}
    return {"fault": m.group(1), "fault_joint": m.group(2), "fault_time_s": float(m.group(3))}


def compute(trace: Trace, scenario: Scenario, dt: float) -> dict[str, Any]:
    """The metrics (module doc) of ``trace`` on ``scenario`` at control period ``dt`` [s]."""
    robot = scenario.robot
    N = trace.t.size
    steps = round(scenario.duration / dt) + 1
    out: dict[str, Any] = {"completed": N / steps, "status": trace.stop_reason or "ok"} | fault_fields(
        trace.stop_reason
    )
    ph = trace.physics
    out["saturated_share"] = float(ph.saturated.mean()) if ph is not None and len(ph) else math.nan
    if N < 2:
        return out | {
            k: math.nan
            for k in (
                "rms_error_m",
                "max_error_m",
                "rms_rot_error_rad",
                "peak_joint_speed",
                "peak_command_speed",
                "peak_speed_ratio",
                "peak_joint_accel",
                "chatter_hz",
                "position_violation_s",
                "velocity_violation_s",
                "recovery_s",
                "us_per_step",
            )
        }
    ok = scenario.reachable(trace.t)
    window = ok & (trace.t >= scenario.settle)
    e, re = trace.error, trace.rot_error
    after = trace.t >= min(scenario.settle, float(trace.t[-1]))
    u = trace.u[after] if after.sum() >= 2 else trace.u
    measured = ph.qd if ph is not None and len(ph) == N else trace.u  # q̇ = u on the ideal plant
    qd = measured[after] if after.sum() >= 2 else measured
    vlim = np.where(robot.velocity_limit > 0, robot.velocity_limit, np.inf)
    signs = np.sign(np.where(np.abs(u) > CHATTER_FLOOR, u, 0.0))
    flips = int(((signs[1:] * signs[:-1]) < 0).sum())
    outside = ((trace.q[after] < robot.lower) | (trace.q[after] > robot.upper)).any(axis=1)
    too_fast = (np.abs(qd) > vlim).any(axis=1)
    good = (e <= RECOVERED[0]) & (re <= RECOVERED[1])
    return out | {
        "rms_error_m": float(np.sqrt(np.mean(e[window] ** 2))) if window.any() else math.nan,
        "max_error_m": float(e[window].max()) if window.any() else math.nan,
        "rms_rot_error_rad": float(np.sqrt(np.mean(re[window] ** 2))) if window.any() else math.nan,
        "peak_joint_speed": float(np.abs(qd).max()),
        "peak_command_speed": float(np.abs(u).max()),
        "peak_speed_ratio": float((np.abs(qd) / vlim).max()),
        "peak_joint_accel": float(np.abs(np.diff(u, axis=0)).max() / dt),
        "chatter_hz": flips / (robot.dof * u.shape[0] * dt),
        "position_violation_s": float(outside.sum() * dt),
        "velocity_violation_s": float(too_fast.sum() * dt),
        "recovery_s": recovery_time(trace.t, ok, good, RECOVERED[2]),
        "us_per_step": float(np.median(trace.step_s) * 1e6),
    }
