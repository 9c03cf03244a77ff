"""Sweeps: many (method, scenario, variant, dt, gains) runs, on a process pool or a Dask cluster.

Each run is a pure function of its :class:`RunSpec` (the noise RNG is seeded from the
scenario, variant and dt only, so every method sees the same noise sequence), which is what
makes the local pool (joblib) and a Dask cluster give identical tables (timing columns
aside). Dask was chosen over Ray because it is pure Python and pip-installable with no
daemon or object store, its ``distributed`` scheduler runs the same ``Client.map`` code on a
laptop (``LocalCluster``), over SSH, or on HPC batch systems (``dask-jobqueue``) and
Kubernetes, and workers are ordinary Python processes that import this package.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...controllers.base import Controller
from ...controllers.registry import REGISTRY
from ...errors import InvalidParameterError
from . import metrics, scenarios
from .loop import run_loop

#: Measurement-noise and delay variants of every scenario: name → (σ_q [rad], delay [ticks]).
VARIANTS: dict[str, tuple[float, int]] = {
    "clean": (0.0, 0),
    "noise": (5e-4, 0),
    "delay": (0.0, 3),
    # the MuJoCo plant (extra `mujoco`): servo with anti-windup and safety stops, gravity, torque
    # and joint limits; every method with the real-arm defaults (joint limits on)
    "physics": (0.0, 0),
    "physics-noise": (5e-4, 0),
    "physics-delay": (0.0, 3),
    # the same plant with every method's joint limits off (the first round's physics setting)
    "physics-nolimits": (0.0, 0),
}
#: Variants run on the MuJoCo physics plant (:class:`~filtered_ik.plant.mujoco.MujocoPlant`,
#: default servo interface and stops) instead of q̇ = u; its sensor noise and latency are the
#: variant's σ_q and delay.
PHYSICS_VARIANTS = frozenset({"physics", "physics-noise", "physics-delay", "physics-nolimits"})
#: Physics variants whose methods keep their real-arm default limits (on for every arm but the
#: Zebra-ZERO); elsewhere the benchmark compares the inverses without joint limits.
LIMITS_ON_VARIANTS = frozenset({"physics", "physics-noise", "physics-delay"})
#: The variants of the default suite: the ideal plant clean/noise/delay, and the physics plant
#: with the real-arm defaults, clean/noise/latency (needs the extra `mujoco`; left out without it).
DEFAULT_VARIANTS = ("clean", "noise", "delay", "physics", "physics-noise", "physics-delay")
#: Methods whose constructor needs an optional package (and which one).
OPTIONAL_METHODS = {"pink": "pink", "jparse": "jparse_robotics", "mink": "mink", "drake": "pydrake"}
#: The Γ × dt map: filter gains [1/(m² s)], control periods [s] and its scenarios.
MAP_GAMMAS = (1.5e3, 1.5e4, 1.5e5, 1.5e6)
MAP_DTS = (1e-3, 2e-3, 5e-3, 1e-2)
MAP_SCENARIOS = ("zebra_zero:paper-2", "ur5:wrist-pass", "panda:stretch")
#: How long to wait for a Dask scheduler to answer.
CONNECT_TIMEOUT = "10s"
#: Points kept of each recorded time series (for the plots).
SERIES_POINTS = 500


@dataclass(frozen=True)
class RunSpec:
    """One run. ``params``: controller options as sorted (name, value) pairs;
    ``scenario_params``: overrides of the scenario kind's parameters; ``controller``: a
    :class:`~filtered_ik.controllers.base.Controller` subclass to run under the name ``method``
    instead of the registered one (your own implementation; with ``jobs`` > 1 or Dask it must
    be importable or picklable by the workers); ``group``:
    ``"suite"`` (the methods × scenarios table) or ``"map"`` (the Γ × dt map)."""

    method: str
    scenario: str
    variant: str = "clean"
    dt: float = 1e-3
    lam: float = 5.0
    params: tuple[tuple[str, float], ...] = ()
    scenario_params: tuple[tuple[str, float], ...] = ()
    group: str = "suite"
    record: bool = False
    controller: type[Controller] | None = None

    @property
    def noise(self) -> float:
        return VARIANTS[self.variant][0]

    @property
    def delay(self) -> int:
        return VARIANTS[self.variant][1]

    @property
    def seed(self) -> int:
        """Common random numbers: the same noise for every method on a scenario/variant/dt."""
        return zlib.crc32(f"{self.scenario}|{self.scenario_params}|{self.variant}|{self.dt!r}".encode())

    @property
    def params_text(self) -> str:
        return ",".join(f"{k}={v:g}" for k, v in self.params)


@dataclass
class RunResult:
    """A run's table row and (when ``spec.record``) its downsampled time series."""

    row: dict[str, Any]
    series: dict[str, list[float]] | None = field(default=None)


