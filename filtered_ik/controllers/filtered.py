"""The filtered-inverse controller of Vargas, Leite & Costa (MED 2013)."""

from __future__ import annotations

import itertools
import math
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..estimator.filtered_inverse import FilteredInverse
from ..limits import VelocityLimit
from ..robot.model import Robot
from ..settings import PAPER, REAL_ARM
from ..tasks import PositionTask, Task
from ..validation import non_negative, positive
from . import compiled
from .base import Controller, Forwarded, fixed_once_built

PAPER_GAMMA = PAPER.filter_gain(1.0)
"""The paper's Γ = 15 cm⁻²s⁻¹ in SI [1/(m²·s)] (Section V); :data:`filtered_ik.settings.PAPER`."""

FLOOR_LAW: dict[str, object] = {
    "sigma_floor": REAL_ARM.sigma_floor,
    "length": REAL_ARM.length,
    "leak": REAL_ARM.leak,
    "demand": REAL_ARM.demand,
    "escape": REAL_ARM.escape,
    "curvature_escape": REAL_ARM.curvature_escape,
    "curvature_floor": REAL_ARM.curvature_floor,
    "crossing_hold": REAL_ARM.crossing_hold,
    "fold_step": REAL_ARM.fold_step,
    "limit_demand": REAL_ARM.limit_demand,
    "limit_gate": REAL_ARM.limit_gate,
}
"""The floor law the method study (docs/method.md) chose on its tuning set for real arms, as
keyword options: the floor σ_f = 0.03 of K̃ = W K with ℓ = the arm's reach, the leak, the
demand floor β = 4, the fold escape κ_e = 0.5 (its departure sized by the fold's curvature where
the velocity limits are on, where the demand floor also reads the fold's curvature), the
crossing hold c_max = 0.01 through singularities the target crosses (not folds), the fold-step
bound η = 0.5 (no tick covers more than half a mode's way to its fold) and the
demand-scaled limit-QP damping β_q = 1 on the ticks where
it holds the command (ρ = 1.05). The real-arm default
(:data:`filtered_ik.settings.REAL_ARM`); ``FilteredInverseController(robot, **FLOOR_LAW)`` is
the same controller."""

REAL_ARM_GAMMA_DT = REAL_ARM.gamma_dt
"""Γ·dt of the earlier real-arm Γ [1/m²], used when the floor is turned off (``sigma_floor=0``)."""


