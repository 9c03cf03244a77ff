"""Task spaces: what the controller tracks and how its error is measured.

Conventions (every controller, every robot):

* ``position`` (m = 3, the paper's task): the tip position p [m] in the world frame;
  the Jacobian is the linear part of Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian, so
  ṗ = J q̇ with ṗ in world axes (Eq. 2).
* ``pose`` (m = 6): the tip pose (p, R) in the world frame. Velocities are stacked
  [ṗ; ω] with ω the angular velocity in world axes — the full ``LOCAL_WORLD_ALIGNED``
  Jacobian, whose origin is the tip frame's origin. The error is
  e = [p_d − p; log₃(R_d Rᵀ)]: the rotation vector [rad] that turns the current
  orientation onto the desired one, expressed in world axes. To first order
  d/dt log₃(R_d Rᵀ) = ω_d − ω, so v = [ṗ_d; ω_d] + λ e (Eq. 8) gives ė + λ e = 0 for both
  halves of the error.
"""

from __future__ import annotations

from .validation import choice

TASKS: tuple[str, ...] = ("position", "pose")


def task_dimension(task: str) -> int:
    """m for a task: 3 for ``position``, 6 for ``pose``."""
    return 3 if choice(task, TASKS, "task") == "position" else 6
