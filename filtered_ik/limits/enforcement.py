"""Enforcing joint limits while keeping the task: a small QP around the controller's command.

Given the command u_ref of a controller (its inverse applied to the task velocity, plus the
null-space posture term), the task Jacobian K (m×n) and a box lo ≤ u ≤ hi
(:func:`~filtered_ik.limits.combine_bounds`), :func:`enforce` returns u = u_ref when u_ref is
inside the box (``FREE``, no solve: the common case). Otherwise it solves one of two QPs:

* **damped** (``damping = μ > 0``, what controllers use, μ = 1e-5 by default): the task first,
  in the least-squares sense, then the closest command,

      min ½‖K (u − u_ref)‖² + ½μ‖u − u_ref‖²   s.t.  lo ≤ u ≤ hi      (``TASK_KEPT``)

  Where the box allows K u = K u_ref the task error left is O(μ/σ²) along task directions of
  singular value σ (nil for σ² ≫ μ); where it does not, the task error ‖K(u − u_ref)‖ is the
  smallest the box allows (degrades by least squares, task before posture). Why damped:
  keeping the task *exactly* re-inverts K restricted to the unsaturated joints, which near a
  singularity is ill-conditioned: a saturated joint turns into a tick-to-tick alternation on
  the others. A larger μ gives up more task accuracy where the limits bind. The measurements
  behind the default μ are on the docs' "Real arms" page (``scripts/real_arms.py``).
* **exact** (``damping = 0``): the task is kept exactly where feasible,

      min ½‖u − u_ref‖²  s.t.  K u = K u_ref,  lo ≤ u ≤ hi          (``TASK_KEPT``)

  and where not, its direction is kept and it is scaled as little as possible,
  max s ∈ [0, 1] then min ½‖u − s·u_ref‖² s.t. K u = s·K u_ref and the box (``TASK_SCALED``,
  one QP in (u, s) with weight ρ on (1 − s)², s maximal to ~1e-6).

**Demand damping where it holds the command** (``demand_damping = (μ_d, ρ)``, the filtered
inverse's ``limit_demand`` and ``limit_gate``, docs/method.md §5 and §12): the QP is solved
with μ_d and with μ < μ_d. Less damping never brings the solution closer to u_ref (the
penalty's value is monotone in its weight) and never leaves a larger task error, so the two
tell what the damping does on this tick: where the lightly damped correction ‖u_μ − u_ref‖ is
within the factor ρ of the damped one's, the damping only costs task accuracy and u_μ is
returned; where it is longer, μ_d is what holds the command — against a fold of the free
joints' Jacobian, or a redundant arm's null space, which only μ weighs, letting the solution
jump between corners of the box from tick to tick — and u_{μ_d} is returned. ρ < 1 returns
u_{μ_d} on every call (one solve).

``CLAMPED`` (u_ref clipped joint by joint) only if the solver reports the problem infeasible
(an exact-mode box that excludes u = 0, e.g. an acceleration limit).

Solvers: the damped QP (simple bounds only, H = KᵀK + μI SPD, unconstrained minimiser u_ref)
is solved by a compiled primal active-set method (:func:`filtered_ik.limits.compiled.damped_box_qp`;
agrees with DAQP to 1e-6, tested), with DAQP as the fallback and the
path without numba; the exact QP by DAQP (a dual active-set solver in C).

Why a QP rather than Saturation in the Null Space (Flacco, Khatib &
De Luca, IEEE T-RO 2015) saturates joints greedily and re-inverts the free joints' Jacobian with
a pseudoinverse — the ill-conditioning above — and is not guaranteed to find the largest
feasible scale; the QPs are solved exactly, paid only on ticks where u_ref leaves the box (the
in-box test is compiled too, :mod:`filtered_ik.limits.compiled`).
"""

from __future__ import annotations

import enum
import math
from typing import Any

import daqp
import numpy as np

from ..errors import InvalidParameterError

_EQ = 5  # DAQP sense flag: equality constraint
_RHO = 1e6  # weight on (1 − s)², relative to ‖u_ref‖² + 1


