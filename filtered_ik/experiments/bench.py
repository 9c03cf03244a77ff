"""Benchmark: µs per controller tick next to the Pinocchio floor, measured in one process.

What is timed, per (robot, task) row, each the median over ``repeats`` blocks of ``calls``
calls after a warm-up, every block right after a block of the floor (the ratio is the median
of the per-block ratios, so a slow spell of a shared machine hits both sides of it):

* ``floor``: ``pinocchio.computeFrameJacobian`` (forward pass + frame Jacobian), which every
  controller tick calls once. Ratios to it are what to compare across machines.
* each registered controller's :meth:`~filtered_ik.controllers.base.Controller.step` — what
  users call, input validation included — then its ``step_unchecked`` (the inner path);
* the filtered inverse on its numpy path (``jit=False``) and with position + velocity limits;
* ``numpy_dls``: a plain numpy DLS tick (Eqs. 8, 10, 11, no null-space term) on the same
  Pinocchio call, :func:`numpy_dls_tick`, a sanity anchor for what a careful implementation
  costs;
* Pink (``solve_ik`` with quadprog) where the ``bench`` extra is installed.

Before timing, the compiled filtered step is checked against the numpy path of the same
library on the benchmark input (so the timed code computes the right thing); the independent
oracles live in the tests. The output states the code path (compiled or numpy) and the
machine, including its load average (the figures are only comparable within one run).
"""

from __future__ import annotations

import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..controllers import CONTROLLERS, Controller, FilteredInverseController
from ..errors import FilteredIKError, InvalidParameterError
from ..estimator import compiled as kernels
from ..robot.bundled import load_robot
from ..robot.model import Robot
from ..settings import PAPER

ROWS: tuple[tuple[str, str], ...] = (
    ("zebra_zero", "position"),
    ("panda", "position"),
    ("panda", "pose"),
    ("ur5", "pose"),
)
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Controllers whose step is timed here.
TIMED = ("filtered", "dls", "pinv")


def parse_row(text: str) -> tuple[str, str]:
    """``"ROBOT:TASK"`` (a bundled arm or a URDF path, and ``position`` or ``pose``) as a row."""
    robot, sep, task = text.rpartition(":")
    if not sep or not robot or task not in ("position", "pose"):
        raise InvalidParameterError(f"a benchmark row is ROBOT:TASK with TASK position or pose, got {text!r}")
    return robot, task


