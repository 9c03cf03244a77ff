"""The undamped baseline u = J† v (Eq. 6), with a documented clamp at exact singularity."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..linalg import svd_thin
from ..robot.model import Robot
from . import compiled
from .base import Controller, kernel_gain


class PseudoInverseController(Controller):
    """u = J† v, J† the Moore–Penrose pseudoinverse of the task Jacobian (6).

    J† is computed from the SVD of J. Singular values below ``rcond · σ_max`` are treated as
    exactly zero (the clamp): at an exact singularity the command has no component along the
    lost direction instead of being infinite. Near (not at) a singularity the command grows
    as 1/σ_min, which is what this baseline is for.

    Args:
        robot: The arm.
        dt: Control period [s].
        rcond: Relative cut-off for small singular values (default 1e-12).
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "pinv"

    def __init__(self, robot: Robot, dt: float = 1e-3, *, rcond: float = 1e-12, **kwargs: Any) -> None:
        super().__init__(robot, dt, **kwargs)
        self.rcond = rcond
        self._use_kernel(compiled.tick, np.zeros((1, 1)), 0.0, 0.0, self.rcond, compiled.PINV)

    rcond = kernel_gain(
        "rcond",
        "C_MOD",
        "rcond",
        "",
        "Relative cut-off for small singular values [1].",
    )

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        U, s, V = svd_thin(K)
        cutoff = self.rcond * (s[0] if s.size else 0.0)
        inv_s = np.zeros_like(s)
        keep = s > cutoff
        inv_s[keep] = 1.0 / s[keep]
        inverse = (V * inv_s) @ U.T
        return inverse @ v, inverse, self._manipulability_from(s)