class LimitStatus(enum.IntEnum):
    """How :func:`enforce` treated a command (ordered from no change to most degraded)."""

    FREE = 0
    TASK_KEPT = 1
    TASK_SCALED = 2
    CLAMPED = 3


def enforce(
    K: np.ndarray,
    u_ref: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    tol: float = 1e-12,
    damping: float = 0.0,
    known_outside: bool = False,
    G: np.ndarray | None = None,
    h: np.ndarray | None = None,
    demand_damping: tuple[float, float] | None = None,
) -> tuple[np.ndarray, float, LimitStatus]:
    """The command closest to ``u_ref`` inside ``lo ≤ u ≤ hi`` that keeps the task (see module).

    Args:
        K: Task Jacobian (m×n) [SI].
        u_ref: Unconstrained command (n,) [rad/s or m/s].
        lo, hi: Box on u (n,) [rad/s or m/s], lo ≤ hi, ±inf allowed.
        tol: Slack [rad/s] under which u_ref counts as inside the box.
        damping: μ ≥ 0 [σ² units]: > 0 the damped QP, 0 the exact one (see module).
        known_outside: Skip the in-box test (the caller has done it).
        G, h: Extra linear constraints G u ≤ h (k×n, k) from limits that are not boxes
            (:meth:`~filtered_ik.limits.Limit.constraint`), solved by DAQP with the box.
        demand_damping: (μ_d [σ² units], ρ [1]) with ``damping`` > 0: the damping becomes
            μ_d where it holds the command, i.e. where the QP with μ would move it further from
            u_ref than ρ times the QP with μ_d does (see module).

    Returns:
        (u, s, status): the command, the task scale s (1 unless ``TASK_SCALED``, where
        K u = s·K u_ref with the largest feasible s), and the :class:`LimitStatus`.
    """
    outside = bool((u_ref < lo - tol).any() or (u_ref > hi + tol).any())
    rows = G is not None and h is not None and G.shape[0] > 0
    if rows:
        assert G is not None and h is not None
        if not (known_outside or outside or (G @ u_ref > h + tol * (1.0 + np.abs(h))).any()):
            return u_ref, 1.0, LimitStatus.FREE
    elif not known_outside and not outside:
        return u_ref, 1.0, LimitStatus.FREE
    if damping > 0.0 and demand_damping is not None:
        return _demand_damped(K, u_ref, lo, hi, damping, demand_damping, G if rows else None, h)
    if rows:
        assert G is not None and h is not None
        return _enforce_general(K, u_ref, lo, hi, damping, G, h)
    if damping > 0.0:
        return _enforce_damped(K, u_ref, lo, hi, damping)
    n = K.shape[1]
    return _enforce_general(K, u_ref, lo, hi, 0.0, np.zeros((0, n)), np.zeros(0))


def _load_compiled_qp() -> Any:
    from .compiled import damped_box_qp

    return damped_box_qp


_compiled_qp = _load_compiled_qp()


def warm_up_qp(n: int) -> None:
    """Compile (or load from the cache) the limits' compiled QP for ``n`` joints now, on a
    throw-away problem: on a fresh install its first real call would otherwise compile for
    seconds inside a control tick (a real-time loop's, the servo's). Every call passes
    C-contiguous float64 arrays (:func:`_enforce_damped` makes them so), the one signature."""
    if _compiled_qp is None or n < 1:
        return
    K = np.eye(min(n, 3), n)
    _enforce_damped(K, np.full(n, 2.0), -np.ones(n), np.ones(n), 1e-6)


_NO_CONSTRAINTS: dict[int, tuple[np.ndarray, np.ndarray]] = {}
"""Per n: DAQP's (A, sense) for a problem with simple bounds only (reused, never written)."""


