"""MoveIt Servo's singularity rule, for comparison: scale the command down with the Jacobian's
condition number and halt at a hard threshold.

The rule itself is :func:`filtered_ik.controllers.servo_scaling.velocity_scaling_factor` (MoveIt
2's ``velocityScalingFactorForSingularity``, restated there with its sources); this module gives
it the servo comparison's short names and status words, and one reading of its own: without a
probe (``jacobian_after=None``) the direction of the least responsive task direction is unknown,
so any command along it is taken as moving *toward* the singularity (the cautious reading: the
approaching scale applies, and the hard stop at ``upper``).

MoveIt's defaults (also here): lower 17, upper 30, leaving 2. MoveIt multiplies its joint
increment J⁺Δx by the scale; :func:`moveit_velocity_scale` returns it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..controllers.servo_scaling import (
    DECELERATE_APPROACHING,
    DECELERATE_LEAVING,
    HALT,
    HARD_STOP_SINGULARITY_THRESHOLD,
    LEAVING_SINGULARITY_THRESHOLD_MULTIPLIER,
    LOWER_SINGULARITY_THRESHOLD,
    NO_WARNING,
    SINGULARITY_STEP_SCALE,
    velocity_scaling_factor,
)
from ..errors import InvalidParameterError

LOWER = LOWER_SINGULARITY_THRESHOLD
"""``lower_singularity_threshold``: κ where the slow-down starts."""
UPPER = HARD_STOP_SINGULARITY_THRESHOLD
"""``hard_stop_singularity_threshold``: κ where the command halts."""
LEAVING = LEAVING_SINGULARITY_THRESHOLD_MULTIPLIER
"""``leaving_singularity_threshold_multiplier``."""
PROBE = 1.0 / SINGULARITY_STEP_SCALE
"""The probe step is u_min / PROBE (MoveIt's ``singularity_step_scale`` 0.01)."""

STATUSES = ("ok", "decelerate-approaching", "decelerate-leaving", "halt")
"""What the rule decided (MoveIt's NO_WARNING, DECELERATE_FOR_APPROACHING/LEAVING_SINGULARITY,
HALT_FOR_SINGULARITY)."""
_WORDS = dict(zip((NO_WARNING, DECELERATE_APPROACHING, DECELERATE_LEAVING, HALT), STATUSES, strict=True))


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
            least responsive direction. ``None``: the cautious reading (module docstring).
    """
    J = np.asarray(J, dtype=float)
    v = np.asarray(v, dtype=float)
    if J.ndim != 2 or v.shape != (J.shape[0],) or J.shape[0] > J.shape[1]:
        raise InvalidParameterError(f"need J (m×n, m ≤ n) and v (m,), got {J.shape} and {v.shape}")
    if not (0 < lower < upper) or leaving <= 0:
        raise InvalidParameterError(f"need 0 < lower < upper and leaving > 0, got {lower}, {upper}, {leaving}")

    def rule(direction: np.ndarray) -> tuple[float, str]:
        return velocity_scaling_factor(
            J,
            direction,
            jacobian_after,
            lower_threshold=lower,
            hard_stop_threshold=upper,
            leaving_multiplier=leaving,
        )

    scale, status = rule(v)
    if jacobian_after is None:  # either sign of the least responsive direction: toward it if either is
        flipped = rule(-v)
        if flipped[1] == DECELERATE_APPROACHING:
            scale, status = flipped
    return scale, _WORDS[status]
