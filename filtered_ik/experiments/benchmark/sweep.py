"""Sweeps: many (method, scenario, variant, dt, gains) runs, on a process pool or a Dask cluster.

Each run is a pure function of its :class:`RunSpec` (the noise RNG is seeded from the
scenario, variant and dt only, so every method sees the same noise sequence), which is what
makes the local pool (spawned worker processes tied to the parent) and a Dask cluster give
identical tables (timing columns aside). Dask was chosen over Ray because it is pure Python
and pip-installable with no daemon or object store, its ``distributed`` scheduler runs the
same ``Client.map`` code on a laptop (``LocalCluster``), over SSH, or on HPC batch systems (``dask-jobqueue``) and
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

from ...controllers.base import Controller, controller_options
from ...controllers.registry import REGISTRY
from ...controllers.registry import spec as controller_spec
from ...errors import FilteredIKError, InvalidParameterError
from ...limits.spec import build_limit, build_limits
from ...settings import REAL_ARM
from ...validation import named_options, unknown_name_message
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
#: How long ``distributed.Client`` waits for a Dask scheduler to answer (after :func:`probe_scheduler`).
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
    ``"suite"`` (the methods × scenarios table) or ``"map"`` (the Γ × dt map); ``limits``: the
    joint limits every method enforces, as specs (:mod:`filtered_ik.limits.spec`, e.g.
    ``("position", "velocity:scale=0.5")``, or ``("on",)`` for the robot's profile defaults);
    empty (the default) compares the inverses without limits."""

    method: str
    scenario: str
    variant: str = "clean"
    dt: float = 1e-3
    lam: float = REAL_ARM.lam  # the same λ for every method (filtered_ik.settings)
    params: tuple[tuple[str, Any], ...] = ()
    scenario_params: tuple[tuple[str, float], ...] = ()
    group: str = "suite"
    record: bool = False
    controller: type[Controller] | None = None
    limits: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.limits, str) or not isinstance(self.limits, Iterable):
            raise InvalidParameterError(
                f"RunSpec.limits is a tuple of limit specs, e.g. ('position', 'velocity'), got {self.limits!r}"
            )
        object.__setattr__(self, "limits", tuple(_limit_text(lim) for lim in self.limits))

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
        return ",".join(f"{k}={_text(v)}" for k, v in self.params) + (
            f"{',' if self.params else ''}limits={'+'.join(self.limits)}" if self.limits else ""
        )


COMMON_OPTIONS = ("lam", "posture_gain", "limit_damping")
"""Options every method takes in a sweep (the :class:`~filtered_ik.controllers.base.Controller`
gains a run may set; the task, limits and dt come from the scenario and the spec)."""


def check_options(method: str, options: Sequence[str], given: Iterable[str], where: str) -> None:
    """Refuse an option ``method`` does not have (``options``: its constructor's own), naming the
    valid ones; ``where``: how the user wrote it (``"--methods"``, ``"RunSpec.params"``)."""
    allowed = (*options, *COMMON_OPTIONS)
    for key in given:
        if key not in allowed:
            raise InvalidParameterError(
                f"{where} {method}:{key}=…: {method} has no option '{key}'. Valid: {', '.join(allowed)}"
            )


def _limit_text(limit: object) -> str:
    """A limit of :attr:`RunSpec.limits` as its text spec: a spec as given, a
    :class:`~filtered_ik.limits.Limit` subclass as its dotted path (built on each run's arm)."""
    from ...limits import Limit

    if isinstance(limit, str):
        return limit
    if isinstance(limit, type) and issubclass(limit, Limit):
        return f"{limit.__module__}.{limit.__qualname__}"
    raise InvalidParameterError(
        f"RunSpec.limits takes text specs KIND[:key=value] (e.g. 'position', 'velocity:scale=0.5', "
        f"'my_pkg.MyLimit:s_max=1') or Limit subclasses, got {type(limit).__name__} {limit!r}: a limit "
        "object is tied to one arm, the spec is built on each run's"
    )