def available_methods() -> list[str]:
    """Registered methods whose optional dependencies are installed."""
    import importlib.util

    return [
        name
        for name in REGISTRY
        if name not in OPTIONAL_METHODS or importlib.util.find_spec(OPTIONAL_METHODS[name]) is not None
    ]


def default_specs(
    methods: Sequence[str] | None = None,
    scenario_ids: Sequence[str] | None = None,
    variants: Sequence[str] | None = None,
    with_map: bool = True,
) -> list[RunSpec]:
    """The default suite: every method × scenario × variant at dt = 1 ms (clean runs recorded
    for plots), plus the Γ × dt map (filtered vs manipulability-damped DLS) on
    :data:`MAP_SCENARIOS` that are among the chosen scenarios."""
    if variants is None:  # the default suite: the physics variants where MuJoCo is installed
        import importlib.util

        physics = importlib.util.find_spec("mujoco") is not None
        variants = [v for v in DEFAULT_VARIANTS if physics or v not in PHYSICS_VARIANTS]
    methods = list(available_methods() if methods is None else methods)
    scenario_ids = list(scenarios.DEFAULT_SCENARIOS if scenario_ids is None else scenario_ids)
    for m in methods:
        if m not in REGISTRY:
            raise InvalidParameterError(f"unknown method '{m}'. Valid: {', '.join(REGISTRY)}")
    for s in scenario_ids:
        scenarios.parse_id(s)
    for v in variants:
        if v not in VARIANTS:
            raise InvalidParameterError(f"unknown variant '{v}'. Valid: {', '.join(VARIANTS)}")
    specs = [
        RunSpec(m, s, v, record=(v in ("clean", "physics")))
        for s in scenario_ids
        for v in variants
        for m in methods
    ]
    if with_map:
        for s in (s for s in MAP_SCENARIOS if s in scenario_ids):
            for dt in MAP_DTS:
                if "dls" in methods:
                    specs.append(RunSpec("dls", s, "clean", dt, group="map"))
                if "filtered" in methods:
                    specs += [
                        RunSpec("filtered", s, "clean", dt, params=(("gamma", g),), group="map")
                        for g in MAP_GAMMAS
                    ]
    return specs


def _downsample(t: np.ndarray, *arrays: np.ndarray) -> dict[str, list[float]]:
    stride = max(1, math.ceil(t.size / SERIES_POINTS))
    names = ("t", "error", "joint_speed")
    return {  # 4 significant digits: plenty for a figure, a quarter of the JSON
        name: [float(f"{x:.4g}") for x in a[::stride].tolist()]
        for name, a in zip(names, (t, *arrays), strict=True)
    }


def run_one(spec: RunSpec) -> RunResult:
    """Build the scenario and controller of ``spec``, run it and compute its metrics."""
    sc = scenarios.build(spec.scenario, None, spec.scenario_params)
    cls = spec.controller if spec.controller is not None else REGISTRY[spec.method].cls
    options: dict[str, Any] = dict(spec.params)
    limits_on = spec.variant in LIMITS_ON_VARIANTS
    if not limits_on:  # the inverses compared without joint limits (real arms default to limits on)
        options.setdefault("position_limits", False)
        options.setdefault("velocity_limits", False)
    controller = cls(sc.robot, spec.dt, task=sc.task, lam=spec.lam, **options)
    plant = None
    if spec.variant in PHYSICS_VARIANTS:
        from ...plant.mujoco import MujocoPlant

        plant = MujocoPlant(sc.robot, spec.dt, noise=spec.noise, latency=spec.delay, seed=spec.seed)
        trace = run_loop(controller, sc, plant=plant)
    else:
        trace = run_loop(controller, sc, spec.noise, spec.delay, spec.seed)
    row: dict[str, Any] = {
        "group": spec.group,
        "method": spec.method,
        "scenario": spec.scenario,
        "variant": spec.variant,
        "robot": sc.robot.name,
        "task": sc.task,
        "dt": spec.dt,
        "lam": spec.lam,
        "noise_rad": spec.noise,
        "delay_ticks": spec.delay,
        "plant": "mujoco" if plant is not None else "ideal",
        "limits": "on" if (controller.position_limits or controller.velocity_limits) else "off",
        "stops": "on" if plant is not None and plant.faults else "off",
        "params": spec.params_text,
        "gamma": dict(spec.params).get("gamma", math.nan),
        "seed": spec.seed,
    }
    row |= metrics.compute(trace, sc, spec.dt)
    series = None
    if spec.record and trace.t.size:
        qd = trace.physics.qd if trace.physics is not None else trace.u  # measured on a plant
        speed = np.abs(qd).max(axis=1)
        series = _downsample(trace.t, trace.error, speed)
    return RunResult(row, series)


