"""The closed loop on a :class:`~filtered_ik.plant.base.Plant`: measure → control → apply, once per dt.

:func:`filtered_ik.sim.runner.simulate` delegates here when it is given a ``plant``; the log's
rows mean the same as without one (``q`` is the configuration the controller saw, i.e. the
measured one), and ``log.physics`` holds the plant's own record (true q, q̇, torque, tip).
"""

from __future__ import annotations

import numpy as np

from ..controllers.base import Controller
from ..errors import InvalidParameterError, NonFiniteError, ServoFaultError, UnstableServoError
from ..sim.log import SimulationError, SimulationInterrupted, SimulationLog
from .base import Plant, PlantTrace

_MAX_TRACE_BYTES = 4 << 30


def run_on_plant(
    log: SimulationLog,
    controller: Controller,
    plant: Plant,
    q0: np.ndarray,
    V: np.ndarray,
    Rd: np.ndarray | None,
    first_bad: int,
) -> SimulationLog:
    """Fill ``log`` (allocated by ``simulate``; ``log.p_des`` holds the targets) by running
    ``controller`` (already reset at ``q0``) on ``plant``; ``V`` are the desired task velocities,
    ``Rd`` the desired orientations (pose tasks), ``first_bad`` the first non-finite target."""
    steps, n = log.q.shape
    if steps * (8 * (3 * n + 12 + n) + 1) > _MAX_TRACE_BYTES:
        raise InvalidParameterError(
            f"{steps} steps of plant trace would need more than {_MAX_TRACE_BYTES >> 30} GiB; shorten the run"
        )
    if abs(plant.dt - controller.dt) > 1e-15 * controller.dt or plant.robot is not controller.robot:
        raise InvalidParameterError(
            f"the plant was built for dt = {plant.dt:g} s on '{plant.robot.name}'; the controller runs "
            f"dt = {controller.dt:g} s on '{controller.robot.name}': build the plant with the controller's "
            "robot and dt"
        )
    plant.reset(q0, steps)
    log.meta["plant"] = plant.settings()
    P = log.p_des
    tick, record, measure, apply = controller.tick, log.record, plant.measure, plant.apply
    pose = Rd is not None
    dt = controller.dt
    stop = min(steps, first_bad)
    k = 0
    try:
        for k in range(stop):
            q = measure()
            r = tick(q, P[k], Rd[k] if pose else None, V[k])  # type: ignore[index]
            record(k, q, r)
            apply(r.u)
        else:
            k = stop
    except KeyboardInterrupt:
        raise SimulationInterrupted(_partial(log, plant, k, f"interrupted at t = {k * dt:.3f} s", P, Rd)) from None
    except (NonFiniteError, UnstableServoError, ServoFaultError) as exc:
        # the failing tick k was logged up to the plant step; keep rows < k (the plant's trace too)
        why = exc.stop_reason if isinstance(exc, ServoFaultError) else f"stopped at t = {k * dt:.3f} s: {exc}"
        part = _partial(log, plant, k, why, P, Rd)
        raise SimulationError(part.stop_reason, part) from None
    if first_bad < steps:
        reason = (
            f"the trajectory gave a non-finite target at t = {first_bad * dt:.6g} s "
            f"(step {first_bad}); the run stopped there"
        )
        part = _partial(log, plant, first_bad, reason, P, Rd)
        raise SimulationError(part.stop_reason, part)
    log.physics = _finish(plant, steps, P, Rd)
    return log


def _finish(plant: Plant, steps: int, P: np.ndarray, Rd: np.ndarray | None) -> PlantTrace:
    trace = plant.finish(steps)
    trace.error[:] = np.linalg.norm(P[:steps] - trace.tip, axis=1)
    if Rd is not None:
        trace.rot_error[:] = rotation_angle(Rd[:steps], trace.tip_rotation)
    return trace


def _partial(
    log: SimulationLog, plant: Plant, steps: int, reason: str, P: np.ndarray, Rd: np.ndarray | None
) -> SimulationLog:
    log.partial = True
    log.stop_reason = reason
    log.physics = _finish(plant, steps, P, Rd)
    return log.truncated(steps)


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle of Raᵀ Rb for stacks (N, 3, 3) of rotations [rad], accurate near 0 and π/2."""
    R = np.einsum("kji,kjl->kil", Ra, Rb)
    cos = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    return np.arctan2(0.5 * np.linalg.norm(vee, axis=1), cos)
