"""One home for the default settings: a :class:`Profile` per kind of arm, read by every
controller, the CLI, the benchmark and the timing code.

* :data:`PAPER` — the paper's Zebra-ZERO case study (Section V): λ = 5 s⁻¹, Γ = 15 cm⁻²s⁻¹
  = 1.5e5 in SI, DLS α₀ = 300 cm² = 0.03 m² and w₀ = 10³ cm³ = 1e-3 m³, no joint limits.
* :data:`REAL_ARM` — every other arm (``robot.real_arm``): the same λ and DLS gains, the URDF
  position and velocity limits on, and the filtered inverse's *floor law* (docs/method.md):
  the task weighting by the arm's reach, the singular-value floor σ_f = 0.03 of the weighted
  Jacobian (Γ = c/(dt σ_f²)), the leak, the demand floor β = 4 (over the fold's own
  curvature where velocity limits are enforced, c_min = 0.25), the fold escape κ_e = 0.5 and
  the demand-scaled limits-QP damping β_q = 1 on the ticks where it holds the command
  (ρ = 1.05).

:func:`profile_for` picks the profile of a robot. A controller argument left at ``None`` takes
the profile's value; every value used is recorded in the controller's ``config()``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Profile:
    """Default settings of one kind of arm (SI units).

    Attributes:
        name: ``"paper"`` or ``"real-arm"``.
        lam: Cartesian gain λ of Eq. (8) [1/s].
        posture_gain: Null-space posture gain k₀ of Eq. (9) [1/s].
        limits: Enforce the URDF position and velocity limits.
        limit_damping: μ of the limits QP [σ² units].
        gamma: The filtered inverse's Γ [1/(m²·s)], or ``None`` to use ``gamma_dt`` / dt.
        gamma_dt: Γ·dt [1/m²] when ``gamma`` is ``None`` and there is no ``sigma_floor``.
        sigma_floor: The filtered inverse's singular-value floor σ_f of K̃ = W K [1], which
            sets Γ = ``floor_rate`` / (dt σ_f²); ``None``: Γ from ``gamma`` / ``gamma_dt``.
        floor_rate: c = Γ dt σ_f² [1].
        length: ℓ [m] of the task weighting W (a length, ``"reach"`` or ``None`` for W = I).
        leak: The leak (σ_f² I − K̃ᵀK̃)₊ in Θ's flow (needs ``sigma_floor``).
        demand: β of the demand floor [1] (needs ``leak``), or ``None``.
        mode_speed: ω of the demand floor's mode-speed bound [rad/s] (needs ``demand``), or
            ``None`` (off on both profiles; docs/method.md §8).
        escape: κ_e of the fold escape [1] (needs ``leak``; docs/method.md §9), or ``None``
            (0.5 on real arms, off on the paper's profile).
        curvature_escape: Size the escape's departure by the fold's curvature where velocity
            limits are enforced (they cap it; docs/method.md §11; needs ``escape``): on real
            arms, off on the paper's profile.
        curvature_floor: c_min [1] of the curvature floor: the demand floor reads the fold's
            curvature where velocity limits are enforced (docs/method.md §13; needs
            ``escape``), or ``None`` (0.25 on real arms, off on the paper's profile).
        crossing_hold: c_max [1] of the crossing hold: through a singularity the target
            crosses (a mode with σ̃ < σ_f/2 along which the reach map is flat, |c_j| < c_max,
            and the demand small, |ũ_jᵀṽ| ≤ 0.1‖ṽ‖) the command keeps the last command's speed
            at its entry into the region, decayed at the task's rate λ (docs/method.md §14;
            needs ``escape``), or ``None`` (0.01 on real arms, off on the paper's profile).
        fold_step: η [1] of the fold-step bound: a command moving a mode toward its fold is
            slowed so that a tick covers at most η of the way σ̃_j/|c_j| [rad] to it
            (docs/method.md §16; needs ``escape``), or ``None`` (0.5 on real arms, off on the
            paper's profile).
        limit_demand: β_q of the demand-scaled limits-QP damping [1], or ``None``.
        limit_gate: ρ [1] ≥ 1: the demand damping applies only where it holds the command
            (the QP with μ would move it further from u_ref than ρ × the QP with μ_d does;
            docs/method.md §12; needs ``limit_demand``), or ``None`` for every tick a limit binds.
        dls_alpha0: DLS damping scale α₀ of Eq. (11) [m²].
        dls_w0: DLS singular-neighbourhood bound w₀ of Eq. (11) [m³].
    """

    name: str
    lam: float = 5.0
    posture_gain: float = 1.0
    limits: bool = True
    limit_damping: float = 1e-5
    gamma: float | None = None
    gamma_dt: float = 10.0
    dls_alpha0: float = 0.03
    dls_w0: float = 1e-3
    sigma_floor: float | None = None
    floor_rate: float = 2.5
    length: float | str | None = None
    leak: bool = False
    demand: float | None = None
    mode_speed: float | None = None
    escape: float | None = None
    curvature_escape: bool = False
    curvature_floor: float | None = None
    crossing_hold: float | None = None
    fold_step: float | None = None
    limit_demand: float | None = None
    limit_gate: float | None = None

    def filter_gain(self, dt: float) -> float:
        """Γ [1/(m²·s)] at control period ``dt`` [s]."""
        return self.gamma if self.gamma is not None else self.gamma_dt / dt


PAPER = Profile("paper", limits=False, gamma=1.5e5)
"""The paper's settings (Zebra-ZERO, Section V, converted to SI)."""

REAL_ARM = Profile(
    "real-arm",
    limits=True,
    gamma=None,
    gamma_dt=10.0,
    sigma_floor=0.03,
    length="reach",
    leak=True,
    demand=4.0,
    escape=0.5,
    curvature_escape=True,
    curvature_floor=0.25,
    crossing_hold=0.01,
    fold_step=0.5,
    limit_demand=1.0,
    limit_gate=1.05,
)
"""The defaults on every real arm: URDF limits on and the floor law of docs/method.md (chosen
on the benchmark suite's real-arm scenarios, judged on held-out ones). ``gamma_dt`` = 10 is the
earlier law's Γ dt, used only when a caller turns the floor off (``sigma_floor=0``)."""


def profile_for(robot: object) -> Profile:
    """:data:`REAL_ARM` for a robot with ``real_arm`` true (every arm but the paper's Zebra
    model), else :data:`PAPER`."""
    return REAL_ARM if getattr(robot, "real_arm", True) else PAPER
