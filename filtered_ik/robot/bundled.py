"""The arms that :func:`filtered_ik.load_robot` knows by name.

``zebra_zero`` ships with this package; the others are the URDFs of ``example-robot-data``,
found through its installed package metadata (its 6.x wheel has no Python loader).
"""

from __future__ import annotations

import importlib.metadata
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import RobotModelError, UnknownFrameError, UnknownRobotError
from ..validation import unknown_name_message
from .model import Robot, build_robot

_PI = math.pi


@dataclass(frozen=True)
class BundledArm:
    """A named arm: where its URDF is, its tip, its default start pose and a description.

    Attributes:
        name: Name accepted by :func:`load_robot`.
        urdf: URDF path relative to the package's ``robots/`` folder (``zebra_zero``) or to
            ``example-robot-data``'s ``robots/`` folder.
        tip: Default controlled frame.
        q0: Default configuration [rad], inside the limits and away from singularities:
            σ_min of the 6×n pose Jacobian ≥ 1e-2 (3×n position Jacobian for the 3-DoF Zebra,
            whose q0 is the paper's [0, π/2, −π], σ_min = 0.185 m), checked by
            ``tests/test_robots.py``.
        source: ``"filtered-ik"`` or ``"example-robot-data"``.
        description: One line for ``filtered-ik robots``.
        real_arm: A physical arm (:attr:`~filtered_ik.robot.model.Robot.real_arm`); False
            for the paper's Zebra model, which keeps the paper's settings.
        singularity: Which known singularity :func:`filtered_ik.trajectories.scenarios.singular`
            drives the arm through: ``"paper-2"`` (the paper's trajectory II), ``"wrist"``
            (a pose sweep through :attr:`singular_q`) or ``"stretch"`` (full stretch).
        singular_q: A configuration at the wrist singularity [rad] (``"wrist"`` arms).
    """

    name: str
    urdf: str
    tip: str
    q0: tuple[float, ...]
    source: str
    description: str
    real_arm: bool = True
    singularity: str = "stretch"
    singular_q: tuple[float, ...] | None = None


_UR_WRIST_SINGULAR = (0.0, -_PI / 2, _PI / 2, -_PI / 2, 0.0, 0.0)  # wrist_2 = 0: wrist_1 ∥ wrist_3


def _universal_robot(model: str) -> BundledArm:
    """A Universal Robots arm of example-robot-data (``"ur5"``, ``"ur10"``): the models share
    the joint layout, hence the tool frame, the start pose and the wrist singularity."""
    return BundledArm(
        model,
        f"ur_description/urdf/{model}_robot.urdf",
        "tool0",
        (0.0, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0),
        "example-robot-data",
        f"Universal Robots {model.upper()}, 6-DoF",
        singularity="wrist",
        singular_q=_UR_WRIST_SINGULAR,
    )


BUNDLED_ARMS: dict[str, BundledArm] = {
    arm.name: arm
    for arm in (
        BundledArm(
            "zebra_zero",
            "zebra_zero.urdf",
            "tool",
            (0.0, _PI / 2, -_PI),
            "filtered-ik",
            "Zebra-ZERO, the paper's 3-DoF arm (Eq. 49)",
            real_arm=False,
            singularity="paper-2",
        ),
        BundledArm(
            "panda",
            "panda_description/urdf/panda.urdf",
            "panda_hand_tcp",
            (0.0, -_PI / 4, 0.0, -3 * _PI / 4, 0.0, _PI / 2, _PI / 4),
            "example-robot-data",
            "Franka Emika Panda, 7-DoF (fingers locked)",
        ),
        *(_universal_robot(model) for model in ("ur5", "ur10")),
        BundledArm(
            "kinova",
            "kinova_description/robots/kinova.urdf",
            "j2s6s200_end_effector",
            (0.0, 2.9, 1.3, -2.07, 1.4, 0.0),
            "example-robot-data",
            "Kinova Jaco2 j2s6s200, 6-DoF (3 continuous joints)",
        ),
    )
}


