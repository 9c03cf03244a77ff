"""The filtered inverse: a gradient-flow estimate Θ of the (pseudo)inverse of a matrix signal K(t).

For K ∈ R^{m×n} the estimate Θ ∈ R^{n×m} follows one of the paper's laws, with
S_r = KΘ − I_m (26) and S_ℓ = ΘK − I_n (27):

* ``right``     Θ̇ = −Γ Kᵀ S_r                (29)
* ``left``      Θ̇ = −Γ S_ℓ Kᵀ                (32)
* ``composite`` Θ̇ = −Γ (S_ℓ Kᵀ + Kᵀ S_r)     (34), the paper's proposal (default)

:meth:`FilteredInverse.update` advances Θ over one step of length dt with K held constant.

**Exact integrator** (default). For frozen K and scalar Γ the law is linear in Θ and decouples
in the SVD basis K = U Σ Vᵀ: with Ψ = Vᵀ Θ U (36) each entry obeys
ψ̇_ij = −a_ij ψ_ij + b_ij with a_ij = Γ(σ_i*² + σ_j*²) for the composite law (Eqs. 43, 45),
Γσ_i*² for the right law and Γσ_j*² for the left law, and b_ii = cΓσ_i (c = 2 composite, else 1).
The zero-order-hold solution is written as an increment

    Δψ_ij = expm1(−a_ij dt) ψ_ij + b_ij dt φ₁(−a_ij dt),   φ₁(x) = (eˣ − 1)/x,

so that no 1/σ appears (each mode stays well conditioned as σ → 0), modes with σ = 0 get an
increment of exactly zero (property P1), and the step is stable for any dt (|e^{−a dt}| ≤ 1).
An SPD matrix Γ (n×n) is handled exactly too, through the symmetric form of the vectorised
law (see :func:`_matrix_gain_operator`).

**Options of the method study (issue 19; derivations in docs/method.md)**; the leak and the
demand floor also run compiled (:func:`~filtered_ik.estimator.compiled.floor_step`), the others on
numpy only:

* ``feedforward`` — the time-varying-inverse (Zhang/ZNN) term: before the ZOH step,
  Θ ← Θ − Θ_c (K_k − K_{k−1}) Θ_c, the first-order change of K⁺ (d K⁺ = −K⁺ dK K⁺ on the
  range), with Θ_c = V_c V_cᵀ Θ U_c U_cᵀ restricted to the modes with σ ≥ ``converged_floor``
  (so the term stays bounded by ‖ΔK‖/σ_f² near singularities);
* ``step_bound`` η — in :meth:`update_and_command`, each mode's joint step per tick is bounded
  by what the linearisation supports: |v_iᵀ u| dt ≤ η σ_i (K dimensionless, per rad): a
  Newton-like step never crosses the fold of the reach map within one tick;
* ``floor`` σ_f > 0 — the leak (σ_f² I − KᵀK)₊ added to the Lyapunov function:
  V = V_c + ½ tr(Θᵀ M_n Θ) + ½ tr(Θ M_m Θᵀ), M_n = (σ_f² I_n − KᵀK)₊, M_m = (σ_f² I_m − KKᵀ)₊,
  so Θ̇ = −Γ(S_ℓKᵀ + KᵀS_r + M_nΘ + ΘM_m). In the SVD basis every σ*² of the rates becomes
  max(σ*², σ_f²), so ψ_ij decays at Γ(max(σ_i*², σ_f²) + max(σ_j*², σ_f²)) and the diagonal
  fixed point is σ_i / max(σ_i², σ_f²): K⁺ on the modes above σ_f, the gain σ/σ_f² (≤ 1/σ_f)
  below; the null-space rows of Θ decay at least at 2Γσ_f²;
* ``demand`` β — the demand floor: mode i's floor² is min(σ_f², β |u_iᵀ v| dt) in
  :meth:`update_and_command` (v the task velocity): the per-tick crossing condition of a
  Newton-like step across a fold is σ² < κ |u_iᵀ v| dt (κ the fold's curvature), so a floor
  β δ with β > κ never lets it cross, and a mode that is asked little is not damped;
* ``mode_speed`` ω [rad/s per unit of K's columns] — the mode-speed bound of the demand floor:
  mode i's floor² is raised to at least (|u_iᵀ v| / ω)², above σ_f² too, so at the fixed point
  no mode's command v_iᵀu exceeds ω (gain min(1/σ_i, ω/|u_iᵀv|) above the floor, σ_i³/f_i⁴
  below; docs/method.md §8; needs ``demand``);
* ``row_space`` — the command is split along K's row space and null space: its row-space part
  is Θ's (Θ_M v + (I − ΘK) z projected on it, then bounded by ``step_bound``), its null-space
  part the exact (I − V_r V_rᵀ) z. Without it, Θ's null-space rows (which a rotating K fills
  with the 1/σ of a near-singular mode, and which decay only at Γσ_min²) drive large null
  motions that flip sign at the sampling rate beyond reach.

**Forward Euler** (``integrator="euler"``) takes Θ += dt Θ̇ and refuses a step with
dt·λ_max ≥ 2 (λ_max the fastest rate of the law at this K), which would diverge.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import InvalidParameterError, ShapeError, UnstableStepError
from ..linalg import add_null_space, singular_values, svd_full
from ..validation import as_finite_matrix, as_real_array, choice, frozen, non_negative, positive
from . import compiled as kernels

LAWS: tuple[str, ...] = ("composite", "right", "left")
MAX_GAIN_ENTRY = 1e150
"""Largest |K_ij| :meth:`FilteredInverse.update` takes: beyond it K Kᵀ overflows."""
INTEGRATORS: tuple[str, ...] = ("exact", "euler")


def phi1(x: np.ndarray) -> np.ndarray:
    """φ₁(x) = (eˣ − 1)/x elementwise, with φ₁(0) = 1; accurate for |x| ≪ 1."""
    out = np.ones_like(x)
    nz = x != 0.0
    out[nz] = np.expm1(x[nz]) / x[nz]
    return out


class FilteredInverse:
    """Estimator Θ ≈ K⁺ of a matrix signal K(t) ∈ R^{m×n} (Eqs. 26–34).

    Args:
        m: Rows of K.
        n: Columns of K.
        gamma: Adaptation gain Γ: a positive scalar, or an SPD n×n matrix [1/(units of K)²·s].
            The paper's 15 cm⁻² s⁻¹ is 1.5e5 in SI for a position Jacobian in metres.
        law: ``"composite"`` (34, default), ``"right"`` (29) or ``"left"`` (32).
        integrator: ``"exact"`` (zero-order hold, default) or ``"euler"``.
        theta0: Initial estimate Θ(0) (n×m); default zeros.
        jit: Use the compiled exact update of :mod:`filtered_ik.estimator.compiled` when numba is
            installed (same results to rounding); ``False`` forces the numpy implementation.
    """

    def __init__(
        self,
        m: int,
        n: int,
        gamma: float | np.ndarray = 1.5e5,
        *,
        law: str = "composite",
        integrator: str = "exact",
        theta0: np.ndarray | None = None,
        jit: bool = True,
        feedforward: bool = False,
        converged_floor: float = 0.0,
        step_bound: float | None = None,
        row_space: bool = False,
        floor: float = 0.0,
        demand: float | None = None,
        mode_speed: float | None = None,
        escape: float | None = None,
    ) -> None:
        if not (isinstance(m, (int, np.integer)) and isinstance(n, (int, np.integer)) and m >= 1 and n >= 1):
            raise ShapeError(f"K must be at least 1×1, got m={m!r}, n={n!r}")
        self.m, self.n = int(m), int(n)
        self.law = choice(law, LAWS, "law")
        self.integrator = choice(integrator, INTEGRATORS, "integrator")
        self._coupling = 2.0 if self.law == "composite" else 1.0
        self._set_gain(gamma)
        self._theta0 = (
            np.zeros((self.n, self.m))
            if theta0 is None
            else as_finite_matrix(theta0, (self.n, self.m), "theta0").copy()
        )
        self._theta = self._theta0.copy()
        self._sn = np.zeros(self.n)
        self._sm = np.zeros(self.m)
        self._r = min(self.m, self.n)
        self._x = np.zeros((self.n, self.m))
        self._law_code = kernels.LAW_CODES[self.law]
        self.feedforward = bool(feedforward)
        self.converged_floor = non_negative(
            converged_floor, "converged_floor (σ_f of the feed-forward)", "units of K"
        )
        self.step_bound = None if step_bound is None else positive(step_bound, "step_bound (η)", "1")
        self.row_space = bool(row_space)
        self.floor = non_negative(floor, "floor (σ_f of the leak)", "units of K")
        self.demand = None if demand is None else positive(demand, "demand (β of the demand floor)", "units of K")
        if self.demand is not None and self.floor == 0.0:
            raise InvalidParameterError("demand (β) lowers the leak's floor: it needs floor (σ_f) > 0")
        self.mode_speed = (
            None if mode_speed is None else positive(mode_speed, "mode_speed (ω of the demand floor)", "rad/s")
        )
        if self.mode_speed is not None and self.demand is None:
            raise InvalidParameterError("mode_speed (ω) bounds the demand floor's speed: it needs demand (β)")
        self.escape = None if escape is None else positive(escape, "escape (κ_e of the fold escape)", "1")
        if self.escape is not None and (self.floor == 0.0 or self.integrator != "exact"):
            raise InvalidParameterError(
                "escape (κ_e) acts on the modes below the leak's floor with the exact integrator: it needs "
                f"floor (σ_f) > 0 and integrator='exact' (got floor={self.floor}, integrator={self.integrator!r})"
            )
        self._mode_f2 = np.zeros(self._r)  # each mode's floor² f_j² of the last numpy step
        self._inv_speed = 0.0 if self.mode_speed is None else 1.0 / self.mode_speed  # [s/rad], 0: none
        self._demand_v: np.ndarray | None = None
        # (J, w, c_min) of the curvature floor for the numpy step that reads it (§13)
        self._demand_fold: tuple[np.ndarray, np.ndarray, float] | None = None
        self.options = self.feedforward or self.step_bound is not None or self.row_space or self.floor > 0.0
        """True when a study option is on (the leak and the demand floor have compiled kernels;
        feedforward, step_bound and row_space run on numpy only)."""
        if self.options and (self.integrator != "exact" or self._gsqrt is not None):
            raise InvalidParameterError(
                "feedforward, step_bound, row_space and floor need the exact integrator and a scalar gamma (Γ); "
                f"got integrator={self.integrator!r}, gamma {'matrix' if self._gsqrt is not None else 'scalar'}"
            )
        numpy_only = self.feedforward or self.step_bound is not None or self.row_space
        if numpy_only and jit and kernels.usable():
            raise InvalidParameterError(
                "feedforward, step_bound and row_space run on the numpy path only (the compiled "
                "kernels do not have them); pass jit=False"
            )
        self._K_prev: np.ndarray | None = None
        self._U = np.eye(self.m)
        self._V = np.eye(self.n)
        use_compiled = bool(jit) and kernels.usable() and not numpy_only
        self._jit: Any = None
        self._fused: Any = None  # the tick (update + command) in one compiled call
        if use_compiled and self.floor > 0.0:  # the leaky law (and demand floor): its own kernels
            self._jit = self._fused = kernels.floor_update_and_command  # update(): its σ, v = 0
        elif use_compiled:
            self._jit = kernels.exact_update
            # the fused tick exists for the exact integrator and scalar Γ
            if self.integrator == "exact" and self.gamma_scalar is not None:
                self._fused = kernels.update_and_command
        self._no_z = np.zeros(self.n)
        self._no_v = np.zeros(self.m)
        self._no_J = np.zeros((6, self.n))  # the fold arguments of a call without the escape
        self._no_w = np.ones(self.m)
        self.singular_values = np.zeros(self._r)
        """Singular values of the last K given to :meth:`update` (descending) [units of K]."""

    # -- gain --------------------------------------------------------------------------------
    def _set_gain(self, gamma: float | np.ndarray) -> None:
        g = as_real_array(gamma, "gamma (Γ)")  # True, "1e5", complex: refused, not converted
        if g.ndim == 0:
            self.gamma_scalar: float | None = positive(float(g), "gamma (Γ)")
            self.gamma: float | np.ndarray = self.gamma_scalar
            self._gsqrt = None
            return
        if g.shape != (self.n, self.n):
            raise ShapeError(
                f"matrix gamma (Γ) must be {self.n}×{self.n} (it multiplies Θ̇ ∈ R^{self.n}×"
                f"{self.m} from the left), got shape {g.shape}"
            )
        if not np.all(np.isfinite(g)):
            raise InvalidParameterError("matrix gamma (Γ) must be finite")
        asym = float(np.abs(g - g.T).max())
        if asym > 1e-10 * float(np.abs(g).max()):
            raise InvalidParameterError(
                f"matrix gamma (Γ) must be symmetric: max |Γ − Γᵀ| = {asym:.3g}; use (Γ + Γᵀ)/2"
            )
        g = 0.5 * (g + g.T)  # remove rounding-level asymmetry (e.g. from Q diag Qᵀ)
        w, Q = np.linalg.eigh(g)
        if w.min() <= 0.0:
            raise InvalidParameterError(
                f"matrix gamma (Γ) must be positive definite; its smallest eigenvalue is {w.min():.3g}"
            )
        self.gamma_scalar = None
        # read-only: Γ's checks (finite, symmetric, SPD) and its square root hold only for this value
        self.gamma = frozen(
            g,
            "the matrix gamma (Γ) is read-only (it was checked symmetric positive definite and its square root "
            "is kept); build a new estimator or controller with gamma=... to change it",
        )
        self._gsqrt = (Q * np.sqrt(w)) @ Q.T

    # -- state -------------------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        """Current estimate Θ (n×m), read-only view."""
        v = self._theta.view()
        v.flags.writeable = False
        return v

    @property
    def theta0(self) -> np.ndarray:
        """Θ(0), what :meth:`reset` restores (n×m), a copy."""
        return self._theta0.copy()

    def reset(self, theta0: np.ndarray | None = None) -> None:
        """Set Θ back to its initial value (or to ``theta0``, n×m)."""
        if theta0 is not None:
            self._theta0 = as_finite_matrix(theta0, (self.n, self.m), "theta0").copy()
        self._theta[...] = self._theta0
        self._K_prev = None

    def restore(self, theta: np.ndarray) -> None:
        """Set Θ to ``theta`` (n×m), e.g. a copy of :attr:`theta` taken before a refused tick;
        the initial value used by :meth:`reset` is kept."""
        self._theta[...] = as_finite_matrix(theta, (self.n, self.m), "theta")

    def derivative(self, K: np.ndarray) -> np.ndarray:
        """Θ̇ of the chosen law at the current Θ and this K (Eqs. 29, 32, 34)."""
        theta = self._theta
        out = np.zeros_like(theta)
        if self.law in ("composite", "right"):
            out += K.T @ (K @ theta - np.eye(self.m))
        if self.law in ("composite", "left"):
            out += (theta @ K - np.eye(self.n)) @ K.T
        if self.gamma_scalar is not None:
            return -self.gamma_scalar * out
        return -(np.asarray(self.gamma) @ out)  # a plain view: no subclass dispatch

    # -- update ------------------------------------------------------------------------------
    def update(self, K: np.ndarray, dt: float) -> np.ndarray:
        """Advance Θ over one step of length ``dt`` [s] with ``K`` (m×n) held constant.

        Returns the updated Θ (the estimator's own buffer, read-only view).
        """
        K = as_finite_matrix(K, (self.m, self.n), "K")  # lists accepted; shape and NaN refused
        big = float(np.abs(K).max()) if K.size else 0.0
        if big > MAX_GAIN_ENTRY:  # K Kᵀ would overflow: the code paths would disagree on inf
            raise InvalidParameterError(
                f"K has an entry of magnitude {big:.3g} > {MAX_GAIN_ENTRY:g}: K Kᵀ overflows double "
                "precision. A Jacobian in SI units is O(1); rescale K"
            )
        dt = positive(dt, "dt", "s")
        self._advance(K, dt)
        return self.theta

    def _advance(self, K: np.ndarray, dt: float) -> None:
        if self.integrator == "euler":
            self._euler(K, dt)
        elif self.gamma_scalar is not None:
            self._exact_scalar(K, dt)
        else:
            self._exact_matrix(K, dt)

    def _h(self, dt: float) -> float:
        """h = Γ dt for scalar Γ."""
        assert self.gamma_scalar is not None
        return self.gamma_scalar * dt

    @property
    def backend(self) -> str:
        """``"compiled"`` (numba kernels of :mod:`.compiled`) or ``"numpy"``: which code runs
        the exact scalar-Γ update and :meth:`update_and_command`."""
        return "compiled" if self._jit is not None else "numpy"

    def warm_up(self) -> None:
        """Load or compile the compiled tick now (a few seconds the first time on a machine),
        not inside the first control tick. Nothing to do on the numpy backend."""
        if self._fused is not None and not kernels.warm_up(self.m, self.n, self.floor > 0.0):
            self._fused = self._jit = None  # the kernels failed to load and compile: numpy

    def fused_state(self) -> tuple[np.ndarray, float, int, float, float] | None:
        """(Θ's own buffer, writable; scalar Γ; law code; σ_f of the leak [units of K], 0 for
        none; β of the demand floor, 0 for none) for a compiled caller that advances Θ inside
        its own tick exactly as :meth:`update_and_command` does (the filtered controller's
        fused tick, :mod:`filtered_ik.controllers.compiled`); ``None`` where that does not
        apply (numpy backend, Euler, matrix Γ)."""
        if self._fused is None or self.gamma_scalar is None:
            return None
        return self._theta, self.gamma_scalar, self._law_code, self.floor, self.demand or 0.0

    def update_and_command(
        self,
        K: np.ndarray,
        dt: float,
        v: np.ndarray,
        z: np.ndarray | None = None,
        *,
        modified: bool = True,
        fold: tuple[np.ndarray, np.ndarray, float, bool, float, float, np.ndarray, float] | None = None,
    ) -> np.ndarray:
        """One controller tick of the estimator: advance Θ over ``dt`` [s] with K frozen, then
        return u = Θ Θᵀ Kᵀ v (47) (``modified``) or u = Θ v, plus (I − Θ K) z (9) when the
        posture velocity ``z`` (n,) is given.

        The controller's hot path: K (m×n), v (m,) and z are assumed finite and of the right
        shape (they come from Pinocchio and from validated targets); use :meth:`update` for
        checked input. Runs as one compiled call where numba is available (exact integrator,
        scalar Γ), else in numpy with the same results to rounding.

        ``fold`` = (J, w, λ, depart, c_min, c_max, u_last, η): with ``escape``, the world-aligned
        frame Jacobian J (6×n) whose rows ``w`` weights into K (K = diag(w) J[:m]) and the task
        gain λ [1/s]; the fold escape (docs/method.md §9) reads the reach map's curvature from
        it, in the compiled call (the controller's fused tick has its own copy for a wide K) or
        in numpy. ``depart``: the
        velocity limits are enforced after this command, and the escape's departure is sized by
        the fold's curvature (§11). ``c_min`` > 0: the demand floor reads the fold's curvature
        c_j of each mode below σ_f, f_j² = min(σ_f², β max(|c_j|, c_min) |ũ_jᵀṽ| dt) (the
        curvature floor, §13); 0: off. ``c_max`` > 0: the crossing hold (§14) keeps at least
        e^{−λ dt} of ``u_last``'s speed (the controller's memory, n: the command at the entry
        into the hold region) along each flat mode (|c_j| < c_max) in :meth:`hold_region_modes`
        that the target crosses (|ũ_jᵀṽ| ≤ :data:`~filtered_ik.estimator.compiled.HOLD_SHARE`
        ‖ṽ‖); 0: off. ``η`` > 0: the fold-step bound (§16) slows each mode moving toward its
        fold (v_jᵀu c_j < 0) to at most η σ_j/(|c_j| dt); 0: off.
        """
        if self.escape is not None and fold is not None and self._fused is None:
            return self._escape_command(K, dt, v, z, modified, fold)
        if self._fused is not None:
            zz = self._no_z if z is None else z
            try:
                if self.floor > 0.0:
                    J, w, lam, depart, c_min, hold, u_last, eta = (
                        (self._no_J, self._no_w, 0.0, False, 0.0, 0.0, self._no_z, 0.0) if fold is None else fold
                    )
                    kappa = (self.escape or 0.0) if fold is not None else 0.0
                    u, s = self._fused(
                        K, self._theta, self._h(dt), self._law_code, self.floor**2,
                        (self.demand or 0.0) * dt, v, zz, z is not None, modified, self._inv_speed,
                        np.ascontiguousarray(J), w, kappa, lam, dt, depart, c_min, hold, u_last, eta / dt,
                    )  # fmt: skip
                else:
                    u, s = self._fused(K, self._theta, self._h(dt), self._law_code, v, zz, z is not None, modified)
            except SystemError as exc:  # Ctrl-C inside numba arrives wrapped
                kernels.reraise_interrupt(exc)
            self.singular_values = s
            return u
        self._demand_v = v
        self._advance(K, dt)
        self._demand_v = None
        theta = self._theta
        u = theta @ (theta.T @ (K.T @ v)) if modified else theta @ v
        if self.row_space:
            return self._split(u, theta, K, z, dt)
        if self.step_bound is not None:
            u = self._bounded(u, dt)
        if z is not None:
            add_null_space(u, theta, K, z)
        return u

    def _exact_scalar(self, K: np.ndarray, dt: float) -> None:
        if self._jit is not None:
            if self.floor > 0.0:  # no task velocity here: no demand floor (as the numpy path)
                self.singular_values = self._jit(
                    K, self._theta, self._h(dt), self._law_code, self.floor**2, 0.0, self._no_v, self._no_z, False,
                    False, 0.0, self._no_J, self._no_w, 0.0, 0.0, 0.0, False, 0.0, 0.0, self._no_z, 0.0,
                )[1]  # fmt: skip
            else:
                self.singular_values = self._jit(K, self._theta, self._h(dt), self._law_code)
            return
        self._exact_scalar_numpy(K, dt)

    def _escape_command(
        self,
        K: np.ndarray,
        dt: float,
        v: np.ndarray,
        z: np.ndarray | None,
        modified: bool,
        fold: tuple[np.ndarray, np.ndarray, float, bool, float, float, np.ndarray, float],
    ) -> np.ndarray:
        """:meth:`update_and_command`'s numpy step, then the fold escape on the task vector
        y of (47): for each mode j below its floor (σ_j² < f_j²) whose demand d_j = u_jᵀ v
        points to the reachable side of the fold, d_j c_j > 0 with c_j = u_jᵀ diag(w)
        H[v_j, v_j] (:func:`frame_hessian`), y ← y + α_j u_j (d_j − u_jᵀ y),
        α_j = clip(sign(d_j) c_j / κ_e, 0, 1) (docs/method.md §9); with ``depart`` (velocity
        limits enforced after it) each such mode then moves along v_j at least at α_j ṡ_j,
        ṡ_j = :func:`~filtered_ik.estimator.compiled.curvature_speed` (§11); with ``c_max`` > 0
        the crossing hold after it (§14; :func:`~filtered_ik.estimator.compiled.crossing_hold`),
        and last the fold-step bound where η > 0 (§16; :func:`~filtered_ik.estimator.compiled.fold_step`)."""
        J, w, lam, depart, c_min, hold, u_last, eta = fold
        self._demand_v = v
        self._demand_fold = (J, w, c_min) if c_min > 0.0 else None
        self._exact_scalar_numpy(K, dt)
        self._demand_v = self._demand_fold = None
        theta = self._theta
        y = theta.T @ (K.T @ v) if modified else v.copy()
        U, V, s = self._U, self._V, self.singular_values
        u0 = theta @ y
        if z is not None:
            add_null_space(u0, theta, K, z)
        y0 = y.copy()
        inward = self._inward_modes(v, J, w)
        for j, d, _, a in inward:
            uj = U[:, j]
            rate = float(uj @ (w * frame_hessian(J, V[:, j], u0)[: self.m])) / s[j]  # σ̇_j/σ_j under u0
            a *= min(max(1.0 - rate / lam, 0.0), 1.0)
            if a > 0.0:
                y += (a * (d - float(uj @ y0))) * uj
        u = theta @ y
        if z is not None:
            add_null_space(u, theta, K, z)
        if depart:  # the escape's departure where velocity limits are enforced (§11)
            for j, d, c, a in inward:
                vj = V[:, j]
                sd = a * kernels.curvature_speed(float(s[j]), c, d, dt)
                cur = float(vj @ u)
                if sd * cur <= 0.0 or abs(sd) > abs(cur):
                    u += (sd - cur) * vj
        if hold > 0.0:  # the crossing hold (§14): flat modes the target crosses keep the last command's speed
            decay = float(np.exp(-lam * dt))
            share = kernels.HOLD_SHARE * float(np.linalg.norm(v))
            for k in self.hold_region_modes().tolist():
                if abs(float(U[:, k] @ v)) > share or abs(self._fold_curvature(U, V, k, J, w)) >= hold:
                    continue
                vj = V[:, k]
                held, cur = decay * float(vj @ u_last), float(vj @ u)
                if abs(held) > abs(cur):
                    u += (held - cur) * vj
        if eta > 0.0:  # the fold-step bound (§16): no tick covers more than η of a mode's way to its fold
            for k in np.flatnonzero(s[: self._r] > 0.0).tolist():
                c = self._fold_curvature(U, V, k, J, w)
                vj = V[:, k]
                cur = float(vj @ u)
                cap = eta * float(s[k]) / (abs(c) * dt) if c != 0.0 else math.inf
                if cur * c < 0.0 and abs(cur) > cap:
                    u += (math.copysign(cap, cur) - cur) * vj
        return u

    def _inward_modes(self, v: np.ndarray, J: np.ndarray, w: np.ndarray) -> list[tuple[int, float, float, float]]:
        """The fold escape's sign test on the last numpy step's modes (docs/method.md §9; the
        compiled twin is :func:`~filtered_ik.estimator.compiled.inward_mode`): (j, d_j = u_jᵀv,
        c_j = u_jᵀ diag(w) H[v_j, v_j], α_j = clip(sign(d_j) c_j/κ_e, 0, 1)) for each mode below
        its floor (0 < σ_j² < f_j²) with α_j > 0."""
        U, V, s = self._U, self._V, self.singular_values
        kappa = self.escape
        assert kappa is not None
        out = []
        for j in range(self._r):
            if s[j] == 0.0 or s[j] * s[j] >= self._mode_f2[j]:
                continue
            d = float(U[:, j] @ v)
            c = self._fold_curvature(U, V, j, J, w)
            a = min(max(float(np.sign(d)) * c / kappa, 0.0), 1.0)
            if a > 0.0:
                out.append((j, d, c, a))
        return out

    def hold_region_modes(self) -> np.ndarray:
        """Indices of the last step's modes inside the crossing hold's region (docs/method.md
        §14): 0 < σ_j² < :data:`~filtered_ik.estimator.compiled.HOLD_REGION` σ_f² (σ_j < σ_f/2)."""
        s = self.singular_values
        return np.flatnonzero((s * s < kernels.HOLD_REGION * self.floor * self.floor) & (s > 0.0))

    def _fold_curvature(self, U: np.ndarray, V: np.ndarray, j: int, J: np.ndarray, w: np.ndarray) -> float:
        """c_j = u_jᵀ diag(w) H[v_j, v_j] of mode j of the factors U, V (docs/method.md §9; the
        compiled twin is :func:`~filtered_ik.estimator.compiled.fold_curvature`)."""
        return float(U[:, j] @ (w * frame_hessian(J, V[:, j])[: self.m]))

    def _bounded(self, u: np.ndarray, dt: float) -> np.ndarray:
        """u with each mode's joint step bounded: |v_iᵀ u| dt ≤ η σ_i (i ≤ r, σ_i of the last K;
        the null space of K is left alone)."""
        r = self._r
        Vr = self._V[:, :r]
        c = Vr.T @ u
        cap = self.step_bound * self.singular_values / dt  # type: ignore[operator]
        clipped = np.clip(c, -cap, cap)
        return u + Vr @ (clipped - c)

    def _split(
        self, u: np.ndarray, theta: np.ndarray, K: np.ndarray, z: np.ndarray | None, dt: float
    ) -> np.ndarray:
        """Row-space part: V_r (bounded) V_rᵀ (u + (I − ΘK) z); null-space part: (I − V_r V_rᵀ) z."""
        r = int(np.count_nonzero(self.singular_values > 0.0))
        Vr = self._V[:, :r]
        if z is not None:
            u = u + (z - theta @ (K @ z))
        c = Vr.T @ u
        if self.step_bound is not None:
            cap = self.step_bound * self.singular_values[:r] / dt
            np.clip(c, -cap, cap, out=c)
        out = Vr @ c
        if z is not None:
            out += z - Vr @ (Vr.T @ z)
        return out

    def _feedforward(self, K: np.ndarray, U: np.ndarray, s: np.ndarray, V: np.ndarray) -> None:
        """Θ ← Θ − Θ_c ΔK Θ_c on the converged modes (σ ≥ converged_floor), ΔK = K − K_prev."""
        prev = self._K_prev
        self._K_prev = K.copy()
        if prev is None:
            return
        keep = s >= max(self.converged_floor, self.floor, 1e-300)
        if not keep.any():
            return
        Uc, Vc = U[:, : s.size][:, keep], V[:, : s.size][:, keep]
        theta_c = Vc @ ((Vc.T @ self._theta @ Uc) @ Uc.T)
        self._theta -= theta_c @ ((K - prev) @ theta_c)

    def _exact_scalar_numpy(self, K: np.ndarray, dt: float) -> None:
        U, s, V = svd_full(K)
        self.singular_values = s
        self._U, self._V = U, V
        if self.feedforward:
            self._feedforward(K, U, s, V)
        r = self._r
        sn, sm = self._sn, self._sm
        sn[:r] = s
        sm[:r] = s
        h = self.gamma_scalar * dt  # type: ignore[operator]
        sn *= sn
        sm *= sm
        f2 = self.floor * self.floor
        if f2 > 0.0:  # the leak: every σ*² of the rates becomes max(σ*², σ_f²)
            np.maximum(sn, f2, out=sn)
            np.maximum(sm, f2, out=sm)
            v = self._demand_v
            if self.demand is not None and v is not None:
                # demand floor: mode i's floor² is min(σ_f², β |u_iᵀ v| dt) (never above σ_f)
                d = np.abs(U[:, :r].T @ v)
                scale = np.ones(r)
                if self._demand_fold is not None:  # the curvature floor: β over the fold's own c_j
                    J, w, c_min = self._demand_fold
                    for j in np.flatnonzero((s * s < f2) & (s > 0.0)):
                        scale[j] = max(abs(self._fold_curvature(U, V, int(j), J, w)), c_min)
                fi = np.minimum(f2, self.demand * scale * d * dt)
                if self.mode_speed is not None:  # and no mode faster than ω: f_i ≥ |u_iᵀ v| / ω
                    fi = np.maximum(fi, (d / self.mode_speed) ** 2)
                sn[:r] = np.maximum(s * s, fi)
                sm[:r] = sn[:r]
                self._mode_f2[:] = fi
            else:
                self._mode_f2[:] = f2
        x = self._x
        if self.law == "composite":
            np.add(sn[:, None], sm[None, :], out=x)
        elif self.law == "right":
            x[...] = sn[:, None]
        else:
            x[...] = sm[None, :]
        x *= -h
        E = np.expm1(x, out=x)  # e^{-a dt} − 1 per mode of Ψ = Vᵀ Θ U (36)
        dpsi = V.T @ self._theta @ U
        dpsi *= E
        # Forcing of the diagonal modes: b dt φ₁(−a dt) = −expm1(−a dt)/σ, since a = cΓσ² and
        # b = cΓσ for every law (43). Exactly 0 for σ = 0 (P1: E = 0 there, and the max()
        # only avoids 0/0); no 1/σ cancellation for small σ.
        stride = self.m + 1
        if f2 > 0.0:  # fixed point σ/max(σ², σ_f²) (b/a of each diagonal mode)
            dpsi.reshape(-1)[::stride][:r] -= E.reshape(-1)[::stride][:r] * (s / np.maximum(sn[:r], 1e-300))
        else:
            dpsi.reshape(-1)[::stride][:r] -= E.reshape(-1)[::stride][:r] / np.maximum(s, 1e-300)
        self._theta += V @ dpsi @ U.T

    def _exact_matrix(self, K: np.ndarray, dt: float) -> None:
        self.singular_values = singular_values(K)
        H, f = _matrix_gain_operator(K, self._gsqrt, self.law)  # type: ignore[arg-type]
        d, Q = np.linalg.eigh(H)
        d = np.maximum(d, 0.0)  # H is PSD; clip roundoff
        x = -dt * d
        G = self._gsqrt
        phi = np.linalg.solve(G, self._theta).reshape(-1, order="F")  # type: ignore[arg-type]
        dvec = Q @ (np.expm1(x) * (Q.T @ phi) + dt * phi1(x) * (Q.T @ f))
        self._theta += G @ dvec.reshape(self.n, self.m, order="F")

    def stability_rate(self, K: np.ndarray) -> float:
        """λ_max: the fastest decay rate [1/s] of the law at this K (Euler needs dt·λ_max < 2)."""
        if self.gamma_scalar is not None:
            smax = float(np.linalg.norm(K, 2)) if K.size else 0.0
            return self._coupling * self.gamma_scalar * smax**2
        H, _ = _matrix_gain_operator(K, self._gsqrt, self.law)  # type: ignore[arg-type]
        return float(np.linalg.eigvalsh(H)[-1])

    def _euler(self, K: np.ndarray, dt: float) -> None:
        rate = self.stability_rate(K)
        if dt * rate >= 2.0:
            raise UnstableStepError(
                f"forward Euler is unstable for this step: dt·λ_max = {dt * rate:.3g} ≥ 2 "
                f"(dt = {dt:.3g} s, λ_max = {rate:.3g} 1/s, the fastest mode of the {self.law} "
                f"law at this K). Use dt < {2.0 / rate:.3g} s, sub-steps, or integrator='exact'."
            )
        self.singular_values = singular_values(K)
        self._theta += dt * self.derivative(K)


def frame_hessian(J: np.ndarray, a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    """H[a, b] (6,) = d/dt (J(q + t b) a) at t = 0 (b = a when not given) from the world-aligned
    frame Jacobian J (6×n, [linear; angular], columns in chain order): Σ_i a_i (Ω_i × J_i +
    ω_i × S_i) (linear) and Σ_i a_i Ω_i × ω_i (angular), Ω_i = Σ_{j<i} b_j ω_j,
    S_i = Σ_{j≥i} b_j J_j — the numpy reference of
    :func:`filtered_ik.estimator.compiled.frame_hessian` (docs/method.md §9)."""
    b = a if b is None else b
    lin = b[:, None] * J[:3].T  # b_j J_j (n, 3)
    ang = b[:, None] * J[3:].T  # b_j ω_j
    omega = np.cumsum(ang, axis=0) - ang  # Ω_i: the joints before i
    rest = np.cumsum(lin[::-1], axis=0)[::-1]  # S_i: joint i and after
    out = np.empty(6)
    out[:3] = a @ (_cross_rows(omega, J[:3].T) + _cross_rows(J[3:].T, rest))
    out[3:] = a @ _cross_rows(omega, J[3:].T)
    return out


def _cross_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row-wise x_i × y_i of two (n, 3) arrays (np.cross's axis handling costs ~50 µs a call)."""
    out = np.empty_like(x)
    out[:, 0] = x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1]
    out[:, 1] = x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2]
    out[:, 2] = x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]
    return out


def _matrix_gain_operator(K: np.ndarray, gsqrt: np.ndarray, law: str) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric form of the law for an SPD gain Γ = G² (G = Γ^{1/2}).

    With Θ = G Φ the law becomes vec(Φ̇) = −H vec(Φ) + f with (column-major vec)
    H = KKᵀ ⊗ Γ (left part) + I_m ⊗ G KᵀK G (right part), f = c vec(G Kᵀ) — H is symmetric
    positive semi-definite, so eigh gives its exact exponential.
    """
    m, n = K.shape
    GK = gsqrt @ K.T  # n×m
    H = np.zeros((n * m, n * m))
    if law in ("composite", "left"):
        H += np.kron(K @ K.T, gsqrt @ gsqrt)
    if law in ("composite", "right"):
        H += np.kron(np.eye(m), GK @ GK.T)
    c = 2.0 if law == "composite" else 1.0
    return H, c * GK.reshape(-1, order="F")
