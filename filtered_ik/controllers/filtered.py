"""The filtered-inverse controller of Vargas, Leite & Costa (MED 2013)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..estimator.filtered_inverse import FilteredInverse
from ..robot.model import Robot
from ..settings import PAPER, REAL_ARM
from . import compiled
from .base import Controller

PAPER_GAMMA = PAPER.filter_gain(1.0)
"""The paper's Γ = 15 cm⁻²s⁻¹ in SI [1/(m²·s)] (Section V); :data:`filtered_ik.settings.PAPER`."""

REAL_ARM_GAMMA_DT = REAL_ARM.gamma_dt
"""Γ·dt of the default Γ on real arms [1/m²] (:data:`filtered_ik.settings.REAL_ARM`)."""


class FilteredInverseController(Controller):
    """u = Θ_M v with Θ_M = Θ Θᵀ Kᵀ (47), Θ the filtered inverse of K = J(q) (34).

    Each tick first advances Θ over ``dt`` with K = J(q) frozen (exact zero-order hold by
    default, see :class:`~filtered_ik.estimator.FilteredInverse`), then commands with the
    updated Θ.

    Args:
        robot: The arm.
        dt: Control period [s].
        gamma: Filter gain Γ (scalar, or SPD n×n) [1/(m²·s) for position tasks]. Default: the
            paper's 15 cm⁻²s⁻¹ = 1.5e5 (SI) on the paper's Zebra model; on real arms
            (``robot.real_arm``) :data:`REAL_ARM_GAMMA_DT` / dt (1e4 at dt = 1 ms). Why: one
            tick of the filter moves Θ by the factor exp(−Γσ²dt) along a direction of singular
            value σ, so with the paper's Γ at 1 kHz (Γσ²dt = 150σ²) Θ is K⁺ within a tick down
            to σ ≈ 0.08 and within a few ticks down to σ ≈ 3e-3: beyond reach the command is the
            pseudoinverse's, ~v/σ, and the discrete loop overshoots the singular configuration
            every tick (Panda pose stretch: 176 rad/s, sign flips at the sampling rate). With
            Γ dt = 10 (Γσ²dt = 10σ²) Θ lags, bounded, where σ ≲ 0.3 changes faster than
            10σ²/dt. Measured (limits on): Γ dt = 10 gives 0.6 flips/s and peak q̈ 102 rad/s² on
            the Panda stretch, Γ dt = 30 already 155 flips/s; reachable circles are tracked to
            1e-5–5e-5 m (scripts/real_arms.py), 6e-4 m where σ_min dips to 0.03 on the way.
        modified: Use the modified law (47) u = Θ Θᵀ Kᵀ v (default, the paper's proposal);
            ``False`` commands u = Θ v.
        law: Update law, ``"composite"`` (34), ``"right"`` (29) or ``"left"`` (32).
        integrator: ``"exact"`` or ``"euler"`` (refuses unstable steps).
        theta0: Initial Θ (n×m), default zeros.
        jit: Use the compiled step of :mod:`filtered_ik.estimator.compiled` where numba is installed.
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "filtered"

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        *,
        gamma: float | np.ndarray | None = None,
        modified: bool = True,
        law: str = "composite",
        integrator: str = "exact",
        theta0: np.ndarray | None = None,
        jit: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        if gamma is None:
            gamma = self.profile.filter_gain(self.dt)
        if not isinstance(modified, (bool, np.bool_)):
            raise InvalidParameterError(
                f"modified (use the modified law 47) must be True or False, got {modified!r}"
            )
        self.modified = bool(modified)
        self.jit = bool(jit)
        self.estimator = FilteredInverse(
            self.m, self.n, gamma, law=law, integrator=integrator, theta0=theta0, jit=jit
        )
        fused = self.estimator.fused_state()
        if fused is not None and self.m <= self.n:  # the whole tick as one compiled call
            theta, gamma_scalar, law_code = fused
            h = gamma_scalar * self.dt
            if self._use_kernel(compiled.filtered_tick, theta, h, law_code, float(self.modified)):
                # σ of each tick's K: the compiled tick writes them here (a view, rewritten each tick)
                self._sview = self._buf.sigma
                self.estimator.singular_values = self._sview
        if self._kernel is None:
            self.estimator.warm_up()  # compile/load the estimator's tick now, not inside the first tick

    @property
    def backend(self) -> str:
        """``"compiled"`` (the fused tick, or the estimator's compiled update) or ``"numpy"``."""
        return "compiled" if self._kernel is not None else self.estimator.backend

    @property
    def theta(self) -> np.ndarray:
        """Current estimate Θ of K⁺ (n×m), read-only."""
        return self.estimator.theta

    @property
    def gamma(self) -> float | list[list[float]]:
        """Γ [1/(m²·s)]: the scalar, or the SPD matrix as nested lists."""
        est = self.estimator
        return est.gamma_scalar if est.gamma_scalar is not None else np.asarray(est.gamma).tolist()

    @property
    def law(self) -> str:
        """The update law: ``"composite"`` (34), ``"right"`` (29) or ``"left"`` (32)."""
        return self.estimator.law

    @property
    def integrator(self) -> str:
        """``"exact"`` (zero-order hold) or ``"euler"``."""
        return self.estimator.integrator

    @property
    def theta0(self) -> np.ndarray:
        """Θ(0), the value :meth:`reset` restores (n×m)."""
        return self.estimator.theta0

    def _reset_state(self) -> None:
        self.estimator.reset()

    def _rebind(self) -> None:
        super()._rebind()
        self._sview = self._buf.sigma
        self.estimator.singular_values = self._sview

    def _save_state(self) -> Any:
        return self.estimator.theta.copy()

    def _restore_state(self, saved: Any) -> None:
        self.estimator.restore(saved)

    def _command(self, K: np.ndarray, v: np.ndarray, z: np.ndarray | None) -> tuple[np.ndarray, float]:
        # the estimator advances Θ over dt (K frozen), then u = Θ Θᵀ Kᵀ v (47) + (I − ΘK) z (9)
        est = self.estimator
        u = est.update_and_command(K, self.dt, v, z, modified=self.modified)
        if self._kernel is not None:  # keep σ where the compiled tick puts them
            self._sview[:] = est.singular_values
            est.singular_values = self._sview
        return u, self._manipulability_from(est.singular_values)

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        u = self.estimator.update_and_command(K, self.dt, v, modified=self.modified)
        return u, self.estimator.theta, self._manipulability_from(self.estimator.singular_values)