def _text(v: Any) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    return f"{v:g}" if isinstance(v, float) else str(v)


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
    limits: Sequence[str] = (),
) -> list[RunSpec]:
    """The default suite: every method × scenario × variant at dt = 1 ms (clean runs recorded
    for plots), plus the Γ × dt map (filtered vs manipulability-damped DLS) on
    :data:`MAP_SCENARIOS` that are among the chosen scenarios. A method may carry options,
    ``"filtered:gamma=1e3"`` (its constructor's keyword arguments, see the registry); ``limits``
    as :attr:`RunSpec.limits`."""
    if variants is None:  # the default suite: the physics variants where MuJoCo is installed
        import importlib.util

        physics = importlib.util.find_spec("mujoco") is not None
        variants = [v for v in DEFAULT_VARIANTS if physics or v not in PHYSICS_VARIANTS]
    entries = [named_options(m, "--methods") for m in (available_methods() if methods is None else methods)]
    scenario_ids = list(scenarios.DEFAULT_SCENARIOS if scenario_ids is None else scenario_ids)
    for m, opts in entries:
        entry = controller_spec(m)  # registered, or a user's class (pkg.module.Class, entry point)
        if m in OPTIONAL_METHODS and m not in available_methods():
            raise InvalidParameterError(
                f"method '{m}' needs the package {OPTIONAL_METHODS[m]}: pip install it, or leave '{m}' out"
            )
        check_options(m, entry.options, opts, "--methods")
    methods = [m for m, _ in entries]
    params = {m: tuple(sorted(opts.items())) for m, opts in entries}
    lims = tuple(limits)
    for s in dict.fromkeys(scenario_ids):
        scenarios.check(s)  # every arm and kind, before the first run
        if lims and lims != ("on",):  # every limit spec, on every arm, before the first run
            robot = scenarios.build(s).robot
            for spec in lims:
                build_limit(spec, robot)
    for v in variants:
        if v not in VARIANTS:
            raise InvalidParameterError(unknown_name_message("variant", v, list(VARIANTS)))
        if v in PHYSICS_VARIANTS:
            import importlib.util

            if importlib.util.find_spec("mujoco") is None:
                raise InvalidParameterError(
                    f"variant '{v}' needs MuJoCo: pip install 'filtered-ik[mujoco]', or leave '{v}' out"
                )
    specs = [
        RunSpec(m, s, v, params=params[m], record=(v in ("clean", "physics")), limits=lims)
        for s in scenario_ids
        for v in variants
        for m in methods
    ]
    if with_map:
        for s in (s for s in MAP_SCENARIOS if s in scenario_ids):
            for dt in MAP_DTS:
                if "dls" in methods:
                    specs.append(RunSpec("dls", s, "clean", dt, group="map", limits=lims))
                if "filtered" in methods:
                    specs += [
                        RunSpec("filtered", s, "clean", dt, params=(("gamma", g),), group="map", limits=lims)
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
    began = time.perf_counter()
    sc = scenarios.build(spec.scenario, None, spec.scenario_params)
    if spec.controller is not None:
        cls, own = spec.controller, controller_options(spec.controller)
    else:
        entry = controller_spec(spec.method)
        cls, own = entry.cls, entry.options
    options: dict[str, Any] = dict(spec.params)
    check_options(spec.method, own, options, "RunSpec.params")
    if spec.limits == ("on",) or (not spec.limits and spec.variant in LIMITS_ON_VARIANTS):
        # the robot's profile defaults (URDF position and velocity limits): the physics variants
        options.setdefault("position_limits", True)
        options.setdefault("velocity_limits", True)
    elif spec.limits:
        options["limits"] = build_limits(spec.limits, sc.robot)
    else:  # the suite compares the inverses without joint limits (real arms default to limits on)
        options.setdefault("position_limits", False)
        options.setdefault("velocity_limits", False)
    try:
        controller = cls(sc.robot, spec.dt, task=sc.task, lam=spec.lam, **options)
    except FilteredIKError:
        raise
    except (ValueError, TypeError) as exc:  # a user's class refusing a value in its own words
        raise InvalidParameterError(f"{spec.method} ({spec.params_text or 'defaults'}): {exc}") from exc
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
        "limits": "on" if controller.limits else "off",
        "stops": "on" if plant is not None and plant.faults else "off",
        "params": spec.params_text,
        "gamma": dict(spec.params).get("gamma", math.nan),
        "seed": spec.seed,
    }
    row |= metrics.compute(trace, sc, spec.dt)
    row["run_s"] = time.perf_counter() - began  # timing (metrics.TIMING_COLUMNS)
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
    reseeds: int = FAMILY_RESEEDS,
) -> list[RunResult]:
    """:func:`run_families` on given (scenario id, params) family members (``reseeds``: as
    :func:`run_family_path`)."""
    say = progress if progress is not None else _stderr
    start = time.perf_counter()
    results: list[list[RunResult]] = [[] for _ in tasks]
    if jobs == 1:
        done = ((i, run_family_path(sid, prm, methods, reseeds=reseeds)) for i, (sid, prm) in enumerate(tasks))
    else:
        from joblib import Parallel, delayed

        runner = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
        done = runner(
            delayed(_family_indexed)(i, sid, prm, tuple(methods), reseeds) for i, (sid, prm) in enumerate(tasks)
        )
    for k, (i, res) in enumerate(done, 1):
        results[i] = res
        seed = dict(tasks[i][1])["seed"]
        say(f"[{k}/{len(tasks)}] {tasks[i][0]} seed {seed:g} ({time.perf_counter() - start:.0f} s)")
    return [r for rs in results for r in rs]


