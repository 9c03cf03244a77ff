"""Closed-loop simulation of the kinematic plant q̇ = u (Eq. 3) at the controller's fixed dt."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.base import Controller
from ..errors import (
    FilteredIKError,
    InvalidParameterError,
    NonFiniteError,
    PlantError,
    ResourceLimitError,
    ServoFaultError,
)
from ..plant.base import Plant, PlantTrace
from ..plant.kinematic import KinematicPlant
from ..resources import memory_bound, size_text
from ..robot.model import Robot
from ..tasks import Task
from ..trajectories.base import Trajectory, WithOrientation
from ..validation import as_rotations, plain_data, positive
from .log import LOG_ARRAYS, SimulationError, SimulationInterrupted, SimulationLog
from .metrics import rotation_angle
from .plant_metrics import attach_required_torque

#: Most control ticks of one run (the run is streamed in chunks; the log may be decimated).
MAX_STEPS = 2_000_000_000
#: Ticks evaluated and simulated per chunk: the trajectory is sampled CHUNK_STEPS at a time,
#: so its arrays never grow with the run length.
CHUNK_STEPS = 20_000


def simulate(
    controller: Controller | Robot,
    trajectory: Trajectory | Controller,
    *args: Any,
    **kwargs: Any,
) -> SimulationLog:
    """Run ``controller`` on the plant q̇ = u, q_{k+1} = q_k + dt·u_k, tracking ``trajectory``.

    Call as ``simulate(controller, trajectory, q0=None, duration=None, meta=None)``; the
    older ``simulate(robot, controller, trajectory, ...)`` is accepted too (the robot must be
    the controller's).

    Args:
        controller: A controller; it is reset at q0 first. Its robot is the arm simulated.
        trajectory: Desired path. For pose tasks a position-only trajectory gets the tip's
            orientation at q0, held constant.
        q0: Start configuration [rad or m], default ``robot.default_q0``; must be inside limits.
        duration: Simulated time [s]; default the trajectory's own duration.
        meta: Extra JSON-safe metadata for the log (numpy scalars are converted).
        log_every: Log every ``log_every``-th tick (1: all). Every tick is simulated; the last
            tick is always logged.
        progress: Called as ``progress(ticks_done, ticks_total)`` after every chunk of
            :data:`CHUNK_STEPS` ticks.
        max_log_bytes: Refuse runs whose log would exceed this many bytes; default
            :data:`~filtered_ik.resources.MEMORY_FRACTION` of the memory available now.
        plant: What the commands drive (:mod:`filtered_ik.plant`): None for the ideal q̇ = u
            (Eq. 3, a :class:`~filtered_ik.plant.KinematicPlant` without a trace), or a
            kinematic plant with sensor noise and latency, or MuJoCo physics. The controller
            sees ``plant.measure()``; ``log.q`` is what it saw and ``log.physics`` the plant's
            own record (true q, q̇, torque, tip, true errors) when the plant keeps one.
        timing: Record each tick's controller time in ``log.step_s`` [s] (benchmarks).
        required_torque: On the ideal plant, also compute the joint torque the logged motion
            needs by inverse dynamics against the URDF's effort limits (one RNEA per logged
            row, after the run; ``log.meta["required_torque"]``, a line of the summary).

    Returns the log of N = round(duration/dt) + 1 ticks (t = 0 … duration), every
    ``log_every``-th of them; its ``meta`` records the robot, the trajectory and the
    controller's settings (``meta["config"]``, :meth:`Controller.config`).

    Raises:
        ResourceLimitError: the log would not fit in memory (before anything is allocated).
        SimulationError: a non-finite target or command appeared mid-run (``.log`` has the
            steps before it).
        SimulationInterrupted: Ctrl-C (``.log`` has the steps before it).
    """
    if isinstance(controller, Robot):  # legacy form: simulate(robot, controller, trajectory, ...)
        robot, controller = controller, trajectory  # type: ignore[assignment]
        if not isinstance(controller, Controller) or controller.robot is not robot:
            raise InvalidParameterError("the controller was built for another Robot object")
        if not args:
            raise InvalidParameterError("simulate(robot, controller, trajectory, ...): give the trajectory")
        trajectory, *args = args
    if not isinstance(controller, Controller):
        raise InvalidParameterError(
            f"simulate() needs a Controller first, got {type(controller).__name__}; call "
            "simulate(controller, trajectory, q0=None, duration=None)"
        )
    return _run(controller, trajectory, *args, **kwargs)  # type: ignore[arg-type]


def _run(
    controller: Controller,
    trajectory: Trajectory,
    q0: object | None = None,
    duration: float | None = None,
    meta: dict[str, Any] | None = None,
    *,
    log_every: int = 1,
    progress: Callable[[int, int], None] | None = None,
    max_log_bytes: int | None = None,
    plant: Plant | None = None,
    timing: bool = False,
    required_torque: bool = False,
) -> SimulationLog:
    robot = controller.robot
    if not isinstance(trajectory, Trajectory):
        raise InvalidParameterError(
            f"trajectory must be a filtered_ik Trajectory (with position(t) and velocity(t)), got "
            f"{type(trajectory).__name__}; wrap a function p(t) with Waypoints or subclass Trajectory"
        )
    q0a = robot.check_configuration(robot.default_q0 if q0 is None else q0, what="q0")
    if duration is None:
        if trajectory.duration is None:
            raise InvalidParameterError("give duration [s]: the trajectory has no natural length")
        duration = trajectory.duration
    duration = positive(duration, "duration", "s")
    dt = controller.dt
    steps = _step_count(duration, dt)
    every = _positive_int(log_every, "log_every")
    given_plant = plant is not None
    if plant is None:  # the ideal plant q̇ = u (Eq. 3), without a trace of its own
        plant = KinematicPlant(robot, dt, record=False)
    _check_plant(plant, controller)
    if plant.records and every != 1:
        raise InvalidParameterError("log_every must be 1 on a plant that records its trace (it keeps every tick)")
    rows = _check_memory(plant, steps, every, max_log_bytes)
    pose = controller.task_space.uses_rotation
    if pose and not trajectory.has_orientation:
        trajectory = WithOrientation(trajectory, robot.pose(q0a).rotation.copy())

    n = robot.dof
    log = _allocate_log(rows, n)
    log.meta = _json_safe_meta(
        {
            "robot": robot.name,
            "tip": robot.tip,
            "urdf": str(robot.urdf_path),
            "controller": controller.name,
            "task": controller.task,
            "dt": controller.dt,
            "trajectory": getattr(trajectory, "label", type(trajectory).__name__),
            "duration": duration,
            "log_every": every,
            "joint_names": list(robot.joint_names),
            "lower": robot.lower.tolist(),
            "upper": robot.upper.tolist(),
            "velocity_limit": robot.velocity_limit.tolist(),
            "config": controller.config(),
            **_other_limits(controller),
            **({"plant": plant.settings()} if given_plant else {}),
            **(meta or {}),
        }
    )
    robot.check_start(q0a, controller.task_space, stacklevel=3)  # warns at/near a singular start
    controller.reset(q0a)
    plant.reset(q0a, steps)
    step_s = np.empty(steps) if timing else None
    if plant.records:
        targets: list[tuple[np.ndarray, np.ndarray | None]] = []  # for the true errors after the run
    buf = _allocate_log(min(CHUNK_STEPS, steps), n)  # full-rate buffer of one chunk
    stored = 0  # rows of ``log`` filled
    c0 = k = 0
    pending = False  # ticks c0 … c0 + k − 1 are in the chunk buffer, not yet in the log
    try:  # around the whole run: a Ctrl-C between chunks keeps the rows so far too
        for c0 in range(0, steps, CHUNK_STEPS):
            k = 0
            c1 = min(steps, c0 + CHUNK_STEPS)
            P, V, Rd, first_bad = _evaluate_chunk(trajectory, c0, c1, dt, controller.task_space)
            buf.p_des[: c1 - c0] = P
            if plant.records:
                targets.append((P, Rd if pose else None))
            end = min(c1 - c0, first_bad)
            pending = True
            k = 0
            k = _closed_loop(controller, plant, buf, P, V, Rd if pose else None, end, step_s, c0)
            stored = _store_chunk(log, buf, stored, c0, c0 + end, steps, every, dt)
            pending = False
            if first_bad < c1 - c0:
                bad = c0 + first_bad
                reason = (
                    f"the trajectory gave a non-finite target at t = {bad * dt:.6g} s (step {bad}); "
                    "the run stopped there"
                )
                raise SimulationError(
                    reason, _partial(log, stored, reason, plant, bad, targets if plant.records else None, step_s)
                )
            if progress is not None:
                progress(c1, steps)
    except (_LoopStopError, KeyboardInterrupt) as exc:
        stop = exc if isinstance(exc, _LoopStopError) else _LoopStopError(k, exc)  # a Ctrl-C between chunks
        k = stop.k
        if pending:
            stored = _store_chunk(log, buf, stored, c0, c0 + k, steps, every, dt)
        if isinstance(stop.cause, KeyboardInterrupt):
            reason = f"interrupted at t = {(c0 + k) * dt:.3f} s"
            raise SimulationInterrupted(
                _partial(log, stored, reason, plant, c0 + k, targets if plant.records else None, step_s)
            ) from None
        if isinstance(stop.cause, NonFiniteError) and not isinstance(stop.cause, PlantError):
            reason = f"non-finite command at t = {(c0 + k) * dt:.3f} s: {stop.cause}"
        elif isinstance(stop.cause, ServoFaultError):  # a plant's safety stop says what stopped it
            reason = stop.cause.stop_reason
        else:
            reason = f"stopped at t = {(c0 + k) * dt:.3f} s: {stop.cause}"
        part = _partial(log, stored, reason, plant, c0 + k, targets if plant.records else None, step_s)
        raise SimulationError(reason, part) from None
    if step_s is not None:
        log.step_s = step_s
    if plant.records:
        log.physics = _plant_trace(plant, steps, targets)
    if required_torque and not given_plant:
        attach_required_torque(robot, log)
    return log


class _LoopStopError(Exception):
    """The loop stopped at chunk-local tick ``k`` (row k not logged) because of ``cause``."""

    def __init__(self, k: int, cause: BaseException) -> None:
        super().__init__(str(cause))
        self.k, self.cause = k, cause


def _closed_loop(
    controller: Controller,
    plant: Plant,
    buf: SimulationLog,
    P: np.ndarray,
    V: np.ndarray,
    Rd: np.ndarray | None,
    end: int,
    step_s: np.ndarray | None,
    c0: int,
) -> int:
    """THE closed loop, for every plant: measure → control → log → apply, once per dt, for the
    chunk-local ticks 0 … end − 1 (the controller sees ``plant.measure()``; the plant moves
    the arm). ``step_s`` (whole run) gets each tick's controller time [s] when given. Returns
    ``end``; raises :class:`_LoopStopError` on Ctrl-C, a non-finite command or a plant fault."""
    tick, record, measure, apply = controller.tick, buf.record, plant.measure, plant.apply
    k = 0
    try:
        if step_s is None:
            if Rd is None:
                for k in range(end):
                    q = measure()
                    r = tick(q, P[k], None, V[k])
                    record(k, q, r)
                    apply(r.u)
            else:
                for k in range(end):
                    q = measure()
                    r = tick(q, P[k], Rd[k], V[k])
                    record(k, q, r)
                    apply(r.u)
        else:
            clock = time.perf_counter
            for k in range(end):
                q = measure()
                t0 = clock()
                r = tick(q, P[k], None if Rd is None else Rd[k], V[k])
                step_s[c0 + k] = clock() - t0
                record(k, q, r)
                apply(r.u)
    except PlantError as exc:  # raised while applying tick k's command: tick k ran and is logged
        raise _LoopStopError(k + 1, exc) from None
    except (KeyboardInterrupt, NonFiniteError) as exc:
        raise _LoopStopError(k, exc) from None
    return end


def _check_plant(plant: Plant, controller: Controller) -> None:
    if not isinstance(plant, Plant):
        raise InvalidParameterError(
            "plant must be a filtered_ik.plant.Plant (KinematicPlant, MujocoPlant, ...), got "
            f"{type(plant).__name__}"
        )
    if abs(plant.dt - controller.dt) > 1e-15 * controller.dt or plant.robot is not controller.robot:
        raise InvalidParameterError(
            f"the plant was built for dt = {plant.dt:g} s on '{plant.robot.name}'; the controller runs "
            f"dt = {controller.dt:g} s on '{controller.robot.name}': build the plant with the controller's "
            "robot and dt"
        )


def _plant_trace(plant: Plant, steps: int, targets: list[tuple[np.ndarray, np.ndarray | None]]) -> PlantTrace:
    """The plant's own record of the first ``steps`` ticks, with the true errors against the
    targets (the tip from the plant's kinematics, not the controller's view)."""
    trace = plant.finish(steps)
    P = np.concatenate([p for p, _ in targets])[:steps] if targets else np.zeros((0, 3))
    trace.error[:] = np.linalg.norm(P - trace.tip, axis=1)
    if targets and targets[0][1] is not None:
        Rd = np.concatenate([r for _, r in targets if r is not None])[:steps]
        trace.rot_error[:] = rotation_angle(Rd, trace.tip_rotation)
    return trace


# -- run planning, chunked evaluation and decimation (kept apart from the per-tick loop) ---------
def _positive_int(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < 1:
        raise InvalidParameterError(f"{what} must be an integer >= 1, got {value!r}")
    return int(value)


def _step_count(duration: float, dt: float) -> int:
    """N = round(duration/dt) + 1 ticks, refused (not overflowed) when absurd."""
    ratio = duration / dt
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        raise InvalidParameterError(
            f"duration/dt = {duration:g} s / {dt:g} s = {ratio:.3g} steps, over the limit of {MAX_STEPS:.0e}: "
            "use a larger dt or a shorter run"
        )
    return round(ratio) + 1


def _logged_rows(steps: int, every: int) -> int:
    """Rows kept when every ``every``-th of ``steps`` ticks is logged, plus the last tick."""
    rows = (steps - 1) // every + 1
    return rows + (1 if (steps - 1) % every else 0)


def log_bytes_per_row(dof: int) -> int:
    """Memory of one logged tick [bytes]: t, q, dq, p, p_des, error, rot_error, w (float64)
    and the three limit flags."""
    return 8 * (1 + 2 * dof + 3 + 3 + 3) + 3


def check_run_memory(
    plant: Plant, duration: float, *, log_every: int = 1, max_log_bytes: int | None = None
) -> None:
    """Refuse (:class:`~filtered_ik.errors.ResourceLimitError`) a run of ``duration`` [s] on
    ``plant`` whose log, trace and targets would not fit in memory — the check :func:`simulate`
    makes before it allocates, callable before the (compiling) controllers are built."""
    steps = _step_count(positive(duration, "duration", "s"), plant.dt)
    _check_memory(plant, steps, _positive_int(log_every, "log_every"), max_log_bytes)


def _check_memory(plant: Plant, steps: int, every: int, max_log_bytes: int | None) -> int:
    """The log's rows, after refusing a log, trace and targets that do not fit in memory."""
    rows = _logged_rows(steps, every)
    dof = plant.robot.dof
    _check_log_memory(rows, dof, max_log_bytes)
    # the plant's trace too (and the targets a recording plant's errors need)
    targets_bytes = steps * 8 * (3 + 9) if plant.records else 0
    plant.check_run(steps, rows * log_bytes_per_row(dof) + targets_bytes)
    return rows


