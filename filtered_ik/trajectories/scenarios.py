"""Named trajectories for any arm, placed relative to the tip at q0, and each arm's singular one.

* ``circle``: radius r [m] in the plane normal to ``normal``, starting at the tip (centre at
  the tip minus r along the in-plane axis closest to world x), one turn per ``period`` [s].
* ``line``: from the tip to ``end`` [m] (default tip + 0.1 m along x), minimum-jerk in 5 s.
* ``singular``: a trajectory through a known singularity of the arm (see :func:`singular`).
* ``paper-1``…``paper-3``: the paper's trajectories (absolute, for the Zebra-ZERO).
* a ``.csv``/``.json`` path: timed waypoints (:mod:`filtered_ik.trajectories.waypoints`).

For pose tasks, trajectories without their own orientation hold the tip's orientation at q0.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameterError
from ..robot.bundled import PAPER_Q0, bundled_arm_of
from ..robot.model import Robot
from ..validation import as_finite_vector, unknown_name_message
from .base import Harmonic, Line, Trajectory, circle, paper_trajectory

TRAJECTORY_NAMES = ("paper-1", "paper-2", "paper-3", "circle", "line", "singular")


@dataclass(frozen=True)
class SingularScenario:
    """A trajectory through a singularity of an arm, with the start configuration it is meant
    for. ``description`` says which singularity."""

    trajectory: Trajectory
    q0: np.ndarray
    description: str


class TwistSweep(Trajectory):
    """T(t) = exp(a sin(ωt) ξ) applied to the pose (p_s, R_s): a sweep along the twist ξ =
    [v; ω] (world axes) through (p_s, R_s), fastest at the crossings t = kπ/ω."""

    has_orientation = True

    def __init__(
        self,
        p_s: np.ndarray,
        R_s: np.ndarray,
        xi: np.ndarray,
        amplitude: float,
        omega: float,
        duration: float,
        label: str = "sweep",
    ) -> None:
        self.p_s, self.R_s, self.xi = np.array(p_s), np.array(R_s), np.array(xi)
        self.amplitude, self.omega, self.duration, self.label = amplitude, omega, duration, label

    def _s(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        ts = np.atleast_1d(np.asarray(t, float))
        return (
            self.amplitude * np.sin(self.omega * ts),
            self.amplitude * self.omega * np.cos(self.omega * ts),
            np.ndim(t) == 0,
        )

    def position(self, t: float | np.ndarray) -> np.ndarray:
        s, _, scalar = self._s(t)
        p = self.p_s + s[:, None] * self.xi[:3]
        return p[0] if scalar else p

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        _, sd, scalar = self._s(t)
        v = sd[:, None] * self.xi[:3]
        return v[0] if scalar else v

    def orientation(self, t: float | np.ndarray) -> np.ndarray:
        s, _, scalar = self._s(t)
        R = np.array([pin.exp3(si * self.xi[3:]) @ self.R_s for si in s])
        return R[0] if scalar else R

    def angular_velocity(self, t: float | np.ndarray) -> np.ndarray:
        _, sd, scalar = self._s(t)
        w = sd[:, None] * self.xi[3:]
        return w[0] if scalar else w


def reach_geometry(robot: Robot, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(shoulder, tip, reach) at ``q0``: the origin of the second joint (of the first on a
    one-joint arm) [m], the tip position [m], and the reach, the summed lengths of the chain of
    joint origins from the shoulder to the tip [m] (the tip's distance from the shoulder at
    full stretch)."""
    data = robot.create_data()
    pin.forwardKinematics(robot.model, data, robot.to_pinocchio(q0))
    pin.updateFramePlacements(robot.model, data)
    origins = [data.oMi[j].translation.copy() for j in range(1, robot.model.njoints)]
    tip = data.oMf[robot.tip_frame_id].translation.copy()
    shoulder = origins[1] if len(origins) > 1 else origins[0]
    chain = [*origins[1:], tip]
    return shoulder, tip, sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(chain))


def _stretch(robot: Robot, q0: np.ndarray) -> SingularScenario:
    """Reach out horizontally from the shoulder to 10% beyond the arm's reach and back, twice:
    the arm passes its full-stretch (workspace-boundary) singularity at every reach."""
    shoulder, tip, reach = reach_geometry(robot, q0)
    d = tip - shoulder
    d[2] = 0.0
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0, 0.0])
    amp = 1.1 * reach - float(np.linalg.norm(tip - shoulder))
    omega = 2 * math.pi / 10.0
    traj = Harmonic(tip + 0.5 * amp * d, -0.5 * amp * d, (0, 0, 0), omega, label="singular", duration=20.0)
    return SingularScenario(
        traj,
        q0,
        "reach out to full stretch (10% beyond reach) and back, twice in 20 s: the workspace-boundary singularity",
    )


