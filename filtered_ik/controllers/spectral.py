"""Inverses built from the thin SVD K = U diag(σ) Vᵀ, shared by the SVD-based baselines."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from ..linalg import svd_thin
from .base import Controller


def pseudo_inverse(U: np.ndarray, s: np.ndarray, V: np.ndarray, rcond: float = 1e-12) -> np.ndarray:
    """K⁺ = V diag(1/σ_i) Uᵀ, singular values ≤ ``rcond``·σ_max treated as zero (n×m).

    ``K⁺ K`` is then the exact orthogonal projector onto the row space of K, which is what
    the null-space term (I − X K) q̇₀ of Eq. (9) needs from methods whose own inverse is not
    a generalised inverse (Jacobian transpose, SDLS, J-PARSE).
    """
    cutoff = rcond * (float(s[0]) if s.size else 0.0)
    inv_s = np.zeros_like(s)
    keep = s > cutoff
    inv_s[keep] = 1.0 / s[keep]
    return (V * inv_s) @ U.T


def from_singular_values(U: np.ndarray, g: np.ndarray, V: np.ndarray) -> np.ndarray:
    """V diag(g) Uᵀ: the inverse whose gain along the i-th singular pair is g_i (n×m)."""
    return (V * g) @ U.T


class SpectralController(Controller):
    """A controller whose inverse is V diag(g(σ)) Uᵀ: one gain per singular value of the task
    Jacobian's thin SVD (constant DLS, numerical filtering, the singular-value filter).
    Subclasses give :meth:`singular_gains`."""

    @abstractmethod
    def singular_gains(self, s: np.ndarray) -> np.ndarray:
        """The inverse's gain g_i along each singular pair, for singular values ``s`` (descending)."""

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        U, s, V = svd_thin(K)
        inverse = from_singular_values(U, self.singular_gains(s), V)
        return inverse @ v, inverse, self._manipulability_from(s)