def _family_indexed(
    i: int, scenario_id: str, params: tuple[tuple[str, float], ...], methods: tuple[str, ...], reseeds: int
) -> tuple[int, list[RunResult]]:
    return i, run_family_path(scenario_id, params, methods, reseeds=reseeds)


def _label(spec: RunSpec) -> str:
    extra = f" dt={spec.dt:g}" + (f" {spec.params_text}" if spec.params or spec.limits else "")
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
        return [r for r in results if r is not None]
    cores = os.cpu_count() or 1
    if jobs > cores:
        say(f"--jobs {jobs} capped to the {cores} CPU cores of this machine (more workers only add memory)")
        jobs = cores
    if jobs == 1 or total <= 1:
        for k, (i, spec) in enumerate(enumerate(specs), 1):
            done(i, run_one(spec), k)
    else:
        for k, (i, res) in enumerate(pool_map(specs, min(jobs, total)), 1):
            done(i, res, k)
    return [r for r in results if r is not None]


def pool_map(
    specs: Sequence[Any], jobs: int, fn: Callable[[int, Any], tuple[int, Any]] | None = None
) -> Iterable[tuple[int, Any]]:
    """Run ``specs`` on ``jobs`` fresh worker processes (spawned, so no state or lock is
    inherited), each tied to this process (:func:`_tie_to_parent`): when the parent dies,
    even by ``kill -9``, its workers die with it. A worker that dies raises
    ``concurrent.futures.process.BrokenProcessPool``. ``fn(i, spec)`` (default: run the spec)
    must be importable by the workers."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_tie_to_parent, initargs=(os.getpid(),)
    )
    ok = False
    try:
        work = _indexed if fn is None else fn
        pending = {pool.submit(work, i, s) for i, s in enumerate(specs)}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)  # result() re-raises
            for fut in finished:
                yield fut.result()
        ok = True
    finally:
        pool.shutdown(wait=ok, cancel_futures=True)


#: How often a pool worker checks that its parent is still alive [s] (where PR_SET_PDEATHSIG is not available).
PARENT_POLL_S = 1.0


def _tie_to_parent(parent_pid: int) -> None:
    """Pool-worker initializer: die with the parent. On Linux the kernel sends SIGKILL when
    the parent exits (``prctl(PR_SET_PDEATHSIG)``); elsewhere, and as a second line, a daemon
    thread exits the worker once its parent pid changes (the parent died, the worker was
    re-parented)."""
    import signal
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before we got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="filtered-ik-parent-watch", daemon=True).start()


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
        if isinstance(scheduler, str):
            probe_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)  # an address, or a cluster object
        except (OSError, TimeoutError, ValueError, MemoryError) as exc:
            raise InvalidParameterError(
                f"cannot reach the Dask scheduler at {scheduler!r}: {type(exc).__name__}: {str(exc)[:200]}"
            ) from None
        own = True
        try:
            client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise InvalidParameterError(
                f"the Dask scheduler at {scheduler!r} has no workers after {WORKER_TIMEOUT_S:g} s ({exc}); "
                "start some with `dask worker ADDRESS`"
            ) from None
    try:
        futures = client.map(_indexed, range(len(specs)), specs, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        if own:
            client.close()


#: Time to open the TCP connection to a scheduler, and then for its first bytes (its handshake,
#: which a Dask scheduler sends on accept) [s]; a port that accepts and never speaks is refused.
PROBE_CONNECT_S, PROBE_FIRST_BYTES_S = 5.0, 10.0
#: Time for a scheduler to have at least one worker [s].
WORKER_TIMEOUT_S = 60.0
#: Largest first message accepted from a scheduler [bytes] (a handshake is well under 1 kB): a
#: peer claiming more is not a Dask scheduler, and its claim is not allocated.
MAX_HANDSHAKE_BYTES = 1 << 20


def parse_scheduler(address: str) -> tuple[str, int] | None:
    """(host, port) of ``tcp://host:port`` or ``host:port``; None for other schemes (tls://,
    inproc://...: passed to Dask as they are). An empty or malformed address is refused."""
    text = address.strip()
    if not text:
        raise InvalidParameterError("--scheduler is empty; give an address such as tcp://127.0.0.1:8786")
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme != "tcp":
        return None
    host, colon, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise InvalidParameterError(
            f"--scheduler '{address[:80]}' must be tcp://HOST:PORT with a port in 1…65535, e.g. tcp://127.0.0.1:8786"
        )
    return host, int(port_text)


