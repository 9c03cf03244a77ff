"""MoveIt Servo's singularity handling: the pseudoinverse command scaled by the Jacobian's condition number.

Source: MoveIt 2 (MoveIt Servo's utilities, A. Zelenak and V. M. Ibrahim, 2023),
``moveit_ros/moveit_servo/src/utils/common.cpp``,
``velocityScalingFactorForSingularity`` (github.com/moveit/moveit2, read at commit
a693e3e455f2d23e7b2df40dbbc12aa51c8cad95), with the defaults of
``moveit_ros/moveit_servo/src/servo_parameters.yaml`` (commit f99e5d3f2818d63cb0a13cc85955054b0cb005cf):
``lower_singularity_threshold`` 17, ``hard_stop_singularity_threshold`` 30,
``leaving_singularity_threshold_multiplier`` 2, and ``singularity_step_scale`` 0.01 (the
parameter the sign check uses; it is not in that yaml version, 0.01 is the value MoveIt's later
parameter files and ports of the function use). MoveIt's servo computes the joint step
Δθ = J⁺ Δx (``jointDeltaFromTwist``) and multiplies it by this factor; that is what
:class:`ServoScalingController` does each tick, with J⁺ = V Σ⁻¹ Uᵀ from the thin SVD (MoveIt's
``pseudo_inverse``, undamped) and Δx the task velocity v of Eq. (8).

:func:`velocity_scaling_factor` is THE implementation in this package (the servo's
``moveit_rule`` is meant to call it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..linalg import svd_thin
from ..robot.model import Robot
from ..validation import positive
from .peers import ConfigurationController

LOWER_SINGULARITY_THRESHOLD = 17.0
"""MoveIt Servo's default condition number where the deceleration starts."""
HARD_STOP_SINGULARITY_THRESHOLD = 30.0
"""MoveIt Servo's default condition number where the command halts."""
LEAVING_SINGULARITY_THRESHOLD_MULTIPLIER = 2.0
"""MoveIt Servo's default: leaving a singularity, decelerate over this many times the band."""
SINGULARITY_STEP_SCALE = 0.01
"""MoveIt Servo's default step along the least responsive direction for the sign check [task units]."""

#: MoveIt Servo's status codes of the rule (``StatusCode`` in moveit_servo/utils/datatypes.hpp).
NO_WARNING = "no warning"
DECELERATE_APPROACHING = "decelerate for approaching singularity"
DECELERATE_LEAVING = "decelerate for leaving singularity"
HALT = "halt for singularity"


def _condition(s: np.ndarray) -> float:
    smin = float(s[-1])
    return float(s[0]) / smin if smin > 0.0 else math.inf


def velocity_scaling_factor(
    J: np.ndarray,
    v: np.ndarray,
    next_jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    lower_threshold: float = LOWER_SINGULARITY_THRESHOLD,
    hard_stop_threshold: float = HARD_STOP_SINGULARITY_THRESHOLD,
    leaving_multiplier: float = LEAVING_SINGULARITY_THRESHOLD_MULTIPLIER,
    step_scale: float = SINGULARITY_STEP_SCALE,
) -> tuple[float, str]:
    """MoveIt Servo's ``velocityScalingFactorForSingularity``: (scale in [0, 1], status).

    Args:
        J: Task Jacobian (m, n), m ≤ n (MoveIt uses the 6×n Jacobian of the move group).
        v: Commanded task velocity (m,) (MoveIt's ``target_delta_x``; only its direction matters).
        next_jacobian: J at q + Δq for a joint step Δq (n,): MoveIt steps the robot state by
            Δq = J⁺ (u_m · ``step_scale``) along the last left singular vector u_m and recomputes
            the SVD to fix u_m's sign (towards the singularity: the condition number grows).
            None skips that check and keeps the SVD's sign (for a constant J).
        lower_threshold, hard_stop_threshold, leaving_multiplier, step_scale: MoveIt's
            ``lower_singularity_threshold``, ``hard_stop_singularity_threshold``,
            ``leaving_singularity_threshold_multiplier``, ``singularity_step_scale``.

    The rule, with κ = σ₁/σ_m the condition number of J: u_m's sign is flipped when the step
    does not increase κ; moving towards the singularity means u_mᵀ v > 0; the upper threshold is
    ``hard_stop_threshold`` when moving towards it, else ``lower + (hard_stop − lower) ×
    leaving_multiplier``; for lower < κ < hard_stop the scale is 1 − (κ − lower)/(upper − lower)
    (it can go negative when leaving with a multiplier < 1, as in MoveIt); κ ≥ hard_stop halts
    (scale 0) whichever the direction; else 1.

    As in MoveIt, the sign check is a finite step of J⁺ u_m·step_scale, σ_m⁻¹·step_scale in
    joint space: where σ_m² < step_scale × (rate of change of σ_m) it jumps past σ_m = 0, the
    condition number comes back unchanged, and the direction then follows the SVD routine's sign
    convention (Eigen's JacobiSVD in MoveIt, Eigen's BDCSVD here).
    """
    J = np.asarray(J, dtype=float)
    v = np.asarray(v, dtype=float)
    if J.ndim != 2 or v.shape != (J.shape[0],) or J.shape[0] > J.shape[1]:
        raise InvalidParameterError(
            f"velocity_scaling_factor needs J (m, n) with m ≤ n and v (m,), got J {J.shape} and v {v.shape}"
        )
    if not (np.isfinite(J).all() and np.isfinite(v).all()):
        raise InvalidParameterError("velocity_scaling_factor needs a finite J and v (no NaN or inf)")
    U, s, V = svd_thin(J)
    dims = J.shape[0]
    towards = U[:, dims - 1].copy()  # the least responsive task direction
    kappa = _condition(s)
    if next_jacobian is not None and math.isfinite(kappa):
        dq = (V / s) @ (U.T @ (towards * step_scale))  # MoveIt: pseudo_inverse * delta_x, Σ undamped
        kappa_next = _condition(svd_thin(np.asarray(next_jacobian(dq), dtype=float))[1])
        if kappa_next <= kappa:
            towards = -towards
    moving_towards = float(towards @ v) > 0.0
    if moving_towards:
        upper = hard_stop_threshold
    else:
        upper = lower_threshold + (hard_stop_threshold - lower_threshold) * leaving_multiplier
    if lower_threshold < kappa < hard_stop_threshold:
        scale = 1.0 - (kappa - lower_threshold) / (upper - lower_threshold)
        return scale, DECELERATE_APPROACHING if moving_towards else DECELERATE_LEAVING
    if not kappa < hard_stop_threshold:
        return 0.0, HALT
    return 1.0, NO_WARNING


