"""J-PARSE (Guptasarma, Strong, Zhen & Kennedy, 2025) through its reference package.

Needs ``pip install jparse-robotics`` (the ``peers`` extra).
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..linalg import svd_thin
from ..robot.model import Robot
from ..validation import non_negative, positive
from .base import Controller
from .peers import import_peer
from .spectral import pseudo_inverse


class JParseController(Controller):
    """u = J_parse v, J_parse from ``jparse_robotics.JParseCore.compute``.

    Source: S. Guptasarma, M. Strong, H. Zhen, M. Kennedy III, "J-PARSE: Jacobian-based
    Projection Algorithm for Resolving Singularities Effectively in Inverse Kinematic Control
    of Serial Manipulators", arXiv:2505.00306, 2025; package ``jparse-robotics`` 0.1.0. The
    safety Jacobian keeps σ_i ≥ γ σ_max; commands along singular directions are scaled by
    σ_i/(γ σ_max) times the singular-direction gain. The package is called unchanged (its
    cost per tick, numpy SVD and ``np.matrix`` products, is what users of it pay). The
    null-space term of Eq. (9) uses I − K⁺K (the package's own null space is I − J_s⁺J_s,
    the same where K has full rank).

    Args:
        robot: The arm.
        dt: Control period [s].
        gamma: Singularity threshold γ ∈ (0, 1) on σ_i/σ_max (default 0.1, the package's).
        singular_gain: Gain on the singular-direction feedback, position and angular rows
            (default 1.0, the package's).
        **kwargs: Task, λ (Cartesian gain), posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "jparse"

    def __init__(
        self, robot: Robot, dt: float = 1e-3, *, gamma: float = 0.1, singular_gain: float = 1.0, **kwargs: Any
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        (jparse_robotics,) = import_peer(self.name, "the jparse-robotics package", "peers", "jparse_robotics")
        g = positive(gamma, "gamma (J-PARSE threshold)")
        if not g < 1.0:
            raise InvalidParameterError(f"gamma (J-PARSE threshold) must be in (0, 1), got {gamma!r}")
        self.gamma = g
        self.singular_gain = non_negative(singular_gain, "singular_gain (J-PARSE singular-direction gain)", "1/s")
        self._core = jparse_robotics.JParseCore(gamma=self.gamma)
        self._dims = {"position_dimensions": 3, "angular_dimensions": 3} if self.m == 6 else {}

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        with warnings.catch_warnings():  # jparse-robotics 0.1.0 builds np.matrix objects every call
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            X = self._core.compute(
                K,
                singular_direction_gain_position=self.singular_gain,
                singular_direction_gain_angular=self.singular_gain,
                **self._dims,
            )
        U, s, V = svd_thin(K)
        w = self._manipulability_from(s)
        projector_inverse = pseudo_inverse(U, s, V) if self._use_null_space else X
        return np.asarray(X) @ v, projector_inverse, w