# held by the tick from construction on (the compiled constants, the estimator's law)
@fixed_once_built(
    "modified", "sigma_floor", "floor_rate", "length", "leak", "demand", "mode_speed", "escape",
    "curvature_escape", "curvature_floor", "crossing_hold", "fold_step", "jit", "feedforward", "step_bound",
    "row_space",
)  # fmt: skip
class FilteredInverseController(Controller):
    """u = Θ_M v with Θ_M = Θ Θᵀ Kᵀ (47), Θ the filtered inverse of K = J(q) (34).

    Each tick first advances Θ over ``dt`` with K = J(q) frozen (exact zero-order hold by
    default, see :class:`~filtered_ik.estimator.FilteredInverse`), then commands with the
    updated Θ.

    Args:
        robot: The arm.
        dt: Control period [s].
        gamma: Filter gain Γ (scalar, or SPD n×n) [1/(m²·s) for position tasks]. Giving it turns
            the profile's floor law off (Γ is then the filter's only gain). Default: on the
            paper's Zebra model the paper's 15 cm⁻²s⁻¹ = 1.5e5 (SI); on real arms
            (``robot.real_arm``) Γ = ``floor_rate`` / (dt σ_f²) of the floor law
            (:data:`filtered_ik.settings.REAL_ARM`; why: docs/method.md — one tick moves a
            mode of singular value σ by exp(−Γσ²dt), so a scalar Γ either lags on moderately
            small σ or is the pseudoinverse beyond reach, whose discrete loop jumps across the
            singular configuration every tick).
        modified: Use the modified law (47) u = Θ Θᵀ Kᵀ v (default, the paper's proposal);
            ``False`` commands u = Θ v.
        law: Update law, ``"composite"`` (34), ``"right"`` (29) or ``"left"`` (32).
        integrator: ``"exact"`` or ``"euler"`` (refuses unstable steps).
        theta0: Initial Θ (n×m), default zeros.
        jit: Use the compiled step of :mod:`filtered_ik.estimator.compiled` where numba is
            installed; ``None`` (default): where installed and the options below allow it.
        sigma_floor: σ_f, the singular-value floor of the filter (of the weighted K̃ = W K,
            dimensionless) [1]: sets Γ = ``floor_rate`` / (dt σ_f²), so that modes with σ ≥ σ_f
            converge within one tick and modes below are filtered (docs/method.md). ``None``:
            the profile's (0.03 on real arms, none on the paper's model); 0: no floor (Γ from
            ``gamma`` or the profile's ``gamma_dt``, and the floor law's ``length``, ``leak``
            and ``demand`` default off).
        floor_rate: c = Γ dt σ_f² [1] (default the profile's, 2.5: a composite-law mode at
            σ_f moves by 1 − e^{−5} of its gap to 1/σ each tick).
        length: ℓ [m], the task weighting W = diag(I₃/ℓ, I₃) (pose) or I₃/ℓ (position): the
            filter inverts K̃ = W K, dimensionless per rad; ``"reach"``: the arm's reach at its
            default pose; ``None``: the profile's with the floor law (``"reach"`` on real
            arms), else W = I (as ``length=1``). The exact inverse is unchanged by W.
        feedforward: The K̇ feed-forward (Zhang/ZNN) in Θ's flow on the converged modes
            (σ ≥ σ_f) (numpy path only).
        step_bound: η: each mode's joint step per tick is bounded by η σ̃_i [rad] (the fold
            of the reach map is never crossed within a tick; numpy path only).
        leak: Add the leak (σ_f² I − K̃ᵀK̃)₊ to Θ's Lyapunov function: Θ converges to K̃⁺ on
            the modes above σ_f and to the damped σ/σ_f² below (docs/method.md); ``None``: the
            profile's with the floor law (on for real arms).
        demand: β of the demand floor [1]: mode i's floor² is min(σ_f², β |ũ_iᵀṽ| dt), so a
            mode asked little (a reachable singular pose) is not damped (needs ``leak``);
            ``None``: the profile's with the leak (4 on real arms); 0: off.
        mode_speed: ω [rad/s], the mode-speed bound of the demand floor: mode i's floor is
            raised to at least |ũ_iᵀṽ|/ω (above σ_f too), so at Θ's fixed point no mode of the
            task command moves faster than ω — the gain is min(1/σ̃_i, ω/|ũ_iᵀṽ|) above the
            floor and σ̃³/f⁴ below (docs/method.md §8; needs ``demand``). ``None``: the
            profile's (none on real arms: measured, it trades the accuracy the default keeps
            for the peak speed); 0: off.
        escape: κ_e [1], the fold escape: on a mode below its floor whose demand points to the
            reachable side of the reach map's fold — the sign of ũ_jᵀṽ times the curvature
            ũ_jᵀ W H[v_j, v_j] of the map along the mode, H the second-order kinematics read
            from the frame Jacobian — the command takes the plain law's gain σ/f² instead of
            (47)'s σ³/f⁴, blended in by clip(curvature·sign/κ_e, 0, 1) (docs/method.md §9;
            needs ``leak``; a tall K too: a planar arm in space, a 5-joint arm on a pose have
            folds). ``None``: the profile's (0.5 on real arms with the exact integrator); 0: off.
        curvature_escape: With the velocity limits on, the escape's departure from the fold is
            sized by the fold's curvature: an inward mode below its floor moves at least at
            α_j 2d_j/(σ̃_j + √(σ̃_j² + 2c_j d_j dt)) [rad/s] — the speed that closes its demand
            in one tick on the reach map's second-order model — and the velocity limits step
            after it holds the joints to their limits (docs/method.md §11; needs ``escape``).
            It acts only where a velocity limit is enforced: without one nothing caps the
            departure (measured, it overshoots) and the escape keeps §9's rate gate. ``None``:
            the profile's (on for real arms); ``False``: off.
        curvature_floor: c_min [1]: with the velocity limits on, the demand floor of a mode below
            σ_f reads the reach map's curvature c_j along it (the escape's, from the frame
            Jacobian): f_j² = min(σ_f², β max(|c_j|, c_min) |ũ_jᵀṽ| dt) — β is a margin over
            the fold's own curvature instead of over its bound 1, so the arm tracks closer to
            a gently curved fold (docs/method.md §13; needs ``escape``). Like the departure it
            acts only where a velocity limit is enforced: closer to the fold, the arm needs
            the departure to come back. ``None``: the profile's (0.25 on real arms); 0: off.
        crossing_hold: c_max [1]: through a singularity the target crosses rather than a
            fold — a mode with σ̃_j < σ_f/2 along which the reach map is flat, |c_j| < c_max
            (the escape's curvature), and along which the target asks for little, |ũ_jᵀṽ| ≤
            0.1‖ṽ‖ (it passes the singular configuration) — the command keeps at least the
            speed along v_j of the command at the arm's entry into that region (σ̃_j < σ_f/2),
            decayed by e^{−λ dt} per tick: there a motion along
            v_j moves the task at neither first nor second order, and the exact inverse carries
            the arm through at a finite mode speed, where the filter's bounded gain would drop
            it and let the slow joints reverse twice per crossing (docs/method.md §14; needs
            ``escape``). With or without limits. ``None``: the profile's (0.01 on real arms);
            0: off.
        fold_step: η [1]: on the reach map's second-order model along each mode, y_j(t) =
            σ̃_j t + ½ c_j t² (c_j the escape's curvature), the fold lies σ̃_j/|c_j| [rad]
            ahead of a motion t of the other sign than c_j; a command moving a mode toward
            its fold is slowed so that a tick covers at most η of that way, |v_jᵀu| dt ≤
            η σ̃_j/|c_j|. A step target that leaves reach fast otherwise jumps the arm across
            the fold and back at hundreds of rad/s (docs/method.md §16; needs ``escape``).
            Motion away from a fold, and along a flat map, is left alone. With or without
            limits. ``None``: the profile's (0.5 on real arms); 0: off.
        limit_demand: β_q [1]: the limit QP's damping becomes max(μ, β_q ℓ ‖K u_ref‖ dt) [m²]
            on the ticks where a limit binds (ℓ = ``length`` or 1 m): the QP re-inverts the
            free joints' Jacobian, and its step crosses a fold when μ < κ ‖K u_ref‖ dt
            (docs/method.md §3). ``None``: the profile's (1 on real arms); 0: off.
        limit_gate: ρ [1] ≥ 1: ``limit_demand``'s damping applies only on the ticks where it
            holds the command: where the QP with the configured μ would move the command
            further from u_ref than ρ times the QP with μ_d does (a fold of the free joints'
            Jacobian, a null space the box cuts); elsewhere it would only cost task accuracy
            (docs/method.md §12; needs ``limit_demand``). ``None``: the profile's (1.05 on real
            arms); 0: off (μ_d on every tick a limit binds).
        row_space: Command Θ's part on K's row space only, the posture term's null-space part
            by the exact projector (numpy path only; docs/method.md).
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "filtered"

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        *,
        gamma: float | np.ndarray | None = None,
        modified: bool = True,
        law: str = "composite",
        integrator: str = "exact",
        theta0: np.ndarray | None = None,
        jit: bool | None = None,
        sigma_floor: float | None = None,
        floor_rate: float | None = None,
        length: float | str | None = None,
        feedforward: bool = False,
        step_bound: float | None = None,
        row_space: bool = False,
        leak: bool | None = None,
        demand: float | None = None,
        mode_speed: float | None = None,
        escape: float | None = None,
        curvature_escape: bool | None = None,
        curvature_floor: float | None = None,
        crossing_hold: float | None = None,
        fold_step: float | None = None,
        limit_demand: float | None = None,
        limit_gate: float | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        profile = self.profile
        if sigma_floor is None:  # the profile's floor, unless Γ is given
            sigma_floor = profile.sigma_floor if gamma is None else None
        elif gamma is not None:
            raise InvalidParameterError("give gamma (Γ) or sigma_floor (σ_f), not both: σ_f sets Γ")
        sigma_floor = None if sigma_floor is None else non_negative(sigma_floor, "sigma_floor (σ_f)", "1")
        self.sigma_floor = sigma_floor or None  # 0 turns the floor law off
        on = self.sigma_floor is not None  # the floor law's parts default to the profile's with it
        floor_rate = profile.floor_rate if floor_rate is None else floor_rate
        self.floor_rate = positive(floor_rate, "floor_rate (c = Γ dt σ_f²)", "1")
        if self.sigma_floor is not None:
            gamma = self.floor_rate / (self.dt * self.sigma_floor**2)
        if gamma is None:
            gamma = profile.filter_gain(self.dt)
        if not isinstance(modified, (bool, np.bool_)):
            raise InvalidParameterError(
                f"modified (use the modified law 47) must be True or False, got {modified!r}"
            )
        if leak is None:
            leak = profile.leak and on
        elif not isinstance(leak, (bool, np.bool_)):
            raise InvalidParameterError(f"leak must be True or False, got {leak!r}")
        if demand is None:
            demand = profile.demand if leak else None
        demand = None if demand is None else non_negative(demand, "demand (β)", "1") or None
        if mode_speed is None:
            mode_speed = profile.mode_speed if demand else None
        mode_speed = None if mode_speed is None else non_negative(mode_speed, "mode_speed (ω)", "rad/s") or None
        if mode_speed is not None and demand is None:
            raise InvalidParameterError("mode_speed (ω) bounds the demand floor's speed: it needs demand (β) > 0")
        if escape is None:
            escape = profile.escape if leak and integrator == "exact" else None
        escape = None if escape is None else non_negative(escape, "escape (κ_e)", "1") or None
        if escape is not None and not leak:
            raise InvalidParameterError(
                "escape (κ_e) acts on the modes below the leak's floor: it needs leak=True (and sigma_floor > 0)"
            )
        if curvature_escape is None:
            curvature_escape = profile.curvature_escape and escape is not None
        elif not isinstance(curvature_escape, (bool, np.bool_)):
            raise InvalidParameterError(f"curvature_escape must be True or False, got {curvature_escape!r}")
        elif curvature_escape and escape is None:
            raise InvalidParameterError(
                "curvature_escape sizes the fold escape's departure: it needs escape (κ_e) > 0 and leak=True"
            )
        self.curvature_escape = bool(curvature_escape)
        # the departure acts where a velocity limit holds the joints after it (docs/method.md
        # §11); without one it is off (measured: with nothing to cap it, it overshoots)
        velocity_limited = any(isinstance(lim, VelocityLimit) for lim in self.limits)
        self._departure = self.curvature_escape and velocity_limited
        self.curvature_floor = _curvature_option(
            curvature_floor, profile.curvature_floor, escape, "curvature_floor (c_min)"
        )
        # like the departure, it acts where a velocity limit holds the joints (docs/method.md §13)
        self._curv_floor = (self.curvature_floor or 0.0) if velocity_limited else 0.0
        self.crossing_hold = _curvature_option(
            crossing_hold, profile.crossing_hold, escape, "crossing_hold (c_max)"
        )
        self.fold_step = _curvature_option(fold_step, profile.fold_step, escape, "fold_step (η)")
        self._last = np.zeros(self.n)  # the last command (the crossing hold's; the tick's buffer when compiled)
        if limit_demand is None:
            limit_demand = profile.limit_demand
        if length is None and on:
            length = profile.length
        self.length = _task_length(robot, length)
        # W of the task rows: position rows / ℓ, rotation rows × 1 (docs/method.md)
        self._w = None if self.length is None else _row_weights(self.task_space, self.length)
        self.limit_demand = (
            None if limit_demand is None else non_negative(limit_demand, "limit_demand (β_q)", "1") or None
        )
        if limit_gate is None:
            limit_gate = profile.limit_gate if self.limit_demand is not None else None
        limit_gate = None if limit_gate is None else non_negative(limit_gate, "limit_gate (ρ)", "1") or None
        if limit_gate is not None and limit_gate < 1.0:
            raise InvalidParameterError(
                f"limit_gate (ρ) compares two corrections' lengths, so it must be >= 1 (1.05 on real "
                f"arms), or 0 to apply limit_demand's damping on every tick; got {limit_gate!r}"
            )
        if limit_gate is not None and self.limit_demand is None:
            raise InvalidParameterError(
                "limit_gate (ρ) gates limit_demand's QP damping: it needs limit_demand (β_q) > 0"
            )
        self.limit_gate = limit_gate
        self.modified = bool(modified)
        if leak and self.sigma_floor is None:
            raise InvalidParameterError("leak needs sigma_floor (σ_f): the leak is (σ_f² I − KᵀK)₊")
        numpy_only = bool(feedforward) or step_bound is not None or bool(row_space)
        if demand is not None and not leak:
            raise InvalidParameterError("demand (β) lowers the leak's floor: it needs leak=True")
        if jit is None:
            jit = not numpy_only
        elif jit and numpy_only:
            raise InvalidParameterError(
                "feedforward, step_bound and row_space run on the numpy path only (the compiled "
                "tick does not have them): pass jit=False or leave jit unset"
            )
        self.jit = bool(jit)
        self.feedforward = bool(feedforward)
        self.step_bound = step_bound
        self.row_space = bool(row_space)
        self.leak = bool(leak)
        self.demand = demand
        self.mode_speed = mode_speed
        self.escape = escape
        self.estimator = FilteredInverse(
            self.m,
            self.n,
            gamma,
            law=law,
            integrator=integrator,
            theta0=theta0,
            jit=jit,
            feedforward=feedforward,
            converged_floor=self.sigma_floor or 0.0,
            step_bound=step_bound,
            row_space=row_space,
            floor=(self.sigma_floor or 0.0) if leak else 0.0,
            demand=demand,
            mode_speed=mode_speed,
            escape=escape,
        )
        fused = self.estimator.fused_state()
        if fused is not None and self.m <= self.n:  # the whole tick as one compiled call
            theta, gamma_scalar, law_code, floor, demand = fused
            h = gamma_scalar * self.dt
            extra = None
            if self._w is not None or floor > 0.0:  # the floor law's constants (weights, leak, demand)
                w = np.ones(self.m) if self._w is None else self._w
                scale = 1.0 if self.length is None else self.length**3
                inv_speed = 0.0 if self.mode_speed is None else 1.0 / self.mode_speed
                depart_dt = self.dt if self._departure else 0.0  # the escape's departure (§11)
                extra = compiled.floor_constants(
                    floor, demand * self.dt, scale, w, inv_speed, escape or 0.0, depart_dt, self._curv_floor,
                    self.crossing_hold or 0.0, self.dt, (self.fold_step or 0.0) / self.dt,
                )  # fmt: skip
            state = theta  # Θ's own array (n×m): the kernel's state, the same object after a copy
            kind = compiled.FILTERED
            if self._use_kernel(compiled.tick, state, h, law_code, float(self.modified), kind, extra):
                # σ of each tick's K: the compiled tick writes them here (a view, rewritten each tick)
                self._sview = self._buf.sigma
                self.estimator.singular_values = self._sview
                self._last = self._buf.last  # the kernel writes the last command there
        if self._kernel is None:
            self.estimator.warm_up()  # compile/load the estimator's tick now, not inside the first tick

    @property
    def backend(self) -> str:
        """``"compiled"`` (the fused tick, or the estimator's compiled update) or ``"numpy"``."""
        return "compiled" if self._kernel is not None else self.estimator.backend

    theta: Forwarded[np.ndarray] = Forwarded("estimator", "Current estimate Θ of K⁺ (n×m), read-only.")

    @property
    def gamma(self) -> float | list[list[float]]:
        """Γ [1/(m²·s)]: the scalar, or the SPD matrix as nested lists."""
        est = self.estimator
        return est.gamma_scalar if est.gamma_scalar is not None else np.asarray(est.gamma).tolist()

    law: Forwarded[str] = Forwarded(
        "estimator", 'The update law: ``"composite"`` (34), ``"right"`` (29) or ``"left"`` (32).'
    )
    integrator: Forwarded[str] = Forwarded("estimator", '``"exact"`` (zero-order hold) or ``"euler"``.')
    theta0: Forwarded[np.ndarray] = Forwarded("estimator", "Θ(0), the value :meth:`reset` restores (n×m).")

    def _qp_demand(self, K: np.ndarray, u: np.ndarray) -> tuple[float, float] | None:
        """(μ_d = β_q ℓ ‖K u‖ dt [m²], ρ) of ``limit_demand`` and ``limit_gate`` (ρ = 0 without
        the gate: μ_d on every tick a limit binds), or ``None`` without ``limit_demand``."""
        if self.limit_demand is None:
            return None
        scale = self.length if self.length is not None else 1.0
        mu_d = self.limit_demand * scale * float(np.linalg.norm(K @ u)) * self.dt
        return mu_d, 0.0 if self.limit_gate is None else self.limit_gate

    def _reset_state(self) -> None:
        self.estimator.reset()
        self._last[:] = 0.0  # in place: the compiled tick's buffer where there is one

    def _rebind(self) -> None:
        super()._rebind()
        fused = self.estimator.fused_state()
        assert fused is not None  # the compiled tick runs only with the estimator's
        self._kstate = fused[0]  # a copy's kernel state: its own Θ (n×m)
        self._sview = self._buf.sigma
        self.estimator.singular_values = self._sview
        self._last = self._buf.last

    def _save_state(self) -> Any:
        return self.estimator.theta.copy()

    def _restore_state(self, saved: Any) -> None:
        self.estimator.restore(saved)

    def _command(self, K: np.ndarray, v: np.ndarray, z: np.ndarray | None) -> tuple[np.ndarray, float]:
        # the estimator advances Θ over dt (K frozen), then u = Θ Θᵀ Kᵀ v (47) + (I − ΘK) z (9)
        est = self.estimator
        w = self._w
        if w is not None:  # the filter inverts K̃ = W K (the exact inverse is the same)
            K = K * w[:, None]
            v = v * w
        fold = None
        if self.escape is not None:  # the fold escape reads the tick's 6×n frame Jacobian (§9)
            weights = np.ones(self.m) if w is None else w
            hold = self.crossing_hold or 0.0
            eta = self.fold_step or 0.0
            fold = (self._frame_J, weights, self.lam, self._departure, self._curv_floor, hold, self._last, eta)
        u = est.update_and_command(K, self.dt, v, z, modified=self.modified, fold=fold)
        if self.crossing_hold is not None and np.isfinite(u).all():  # the hold's memory (§14)
            if est.hold_region_modes().size:  # inside the hold region: the command at its entry, decaying
                self._last *= math.exp(-self.lam * self.dt)
            else:
                self._last[:] = u
        if self._kernel is not None:  # keep σ where the compiled tick puts them
            self._sview[:] = est.singular_values
            est.singular_values = self._sview
        return u, self._manipulability(est.singular_values)

    def _manipulability(self, s: np.ndarray) -> float:
        """w of K (Eq. 11) from the σ of K̃ = W K: Π σ̃_i ℓ³ (the three position rows)."""
        w = self._manipulability_from(s)
        return w if self.length is None else w * self.length**3

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        w = self._w
        if w is None:
            u = self.estimator.update_and_command(K, self.dt, v, modified=self.modified)
            return u, self.estimator.theta, self._manipulability(self.estimator.singular_values)
        u = self.estimator.update_and_command(K * w[:, None], self.dt, v * w, modified=self.modified)
        # Θ̃ W is the inverse of K (K̃⁺ W = K⁺ for full row rank)
        return u, self.estimator.theta * w[None, :], self._manipulability(self.estimator.singular_values)


def _curvature_option(value: float | None, default: float | None, escape: float | None, name: str) -> float | None:
    """An option that reads the reach map's curvature the fold escape computes (``name`` as
    "option (symbol)"): the profile's ``default`` where left ``None`` and the escape is on, off
    at 0, refused when negative or not finite, and refused without the escape."""
    if value is None:
        value = default if escape is not None else None
    if value is not None:
        value = non_negative(value, name, "1") or None
    if value is not None and escape is None:
        raise InvalidParameterError(
            f"{name} reads the reach map's curvature the escape computes: it needs escape (κ_e) > 0 and leak=True"
        )
    return value


def _row_weights(task: Task, length: float) -> np.ndarray:
    """W of the task rows (m,): 1/ℓ on the rows in metres, 1 on the rows in radians — a
    position task's rows are all lengths, a pose task's first three; a user's other task is
    taken to lead with its position rows, as the built-in ones do."""
    m = task.m
    lengths = m if isinstance(task, PositionTask) else min(3, m)
    w = np.ones(m)
    w[:lengths] = 1.0 / length
    return w


def _task_length(robot: Robot, length: float | str | None) -> float | None:
    """ℓ [m] of the task weighting: a positive length, ``"reach"`` (:func:`arm_reach`) or ``None``."""
    if length is None:
        return None
    if isinstance(length, str):
        if length != "reach":
            raise InvalidParameterError(f"length must be a positive length [m], 'reach' or None, got {length!r}")
        return arm_reach(robot)
    return positive(length, "length (ℓ)", "m")


def arm_reach(robot: Robot) -> float:
    """The arm's reach [m]: the length of the polyline through its joint origins to the tip at
    its default pose (≥ 1e-3 m)."""
    import pinocchio as pin

    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(robot.default_q0))
    pts = [data.oMi[j].translation for j in range(1, robot.model.njoints)]
    pts.append(data.oMf[robot.tip_frame_id].translation)
    return max(1e-3, float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts))))
