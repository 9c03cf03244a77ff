"""The singular-value filter of Colomé & Torras (IEEE/ASME T-Mech 2015)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..robot.model import Robot
from ..validation import positive
from .spectral import SpectralController


def filtered_singular_value(s: np.ndarray, nu: float, sigma0: float) -> np.ndarray:
    """σ̂ = (σ³ + ν σ² + 2σ + 2σ₀) / (σ² + ν σ + 2): σ̂(0) = σ₀, σ̂ → σ for σ ≫ σ₀."""
    return (s**3 + nu * s * s + 2.0 * s + 2.0 * sigma0) / (s * s + nu * s + 2.0)


class SingularValueFilterController(SpectralController):
    """u = Σ (1/σ̂_i) v_i u_iᵀ v, σ̂_i the filtered singular values of the task Jacobian.

    Source: A. Colomé and C. Torras, "Closed-loop inverse kinematics for redundant robots:
    comparative assessment and two enhancements", IEEE/ASME Trans. Mechatronics 20(2),
    944–955, 2015 (the "singular value filtering" enhancement). Implemented: the filter
    σ̂ = (σ³ + νσ² + 2σ + 2σ₀)/(σ² + νσ + 2), which is ≥ σ₀ > 0 for σ ≥ 0, so the inverse
    gain 1/σ̂ is bounded by 1/σ₀; with the paper's ν = 10, σ₀ = 0.005. The paper applies it
    to J's SVD in a CLIK loop exactly like this; its joint-limit enhancement is not
    included. The formula is reproduced from the paper's text as best we could check it (no
    copy of the paper was available offline); the test pins this exact expression.

    Args:
        robot: The arm.
        dt: Control period [s].
        nu: Shape factor ν [1/m for position tasks] (default 10).
        sigma0: Floor σ₀ of the filtered singular values [m] (default 0.005).
        **kwargs: Task, λ (Cartesian gain), posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "svf"

    def __init__(
        self, robot: Robot, dt: float = 1e-3, *, nu: float = 10.0, sigma0: float = 0.005, **kwargs: Any
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        self.nu = positive(nu, "nu (ν)", "1/m")
        self.sigma0 = positive(sigma0, "sigma0 (σ₀)", "m")

    def singular_gains(self, s: np.ndarray) -> np.ndarray:
        """1/σ̂_i."""
        return 1.0 / filtered_singular_value(s, self.nu, self.sigma0)
