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
    # psi = Vt @ theta @ U
    tmp = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += Vt[i, k] * theta[k, j]
            tmp[i, j] = acc
    psi = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += tmp[i, k] * U[k, j]
            if law == 0:
                a = sn2[i] + sm2[j]
            elif law == 1:
                a = sn2[i]
            else:
                a = sm2[j]
            e = math.expm1(-h * a)
            d = e * acc
            if i == j and i < r:
                d -= e / max(s[i], 1e-300)
            psi[i, j] = d
    # theta += Vt.T @ psi @ U.T
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += Vt[k, i] * psi[k, j]
            tmp[i, j] = acc
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += tmp[i, k] * U[j, k]
            theta[i, j] += acc
    return s


def _modified_command(theta: np.ndarray, K: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u = Θ (Θᵀ (Kᵀ v)) (Eq. 47)."""
    m, n = K.shape
    w = np.zeros(n)
    for k in range(n):
        acc = 0.0
        for i in range(m):
            acc += K[i, k] * v[i]
        w[k] = acc
    z = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += theta[k, i] * w[k]
        z[i] = acc
    u = np.zeros(n)
    for k in range(n):
        acc = 0.0
        for i in range(m):
            acc += theta[k, i] * z[i]
        u[k] = acc
    return u


def _filtered_step(K: np.ndarray, theta: np.ndarray, h: float, law: int, v: np.ndarray,
                   z: np.ndarray, use_z: bool) -> tuple[np.ndarray, np.ndarray]:
    """One controller tick fused: the exact update of Θ with K frozen, then u = Θ Θᵀ Kᵀ v
    (47), plus the null-space term (I − Θ K) z (9) when ``use_z``.
    Returns (u, singular values of K)."""
    s = exact_update(K, theta, h, law)
    u = modified_command(theta, K, v)
    if use_z:
        m, n = K.shape
        kz = np.zeros(m)
        for i in range(m):
            acc = 0.0
            for k in range(n):
                acc += K[i, k] * z[k]
            kz[i] = acc
        for k in range(n):
            acc = 0.0
            for i in range(m):
                acc += theta[k, i] * kz[i]
            u[k] += z[k] - acc
    return u, s


if AVAILABLE:  # pragma: no cover - exercised where numba is installed
    exact_update: Any = numba.njit(cache=True, nogil=True)(_exact_update)
    modified_command: Any = numba.njit(cache=True, nogil=True)(_modified_command)
    filtered_step: Any = numba.njit(cache=True, nogil=True)(_filtered_step)
else:  # pragma: no cover
    exact_update = None
    modified_command = None
    filtered_step = None
