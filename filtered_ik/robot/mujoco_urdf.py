"""The robot's URDF as MuJoCo should compile it (for the physics plant and MuJoCo-based peers)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..errors import PlantError
from .model import Robot


def mujoco_urdf_text(robot: Robot) -> str:
    """The Robot's URDF as MuJoCo should compile it: no geometry, off-chain joints fixed at
    their neutral value (as the reduced Pinocchio model), static links kept as bodies (so the tip
    frame exists)."""
    try:
        root = ET.parse(robot.urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise PlantError(f"cannot read URDF '{robot.urdf_path}': {exc}") from exc
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    locked = set(robot.locked_joints)
    for joint in root.iter("joint"):
        if joint.get("name") in locked:
            joint.set("type", "fixed")
            for tag in ("mimic", "limit", "axis", "dynamics", "safety_controller", "calibration"):
                for el in joint.findall(tag):
                    joint.remove(el)
    for old in root.findall("mujoco"):
        root.remove(old)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"fusestatic": "false", "discardvisual": "true", "balanceinertia": "false"})
    return ET.tostring(root, encoding="unicode")
