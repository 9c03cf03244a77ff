"""Compiled inner loops of the filtered-inverse step (optional: needs numba, the ``fast`` extra).

The exact update (36)–(45), the modified command (47) and the null-space term (9) on 3×3…6×7
matrices are ~25 small array operations whose numpy per-call overhead dominates; compiled,
the same arithmetic is one call (timings: docs' "Performance" page). Without numba (or with
``FILTERED_IK_JIT=0`` in the environment) the numpy implementation in
:mod:`filtered_ik.estimator.filtered_inverse` is used; both give the same results to rounding
(tested).
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any

import numpy as np

from ..errors import CompiledPathWarning
from .jit_cache import clear_disk_cache, njit_cached

LAW_CODES = {"composite": 0, "right": 1, "left": 2}
#: The crossing hold's share (docs/method.md §14): a mode is one the target crosses where the
#: demand along it is at most this part of the whole demand, |u_jᵀṽ| ≤ share ‖ṽ‖ (a target
#: that passes through the singular configuration asks for nothing along the vanishing
#: direction; one the arm cannot follow asks for a finite speed there as σ_j → 0).
HOLD_SHARE = 0.1
#: The crossing hold's region (docs/method.md §14): the modes with 0 < σ̃_j² < HOLD_REGION σ_f²,
#: i.e. σ̃_j < σ_f/2. The hold acts there, and the controller's memory of the command is frozen
#: (decaying) while some mode is inside.
HOLD_REGION = 0.25

try:  # pragma: no cover - depends on the environment
    if os.environ.get("FILTERED_IK_JIT", "1") == "0":
        raise ImportError("disabled by FILTERED_IK_JIT=0")
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]
    AVAILABLE = False


def _mm(A: np.ndarray, B: np.ndarray, ta: bool, tb: bool) -> np.ndarray:
    """op(A) @ op(B) with op = transpose where ``ta`` / ``tb``, as plain loops (tiny sizes)."""
    rows = A.shape[1] if ta else A.shape[0]
    cols = B.shape[0] if tb else B.shape[1]
    C = np.empty((rows, cols))
    _mm_into(A, B, ta, tb, C)
    return C


def _mm_into(A: np.ndarray, B: np.ndarray, ta: bool, tb: bool, C: np.ndarray) -> None:
    """C = op(A) @ op(B) into a caller's array (C must not alias A or B)."""
    inner = A.shape[0] if ta else A.shape[1]
    for i in range(C.shape[0]):
        for j in range(C.shape[1]):
            acc = 0.0
            for k in range(inner):
                acc += (A[k, i] if ta else A[i, k]) * (B[j, k] if tb else B[k, j])
            C[i, j] = acc


def _mv(A: np.ndarray, x: np.ndarray, ta: bool) -> np.ndarray:
    """op(A) @ x, op = transpose where ``ta``."""
    y = np.empty(A.shape[1] if ta else A.shape[0])
    _mv_into(A, x, ta, y)
    return y


def _mv_into(A: np.ndarray, x: np.ndarray, ta: bool, y: np.ndarray) -> None:
    """y = op(A) @ x into a caller's vector (y must not alias x)."""
    inner = A.shape[0] if ta else A.shape[1]
    for i in range(y.shape[0]):
        acc = 0.0
        for k in range(inner):
            acc += (A[k, i] if ta else A[i, k]) * x[k]
        y[i] = acc


if AVAILABLE:  # pragma: no cover - the helpers must be compiled before the kernels use them
    _mm_into = njit_cached(_mm_into)
    _mv_into = njit_cached(_mv_into)
    _mm = njit_cached(_mm)
    _mv = njit_cached(_mv)


def phi1_scalar(x: float) -> float:
    """φ₁(x) = (eˣ − 1)/x, φ₁(0) = 1 (accurate for small |x|)."""
    return math.expm1(x) / x if x != 0.0 else 1.0


def descending_sqrt(s2: np.ndarray) -> np.ndarray:
    """√s2 sorted descending, by insertion (≤ 7 values; numba's np.sort costs ~4 s to compile)."""
    out = np.empty(s2.shape[0])
    descending_sqrt_into(s2, out)
    return out


def descending_sqrt_into(s2: np.ndarray, out: np.ndarray) -> None:
    """out = √s2 sorted descending (``out`` as long as ``s2``; no allocation: a tick's σ go
    straight into its buffer)."""
    for i in range(s2.shape[0]):
        out[i] = math.sqrt(s2[i])
    for i in range(1, out.shape[0]):
        x = out[i]
        j = i - 1
        while j >= 0 and out[j] < x:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = x


