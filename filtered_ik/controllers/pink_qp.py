"""Pink's differential-IK quadratic program (S. Caron et al., ``pin-pink``, 2024) as a controller.

Needs ``pip install 'filtered-ik[bench]'`` (pin-pink and quadprog).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..robot.model import Robot
from .peers import PeerQPController, import_peer


def velocity_task(base: type, lm_damping: float, m: int, n: int) -> Any:
    """A Pink task whose Jacobian ``K`` and error ``e`` are set by the caller each tick
    (Pink then solves J Δq = −α e with α = 1)."""

    class VelocityTask(base):
        def __init__(self) -> None:
            super().__init__(cost=None, gain=1.0, lm_damping=lm_damping)
            self.K = np.zeros((m, n))
            self.e = np.zeros(m)

        def compute_error(self, configuration: Any) -> np.ndarray:
            return self.e

        def compute_jacobian(self, configuration: Any) -> np.ndarray:
            return self.K

        def __repr__(self) -> str:
            return "VelocityTask"

    return VelocityTask()


class PinkController(PeerQPController):
    """u = argmin ½‖K u dt − v dt‖² + ½ μ ‖u dt‖² subject to Pink's joint limits, by Pink.

    Source: S. Caron et al., Pink — Python inverse kinematics based on Pinocchio
    (``pin-pink``, https://github.com/stephane-caron/pink), ``pink.solve_ik`` with the
    ``quadprog`` QP solver. The task handed to Pink is the same task velocity v of Eq. (8)
    (gain λ and feed-forward) and the same task Jacobian K every other controller uses, so
    only the inversion differs. How it was made fair:

    * one ``pink.Configuration`` is reused; K (already computed by the tick) is handed to
      Pink's task directly and only ``configuration.q`` is refreshed, so Pink does not
      repeat the forward kinematics each tick;
    * ``quadprog`` (dense active set, the fastest of Pink's solvers on n ≤ 7);
    * Pink's own configuration and velocity limits are on (``pink_limits=True``), which is what
      a Pink user gets; the measured q is clipped into the limits first so noise cannot make
      the QP infeasible;
    * Tikhonov damping μ = ``damping`` on Δq = u·dt (Pink's default 1e-12) plus the
      task's Levenberg–Marquardt term ``lm_damping``·‖v·dt‖² (Pink's convention);
    * the null-space posture term of Eq. (9) (redundant arms) is added after the QP with
      the projector I − K⁺K, as for the other SVD baselines, so it is not limit-checked.

    Args:
        robot: The arm.
        dt: Control period [s].
        damping: Pink's Tikhonov weight on Δq [1] (default 1e-12, Pink's).
        lm_damping: Pink's Levenberg–Marquardt scale [1] (default 0).
        pink_limits: Enforce Pink's configuration and velocity limits in its QP (default True;
            ``limits=True/False``, the 0.2 spelling, still means this). Our limit objects
            (``limits=[...]``) are enforced on Pink's command like on every controller's.
        **kwargs: Task, λ (Cartesian gain), posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "pink"
    damping_roles: ClassVar[tuple[str, str]] = ("Pink Tikhonov", "Pink Levenberg–Marquardt")

    def __init__(self, robot: Robot, dt: float = 1e-3, *, pink_limits: bool = True, **kwargs: Any) -> None:
        limits = kwargs.get("limits")
        if isinstance(limits, bool):  # the 0.2 spelling: limits=True/False meant Pink's own limits
            pink_limits = kwargs.pop("limits")
        # Pink enforces its own limits in its QP: ours (on by default on real arms) stay off
        # unless asked for (limits=[...] objects, or position_limits/velocity_limits), so the
        # baseline is Pink as a Pink user gets it; objects given are enforced after its QP
        if kwargs.get("limits") is None:
            kwargs.setdefault("position_limits", False)
            kwargs.setdefault("velocity_limits", False)
        super().__init__(robot, dt, **kwargs)  # damping, lm_damping: PeerQPController's
        pink, pink_tasks = import_peer(self.name, "pin-pink and quadprog", "bench", "pink", "pink.tasks")
        if not isinstance(pink_limits, (bool, np.bool_)):
            raise InvalidParameterError(
                f"pink_limits (Pink's own limits in its QP) must be True or False, got {pink_limits!r}"
            )
        self.pink_limits = bool(pink_limits)
        """Whether Pink's own configuration and velocity limits are in its QP."""
        self._pink = pink
        self._config = pink.Configuration(
            robot.model, robot.model.createData(), robot.to_pinocchio(robot.default_q0)
        )
        self._limits: list[Any] | None = None if self.pink_limits else []  # None: Pink's default limits
        self._task = velocity_task(pink_tasks.Task, self.lm_damping, self.m, self.n)

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        for transient in ("_pink", "_task", "_config"):  # a module, run-time classes: re-made
            state.pop(transient, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        import pink
        from pink.tasks import Task

        self._pink = pink
        self._task = velocity_task(Task, self.lm_damping, self.m, self.n)
        robot = self.robot
        self._config = pink.Configuration(robot.model, robot.model.createData(), robot.to_pinocchio(self._q))

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        robot = self.robot
        q = np.clip(self._q, robot.lower, robot.upper)
        self._config.q = robot.to_pinocchio(q)
        self._task.K = K
        self._task.e = -self.dt * v
        # Pink's limits need the configuration (self._q); the posture term of Eq. (9) is added
        # outside the QP, projected with I − K⁺K
        return self._solved(
            lambda: self._pink.solve_ik(
                self._config, [self._task], self.dt, solver="quadprog", damping=self.damping, limits=self._limits
            ),
            K,
        )
