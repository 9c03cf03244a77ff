"""The ``filtered-ik`` command line.

Errors end as one line on stderr (``filtered-ik: error: ...``) and a non-zero exit status:
2 for bad arguments or input, 1 for a run that stopped early, 130 for Ctrl-C. Every number is
checked when the arguments are parsed (finite, in range) and every output path (format,
folder, not an input) before anything runs.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, NoReturn

import numpy as np

from .errors import FilteredIKError, FilteredIKWarning, InvalidParameterError
from .validation import MAX_LATENCY_TICKS

EXIT_INPUT = 2
EXIT_RUN = 1
EXIT_INTERRUPT = 130
#: Longest error line printed [characters] (a message listing a big tree's frames is cut).
MAX_ERROR_CHARS = 400

DESCRIPTION = "Singularity-robust kinematic control of robot arms with the filtered inverse (MED 2013)."
EPILOG = """examples:
  filtered-ik paper --out results                      the paper's Figs. 6-8, CSV logs, summary
  filtered-ik run --trajectory paper-2 --controller dls --csv run.csv
  filtered-ik run --robot panda --task pose --trajectory circle --radius 0.1 --npz c.npz
  filtered-ik run --q0 -0.5,1.2,-2.8 --trajectory line --end 0.3,-0.1,0.2
  filtered-ik compare --controllers "filtered,filtered:gamma=1e3,dls" --plot cmp.png
  filtered-ik view c.npz --html c.html
  filtered-ik robots

exit status: 0 done, 1 a run stopped early, 2 bad input, 130 interrupted (Ctrl-C)."""


class _Parser(argparse.ArgumentParser):
    #: Option strings, of every parser and sub-command built with this class, that take a value
    #: (so that ``--q0 -1,2,3`` can be told from an option; see :func:`join_negative_values`).
    value_options: ClassVar[set[str]] = set()

    def add_argument(self, *names: str, **kwargs: Any) -> argparse.Action:
        action = super().add_argument(*names, **kwargs)
        if action.option_strings and action.nargs != 0:
            _Parser.value_options.update(action.option_strings)
        return action

    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        self.exit(EXIT_INPUT, f"{self.prog}: error: {_cap(message)} (see --help)\n")


def _cap(message: str) -> str:
    """One line of at most :data:`MAX_ERROR_CHARS` characters, long digit runs shortened."""
    from .validation import shorten_numbers

    one = shorten_numbers(" ".join(str(message).split()))
    return one if len(one) <= MAX_ERROR_CHARS else one[: MAX_ERROR_CHARS - 1] + "…"


def _float(text: str) -> float:
    """One decimal number, strictly (no ``0_4``, no 400-digit literal; see
    :func:`filtered_ik.validation.parse_number`)."""
    from .validation import parse_number

    try:
        return parse_number(text, "value")
    except InvalidParameterError:
        raise ValueError(text) from None


def _floats(text: str) -> list[float]:
    """Comma-separated finite numbers (spaces around commas allowed, not inside a number)."""
    try:
        vals = [_float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, e.g. 0.1,0.2,0.3; got '{_cap(text)}'"
        ) from None
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got '{_cap(text)}'")
    return vals


def _vector3(text: str) -> list[float]:
    vals = _floats(text)
    if len(vals) != 3:
        raise argparse.ArgumentTypeError(f"expected 3 comma-separated numbers x,y,z [m], got '{_cap(text)}'")
    return vals


def _number(lo: float, hi: float, unit: str = "", *, lo_open: bool = True) -> Callable[[str], float]:
    """A parse-time type: a finite float in (lo, hi] (or [lo, hi] when ``lo_open`` is False)."""

    def parse(text: str) -> float:
        try:
            x = _float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid float value: '{_cap(text)}'") from None
        ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi
        if not ok:
            u = f" [{unit}]" if unit else ""
            left = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(
                f"must be a finite number in {left}{lo:g}, {hi:g}]{u}, got '{_cap(text)}'"
            )
        return x

    return parse


def _count(lo: int, hi: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            if not re.fullmatch(r"\s*[+-]?[0-9]{1,30}\s*", text):  # ASCII digits, no 1_000
                raise ValueError(text)
            k = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got '{_cap(text)}'") from None
        if not lo <= k <= hi:
            raise argparse.ArgumentTypeError(f"must be a whole number in [{lo}, {hi}], got {k}")
        return k

    return parse


def _names(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got '{text}'")
    return names


def _on_off(text: str) -> bool:
    if text.lower() == "on":
        return True
    if text.lower() == "off":
        return False
    raise argparse.ArgumentTypeError(f"expected on or off, got '{_cap(text)}'")


def _output_file(text: str) -> Path:
    """An output file name: refused at parse time when it ends in a path separator (``newdir/``
    names a folder; it used to be written as a file called ``newdir``)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a file name, got ''")
    if text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(
            f"'{_cap(text)}' ends in '/', i.e. names a folder; give a file name (e.g. {text.rstrip('/')}/run.csv)"
        )
    return Path(text)