def _sym_eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition A = Q diag(w) Qᵀ of a small symmetric matrix, cyclic Jacobi
    (Golub & Van Loan 8.5): rotations until the off-diagonal part is below 1e-15 ‖A‖_F."""
    m = A.shape[0]
    a = A.copy()
    Q = np.eye(m)
    total = 0.0
    for i in range(m):
        for j in range(m):
            total += a[i, j] * a[i, j]
    for _ in range(60):
        off = 0.0
        for p in range(m - 1):
            for q in range(p + 1, m):
                off += a[p, q] * a[p, q]
        if off <= 1e-30 * total:
            break
        for p in range(m - 1):
            for q in range(p + 1, m):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):  # A ← A J
                    akp = a[k, p]
                    akq = a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(m):  # A ← Jᵀ A
                    apk = a[p, k]
                    aqk = a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(m):  # Q ← Q J
                    qkp = Q[k, p]
                    qkq = Q[k, q]
                    Q[k, p] = c * qkp - s * qkq
                    Q[k, q] = s * qkp + c * qkq
    w = np.zeros(m)
    for i in range(m):
        w[i] = a[i, i]
    return w, Q


def exact_step(
    U: np.ndarray, B: np.ndarray, s2: np.ndarray, theta: np.ndarray, h: float, law: int, out: np.ndarray
) -> None:
    """The exact (zero-order-hold) step of (29)/(32)/(34) for m ≤ n from a factorisation of K,
    written without V and without any 1/σ; the new Θ goes into ``out`` (``theta`` is read only,
    so a caller can refuse the tick and keep Θ as it was).

    K Kᵀ = U diag(s2) Uᵀ (U m×m orthogonal, s2 = σ²), B = Kᵀ U (n×m, its columns σ_j v_j).
    With h = Γ dt and g_j = expm1(−hσ_j²):
      composite: Θ ← (I + P) Θ (I + G) + 2h B diag(φ₁(−2hσ²)) Uᵀ
      right:     Θ ← (I + P) Θ + h B diag(φ₁(−hσ²)) Uᵀ
      left:      Θ ← Θ (I + G) + h B diag(φ₁(−hσ²)) Uᵀ
    where G = U diag(g) Uᵀ and P = −h B diag(φ₁(−hσ²)) Bᵀ = V diag(expm1(−hσ²)) Vᵀ on the
    row space (the modes ψ of Eq. 36 decay as Eqs. 43, 45). Every coefficient is a bounded
    function of σ²: small σ stays well conditioned and K = 0 leaves Θ exactly unchanged (P1)."""
    m = B.shape[1]
    c = 2.0 if law == 0 else 1.0
    coef = np.empty((3, m))  # one allocation for the three coefficient vectors
    pf = coef[0]  # φ₁(−hσ²) for P, and the forcing weights
    ff = coef[1]
    g = coef[2]
    for j in range(m):
        pf[j] = phi1_scalar(-h * s2[j])
        ff[j] = c * h * phi1_scalar(-c * h * s2[j])
        g[j] = math.expm1(-h * s2[j])
    _copy(theta, out)
    work = np.empty((B.shape[0], m))  # Θ U, then Bᵀ T in its first m rows (m ≤ n)
    if law != 1:  # T = Θ (I + G) = Θ + (Θ U) diag(g) Uᵀ
        TU = work
        _mm_into(theta, U, False, False, TU)
        _scale_columns(TU, g)
        _add_mm(out, TU, U, True, 1.0)
    if law != 2:  # T ← (I + P) T,  P = −h B diag(pf) Bᵀ
        BtT = work[:m]
        _mm_into(B, out, True, False, BtT)
        _scale_rows(BtT, pf)
        _add_mm(out, B, BtT, False, -h)
    _add_forcing(out, B, ff, U)


def _copy(src: np.ndarray, dst: np.ndarray) -> None:
    """dst[:, :] = src, as loops."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


def _scale_columns(A: np.ndarray, c: np.ndarray) -> None:
    """A ← A diag(c)."""
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            A[i, k] *= c[k]


def _scale_rows(A: np.ndarray, c: np.ndarray) -> None:
    """A ← diag(c) A."""
    for k in range(A.shape[0]):
        for j in range(A.shape[1]):
            A[k, j] *= c[k]


def _add_mm(out: np.ndarray, A: np.ndarray, B: np.ndarray, tb: bool, scale: float) -> None:
    """out += scale · A op(B), op = transpose where ``tb`` (the sums as :func:`_mm`'s, each
    added as it is made: no product matrix is allocated; ``out`` must not alias A or B)."""
    inner = A.shape[1]
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            acc = 0.0
            for k in range(inner):
                acc += A[i, k] * (B[j, k] if tb else B[k, j])
            out[i, j] += scale * acc


def _add_forcing(out: np.ndarray, B: np.ndarray, ff: np.ndarray, U: np.ndarray) -> None:
    """out += B diag(ff) Uᵀ: the forcing of the diagonal modes of the exact step."""
    n, m = B.shape
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += B[i, k] * ff[k] * U[j, k]
            out[i, j] += acc


def jacobi_svd(K: np.ndarray, m: int, Q: np.ndarray, W: np.ndarray, s2: np.ndarray) -> None:
    """One-sided Jacobi (Hestenes) on the first m rows of K (m ≤ n): W = Kᵀ Q with Q (m×m,
    orthogonal, warm start in/out) rotated until W's columns are orthogonal to 1e-15; then
    K Kᵀ = Q diag(s2) Qᵀ, W = V Σ (its columns σ_j v_j) and s2_j = ‖W_j‖², every σ to full
    relative accuracy (the directions W_j/σ_j too, where σ_j is separated from the others)."""
    n = K.shape[1]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += K[k, i] * Q[k, j]
            W[i, j] = acc
    for _ in range(40):
        rotated = False
        for p in range(m - 1):
            for r in range(p + 1, m):
                a = b = g = 0.0
                for i in range(n):
                    x = W[i, p]
                    y = W[i, r]
                    a += x * x
                    b += y * y
                    g += x * y
                if g == 0.0 or abs(g) <= 1e-15 * math.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(n):
                    x = W[i, p]
                    y = W[i, r]
                    W[i, p] = c * x - s * y
                    W[i, r] = s * x + c * y
                for i in range(m):
                    x = Q[i, p]
                    y = Q[i, r]
                    Q[i, p] = c * x - s * y
                    Q[i, r] = s * x + c * y
        if not rotated:
            break
    for j in range(m):
        acc = 0.0
        for i in range(n):
            acc += W[i, j] * W[i, j]
        s2[j] = acc


