"""Plants the controllers drive: the ideal kinematic plant q̇ = u and a MuJoCo physics plant.

:class:`KinematicPlant` is today's q_{k+1} = q_k + dt·u_k; :class:`~filtered_ik.plant.mujoco.MujocoPlant`
(extra ``filtered-ik[mujoco]``) integrates the rigid-body dynamics of the same URDF behind a joint
servo, with torque limits, sensor noise and command latency. Pass either to
:func:`filtered_ik.sim.runner.simulate` as ``plant=``.
"""

from __future__ import annotations

from .base import Plant, PlantTrace
from .kinematic import KinematicPlant

__all__ = ["KinematicPlant", "Plant", "PlantTrace", "make_plant"]


def make_plant(kind: str, robot: object, dt: float, **options: object) -> Plant | None:
    """The plant named ``kind``: ``"ideal"`` (None: simulate's ideal q̇ = u; with sensor
    ``noise`` or ``latency`` in ``options`` a :class:`KinematicPlant` that has them, since the
    ideal plant has neither), ``"kinematic"`` or ``"mujoco"``; ``options`` go to the plant's
    constructor."""
    from ..errors import InvalidParameterError
    from ..robot.model import Robot
    from ..validation import choice

    choice(kind, ("ideal", "kinematic", "mujoco"), "plant")
    if not isinstance(robot, Robot):
        raise InvalidParameterError(
            f"robot must be a filtered_ik Robot (load_robot(...)), got {type(robot).__name__}"
        )
    if kind == "ideal":
        if not (options.get("noise") or options.get("latency")):
            return None
        kind = "kinematic"
    if kind == "kinematic":
        return KinematicPlant(robot, dt, **options)  # type: ignore[arg-type]
    from .mujoco import MujocoPlant

    return MujocoPlant(robot, dt, **options)  # type: ignore[arg-type]
