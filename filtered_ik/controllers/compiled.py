"""The compiled controller tick: input checks, task error, the law and the null-space term in one call.

A controller tick on 3×3…6×7 matrices is ~30 small array operations; in numpy their
per-call overhead is the whole cost (measured: docs' "Performance" page). Here each
controller's tick after Pinocchio's forward pass is one call of the numba kernel :data:`tick`
taking the Jacobian and tip pose Pinocchio computed, the user's q, target and feed-forward
velocity, and writing the command and the tick's measurements into a buffer. It also checks
the input (finite, rotation RᵀR = I and det R = 1, bottom row of a 4×4 pose, with the
tolerances of :mod:`filtered_ik.validation`) before touching any state, so that validation
costs no extra call: on a bad input it returns :data:`BAD_INPUT` and the caller re-runs the
validated Python path, which raises the specific error.

The three inverses it runs (``const[C_KIND]``) share one factorisation, a one-sided Jacobi SVD (Hestenes) of Kᵀ
(:func:`filtered_ik.estimator.compiled.jacobi_svd`),
warm-started from the previous tick's left singular vectors (K moves little between ticks, so
one or two sweeps converge): W = Kᵀ Q with orthogonal Q rotated until W's columns are
orthogonal gives K Kᵀ = Q diag(σ²) Qᵀ and W = V Σ, to full relative accuracy in every σ.

* filtered inverse: the estimator's own exact step of Θ (36)–(45),
  :func:`filtered_ik.estimator.compiled.exact_step` (U = Q, B = W), or the floor law's leaky
  step :func:`~filtered_ik.estimator.compiled.floor_step` on the weighted K̃, then its (47)
  (:func:`~filtered_ik.estimator.compiled.task_vector`) and (9);
* DLS: J* = Σ_j w_j q_jᵀ / (σ_j² + α) (10), α from w = Π σ_j (11);
* pseudoinverse: J† = Σ_j w_j q_jᵀ / σ_j² over σ_j > rcond σ_max (6).

Every tick ends in the one compiled copy of the null-space term (9),
:func:`filtered_ik.estimator.compiled.null_space_command`. State (Θ, the warm start Q) is
written only when the command is finite: a refused tick leaves the controller as it was.

Layout of ``const`` (per controller, fixed): [λ, k₀, h = Γ dt or α₀, law or w₀, use_z,
modified or rcond, m, kind (FILTERED, DLS or PINV), rest (n), wrap flags (n)], then for the
filtered inverse with the floor law :func:`floor_constants`.
Layout of ``out`` (per controller, reused):
:func:`layout` — [u (n), ‖e_p‖, angle, w, e (m), σ descending (min(m, n)), Q (m·m)] — read in
Python through :class:`TickBuffer`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..estimator import compiled as est_kernels
from ..estimator.jit_cache import njit_cached
from ..validation import ROTATION_TOLERANCE

OK, BAD_INPUT, NON_FINITE = 0, 1, 2
C_LAM, C_K0, C_H, C_LAW, C_USE_Z, C_MOD, C_M, C_KIND, C_REST = 0, 1, 2, 3, 4, 5, 6, 7, 8
FILTERED, DLS, PINV = 0.0, 1.0, 2.0  # const[C_KIND]: which inverse the tick runs
# the floor law's constants, after the wrap flags
(F_FLOOR2, F_BETA_DT, F_WSCALE, F_INV_SPEED, F_ESCAPE, F_DEPART_DT, F_CURV, F_HOLD, F_HOLD_DT, F_FOLD, F_W) = (
    range(11)
)


def floor_constants(
    floor: float,
    beta_dt: float,
    w_scale: float,
    weights: np.ndarray,
    inv_speed: float = 0.0,
    escape: float = 0.0,
    dt: float = 0.0,
    curv_floor: float = 0.0,
    hold: float = 0.0,
    hold_dt: float = 0.0,
    fold_eta_dt: float = 0.0,
) -> np.ndarray:
    """The filtered tick's floor-law constants, appended to ``const`` after the wrap flags:
    [σ_f² of the leak (0: none), β dt of the demand floor (0: none), ℓ³ (w of K from the σ̃
    of K̃), 1/ω of the mode-speed bound [s/rad] (0: none), κ_e of the fold escape [1] (0:
    none), dt [s] of the escape's departure where velocity limits are enforced (0: none), c_min
    of the curvature floor [1] (0: none), c_max of the crossing hold [1] (0: none) and its dt
    [s], η/dt of the fold-step bound [1/s] (0: none), the row weights W (m)]."""
    head = [floor * floor, beta_dt, w_scale, inv_speed, escape, dt, curv_floor, hold, hold_dt, fold_eta_dt]
    return np.concatenate((head, weights))


def load(kernel: Any, m: int, J: np.ndarray, state: np.ndarray, kind: float = FILTERED, extra: int = 0) -> bool:
    """Load (or compile, the first time in an environment) ``kernel`` for the argument types
    the controllers pass (``J`` as Pinocchio returns it, everything else C-contiguous
    float64; ``kind`` the inverse, ``extra`` constants after the wrap flags), then stop it
    compiling more: other types raise ``TypeError`` and take the Python path. False, with
    one warning, where loading and compiling fail."""
    if kernel is None:
        return False
    n = J.shape[1]
    const = np.zeros(C_REST + 2 * n + extra)
    const[C_M] = m
    const[C_KIND] = kind

    def call() -> None:
        kernel(
            J,
            np.eye(4),
            np.zeros(n),
            np.zeros(3),
            np.eye(3),
            np.zeros(m),
            state.copy(),
            const,
            np.zeros(out_size(m, n)),
        )

    if not est_kernels.load(call):
        return False
    kernel.disable_compile()
    return True


def layout(m: int, n: int) -> tuple[int, int, int, int, int, int]:
    """Offsets in ``out`` for an m×n task: (‖e_p‖ at, e at, σ at, Q at, the last command at,
    total length); u is out[:n], then ‖e_p‖, the rotation angle and w; the last command (n)
    is the command of the last tick that succeeded (the crossing hold's, docs/method.md §14).
    The one description of the buffer."""
    at_norms = n
    at_e = at_norms + 3
    at_sigma = at_e + m
    at_q = at_sigma + min(m, n)
    at_last = at_q + m * m
    return at_norms, at_e, at_sigma, at_q, at_last, at_last + n


_layout = layout  # what the kernels call (compiled below where numba is available)


def out_size(m: int, n: int) -> int:
    """Length of the ``out`` buffer for an m×n task."""
    return layout(m, n)[5]


class TickBuffer(NamedTuple):
    """Named views into one controller's ``out`` buffer (see :func:`layout`)."""

    out: np.ndarray
    u: np.ndarray  # (n,) the command [rad/s]
    norms: np.ndarray  # (3,) ‖e_p‖ [m], rotation angle [rad], w
    error: np.ndarray  # (m,) the task error e [m, rad]
    sigma: np.ndarray  # (min(m, n),) σ of K, descending
    warm_start: np.ndarray  # (m, m) Q of the last factorisation
    last: np.ndarray  # (n,) the command of the last tick that succeeded [rad/s]

    @classmethod
    def allocate(cls, m: int, n: int) -> TickBuffer:
        """A zeroed buffer with Q = I (the first factorisation's warm start)."""
        buf = cls.views(np.zeros(out_size(m, n)), m, n)
        buf.warm_start[...] = np.eye(m)
        return buf

    @classmethod
    def views(cls, out: np.ndarray, m: int, n: int) -> TickBuffer:
        """The named views of an existing ``out`` buffer (e.g. after a copy of the controller)."""
        at_norms, at_e, at_sigma, at_q, at_last, size = layout(m, n)
        return cls(out, out[:n], out[at_norms:at_e], out[at_e:at_sigma], out[at_sigma:at_q],
                   out[at_q:at_last].reshape(m, m), out[at_last:size])  # fmt: skip


def _rotation_ok(T: np.ndarray) -> bool:
    """T[:3, :3] is a rotation (max |RᵀR − I| and |det R − 1| ≤ ROTATION_TOLERANCE, as
    :func:`filtered_ik.validation.as_rotation`), T is finite, and a 4×4 T has the bottom row
    [0, 0, 0, 1] (as :func:`filtered_ik.validation.as_pose_matrix`)."""
    tol = ROTATION_TOLERANCE
    for i in range(T.shape[0]):
        for j in range(T.shape[1]):
            if not math.isfinite(T[i, j]):
                return False
    if T.shape[0] == 4 and (
        abs(T[3, 0]) > tol or abs(T[3, 1]) > tol or abs(T[3, 2]) > tol or abs(T[3, 3] - 1.0) > tol
    ):
        return False
    for i in range(3):
        for j in range(3):
            acc = T[0, i] * T[0, j] + T[1, i] * T[1, j] + T[2, i] * T[2, j]
            if abs(acc - (1.0 if i == j else 0.0)) > tol:
                return False
    det = (
        T[0, 0] * (T[1, 1] * T[2, 2] - T[1, 2] * T[2, 1])
        - T[0, 1] * (T[1, 0] * T[2, 2] - T[1, 2] * T[2, 0])
        + T[0, 2] * (T[1, 0] * T[2, 1] - T[1, 1] * T[2, 0])
    )
    return abs(det - 1.0) <= tol


def _log3_error(T: np.ndarray, H: np.ndarray, out: np.ndarray, at: int) -> float:
    """out[at:at+3] = log₃(R_d Rᵀ) (R_d = T[:3, :3], R = H[:3, :3]): the rotation vector
    [rad] turning R onto R_d in world axes, as ``pinocchio.log3`` computes it; returns the angle."""
    E = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            E[i, j] = T[i, 0] * H[j, 0] + T[i, 1] * H[j, 1] + T[i, 2] * H[j, 2]
    vx = E[2, 1] - E[1, 2]
    vy = E[0, 2] - E[2, 0]
    vz = E[1, 0] - E[0, 1]
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    sin = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)
    theta = math.atan2(sin, c)  # acos(c) loses digits near 0 and π; atan2 does not
    if theta < 1e-4:  # θ / sin θ = 1 + θ²/6 + …
        k = 0.5 * (1.0 + theta * theta / 6.0)
        out[at], out[at + 1], out[at + 2] = k * vx, k * vy, k * vz
    elif theta < math.pi - 1e-4:
        k = theta / (2.0 * math.sin(theta))
        out[at], out[at + 1], out[at + 2] = k * vx, k * vy, k * vz
    else:  # near π: the axis from the symmetric part, (E + Eᵀ)/2 = c I + (1 − c) a aᵀ
        i = 0
        if E[1, 1] > E[i, i]:
            i = 1
        if E[2, 2] > E[i, i]:
            i = 2
        c0 = 0.5 * (E[0, i] + E[i, 0])
        c1 = 0.5 * (E[1, i] + E[i, 1])
        c2 = 0.5 * (E[2, i] + E[i, 2])
        if i == 0:
            c0 -= c
        elif i == 1:
            c1 -= c
        else:
            c2 -= c
        norm = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        sign = 1.0 if c0 * vx + c1 * vy + c2 * vz >= 0.0 else -1.0
        out[at], out[at + 1], out[at + 2] = (
            sign * theta * c0 / norm,
            sign * theta * c1 / norm,
            sign * theta * c2 / norm,
        )
    return theta