def _block_us(fn: Callable[[], Any], calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e6


def _paired(
    fn: Callable[[], Any], floor: Callable[[], Any], calls: int, repeats: int
) -> tuple[float, float, float]:
    """(median µs of ``fn``, median µs of the floor, median of the per-repeat ratios): each
    repeat times a block of the floor right before a block of ``fn``, so that a slow spell
    of a shared machine hits both sides of the ratio."""
    for _ in range(min(calls, 200)):
        fn()
        floor()
    ours, base, ratios = [], [], []
    for _ in range(repeats):
        b = _block_us(floor, calls)
        a = _block_us(fn, calls)
        ours.append(a)
        base.append(b)
        ratios.append(a / b)
    return statistics.median(ours), statistics.median(base), statistics.median(ratios)


def _time_into(
    row: dict[str, Any],
    floors: list[float],
    key: str,
    floor: Callable[[], Any],
    calls: int,
    repeats: int,
    fn: Callable[[], Any],
) -> None:
    """row[key_us] and row[key_ratio] for ``fn`` timed beside ``floor``; the floor's median
    goes to ``floors``."""
    us, floor_us, ratio = _paired(fn, floor, calls, repeats)
    row[f"{key}_us"], row[f"{key}_ratio"] = us, ratio
    floors.append(floor_us)


def bench_inputs(robot: Robot, task: str) -> tuple[np.ndarray, Any, np.ndarray | None, np.ndarray, np.ndarray]:
    """(q, target as users pass it — a position (3,) or a ``pinocchio.SE3`` —, target
    rotation or ``None``, target position, v_des) near the robot's default configuration."""
    q = robot.default_q0.copy() + 0.05
    T = robot.pose(q)
    p = T.translation + np.array([0.01, -0.01, 0.005])
    if task == "pose":
        R = pin.exp3(np.array([0.01, 0.02, -0.01])) @ T.rotation
        return q, pin.SE3(R, p), R, p, np.full(6, 0.01)
    return q, p.copy(), None, p, np.full(3, 0.01)


def numpy_dls_tick(
    robot: Robot, task: str, lam: float = PAPER.lam, alpha0: float = PAPER.dls_alpha0, w0: float = PAPER.dls_w0
) -> Any:
    """A plain numpy DLS tick on the same Pinocchio call as the controllers: e and v (8),
    w = sqrt(det(K Kᵀ)) (11), α(w) (11), u = Kᵀ (K Kᵀ + α I)⁻¹ v (10); no null-space term.
    Returns ``tick(q, target, v_des) -> u`` [rad/s]."""
    data = robot.create_data()
    fid = robot.tip_frame_id
    m = 3 if task == "position" else 6
    eye = np.eye(m)

    def tick(q: np.ndarray, target: Any, v_des: np.ndarray) -> np.ndarray:
        J = robot.frame_jacobian(data, q)
        K = J[:3] if m == 3 else J
        oMf = data.oMf[fid]
        if m == 3:
            e = target - oMf.translation
        else:
            e = np.concatenate((target.translation - oMf.translation, pin.log3(target.rotation @ oMf.rotation.T)))
        A = K @ K.T
        w = np.sqrt(max(np.linalg.det(A), 0.0))
        alpha = 0.0 if w >= w0 else alpha0 * (1.0 - w / w0) ** 2
        return K.T @ np.linalg.solve(A + alpha * eye, v_des + lam * e)

    return tick


def _variants() -> list[tuple[str, type[Controller], dict[str, Any]]]:
    # the paper's methods (the singularity benchmark, ``filtered-ik benchmark``, times the others)
    out: list[tuple[str, type[Controller], dict[str, Any]]] = [(n, CONTROLLERS[n], {}) for n in TIMED]
    out.insert(1, ("filtered_numpy", CONTROLLERS["filtered"], {"jit": False}))
    out.insert(2, ("filtered_limits", CONTROLLERS["filtered"], {"position_limits": True, "velocity_limits": True}))
    out.insert(3, ("filtered_free", CONTROLLERS["filtered"], {"limits": []}))  # real arms default to limits on
    return out


def _check_against_numpy_path(robot: Robot, task: str, q: np.ndarray, target: Any, v: np.ndarray) -> None:
    fast = FilteredInverseController(robot, 1e-3, task=task)
    slow = FilteredInverseController(robot, 1e-3, task=task, jit=False)
    for c in (fast, slow):
        c.reset(q)
    for _ in range(3):  # a few ticks, so that Θ is not at its initial value
        a, b = fast.step(q, target, v), slow.step(q, target, v)
        if not np.allclose(a, b, rtol=1e-8, atol=1e-10):
            raise FilteredIKError(
                f"bench: the compiled filtered step on {robot.name}/{task} disagrees with the "
                f"numpy path by {np.abs(a - b).max():.3g}"
            )


def bench_rows(
    rows: Sequence[tuple[str, str]] = ROWS, calls: int = 2000, repeats: int = 5
) -> list[dict[str, Any]]:
    """Time every variant on every (robot, task) row; any bundled arm name or URDF path works."""
    results = []
    for robot_name, task in rows:
        robot = load_robot(robot_name)
        q, target, R, p, v = bench_inputs(robot, task)
        data = robot.create_data()
        qp = robot.to_pinocchio(q).copy()

        def floor(
            model: Any = robot.model, data: Any = data, qp: np.ndarray = qp, fid: int = robot.tip_frame_id
        ) -> Any:
            return pin.computeFrameJacobian(model, data, qp, fid, LWA)

        _check_against_numpy_path(robot, task, q, target, v)
        row: dict[str, Any] = {"robot": robot_name, "task": task}
        floors: list[float] = []

        _time_into(
            row, floors, "numpy_dls", floor, calls, repeats, partial(numpy_dls_tick(robot, task), q, target, v)
        )
        for name, cls, extra in _variants():
            ctrl = cls(robot, 1e-3, task=task, **extra)
            ctrl.reset(q)
            row[f"{name}_path"] = code_path(ctrl)
            _time_into(row, floors, name, floor, calls, repeats, partial(ctrl.step, q, target, v))
            if not extra:
                _time_into(
                    row,
                    floors,
                    f"{name}_unchecked",
                    floor,
                    calls,
                    repeats,
                    partial(ctrl.step_unchecked, q, p, R, v),
                )
        solve = _pink_solver(robot, task, q, p, R)
        if solve is not None:
            _time_into(row, floors, "pink", floor, calls, repeats, solve)
        row["floor_us"] = statistics.median(floors)
        results.append(row)
    return results


def code_path(ctrl: Controller) -> str:
    """``compiled`` where the controller's tick runs a numba kernel, else ``numpy``."""
    return ctrl.backend


def transient_bytes(fn: Callable[[], Any], calls: int = 200) -> int:
    """Median peak of memory allocated (and freed) inside one call [bytes], by tracemalloc."""
    import tracemalloc

    for _ in range(20):
        fn()
    tracemalloc.start()
    peaks = []
    try:
        for _ in range(calls):
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            fn()
            peaks.append(tracemalloc.get_traced_memory()[1] - base)
    finally:
        tracemalloc.stop()
    return int(statistics.median(peaks))


def pink_tracking(duration: float = 10.0) -> dict[str, float] | None:
    """Peak position error [m] (after 2 s) on the Panda pose circle: Pink vs our filtered
    inverse, same target samples, dt = 1 ms. ``None`` when Pink is not installed."""
    try:
        import pink
        from pink.tasks import FrameTask
    except ImportError:
        return None
    from ..sim.runner import simulate
    from ..trajectories.scenarios import resolve_trajectory

    robot = load_robot("panda")
    traj, q0 = resolve_trajectory("circle", robot, robot.default_q0, task="pose")
    R0 = robot.pose(q0).rotation.copy()
    ours = simulate(robot, CONTROLLERS["filtered"](robot, 1e-3, task="pose"), traj, q0, duration)
    config = pink.Configuration(robot.model, robot.model.createData(), robot.to_pinocchio(q0))
    task = FrameTask(robot.tip, position_cost=1.0, orientation_cost=1.0)
    dt = 1e-3
    errors = []
    for k in range(round(duration / dt) + 1):
        t = k * dt
        task.set_target(pin.SE3(R0, traj.position(t)))
        errors.append(
            float(np.linalg.norm(traj.position(t) - config.get_transform_frame_to_world(robot.tip).translation))
        )
        velocity = pink.solve_ik(config, [task], dt, solver="quadprog")
        config.integrate_inplace(velocity, dt)
    e = np.array(errors)[int(2.0 / dt) :]
    return {"pink_peak_error_m": float(e.max()), "filtered_peak_error_m": float(ours.error[ours.t >= 2.0].max())}


def _pink_solver(robot: Robot, task: str, q: np.ndarray, p: np.ndarray, R: np.ndarray | None) -> Any:
    """Pink's ``solve_ik`` (quadprog) on the same target, or ``None`` when Pink is not installed."""
    try:
        import pink
        from pink.tasks import FrameTask
    except ImportError:
        return None
    try:
        config = pink.Configuration(robot.model, robot.model.createData(), robot.to_pinocchio(q))
        t = FrameTask(robot.tip, position_cost=1.0, orientation_cost=1.0 if task == "pose" else 0.0)
        t.set_target(pin.SE3(R if R is not None else robot.pose(q).rotation, p))

        def solve() -> Any:
            return pink.solve_ik(config, [t], 1e-3, solver="quadprog")

        solve()
        return solve
    except Exception:  # an optional comparison must not break the benchmark
        return None


COLUMNS: tuple[tuple[str, str], ...] = (
    ("filtered", "filtered step()"),
    ("filtered_unchecked", "filtered step_unchecked"),
    ("filtered_numpy", "filtered step() numpy path"),
    ("filtered_limits", "filtered step() + pos/vel limits"),
    ("filtered_free", "filtered step() without limits"),
    ("dls", "DLS step()"),
    ("dls_unchecked", "DLS unchecked"),
    ("pinv", "pinv step()"),
    ("pinv_unchecked", "pinv unchecked"),
    ("numpy_dls", "plain numpy DLS"),
    ("pink", "Pink"),
)


def format_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: median µs per tick and median ratio to the floor timed beside it,
    ``step()`` first."""
    cols = [(k, label) for k, label in COLUMNS if any(f"{k}_us" in r for r in rows)]
    head = "| robot / task | floor µs | " + " | ".join(f"{label} µs (×floor)" for _, label in cols) + " |"
    out = [head, "|" + "---|" * (2 + len(cols))]
    for r in rows:
        cells = []
        for k, _ in cols:
            us = r.get(f"{k}_us")
            cells.append("–" if us is None else f"{us:.1f} ({r[f'{k}_ratio']:.1f}×)")
        out.append(f"| {r['robot']} / {r['task']} | {r['floor_us']:.2f} | " + " | ".join(cells) + " |")
    paths = sorted(
        {f"{k}: {r[f'{k}_path']}" for r in rows for k in ("filtered", "dls", "pinv") if f"{k}_path" in r}
    )
    out += ["", "code path: " + ", ".join(paths)]
    return "\n".join(out)


def machine() -> str:
    """CPU model, cores, load average, Python and library versions, and the compiled path."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    load = f", load average {os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else ""
    try:
        import numba

        jit = f"numba {numba.__version__} ({'usable' if kernels.usable() else 'not usable'})"
    except ImportError:
        jit = "numba not installed"
    return (
        f"{cpu}, {os.cpu_count()} cores{load}; Python {platform.python_version()}, "
        f"numpy {np.__version__}, pin {pin.__version__}, {jit}"
    )


def _timed_child(argv: list[str]) -> tuple[float, float, str]:
    """Wall and CPU time [s] of one child process, and its standard output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise FilteredIKError(f"bench: {' '.join(argv)} failed: {proc.stderr.strip().splitlines()[-1:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


_FIRST_CONTROLLER = """
import time
t0 = time.perf_counter()
import filtered_ik as fi
t1 = time.perf_counter()
robot = fi.load_robot("panda")
t2 = time.perf_counter()
fi.FilteredInverseController(robot, task="pose")
t3 = time.perf_counter()
print(t1 - t0, t3 - t2)
"""


def cold_start() -> dict[str, float]:
    """Fresh processes [s]: ``import filtered_ik``; the first controller built (kernel load
    from this environment's cache, or compilation when the cache is cold); and
    ``filtered-ik run --robot panda --trajectory circle --duration 1`` end to end."""
    py = sys.executable
    import_wall, import_cpu, _ = _timed_child([py, "-c", "import filtered_ik"])
    import_s, build_s = (float(x) for x in _timed_child([py, "-c", _FIRST_CONTROLLER])[2].split())
    exe = shutil.which("filtered-ik", path=str(Path(py).parent))
    cli = [exe] if exe else [py, "-c", "import sys; from filtered_ik.cli import main; sys.exit(main())"]
    run_wall, run_cpu, _ = _timed_child(
        [*cli, "run", "--robot", "panda", "--trajectory", "circle", "--duration", "1"]
    )
    return {
        "import_wall_s": import_wall,
        "import_cpu_s": import_cpu,
        "import_in_process_s": import_s,
        "first_controller_s": build_s,
        "run_1s_wall_s": run_wall,
        "run_1s_cpu_s": run_cpu,
    }


def format_cold_start(c: dict[str, float]) -> str:
    return (
        f"cold start (fresh processes): import filtered_ik {c['import_wall_s']:.2f} s wall "
        f"({c['import_cpu_s']:.2f} s CPU); first controller (panda pose, kernels from cache or "
        f"compiled) {c['first_controller_s']:.2f} s; `filtered-ik run --robot panda --trajectory "
        f"circle --duration 1` {c['run_1s_wall_s']:.2f} s wall ({c['run_1s_cpu_s']:.2f} s CPU)"
    )


def main(
    calls: int = 2000,
    repeats: int = 5,
    json_path: str | Path | None = None,
    rows: Sequence[tuple[str, str]] = ROWS,
    cold: bool = True,
) -> int:
    """Run the benchmark, print the tables, optionally write JSON. Returns an exit code."""
    if not (isinstance(calls, int) and isinstance(repeats, int) and calls >= 1 and repeats >= 1):
        raise InvalidParameterError(f"calls and repeats must be integers >= 1, got {calls!r} and {repeats!r}")
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # BLAS threads are pinned by the script's environment instead
        threadpool_limits = None
    if threadpool_limits is not None:
        with threadpool_limits(1):
            results = bench_rows(rows, calls, repeats)
    else:
        results = bench_rows(rows, calls, repeats)
    print(f"machine: {machine()}")
    print(format_table(results))
    tracking = pink_tracking()
    if tracking is not None:
        print(
            f"\nPanda pose circle, peak ‖e‖ after 2 s: filtered inverse "
            f"{tracking['filtered_peak_error_m']:.2e} m, Pink {tracking['pink_peak_error_m']:.2e} m"
        )
    cold_figures = cold_start() if cold else None
    if cold_figures is not None:
        print("\n" + format_cold_start(cold_figures))
    if json_path is not None:
        from ..atomic import write_atomic

        payload = json.dumps(
            {
                "machine": machine(),
                "calls": calls,
                "repeats": repeats,
                "rows": results,
                "tracking": tracking,
                "cold_start": cold_figures,
            },
            indent=2,
        )
        write_atomic(json_path, lambda p: p.write_text(payload), "benchmark JSON")
        print(f"wrote {json_path}")
    return 0
