"""Metrics only a plant has, and the inverse-dynamics check of an ideal run.

Definitions (all on the plant's own record, ``log.physics``):

* **true error** — ‖p_d − p_tip‖ with p_tip from the plant's own kinematics (MuJoCo's body pose,
  or Pinocchio on the true q of a kinematic plant), next to the error the controller saw;
* **measured vs commanded joint speed** — peak |q̇_i| of the plant, and the RMS of ‖q̇ − u‖ over
  the run (u the command after the latency FIFO) [rad/s];
* **torque** — peak |τ_i|/effort_i over joints and ticks after the settle time (2 s: the start,
  where the controllers jump from rest to their first command, is excluded as for the peak
  error), and the share of all ticks in which some joint was at its torque limit;
* **flail** — a tick is *flailing* when the arm is out of the servo's control the way a real
  arm's safety stops define it (:class:`~filtered_ik.plant.mujoco.MujocoPlant`): (a) a joint's
  following error |q_c − q| exceeds 0.2 rad, with q_c = q(0) + dt·Σ u the commanded position
  (a servo that cannot hold its weight or follow the command: a sagging lift, a wound-up
  reference), or (b) a joint's measured speed exceeds 1.2 × its URDF velocity limit (runaway),
  or (c) on a pose task the true orientation error exceeds 2 rad. Reported as the first such
  time after the settle time (2 s) and the share of ticks after it. On a plant with the stops
  on, a run ends at the first fault, so this reads the same cases on runs with them off;
  validated on labelled runs (normal tracking silent; a sagging lift and a runaway windup
  flagged: tests/test_plant_metrics.py). It replaces a saturated-and-diverging heuristic that
  fired on normal tracking at the stretch and missed a lift that could not hold its weight;
* **command chatter** — sign flips of each joint's command u_i per second, ignoring commands
  below 1e-6 rad/s; the maximum over joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import pinocchio as pin

from .record import RunRecord

if TYPE_CHECKING:
    from ..robot.model import Robot

_Run = TypeVar("_Run", bound=RunRecord)

FLAIL_ROTATION = 2.0
"""Orientation error above which a pose task is flailing [rad]."""
FLAIL_FOLLOWING_ERROR = 0.2
"""Following error |q_c − q| above which a joint is out of control [rad] (the plant's stop)."""
FLAIL_SPEED_FACTOR = 1.2
"""Measured speed above this × the URDF velocity limit is a runaway (the plant's stop)."""
CHATTER_DEADBAND = 1e-6
"""Commands smaller than this are not counted as a sign [rad/s]."""


def chatter(dq: np.ndarray, dt: float) -> np.ndarray:
    """Sign flips per second of each column of ``dq`` (N, n) [1/s], ignoring |dq| ≤ 1e-6 rad/s."""
    n_rows, n = dq.shape
    duration = max(n_rows - 1, 1) * dt
    out = np.zeros(n)
    for i in range(n):
        s = np.sign(dq[:, i])
        s = s[np.abs(dq[:, i]) > CHATTER_DEADBAND]
        out[i] = np.count_nonzero(s[1:] != s[:-1]) / duration if s.size > 1 else 0.0
    return out


def following_error(q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """|q_c − q| per tick and joint (N, n) [rad], q_c(t_k) = q(t_0) + dt·Σ_{j<k} u_j the commanded
    position (the integral of the applied command ``u``, as a drive's motion generator holds it)."""
    qc = np.empty_like(q)
    qc[0] = q[0]
    if q.shape[0] > 1:
        qc[1:] = q[0] + dt * np.cumsum(u[:-1], axis=0)
    return np.abs(qc - q)


def flail_mask(
    q: np.ndarray,
    qd: np.ndarray,
    u: np.ndarray,
    dt: float,
    velocity_limit: np.ndarray,
    rot_error: np.ndarray | None = None,
) -> np.ndarray:
    """Ticks where the arm flails (see the module docstring) (N,) bool: true q (N, n), measured
    q̇ (N, n), applied command u (N, n) [rad/s], period dt [s], URDF velocity limits (n,)
    [rad/s] (``inf`` or 0 where none), orientation error (N,) [rad] of a pose task or None."""
    mask: np.ndarray = np.asarray((following_error(q, u, dt) > FLAIL_FOLLOWING_ERROR).any(axis=1))
    vlim = np.asarray(velocity_limit, dtype=float)
    checked = np.isfinite(vlim) & (vlim > 0)
    if checked.any():
        mask |= (np.abs(qd[:, checked]) > FLAIL_SPEED_FACTOR * vlim[checked]).any(axis=1)
    if rot_error is not None:
        mask |= rot_error > FLAIL_ROTATION
    return mask


def _period(log: RunRecord) -> float:
    """The log's control period [s]: its meta's ``dt``, else its first time step (a one-sample
    log, e.g. a run stopped at its first tick, has only the meta's)."""
    dt = log.meta.get("dt")
    if dt is None:
        dt = log.t[1] - log.t[0] if len(log.t) > 1 else 1.0
    return float(dt)


@dataclass(frozen=True)
class PlantMetrics:
    """Summary of a plant run (see the module docstring for the definitions).

    Attributes:
        plant: Plant name and interface, e.g. ``"mujoco (servo)"``.
        true_final_error / true_peak_error / true_rms_error: True tip error at the end, peak and
            RMS after the settle time [m].
        true_final_rot_error: True orientation error at the end [rad] (pose tasks, else None).
        seen_vs_true_gap: max |‖e_seen‖ − ‖e_true‖| over the run [m] (sensor noise shows here).
        peak_true_joint_speed: max |q̇_i| of the plant [rad/s].
        speed_tracking_rms: RMS over ticks of ‖q̇ − u‖ [rad/s].
        peak_torque: max |τ_i| after the settle time [N·m] (None without dynamics).
        peak_torque_ratio: max |τ_i|/effort_i after the settle time (None without dynamics or
            without effort limits).
        saturated_share: Share of ticks with a joint at its torque limit (0 without dynamics).
        flail_time: First flailing tick after the settle time [s], None if none.
        flail_share: Share of ticks after the settle time that flail.
        settle_time: Start of the window of the "after the settle time" figures [s] (ticks
            strictly after it); 0 when the run is not longer than it (the whole run counts).
        chatter: Max over joints of the command's sign flips per second [1/s].
    """

    plant: str
    true_final_error: float
    true_peak_error: float
    true_rms_error: float
    true_final_rot_error: float | None
    seen_vs_true_gap: float
    peak_true_joint_speed: float
    speed_tracking_rms: float
    peak_torque: float | None
    peak_torque_ratio: float | None
    saturated_share: float
    flail_time: float | None
    flail_share: float
    chatter: float
    settle_time: float = 0.0

    @staticmethod
    def of(log: RunRecord, lost_threshold: float = 0.01, settle_time: float = 2.0) -> PlantMetrics:
        tr = log.physics
        if tr is None:
            raise ValueError("the log has no plant record (run with plant=...)")
        meta = tr.meta
        label = str(meta.get("plant", "plant")) + (f" ({meta['interface']})" if "interface" in meta else "")
        settle = settle_time if float(log.t[-1]) > settle_time else 0.0  # a short run counts whole
        after = log.t > settle if settle > 0 else np.ones(len(log), dtype=bool)
        pose = log.meta.get("task") == "pose"
        e = tr.error[after]
        dyn = tr.tau.shape[0] == len(log) and len(log) > 0
        finite = np.isfinite(tr.effort)
        tau = tr.tau[after] if dyn else tr.tau
        peak_tau = float(np.abs(tau).max()) if dyn else None
        ratio = float((np.abs(tau[:, finite]) / tr.effort[finite]).max()) if dyn and finite.any() else None
        dt = float(log.meta.get("dt", log.t[1] - log.t[0] if len(log) > 1 else 1.0))
        vlim = np.asarray(log.meta.get("velocity_limit", np.full(tr.q.shape[1], np.inf)), dtype=float)
        mask = flail_mask(tr.q, tr.qd, tr.u, dt, vlim, tr.rot_error if pose else None)
        flail_after = mask & after
        first = int(np.argmax(flail_after)) if flail_after.any() else -1
        return PlantMetrics(
            plant=label,
            true_final_error=float(tr.error[-1]),
            true_peak_error=float(e.max()),
            true_rms_error=float(np.sqrt(np.mean(e**2))),
            true_final_rot_error=float(tr.rot_error[-1]) if pose else None,
            seen_vs_true_gap=float(np.abs(log.error - tr.error).max()),
            peak_true_joint_speed=float(np.abs(tr.qd).max()),
            speed_tracking_rms=float(np.sqrt(np.mean(np.sum((tr.qd - tr.u) ** 2, axis=1)))),
            peak_torque=peak_tau,
            peak_torque_ratio=ratio,
            saturated_share=float(tr.saturated.mean()),
            flail_time=float(log.t[first]) if first >= 0 else None,
            flail_share=float(flail_after.sum() / max(int(after.sum()), 1)),
            chatter=float(chatter(log.dq, _period(log)).max()),
            settle_time=settle,
        )

    def lines(self) -> list[str]:
        """Human-readable lines for the summary."""
        window = f"t>{self.settle_time:g} s" if self.settle_time else "whole run"
        out = [
            f"plant                {self.plant}",
            f"true error           final {self.true_final_error:.3e} m, "
            f"peak/rms ({window}) {self.true_peak_error:.3e} m / {self.true_rms_error:.3e} m",
            f"seen − true error    max {self.seen_vs_true_gap:.3e} m",
            f"measured joint speed peak {self.peak_true_joint_speed:.3f} rad/s, rms ‖q̇ − u‖ "
            f"{self.speed_tracking_rms:.3e} rad/s",
        ]
        if self.true_final_rot_error is not None:
            out.append(f"true rot. error      final {self.true_final_rot_error:.3e} rad")
        if self.peak_torque is not None:
            r = (
                f"{self.peak_torque_ratio:.2f} × limit"
                if self.peak_torque_ratio is not None
                else "no effort limits"
            )
            out.append(
                f"torque               peak ({window}) {self.peak_torque:.3g} N·m ({r}), saturated "
                f"{100 * self.saturated_share:.1f} % of steps"
            )
        if self.flail_time is None:
            out.append("flail                none")
        else:
            out.append(
                f"flail                from t = {self.flail_time:.2f} s ({100 * self.flail_share:.1f} % of steps)"
            )
        out.append(f"command chatter      {self.chatter:.2f} sign flips/s (max over joints)")
        return out


@dataclass(frozen=True)
class RequiredTorque:
    """Joint torque a logged motion needs, by inverse dynamics (Pinocchio RNEA) [N·m or N].

    Attributes:
        peak: max |τ_i| after the settle time per joint (n,) [N·m or N]; empty when it cannot be
            computed.
        effort: Torque limit per joint (n,), ``inf`` where the URDF gives none.
        ratio: max_i peak_i/effort_i over joints with a limit (None when it cannot be computed).
        note: Why no ratio could be computed (empty otherwise).
        settle_time: Start of the window the peak is taken over [s]; 0 when the run is not
            longer than the settle time (then the whole run counts).
    """

    peak: tuple[float, ...]
    effort: tuple[float, ...]
    ratio: float | None
    note: str = ""
    settle_time: float = 2.0

    def line(self) -> str:
        if self.ratio is None:
            return f"required torque      {self.note}"
        window = f"t>{self.settle_time:g} s" if self.settle_time else "whole run"
        return f"required torque      {self.ratio:.2f} × limit ({window}; inverse dynamics of the logged motion)"

    def to_meta(self) -> dict[str, Any]:
        return {
            "peak": list(self.peak),
            "effort": [e if math.isfinite(e) else None for e in self.effort],
            "ratio": self.ratio,
            "note": self.note,
            "settle_time": self.settle_time,
        }

    @staticmethod
    def from_meta(d: dict[str, Any]) -> RequiredTorque:
        eff = tuple(math.inf if e is None else float(e) for e in d.get("effort", ()))
        ratio = d.get("ratio")
        return RequiredTorque(
            tuple(float(x) for x in d.get("peak", ())),
            eff,
            None if ratio is None else float(ratio),
            str(d.get("note", "")),
            float(d.get("settle_time", 2.0)),
        )


def required_torque(robot: Robot, log: RunRecord, settle_time: float = 2.0) -> RequiredTorque:
    """τ = RNEA(q, q̇, q̈) along a log after ``settle_time`` [s]: q from the log, q̇ = the commanded
    dq (exact on the ideal plant), q̈ by central differences of dq (np.gradient); gravity
    −9.81 m/s² along z; no rotor inertia (the URDF's links only)."""
    from ..plant.base import effort_limits

    model = robot.model
    eff = effort_limits(robot)
    mass = sum(float(model.inertias[j].mass) for j in range(1, model.njoints))
    if mass <= 0.0:
        return RequiredTorque((), tuple(eff), None, "not computed: the URDF gives no inertias (<inertial>)")
    if len(log) < 2:
        return RequiredTorque((), tuple(eff), None, "not computed: the log has fewer than 2 steps")
    dt = float(log.t[1] - log.t[0])
    qdd = np.gradient(log.dq, dt, axis=0)
    data = model.createData()
    peak = np.zeros(robot.dof)
    if float(log.t[-1]) <= settle_time:  # a run no longer than the transient: all of it counts
        settle_time = 0.0
    start = int(np.searchsorted(log.t, settle_time, side="right")) if settle_time > 0 else 0
    for k in range(start, len(log)):
        tau = pin.rnea(model, data, robot.to_pinocchio(log.q[k]), log.dq[k], qdd[k])
        np.maximum(peak, np.abs(tau), out=peak)
    finite = np.isfinite(eff)
    if not finite.any():
        return RequiredTorque(
            tuple(peak), tuple(eff), None, f"peak {peak.max():.3g} N·m; the URDF gives no effort limits"
        )
    return RequiredTorque(tuple(peak), tuple(eff), float((peak[finite] / eff[finite]).max()), "", settle_time)


def attach_required_torque(robot: Robot, log: _Run) -> _Run:
    """Compute :func:`required_torque` and keep it in ``log.meta["required_torque"]`` (so the
    summary, the NPZ and ``filtered-ik view`` carry it). Returns ``log``."""
    log.meta["required_torque"] = required_torque(robot, log).to_meta()
    return log


def plant_summary_fields(log: RunRecord, lost_threshold: float, settle_time: float) -> dict[str, Any]:
    """The ``physics`` and ``required_torque`` fields of :class:`~filtered_ik.sim.summary.Summary`."""
    out: dict[str, Any] = {}
    if log.physics is not None and len(log) > 0:
        out["physics"] = PlantMetrics.of(log, lost_threshold, settle_time)
    if "required_torque" in log.meta:
        out["required_torque"] = RequiredTorque.from_meta(log.meta["required_torque"])
    return out
