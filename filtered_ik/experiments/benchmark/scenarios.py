"""Named, parameterised benchmark scenarios: a target path through, to or beyond a singularity.

A scenario id is ``ARM:KIND`` (``ARM`` a bundled arm name or a URDF path). Kinds:

* ``paper-2``: the paper's trajectory II (Zebra-ZERO only): the shoulder singularity.
* ``wrist-pass``, ``elbow-pass``, ``shoulder-pass`` (UR arms; ``shoulder-pass`` UR5 only):
  the pose sweeps ±``amplitude`` (m, rad) along the twist the arm loses at the singular
  configuration, ``T(t) = exp(−a cos(ωt) ξ) T_s``: it starts off the singularity, passes
  through it and (for the elbow, whose lost direction points out of the workspace) beyond.
* ``approach``: the target moves (minimum jerk) to a singular pose, stays there, and leaves
  (Zebra-ZERO: tip on the base axis; UR arms: the wrist singularity).
* ``stretch``: reach to 10% beyond full stretch and back (any arm; the package's
  :func:`~filtered_ik.trajectories.scenarios.singular` trajectory for non-UR arms).
* ``out-of-reach``: the target moves horizontally away from the base by ``overshoot`` × the
  horizontal tip distance, beyond the reach, stays, and comes back (any arm).

**Families** (many paths per scenario): with a ``seed`` parameter (``build(id, None,
(("seed", k),))``) the kinds ``wrist-pass`` (UR arms), ``stretch`` and ``out-of-reach`` draw
their path from a seeded generator instead of the hand-picked one: a random start (joints
perturbed by up to ±0.3 rad around the hand-picked configuration), direction (the lost twist
tilted by up to 30 %, or the horizontal reach direction turned by up to ±45°), speed (period
or move time ×0.6–1.5) and beyond-reach depth (stretch: 2–20 % beyond the reach; out of reach:
overshoot 0.3–1.5); :func:`family` lists the ids of a family. The same seed gives the same
path on every machine (``numpy.random.default_rng`` seeded from the id and the seed).

Reachability (which ticks count for the error metrics) is decided by an oracle, not by the
scenario's author: a target is reachable when a warm-started Levenberg–Marquardt IK
(no joint limits, as the controllers run without them) brings the tip within 1 mm (and
0.01 rad for pose tasks) of it; the oracle is sampled every 20 ms (see :func:`reachable_mask`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from ...errors import InvalidParameterError
from ...robot.bundled import load_robot
from ...robot.model import Robot
from ...trajectories.base import ArrayLike, Trajectory, WithOrientation, min_jerk, paper_trajectory
from ...trajectories.scenarios import TwistSweep, reach_geometry, singular

#: Sampling period of the reachability oracle [s].
ORACLE_PERIOD = 0.02
#: Residual below which the oracle calls a target reachable [m], [rad].
ORACLE_TOLERANCE = (1e-3, 1e-2)

#: The UR5 shoulder singularity (wrist_3 origin in the plane of the first two joint axes), found
#: by minimising σ_min(J) over (q₂, q₃) with q₄ = −q₂ − q₃ − π/2 and q₅ = −π/2 (Nelder–Mead).
_Q2, _Q3 = -2.806944318608517, 2.134155276855321
UR5_SHOULDER = (0.0, _Q2, _Q3, -_Q2 - _Q3 - math.pi / 2, -math.pi / 2, 0.0)


@dataclass(frozen=True)
class Scenario:
    """A built scenario.

    Attributes:
        id: ``ARM:KIND``.
        robot: The arm.
        task: ``"position"`` or ``"pose"``.
        trajectory: Target path (with orientation for pose tasks).
        q0: Start configuration [rad].
        duration: Simulated time [s].
        settle: Initial time excluded from the error metrics [s] (start-up transient).
        oracle_t: Times of the reachability oracle samples [s].
        oracle_reachable: Whether the target was reachable at each oracle sample.
        description: One line.
    """

    id: str
    robot: Robot
    task: str
    trajectory: Trajectory
    q0: np.ndarray
    duration: float
    settle: float
    oracle_t: np.ndarray
    oracle_reachable: np.ndarray
    description: str

    def reachable(self, t: np.ndarray) -> np.ndarray:
        """Reachability at times ``t`` [s] (each tick takes the latest oracle sample)."""
        idx = np.clip(np.searchsorted(self.oracle_t, t, side="right") - 1, 0, self.oracle_t.size - 1)
        return self.oracle_reachable[idx]


class TimeShift(Trajectory):
    """``base`` evaluated at t + ``shift`` [s]."""

    def __init__(self, base: Trajectory, shift: float, duration: float) -> None:
        self.base, self.shift, self.duration = base, float(shift), duration
        self.has_orientation = base.has_orientation

    def position(self, t: ArrayLike) -> np.ndarray:
        return self.base.position(np.asarray(t, float) + self.shift)

    def velocity(self, t: ArrayLike) -> np.ndarray:
        return self.base.velocity(np.asarray(t, float) + self.shift)

    def orientation(self, t: ArrayLike) -> np.ndarray:
        return self.base.orientation(np.asarray(t, float) + self.shift)

    def angular_velocity(self, t: ArrayLike) -> np.ndarray:
        return self.base.angular_velocity(np.asarray(t, float) + self.shift)


class ThereAndBack(Trajectory):
    """Hold pose A for ``hold`` [s], move (minimum jerk, ``move`` [s]) to pose B, hold B for
    ``stay`` [s], move back to A, hold A. Orientation on the SO(3) geodesic A → B."""

    has_orientation = True

    def __init__(
        self, pa: np.ndarray, Ra: np.ndarray, pb: np.ndarray, Rb: np.ndarray, hold: float, move: float, stay: float
    ) -> None:
        self.pa, self.pb, self.Ra = np.array(pa, float), np.array(pb, float), np.array(Ra, float)
        self.xi = pin.log3(self.Ra.T @ np.asarray(Rb, float))
        self.hold, self.move, self.stay = hold, move, stay
        self.total = 2 * hold + 2 * move + stay  # [s]
        self.duration = self.total

    def _s(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, bool]:
        ts = np.atleast_1d(np.asarray(t, float))
        s1, d1 = min_jerk((ts - self.hold) / self.move)
        s2, d2 = min_jerk((ts - self.hold - self.move - self.stay) / self.move)
        return s1 - s2, (d1 - d2) / self.move, np.ndim(t) == 0

    def position(self, t: ArrayLike) -> np.ndarray:
        s, _, scalar = self._s(t)
        p = self.pa + s[:, None] * (self.pb - self.pa)
        return p[0] if scalar else p

    def velocity(self, t: ArrayLike) -> np.ndarray:
        _, sd, scalar = self._s(t)
        v = sd[:, None] * (self.pb - self.pa)
        return v[0] if scalar else v

    def orientation(self, t: ArrayLike) -> np.ndarray:
        s, _, scalar = self._s(t)
        R = np.array([self.Ra @ pin.exp3(si * self.xi) for si in s])
        return R[0] if scalar else R

    def angular_velocity(self, t: ArrayLike) -> np.ndarray:
        _, sd, scalar = self._s(t)
        w = sd[:, None] * (self.Ra @ self.xi)
        return w[0] if scalar else w


# -- inverse kinematics (for start configurations and the reachability oracle) --------------------
def solve_ik(
    robot: Robot, task: str, q_seed: np.ndarray, p: np.ndarray, R: np.ndarray | None, iterations: int = 200
) -> tuple[np.ndarray, float, float]:
    """Levenberg–Marquardt IK without joint limits: (q, position residual [m], angle residual [rad])."""
    data = robot.create_data()
    q = np.array(q_seed, float)
    mu = 1e-4
    for _ in range(iterations):
        J = robot.frame_jacobian(data, q)
        T = data.oMf[robot.tip_frame_id]
        e = p - T.translation
        if task == "pose" and R is not None:
            e = np.concatenate([e, pin.log3(R @ T.rotation.T)])
        else:
            J = J[:3]
        cost = float(e @ e)
        if math.sqrt(cost) < 1e-10:
            break
        dq = J.T @ np.linalg.solve(J @ J.T + mu * np.eye(J.shape[0]), e)
        trial = q + dq
        robot.frame_jacobian(data, trial)
        T2 = data.oMf[robot.tip_frame_id]
        e2 = p - T2.translation
        if task == "pose" and R is not None:
            e2 = np.concatenate([e2, pin.log3(R @ T2.rotation.T)])
        if float(e2 @ e2) < cost:
            q, mu = trial, max(mu / 3.0, 1e-9)
        else:
            mu = min(mu * 4.0, 1e3)
    T = robot.pose(q)
    ep = float(np.linalg.norm(p - T.translation))
    er = float(np.linalg.norm(pin.log3(R @ T.rotation.T))) if (task == "pose" and R is not None) else 0.0
    return q, ep, er


def reachable_mask(
    robot: Robot, task: str, trajectory: Trajectory, q0: np.ndarray, duration: float
) -> tuple[np.ndarray, np.ndarray]:
    """(times, reachable) of the oracle (see the module doc), warm-started along the path."""
    t = np.arange(0.0, duration + 1e-12, ORACLE_PERIOD)
    P = np.asarray(trajectory.position(t), float)
    Rs = np.asarray(trajectory.orientation(t), float) if task == "pose" else None
    ok = np.zeros(t.size, dtype=bool)
    q = np.array(q0, float)
    for k in range(t.size):
        qk, ep, er = solve_ik(robot, task, q, P[k], None if Rs is None else Rs[k], iterations=60)
        ok[k] = ep <= ORACLE_TOLERANCE[0] and er <= ORACLE_TOLERANCE[1]
        if ok[k]:
            q = qk  # warm start only from solutions (an unreachable target drags q to a stretch)
    return t, ok


# -- the kinds ------------------------------------------------------------------------------------
def _lost_twist(robot: Robot, q_s: np.ndarray, task: str) -> tuple[pin.SE3, np.ndarray]:
    data = robot.create_data()
    J = robot.frame_jacobian(data, q_s)
    T = pin.SE3(data.oMf[robot.tip_frame_id])
    J = J if task == "pose" else J[:3]
    U, _, _ = np.linalg.svd(J)
    xi = U[:, -1] if task == "pose" else np.concatenate([U[:, -1], np.zeros(3)])
    return T, xi


def _pass(
    robot: Robot,
    task: str,
    q_s: np.ndarray,
    seed: np.ndarray,
    what: str,
    amplitude: float,
    period: float,
    cycles: float,
    tilt: np.ndarray | None = None,
) -> tuple[Trajectory, np.ndarray, float, str]:
    T, xi = _lost_twist(robot, q_s, task)
    if tilt is not None:  # a family path: the lost twist tilted (it still passes through T_s)
        xi = xi + tilt - (tilt @ xi) * xi
        xi = xi / np.linalg.norm(xi)
    omega = 2 * math.pi / period
    duration = cycles * period
    best: tuple[float, Trajectory, np.ndarray] | None = None
    traj: Trajectory
    for sign in (1.0, -1.0):  # start on the side of the lost twist that the arm can reach
        sweep: Trajectory = TwistSweep(
            T.translation, T.rotation, sign * xi, amplitude, omega, duration + period / 4, label=what
        )
        traj = TimeShift(sweep, -period / 4, duration)  # s(t) = −a cos(ωt): start at −a
        q0, ep, er = solve_ik(robot, task, seed, traj.position(0.0), traj.orientation(0.0))
        if best is None or ep + er < best[0]:
            best = (ep + er, traj, q0)
    assert best is not None
    _, traj, q0 = best
    desc = f"{what} singularity: pose sweep ±{amplitude:g} along the lost twist, period {period:g} s"
    return traj, q0, duration, desc


def _rng(robot: Robot, kind: str, p: dict[str, float]) -> np.random.Generator | None:
    """The seeded generator of a family path, or None for the hand-picked path."""
    if "seed" not in p:
        return None
    import zlib

    return np.random.default_rng([zlib.crc32(f"{robot.name}:{kind}".encode()), int(p["seed"])])


def _perturbed(robot: Robot, q: np.ndarray, rng: np.random.Generator, keep: tuple[int, ...] = ()) -> np.ndarray:
    """q with every joint not in ``keep`` moved by U(−0.3, 0.3) rad, inside the URDF limits."""
    out = np.array(q, float)
    for i in range(out.size):
        if i not in keep:
            out[i] += rng.uniform(-0.3, 0.3)
    return np.clip(out, robot.lower, robot.upper)


def _ur_check(robot: Robot, kind: str) -> None:
    if robot.name not in ("ur5", "ur10") or (kind == "shoulder-pass" and robot.name != "ur5"):
        arms = "ur5" if kind == "shoulder-pass" else "ur5 and ur10"
        raise InvalidParameterError(f"scenario kind '{kind}' is defined for {arms}, not '{robot.name}'")


def _kind_paper2(robot: Robot, p: dict[str, float]) -> tuple[str, Trajectory, np.ndarray, float, float, str]:
    if robot.name != "zebra_zero":
        raise InvalidParameterError(f"scenario kind 'paper-2' is defined for zebra_zero only, not '{robot.name}'")
    sc = singular(robot, "position")
    return "position", paper_trajectory(2), sc.q0, p.get("duration", 10.0), 2.0, sc.description


def _kind_pass(
    joint: str,
) -> Callable[[Robot, dict[str, float]], tuple[str, Trajectory, np.ndarray, float, float, str]]:
    def build(robot: Robot, p: dict[str, float]) -> tuple[str, Trajectory, np.ndarray, float, float, str]:
        _ur_check(robot, f"{joint}-pass")
        home = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
        if joint == "wrist":
            q_s = home.copy()
            q_s[4] = 0.0
            seed = home.copy()
            seed[4] = -0.3
        elif joint == "elbow":
            q_s = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, -math.pi / 2, 0.0])
            seed = q_s.copy()
            seed[2] = 0.3
        else:
            q_s = np.array(UR5_SHOULDER)
            seed = q_s + np.array([0.0, 0.1, -0.1, 0.0, 0.0, 0.0])
        task = "position" if joint == "elbow" else "pose"  # the elbow's lost direction is radial
        amplitude, period, cycles = p.get("amplitude", 0.05), p.get("period", 4.0), p.get("cycles", 1.5)
        tilt = None
        rng = _rng(robot, f"{joint}-pass", p) if joint == "wrist" else None
        if rng is not None:  # a family path: start, direction, speed and depth drawn
            singular_joint = 4
            q_s = _perturbed(robot, q_s, rng, keep=(singular_joint,))
            seed = q_s.copy()
            seed[singular_joint] = -0.3
            m = 6 if task == "pose" else 3
            tilt = 0.3 * rng.uniform(-1.0, 1.0) * _unit(rng.standard_normal(m))
            amplitude *= rng.uniform(0.6, 1.5)
            period *= rng.uniform(0.6, 1.5)
        traj, q0, duration, desc = _pass(robot, task, q_s, seed, joint, amplitude, period, cycles, tilt)
        return task, traj, q0, duration, 0.0, desc

    return build


def _kind_approach(robot: Robot, p: dict[str, float]) -> tuple[str, Trajectory, np.ndarray, float, float, str]:
    if robot.name == "zebra_zero":
        task, q0 = "position", np.array(robot.default_q0)
        q_s, _, _ = solve_ik(robot, "position", np.array([0.0, 1.2, -2.2]), np.array([0.0, 0.0, 0.30]), None)
        what = "shoulder singular point (tip on the base axis)"
    elif robot.name in ("ur5", "ur10"):
        task = "pose"
        q0 = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2 + 0.6, 0.0])
        q_s = q0.copy()
        q_s[4] = 0.0
        what = "wrist-singular pose (wrist_2 = 0)"
    else:
        raise InvalidParameterError(
            f"scenario kind 'approach' is defined for zebra_zero and UR arms, not '{robot.name}'"
        )
    A, B = robot.pose(q0), robot.pose(q_s)
    traj = ThereAndBack(
        A.translation,
        A.rotation,
        B.translation,
        B.rotation,
        p.get("hold", 0.5),
        p.get("move", 3.0),
        p.get("stay", 2.0),
    )
    return task, traj, q0, traj.total, 0.0, f"approach the {what}, stay, leave"


def _unit(x: np.ndarray) -> np.ndarray:
    return x / max(float(np.linalg.norm(x)), 1e-12)


def _turned(d: np.ndarray, angle: float) -> np.ndarray:
    """Horizontal direction d turned about z by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], 0.0])


