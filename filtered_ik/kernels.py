"""Compiled inner loops of the filtered-inverse step (optional: needs numba, the ``fast`` extra).

The exact update (36)–(45) and the modified command (47) on 3×3…6×7 matrices cost ~20 µs
in numpy, almost all of it per-call overhead of ~25 small array operations. Compiled, the
same arithmetic takes ~2 µs. Without numba (or with ``FILTERED_IK_JIT=0`` in the environment)
the numpy implementation in :mod:`filtered_ik.estimator` is used; both give the same results
to rounding (tested).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

LAW_CODES = {"composite": 0, "right": 1, "left": 2}

try:  # pragma: no cover - depends on the environment
    if os.environ.get("FILTERED_IK_JIT", "1") == "0":
        raise ImportError("disabled by FILTERED_IK_JIT=0")
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None
    AVAILABLE = False


def _mm(A: np.ndarray, B: np.ndarray, ta: bool, tb: bool) -> np.ndarray:
    """op(A) @ op(B) with op = transpose where ``ta`` / ``tb``, as plain loops (tiny sizes)."""
    rows = A.shape[1] if ta else A.shape[0]
    inner = A.shape[0] if ta else A.shape[1]
    cols = B.shape[0] if tb else B.shape[1]
    C = np.zeros((rows, cols))
    for i in range(rows):
        for j in range(cols):
            acc = 0.0
            for k in range(inner):
                acc += (A[k, i] if ta else A[i, k]) * (B[j, k] if tb else B[k, j])
            C[i, j] = acc
    return C


def _mv(A: np.ndarray, x: np.ndarray, ta: bool) -> np.ndarray:
    """op(A) @ x, op = transpose where ``ta``."""
    rows = A.shape[1] if ta else A.shape[0]
    inner = A.shape[0] if ta else A.shape[1]
    y = np.zeros(rows)
    for i in range(rows):
        acc = 0.0
        for k in range(inner):
            acc += (A[k, i] if ta else A[i, k]) * x[k]
        y[i] = acc
    return y


if AVAILABLE:  # pragma: no cover - the helpers must be compiled before the kernels use them
    _mm = numba.njit(cache=True, nogil=True)(_mm)
    _mv = numba.njit(cache=True, nogil=True)(_mv)


def _exact_update(K: np.ndarray, theta: np.ndarray, h: float, law: int) -> np.ndarray:
    """Θ ← Θ + V ΔΨ Uᵀ with ΔΨ_ij = expm1(−a_ij) ψ_ij (+ the forcing −expm1(−a_ii)/σ_i on the
    diagonal), a_ij = h(σ_i*² + σ_j*²) (composite), hσ_i*² (right), hσ_j*² (left), h = Γ dt.
    Updates ``theta`` in place; returns the singular values of K."""
    m, n = K.shape
    U, s, Vt = np.linalg.svd(np.ascontiguousarray(K))
    r = min(m, n)
    sn2 = np.zeros(n)
    sm2 = np.zeros(m)
    for i in range(r):
        sn2[i] = s[i] * s[i]
        sm2[i] = s[i] * s[i]
    psi = _mm(_mm(Vt, theta, False, False), U, False, False)  # Ψ = Vᵀ Θ U (36)
    for i in range(n):
        for j in range(m):
            if law == 0:
                a = sn2[i] + sm2[j]
            elif law == 1:
                a = sn2[i]
            else:
                a = sm2[j]
            e = math.expm1(-h * a)
            d = e * psi[i, j]
            if i == j and i < r:
                d -= e / max(s[i], 1e-300)
            psi[i, j] = d
    theta += _mm(_mm(Vt, psi, True, False), U, False, True)  # Θ += V ΔΨ Uᵀ
    return s


def _modified_command(theta: np.ndarray, K: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u = Θ (Θᵀ (Kᵀ v)) (Eq. 47)."""
    return _mv(theta, _mv(theta, _mv(K, v, True), True), False)


def _filtered_step(K: np.ndarray, theta: np.ndarray, h: float, law: int, v: np.ndarray,
                   z: np.ndarray, use_z: bool) -> tuple[np.ndarray, np.ndarray]:
    """One controller tick fused: the exact update of Θ with K frozen, then u = Θ Θᵀ Kᵀ v
    (47), plus the null-space term (I − Θ K) z (9) when ``use_z``.
    Returns (u, singular values of K)."""
    s = exact_update(K, theta, h, law)
    u = modified_command(theta, K, v)
    if use_z:
        u += z - _mv(theta, _mv(K, z, False), False)
    return u, s


if AVAILABLE:  # pragma: no cover - exercised where numba is installed
    exact_update: Any = numba.njit(cache=True, nogil=True)(_exact_update)
    modified_command: Any = numba.njit(cache=True, nogil=True)(_modified_command)
    filtered_step: Any = numba.njit(cache=True, nogil=True)(_filtered_step)
else:  # pragma: no cover
    exact_update = None
    modified_command = None
    filtered_step = None
