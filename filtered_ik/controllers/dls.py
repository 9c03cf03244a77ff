"""Damped least squares with manipulability-based damping, the paper's baseline (10)–(11)."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from ..linalg import svd_thin
from ..robot.model import Robot
from . import compiled
from .base import Controller, kernel_gain


def damping(w: float, alpha0: float, w0: float) -> float:
    """α of Eq. (11): 0 for w ≥ w₀, α₀ (1 − w/w₀)² inside the singular neighbourhood."""
    if w >= w0:
        return 0.0
    r = 1.0 - w / w0
    return alpha0 * r * r


class DLSController(Controller):
    """u = J* v with J* = Jᵀ (J Jᵀ + α I)⁻¹ (10) and α from the manipulability w (11).

    Args:
        robot: The arm.
        dt: Control period [s].
        alpha0: Damping scale α₀ [m²]; default the profile's (:mod:`filtered_ik.settings`:
            the paper's 300 cm² = 0.03 m²).
        w0: Singular-neighbourhood bound w₀ on w = sqrt(det(J Jᵀ)) [m³ for position tasks]
            (default the profile's: the paper's 10³ cm³ = 1e-3 m³). For pose tasks w mixes
            units; pick w₀ for your arm.
            With more task rows than joints (m > n) w is the product of the n singular values.
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "dls"

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        *,
        alpha0: float | None = None,
        w0: float | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        alpha0 = self.profile.dls_alpha0 if alpha0 is None else alpha0
        w0 = self.profile.dls_w0 if w0 is None else w0
        self.alpha0 = alpha0
        self.w0 = w0
        self._alpha = np.zeros((1, 1))  # α of the last tick, written by either path (the kernel's 2-D state)
        self._use_kernel(compiled.tick, self._alpha, self.alpha0, self.w0, 0.0, compiled.DLS)

    alpha0 = kernel_gain(
        "alpha0",
        "C_H",
        "alpha0 (α₀)",
        "m²",
        "Damping scale α₀ of Eq. (11) [m²]; setting it takes effect on both paths.",
    )
    w0 = kernel_gain(
        "w0",
        "C_LAW",
        "w0 (w₀)",
        "m³",
        "Singular-neighbourhood bound w₀ of Eq. (11) [m³].",
    )

    @property
    def damping(self) -> float:
        """α of the last tick (Eq. 11) [m²]."""
        return float(self._alpha[0, 0])

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        U, s, V = svd_thin(K)
        w = self._manipulability_from(s)  # logged: sqrt(det(K Kᵀ)) (Eq. 11), 0 when m > n
        # the damping's w is Π of the min(m, n) singular values: sqrt(det(K Kᵀ)) when m ≤ n, and
        # for m > n (more task rows than joints) the same product over the n that exist, so a
        # well-conditioned 2-joint arm on a 3-D task is not damped forever (det(K Kᵀ) ≡ 0 there).
        w_damping = math.prod(s.tolist())
        self._alpha[0, 0] = alpha = damping(w_damping, self.alpha0, self.w0)
        # J* = Jᵀ (J Jᵀ + αI)⁻¹ = V diag(σ/(σ² + α)) Uᵀ (10); α > 0 whenever some σ = 0
        inverse = (V * (s / (s * s + alpha))) @ U.T
        return inverse @ v, inverse, w