def _horizontal_from_base(robot: Robot, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q0))
    base = data.oMi[1].translation.copy()
    tip = data.oMf[robot.tip_frame_id].translation.copy()
    d = tip - base
    d[2] = 0.0
    r = float(np.linalg.norm(d))
    return tip, (d / r if r > 1e-6 else np.array([1.0, 0.0, 0.0])), r


def _kind_stretch(robot: Robot, p: dict[str, float]) -> tuple[str, Trajectory, np.ndarray, float, float, str]:
    if robot.name == "zebra_zero":  # singular() gives the Zebra its paper trajectory instead
        raise InvalidParameterError("scenario kind 'stretch' is not defined for zebra_zero; use out-of-reach")
    rng = _rng(robot, "stretch", p)
    if rng is not None:
        return _family_stretch(robot, p, rng)
    sc = singular(robot, "position")
    traj, q0 = sc.trajectory, sc.q0
    R0 = robot.pose(q0).rotation.copy()
    return "position", WithOrientation(traj, R0), q0, p.get("duration", 10.0), 0.0, sc.description


def _family_stretch(
    robot: Robot, p: dict[str, float], rng: np.random.Generator
) -> tuple[str, Trajectory, np.ndarray, float, float, str]:
    """A seeded stretch: from a perturbed start, out along a turned horizontal direction to
    2–20 % beyond the reach and back (cosine, one period of 6–15 s)."""
    from ...trajectories.base import Harmonic

    q0 = _perturbed(robot, robot.default_q0, rng)
    shoulder, tip, reach = reach_geometry(robot, q0)
    radial = tip - shoulder
    radial[2] = 0.0
    d = _turned(_unit(radial), rng.uniform(-math.pi / 4, math.pi / 4))
    depth = rng.uniform(1.02, 1.2) * reach
    w = tip - shoulder  # |w + a d| = depth: the positive root
    b, c = float(w @ d), float(w @ w) - depth**2
    amp = -b + math.sqrt(max(b * b - c, 0.0))
    period = rng.uniform(6.0, 15.0)
    traj = Harmonic(
        tip + 0.5 * amp * d, -0.5 * amp * d, (0, 0, 0), 2 * math.pi / period, label="stretch", duration=period
    )
    desc = f"seeded stretch: {depth / reach:.2f} × reach along a turned direction, period {period:.1f} s"
    R0 = robot.pose(q0).rotation.copy()
    return "position", WithOrientation(traj, R0), q0, p.get("duration", period), 0.0, desc