def mode_floors(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    floor2: float,
    beta_dt: float,
    v: np.ndarray,
    tall: bool,
    inv_speed: float,
    J: np.ndarray,
    weights: np.ndarray,
    curv_floor: float,
) -> np.ndarray:
    """Each mode's floor² f_j² = min(σ_f², β |u_jᵀ v| dt) of the demand floor (docs/method.md
    §5), u_j the left singular vectors of K: the columns of U (K wide, factorised as
    K Kᵀ = U diag(s2) Uᵀ) or W_j/σ_j (``tall``: the factorisation is of Kᵀ, W = K U); σ_f²
    for every mode where ``beta_dt`` = β dt is 0 (no demand). With ``curv_floor`` = c_min > 0
    (the curvature floor, §13; ``J`` the 6×n frame Jacobian whose rows ``weights`` weight into
    K; unread where c_min = 0) a mode below σ_f reads the fold's curvature c_j = u_jᵀ W H[v_j, v_j]
    (:func:`frame_hessian`): f_j² = min(σ_f², β max(|c_j|, c_min) |u_jᵀ v| dt). With
    ``inv_speed`` = 1/ω > 0 [s/rad] (the mode-speed bound, docs/method.md §8) f_j² is raised
    to at least (|u_jᵀ v| / ω)², above σ_f² too: no mode's command exceeds ω [rad/s]."""
    a = s2.shape[0]
    f2 = np.empty(a)
    curved = curv_floor > 0.0
    vj = np.empty(J.shape[1])
    hv = np.empty(6)
    for j in range(a):
        if beta_dt == 0.0:
            f2[j] = floor2
            continue
        acc = 0.0
        if tall:
            for i in range(W.shape[0]):
                acc += W[i, j] * v[i]
            sj = math.sqrt(s2[j])
            acc = acc / sj if sj > 0.0 else 0.0
        else:
            for i in range(U.shape[0]):
                acc += U[i, j] * v[i]
        scale = 1.0
        if curved and s2[j] < floor2 and s2[j] > 1e-300:
            scale = max(abs(fold_curvature(U, W, s2, j, tall, J, weights, vj, hv)), curv_floor)
        f2[j] = min(floor2, beta_dt * scale * abs(acc))
        if inv_speed > 0.0:
            bound = abs(acc) * inv_speed
            f2[j] = max(f2[j], bound * bound)
    return f2


def fold_curvature(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    j: int,
    tall: bool,
    J: np.ndarray,
    weights: np.ndarray,
    vj: np.ndarray,
    hv: np.ndarray,
) -> float:
    """c_j = u_jᵀ W H[v_j, v_j] [1/rad² of K̃]: the reach map's curvature along mode j
    (docs/method.md §9), from the factors of :func:`mode_floors` (K wide: u_j = U_j,
    v_j = W_j/σ_j; ``tall``: v_j = U_j, u_j = W_j/σ_j); ``vj`` (n) and ``hv`` (6) workspaces."""
    sj = math.sqrt(s2[j])
    if tall:
        for k in range(U.shape[0]):
            vj[k] = U[k, j]
    else:
        for k in range(W.shape[0]):
            vj[k] = W[k, j] / sj
    frame_hessian(J, vj, vj, hv)
    c = 0.0
    if tall:
        for i in range(W.shape[0]):
            c += W[i, j] / sj * weights[i] * hv[i]
    else:
        for i in range(U.shape[0]):
            c += U[i, j] * weights[i] * hv[i]
    return c


def floor_step(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    f2: np.ndarray,
    theta: np.ndarray,
    h: float,
    law: int,
    floor2: float,
    out: np.ndarray,
) -> None:
    """The exact (zero-order-hold) step of the leaky law (docs/method.md §2, §5) for m ≤ n;
    the new Θ into ``out`` (``theta`` is read only).

    K Kᵀ = U diag(s2) Uᵀ, W = Kᵀ U = V_r Σ (n×m), f2 each mode's floor² (≤ σ_f² = ``floor2``).
    Mode j's rate is m_j = max(σ_j², f_j²), every direction of K's null space decays at σ_f²;
    with h = Γ dt, g_j = expm1(−h m_j) and g_f = expm1(−h σ_f²):
      Θ ← A_n Θ A_m + W diag(c h φ₁(−c h m)) Uᵀ   (c = 2 composite, else 1)
    A_m = I + U diag(g) Uᵀ (composite and left), A_n = (1 + g_f) I + Σ_j (g_j − g_f) v_j v_jᵀ
    (composite and right), v_j v_jᵀ = W_j W_jᵀ / σ_j²; a mode with m_j = σ_f² needs no
    projector, and one with σ_j = 0 is a null-space direction. Every mode of Ψ = Vᵀ Θ U moves
    as Δψ_ij = expm1(−h(m_i + m_j)) (ψ_ij − δ_ij σ_i/m_i), the numpy reference's update."""
    n, m = W.shape
    c = 2.0 if law == 0 else 1.0
    gf = math.expm1(-h * floor2)
    coef = np.empty((3, m))  # one allocation for the three coefficient vectors
    g = coef[0]  # left factor of each mode
    d = coef[1]  # (g_j − g_f)/σ_j²: the right factor on W W ᵀ
    ff = coef[2]  # forcing weights
    for j in range(m):
        mj = max(s2[j], f2[j])
        g[j] = math.expm1(-h * mj)
        ff[j] = c * h * phi1_scalar(-c * h * mj)
        d[j] = (g[j] - gf) / s2[j] if s2[j] > 1e-300 else 0.0
    _copy(theta, out)
    work = np.empty((n, m))  # Θ U, then Wᵀ T in its first m rows (m ≤ n)
    if law != 1:  # T = Θ A_m = Θ + (Θ U) diag(g) Uᵀ
        TU = work
        _mm_into(theta, U, False, False, TU)
        _scale_columns(TU, g)
        _add_mm(out, TU, U, True, 1.0)
    if law != 2:  # T ← A_n T = (1 + g_f) T + W diag(d) (Wᵀ T)
        WtT = work[:m]
        _mm_into(W, out, True, False, WtT)
        _scale_rows(WtT, d)
        for i in range(n):
            for j in range(m):
                out[i, j] += gf * out[i, j]
        _add_mm(out, W, WtT, False, 1.0)
    _add_forcing(out, W, ff, U)