def _enforce_damped(
    K: np.ndarray, u_ref: np.ndarray, lo: np.ndarray, hi: np.ndarray, mu: float
) -> tuple[np.ndarray, float, LimitStatus]:
    n = K.shape[1]
    global _compiled_qp
    if _compiled_qp is not None:  # primal active set, compiled; DAQP if it gives up
        x = np.empty(n)
        # one signature for every call (a strided K would compile a second specialisation)
        K, u_ref = np.ascontiguousarray(K, dtype=float), np.ascontiguousarray(u_ref, dtype=float)
        lo, hi = np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)
        try:
            iterations = _compiled_qp(K, u_ref, lo, hi, float(mu), x)
        except SystemError as exc:  # Ctrl-C inside numba arrives wrapped
            from ..estimator.compiled import reraise_interrupt

            reraise_interrupt(exc)
        except Exception as exc:  # cannot compile here: DAQP from now on, said once
            import warnings

            from ..errors import CompiledPathWarning

            warnings.warn(
                f"compiled limit QP unavailable ({type(exc).__name__}); using DAQP", CompiledPathWarning, 2
            )
            _compiled_qp = None
            iterations = 0
        if iterations > 0:
            return x, 1.0, LimitStatus.TASK_KEPT
    empty = _NO_CONSTRAINTS.get(n)
    if empty is None:
        empty = _NO_CONSTRAINTS[n] = (np.zeros((0, n)), np.zeros(n, dtype=np.int32))
    H = K.T @ K
    H.flat[:: n + 1] += mu
    x, _, flag, _ = daqp.solve(H, -(H @ u_ref), empty[0], hi, lo, empty[1])  # DAQP takes ±inf bounds
    if flag == 1:
        np.clip(x, lo, hi, out=x)
        return x, 1.0, LimitStatus.TASK_KEPT
    return np.clip(u_ref, lo, hi), 0.0, LimitStatus.CLAMPED


def _demand_damped(
    K: np.ndarray,
    u_ref: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    mu: float,
    demand: tuple[float, float],
    G: np.ndarray | None,
    h: np.ndarray | None,
) -> tuple[np.ndarray, float, LimitStatus]:
    """The damped QP with μ_d = ``demand[0]`` unless the one with μ moves the command no further
    from u_ref, to the factor ρ = ``demand[1]`` (see module); G u ≤ h rows when given."""
    mu_d, rho = _checked_demand(demand)

    def solve(damping: float) -> tuple[np.ndarray, float, LimitStatus]:
        if G is not None and h is not None:
            return _enforce_general(K, u_ref, lo, hi, damping, G, h)
        return _enforce_damped(K, u_ref, lo, hi, damping)

    if mu_d <= mu:
        return solve(mu)
    damped = solve(mu_d)
    if rho < 1.0:
        return damped
    light = solve(mu)
    if (
        light[2] is damped[2]
        and np.linalg.norm(light[0] - u_ref) <= rho * np.linalg.norm(damped[0] - u_ref)
        and free_conditioning(K, light[0], lo, hi) >= FREE_CONDITIONING * mu_d
    ):
        return light
    return damped


def _checked_demand(demand: object) -> tuple[float, float]:
    """``demand_damping`` as (μ_d, ρ), two finite numbers ≥ 0, else :class:`InvalidParameterError`."""
    try:
        mu_d, rho = (float(x) for x in demand)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        mu_d = rho = math.nan
    if not (math.isfinite(mu_d) and math.isfinite(rho) and mu_d >= 0.0 and rho >= 0.0):
        raise InvalidParameterError(
            f"demand_damping must be (mu_d, rho): two finite numbers >= 0 (the damping [σ² units] and the "
            f"ratio of the two QPs' corrections, e.g. (1e-4, 1.05)), got {demand!r}"
        )
    return mu_d, rho


FREE_CONDITIONING = 16.0
"""G of the demand damping's second test: the lightly damped solution is kept only where its
free joints' Jacobian has σ_min(K_F)² ≥ G μ_d [1] (no fold within reach of the step)."""