def _finish(out: np.ndarray, s2: np.ndarray, m: int, n: int) -> int:
    """σ descending and w = Π σ (0 when m > n) into ``out``."""
    r = min(m, n)
    at_sigma = _layout(m, n)[2]
    if m <= n:  # σ sorted straight into the buffer
        est_kernels.descending_sqrt_into(s2, out[at_sigma : at_sigma + m])
    else:  # m σ² of which the n largest are kept
        sv = est_kernels.descending_sqrt(s2)
        for j in range(r):
            out[at_sigma + j] = sv[j]
    w = 1.0
    for j in range(r):
        w *= out[at_sigma + j]
    out[n + 2] = w if m <= n else 0.0
    return OK


def _factor(J: np.ndarray, out: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, W, s2) of K = J[:m] by the estimator's
    :func:`~filtered_ik.estimator.compiled.jacobi_svd`, warm-started from the Q stored in
    ``out``; Q is a copy (committed by :func:`_commit` only when the tick succeeds)."""
    n = J.shape[1]
    at = _layout(m, n)[3]
    Q = np.empty((m, m))  # copied by index: a reshape of the slice costs a helper call a tick
    for i in range(m):
        for j in range(m):
            Q[i, j] = out[at + i * m + j]
    W = np.empty((n, m))
    s2 = np.empty(m)
    est_kernels.jacobi_svd(J, m, Q, W, s2)
    return Q, W, s2


def _commit(out: np.ndarray, Q: np.ndarray, m: int, n: int) -> None:
    """Store the factorisation's Q (``out``'s Q slot, :func:`layout`) as the next warm start."""
    at = _layout(m, n)[3]
    for i in range(m):
        for j in range(m):
            out[at + i * m + j] = Q[i, j]


def _factored_command(
    W: np.ndarray, Q: np.ndarray, d: np.ndarray, K: np.ndarray, v: np.ndarray, z: np.ndarray, use_z: bool,
    u: np.ndarray,
) -> None:  # fmt: skip
    """u = X v + (I − X K) z (9) with X = Σ_j d_j w_j q_jᵀ (K = Q diag(σ) (W/σ)ᵀ) applied in
    factored form, X never formed; the residual v − K z is the estimator's
    :func:`~filtered_ik.estimator.compiled.null_space_residual`."""
    n, m = W.shape
    w = v  # the tick's own v, overwritten with the residual v − K z (no copy)
    est_kernels.subtract_posture(K, w, z, use_z)
    c = np.empty(m)
    for j in range(m):
        acc = 0.0
        for i in range(m):
            acc += Q[i, j] * w[i]
        c[j] = d[j] * acc
    for i in range(n):
        acc = z[i] if use_z else 0.0
        for j in range(m):
            acc += W[i, j] * c[j]
        u[i] = acc


def _finite(u: np.ndarray, n: int) -> bool:
    """u[:n] has no NaN or inf."""
    for i in range(n):  # noqa: SIM110 - numba compiles loops, not generators
        if not math.isfinite(u[i]):
            return False
    return True


def _spectral_command(
    J: np.ndarray, new: np.ndarray, const: np.ndarray, v: np.ndarray, z: np.ndarray, out: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The command of an inverse that filters the singular values, X = Σ_j d_j w_j q_jᵀ: DLS
    (``const[C_KIND]`` = :data:`DLS`), d_j = 1/(σ_j² + α) (10) with α(w) (11) (into
    ``new[0]``), or the pseudoinverse (:data:`PINV`), d_j = 1/σ_j² over σ_j > rcond σ_max
    (6); u = X v + (I − X K) z (9) into ``out``. Returns (Q, s2) of the factorisation."""
    n = J.shape[1]
    m = int(const[C_M])
    Q, W, s2 = _factor(J, out, m)
    d = np.empty(m)
    if const[C_KIND] == DLS:
        # w of Eq. (11) over the min(m, n) singular values: sqrt(det(K Kᵀ)) when m ≤ n; for
        # m > n the product of the n that exist (det(K Kᵀ) ≡ 0 would damp a good arm forever)
        w = 1.0
        if m <= n:
            for j in range(m):
                w *= math.sqrt(s2[j])
        else:
            sv = est_kernels.descending_sqrt(s2)
            for j in range(n):
                w *= sv[j]
        alpha0, w0 = const[C_H], const[C_LAW]
        alpha = 0.0 if w >= w0 else alpha0 * (1.0 - w / w0) ** 2
        for j in range(m):
            den = s2[j] + alpha
            d[j] = 1.0 / den if den > 0.0 else 0.0  # σ = 0 and α = 0 only when w ≥ w₀ > 0: never
        new[0, 0] = alpha
    else:
        smax2 = 0.0
        for j in range(m):
            smax2 = max(smax2, s2[j])
        cut = const[C_MOD] * math.sqrt(smax2)
        for j in range(m):
            d[j] = 1.0 / s2[j] if math.sqrt(s2[j]) > cut and s2[j] > 0.0 else 0.0
    _factored_command(W, Q, d, J[:m], v, z, const[C_USE_Z] != 0.0, out)
    return Q, s2


