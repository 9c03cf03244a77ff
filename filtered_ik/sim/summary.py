"""Headline metrics of a run (:class:`Summary`): errors after the settle time, lost-tracking
intervals, joint speed and effort, limit margins, and what a physics plant measured."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import metrics
from .record import RunRecord

#: Lost-tracking intervals closer than this are reported as one [s].
MERGE_GAP = 0.1


@dataclass(frozen=True)
class Summary:
    """Metrics of a run.

    The first ``settle_time`` seconds (the initial transient) are left out of the peak, RMS and
    lost-tracking figures; a run no longer than ``settle_time`` is judged as a whole (and the
    text says so).

    Attributes:
        final_error: ‖e‖ at the last step [m].
        peak_error: max ‖e‖ after the settle time [m].
        rms_error: RMS of ‖e‖ after the settle time [m].
        min_manipulability: min w over the run.
        peak_joint_speed: max |dq_i| over joints and steps [rad/s].
        lost: Intervals (start, end) [s] after the settle time where ‖e‖ > ``lost_threshold``
            [m] or, for pose tasks, the rotation error > ``rot_threshold`` [rad]; intervals
            less than :data:`MERGE_GAP` apart are merged.
        steps: Number of steps logged.
        final_rot_error: Orientation error at the last step [rad] (0 for position tasks).
        peak_rot_error: max orientation error after the settle time [rad].
        position_limited_steps / velocity_limited_steps: Logged steps where a position- / a
            velocity-type limit changed the command.
        settle_time: The transient left out [s] (0 when the run is not longer than it).
        duration: Time of the last logged step [s].
        pose: Whether the orientation was tracked (pose task).
        physics: Metrics only a plant has (true error, torque, saturation, flail, chatter; see
            :class:`~filtered_ik.sim.plant_metrics.PlantMetrics`), None for the built-in loop.
        required_torque: Joint torque the logged motion needs by inverse dynamics, ×limit
            (:class:`~filtered_ik.sim.plant_metrics.RequiredTorque`), when it was computed.
        peak_joint_acceleration: max |q̈_i| of the command, Δu/Δt between logged ticks [rad/s²]
            (:mod:`filtered_ik.sim.metrics`).
        sign_flip_rate: Command sign flips per joint per second, the largest over joints [1/s].
        mean_command_change: Mean over logged ticks of max_i |Δu_i| [rad/s].
        min_position_margin: Smallest distance to a joint position limit over the run [rad or m]
            (negative: a limit was left; inf for unlimited joints).
        min_velocity_margin: Smallest v_max − |u| over the run [rad/s] (negative: over a limit).
        other_limited_steps: Logged steps where another kind of limit (acceleration, a user's
            kind: :attr:`~filtered_ik.limits.Limit.logged_as` ``"other"``) changed the command.
    """

    final_error: float
    peak_error: float
    rms_error: float
    min_manipulability: float
    peak_joint_speed: float
    lost: tuple[tuple[float, float], ...]
    steps: int
    final_rot_error: float
    position_limited_steps: int
    velocity_limited_steps: int
    lost_threshold: float
    peak_rot_error: float = 0.0
    rot_threshold: float = 0.05
    settle_time: float = 2.0
    duration: float = 0.0
    pose: bool = False
    physics: Any = None
    required_torque: Any = None
    peak_joint_acceleration: float = math.nan
    sign_flip_rate: float = math.nan
    mean_command_change: float = math.nan
    min_position_margin: float = math.nan
    min_velocity_margin: float = math.nan
    other_limited_steps: int = 0

    @staticmethod
    def of(
        log: RunRecord, lost_threshold: float = 0.01, settle_time: float = 2.0, rot_threshold: float = 0.05
    ) -> Summary:
        n = len(log)
        pose = log.meta.get("task") == "pose"
        if n == 0:
            return Summary(
                math.nan, math.nan, math.nan, math.nan, math.nan, (), 0, math.nan, 0, 0, lost_threshold,
                math.nan, rot_threshold, settle_time, 0.0, pose,
            )  # fmt: skip
        duration = float(log.t[-1])
        settle = settle_time if duration > settle_time else 0.0
        # strictly after: the tick at t = settle is still the start transient (trajectory II's
        # peak error sat exactly at t = 2 s)
        after = log.t > settle if settle > 0 else np.ones(n, dtype=bool)
        e = log.error[after]
        lost_mask = np.zeros(n, dtype=bool)
        lost_mask[after] = e > lost_threshold
        if pose:
            lost_mask[after] |= log.rot_error[after] > rot_threshold
        return Summary(
            final_error=float(log.error[-1]),
            peak_error=float(e.max()),
            rms_error=float(np.sqrt(np.mean(e**2))),
            min_manipulability=float(log.manipulability.min()),
            peak_joint_speed=float(np.abs(log.dq).max()),
            lost=_merge(_intervals(log.t, lost_mask), MERGE_GAP),
            steps=n,
            final_rot_error=float(log.rot_error[-1]),
            position_limited_steps=int(log.position_limited.sum()),
            velocity_limited_steps=int(log.velocity_limited.sum()),
            lost_threshold=lost_threshold,
            peak_rot_error=float(log.rot_error[after].max()),
            rot_threshold=rot_threshold,
            settle_time=settle,
            duration=duration,
            pose=pose,
            **_plant_summary(log, lost_threshold, settle_time),
            peak_joint_acceleration=float(np.abs(log.acceleration).max()),
            sign_flip_rate=metrics.sign_flip_rate(log.dq, log.log_period),
            mean_command_change=metrics.mean_command_change(log.dq),
            min_position_margin=float(log.position_margin.min()),
            min_velocity_margin=float(log.velocity_margin.min()),
            other_limited_steps=int(log.other_limited.sum()),
        )

    def lines(self) -> list[str]:
        """Human-readable lines."""
        window = f"t>{self.settle_time:g} s" if self.settle_time else "whole run"

        def row(label: str, text: str) -> str:
            return f"{label:<20} {text}"

        out = [
            row("steps", f"{self.steps} ({self.duration:g} s)"),
            row("final error", f"{self.final_error:.3e} m"),
            row(f"peak error ({window})", f"{self.peak_error:.3e} m"),
            row(f"rms error ({window})", f"{self.rms_error:.3e} m"),
            row("min manipulability", f"{self.min_manipulability:.3e}"),
            row("peak joint speed", f"{self.peak_joint_speed:.3f} rad/s"),
            row("peak joint accel.", f"{self.peak_joint_acceleration:.3e} rad/s²"),
            row("sign flips", f"{self.sign_flip_rate:.1f} /s (max over joints)"),
            row("mean |Δu| per tick", f"{self.mean_command_change:.3e} rad/s"),
            row(
                "min limit margin",
                f"position {self.min_position_margin:.3e} rad, velocity {self.min_velocity_margin:.3e} rad/s",
            ),
        ]
        if self.pose:
            out.append(row("final rot. error", f"{self.final_rot_error:.3e} rad"))
            out.append(row(f"peak rot. error ({window})", f"{self.peak_rot_error:.3e} rad"))
        if self.position_limited_steps or self.velocity_limited_steps or self.other_limited_steps:
            other = f", other {self.other_limited_steps}" if self.other_limited_steps else ""
            out.append(
                row(
                    "limited steps",
                    f"position {self.position_limited_steps}, velocity {self.velocity_limited_steps}{other}",
                )
            )
        crit = f"‖e‖ > {self.lost_threshold:g} m" + (
            f" or rot. error > {self.rot_threshold:g} rad" if self.pose else ""
        )
        if self.lost:
            spans = ", ".join(f"{a:.2f}–{b:.2f} s" if b > a else f"at {a:.2f} s" for a, b in self.lost[:6])
            more = f" (+{len(self.lost) - 6} more)" if len(self.lost) > 6 else ""
            out.append(f"tracking lost ({crit}): {spans}{more}")
        else:
            since = f"after t = {self.settle_time:g} s" if self.settle_time else "over the whole run"
            held = crit.replace(">", "≤").replace(" or ", " and ")
            out.append(f"tracking held ({held} {since})")
        if self.physics is not None:
            out += self.physics.lines()
        if self.required_torque is not None:
            out.append(self.required_torque.line())
        return out


def _merge(spans: tuple[tuple[float, float], ...], gap: float) -> tuple[tuple[float, float], ...]:
    """Intervals with gaps shorter than ``gap`` [s] joined."""
    out: list[tuple[float, float]] = []
    for a, b in spans:
        if out and a - out[-1][1] < gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return tuple(out)


def _plant_summary(log: RunRecord, lost_threshold: float, settle_time: float) -> dict[str, Any]:
    if log.physics is None and "required_torque" not in log.meta:
        return {}
    from .plant_metrics import plant_summary_fields

    return plant_summary_fields(log, lost_threshold, settle_time)


def _intervals(t: np.ndarray, mask: np.ndarray) -> tuple[tuple[float, float], ...]:
    if not mask.any():
        return ()
    edges = np.diff(mask.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return tuple((float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True))