PAPER_Q0 = np.array(BUNDLED_ARMS["zebra_zero"].q0)
"""q(0) = [0, π/2, −π] of the paper's case studies on the Zebra-ZERO [rad]."""
PAPER_Q0.flags.writeable = False


def bundled_arm_of(robot: Robot) -> BundledArm | None:
    """The bundled arm ``robot`` was loaded as — by name, or by its URDF file (so a bundled
    URDF given by path is recognised too) — or ``None`` for any other URDF."""
    arm = BUNDLED_ARMS.get(robot.name)
    if arm is not None:
        return arm
    for candidate in BUNDLED_ARMS.values():
        try:
            if bundled_urdf_path(candidate).resolve() == Path(robot.urdf_path).resolve():
                return candidate
        except RobotModelError:  # example-robot-data missing: that arm cannot match
            continue
    return None


@lru_cache(maxsize=1)
def example_robot_data_share() -> Path:
    """The ``share`` folder of the installed ``example-robot-data`` (holds ``example-robot-data/``)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotModelError("example-robot-data is not installed: `pip install example-robot-data`") from exc
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and parts[-1] == "package.xml":
            pkg = Path(str(dist.locate_file(f))).parent
            return pkg.parent
    raise RobotModelError("example-robot-data is installed but its robots folder was not found")


def bundled_urdf_path(arm: BundledArm) -> Path:
    """Absolute path of a bundled arm's URDF."""
    if arm.source == "filtered-ik":
        return Path(str(resources.files("filtered_ik.robot") / "urdf" / arm.urdf))
    return example_robot_data_share() / "example-robot-data" / "robots" / arm.urdf


def load_robot(name_or_path: str | Path, tip: str | None = None, *, q0: Sequence[float] | None = None) -> Robot:
    """Load a bundled arm by name or any fixed-base serial arm from a URDF path.

    Args:
        name_or_path: A name from :data:`BUNDLED_ARMS` (``zebra_zero``, ``panda``, ``ur5``,
            ``ur10``, ``kinova``) or the path of a ``.urdf`` file.
        tip: Controlled frame; default the arm's usual tool frame (bundled) or the single
            leaf link of the URDF.
        q0: Default start configuration (``robot.default_q0``) [rad or m], inside the limits.
            Default: the bundled arm's documented pose (:attr:`BundledArm.q0`, σ_min of the
            pose Jacobian ≥ 1e-2) or, for a URDF (or a bundled arm with another tip), the
            best-conditioned of a deterministic candidate set
            (:func:`~filtered_ik.robot.model.well_conditioned_start`).
    """
    if not isinstance(name_or_path, (str, Path)):
        raise UnknownRobotError(f"robot must be a bundled name or a URDF path, got {type(name_or_path).__name__}")
    if tip is not None and not isinstance(tip, str):
        raise UnknownFrameError(f"tip must be a frame name (str), got {tip!r}")
    key = str(name_or_path)
    if key in BUNDLED_ARMS:
        arm = BUNDLED_ARMS[key]
        path = bundled_urdf_path(arm)
        dirs = (str(example_robot_data_share()),) if arm.source == "example-robot-data" else ()
        if q0 is None and (tip is None or tip == arm.tip):
            q0 = arm.q0
        return build_robot(
            path,
            tip=tip or arm.tip,
            name=arm.name,
            package_dirs=dirs,
            default_q0=q0,
            real_arm=arm.real_arm,
        )
    path = Path(key).expanduser()
    if path.suffix.lower() == ".urdf" or path.exists() or "/" in key:
        return build_robot(path, tip=tip, default_q0=q0)
    msg = unknown_name_message("robot", key, tuple(BUNDLED_ARMS), valid="Available")
    raise UnknownRobotError(f"{msg}; or give a .urdf path")