def _out_folder(text: str) -> Path:
    """An output folder: refused at parse time when empty (``Path('')`` would mean '.')."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got ''")
    return Path(text)


def _dt(text: str) -> float:
    """``--dt``: :func:`filtered_ik.validation.control_period`, the rule the API applies too."""
    from .validation import MAX_DT, MIN_DT

    return _number(MIN_DT, MAX_DT, "s", lo_open=False)(text)


_DT = _dt  # 1 µs … 1 s control periods, both ends included
_DURATION = _number(0.0, 1e7, "s")
_GAIN = _number(0.0, 1e15)
_PERIOD = _number(1e-3, 1e7, "s")
_LENGTH = _number(0.0, 1e3, "m")


def _add_robot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot", default="zebra_zero", help="bundled arm name (see `filtered-ik robots`) [zebra_zero]"
    )
    p.add_argument("--urdf", type=Path, help="load this URDF instead of a bundled arm")
    p.add_argument("--tip", help="controlled frame (default: the arm's tool frame / URDF leaf)")


def _add_run_args(p: argparse.ArgumentParser) -> None:
    _add_robot_args(p)
    p.add_argument("--task", default="position", help="position (m=3) or pose (m=6) [position]")
    p.add_argument(
        "--trajectory",
        default="paper-2",
        help="paper-1, paper-2, paper-3, circle, line, singular, or a waypoint file (.csv/.json) [paper-2]",
    )
    p.add_argument("--dt", type=_DT, default=1e-3, help="control period [s], 1e-6…1 [0.001]")
    p.add_argument("--duration", type=_DURATION, help="simulated time [s] [the trajectory's own, 30 for paper-*]")
    p.add_argument(
        "--q0",
        type=_floats,
        help="start configuration, comma-separated [rad or m]; negative values work "
        "(--q0 -1,1.5,-3) [the arm's default q0, see `filtered-ik robots`]",
    )
    p.add_argument(
        "--gamma",
        type=_GAIN,
        default=None,
        help="filter gain Γ [1/(m² s)] [zebra_zero: the paper's 1.5e5; real arms: 10/dt, 1e4 at 1 kHz]",
    )
    p.add_argument("--lam", type=_GAIN, default=None, help="Cartesian gain λ [1/s] [the profile's: 5]")
    p.add_argument("--alpha0", type=_GAIN, default=None, help="DLS damping scale α₀ [m²] [the profile's: 0.03]")
    p.add_argument("--w0", type=_GAIN, default=None, help="DLS neighbourhood w₀ [m³] [the profile's: 1e-3]")
    p.add_argument("--law", default="composite", help="filter law: composite, right, left [composite]")
    p.add_argument("--integrator", default="exact", help="filter integrator: exact or euler [exact]")
    p.add_argument(
        "--log-every",
        type=_count(1, 10**9),
        default=1,
        help="log every N-th tick (long runs; every tick is simulated, the last is always logged) [1]",
    )
    p.add_argument(
        "--unmodified",
        dest="modified",
        action="store_false",
        help="filtered inverse: command u = Θ v instead of the modified law (47)",
    )
    p.add_argument(
        "--posture-gain",
        type=_number(0.0, 1e15, "1/s", lo_open=False),
        default=1.0,
        help="null-space posture gain k₀ for redundant arms [1/s] [1]",
    )
    p.add_argument(
        "--limits",
        type=_on_off,
        default=None,
        help="enforce joint position and velocity limits: on|off [on, except zebra_zero (the paper's model)]",
    )
    p.add_argument(
        "--limit",
        action="append",
        metavar="KIND[:k=v]",
        help="a limit to enforce, repeatable, instead of --limits: position[:margin=M:gain=G], "
        "velocity[:scale=S], acceleration:acceleration=A [rad/s²], a kind a package registers "
        "(entry point filtered_ik.limits) or pkg.module.Class; e.g. --limit position --limit velocity:scale=0.5",
    )
    p.add_argument("--radius", type=_LENGTH, default=0.1, help="circle radius [m] [0.1]")
    p.add_argument("--period", type=_PERIOD, default=10.0, help="circle period [s] [10]")
    p.add_argument(
        "--center",
        type=_vector3,
        help="circle centre x,y,z [m] (default: tip at "
        "q0 minus one radius along x, so the circle starts at the tip)",
    )
    p.add_argument("--normal", type=_vector3, default=[0.0, 0.0, 1.0], help="circle plane normal x,y,z [0,0,1]")
    p.add_argument("--end", type=_vector3, help="line end point x,y,z [m] (default: tip at q0 + 0.1 m along x)")
    _add_plant_args(p)


#: The plant's options, one row each: (flag, type, default, help); in the help's order.
_PLANT_OPTIONS: tuple[tuple[str, Callable[[str], Any], object, str], ...] = (
    (
        "--plant",
        str,
        "ideal",
        "ideal (q̇ = u), kinematic (q̇ = u with --noise/--latency) or mujoco (physics; "
        "pip install 'filtered-ik[mujoco]') [ideal]",
    ),
    ("--noise", _number(0.0, 1e3, "rad", lo_open=False), 0.0, "sensor noise std on each joint [rad] [0]"),
    (
        "--latency",
        _count(0, MAX_LATENCY_TICKS),
        0,
        f"command latency [ticks], 0…{MAX_LATENCY_TICKS} and shorter than the run [0]",
    ),
    ("--seed", _count(0, 2**32 - 1), 0, "seed of the sensor noise, 0…2³²−1 [0]"),
    ("--interface", str, "servo", "mujoco actuators: servo (position + feed-forward) or velocity [servo]"),
    ("--bandwidth", _number(0.0, 1e6, "Hz"), 10.0, "mujoco servo bandwidth [Hz] [10]"),
    ("--substeps", _count(1, 10_000), 1, "mujoco physics steps per control period [1]"),
    (
        "--armature",
        _number(0.0, 1e6, "kg·m²", lo_open=False),
        0.1,
        "mujoco reflected rotor inertia per joint [kg·m²] [0.1]",
    ),
    (
        "--joint-damping",
        _number(0.0, 1e9, "N·m·s/rad", lo_open=False),
        None,
        "mujoco viscous damping per joint [N·m·s/rad] [URDF's]",
    ),
    ("--torque-limits", _on_off, True, "mujoco: clip torques to the URDF effort (on/off) [on]"),
    (
        "--effort-scale",
        _number(0.0, 1e3),
        1.0,
        "mujoco: torque limits = this × the URDF effort (< 1: a weaker arm) [1]",
    ),
    ("--joint-limits", _on_off, True, "mujoco: enforce the URDF joint limits (on/off) [on]"),
    (
        "--stops",
        _on_off,
        None,
        "mujoco: the servo's safety stops (following error, joint speed, torque rate) end the run as a "
        "fault (on/off) [on for real arms]",
    ),
    ("--anti-windup", _on_off, True, "mujoco: the servo's anti-windup (on/off) [on]"),
)


def _add_plant_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("plant (what the commands drive; see filtered_ik.plant)")
    for flag, kind, default, text in _PLANT_OPTIONS:
        g.add_argument(flag, type=kind, default=default, help=text)


def _add_viewer_args(p: argparse.ArgumentParser, *, live: bool = True) -> None:
    """The replay viewer's options: ``--view`` (when the command can also run without it),
    ``--host`` and ``--open``."""
    if live:
        p.add_argument("--view", action="store_true", help="replay in a live meshcat viewer")
    p.add_argument("--host", default="127.0.0.1", help="live viewer address [127.0.0.1]")
    p.add_argument("--open", action="store_true", help="open the live viewer in a browser")


def _controller_names() -> str:
    """The registered controllers, for the help texts (the registry is the one list)."""
    from .controllers.registry import REGISTRY

    return ", ".join(REGISTRY)


def build_parser() -> argparse.ArgumentParser:
    from .version import __version__

    fmt = argparse.RawDescriptionHelpFormatter
    parser = _Parser(prog="filtered-ik", description=DESCRIPTION, epilog=EPILOG, formatter_class=fmt)
    parser.add_argument("--version", action="version", version=f"filtered-ik {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser(
        "run", help="simulate one controller on one trajectory", epilog=EPILOG, formatter_class=fmt
    )
    _add_run_args(run)
    run.add_argument("--controller", default="filtered", help=f"one of {_controller_names()} [filtered]")
    run.add_argument("--csv", type=_output_file, help="write the log as CSV")
    run.add_argument("--npz", type=_output_file, help="write the log as NPZ (for `filtered-ik view`)")
    run.add_argument("--plot", type=_output_file, help="write a figure (‖e‖ and w against time)")
    run.add_argument("--html", type=_output_file, help="write a self-contained HTML replay")
    _add_viewer_args(run)

    paper = sub.add_parser("paper", help="reproduce the paper's Figs. 6–8 into a folder")
    paper.add_argument("--out", type=_out_folder, default=Path("results"), help="output folder [results]")
    paper.add_argument("--dt", type=_DT, default=1e-3, help="control period [s], 1e-6…1 [0.001]")
    paper.add_argument("--no-html", action="store_true", help="skip the HTML replays")
    paper.add_argument(
        "--plant", default="ideal", help="ideal (q̇ = u, the paper) or mujoco (the Zebra's dynamics) [ideal]"
    )

    sub.add_parser("robots", help="list the bundled arms")

    compare = sub.add_parser(
        "compare", help="several controllers side by side, one scene", epilog=EPILOG, formatter_class=fmt
    )
    _add_run_args(compare)
    compare.add_argument(
        "--controllers",
        default="filtered,dls",
        help="comma-separated controllers, each optionally with its own gains: "
        f'"filtered,filtered:gamma=1e3,dls:alpha0=0.01"; controllers: {_controller_names()} [filtered,dls]',
    )
    compare.add_argument("--html", type=_output_file, help="write a self-contained HTML replay")
    compare.add_argument("--plot", type=_output_file, help="write a figure of all runs")
    _add_viewer_args(compare)

    view = sub.add_parser("view", help="replay saved .npz logs in the viewer")
    view.add_argument("logs", nargs="+", type=Path, help="logs written by `run --npz`")
    view.add_argument("--html", type=_output_file, help="write a self-contained HTML replay instead")
    _add_viewer_args(view, live=False)
    view.add_argument("--speed", type=_number(0.0, 1e3), default=1.0, help="playback speed [1]")

    from .servo.teleop_cli import add_teleop_parser

    add_teleop_parser(sub, _number, _count)

    bench = sub.add_parser("bench", help="µs per controller step next to the Pinocchio floor")
    bench.add_argument("--json", type=_output_file, help="also write the results as JSON")
    bench.add_argument("--calls", type=_count(1, 10**7), default=2000, help="calls per repeat, >= 1 [2000]")
    bench.add_argument("--repeats", type=_count(1, 1000), default=5, help="repeats, >= 1 [5]")
    bench.add_argument(
        "--row", action="append", metavar="ROBOT:TASK", help="time this arm and task instead (repeatable)"
    )
    bench.add_argument("--no-cold-start", action="store_true", help="skip the fresh-process start-up timings")

    suite = sub.add_parser("benchmark", help="the singularity benchmark: methods × scenarios sweep into a folder")
    suite.add_argument(
        "--out", type=_out_folder, required=True, help="output folder (table.md, table.csv/.parquet, plots/)"
    )
    from .experiments.benchmark.scenarios import DEFAULT_SCENARIOS, KINDS

    suite.add_argument(
        "--methods",
        type=_names,
        help=f"comma-separated controllers, of {_controller_names()}, each optionally with options, e.g. "
        "filtered,filtered:gamma=1e3,dls [all installed]",
    )
    suite.add_argument(
        "--scenarios",
        type=_names,
        help=f"comma-separated ARM:KIND ids, ARM a bundled arm or URDF, KIND one of {', '.join(KINDS)} "
        f"[the default suite: {','.join(DEFAULT_SCENARIOS)}]",
    )
    suite.add_argument(
        "--limit",
        action="append",
        metavar="KIND[:k=v]",
        help="joint limits every method enforces, repeatable (as run --limit; 'on' = the URDF position and "
        "velocity limits) [none: the inverses compared without limits]",
    )
    suite.add_argument(
        "--variants",
        type=_names,
        help="comma-separated: clean, noise, delay (ideal plant, limits off); physics, physics-noise, "
        "physics-delay (MuJoCo plant, real-arm defaults: limits on, servo stops on; extra mujoco), "
        "physics-nolimits [clean,noise,delay,physics,physics-noise,physics-delay; the physics ones where MuJoCo "
        "is installed]",
    )
    suite.add_argument("--no-map", action="store_true", help="skip the Γ × dt map runs")
    suite.add_argument("--jobs", type=_count(1, 256), default=1, help="local worker processes [1]")
    suite.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786): run the sweep there")
    suite.add_argument(
        "--reuse",
        metavar="DIR",
        help="keep the rows of the same runs from this earlier --out folder instead of running them again "
        "(checked as data first: a folder that is not a complete, well-formed result set is refused)",
    )
    suite.add_argument(
        "--rerun", type=_names, default=[], help="with --reuse: methods to run again all the same, e.g. filtered"
    )
    from .servo.cli import add_parser as add_servo_parser

    add_servo_parser(sub)  # filtered-ik servo (filtered_ik/servo/cli.py)
    return parser


# -- commands -----------------------------------------------------------------------------------
def _robot(args: argparse.Namespace) -> Any:
    from .robot.bundled import load_robot

    return load_robot(args.urdf if args.urdf is not None else args.robot, tip=args.tip)


#: ``--controllers`` option keys every controller takes (others come from the registry).
_COMMON_RUN_OPTIONS = ("lam", "posture_gain")


def parse_run_spec(text: str) -> tuple[str, dict[str, str]]:
    """``"filtered:gamma=1e3:law=right"`` → (``"filtered"``, {"gamma": "1e3", "law": "right"}):
    checked by :func:`~filtered_ik.validation.named_options`, values kept as written (labels)."""
    from .validation import named_options

    name, _ = named_options(text, "--controllers entry")
    written = (opt.partition("=") for opt in text.strip().split(":")[1:])
    return name, {key.strip().replace("-", "_"): value.strip() for key, _, value in written}


def _override_value(name: str, key: str, text: str) -> object:
    """A per-run option's value (:func:`~filtered_ik.validation.option_value`: on/off, a
    number, or text for the constructor to check)."""
    from .validation import option_value

    return option_value(text, f"{name}:{key}")


def _controller(name: str, robot: Any, args: argparse.Namespace, overrides: dict[str, str] | None = None) -> Any:
    """Build controller ``name`` from the registry: the common options, every option the
    registry lists for it that this command line has a flag for, then the per-run
    ``overrides`` (``filtered:gamma=1e3``)."""
    from .controllers.registry import REGISTRY, spec
    from .validation import unknown_name_message

    entry = spec(name)
    kwargs: dict[str, Any] = {"task": args.task, "lam": args.lam, "posture_gain": args.posture_gain}
    if getattr(args, "limit", None):
        if args.limits is not None:
            raise InvalidParameterError("give either --limits on|off or --limit KIND[:k=v] (repeatable), not both")
        from .limits.spec import build_limits

        kwargs["limits"] = build_limits(args.limit, robot)
    else:
        kwargs["position_limits"] = kwargs["velocity_limits"] = args.limits
    kwargs.update({opt: getattr(args, opt) for opt in entry.options if getattr(args, opt, None) is not None})
    allowed = (*_COMMON_RUN_OPTIONS, *entry.options)
    for key, text in (overrides or {}).items():
        if key not in allowed:
            raise InvalidParameterError(unknown_name_message(f"option of controller '{name}'", key, allowed))
        kwargs[key] = _override_value(name, key, text)
    if name in REGISTRY:
        return entry.cls(robot, args.dt, **kwargs)
    try:  # a user's class (pkg.module.Class, entry point): its own refusal of a value, on one line
        return entry.cls(robot, args.dt, **kwargs)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, FilteredIKError):
            raise
        raise InvalidParameterError(f"controller '{name}': {type(exc).__name__}: {exc}") from exc


def run_label(name: str, overrides: dict[str, str]) -> str:
    """Legend label of a run: ``filtered`` or ``filtered (gamma=1e3)``."""
    return name + (f" ({', '.join(f'{k}={v}' for k, v in overrides.items())})" if overrides else "")


class _Progress:
    """Progress of a long run on stderr: silent for the first ``quiet`` seconds, then at most
    one update per second (one rewritten line on a terminal, else one line per update)."""

    def __init__(self, label: str, dt: float, quiet: float = 2.0) -> None:
        self.label, self.dt, self.quiet = label, dt, quiet
        self.t0 = self.last = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if now - self.t0 < self.quiet or (now - self.last < 1.0 and done < total):
            return
        self.last = now
        eta = (now - self.t0) * (total - done) / max(done, 1)
        sim, end = (done - 1) * self.dt, (total - 1) * self.dt  # [s] simulated so far / in all
        text = (
            f"  {self.label}: {100.0 * done / total:5.1f}% ({sim:.6g} of {end:.6g} s simulated, "
            f"{now - self.t0:.0f} s elapsed, ~{eta:.0f} s left)"
        )
        print(("\r" + text) if self.tty else text, end="" if self.tty else "\n", file=sys.stderr, flush=True)
        self.shown = True

    def close(self) -> None:
        if self.shown and self.tty:
            print(file=sys.stderr)


def _simulate_runs(args: argparse.Namespace, specs: Sequence[str]) -> tuple[Any, list[Any]]:
    """(the robot, one log per run spec)."""
    from .sim.runner import simulate
    from .trajectories.scenarios import resolve_trajectory

    robot = _robot(args)
    if robot.tip_chosen:
        print(
            f"robot {robot.name}: {robot.dof} DoF ({', '.join(robot.joint_names)}), tip '{robot.tip}' "
            "chosen automatically (the URDF's only leaf link; --tip to choose another)"
        )
    _check_outputs_against_robot(args, robot)
    if args.duration is not None:  # a run that cannot fit is refused before the controllers compile
        _check_run_memory(args, robot)
    parsed = [parse_run_spec(s) for s in specs]
    _compile_notice()  # armed before the controllers are built: building one compiles
    controllers = [_controller(n, robot, args, o) for n, o in parsed]
    labels = [run_label(n, o) for n, o in parsed]
    for i, lab in enumerate(labels):  # same controller, same gains twice: still tell them apart
        if labels[:i].count(lab):
            labels[i] = f"{lab} #{labels[:i].count(lab) + 1}"
    q0 = robot.default_q0 if args.q0 is None else np.asarray(args.q0, float)
    traj, q0 = resolve_trajectory(
        args.trajectory,
        robot,
        q0,
        task=args.task,
        explicit_q0=args.q0 is not None,
        radius=args.radius,
        period=args.period,
        normal=args.normal,
        center=args.center,
        end=args.end,
    )
    logs = []
    duration = args.duration if args.duration is not None else traj.duration
    if getattr(args, "html", None) or getattr(args, "view", False):
        from .viz.scene import check_replayable

        check_replayable(robot, duration)  # a replay that cannot be drawn fails before the run
    if duration is not None and math.isfinite(duration):
        share, radius = unreachable_share(robot, traj.position(np.linspace(0.0, duration, 1001)))
        if share > 0:
            warnings.warn(
                f"the target lies beyond {robot.name}'s reach (it stays within {radius:.3g} m of its first "
                f"joint) for {100 * share:.0f}% of the run: the tip cannot follow it there"
                + (" (the run will count as failed)" if share > UNREACHABLE_FAIL_SHARE else ""),
                FilteredIKWarning,
                stacklevel=2,
            )
    for ctrl, label in zip(controllers, labels, strict=True):
        plant = _plant(args, robot, ctrl.dt)  # built first: the message below means the run starts
        if duration is not None:
            print(
                f"simulating {robot.name} / {label} / {args.trajectory}: {duration:g} s at dt = {ctrl.dt:g} s ...",
                flush=True,
            )
        progress = _Progress(label, ctrl.dt)
        try:
            log = simulate(
                ctrl,
                traj,
                q0,
                args.duration,
                meta={"trajectory": args.trajectory, "label": label},
                log_every=args.log_every,
                progress=progress,
                plant=plant,
                required_torque=plant is None,
            )
        finally:
            progress.close()
        logs.append(log)
    return robot, logs


#: A run whose target lies beyond the arm's reach bound for more than this share of its ticks
#: is a failed run (exit status 1): the request was impossible (``--radius 5`` on a Panda).
UNREACHABLE_FAIL_SHARE = 0.5


def unreachable_share(robot: Any, targets: np.ndarray) -> tuple[float, float]:
    """(share of ``targets`` [m] outside ``robot.reach_bound()``, its radius [m])."""
    centre, radius = robot.reach_bound()
    if not math.isfinite(radius) or len(targets) == 0:
        return 0.0, radius
    far = np.linalg.norm(np.asarray(targets, float) - centre, axis=1) > radius
    return float(far.mean()), radius


def _unreachable_failure(robot: Any, log: Any) -> int:
    """One summary line when the target was out of reach; :data:`EXIT_RUN` when for more
    than :data:`UNREACHABLE_FAIL_SHARE` of the run, else 0."""
    share, radius = unreachable_share(robot, log.p_des)
    if share == 0:
        return 0
    line = (
        f"the target was beyond the arm's reach (over {radius:.3g} m from its first joint) for "
        f"{100 * share:.1f}% of the run"
    )
    if share > UNREACHABLE_FAIL_SHARE:
        print(f"filtered-ik: error: {line}: the request is impossible for this arm", file=sys.stderr)
        return EXIT_RUN
    print(f"  {line}")
    return 0


def _compile_notice() -> None:
    """One line on stderr when numba starts compiling a kernel (a cold cache), once."""
    from .estimator.jit_cache import compile_notice

    compile_notice()


def _check_run_memory(args: argparse.Namespace, robot: Any) -> None:
    """Refuse a run whose log and plant trace would not fit in memory (as ``simulate`` does),
    before the controllers are built: building one may compile kernels for minutes."""
    from .plant import KinematicPlant
    from .sim.runner import check_run_memory

    plant = _plant(args, robot, args.dt)
    check_run_memory(
        plant if plant is not None else KinematicPlant(robot, args.dt, record=False),
        args.duration,
        log_every=args.log_every,
    )


def _plant(args: argparse.Namespace, robot: Any, dt: float) -> Any:
    """The plant the flags ask for (None: simulate's own q̇ = u loop)."""
    from .plant import make_plant
    from .validation import choice

    kind = choice(args.plant, ("ideal", "kinematic", "mujoco"), "plant")
    common = {"noise": args.noise, "latency": args.latency, "seed": args.seed}
    if kind != "mujoco":
        return make_plant(kind, robot, dt, **common)
    return make_plant(
        "mujoco",
        robot,
        dt,
        interface=args.interface,
        bandwidth=args.bandwidth,
        substeps=args.substeps,
        armature=args.armature,
        joint_damping=args.joint_damping,
        torque_limits=args.torque_limits,
        effort_scale=args.effort_scale,
        joint_limits=args.joint_limits,
        faults=args.stops,
        anti_windup=args.anti_windup,
        **common,
    )


def _print_summary(log: Any) -> None:
    meta = log.meta
    print(
        f"{meta['robot']} / {meta.get('label', meta['controller'])} / {meta['trajectory']} "
        f"({meta['task']} task, dt = {meta['dt']:g} s, {meta['duration']:g} s)"
    )
    for line in log.summary().lines():
        print("  " + line)


def _write_outputs(logs: list[Any], args: argparse.Namespace) -> None:
    """Write every output, then say so (a stdout that fails — a closed pipe — cannot cost
    the files)."""
    from .sim.io import save_csv, save_npz
    from .viz.plotting import plot_logs

    log = logs[0]
    wrote: list[str] = []
    if getattr(args, "csv", None):
        wrote.append(str(save_csv(log, args.csv)))
    if getattr(args, "npz", None):
        wrote.append(str(save_npz(log, args.npz)))
    if getattr(args, "plot", None):
        plot_logs(logs, args.plot, str(log.meta["trajectory"]))
        wrote.append(str(args.plot))
    if getattr(args, "html", None):
        from .viz.viewer import export_html

        wrote.append(str(export_html(logs, args.html)))
    for path in wrote:
        print(f"wrote {path}")


def _report(logs: list[Any], args: argparse.Namespace) -> None:
    """The summaries, then the outputs — written even when printing the summaries fails."""
    try:
        for log in logs:
            _print_summary(log)
    finally:
        _write_outputs(logs, args)


_OUTPUT_OPTIONS = ("csv", "npz", "plot", "html", "json")


def _check_outputs(args: argparse.Namespace, inputs: Sequence[tuple[str, Any]] = ()) -> None:
    """Before anything runs: every output writable, of a known format, and none of them an
    input or another output."""
    from .atomic import check_distinct, check_writable

    outputs = [(f"--{name}", getattr(args, name)) for name in _OUTPUT_OPTIONS if getattr(args, name, None)]
    for what, path in outputs:
        check_writable(path, what)
    if getattr(args, "plot", None) is not None:
        from .viz.plotting import check_figure_format

        check_figure_format(args.plot)
    check_distinct(outputs, [(w, p) for w, p in inputs if p is not None])
    if getattr(args, "view", False) or (args.command == "view" and not args.html):
        from .viz.server import check_host

        args.host = check_host(args.host)  # before any run: a bad address must not cost the run


def _check_outputs_against_robot(args: argparse.Namespace, robot: Any) -> None:
    """Once the robot is loaded (before the run): no output is its URDF or one of the URDF's
    mesh files, and a replay's meshes are within the size limits."""
    from .atomic import check_distinct
    from .viz.geometry import check_mesh_sizes, urdf_mesh_files

    outputs = [(f"--{name}", getattr(args, name)) for name in _OUTPUT_OPTIONS if getattr(args, name, None)]
    urdf = Path(robot.urdf_path)
    meshes = urdf_mesh_files(urdf, robot.package_dirs)
    check_distinct(outputs, [("URDF", urdf), *((f"mesh of {urdf.name}", m) for m in meshes)])
    if getattr(args, "html", None) or getattr(args, "view", False):
        check_mesh_sizes(urdf, robot.package_dirs)


def _run_inputs(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """The files a run/compare reads: the URDF and a waypoint file."""
    files: list[tuple[str, Any]] = [("--urdf", args.urdf)]
    for what, value in (("--trajectory", args.trajectory), ("--robot", args.robot)):
        if value and Path(value).is_file():
            files.append((what, value))
    return files


def cmd_run(args: argparse.Namespace) -> int:
    from .sim.log import SimulationError, SimulationInterrupted

    _check_outputs(args, _run_inputs(args))
    try:
        robot, logs = _simulate_runs(args, [args.controller])
    except SimulationInterrupted as exc:
        _save_partial(exc.log, args)
        print("filtered-ik: interrupted; partial log saved", file=sys.stderr)
        return EXIT_INTERRUPT
    except SimulationError as exc:
        _save_partial(exc.log, args)
        print(f"filtered-ik: error: {exc} (log up to that step saved)", file=sys.stderr)
        return EXIT_RUN
    _report(logs, args)
    status = _unreachable_failure(robot, logs[0])
    if args.view:
        from .viz.viewer import play_live

        play_live(logs, host=args.host, open_browser=args.open)
    return status


def _save_partial(log: Any, args: argparse.Namespace) -> None:
    from .sim.io import save_csv, save_npz

    if getattr(args, "csv", None):
        save_csv(log, args.csv)
    if getattr(args, "npz", None):
        save_npz(log, args.npz)


def cmd_paper(args: argparse.Namespace) -> int:
    import time

    from .experiments.paper import run_paper
    from .validation import choice, positive

    positive(args.dt, "dt", "s")
    t0 = time.perf_counter()
    choice(args.plant, ("ideal", "mujoco"), "plant")
    _compile_notice()
    paths = run_paper(args.out, dt=args.dt, html=not args.no_html, plant=args.plant)
    for p in paths:
        print(f"wrote {p}")
    print((Path(args.out) / "summary.md").read_text(encoding="utf-8"))
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_robots(args: argparse.Namespace) -> int:
    from .robot.bundled import BUNDLED_ARMS, load_robot

    print(f"{'name':<12}{'DoF':>4}  {'tip':<24}description")
    for name, arm in BUNDLED_ARMS.items():
        try:
            dof: object = load_robot(name).dof
        except FilteredIKError as exc:
            dof = f"? ({exc})"
        print(f"{name:<12}{dof!s:>4}  {arm.tip:<24}{arm.description}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    names = [n for n in args.controllers.split(",") if n.strip()]
    if not names:
        raise InvalidParameterError("--controllers needs at least one name, e.g. filtered,dls")
    _check_outputs(args, _run_inputs(args))
    robot, logs = _simulate_runs(args, names)
    _report(logs, args)
    status = _unreachable_failure(robot, logs[0])  # one target for all runs
    if args.view:
        from .viz.viewer import play_live

        play_live(logs, host=args.host, open_browser=args.open)
    return status


def cmd_view(args: argparse.Namespace) -> int:
    from .sim.io import load_npz
    from .validation import positive

    positive(args.speed, "speed")
    _check_outputs(args, [("log", p) for p in args.logs])
    logs = [load_npz(p) for p in args.logs]
    if args.html:
        from .viz.scene import robot_for

        for log in logs[:1]:  # runs side by side share one robot: its URDF and meshes are inputs too
            _check_outputs_against_robot(args, robot_for(log))
        from .viz.viewer import export_html

        print(f"wrote {export_html(logs, args.html, speed=args.speed)}")
        return 0
    from .viz.viewer import play_live

    play_live(logs, host=args.host, open_browser=args.open, speed=args.speed)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .experiments.bench import ROWS, parse_row
    from .experiments.bench import main as bench_main

    _check_outputs(args)
    rows = [parse_row(r) for r in args.row] if args.row else ROWS
    return bench_main(args.calls, args.repeats, args.json, rows, cold=not args.no_cold_start)


def cmd_benchmark(args: argparse.Namespace) -> int:
    from .experiments.benchmark.suite import run_benchmark

    _compile_notice()
    paths = run_benchmark(
        args.out,
        methods=args.methods,
        scenario_ids=args.scenarios,
        jobs=args.jobs,
        scheduler=args.scheduler,
        variants=args.variants,
        with_map=not args.no_map,
        limits=tuple(args.limit or ()),
        reuse=args.reuse,
        rerun=tuple(args.rerun or ()),
    )
    print(f"wrote {paths['table']} and {len(paths)} files under {args.out}")
    return 0


def cmd_servo(args: argparse.Namespace) -> int:
    from .servo.cli import cmd_servo as run_servo

    return run_servo(args)


def cmd_teleop(args: argparse.Namespace) -> int:
    from .servo.teleop_cli import run_teleop

    return run_teleop(args)


COMMANDS = {
    "run": cmd_run,
    "paper": cmd_paper,
    "robots": cmd_robots,
    "compare": cmd_compare,
    "view": cmd_view,
    "bench": cmd_bench,
    "benchmark": cmd_benchmark,
    "servo": cmd_servo,
    "teleop": cmd_teleop,
}


_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Option strings (of the parser and its sub-commands) that take a value."""
    return set(_Parser.value_options) if isinstance(parser, _Parser) else set()


def join_negative_values(argv: Sequence[str], value_options: set[str]) -> list[str]:
    """``--q0 -1,1.5,-3`` → ``--q0=-1,1.5,-3`` (argparse takes a leading '-' for an option)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in value_options and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
        else:
            out.append(tok)
            i += 1
    return out


def _one_line_warning(
    message: Warning | str, category: type[Warning], filename: str, lineno: int, *_: object, **__: object
) -> None:
    """Warnings on stderr as one line each (``filtered-ik: warning: ...``)."""
    print(f"filtered-ik: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``filtered-ik`` console script [exit status]. A Ctrl-C ends it with
    status 130 even where Python swallowed the interrupt (raised inside a finalizer, it is only
    printed as "Exception ignored")."""
    with _InterruptWatch() as watch:
        status = _main(argv)
    if watch.interrupted and status != EXIT_INTERRUPT:
        print("filtered-ik: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    return status


class _InterruptWatch:
    """Notes every SIGINT while it is active (then raises KeyboardInterrupt as Python's own
    handler does). Active only in the main thread over Python's default handler; restored on exit."""

    def __init__(self) -> None:
        self.interrupted = False
        self._previous: Any = None

    def _on_sigint(self, signum: int, frame: Any) -> None:
        self.interrupted = True
        raise KeyboardInterrupt

    def __enter__(self) -> _InterruptWatch:
        import signal
        import threading

        main_thread = threading.current_thread() is threading.main_thread()
        if main_thread and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _main(argv: Sequence[str] | None) -> int:
    try:
        _tolerant_streams()
        parser = build_parser()
        raw = list(sys.argv[1:] if argv is None else argv)
        try:
            args = parser.parse_args(join_negative_values(raw, value_options(parser)))
        except SystemExit as exc:  # --help, --version, or a refused argument (its line is printed)
            return exc.code if isinstance(exc.code, int) else EXIT_INPUT
        _check_environment()
        with warnings.catch_warnings():
            warnings.simplefilter("always", FilteredIKWarning)
            warnings.showwarning = _one_line_warning
            return COMMANDS[args.command](args)
    except FilteredIKError as exc:
        print(f"filtered-ik: error: {_cap(str(exc))}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("filtered-ik: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except BrokenPipeError:  # `filtered-ik robots | head -1`: the reader left; stop quietly
        _silence_stdout()
        return 128 + 13  # as if killed by SIGPIPE, what shells report for `yes | head -1`
    except MemoryError:
        print(
            "filtered-ik: error: out of memory; use --log-every N, a shorter run or a larger dt", file=sys.stderr
        )
        return EXIT_RUN
    except Exception as exc:
        if not _is_worker_death(exc):
            raise
        print(
            f"filtered-ik: error: a worker process died ({_cap(str(exc)) or type(exc).__name__})", file=sys.stderr
        )
        return EXIT_RUN


def _is_worker_death(exc: BaseException) -> bool:
    """A process-pool worker killed or crashed (concurrent.futures / joblib / loky)."""
    from concurrent.futures.process import BrokenProcessPool

    return isinstance(exc, BrokenProcessPool) or type(exc).__name__ in ("TerminatedWorkerError", "WorkerLostError")


def _tolerant_streams() -> None:
    """stdout/stderr that never fail on a character their encoding lacks (``LC_ALL=C``,
    ``PYTHONIOENCODING=ascii``): such characters are written as ``\\uXXXX`` escapes."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            with contextlib.suppress(ValueError, OSError):  # a closed or detached stream
                reconfigure(errors="backslashreplace")


def _check_environment() -> None:
    """Environment variables that would fail deep inside a run, checked first."""
    backend = os.environ.get("MPLBACKEND")
    if backend:
        try:
            import matplotlib  # noqa: F401  (reads and validates MPLBACKEND)
        except ValueError:
            raise InvalidParameterError(
                f"MPLBACKEND='{_cap(backend)[:40]}' is not a matplotlib backend; "
                "unset it or use e.g. MPLBACKEND=Agg"
            ) from None
        except ImportError:
            pass


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not raise again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":
    sys.exit(main())