def _check_log_memory(rows: int, dof: int, max_log_bytes: int | None) -> None:
    need = rows * log_bytes_per_row(dof)
    bound = memory_bound(None if max_log_bytes is None else int(max_log_bytes), f"max_log_bytes = {max_log_bytes}")
    if bound is None:
        return
    limit, what = bound
    if need > limit:
        factor = math.ceil(need / max(limit, 1))
        raise ResourceLimitError(
            f"the log of this run needs {size_text(need)} ({rows} rows × {dof} joints), over {what}: "
            f"log one tick in {factor} (log_every={factor}, CLI --log-every {factor}), or use a shorter "
            "run or a larger dt"
        )


def _json_safe_meta(meta: dict[str, Any]) -> dict[str, Any]:
    """``meta`` with numpy scalars/arrays as plain numbers/lists; anything else that JSON cannot
    store (it is saved in .npz logs as JSON) is refused now, not after the run."""

    def convert(obj: object) -> object:
        return str(obj) if isinstance(obj, Path) else plain_data(obj)

    try:
        return json.loads(json.dumps(meta, default=convert, allow_nan=True))
    except (TypeError, ValueError, RecursionError) as exc:
        raise InvalidParameterError(
            f"meta must hold JSON-safe values (str, numbers, bools, lists, dicts); got a {exc}"
        ) from None