#: Methods of the family sweep (the fast ones and Pink; the Python-loop peers cost 5–10 s a run).
FAMILY_METHODS = ("filtered", "dls", "pinv", "sdls", "svf", "nf", "pink")
#: Variant of the family sweep (sensor noise: its re-seeding measures the tie band).
FAMILY_VARIANT = "noise"
#: Extra noise re-seeds of the filtered inverse per family path (the tie band).
FAMILY_RESEEDS = 2


def run_family_path(
    scenario_id: str,
    params: tuple[tuple[str, float], ...],
    methods: Sequence[str] = FAMILY_METHODS,
    variant: str = FAMILY_VARIANT,
    reseeds: int = FAMILY_RESEEDS,
) -> list[RunResult]:
    """One family path (``params`` hold its ``seed``): every method on it, then the filtered
    inverse again under ``reseeds`` other noise seeds (``reseed`` r = 1 … reseeds), in this
    process, so the path and its reachability oracle are built once. Rows have group
    ``"family"`` (``"reseed"`` for the re-seeded runs) and ``path_seed``."""
    out: list[RunResult] = []
    seed = dict(params).get("seed", math.nan)
    specs = [RunSpec(m, scenario_id, variant, scenario_params=params, group="family") for m in methods]
    specs += [
        RunSpec("filtered", scenario_id, variant, scenario_params=(*params, ("reseed", float(r))), group="reseed")
        for r in range(1, reseeds + 1)
    ]
    for spec in specs:
        res = run_one(spec)
        res.row["path_seed"] = seed
        out.append(res)
    return out


def run_families(
    families: Sequence[str],
    paths: int = 30,
    methods: Sequence[str] = FAMILY_METHODS,
    jobs: int = 1,
    progress: Callable[[str], None] | None = None,
) -> list[RunResult]:
    """Every path of every family (:func:`~filtered_ik.experiments.benchmark.scenarios.family`),
    one task per path (:func:`run_family_path`), on ``jobs`` local processes; results in order."""
    tasks = [member for fam in families for member in scenarios.family(fam, paths)]
    return run_families_tasks(tasks, methods, jobs, progress)


def run_families_tasks(
    tasks: Sequence[tuple[str, tuple[tuple[str, float], ...]]],
    methods: Sequence[str] = FAMILY_METHODS,
    jobs: int = 1,
    progress: Callable[[str], None] | None = None,
) -> list[RunResult]:
    """:func:`run_families` on given (scenario id, params) family members."""
    say = progress if progress is not None else _stderr
    start = time.perf_counter()
    results: list[list[RunResult]] = [[] for _ in tasks]
    if jobs == 1:
        done = ((i, run_family_path(sid, prm, methods)) for i, (sid, prm) in enumerate(tasks))
    else:
        from joblib import Parallel, delayed

        runner = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
        done = runner(delayed(_family_indexed)(i, sid, prm, tuple(methods)) for i, (sid, prm) in enumerate(tasks))
    for k, (i, res) in enumerate(done, 1):
        results[i] = res
        seed = dict(tasks[i][1])["seed"]
        say(f"[{k}/{len(tasks)}] {tasks[i][0]} seed {seed:g} ({time.perf_counter() - start:.0f} s)")
    return [r for rs in results for r in rs]


def _family_indexed(
    i: int, scenario_id: str, params: tuple[tuple[str, float], ...], methods: tuple[str, ...]
) -> tuple[int, list[RunResult]]:
    return i, run_family_path(scenario_id, params, methods)