def free_conditioning(K: np.ndarray, u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """σ_min(K_F)² [σ² units], K_F the columns of K (m×n) whose joints ``u`` leaves strictly
    inside [lo, hi] (by 1e-9 relative), σ_min the smallest of its min(m, |F|) singular values;
    ``inf`` when no joint is free (nothing is inverted)."""
    tol = 1e-9 * (1.0 + np.abs(u))
    free = (u > lo + tol) & (u < hi - tol)
    if not free.any():
        return float("inf")
    return float(np.linalg.svd(K[:, free], compute_uv=False)[-1] ** 2)


def _enforce_general(
    K: np.ndarray, u_ref: np.ndarray, lo: np.ndarray, hi: np.ndarray, mu: float, G: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, float, LimitStatus]:
    """The box plus G u ≤ h by DAQP: min ½‖K(u − u_ref)‖² + ½μ‖u − u_ref‖² (μ > 0), or with
    μ = 0 the exact task-keeping QP min ½‖u − u_ref‖² s.t. K u = K u_ref (scaled along
    u_ref, as :func:`enforce`, where that is infeasible)."""
    n = K.shape[1]
    k = G.shape[0]
    finite_lo = np.where(np.isfinite(lo), lo, -1e30)
    finite_hi = np.where(np.isfinite(hi), hi, 1e30)
    h_up = np.where(np.isfinite(h), h, 1e30)
    h_lo = np.full(k, -1e30)
    if mu > 0.0:
        H = K.T @ K
        H.flat[:: n + 1] += mu
        sense = np.zeros(n + k, dtype=np.int32)
        x, _, flag, _ = daqp.solve(
            H, -(H @ u_ref), np.ascontiguousarray(G), np.r_[finite_hi, h_up], np.r_[finite_lo, h_lo], sense
        )
        if flag == 1:
            return np.clip(x, lo, hi), 1.0, LimitStatus.TASK_KEPT
        return _clamped(u_ref, lo, hi, G, h)
    m = K.shape[0]
    b = K @ u_ref
    A = np.vstack([G, K])
    sense = np.zeros(n + k + m, dtype=np.int32)
    sense[n + k :] = _EQ
    x, _, flag, _ = daqp.solve(
        np.eye(n), -u_ref, np.ascontiguousarray(A), np.r_[finite_hi, h_up, b], np.r_[finite_lo, h_lo, b], sense
    )
    if flag == 1:
        return np.clip(x, lo, hi), 1.0, LimitStatus.TASK_KEPT
    rho = _RHO * (1.0 + float(u_ref @ u_ref))
    Hs = np.zeros((n + 1, n + 1))
    Hs[:n, :n] = np.eye(n)
    Hs[:n, n] = Hs[n, :n] = -u_ref
    Hs[n, n] = float(u_ref @ u_ref) + rho
    f = np.zeros(n + 1)
    f[n] = -rho
    As = np.vstack([np.hstack([G, np.zeros((k, 1))]), np.hstack([K, -b[:, None]])])
    sense = np.zeros(n + 1 + k + m, dtype=np.int32)
    sense[n + 1 + k :] = _EQ
    zeros = np.zeros(m)
    x, _, flag, _ = daqp.solve(
        Hs,
        f,
        np.ascontiguousarray(As),
        np.r_[finite_hi, 1.0, h_up, zeros],
        np.r_[finite_lo, 0.0, h_lo, zeros],
        sense,
    )
    if flag == 1:
        return np.clip(x[:n], lo, hi), float(min(max(x[n], 0.0), 1.0)), LimitStatus.TASK_SCALED
    return _clamped(u_ref, lo, hi, G, h)


def _clamped(
    u_ref: np.ndarray, lo: np.ndarray, hi: np.ndarray, G: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, float, LimitStatus]:
    """Last resort when the constraints cannot all hold: the nearest command to u_ref in them
    (min ½‖u − u_ref‖², no task), or u_ref clipped to the box if even that fails (or if there
    are no rows: that is the nearest point of a box)."""
    n = u_ref.shape[0]
    k = G.shape[0]
    if k == 0:
        return np.clip(u_ref, lo, hi), 0.0, LimitStatus.CLAMPED
    x, _, flag, _ = daqp.solve(
        np.eye(n), -u_ref, np.ascontiguousarray(G),
        np.r_[np.where(np.isfinite(hi), hi, 1e30), np.where(np.isfinite(h), h, 1e30)],
        np.r_[np.where(np.isfinite(lo), lo, -1e30), np.full(k, -1e30)], np.zeros(n + k, dtype=np.int32),
    )  # fmt: skip
    if flag == 1:
        return np.clip(x, lo, hi), 0.0, LimitStatus.CLAMPED
    return np.clip(u_ref, lo, hi), 0.0, LimitStatus.CLAMPED
