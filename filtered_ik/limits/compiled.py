"""The box of the built-in limit kinds in one compiled call (optional: needs numba).

Per tick, the box of :class:`~filtered_ik.limits.PositionLimit` and
:class:`~filtered_ik.limits.VelocityLimit` is ~15 small numpy operations, mostly call overhead,
in :func:`~filtered_ik.limits.combine_bounds`; compiled, the same arithmetic and the "is u
inside?" test are one call. :func:`fused_box` returns that kernel bound
to a list of built-in limits, or ``None`` (a user-defined limit kind in the list, or the
compiled path not usable in this process: no numba, ``FILTERED_IK_JIT=0``, or a kernel that
failed to load; :func:`filtered_ik.estimator.compiled.usable` decides for every kernel): the
caller then uses :func:`~filtered_ik.limits.combine_bounds`. Both give the same box (tested).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..estimator import compiled as _jit
from ..estimator.jit_cache import njit_cached
from .base import Limit
from .joint import AccelerationLimit, PositionLimit, VelocityLimit

_POSITION, _VELOCITY, _ACCELERATION = 0, 1, 2

BoxFunction = Callable[[np.ndarray, np.ndarray, float, np.ndarray], tuple[int, np.ndarray, np.ndarray]]
"""``box(q, u_prev, dt, u) -> (code, lo, hi)``: code 0 when u is inside the box, else
:data:`OUTSIDE` | the bits :func:`limit_bit` (k) of every limit k (its index in the list) whose
own box u leaves."""

OUTSIDE = 1


def limit_bit(k: int) -> int:
    """The bit of limit number ``k`` (its index in the controller's list) in a box code."""
    return 1 << (k + 1)


def _box(
    q: np.ndarray,
    u_prev: np.ndarray,
    dt: float,
    u: np.ndarray,
    codes: np.ndarray,
    params: np.ndarray,
    gains: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> int:
    """Fill (lo, hi) as combine_bounds does for the limits (codes, params, gains), in order;
    return 0 when u lies inside (1e-12 slack), else 1 | 2^(k+1) for every limit k whose own
    box u leaves."""
    code = 0
    for i in range(q.shape[0]):
        low = -np.inf
        high = np.inf
        for k in range(codes.shape[0]):
            c = codes[k]
            if c == 0:
                g = gains[k] / dt
                lk = min(g * (params[k, 0, i] - q[i]), 0.0)
                hk = max(g * (params[k, 1, i] - q[i]), 0.0)
            elif c == 1:
                lk = -params[k, 1, i]
                hk = params[k, 1, i]
            else:
                step = params[k, 1, i] * dt
                lk = u_prev[i] - step
                hk = u_prev[i] + step
            if u[i] < lk - 1e-12 or u[i] > hk + 1e-12:
                code |= 1 << (k + 1)
            new_lo = max(low, lk)
            new_hi = min(high, hk)
            if new_lo > new_hi:  # disjoint: the earlier box's point nearest to the later one
                p = high if lk > high else low
                new_lo = p
                new_hi = p
            low = new_lo
            high = new_hi
        lo[i] = low
        hi[i] = high
        if u[i] < low - 1e-12 or u[i] > high + 1e-12:
            code |= 1
    return code


_kernel = njit_cached(_box) if _jit.AVAILABLE else None  # cached per environment, never beside the sources
box_kernel: Any = _kernel
"""The compiled box (``None`` without numba), for callers that fuse it into their own kernel."""


def fused_box(limits: Sequence[Limit], n: int) -> FusedBox | None:
    """The compiled :data:`BoxFunction` of built-in ``limits`` on n joints, or ``None``: where
    the compiled path is not usable in this process (:func:`filtered_ik.estimator.compiled.usable`,
    the one decision every kernel follows), or a limit has no compiled box (a kind of its own
    or a subclass; the built-in kinds are fixed once built, :mod:`filtered_ik.limits.joint`)."""
    if _kernel is None or not _jit.usable() or not limits or len(limits) > 60:  # the code's bits: one per limit
        return None
    codes, params, gains = [], [], []
    for lim in limits:
        if type(lim) is PositionLimit:
            codes.append(_POSITION)
            params.append([lim.lower, lim.upper])
            gains.append(lim.gain)
        elif type(lim) is VelocityLimit:
            codes.append(_VELOCITY)
            params.append([-lim.limit, lim.limit])
            gains.append(1.0)
        elif type(lim) is AccelerationLimit:
            codes.append(_ACCELERATION)
            params.append([-lim.acceleration, lim.acceleration])
            gains.append(1.0)
        else:
            return None
    box = FusedBox(
        np.array(codes, dtype=np.int64),
        np.ascontiguousarray(np.array(params, dtype=float).reshape(len(codes), 2, n)),
        np.array(gains, dtype=float),
        n,
    )
    # compile/load now, not in the first tick, through the one loader (a bad cache entry is
    # repaired; a kernel that cannot load gives one warning and the numpy path to every kernel)
    if not _jit.load(lambda: box(np.zeros(n), np.zeros(n), 1e-3, np.zeros(n))):
        return None
    return box


class FusedBox:
    """A :data:`BoxFunction`: the compiled box of a fixed list of built-in limits. Its arrays
    are public so that a caller fusing more work into one compiled call (the servo,
    :mod:`filtered_ik.servo.compiled_box`) can call :data:`box_kernel` on them itself.

    Attributes:
        codes: The limits' kinds (int64, one per limit).
        params: Their per-joint parameters (limits × 2 × n).
        gains: Their gains (one per limit).
        lo, hi: The box of the last call (n,) [rad/s], reused every call.
    """

    def __init__(self, codes: np.ndarray, params: np.ndarray, gains: np.ndarray, n: int) -> None:
        self.codes, self.params, self.gains = codes, params, gains
        self.lo = lo = np.empty(n)  # reused every call: the caller uses the bounds before the next tick
        self.hi = hi = np.empty(n)
        kernel = _kernel

        def call(
            q: np.ndarray, u_prev: np.ndarray, dt: float, u: np.ndarray
        ) -> tuple[int, np.ndarray, np.ndarray]:
            try:
                code = kernel(q, u_prev, dt, u, codes, params, gains, lo, hi)  # type: ignore[misc]
            except SystemError as exc:  # Ctrl-C inside numba arrives wrapped
                _jit.reraise_interrupt(exc)
            return int(code), lo, hi

        self.call: BoxFunction = call
        """The box as a plain function (a controller's tick calls this: calling the object
        itself costs a Python ``__call__`` lookup a tick)."""

    def __call__(
        self, q: np.ndarray, u_prev: np.ndarray, dt: float, u: np.ndarray
    ) -> tuple[int, np.ndarray, np.ndarray]:
        return self.call(q, u_prev, dt, u)


def _damped_box_qp(
    K: np.ndarray, u_ref: np.ndarray, lo: np.ndarray, hi: np.ndarray, mu: float, x: np.ndarray
) -> int:
    """min ½‖K(x − u_ref)‖² + ½μ‖x − u_ref‖² over lo ≤ x ≤ hi, by a primal active-set method.

    H = KᵀK + μI is SPD (μ > 0) and the unconstrained minimiser is u_ref, so the start
    x = clip(u_ref) is feasible with the clipped joints fixed at their bounds. Each iteration
    solves the free joints' system (Cholesky) with the fixed ones held; a step that would leave
    the box stops at the first bound reached (that joint is fixed), and at a feasible point the
    fixed joint whose multiplier has the wrong sign is freed. Returns the number of iterations,
    or −1 if it did not converge within 8n (the caller then uses DAQP).
    """
    m, n = K.shape
    H = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(m):
                acc += K[k, i] * K[k, j]
            H[i, j] = acc
            H[j, i] = acc
        H[i, i] += mu
    state = np.zeros(n, dtype=np.int64)  # 0 free, −1 at lower, +1 at upper
    for i in range(n):
        if u_ref[i] <= lo[i]:
            x[i], state[i] = lo[i], -1
        elif u_ref[i] >= hi[i]:
            x[i], state[i] = hi[i], 1
        else:
            x[i] = u_ref[i]
    L = np.empty((n, n))
    rhs = np.empty(n)
    target = np.empty(n)
    idx = np.empty(n, dtype=np.int64)
    for it in range(8 * n):
        nf = 0
        for i in range(n):
            if state[i] == 0:
                idx[nf] = i
                nf += 1
        # free system: H_FF (x_F − u_F) = −H_FW (x_W − u_W)
        for a in range(nf):
            i = idx[a]
            acc = 0.0
            for j in range(n):
                if state[j] != 0:
                    acc -= H[i, j] * (x[j] - u_ref[j])
            rhs[a] = acc
            for b in range(a + 1):
                L[a, b] = H[i, idx[b]]
        for a in range(nf):  # Cholesky of H_FF in place (lower)
            for b in range(a + 1):
                acc = L[a, b]
                for c in range(b):
                    acc -= L[a, c] * L[b, c]
                if a == b:
                    L[a, a] = np.sqrt(acc) if acc > 0.0 else 1e-300
                else:
                    L[a, b] = acc / L[b, b]
        for a in range(nf):  # forward, then back substitution
            acc = rhs[a]
            for c in range(a):
                acc -= L[a, c] * rhs[c]
            rhs[a] = acc / L[a, a]
        for a in range(nf - 1, -1, -1):
            acc = rhs[a]
            for c in range(a + 1, nf):
                acc -= L[c, a] * rhs[c]
            rhs[a] = acc / L[a, a]
        alpha = 1.0
        block = -1
        for a in range(nf):
            i = idx[a]
            target[i] = u_ref[i] + rhs[a]
            d = target[i] - x[i]
            if d > 0.0 and target[i] > hi[i]:
                r = (hi[i] - x[i]) / d
                if r < alpha:
                    alpha, block = r, a
            elif d < 0.0 and target[i] < lo[i]:
                r = (lo[i] - x[i]) / d
                if r < alpha:
                    alpha, block = r, a
        for a in range(nf):
            i = idx[a]
            x[i] += alpha * (target[i] - x[i])
        if block >= 0:
            i = idx[block]
            if target[i] > hi[i]:
                x[i], state[i] = hi[i], 1
            else:
                x[i], state[i] = lo[i], -1
            continue
        # feasible optimum of the free joints: check the fixed joints' multipliers (gradient)
        worst, release = 0.0, -1
        for i in range(n):
            if state[i] == 0:
                continue
            g = 0.0
            for j in range(n):
                g += H[i, j] * (x[j] - u_ref[j])
            wrong = g * state[i]  # at upper (+1) optimal needs g ≤ 0, at lower (−1) g ≥ 0
            if wrong > worst + 1e-14:
                worst, release = wrong, i
        if release < 0:
            return it + 1
        state[release] = 0
    return -1


damped_box_qp = njit_cached(_damped_box_qp) if _jit.AVAILABLE else None
"""The compiled :func:`_damped_box_qp`, or ``None`` without numba."""