def _kind_out_of_reach(robot: Robot, p: dict[str, float]) -> tuple[str, Trajectory, np.ndarray, float, float, str]:
    q0 = np.array(robot.default_q0)
    rng = _rng(robot, "out-of-reach", p)
    overshoot, move = p.get("overshoot", 1.0), p.get("move", 1.5)
    if rng is not None:
        q0 = _perturbed(robot, q0, rng)
    tip, d, r = _horizontal_from_base(robot, q0)
    if rng is not None:
        d = _turned(d, rng.uniform(-math.pi / 4, math.pi / 4))
        overshoot, move = rng.uniform(0.3, 1.5), move * rng.uniform(0.6, 1.5)
    far = tip + overshoot * max(r, 0.1) * d
    R0 = robot.pose(q0).rotation
    traj = ThereAndBack(tip, R0, far, R0, p.get("hold", 0.5), move, p.get("stay", 1.5))
    desc = f"target {np.linalg.norm(far - tip):.2f} m further out from the base (beyond reach), stay, come back"
    return "position", traj, q0, traj.total, 0.0, desc


KINDS: dict[str, Callable[[Robot, dict[str, float]], tuple[str, Trajectory, np.ndarray, float, float, str]]] = {
    "paper-2": _kind_paper2,
    "wrist-pass": _kind_pass("wrist"),
    "elbow-pass": _kind_pass("elbow"),
    "shoulder-pass": _kind_pass("shoulder"),
    "approach": _kind_approach,
    "stretch": _kind_stretch,
    "out-of-reach": _kind_out_of_reach,
}