def _filtered_command(
    J: np.ndarray, theta: np.ndarray, new: np.ndarray, const: np.ndarray, v: np.ndarray, z: np.ndarray,
    out: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, float]:  # fmt: skip
    """The filtered inverse's step and command (m ≤ n): the estimator's exact step of Θ with K
    frozen (h = Γ dt), :func:`filtered_ik.estimator.compiled.exact_step` with U = Q and B = W
    — or, with the floor law's constants (:func:`floor_constants`), the leaky step
    :func:`~filtered_ik.estimator.compiled.floor_step` on K̃ = W K and ṽ = W v (the demand
    floor from :func:`~filtered_ik.estimator.compiled.mode_floors`) — into ``new`` (``theta``
    is read only), then u = Θ Θᵀ Kᵀ v (47) (or Θ v) + (I − Θ K) z (9) into ``out``. Returns
    (Q, s2, the factor of w: ℓ³ where K was weighted, else 1)."""
    n = J.shape[1]
    m = int(const[C_M])
    at = C_REST + 2 * n  # the floor law's constants, where present
    weighted = const.shape[0] > at
    if weighted:  # K̃ = W K, ṽ = W v
        K = np.empty((m, n))
        for i in range(m):
            wi = const[at + F_W + i]
            v[i] *= wi
            for k in range(n):
                K[i, k] = wi * J[i, k]
    else:
        K = J[:m]
    U, B, s2 = _factor(K, out, m)
    if weighted and const[at + F_FLOOR2] > 0.0:
        floor2 = const[at + F_FLOOR2]
        weights = const[at + F_W : at + F_W + m]
        f2 = est_kernels.mode_floors(
            U, B, s2, floor2, const[at + F_BETA_DT], v, False, const[at + F_INV_SPEED], J, weights,
            const[at + F_CURV],
        )  # fmt: skip
        est_kernels.floor_step(U, B, s2, f2, theta, const[C_H], int(const[C_LAW]), floor2, new)
        y = est_kernels.task_vector(new, K, v, const[C_MOD] != 0.0)
        kappa = const[at + F_ESCAPE]
        if kappa > 0.0:  # the fold escape on the modes below their floor (§9)
            est_kernels.escape_vector(
                U, B, s2, f2, y, v, J, weights, kappa, new, K, z, const[C_USE_Z] != 0.0, const[C_LAM],
            )  # fmt: skip
        est_kernels.null_space_command(new, K, y, z, const[C_USE_Z] != 0.0, out)
        if kappa > 0.0 and const[at + F_DEPART_DT] > 0.0:  # its departure under velocity limits (§11)
            est_kernels.escape_departure(U, B, s2, f2, v, J, weights, kappa, const[at + F_DEPART_DT], out)
        if const[at + F_HOLD] > 0.0:  # the crossing hold on the last command (§14)
            at_last = _layout(m, n)[4]
            decay = math.exp(-const[C_LAM] * const[at + F_HOLD_DT])
            est_kernels.crossing_hold(
                U, B, s2, floor2, J, weights, const[at + F_HOLD], decay, out[at_last : at_last + n], v, out,
            )  # fmt: skip
        if const[at + F_FOLD] > 0.0:  # the fold-step bound (§16)
            est_kernels.fold_step(U, B, s2, J, weights, const[at + F_FOLD], out)
        return U, s2, const[at + F_WSCALE]
    else:
        est_kernels.exact_step(U, B, s2, theta, const[C_H], int(const[C_LAW]), new)
        y = est_kernels.task_vector(new, K, v, const[C_MOD] != 0.0)
    est_kernels.null_space_command(new, K, y, z, const[C_USE_Z] != 0.0, out)
    return U, s2, const[at + F_WSCALE] if weighted else 1.0