def _wrist(robot: Robot, q_s: np.ndarray) -> SingularScenario:
    """Wrist singularity at ``q_s`` (e.g. a UR's wrist_2 = 0, which aligns the wrist_1 and
    wrist_3 axes). The pose sweeps along the lost twist direction of J at q_s (the task motion
    the arm cannot make there), ±0.05 (m, rad) at 0.5 Hz through the singular pose; the run
    starts beside it with the second-to-last joint at −0.3 rad."""
    data = robot.create_data()
    J = robot.frame_jacobian(data, q_s)
    T = data.oMf[robot.tip_frame_id]
    U, _, _ = np.linalg.svd(J)
    xi = U[:, -1]
    traj = TwistSweep(T.translation, T.rotation, xi, 0.05, 2 * math.pi * 0.5, 8.0, label="singular")
    q0 = q_s.copy()
    q0[-2] = -0.3
    return SingularScenario(traj, q0, "wrist singularity: pose sweep along the lost twist direction, 8 s")


def singular(robot: Robot, task: str = "pose") -> SingularScenario:
    """The arm's documented singular trajectory, from what its bundled entry
    (:class:`~filtered_ik.robot.bundled.BundledArm`, matched by name or URDF file) declares.

    * ``"paper-2"`` (the Zebra-ZERO): the paper's trajectory II (shoulder singularity, tip on
      the base z axis), from the paper's q0.
    * ``"wrist"`` (UR5, UR10): the wrist singularity for pose tasks; the stretch for position
      tasks.
    * ``"stretch"`` and any other URDF arm: full stretch, reaching 10% beyond reach.
    """
    arm = bundled_arm_of(robot)
    kind = arm.singularity if arm is not None else "stretch"
    if kind == "paper-2":
        return SingularScenario(
            paper_trajectory(2), PAPER_Q0.copy(), "the paper's trajectory II: through the shoulder singularity"
        )
    if kind == "wrist" and task == "pose" and arm is not None and arm.singular_q is not None:
        return _wrist(robot, np.array(arm.singular_q))
    return _stretch(robot, robot.default_q0)


def resolve_trajectory(
    name: str,
    robot: Robot,
    q0: np.ndarray,
    *,
    task: str = "position",
    explicit_q0: bool = False,
    radius: float = 0.1,
    period: float = 10.0,
    normal: Sequence[float] = (0.0, 0.0, 1.0),
    center: Sequence[float] | None = None,
    end: Sequence[float] | None = None,
) -> tuple[Trajectory, np.ndarray]:
    """A trajectory by name (see module doc) and the q0 to start it from.

    Args:
        name: ``circle``, ``line``, ``singular``, ``paper-1``…``paper-3`` or a waypoint file.
        robot: The arm; named trajectories are placed relative to its tip at ``q0``.
        q0: Start configuration [rad or m].
        task: ``position`` or ``pose`` (``singular`` depends on it).
        explicit_q0: ``q0`` was given by the user: ``singular`` keeps it instead of its own.
        radius: Circle radius [m].
        period: Circle period [s].
        normal: Circle plane normal (world axes).
        center: Circle centre [m]; default the tip minus one radius, so it starts at the tip.
        end: Line end point [m]; default the tip + 0.1 m along x.
    """
    q0 = robot.check_configuration(q0, what="q0")
    if name.lower().endswith((".csv", ".json")):
        from .waypoints import load_waypoints

        return load_waypoints(name), q0
    if name.startswith("paper-"):
        try:
            number = int(name.split("-", 1)[1])
        except ValueError:
            number = -1
        if number not in (1, 2, 3):
            raise InvalidParameterError(
                f"unknown trajectory '{name}'. Valid: {', '.join(TRAJECTORY_NAMES)}, or a .csv/.json waypoint file"
            )
        return paper_trajectory(number), q0
    tip = robot.pose(q0)
    if name == "circle":
        probe = circle((0, 0, 0), radius, normal=normal, period=period)
        c = (
            (tip.translation - np.asarray(probe.cos_amplitude))
            if center is None
            else as_finite_vector(center, 3, "center")
        )
        traj = circle(c, radius, normal=normal, period=period)
        return Harmonic(
            traj.offset, traj.cos_amplitude, traj.sin_amplitude, traj.omega, label="circle", duration=period
        ), q0
    if name == "line":
        e = tip.translation + np.array([0.1, 0.0, 0.0]) if end is None else as_finite_vector(end, 3, "end")
        return Line(tip.translation, e, 5.0), q0
    if name == "singular":
        sc = singular(robot, task)
        return sc.trajectory, (q0 if explicit_q0 else sc.q0)
    raise InvalidParameterError(
        f"{unknown_name_message('trajectory', name, TRAJECTORY_NAMES)}, or a .csv/.json waypoint file"
    )
