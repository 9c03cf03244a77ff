"""MoveIt Servo's singularity rule, for comparison: scale the command down with the Jacobian's
condition number and halt at a hard threshold.

Restated from moveit_servo (MoveIt 2, ``moveit_ros/moveit_servo/src/utils/common.cpp``,
``velocityScalingFactorForSingularity``; BSD-3): with κ = σ_max/σ_min of the 6×n Jacobian and
u_min its last left singular vector (the least responsive task direction),

* the sign of u_min is fixed by a probe: step the joints by J⁺ (u_min/100); if κ does not grow
  there, u_min points away from the singularity and is flipped;
* the command v moves *toward* the singularity when u_min·v > 0;
* scale = 1 for κ ≤ ``lower``; 0 ("halt") for κ ≥ ``upper``; in between
  1 − (κ − lower)/(upper' − lower), where upper' = ``upper`` toward the singularity and
  lower + (upper − lower)·``leaving`` away from it (so leaving is slowed less).

MoveIt's defaults (also here): lower 17, upper 30, leaving 2. MoveIt multiplies its joint
increment J⁺Δx by the scale; :func:`moveit_velocity_scale` returns it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import InvalidParameterError

LOWER = 17.0
"""``lower_singularity_threshold``: κ where the slow-down starts."""
UPPER = 30.0
"""``hard_stop_singularity_threshold``: κ where the command halts."""
LEAVING = 2.0
"""``leaving_singularity_threshold_multiplier``."""
PROBE = 100.0
"""The probe step is u_min / PROBE (MoveIt's ``scale = 100``)."""

STATUSES = ("ok", "decelerate-approaching", "decelerate-leaving", "halt")
"""What the rule decided (MoveIt's NO_WARNING, DECELERATE_FOR_APPROACHING/LEAVING_SINGULARITY,
HALT_FOR_SINGULARITY)."""


def moveit_velocity_scale(
    J: np.ndarray,
    v: np.ndarray,
    lower: float = LOWER,
    upper: float = UPPER,
    leaving: float = LEAVING,
    *,
    jacobian_after: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[float, str]:
    """(scale in [0, 1], status) of MoveIt Servo's singularity rule for task velocity ``v`` at
    Jacobian ``J`` (m×n, m ≤ n; MoveIt uses the 6×n Jacobian).

    Args:
        J: The task Jacobian at the current q.
        v: The commanded task velocity or increment (m,) (only its direction matters).
        lower, upper, leaving: MoveIt's thresholds (see the module docstring).
        jacobian_after: J at q + dq for a joint step dq — the probe that fixes the sign of the
            least responsive direction. ``None``: the sign is taken as "toward the singularity"
            when u_min·v ≠ 0 (the cautious reading: the hard stop at ``upper`` applies).
    """
    J = np.asarray(J, dtype=float)
    v = np.asarray(v, dtype=float)
    if J.ndim != 2 or v.shape != (J.shape[0],) or J.shape[0] > J.shape[1]:
        raise InvalidParameterError(f"need J (m×n, m ≤ n) and v (m,), got {J.shape} and {v.shape}")
    if not (0 < lower < upper) or leaving <= 0:
        raise InvalidParameterError(f"need 0 < lower < upper and leaving > 0, got {lower}, {upper}, {leaving}")
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    if s[-1] <= 0.0:
        return 0.0, "halt"
    kappa = float(s[0] / s[-1])
    toward_dir = U[:, -1].copy()
    if jacobian_after is not None:
        dq = Vt.T @ ((U.T @ (toward_dir / PROBE)) / s)  # J⁺ (u_min / 100)
        s_next = np.linalg.svd(np.asarray(jacobian_after(dq), dtype=float), compute_uv=False)
        kappa_next = float(s_next[0] / s_next[-1]) if s_next[-1] > 0 else np.inf
        if kappa_next <= kappa:
            toward_dir = -toward_dir
        toward = float(toward_dir @ v) > 0.0
    else:
        toward = abs(float(toward_dir @ v)) > 0.0
    top = upper if toward else lower + (upper - lower) * leaving
    if kappa >= upper:
        return 0.0, "halt"
    if kappa > lower:
        return 1.0 - (kappa - lower) / (top - lower), "decelerate-approaching" if toward else "decelerate-leaving"
    return 1.0, "ok"