#: The default suite's scenarios.
DEFAULT_SCENARIOS: tuple[str, ...] = (
    "zebra_zero:paper-2",
    "zebra_zero:approach",
    "ur5:wrist-pass",
    "ur5:elbow-pass",
    "ur5:shoulder-pass",
    "ur5:approach",
    "panda:stretch",
    "kinova:stretch",
    "panda:out-of-reach",
)


#: The kinds with seeded families (``seed`` parameter), and the families the suite's family
#: sweep runs by default.
FAMILY_KINDS = ("wrist-pass", "stretch", "out-of-reach")
DEFAULT_FAMILIES: tuple[str, ...] = ("ur5:wrist-pass", "panda:stretch", "kinova:stretch", "panda:out-of-reach")


def family(
    scenario_id: str, paths: int = 30, first_seed: int = 0
) -> list[tuple[str, tuple[tuple[str, float], ...]]]:
    """The ``paths`` members of the family of ``scenario_id``: (id, params with the seed)."""
    _, kind = parse_id(scenario_id)
    if kind not in FAMILY_KINDS:
        raise InvalidParameterError(
            f"scenario kind '{kind}' has no seeded family; families: {', '.join(FAMILY_KINDS)}"
        )
    if isinstance(paths, bool) or not isinstance(paths, int) or paths < 1:
        raise InvalidParameterError(f"a family needs paths >= 1, got {paths!r}")
    return [(scenario_id, (("seed", float(first_seed + k)),)) for k in range(paths)]