def frame_hessian(J: np.ndarray, a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = H[a, b] = d/dt (J(q + t b) a) at t = 0: the second-order kinematics of the
    tip along the joint directions a and b (docs/method.md §9), from the world-aligned frame
    Jacobian J (6×n, [linear; angular], columns in chain order, parents first) alone. With
    ω_i the angular column of joint i (0 for a prismatic joint), J_i its linear column,
    Ω_i = Σ_{j<i} b_j ω_j and S_i = Σ_{j≥i} b_j J_j:
      linear  Σ_i a_i (Ω_i × J_i + ω_i × S_i),   angular  Σ_i a_i Ω_i × ω_i
    (H[v, v] is the classical acceleration at q̇ = v, q̈ = 0). O(n)."""
    n = J.shape[1]
    o0 = o1 = o2 = 0.0  # Ω_i
    s0 = s1 = s2 = 0.0  # S_i, from S_0 = J_p b down
    for i in range(n):
        s0 += J[0, i] * b[i]
        s1 += J[1, i] * b[i]
        s2 += J[2, i] * b[i]
    for k in range(6):
        out[k] = 0.0
    for i in range(n):
        ai, bi = a[i], b[i]
        a0, a1, a2 = J[0, i], J[1, i], J[2, i]
        w0, w1, w2 = J[3, i], J[4, i], J[5, i]
        out[0] += ai * (o1 * a2 - o2 * a1 + w1 * s2 - w2 * s1)
        out[1] += ai * (o2 * a0 - o0 * a2 + w2 * s0 - w0 * s2)
        out[2] += ai * (o0 * a1 - o1 * a0 + w0 * s1 - w1 * s0)
        out[3] += ai * (o1 * w2 - o2 * w1)
        out[4] += ai * (o2 * w0 - o0 * w2)
        out[5] += ai * (o0 * w1 - o1 * w0)
        s0 -= bi * a0
        s1 -= bi * a1
        s2 -= bi * a2
        o0 += bi * w0
        o1 += bi * w1
        o2 += bi * w2


def any_below_floor(s2: np.ndarray, f2: np.ndarray) -> bool:
    """Whether some mode is below its floor (0 < σ_j² < f_j²): the fold escape's work."""
    for j in range(s2.shape[0]):  # noqa: SIM110 (numba: no generator in any())
        if s2[j] < f2[j] and s2[j] > 1e-300:
            return True
    return False


def any_below_level(s2: np.ndarray, level: float) -> bool:
    """Whether some mode has 0 < σ_j² < ``level`` (the crossing hold's work)."""
    for j in range(s2.shape[0]):  # noqa: SIM110 (numba: no generator in any())
        if s2[j] < level and s2[j] > 1e-300:
            return True
    return False


def inward_mode(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    f2: np.ndarray,
    j: int,
    v: np.ndarray,
    J: np.ndarray,
    weights: np.ndarray,
    kappa: float,
    vj: np.ndarray,
    hv: np.ndarray,
) -> tuple[float, float, float, float]:
    """The fold escape's sign test on mode j (docs/method.md §9): (d_j = u_jᵀṽ, c_j = u_jᵀ W
    H[v_j, v_j], α_j = clip(sign(d_j) c_j/κ, 0, 1), σ_j), with v_j = W_j/σ_j written to ``vj``
    and ``hv`` the 6-vector workspace; α_j = 0 where the mode is not below its floor
    (0 < σ_j² < f_j²), has no demand, or its demand points away from the reachable side."""
    if s2[j] >= f2[j] or s2[j] <= 1e-300:
        return 0.0, 0.0, 0.0, 0.0
    d = 0.0
    for i in range(U.shape[0]):
        d += U[i, j] * v[i]
    if d == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    c = fold_curvature(U, W, s2, j, False, J, weights, vj, hv)  # writes v_j = W_j/σ_j to vj
    a = (c if d > 0.0 else -c) / kappa
    return d, c, min(max(a, 0.0), 1.0), math.sqrt(s2[j])


def escape_vector(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    f2: np.ndarray,
    y: np.ndarray,
    v: np.ndarray,
    J: np.ndarray,
    weights: np.ndarray,
    kappa: float,
    theta: np.ndarray,
    K: np.ndarray,
    z: np.ndarray,
    use_z: bool,
    lam: float,
) -> None:
    """The fold escape (docs/method.md §9) on the task vector ``y`` (m,) of (47), in place, for
    K̃ = diag(weights) J[:m] = ``K`` with left singular vectors U (m×r), W = K̃ᵀ U (n×r) and
    σ² = ``s2`` (r = min(m, n): K̃ K̃ᵀ = U diag(s2) Uᵀ for a wide K; a tall one's U = K̃ V / σ), u0
    the command (47) + (9) would give (Θ = ``theta``, posture velocity ``z`` where ``use_z``;
    formed only on a tick with an inward mode). For each mode j below its floor (σ_j² < f_j², σ_j > 0):
    d_j = u_jᵀ ṽ its demand, c_j = u_jᵀ W H[v_j, v_j] the curvature of the reach map along it
    and ρ_j = u_jᵀ W H[v_j, u0] / σ_j the rate at which u0 moves the mode off the fold
    (:func:`frame_hessian`, v_j = W_j/σ_j). Where the demand points to the reachable side of
    the fold (d_j c_j > 0) and u0 does not already leave it at the task's rate λ, the mode's
    component of y becomes the plain law's: y ← y + α_j u_j (d_j − u_jᵀ y) with
    α_j = clip(sign(d_j) c_j / κ, 0, 1) · clip(1 − ρ_j/λ, 0, 1)."""
    m = U.shape[0]
    n = W.shape[0]
    r = s2.shape[0]  # the modes: m for a wide K, n for a tall one (U m×r, W n×r)
    if not any_below_floor(s2, f2):  # most ticks: no work, no allocation
        return
    hv = np.empty(6)
    vj = np.empty(n)
    u0 = np.empty(n)
    y0 = y.copy()  # y before any mode's escape
    formed = False
    for j in range(r):
        d, _, a, sj = inward_mode(U, W, s2, f2, j, v, J, weights, kappa, vj, hv)
        if a <= 0.0:
            continue
        if not formed:
            null_space_command(theta, K, y0.copy(), z, use_z, u0)  # it consumes its y: a copy
            formed = True
        frame_hessian(J, vj, u0, hv)
        rate = 0.0
        for i in range(m):
            rate += U[i, j] * weights[i] * hv[i]
        a *= min(max(1.0 - rate / (sj * lam), 0.0), 1.0)
        if a <= 0.0:
            continue
        uy = 0.0
        for i in range(m):
            uy += U[i, j] * y0[i]
        for i in range(m):
            y[i] += a * U[i, j] * (d - uy)


def curvature_speed(sigma: float, c: float, d: float, dt: float) -> float:
    """The mode speed ṡ [rad/s] that closes a demand ``d`` [1/s] along a fold in one tick ``dt``
    [s] on the reach map's second-order model σ ṡ dt + ½ c (ṡ dt)² = d dt (d c > 0: an inward
    demand; σ ≥ 0 the mode's singular value, c its curvature): ṡ = 2d / (σ + √(σ² + 2 c d dt)),
    d/σ far from the fold, √(2d/(c dt)) on it (docs/method.md §11)."""
    return 2.0 * d / (sigma + math.sqrt(sigma * sigma + 2.0 * c * d * dt))


def escape_departure(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    f2: np.ndarray,
    v: np.ndarray,
    J: np.ndarray,
    weights: np.ndarray,
    kappa: float,
    dt: float,
    u: np.ndarray,
) -> None:
    """The fold escape's departure where velocity limits are enforced (docs/method.md §11), on
    the command ``u`` (n,) in place, with :func:`escape_vector`'s factors and sign test
    (:func:`inward_mode`): each mode j below its floor whose demand d_j points to the reachable
    side of the fold moves along v_j at least at ṡ_j = α_j · :func:`curvature_speed`: where
    v_jᵀu is slower than ṡ_j or of the other sign, u ← u + (ṡ_j − v_jᵀu) v_j. The velocity
    limits step after it holds every joint to its limit (it picks the box's best corner)."""
    n = W.shape[0]
    r = s2.shape[0]
    if not any_below_floor(s2, f2):
        return
    hv = np.empty(6)
    vj = np.empty(n)
    for j in range(r):
        d, c, a, sj = inward_mode(U, W, s2, f2, j, v, J, weights, kappa, vj, hv)
        if a <= 0.0:
            continue
        sd = a * curvature_speed(sj, c, d, dt)
        cur = 0.0
        for k in range(n):
            cur += vj[k] * u[k]
        if sd * cur <= 0.0 or abs(sd) > abs(cur):
            for k in range(n):
                u[k] += (sd - cur) * vj[k]


def crossing_hold(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    floor2: float,
    J: np.ndarray,
    weights: np.ndarray,
    c_max: float,
    decay: float,
    u_last: np.ndarray,
    v: np.ndarray,
    u: np.ndarray,
) -> None:
    """The crossing hold (docs/method.md §14) on the command ``u`` (n,) in place, with
    :func:`escape_vector`'s factors (U m×r, W = K̃ᵀU, v_j = W_j/σ_j): each mode j with
    0 < σ_j² < σ_f²/4 (``floor2`` = σ_f²) that the target crosses — its demand along u_j is
    a small part of the whole, |u_jᵀṽ| ≤ :data:`HOLD_SHARE` ‖ṽ‖ (``v`` = ṽ, m) — and along
    which the reach map is flat, |c_j| < ``c_max`` (c_j = u_jᵀ diag(w) H[v_j, v_j],
    :func:`fold_curvature`: a crossing, not a fold), keeps at least the speed along v_j of
    ``u_last`` (the controller's memory: the command at the arm's entry into the region,
    decayed since), decayed by ``decay`` = e^{−λ dt}: where |v_jᵀu| < ``decay`` |v_jᵀu_last|,
    u ← u + (``decay`` v_jᵀu_last − v_jᵀu) v_j."""
    n = W.shape[0]
    r = s2.shape[0]
    m = U.shape[0]
    lim = HOLD_REGION * floor2
    if not any_below_level(s2, lim):  # most ticks: no mode that close to a singularity
        return
    vv = 0.0
    for i in range(m):
        vv += v[i] * v[i]
    share = HOLD_SHARE * math.sqrt(vv)
    hv = np.empty(6)
    vj = np.empty(n)
    for j in range(r):
        if s2[j] >= lim or s2[j] <= 1e-300:
            continue
        d = 0.0
        for i in range(m):
            d += U[i, j] * v[i]
        if abs(d) > share:  # the target moves the task along u_j: not a crossing it makes
            continue
        c = fold_curvature(U, W, s2, j, False, J, weights, vj, hv)  # writes v_j to vj
        if abs(c) >= c_max:
            continue
        held = 0.0
        cur = 0.0
        for k in range(n):
            held += vj[k] * u_last[k]
            cur += vj[k] * u[k]
        held *= decay
        if abs(held) > abs(cur):
            for k in range(n):
                u[k] += (held - cur) * vj[k]


def fold_step(
    U: np.ndarray,
    W: np.ndarray,
    s2: np.ndarray,
    J: np.ndarray,
    weights: np.ndarray,
    eta_dt: float,
    u: np.ndarray,
) -> None:
    """The fold-step bound (docs/method.md §16) on the command ``u`` (n,) in place, with
    :func:`escape_vector`'s factors (U m×r, W = K̃ᵀU, v_j = W_j/σ_j): on the reach map's
    second-order model along mode j, y_j(t) = σ_j t + ½ c_j t² (c_j = u_jᵀ diag(w) H[v_j, v_j],
    :func:`fold_curvature`), the fold (dy_j/dt = 0) lies σ_j/|c_j| [rad] ahead of a step t of
    the other sign than c_j. Each mode whose command s_j = v_jᵀu moves toward its fold
    (s_j c_j < 0) faster than ``eta_dt`` σ_j/|c_j| (``eta_dt`` = η/dt [1/s]: a tick covers at most
    η of the distance) is slowed to that speed, u ← u + (sign(s_j) η σ_j/(|c_j| dt) − s_j) v_j;
    a mode moving away from its fold, or along a flat map (c_j = 0), is left alone."""
    n = W.shape[0]
    r = s2.shape[0]
    hv = np.empty(6)
    vj = np.empty(n)
    for j in range(r):
        if s2[j] <= 1e-300:
            continue
        c = fold_curvature(U, W, s2, j, False, J, weights, vj, hv)  # writes v_j to vj
        cur = 0.0
        for k in range(n):
            cur += vj[k] * u[k]
        if cur * c >= 0.0:
            continue
        cap = eta_dt * math.sqrt(s2[j]) / abs(c)
        if abs(cur) > cap:
            delta = (cap if cur > 0.0 else -cap) - cur
            for k in range(n):
                u[k] += delta * vj[k]


def _floor_update_and_command(
    K: np.ndarray,
    theta: np.ndarray,
    h: float,
    law: int,
    floor2: float,
    beta_dt: float,
    v: np.ndarray,
    z: np.ndarray,
    use_z: bool,
    modified: bool,
    inv_speed: float,
    J: np.ndarray,
    weights: np.ndarray,
    kappa: float,
    lam: float,
    dt: float,
    depart: bool,
    curv_floor: float,
    hold: float,
    u_last: np.ndarray,
    fold_eta_dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`floor_step` on ``theta`` in place for any K (m×n), factorised by
    :func:`jacobi_svd` (of Kᵀ when m > n: Θᵀ then estimates (Kᵀ)⁺, the leaky composite law maps
    onto itself, right and left swap); ``beta_dt`` = β dt of the demand floor (0: none),
    ``v`` the task velocity it reads, ``inv_speed`` = 1/ω of the mode-speed bound [s/rad] (0:
    none; :func:`mode_floors`), ``curv_floor`` = c_min of the curvature floor (0: none;
    :func:`mode_floors`). Then u = Θ Θᵀ Kᵀ v (47) or Θ v, plus (I − Θ K) z (9) when
    ``use_z``, with the fold escape on its task vector where ``kappa`` = κ_e > 0
    (:func:`escape_vector`; ``J`` the 6×n frame Jacobian whose rows ``weights`` weight into
    K, ``lam`` = λ), the escape's departure where ``depart`` (velocity limits enforced;
    :func:`escape_departure`, ``dt`` [s]) and the crossing hold where ``hold`` = c_max > 0
    (:func:`crossing_hold` on ``u_last``, the last command, decayed by e^{−λ dt}), then the
    fold-step bound where ``fold_eta_dt`` = η/dt > 0 (:func:`fold_step`). Returns (u, the singular
    values of K, descending); the estimator's update alone
    calls it with v = 0 (no demand floor) and reads only the singular values."""
    m, n = K.shape
    tall = m > n
    A = np.ascontiguousarray(K.T) if tall else K
    a, b = A.shape
    Q = np.eye(a)
    W = np.empty((b, a))
    s2 = np.empty(a)
    jacobi_svd(A, a, Q, W, s2)
    f2 = mode_floors(Q, W, s2, floor2, beta_dt, v, tall, inv_speed, J, weights, curv_floor)
    th = np.ascontiguousarray(theta.T) if tall else theta
    new = np.empty_like(th)
    floor_step(Q, W, s2, f2, th, h, (2 if law == 1 else (1 if law == 2 else 0)) if tall else law, floor2, new)
    if tall:
        theta[:, :] = new.T
    else:
        theta[:, :] = new
    u = np.empty(theta.shape[0])
    y = task_vector(theta, K, v, modified)
    escaping = kappa > 0.0 and any_below_floor(s2, f2)
    holding = hold > 0.0 and any_below_level(s2, HOLD_REGION * floor2)
    Uk, Bk = Q, W  # a wide K's factors: U and K̃ᵀ U
    bounding = fold_eta_dt > 0.0
    if (escaping or holding or bounding) and tall:
        # a tall K's left vectors u_j = K v_j / σ_j (W = K Q), and K̃ᵀ u_j = v_j σ_j
        Uk = np.zeros((b, a))
        Bk = np.empty((a, a))
        for j in range(a):
            sj = math.sqrt(s2[j])
            for i in range(b):
                Uk[i, j] = W[i, j] / sj if sj > 0.0 else 0.0
            for k in range(a):
                Bk[k, j] = Q[k, j] * sj
    if escaping:
        escape_vector(Uk, Bk, s2, f2, y, v, J, weights, kappa, theta, K, z, use_z, lam)
    null_space_command(theta, K, y, z, use_z, u)
    if escaping and depart:
        escape_departure(Uk, Bk, s2, f2, v, J, weights, kappa, dt, u)
    if holding:
        crossing_hold(Uk, Bk, s2, floor2, J, weights, hold, math.exp(-lam * dt), u_last, v, u)
    if bounding:
        fold_step(Uk, Bk, s2, J, weights, fold_eta_dt, u)
    return u, descending_sqrt(s2)


def _factor_wide(K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(U, B, s2) of K (m ≤ n) for :func:`exact_step`: K Kᵀ = U diag(s2) Uᵀ, B = Kᵀ U."""
    m = K.shape[0]
    A = _mm(K, K, False, True)
    if m <= 4:  # Jacobi beats LAPACK's call overhead on tiny matrices
        w, U = _sym_eig(A)
    else:  # and loses from 5×5 up
        w, U = np.linalg.eigh(A)
    s2 = np.zeros(m)
    for j in range(m):
        s2[j] = max(w[j], 0.0)
    return U, _mm(K, U, True, False), s2


def _exact_update_wide(K: np.ndarray, theta: np.ndarray, h: float, law: int) -> np.ndarray:
    """:func:`exact_step` on ``theta`` in place for m ≤ n; returns the singular values, descending."""
    U, B, s2 = _factor_wide(K)
    new = np.empty_like(theta)
    exact_step(U, B, s2, theta, h, law, new)
    theta[:, :] = new
    return descending_sqrt(s2)[: min(K.shape[0], K.shape[1])]


def task_vector(theta: np.ndarray, K: np.ndarray, v: np.ndarray, modified: bool) -> np.ndarray:
    """What Θ multiplies in the command: Θᵀ Kᵀ v for the modified law (47), else v (the
    paper's u = Θ v). The one compiled copy of Eq. (47)."""
    if not modified:
        return v.copy()
    n, m = theta.shape
    both = np.empty(n + m)  # Kᵀ v and the result in one allocation
    _mv_into(K, v, True, both[:n])
    y = both[n:]
    _mv_into(theta, both[:n], True, y)
    return y


def null_space_residual(K: np.ndarray, y: np.ndarray, z: np.ndarray, use_z: bool) -> np.ndarray:
    """y − K z: the task-space vector the inverse X multiplies in u = X y + (I − X K) z
    (Eq. 9), z the posture velocity (``use_z``; else y itself). Every compiled command, the
    filtered inverse's and the baselines', goes through this one copy of (9)."""
    w = y.copy()
    subtract_posture(K, w, z, use_z)
    return w


def subtract_posture(K: np.ndarray, w: np.ndarray, z: np.ndarray, use_z: bool) -> None:
    """w ← w − K z in place (``use_z``; else w unchanged): :func:`null_space_residual` into a
    vector the caller owns (a tick's own temporary: no copy)."""
    m, n = K.shape
    if use_z:
        for i in range(m):
            acc = 0.0
            for k in range(n):
                acc += K[i, k] * z[k]
            w[i] -= acc


def null_space_command(
    X: np.ndarray, K: np.ndarray, y: np.ndarray, z: np.ndarray, use_z: bool, u: np.ndarray
) -> None:
    """u = X y + (I − X K) z (Eq. 9) into ``u`` (n,) for an explicit n×m inverse X (Θ).
    ``y`` is the caller's temporary (:func:`task_vector`'s result) and is overwritten with
    the residual y − K z (:func:`subtract_posture`), so no copy of it is made."""
    n, m = X.shape
    w = y
    subtract_posture(K, w, z, use_z)
    for i in range(n):
        acc = z[i] if use_z else 0.0
        for j in range(m):
            acc += X[i, j] * w[j]
        u[i] = acc


if AVAILABLE:  # pragma: no cover
    phi1_scalar = njit_cached(phi1_scalar)
    descending_sqrt_into = njit_cached(descending_sqrt_into)
    descending_sqrt = njit_cached(descending_sqrt)
    _sym_eig = njit_cached(_sym_eig)
    _copy = njit_cached(_copy)
    _scale_columns = njit_cached(_scale_columns)
    _scale_rows = njit_cached(_scale_rows)
    _add_mm = njit_cached(_add_mm)
    _add_forcing = njit_cached(_add_forcing)
    exact_step = njit_cached(exact_step)
    jacobi_svd = njit_cached(jacobi_svd)
    mode_floors = njit_cached(mode_floors)
    floor_step = njit_cached(floor_step)
    frame_hessian = njit_cached(frame_hessian)
    fold_curvature = njit_cached(fold_curvature)
    any_below_floor = njit_cached(any_below_floor)
    any_below_level = njit_cached(any_below_level)
    inward_mode = njit_cached(inward_mode)
    escape_vector = njit_cached(escape_vector)
    curvature_speed = njit_cached(curvature_speed)
    escape_departure = njit_cached(escape_departure)
    crossing_hold = njit_cached(crossing_hold)
    fold_step = njit_cached(fold_step)
    _factor_wide = njit_cached(_factor_wide)
    _exact_update_wide = njit_cached(_exact_update_wide)
    task_vector = njit_cached(task_vector)
    subtract_posture = njit_cached(subtract_posture)
    null_space_residual = njit_cached(null_space_residual)
    null_space_command = njit_cached(null_space_command)
    _floor_update_and_command = njit_cached(_floor_update_and_command)


def _exact_update(K: np.ndarray, theta: np.ndarray, h: float, law: int) -> np.ndarray:
    """Exact step of (29)/(32)/(34) with K frozen (h = Γ dt), in place on ``theta``; returns
    the singular values of K (descending). For m > n the transposed problem is solved
    (Θᵀ estimates (Kᵀ)⁺; the composite law maps onto itself, right and left swap)."""
    m, n = K.shape
    if m <= n:
        return _exact_update_wide(K, theta, h, law)
    tt = np.ascontiguousarray(theta.T)
    swapped = 2 if law == 1 else (1 if law == 2 else 0)
    s = _exact_update_wide(np.ascontiguousarray(K.T), tt, h, swapped)
    theta[:, :] = tt.T
    return s


def _update_and_command(
    K: np.ndarray,
    theta: np.ndarray,
    h: float,
    law: int,
    v: np.ndarray,
    z: np.ndarray,
    use_z: bool,
    modified: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The estimator's tick in one call: the exact update of Θ with K frozen (h = Γ dt), then
    u = Θ Θᵀ Kᵀ v (47) (``modified``) or u = Θ v, plus (I − Θ K) z (9) when ``use_z``.
    Returns (u, singular values of K)."""
    s = exact_update(K, theta, h, law)
    u = np.empty(theta.shape[0])
    null_space_command(theta, K, task_vector(theta, K, v, modified), z, use_z, u)
    return u, s


if AVAILABLE:  # pragma: no cover - exercised where numba is installed
    exact_update: Any = njit_cached(_exact_update)
    update_and_command: Any = njit_cached(_update_and_command)
    floor_update_and_command: Any = _floor_update_and_command
else:  # pragma: no cover
    exact_update = update_and_command = floor_update_and_command = None


def reraise_interrupt(exc: SystemError) -> None:
    """A Ctrl-C while a numba function runs surfaces as a SystemError whose cause chain holds
    the KeyboardInterrupt: raise that instead (anything else is raised as it was)."""
    cause = exc.__cause__ or exc.__context__
    while cause is not None and not isinstance(cause, KeyboardInterrupt):
        cause = cause.__cause__ or cause.__context__
    if isinstance(cause, KeyboardInterrupt):
        raise KeyboardInterrupt from None
    raise exc


_FAILED: list[str] = []  # why the compiled path was given up in this process, if it was


def _interrupt_in(exc: BaseException) -> bool:
    cause = exc.__cause__ or exc.__context__
    while cause is not None and not isinstance(cause, KeyboardInterrupt):
        cause = cause.__cause__ or cause.__context__
    return cause is not None


def load(call: Any) -> bool:
    """Run ``call`` (a first call of compiled kernels: loads them from this environment's
    cache, or compiles them). A cache that fails to load is deleted and the kernels compiled
    again; if that fails too, False with a one-line :class:`CompiledPathWarning`, and the
    compiled path is given up for this process (:func:`usable`)."""
    if _FAILED:
        return False
    for attempt in range(2):
        try:
            call()
            return True
        except Exception as exc:  # a bad cache entry or a failed compilation
            if isinstance(exc, SystemError) and _interrupt_in(exc):
                raise KeyboardInterrupt from None
            if attempt == 0:
                clear_disk_cache()
                continue
            _FAILED.append(f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            warnings.warn(
                f"filtered-ik: compiled kernels unavailable ({_FAILED[0]}); using the numpy path (slower)",
                CompiledPathWarning,
                stacklevel=5,
            )
    return False


def warm_up(m: int, n: int, floor: bool = False) -> bool:
    """Load (or compile, the first time in an environment: a few seconds) the tick kernel for
    an m×n task (the leaky law's where ``floor``), so that it does not happen inside a control
    loop. K is laid out as the controller passes it: rows of Pinocchio's column-major 6×n
    Jacobian, or C-contiguous (a weighted copy). Returns whether the compiled path is usable
    (see :func:`load`)."""
    if update_and_command is None:
        return False
    rows = np.asfortranarray(np.zeros((6, n)))[:m]
    layouts = (rows, np.zeros((m, n))) if floor else (rows,)

    def call() -> None:
        for K in layouts:
            for modified in (True, False):
                if floor:
                    floor_update_and_command(
                        K, np.zeros((n, m)), 1.0, 0, 1.0, 1.0, np.zeros(m), np.zeros(n), False, modified, 0.0,
                        np.zeros((6, n)), np.ones(m), 0.0, 0.0, 0.0, False, 0.0, 0.0, np.zeros(n), 0.0,
                    )  # fmt: skip
                else:
                    update_and_command(K, np.zeros((n, m)), 1.0, 0, np.zeros(m), np.zeros(n), False, modified)

    return load(call)


def usable() -> bool:
    """Whether the compiled kernels are installed and have not failed in this process."""
    return AVAILABLE and not _FAILED
