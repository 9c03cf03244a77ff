"""Damped least squares with a constant damping factor (Wampler 1986; Nakamura & Hanafusa 1986)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..robot.model import Robot
from ..validation import positive
from .spectral import SpectralController


class ConstantDLSController(SpectralController):
    """u = Jᵀ (J Jᵀ + λ² I)⁻¹ v = Σ σ_i/(σ_i² + λ²) v_i u_iᵀ v, λ² constant.

    Sources: C. W. Wampler, "Manipulator inverse kinematic solutions based on vector
    formulations and damped least-squares methods", IEEE Trans. SMC 16(1), 1986; Y. Nakamura
    and H. Hanafusa, "Inverse kinematic solutions with singularity robustness for robot
    manipulator control", ASME J. Dyn. Syst. Meas. Control 108, 1986. The damping is the
    same everywhere in the workspace (unlike the paper's manipulability-scheduled α, Eq. 11).

    Args:
        robot: The arm.
        dt: Control period [s].
        damping: λ² [m² for position tasks; mixed m²/rad² for pose tasks] (default 2.5e-3,
            λ = 5 cm).
        **kwargs: Task, λ (Cartesian gain), posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "dls-const"

    def __init__(self, robot: Robot, dt: float = 1e-3, *, damping: float = 2.5e-3, **kwargs: Any) -> None:
        super().__init__(robot, dt, **kwargs)
        self.damping = positive(damping, "damping (λ²)", "m²")

    def singular_gains(self, s: np.ndarray) -> np.ndarray:
        """σ_i/(σ_i² + λ²)."""
        return s / (s * s + self.damping)
