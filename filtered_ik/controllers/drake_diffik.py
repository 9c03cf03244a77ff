"""Drake's ``DoDifferentialInverseKinematics`` (R. Tedrake and the Drake developers, 2019–) as a controller.

Needs ``pip install 'filtered-ik[drake]'`` (the ``drake`` wheel, about 42 MB, 170 MB installed).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError
from ..robot.model import Robot
from ..robot.mujoco_urdf import mujoco_urdf_text
from .base import peer_limit_switches
from .peers import ConfigurationController, import_peer


def drake_urdf_text(robot: Robot) -> str:
    """The robot's URDF for Drake's parser: :func:`mujoco_urdf_text` (no geometry, off-chain
    joints fixed) without ``<transmission>``, ``<gazebo>`` and ``<safety_controller>`` (Drake warns about
    them and ignores them)."""
    root = ET.fromstring(mujoco_urdf_text(robot))
    for tag in ("transmission", "gazebo", "mujoco"):
        for el in root.findall(tag):
            root.remove(el)
    for joint in root.iter("joint"):
        for el in joint.findall("safety_controller"):
            joint.remove(el)
    return ET.tostring(root, encoding="unicode")


def _root_link(urdf: str) -> str:
    root = ET.fromstring(urdf)
    links = [link.get("name", "") for link in root.iter("link")]
    children = {c.get("link") for j in root.iter("joint") for c in j.findall("child")}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise InvalidParameterError(f"the URDF must have one root link for Drake, found {roots}")
    return roots[0]


class DrakeController(ConfigurationController):
    """u = Drake's DoDifferentialInverseKinematics(plant, context, V_WE = v, frame_E = tip, parameters).

    Source: Drake (drake.mit.edu, ``pip install drake``, used at 1.51.1),
    ``pydrake.multibody.inverse_kinematics.DoDifferentialInverseKinematics``: the QP
    min −100 α + |P (v_next − N⁺K(q_nominal − q))|² s.t. J v_next = α V, 0 ≤ α ≤ 1 and the joint
    position/velocity limits — it keeps the commanded task direction and scales its magnitude
    (α < 1) where the limits bind; P spans J's null space. How it is set up:

    * the MultibodyPlant is parsed from the robot's own URDF without geometry (no meshes need
      to resolve) and with the off-chain joints fixed (the same text the physics plant compiles:
      :func:`~filtered_ik.robot.mujoco_urdf.mujoco_urdf_text`), the root link welded to the world;
      Drake's joint order is mapped onto the robot's;
    * V_WE = [ω; v] of Eq. (8) (gain λ, feed-forward), E the tip link's frame; for position tasks
      the ``end_effector_velocity_flag`` selects the three translational rows;
    * ``DifferentialInverseKinematicsParameters`` at Drake's defaults (joint centering gain 0,
      nominal posture 0, no acceleration or end-effector limits) except the time step (dt) and the
      URDF's joint position and velocity limits, set where the package's limits would be on
      (``position_limits`` / ``velocity_limits``, default on for real arms; ours stay off, as for
      Pink and mink);
    * a status other than ``kSolutionFound`` (``kNoSolution``; ``kStuck`` when α is tiny) gives
      the velocities Drake returned, or zero when it returned none (the arm holds);
    * the null-space posture term of Eq. (9) is added after the QP with I − K⁺K, as for Pink.

    Args:
        robot: The arm.
        dt: Control period [s].
        **kwargs: Task, λ, posture and limit options of :class:`Controller`.
    """

    name: ClassVar[str] = "drake"

    def __init__(self, robot: Robot, dt: float = 1e-3, **kwargs: Any) -> None:
        own_position, own_velocity = peer_limit_switches(robot, kwargs)
        super().__init__(robot, dt, **kwargs)
        self.drake_position_limits, self.drake_velocity_limits = own_position, own_velocity
        self._build_drake()
        self.status = ""
        """Drake's status of the last tick (``kSolutionFound``, ``kNoSolution``, ``kStuck``)."""

    def _build_drake(self) -> None:
        """Drake's plant, context, tip frame and DifferentialInverseKinematicsParameters for
        this robot (made again after a copy or an unpickle: pydrake objects do not pickle)."""
        robot, dt = self.robot, self.dt
        # (through importlib, typed Any: pydrake's stubs type arrays as ndarray[float64], which numpy's are not)
        ik, parsing, mbp = import_peer(
            self.name,
            "pydrake",
            "drake",
            "pydrake.multibody.inverse_kinematics",
            "pydrake.multibody.parsing",
            "pydrake.multibody.plant",
        )
        text = drake_urdf_text(robot)
        plant = mbp.MultibodyPlant(time_step=0.0)
        try:
            parsing.Parser(plant).AddModelsFromString(text, "urdf")
        except RuntimeError as exc:
            raise InvalidParameterError(f"Drake cannot parse '{robot.urdf_path.name}': {exc}") from exc
        root = _root_link(text)
        if root != "world":  # (a URDF link named "world" is Drake's world body)
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root))
        plant.Finalize()
        n = robot.dof
        if plant.num_positions() != n or plant.num_velocities() != n:
            raise InvalidParameterError(
                f"Drake's plant has {plant.num_positions()} positions; the robot's chain has {n} joints"
            )
        self._perm = np.array([plant.GetJointByName(name).position_start() for name in robot.joint_names])
        self._plant, self._context = plant, plant.CreateDefaultContext()
        self._frame = plant.GetBodyByName(robot.tip).body_frame()
        params = ik.DifferentialInverseKinematicsParameters(n, n)
        params.set_time_step(dt)
        if self.drake_position_limits:
            params.set_joint_position_limits((self._to_drake(robot.lower), self._to_drake(robot.upper)))
        if self.drake_velocity_limits:
            vlim = np.where(
                np.isfinite(robot.velocity_limit) & (robot.velocity_limit > 0), robot.velocity_limit, np.inf
            )
            params.set_joint_velocity_limits((self._to_drake(-vlim), self._to_drake(vlim)))
        if self.m == 3:
            params.set_end_effector_velocity_flag([False, False, False, True, True, True])
        self._params, self._ik = params, ik

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        for transient in ("_plant", "_context", "_frame", "_params", "_ik"):
            state.pop(transient, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._build_drake()

    def _to_drake(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(self.n)
        out[self._perm] = x
        return out

    def config(self) -> dict[str, Any]:
        """:meth:`Controller.config` plus which of Drake's limits are set."""
        return {
            **super().config(),
            "drake_position_limits": self.drake_position_limits,
            "drake_velocity_limits": self.drake_velocity_limits,
        }

    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        robot = self.robot
        q = np.clip(self._q, robot.lower, robot.upper) if self.drake_position_limits else self._q
        self._plant.SetPositions(self._context, self._to_drake(q))
        V = np.zeros(6)  # Drake's spatial velocity: [ω; v]
        V[3:] = v[:3]
        if self.m == 6:
            V[:3] = v[3:]
        result = self._ik.DoDifferentialInverseKinematics(self._plant, self._context, V, self._frame, self._params)
        self.status = str(result.status).rsplit(".", 1)[-1]
        v_next = result.joint_velocities
        u = np.zeros(self.n) if v_next is None else np.asarray(v_next, dtype=float).ravel()[self._perm]
        return self._with_pseudo_inverse(u, K)