def _tick(
    J: np.ndarray,
    H: np.ndarray,
    q: np.ndarray,
    tp: np.ndarray,
    T: np.ndarray,
    v_des: np.ndarray,
    state: np.ndarray,
    const: np.ndarray,
    out: np.ndarray,
) -> int:
    """One controller tick after Pinocchio's forward pass: check the input and form the task
    velocity v and the posture velocity z, then the controller's inverse by ``const[C_KIND]`` — the filtered
    inverse (:data:`FILTERED`; ``state`` is Θ (n×m, the estimator's own array); :func:`_filtered_command`) or
    a spectral filter (:data:`DLS`, :data:`PINV`; ``state[0, 0]`` is DLS's α, a 1×1 array;
    :func:`_spectral_command`). The state and the factorisation's warm start are written only
    when the command is finite. Returns :data:`OK`, :data:`BAD_INPUT` or :data:`NON_FINITE`."""
    n = J.shape[1]
    m = int(const[C_M])
    # the input checks, e = [p_d − p; log₃(R_d Rᵀ)], v = v_des + λ e (8) and the posture
    # velocity z = k₀ (q_rest − q) (continuous joints wrapped)
    if q.shape[0] != n or v_des.shape[0] != m or tp.shape[0] != 3:
        return BAD_INPUT
    for i in range(n):
        if not math.isfinite(q[i]):
            return BAD_INPUT
    for i in range(m):
        if not math.isfinite(v_des[i]):
            return BAD_INPUT
    if m == 6 and not _rotation_ok(T):
        return BAD_INPUT
    if m == 6 and T.shape[0] == 4:
        p0, p1, p2 = T[0, 3], T[1, 3], T[2, 3]
    else:
        p0, p1, p2 = tp[0], tp[1], tp[2]
    if not (math.isfinite(p0) and math.isfinite(p1) and math.isfinite(p2)):
        return BAD_INPUT
    ie = _layout(m, n)[1]
    out[ie], out[ie + 1], out[ie + 2] = p0 - H[0, 3], p1 - H[1, 3], p2 - H[2, 3]
    out[n] = math.sqrt(out[ie] ** 2 + out[ie + 1] ** 2 + out[ie + 2] ** 2)
    out[n + 1] = _log3_error(T, H, out, ie + 3) if m == 6 else 0.0
    lam = const[C_LAM]
    vz = np.zeros(m + n)  # v and z in one allocation
    v = vz[:m]
    z = vz[m:]
    for i in range(m):
        v[i] = v_des[i] + lam * out[ie + i]
    if const[C_USE_Z] != 0.0:
        k0 = const[C_K0]
        for i in range(n):
            d = const[C_REST + i] - q[i]
            if const[C_REST + n + i] != 0.0:  # continuous joint: the short way round, (−π, π]
                d = math.pi - ((math.pi - d) % (2.0 * math.pi))
            z[i] = k0 * d
    new = state.copy()  # what the tick commits
    scale = 1.0
    if const[C_KIND] == FILTERED:
        Q, s2, scale = _filtered_command(J, state, new, const, v, z, out)
    else:
        Q, s2 = _spectral_command(J, new, const, v, z, out)
    if not _finite(out, n):
        return NON_FINITE
    state[:] = new
    _remember_command(out, s2, const, m, n)
    _commit(out, Q, m, n)
    status = _finish(out, s2, m, n)
    out[n + 2] *= scale  # w of K from the σ̃ of a weighted K̃: Π σ̃ × ℓ³
    return status


