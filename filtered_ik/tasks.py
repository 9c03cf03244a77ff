"""Task spaces: what the controller tracks, its Jacobian rows and how its error is measured.

Conventions (every controller, every robot):

* :class:`PositionTask` (``"position"``, m = 3, the paper's task): the tip position p [m] in
  the world frame; the Jacobian is the linear part of Pinocchio's ``LOCAL_WORLD_ALIGNED``
  frame Jacobian, so ṗ = J q̇ with ṗ in world axes (Eq. 2). Error e = p_d − p (Eq. 7).
* :class:`PoseTask` (``"pose"``, m = 6): the tip pose (p, R) in the world frame. Velocities
  are stacked [ṗ; ω] with ω the angular velocity in world axes — the full
  ``LOCAL_WORLD_ALIGNED`` Jacobian, whose origin is the tip frame's origin. The error is
  e = [p_d − p; log₃(R_d Rᵀ)]: the rotation vector [rad] that turns the current orientation
  onto the desired one, expressed in world axes. To first order d/dt log₃(R_d Rᵀ) = ω_d − ω,
  so v = [ṗ_d; ω_d] + λ e (Eq. 8) gives ė + λ e = 0 for both halves of the error.

A task object is stateless and shared freely; controllers take one (or its name).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
import pinocchio as pin

from .errors import InvalidParameterError
from .validation import as_finite_vector, as_pose_target


class Task(ABC):
    """A task space of dimension :attr:`m`: which Jacobian rows, which target, which error.

    To write your own, subclass :class:`Task` (or a built-in one) with a ``name``, ``m`` and
    the methods below; controllers, :func:`~filtered_ik.simulate` and the CLI take the object.
    A task that overrides any of :meth:`rows`, :meth:`target` or :meth:`error` runs on the
    Python path (see :func:`builtin_kernel_applies`).
    """

    name: ClassVar[str]
    m: ClassVar[int]
    uses_rotation: ClassVar[bool] = False
    """Whether targets carry an orientation (the tip rotation is measured and a trajectory's
    orientation is sampled), as for :class:`PoseTask`."""

    def rows(self, J: np.ndarray) -> np.ndarray:
        """The task Jacobian K (m×n) from the 6×n world-aligned frame Jacobian J."""
        return J[: self.m]

    def feed_forward(self, twist: np.ndarray) -> np.ndarray:
        """The task's feed-forward velocity (k, m) from k stacked world twists [ṗ_d; ω_d]
        (k, 6) [m/s, rad/s]: the same row map as :meth:`rows`, since ẋ_task = K q̇ = rows(J q̇)."""
        return np.ascontiguousarray(self.rows(twist.T).T)

    @abstractmethod
    def target(self, p_des: object) -> tuple[np.ndarray, np.ndarray | None]:
        """Validate a target: (position (3,) [m], rotation (3, 3) or ``None``)."""

    @abstractmethod
    def error(
        self, position: np.ndarray, rotation: np.ndarray | None, p: np.ndarray, R: np.ndarray, out: np.ndarray
    ) -> tuple[float, float]:
        """Write e (m,) into ``out`` for target (position, rotation) and tip (p, R); return
        (‖p_d − p‖ [m], rotation angle [rad], 0 for position tasks)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class PositionTask(Task):
    """Track the tip position (m = 3), the paper's task (Eqs. 1–8)."""

    name = "position"
    m = 3

    def target(self, p_des: object) -> tuple[np.ndarray, np.ndarray | None]:
        return as_finite_vector(p_des, 3, "p_des"), None

    def error(
        self, position: np.ndarray, rotation: np.ndarray | None, p: np.ndarray, R: np.ndarray, out: np.ndarray
    ) -> tuple[float, float]:
        np.subtract(position, p, out=out)
        ex, ey, ez = out.tolist()
        return math.sqrt(ex * ex + ey * ey + ez * ez), 0.0


class PoseTask(Task):
    """Track the tip position and orientation (m = 6), error [p_d − p; log₃(R_d Rᵀ)]."""

    name = "pose"
    m = 6
    uses_rotation = True

    def target(self, p_des: object) -> tuple[np.ndarray, np.ndarray | None]:
        """A ``pinocchio.SE3`` or a 4×4 homogeneous matrix (bottom row [0, 0, 0, 1], rotation
        RᵀR = I, det R = 1) → (position [m], rotation)."""
        return as_pose_target(p_des, "p_des")

    def error(
        self, position: np.ndarray, rotation: np.ndarray | None, p: np.ndarray, R: np.ndarray, out: np.ndarray
    ) -> tuple[float, float]:
        np.subtract(position, p, out=out[:3])
        w = pin.log3(rotation @ R.T)
        out[3:] = w
        ex, ey, ez = out[:3].tolist()
        wx, wy, wz = w.tolist()
        return math.sqrt(ex * ex + ey * ey + ez * ez), math.sqrt(wx * wx + wy * wy + wz * wz)


TASKS: dict[str, type[Task]] = {"position": PositionTask, "pose": PoseTask}


def builtin_kernel_applies(task: Task) -> bool:
    """Whether the compiled controller ticks (:mod:`filtered_ik.controllers.compiled`, which
    hard-code the rows, target check and error of :class:`PositionTask` and :class:`PoseTask`)
    compute exactly what ``task`` does: True only when ``task`` keeps all three methods of the
    built-in task of its dimension. A subclass that overrides any of them (its own rows,
    error or target), or an object given its own (``task.rows = f``), runs on the Python
    path, whatever its name: a result never depends on whether numba is installed."""
    base = {3: PositionTask, 6: PoseTask}.get(task.m)
    if base is None or not isinstance(task, base):
        return False
    cls, own = type(task), getattr(task, "__dict__", {})
    # the class keeps the built-in methods, and the object has none of its own (task.rows = f)
    return all(
        getattr(cls, name) is getattr(base, name) and name not in own for name in ("rows", "target", "error")
    )


def as_task(task: str | Task) -> Task:
    """A :class:`Task` from a task object (any subclass, any name), the name of a built-in one
    (``"position"`` or ``"pose"``), or the name of a user's :class:`Task` class (a dotted path
    ``pkg.module.Class`` or an entry point of ``filtered_ik.tasks``, built without arguments)."""
    if isinstance(task, Task):
        m = getattr(task, "m", None)
        if not isinstance(m, int) or isinstance(m, bool) or not 1 <= m <= 6:
            raise InvalidParameterError(
                f"task {task!r} must declare m, its number of rows of the 6×n frame Jacobian (1…6), got {m!r}"
            )
        return task
    if not isinstance(task, str):
        raise InvalidParameterError(f"unknown task {task!r}. Valid: {', '.join(TASKS)}, or a Task object")
    cls = TASKS.get(task)
    if cls is None:  # a user's task: an entry point of filtered_ik.tasks or pkg.module.Class
        from .plugins import load_class

        cls = load_class(task, "filtered_ik.tasks", Task, "task", tuple(TASKS))
    return as_task(cls())


def task_dimension(task: str | Task) -> int:
    """m for a task: 3 for ``position``, 6 for ``pose``."""
    return as_task(task).m