def probe_scheduler(address: str) -> None:
    """Check, within :data:`PROBE_CONNECT_S` + :data:`PROBE_FIRST_BYTES_S` seconds, that
    ``address`` accepts a connection and then speaks like a Dask scheduler (its first
    message's length header is plausible) — before ``distributed`` is handed the address
    (it waits forever on a silent peer and allocates whatever length a garbage peer claims)."""
    import socket
    import struct

    target = parse_scheduler(address)
    if target is None:
        return
    host, port = target
    try:
        sock = socket.create_connection((host, port), timeout=PROBE_CONNECT_S)
    except OSError as exc:
        raise InvalidParameterError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    with sock:
        sock.settimeout(PROBE_FIRST_BYTES_S)
        head = b""
        try:
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise InvalidParameterError(
                        f"the server at {address!r} closed the connection without a word: not a Dask scheduler"
                    )
                head += chunk
        except TimeoutError:
            raise InvalidParameterError(
                f"the server at {address!r} accepted the connection but sent nothing in "
                f"{PROBE_FIRST_BYTES_S:g} s: not a Dask scheduler (is the address right?)"
            ) from None
        except OSError as exc:
            raise InvalidParameterError(f"cannot talk to the Dask scheduler at {address!r}: {exc}") from None
    (size,) = struct.unpack("<Q", head)
    if not 0 < size <= MAX_HANDSHAKE_BYTES:
        raise InvalidParameterError(
            f"the server at {address!r} does not speak the Dask protocol (its first message claims "
            f"{size} bytes); check the address"
        )


def _stderr(line: str) -> None:
    print(f"benchmark: {line}", file=sys.stderr, flush=True)


def code_commit() -> str:
    """The git commit of the package's source tree (``+dirty`` with uncommitted changes to
    tracked files), or ``"unknown"`` outside a git checkout (an installed wheel)."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=10
        )
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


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
        "commit": code_commit(),
        # how busy the machine was (1, 5, 15 min), read when the results are written
        "load_average": " / ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "",
    }


def tidy(results: Sequence[RunResult]) -> Any:
    """The results as one pandas DataFrame, one row per run."""
    import pandas as pd

    return pd.DataFrame([r.row for r in results])


def write_text(path: Path, text: str, what: str, inside: Path | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (``inside``: the output folder the name was
    picked in: no symbolic link below it is followed, :func:`filtered_ik.atomic.atomic_path`)."""
    from ...atomic import write_atomic

    def write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    return write_atomic(path, write, what, inside=inside)


def spec_key(spec: RunSpec) -> tuple[str, str, str, str, float, str]:
    """What identifies a run among saved results: group, method, scenario, variant, dt, options."""
    return (spec.group, spec.method, spec.scenario, spec.variant, float(spec.dt), spec.params_text)


def read_results(folder: Path, purpose: str = "") -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """The table (a pandas DataFrame), series and run.json a suite wrote into ``folder``, checked
    as data (:func:`~filtered_ik.experiments.benchmark.saved.read_results`), or one
    :class:`InvalidParameterError` naming the folder and the file (``purpose``: e.g. ``" to reuse"``)."""
    from .saved import read_results as read_checked

    return read_checked(folder, purpose)


def saved_results(folder: Path) -> tuple[dict[tuple[str, str, str, str, float, str], RunResult], dict[str, Any]]:
    """The runs a suite wrote into ``folder`` (table.parquet, series.json), keyed as
    :func:`spec_key`, and its run.json. A row is a pure function of its spec and the code, so
    a saved row stands for a rerun of the same spec on the same code (run.json's ``commit``)."""
    df, series, info = read_results(folder, " to reuse")
    out = {}
    for row in df.to_dict("records"):
        key = (row["group"], row["method"], row["scenario"], row["variant"], float(row["dt"]), row["params"] or "")
        out[key] = RunResult(row, series.get(f"{row['scenario']}|{row['method']}|{row['variant']}"))
    return out, info


def write_results(
    results: Sequence[RunResult], out: Path, elapsed_s: float | None = None, extra: dict[str, Any] | None = None
) -> dict[str, Path]:
    """Write table.csv, table.parquet, series.json and run.json (plus ``extra`` keys) into ``out``
    (atomically)."""
    from ...atomic import write_atomic

    out.mkdir(parents=True, exist_ok=True)
    df = tidy(results)
    paths = {
        "csv": out / "table.csv",
        "parquet": out / "table.parquet",
        "series": out / "series.json",
        "run": out / "run.json",
    }
    write_atomic(paths["csv"], lambda p: df.to_csv(p, index=False), "benchmark CSV", inside=out)
    write_atomic(paths["parquet"], lambda p: df.to_parquet(p, index=False), "benchmark Parquet", inside=out)
    series = {
        f"{r.row['scenario']}|{r.row['method']}|{r.row['variant']}": r.series
        for r in results
        if r.series is not None
    }
    info = machine() | {"runs": len(results), "elapsed_s": elapsed_s} | (extra or {})
    write_text(paths["series"], json.dumps(series), "benchmark series", inside=out)
    write_text(paths["run"], json.dumps(info, indent=2), "benchmark run info", inside=out)
    return paths
