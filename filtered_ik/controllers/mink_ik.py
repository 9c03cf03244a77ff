"""mink's differential IK (K. Zakka, ``mink``, 2024, MuJoCo-based) as a controller.

Needs ``pip install 'filtered-ik[peers]'`` (mink, which brings MuJoCo and qpsolvers; DAQP is
a core dependency).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..robot.model import Robot
from ..robot.mujoco_urdf import mujoco_urdf_text
from .base import StepReport, peer_limit_switches
from .peers import PeerQPController, import_peer


def _exp3(w: np.ndarray) -> np.ndarray:
    """Rotation exp([w]×) (Rodrigues) of a rotation vector w [rad]."""
    a = float(np.linalg.norm(w))
    if a < 1e-12:
        return np.eye(3)
    k = w / a
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


class MinkController(PeerQPController):
    """u = mink.solve_ik(FrameTask on the tip, ConfigurationLimit, VelocityLimit, solver "daqp").

    Source: K. Zakka, mink — Python inverse kinematics based on MuJoCo
    (https://github.com/kevinzakka/mink, ``pip install mink``, used at 1.3.0): ``mink.solve_ik``
    solves min ½‖J Δq + α e‖² + ½ damping‖Δq‖² (per task: ``FrameTask`` with error e = log(T_bt),
    the target's pose in the tip's frame, and gain α) subject to its limits, and returns Δq/dt.
    How it is set up to be the same task as the others:

    * the MuJoCo model is compiled from the robot's own URDF (the path the physics plant uses:
      :func:`~filtered_ik.robot.mujoco_urdf.mujoco_urdf_text`), so the kinematics are the same; the
      task frame is the tip body;
    * gain α = λ·dt, and the target is led by the feed-forward: p_t = p_d + ṗ_d/λ,
      R_t = exp([ω_d/λ]×) R_d, so that α e ≈ dt (λ e + v_d), our Eq. (8) per step;
    * position tasks: ``orientation_cost`` 0 and the target's rotation is the tip's own (so no
      rotation error enters the SE(3) log); pose tasks: position and orientation cost 1;
    * limits: mink's ``ConfigurationLimit`` (its default gain 0.95) and ``VelocityLimit`` with the
      URDF's velocity limits, on where the package's limits would be (``position_limits`` /
      ``velocity_limits``, default on for real arms); the package's own limit step is off, as for
      Pink; the measured q is clipped into the limits first (noise must not make the QP
      infeasible);
    * solver ``daqp`` (mink's documented choice), Levenberg–Marquardt ``damping`` (mink's default
      1e-12) and the task's ``lm_damping`` (0);
    * the null-space posture term of Eq. (9) is added after the QP with I − K⁺K, as for Pink.

    Args:
        robot: The arm.
        dt: Control period [s].
        damping: mink's ``solve_ik`` damping [1].
        lm_damping: The frame task's ``lm_damping`` [1].
        solver: qpsolvers backend (default ``"daqp"``).
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "mink"
    damping_roles: ClassVar[tuple[str, str]] = ("mink solve_ik", "mink FrameTask")

    def __init__(self, robot: Robot, dt: float = 1e-3, *, solver: str = "daqp", **kwargs: Any) -> None:
        own_position, own_velocity = peer_limit_switches(robot, kwargs)
        super().__init__(robot, dt, **kwargs)  # damping, lm_damping: PeerQPController's
        mink, mujoco = import_peer(self.name, "mink (and MuJoCo)", "peers", "mink", "mujoco")
        self.solver = str(solver)
        self.mink_position_limits, self.mink_velocity_limits = own_position, own_velocity
        try:
            model = mujoco.MjSpec.from_string(mujoco_urdf_text(robot)).compile()
        except ValueError as exc:
            raise InvalidParameterError(f"MuJoCo cannot compile '{robot.urdf_path.name}' for mink: {exc}") from exc
        names = [model.joint(j).name for j in range(model.njnt)]
        if names != list(robot.joint_names):
            raise InvalidParameterError(
                f"mink's MuJoCo joints {names} differ from the robot's {robot.joint_names}"
            )
        self._mink = mink
        self._model = model
        self._config = mink.Configuration(model, robot.default_q0.copy())
        pose = self.m == 6
        self._task = mink.FrameTask(
            robot.tip,
            "body",
            position_cost=1.0,
            orientation_cost=1.0 if pose else 0.0,
            gain=self.lam * dt,
            lm_damping=self.lm_damping,
        )
        limits: list[Any] = []
        if self.mink_position_limits:
            limits.append(mink.ConfigurationLimit(model))
        if self.mink_velocity_limits:
            vlim = {
                n: float(v) for n, v in zip(names, robot.velocity_limit, strict=True) if np.isfinite(v) and v > 0
            }
            limits.append(mink.VelocityLimit(model, vlim))
        self._limits = limits
        self._target: tuple[np.ndarray, np.ndarray | None, np.ndarray] = (np.zeros(3), None, np.zeros(self.m))

    def config(self) -> dict[str, Any]:
        """:meth:`Controller.config` plus mink's limits (in place of ours)."""
        return {
            **super().config(),
            "mink_position_limits": self.mink_position_limits,
            "mink_velocity_limits": self.mink_velocity_limits,
        }

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("_mink", None)  # a module: imported again
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        import mink

        self._mink = mink

    def tick(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray | None, v_des: np.ndarray
    ) -> StepReport:
        self._target = (position, rotation, v_des)
        return super().tick(q, position, rotation, v_des)

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        mink, robot = self._mink, self.robot
        q = np.clip(self._q, robot.lower, robot.upper) if self.mink_position_limits else self._q
        self._config.update(q)
        position, rotation, v_des = self._target
        p_t = position + v_des[:3] / self.lam
        if rotation is None:  # position task: the tip's own rotation, no orientation error
            R_t = self._config.get_transform_frame_to_world(robot.tip, "body").rotation().as_matrix()
        else:
            R_t = _exp3(v_des[3:] / self.lam) @ rotation
        self._task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R_t), p_t))
        return self._solved(
            lambda: mink.solve_ik(
                self._config, [self._task], self.dt, self.solver, damping=self.damping, limits=self._limits
            ),
            K,
        )