class ServoScalingController(ConfigurationController):
    """MoveIt Servo: u = s(J, v) · J⁺ v, s the condition-number scale of :func:`velocity_scaling_factor`.

    The task velocity v of Eq. (8) (gain λ, feed-forward) is MoveIt's Cartesian command; J is
    the task Jacobian (3×n for position tasks, 6×n for pose tasks, MoveIt's); J⁺ MoveIt's undamped
    SVD pseudoinverse (singular values below ``rcond``·σ₁ are dropped, so that an exact singularity
    gives a finite command, which the rule halts anyway: κ = ∞). The sign check steps the arm's
    own kinematics (Pinocchio) by Δq, as MoveIt steps its RobotState. The null-space posture term
    of Eq. (9) (redundant arms) and the joint limits are the package's, as for every baseline
    (MoveIt's own joint-limit scaling is not modelled; our limits keep the task instead).

    Args:
        robot: The arm.
        dt: Control period [s].
        lower_threshold, hard_stop_threshold, leaving_multiplier, step_scale: MoveIt Servo's
            parameters (defaults: MoveIt's 17, 30, 2, 0.01).
        rcond: Relative cut-off of the pseudoinverse's singular values (1e-12).
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "servo-scaling"

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        *,
        lower_threshold: float = LOWER_SINGULARITY_THRESHOLD,
        hard_stop_threshold: float = HARD_STOP_SINGULARITY_THRESHOLD,
        leaving_multiplier: float = LEAVING_SINGULARITY_THRESHOLD_MULTIPLIER,
        step_scale: float = SINGULARITY_STEP_SCALE,
        rcond: float = 1e-12,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        self.lower_threshold = positive(lower_threshold, "lower_threshold (condition number)")
        self.hard_stop_threshold = positive(hard_stop_threshold, "hard_stop_threshold (condition number)")
        if not self.hard_stop_threshold > self.lower_threshold:
            raise InvalidParameterError(
                f"hard_stop_threshold ({self.hard_stop_threshold:g}) must exceed lower_threshold "
                f"({self.lower_threshold:g})"
            )
        self.leaving_multiplier = positive(leaving_multiplier, "leaving_multiplier")
        self.step_scale = positive(step_scale, "step_scale")
        self.rcond = positive(rcond, "rcond")
        self.scale = 1.0
        """The velocity scale of the last tick."""
        self.status = NO_WARNING
        """MoveIt Servo's status of the last tick (``no warning``, ``decelerate for ...``, ``halt ...``)."""
        self._probe = robot.create_data()

    def _reset_state(self) -> None:
        self.scale, self.status = 1.0, NO_WARNING

    def _next_jacobian(self, dq: np.ndarray) -> np.ndarray:
        """K at the tick's configuration (``self._q``) stepped by ``dq``: the sign check's probe."""
        J = self.robot.frame_jacobian(self._probe, self._q + dq)
        return self.task_space.rows(J)

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        U, s, V = svd_thin(K)
        keep = s > self.rcond * (float(s[0]) if s.size else 0.0)
        inv_s = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
        X = (V * inv_s) @ U.T
        self.scale, self.status = velocity_scaling_factor(
            K,
            v,
            self._next_jacobian,
            lower_threshold=self.lower_threshold,
            hard_stop_threshold=self.hard_stop_threshold,
            leaving_multiplier=self.leaving_multiplier,
            step_scale=self.step_scale,
        )
        return self.scale * (X @ v), X, self._manipulability_from(s)