def _remember_command(out: np.ndarray, s2: np.ndarray, const: np.ndarray, m: int, n: int) -> None:
    """The crossing hold's memory after a tick that succeeded (docs/method.md §14): this
    tick's command (out[:n]), except while some mode of K̃ is inside the hold region
    (0 < σ̃_j² < σ_f²/4), where the memory keeps the command of the tick before the arm
    entered it, decayed by e^{−λ dt} per tick."""
    at_last = _layout(m, n)[4]
    at = C_REST + 2 * n
    if (
        const[C_KIND] == FILTERED
        and const.shape[0] > at
        and const[at + F_HOLD] > 0.0
        and est_kernels.any_below_level(s2, est_kernels.HOLD_REGION * const[at + F_FLOOR2])
    ):
        decay = math.exp(-const[C_LAM] * const[at + F_HOLD_DT])
        for i in range(n):
            out[at_last + i] *= decay
    else:
        for i in range(n):
            out[at_last + i] = out[i]


if est_kernels.AVAILABLE:  # pragma: no cover - exercised where numba is installed
    _rotation_ok = njit_cached(_rotation_ok)
    _log3_error = njit_cached(_log3_error)
    _layout = njit_cached(layout)  # the kernels' copy; Python calls layout() itself
    _finish = njit_cached(_finish)
    _factor = njit_cached(_factor)
    _commit = njit_cached(_commit)
    _remember_command = njit_cached(_remember_command)
    _factored_command = njit_cached(_factored_command)
    _finite = njit_cached(_finite)
    _spectral_command = njit_cached(_spectral_command)
    _filtered_command = njit_cached(_filtered_command)
    tick: Any = njit_cached(_tick)
else:  # pragma: no cover
    tick = None
kernel_layout: Any = _layout
""":func:`layout` as the kernels call it (compiled where numba is): for kernels of other
modules that read ``out`` (the servo's, :func:`filtered_ik.servo.compiled_box.servo_tick`)."""