def parse_id(scenario_id: str) -> tuple[str, str]:
    """``ARM:KIND`` → (arm, kind), checking the kind; the arm may itself contain ':' (paths)."""
    arm, sep, kind = scenario_id.rpartition(":")
    if not sep or not arm:
        raise InvalidParameterError(f"scenario '{scenario_id}' must be ARM:KIND, e.g. ur5:wrist-pass")
    if kind not in KINDS:
        raise InvalidParameterError(
            f"unknown scenario kind '{kind}' in '{scenario_id}'. Valid: {', '.join(KINDS)}"
        )
    return arm, kind


def check(scenario_id: str, params: tuple[tuple[str, float], ...] = ()) -> None:
    """Refuse a scenario that :func:`build` would refuse (unknown arm or kind, a kind the arm
    has no such singularity for, bad parameters), cheaply: the arm is loaded and the target
    path built, but the reachability oracle is not run. A sweep checks every scenario with this
    before its first run, so a typo in the last one does not cost the others' results."""
    arm, kind = parse_id(scenario_id)
    robot = load_robot(arm)
    KINDS[kind](robot, dict(params))


@lru_cache(maxsize=512)
def build(scenario_id: str, task: str | None = None, params: tuple[tuple[str, float], ...] = ()) -> Scenario:
    """Build scenario ``ARM:KIND`` (cached per process). ``task`` overrides the kind's task
    (``"position"`` or ``"pose"``); ``params`` override the kind's parameters (amplitude [m/rad],
    period [s], cycles, duration [s], hold [s], move [s], stay [s], overshoot [1]; ``seed``: a
    family path of the kinds in :data:`FAMILY_KINDS`; ``reseed``: not used by the path, it only
    changes the run's noise seed, for re-seeding)."""
    arm, kind = parse_id(scenario_id)
    robot = load_robot(arm)
    p = {k: v for k, v in params if k != "reseed"}
    if "seed" in p and kind not in FAMILY_KINDS:
        raise InvalidParameterError(
            f"scenario kind '{kind}' has no seeded family; families: {', '.join(FAMILY_KINDS)}"
        )
    own_task, traj, q0, duration, settle, desc = KINDS[kind](robot, p)
    task = own_task if task is None else task
    if task not in ("position", "pose"):
        raise InvalidParameterError(f"task must be position or pose, got '{task}'")
    if task == "pose" and not traj.has_orientation:
        traj = WithOrientation(traj, robot.pose(q0).rotation.copy())
    q0 = robot.check_configuration(q0, what=f"q0 of {scenario_id}", check_limits=False)
    oracle_t, ok = reachable_mask(robot, task, traj, q0, duration)
    return Scenario(scenario_id, robot, task, traj, q0, duration, settle, oracle_t, ok, desc)
