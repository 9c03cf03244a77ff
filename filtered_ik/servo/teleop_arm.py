"""The arm drawn in the teleoperation page: the robot's URDF through viser's ``ViserUrdf``.

Meshes are read through a filename handler that resolves ``package://NAME/...`` against the
robot's ``package_dirs`` and refuses any file outside the URDF's folder and the package folders
its URIs name (:class:`filtered_ik.robot.meshes.MeshResolver`): a hostile URDF cannot make the
page read, or send to the browser, a file elsewhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..robot.meshes import MeshResolver
from ..robot.model import Robot


def mesh_resolver(robot: Robot) -> Any:
    """A yourdfpy ``filename_handler``: a URDF mesh URI → its checked real path inside the
    URDF's package roots (:class:`filtered_ik.robot.meshes.MeshResolver`, the rule every
    viewer uses), else :class:`~filtered_ik.errors.UnsafeMeshPathError`."""
    resolver = MeshResolver(Path(robot.urdf_path), robot.package_dirs)

    def resolve(fname: str) -> str:
        return str(resolver.resolve(fname))

    return resolve


class ArmDrawing:
    """The robot's visual meshes under scene node ``root``, posed from the controlled q.

    Joints of the URDF that the robot locks (e.g. the Panda's fingers) are drawn at 0, the
    reference the reduced model locks them at.
    """

    def __init__(self, server: Any, robot: Robot, root: str = "/arm") -> None:
        import yourdfpy
        from viser.extras import ViserUrdf

        urdf = yourdfpy.URDF.load(
            str(robot.urdf_path),
            build_scene_graph=True,
            load_meshes=True,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
            filename_handler=mesh_resolver(robot),
        )
        self.urdf = urdf
        """The yourdfpy model the meshes are posed from (``urdf.get_transform(link)``)."""
        self.viser_urdf = ViserUrdf(server, urdf, root_node_name=root)
        names = list(self.viser_urdf.get_actuated_joint_names())
        index = {name: i for i, name in enumerate(robot.joint_names)}
        #: For each URDF actuated joint, the index in the robot's q (or -1: locked at 0).
        self.source = np.array([index.get(name, -1) for name in names], dtype=int)
        self.cfg = np.zeros(len(names))

    def update(self, q: np.ndarray) -> None:
        """Pose the meshes at the controlled configuration ``q`` (n,) [rad or m]."""
        moving = self.source >= 0
        self.cfg[moving] = np.asarray(q, dtype=float)[self.source[moving]]
        self.viser_urdf.update_cfg(self.cfg)