def _label(spec: RunSpec) -> str:
    extra = f" dt={spec.dt:g}" + (f" {spec.params_text}" if spec.params else "")
    return f"{spec.scenario} / {spec.method} / {spec.variant}{extra}"


def run_sweep(
    specs: Sequence[RunSpec],
    jobs: int = 1,
    scheduler: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[RunResult]:
    """Run ``specs`` and return their results in the order of ``specs``.

    Args:
        specs: The runs.
        jobs: Local worker processes (joblib, loky backend); 1 runs in this process.
        scheduler: Address of a Dask distributed scheduler (``tcp://host:8786``) or a
            ``distributed.Client``/``LocalCluster`` object; overrides ``jobs``.
        progress: Called with one line per finished run (default: print to stderr).
    """
    if jobs < 1:
        raise InvalidParameterError(f"jobs must be ≥ 1, got {jobs}")
    say = progress if progress is not None else _stderr
    total = len(specs)
    results: list[RunResult | None] = [None] * total
    start = time.perf_counter()

    def done(i: int, res: RunResult, k: int) -> None:
        results[i] = res
        status = res.row.get("status", "ok")
        say(f"[{k}/{total}] {_label(specs[i])}: {status} ({time.perf_counter() - start:.0f} s)")

    if scheduler is not None:
        for k, (i, res) in enumerate(_dask_map(specs, scheduler), 1):
            done(i, res, k)
    elif jobs == 1:
        for k, (i, spec) in enumerate(enumerate(specs), 1):
            done(i, run_one(spec), k)
    else:
        from joblib import Parallel, delayed

        runner = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
        for k, (i, res) in enumerate(runner(delayed(_indexed)(i, s) for i, s in enumerate(specs)), 1):
            done(i, res, k)
    return [r for r in results if r is not None]


def _indexed(i: int, spec: RunSpec) -> tuple[int, RunResult]:
    return i, run_one(spec)


def _dask_map(specs: Sequence[RunSpec], scheduler: Any) -> Iterable[tuple[int, RunResult]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InvalidParameterError(
            "--scheduler needs dask[distributed]: pip install 'filtered-ik[benchmark]'"
        ) from None
    if isinstance(scheduler, Client):
        client, own = scheduler, False
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)  # an address, or a cluster object
        except (OSError, TimeoutError) as exc:
            raise InvalidParameterError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
        own = True
    try:
        futures = client.map(_indexed, range(len(specs)), specs, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        if own:
            client.close()


def _stderr(line: str) -> None:
    print(f"benchmark: {line}", file=sys.stderr, flush=True)


def machine() -> dict[str, Any]:
    """Where and how the suite ran (machine, versions, compiled or numpy code path)."""
    import pinocchio as pin

    from ...estimator import compiled

    return {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "filtered_code_path": "compiled (numba)" if compiled.AVAILABLE else "numpy",
    }


def tidy(results: Sequence[RunResult]) -> Any:
    """The results as one pandas DataFrame, one row per run."""
    import pandas as pd

    return pd.DataFrame([r.row for r in results])


def write_text(path: Path, text: str, what: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    from ...atomic import write_atomic

    def write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    return write_atomic(path, write, what)


def write_results(results: Sequence[RunResult], out: Path, elapsed_s: float | None = None) -> dict[str, Path]:
    """Write table.csv, table.parquet, series.json and run.json into ``out`` (atomically)."""
    from ...atomic import write_atomic

    out.mkdir(parents=True, exist_ok=True)
    df = tidy(results)
    paths = {
        "csv": out / "table.csv",
        "parquet": out / "table.parquet",
        "series": out / "series.json",
        "run": out / "run.json",
    }
    write_atomic(paths["csv"], lambda p: df.to_csv(p, index=False), "benchmark CSV")
    write_atomic(paths["parquet"], lambda p: df.to_parquet(p, index=False), "benchmark Parquet")
    series = {
        f"{r.row['scenario']}|{r.row['method']}|{r.row['variant']}": r.series
        for r in results
        if r.series is not None
    }
    info = machine() | {"runs": len(results), "elapsed_s": elapsed_s}
    write_text(paths["series"], json.dumps(series), "benchmark series")
    write_text(paths["run"], json.dumps(info, indent=2), "benchmark run info")
    return paths
