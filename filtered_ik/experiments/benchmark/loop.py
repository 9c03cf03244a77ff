"""The benchmark's closed loop: q̇ = u (Eq. 3) with measurement noise and a command delay.

Each tick k (t_k = k·dt) the controller sees the measured configuration
q̃_k = q_k + n_k, n_k ~ N(0, σ_q² I) drawn from a seeded ``numpy.random.Generator``, and its
command is applied ``delay`` ticks later (zeros until the first one arrives):
q_{k+1} = q_k + dt·u_{k−delay}. Errors are measured at the true q_k. The controller is driven
through its public API only: ``reset``, then ``step_unchecked`` (the tick :func:`simulate` uses,
without input validation) where it exists, else ``step``.

With a ``plant`` (:class:`~filtered_ik.plant.base.Plant`, e.g. the MuJoCo physics plant) the
plant moves the arm instead of q_{k+1} = q_k + dt·u: the controller sees ``plant.measure()``
(the plant's own sensor noise and latency apply; ``noise`` and ``delay`` must be 0), the
errors are measured at the plant's true configuration, and ``Trace.u`` is the command given.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...controllers.base import Controller
from ...errors import FilteredIKError, InvalidParameterError, ServoFaultError
from ...plant.base import Plant, PlantTrace
from .scenarios import Scenario

#: A run whose |q| exceeds this [rad] is stopped as diverged.
DIVERGED = 1e3


@dataclass
class Trace:
    """What a run did, tick by tick (N ticks; fewer when it stopped early).

    Attributes:
        t: Time (N,) [s].
        q: True configuration (N, n) [rad].
        u: Command applied over [t_k, t_k + dt] (N, n) [rad/s] (after the delay).
        error: True tip position error ‖p_d − p‖ (N,) [m].
        rot_error: True orientation error angle (N,) [rad] (zeros for position tasks).
        step_s: Wall time of each ``controller.step`` call (N,) [s].
        stop_reason: Empty when the run completed; ``"fault: <cause> on joint <name> at t = … s"``
            when a plant's safety stop ended it.
        physics: The plant's own record (measured q̇, torque ...) when run on a plant.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    error: np.ndarray
    rot_error: np.ndarray
    step_s: np.ndarray
    stop_reason: str = ""
    physics: PlantTrace | None = None


def run_loop(
    controller: Controller,
    scenario: Scenario,
    noise: float = 0.0,
    delay: int = 0,
    seed: int = 0,
    plant: Plant | None = None,
) -> Trace:
    """Run ``controller`` on ``scenario`` (see the module doc); noise σ_q [rad], delay [ticks],
    or a ``plant`` that moves the arm (and brings its own noise and latency)."""
    if plant is not None and (noise or delay):
        raise InvalidParameterError("with a plant, give noise and latency to the plant, not to run_loop")
    robot = scenario.robot
    dt = controller.dt
    steps = round(scenario.duration / dt) + 1
    t = np.arange(steps) * dt
    traj = scenario.trajectory
    pose = controller.m == 6
    P = np.asarray(traj.position(t), float)
    V = np.asarray(traj.velocity(t), float)
    if pose:
        Rd = np.asarray(traj.orientation(t), float)
        V = np.hstack([V, np.asarray(traj.angular_velocity(t), float)])
        T = np.zeros((steps, 4, 4))  # homogeneous targets for the validated step()
        T[:, :3, :3] = Rd
        T[:, :3, 3] = P
        T[:, 3, 3] = 1.0
    n = robot.dof
    Q, U = np.zeros((steps, n)), np.zeros((steps, n))
    E, RE, S = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    rng = np.random.default_rng(seed)
    pending: deque[np.ndarray] = deque(np.zeros(n) for _ in range(delay))
    model, data = robot.model, robot.create_data()
    fid = robot.tip_frame_id
    # simulate()'s unvalidated tick where the controller has it (targets here are finite and shaped)
    fast = getattr(controller, "step_unchecked", None)
    q = np.array(scenario.q0, float)
    controller.reset(q)
    if plant is not None:
        plant.reset(q, steps)
    clock = time.perf_counter
    stop = ""
    k = 0
    try:
        for k in range(steps):
            if plant is not None:
                q = plant.true_q().copy()
                q_meas = plant.measure()
            else:
                q_meas = q + noise * rng.standard_normal(n) if noise > 0.0 else q
            Q[k] = q
            t0 = clock()
            if fast is not None:
                u = fast(q_meas, P[k], Rd[k] if pose else None, V[k])
            else:
                u = controller.step(q_meas, T[k] if pose else P[k], V[k])
            S[k] = clock() - t0
            pin.forwardKinematics(model, data, robot.to_pinocchio(q))  # errors at the true q
            M = pin.updateFramePlacement(model, data, fid)
            ex, ey, ez = (P[k] - M.translation).tolist()
            E[k] = math.sqrt(ex * ex + ey * ey + ez * ez)
            if pose:
                RE[k] = float(np.linalg.norm(pin.log3(Rd[k] @ M.rotation.T)))
            if delay:
                pending.append(u.copy())
                u = pending.popleft()
            U[k] = u
            if plant is not None:
                plant.apply(u)
                q = plant.true_q()
            else:
                q = q + dt * u
            if not math.isfinite(float(q @ q)) or float(np.abs(q).max()) > DIVERGED:
                stop = f"diverged at t = {t[k]:.3f} s (|q| > {DIVERGED:g} rad)"
                k += 1
                break
        else:
            k = steps
    except ServoFaultError as exc:
        stop = exc.stop_reason
    except FilteredIKError as exc:
        stop = f"stopped at t = {t[k]:.3f} s: {exc}"
    physics = None
    if plant is not None:
        try:
            physics = plant.finish(k)
        except FilteredIKError:  # a diverged simulation: no trustworthy plant record
            physics = None
    return Trace(t[:k], Q[:k], U[:k], E[:k], RE[:k], S[:k], stop, physics)