def _other_limits(controller: Controller) -> dict[str, Any]:
    """``{"other_limits": [names]}`` when the controller enforces limits that are neither
    position- nor velocity-type (:attr:`~filtered_ik.limits.Limit.logged_as` ``"other"``: their
    ticks go to the log's ``other_limited`` column, written to CSV only then), else ``{}``."""
    names = [lim.name for lim in controller.limits if lim.logged_as == "other"]
    return {"other_limits": names} if names else {}


def _allocate_log(rows: int, n: int) -> SimulationLog:
    return SimulationLog(
        t=np.empty(rows),
        q=np.empty((rows, n)),
        dq=np.empty((rows, n)),
        p=np.empty((rows, 3)),
        p_des=np.empty((rows, 3)),
        error=np.empty(rows),
        rot_error=np.zeros(rows),
        manipulability=np.empty(rows),
        position_limited=np.zeros(rows, dtype=bool),
        velocity_limited=np.zeros(rows, dtype=bool),
        other_limited=np.zeros(rows, dtype=bool),
    )


def _evaluate_chunk(
    trajectory: Trajectory, c0: int, c1: int, dt: float, task: Task
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Targets of ticks c0…c1−1: P (k, 3) [m], the task's feed-forward V (k, m) [m/s, rad/s]
    (:meth:`~filtered_ik.tasks.Task.feed_forward` of the trajectory's twist), Rd (k, 3, 3)
    (empty unless the task uses rotations), and the chunk-local index of the first
    non-finite target (k when all are finite)."""
    t = np.arange(c0, c1) * dt
    count = c1 - c0
    with np.errstate(all="ignore"):
        P = np.ascontiguousarray(trajectory.position(t), dtype=float)
        Vp = np.asarray(trajectory.velocity(t), dtype=float)
        Rd = None
        twist = np.zeros((count, 6))
        if task.uses_rotation:
            Rd = np.ascontiguousarray(trajectory.orientation(t), dtype=float)
            twist[:, 3:] = np.asarray(trajectory.angular_velocity(t), dtype=float)
    if Vp.shape != (count, 3):
        raise InvalidParameterError(
            f"trajectory velocity(t) returned shape {Vp.shape} for {count} times, expected {(count, 3)}"
        )
    twist[:, :3] = Vp
    V = np.ascontiguousarray(task.feed_forward(twist), dtype=float)
    for name, arr, shape in (("position", P, (count, 3)), ("feed-forward", V, (count, task.m))):
        if arr.shape != shape:
            raise InvalidParameterError(
                f"trajectory {name}(t) returned shape {arr.shape} for {count} times, expected {shape}"
            )
    finite = np.isfinite(P).all(axis=1) & np.isfinite(V).all(axis=1)
    if Rd is not None:
        if Rd.shape != (count, 3, 3):
            raise InvalidParameterError(
                f"trajectory orientation(t) returned shape {Rd.shape} for {count} times, expected ({count}, 3, 3)"
            )
        finite &= np.isfinite(Rd).all(axis=(1, 2))
    first_bad = int(np.argmin(finite)) if not finite.all() else count
    if Rd is None:
        return P, V, np.empty((0, 3, 3)), first_bad
    if first_bad:
        as_rotations(Rd[:first_bad], first_bad, f"trajectory orientation(t) from t = {c0 * dt:g} s")
    return P, V, Rd, first_bad


def _store_chunk(
    log: SimulationLog, buf: SimulationLog, stored: int, a: int, b: int, steps: int, every: int, dt: float
) -> int:
    """Copy the logged ticks a…b−1 (global indices; the chunk buffer starts at tick a's chunk
    start) into ``log`` from row ``stored``; returns the new row count."""
    c0 = a - (a % CHUNK_STEPS)
    ticks = np.arange(a, b)
    keep = ticks[(ticks % every == 0) | (ticks == steps - 1)]
    if keep.size == 0:
        return stored
    local = keep - c0
    rows = slice(stored, stored + keep.size)
    log.t[rows] = keep * dt
    for name in LOG_ARRAYS[1:]:
        getattr(log, name)[rows] = getattr(buf, name)[local]
    return stored + keep.size


def _partial(
    log: SimulationLog,
    rows: int,
    reason: str,
    plant: Plant,
    ticks: int,
    targets: list[tuple[np.ndarray, np.ndarray | None]] | None,
    step_s: np.ndarray | None = None,
) -> SimulationLog:
    """The log of a run that stopped: its first ``rows`` logged rows, marked partial, with the
    plant's trace of the ``ticks`` ticks run when the plant records one."""
    log.partial = True
    log.stop_reason = reason
    if step_s is not None:
        log.step_s = step_s
    if targets is not None:
        try:
            log.physics = _plant_trace(plant, ticks, targets)
        except FilteredIKError:  # a diverged simulation: no trustworthy plant record
            log.physics = None
    return log.truncated(rows)
