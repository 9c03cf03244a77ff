"""Small dense decompositions through eigenpy (Eigen, which Pinocchio is built on).

numpy's ``linalg`` wrappers on 3×3 to 7×7 matrices cost mostly call overhead; Eigen's BDCSVD
through eigenpy costs a fraction of it (docs' "Performance" page). Results are the same to
rounding.
"""

from __future__ import annotations

import eigenpy
import numpy as np

_FULL_UV = 0x04 | 0x10  # Eigen::ComputeFullU | Eigen::ComputeFullV
_THIN_UV = 0x08 | 0x20  # Eigen::ComputeThinU | Eigen::ComputeThinV


def svd_full(K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K = U diag(s) Vᵀ with full U (m×m), s (min(m, n),) descending, full V (n×n)."""
    d = eigenpy.BDCSVD(K, _FULL_UV)
    return d.matrixU(), d.singularValues(), d.matrixV()


def svd_thin(K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K = U diag(s) Vᵀ with thin U (m×r), s (r,), thin V (n×r), r = min(m, n).

    U and V are always 2-D: eigenpy returns an m×1 or n×1 factor (a one-row task, e.g. a
    height task, or a one-joint arm) as a 1-D array, which the callers' ``V * g`` and
    ``@ U.T`` would broadcast wrongly."""
    m, n = K.shape
    r = min(m, n)
    d = eigenpy.BDCSVD(K, _THIN_UV)
    U, V = d.matrixU(), d.matrixV()
    if r == 1:
        U, V = U.reshape(m, 1), V.reshape(n, 1)
    return U, d.singularValues(), V


def singular_values(K: np.ndarray) -> np.ndarray:
    """Singular values of K, descending."""
    return eigenpy.BDCSVD(K, 0).singularValues()


def add_null_space(u: np.ndarray, X: np.ndarray, K: np.ndarray, z: np.ndarray) -> np.ndarray:
    """u + (I − X K) z in place (Eq. 9): the posture velocity z (n,) projected onto the null
    space of the task Jacobian K (m×n) through its generalised inverse X (n×m). The numpy
    reference of :func:`filtered_ik.estimator.compiled.null_space_command`."""
    u += z - X @ (K @ z)
    return u
