"""Numerical filtering: damping only along the vanishing singular direction(s).

Sources: A. A. Maciejewski and C. A. Klein, "Numerical filtering for the operation of
robotic manipulators through kinematically singular configurations", J. Robotic Systems
5(6), 1988; S. Chiaverini, "Singularity-robust task-priority redundancy resolution for
real-time kinematic control of robot manipulators", IEEE Trans. Robot. Automat. 13(3), 1997.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..robot.model import Robot
from ..validation import positive
from .spectral import SpectralController


def selective_damping(s: np.ndarray, epsilon: float, lam_max: float) -> np.ndarray:
    """λ_i² per singular value: (1 − (σ_i/ε)²) λ_max² where σ_i < ε, else 0 [m²]."""
    r = np.clip(s / epsilon, 0.0, 1.0)
    return (1.0 - r * r) * (lam_max * lam_max)


class SelectiveDampingController(SpectralController):
    """u = Σ σ_i/(σ_i² + λ_i²) v_i u_iᵀ v with λ_i² = (1 − (σ_i/ε)²) λ_max² for σ_i < ε.

    Directions whose singular value is at least ε are inverted exactly (1/σ_i); only the
    vanishing ones are damped, with Chiaverini's (1997) damping schedule, so tracking away
    from the singular direction is not degraded the way constant DLS degrades it. Where one
    σ vanishes this is exactly Maciejewski & Klein's numerical filter / Chiaverini's
    J* = Σ_{i<m} v_i u_iᵀ/σ_i + σ_m/(σ_m² + λ²) v_m u_mᵀ; where several fall below ε each
    gets its own λ_i. Differences from the sources: σ_i come from an exact SVD each tick
    (Chiaverini estimates σ_m recursively; Maciejewski & Klein track the SVD incrementally).

    Args:
        robot: The arm.
        dt: Control period [s].
        epsilon: Singular region ε [m for position tasks] (default 0.04).
        lam_max: Largest damping λ_max [m] (default 0.04).
        **kwargs: Task, λ (Cartesian gain), posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "nf"

    def __init__(
        self, robot: Robot, dt: float = 1e-3, *, epsilon: float = 0.04, lam_max: float = 0.04, **kwargs: Any
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        self.epsilon = positive(epsilon, "epsilon (ε)", "m")
        self.lam_max = positive(lam_max, "lam_max (λ_max)", "m")

    def singular_gains(self, s: np.ndarray) -> np.ndarray:
        """σ_i/(σ_i² + λ_i²) (0 where both vanish)."""
        denom = s * s + selective_damping(s, self.epsilon, self.lam_max)
        return np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
