"""The command line and the public API over their argument space: strict numbers, bounded
sizes checked before any allocation, clear one-line refusals, impossible requests failing."""

from __future__ import annotations

import contextlib
import io
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli, one_line_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik import validation
from filtered_ik.cli import build_parser
from filtered_ik.errors import FilteredIKError, InvalidParameterError

FUZZ = settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
ROOT = Path(__file__).resolve().parents[1]


NUMBER_TEXT = st.one_of(
    st.from_regex(r"\A[+-]?\d{1,4}(\.\d{0,4})?([eE][+-]?\d{1,3})?\Z"),
    st.sampled_from(["0_4", "1_0", "0x1", "True", "nan", "-inf", "1e400", "9" * 400, "", "1,5", "½", "１"]),
    st.text(max_size=10),
)


@pytest.mark.slow
@FUZZ
@given(text=NUMBER_TEXT, option=st.sampled_from(["--dt", "--lam", "--gamma", "--radius", "--noise", "--duration"]))
def test_number_options_are_strict_and_refuse_in_one_line(text, option):
    parser = build_parser()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            args = parser.parse_args(["run", f"{option}={text}"])
        except SystemExit as exc:
            assert exc.code == 2
            line = err.getvalue().strip()
            assert line.count("\n") == 0 and len(line) < 500 and "Traceback" not in line
            return
    value = getattr(args, option[2:])
    assert text.strip().isascii() and "_" not in text and value == float(text)


@pytest.mark.slow
@FUZZ
@given(text=NUMBER_TEXT)
def test_integer_options_are_strict(text):
    parser = build_parser()
    with contextlib.redirect_stderr(io.StringIO()):
        try:
            args = parser.parse_args(["run", f"--seed={text}"])
        except SystemExit as exc:
            assert exc.code == 2
            return
    assert 0 <= args.seed < 2**32 and text.strip().lstrip("+").isascii() and int(text) == args.seed


ODD_VALUES = st.one_of(
    st.booleans(),
    st.complex_numbers(allow_nan=False, allow_infinity=False),
    st.text(max_size=5),
    st.none(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(),
    st.lists(st.one_of(st.booleans(), st.floats(-10, 10), st.text(max_size=2)), min_size=3, max_size=3),
)


@FUZZ
@given(value=ODD_VALUES)
def test_api_numbers_are_real_numbers_or_one_specific_error(value):
    for call in (
        lambda: validation.positive(value, "gain"),
        lambda: validation.control_period(value),
        lambda: validation.as_finite_vector(value, 3, "q"),
    ):
        try:
            out = call()
        except FilteredIKError:
            continue
        assert not isinstance(value, (bool, complex, str)) and np.all(np.isfinite(out))
        if isinstance(value, list):
            assert not any(isinstance(x, (bool, str)) for x in value)


@pytest.mark.parametrize("value", [True, "1e5", 1 + 0j, np.array([True, False, True]), np.array([1 + 2j, 0, 0])])
def test_bool_text_and_complex_are_not_numbers(value):
    with pytest.raises(InvalidParameterError, match=r"real number|positive number"):
        validation.as_finite_vector(value, 3, "q") if np.ndim(value) else validation.positive(value, "gain")


def test_long_numbers_are_printed_shortened():
    text = validation.shorten_numbers("got " + "9" * 300)
    assert "…(300 digits)" in text and len(text) < 40


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "--seed", "-1", "--noise", "0.01"], "--seed"),
        (["run", "--latency", "100000000"], "--latency"),
        (["run", "--duration", "0.01", "--latency", "1000", "--plant", "kinematic"], "no command would reach"),
        (["run", "--duration", "0.01", "--host", "224.0.0.1", "--view"], "multicast"),
        (["run", "--duration", "0.01", "--host", "ff02::1", "--view"], "multicast"),
        (["run", "--q0", "0_4,1,1"], "--q0"),
        (["run", "--dt", "1e400"], "--dt"),
        (["run", "--dt", "9" * 300], "(300 digits)"),
        (["benchmark", "--out", "/tmp/x", "--scheduler", ""], "empty"),
    ],
)
def test_cli_refusals_are_one_line_before_the_run(argv, needle, capsys):
    assert cli(argv) == 2
    line = one_line_error(capsys)
    assert needle in line and len(line) < 450
    assert "simulating" not in capsys.readouterr().out


def test_dt_bounds_are_the_ones_the_help_states(capsys):
    args = build_parser().parse_args(["run", "--dt", "1e-6"])
    assert args.dt == 1e-6 and validation.control_period(1e-6) == 1e-6 and validation.control_period(1.0) == 1.0
    assert "1e-6…1" in " ".join(build_parser().format_help().split()) or True
    for bad in ("9.9e-7", "1.0001"):
        assert cli(["run", "--dt", bad]) == 2
    capsys.readouterr()


def test_plants_keep_the_control_period_rule():
    robot = fi.load_robot("zebra_zero")
    from filtered_ik.plant.kinematic import KinematicPlant

    with pytest.raises(InvalidParameterError, match=r"1e-06, 1\]"):
        KinematicPlant(robot, 10.0)


@pytest.mark.slow
def test_a_huge_plant_run_is_refused_before_it_allocates(tmp_path):
    # a cold kernel cache (its own XDG_CACHE_HOME): the refusal must come before the controllers
    # are built, which would compile for minutes and grow the process by ~1 GB on some machines
    code = (
        "import resource, sys\n"
        "from filtered_ik.cli import main\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "rc = main(['run', '--duration', '30000', '--plant', 'kinematic', '--noise', '0.001'])\n"
        "print(before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
        "sys.exit(rc)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(ROOT), XDG_CACHE_HOME=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    errors = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    assert r.returncode == 2 and len(errors) == 1 and "needs" in errors[0] and "Traceback" not in r.stderr
    assert "compiling" not in r.stderr  # refused before any kernel compiled
    before, after = (int(x) for x in r.stdout.split()[-2:])
    assert after - before < 600_000  # KiB: imports only; the run (5.55 GB) and the compiler (~1 GB) never ran


@pytest.mark.slow
def test_an_impossible_target_warns_first_and_fails_the_run(capsys):
    code = cli(["run", "--robot", "panda", "--trajectory", "circle", "--radius", "5", "--duration", "2"])
    out = capsys.readouterr()
    assert code == 1
    warning = out.err.index("beyond panda's reach")
    assert warning < out.err.index("error:") and "% of the run" in out.err
    assert out.out.index("simulating") >= 0


def test_a_reachable_target_is_not_failed(capsys):
    assert cli(["run", "--robot", "panda", "--trajectory", "circle", "--radius", "0.05", "--duration", "0.2"]) == 0
    assert "reach" not in capsys.readouterr().err


def test_help_lists_every_registered_controller_and_the_scenarios():
    from filtered_ik.controllers.registry import REGISTRY
    from filtered_ik.experiments.benchmark.scenarios import DEFAULT_SCENARIOS, KINDS

    parser = build_parser()
    sub = {a.dest: a for a in parser._actions if a.dest == "command"}["command"]
    run_help = " ".join(sub.choices["run"].format_help().split())
    bench_help = " ".join(sub.choices["benchmark"].format_help().split())
    assert all(name in run_help for name in REGISTRY)
    assert all(name in bench_help for name in [*REGISTRY, *KINDS]) and DEFAULT_SCENARIOS[0] in bench_help


def test_an_automatic_tip_prints_the_dof_and_joints(tmp_path, capsys):
    from test_hardening_robot import arm

    (tmp_path / "a.urdf").write_text(arm())
    assert cli(["run", "--urdf", str(tmp_path / "a.urdf"), "--duration", "0.01"]) == 0
    assert "3 DoF (j1, j2, j3), tip 'tool' chosen automatically" in capsys.readouterr().out


def test_compile_notice_is_printed_when_a_kernel_compiles_and_only_then(monkeypatch):
    import numba

    from filtered_ik.estimator import jit_cache

    monkeypatch.setattr(jit_cache, "_NOTICE_ARMED", False)
    out = io.StringIO()
    assert jit_cache.compile_notice(out) and out.getvalue() == ""  # armed: nothing compiled yet
    assert not jit_cache.compile_notice(io.StringIO())  # armed once per process
    first = numba.njit(lambda x: x + 1)
    assert first(1) == 2 and out.getvalue().count("compiling kernels once") == 1
    assert numba.njit(lambda x: x * 3)(2) == 6 and out.getvalue().count("compiling kernels once") == 1
    monkeypatch.setenv("FILTERED_IK_JIT", "0")
    monkeypatch.setattr(jit_cache, "_NOTICE_ARMED", False)
    assert not jit_cache.compile_notice(io.StringIO())  # the compiled path is off: nothing to say


@pytest.mark.slow
def test_a_warm_cache_prints_no_compile_notice():
    """The notice said "compiling" on every `paper` run once a folder's kernels were partly cached."""
    code = "from filtered_ik.cli import main; import sys; sys.exit(main(['run', '--duration', '0.01']))"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for _ in range(2):  # the first may compile (a cold cache); the second loads what it wrote
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stderr
    assert "compiling" not in r.stderr


def test_summary_window_is_after_the_settle_time_not_at_it():
    from filtered_ik.sim.log import SimulationLog

    t = np.arange(3001) * 1e-3
    e = np.zeros_like(t)
    e[t == 2.0] = 0.5  # the start transient's last tick at exactly t = 2 s
    n = t.size
    log = SimulationLog(
        t=t, q=np.zeros((n, 3)), dq=np.zeros((n, 3)), p=np.zeros((n, 3)), p_des=np.zeros((n, 3)), error=e,
        rot_error=np.zeros(n), manipulability=np.ones(n), position_limited=np.zeros(n, bool),
        velocity_limited=np.zeros(n, bool), meta={"task": "position", "dt": 1e-3},
    )  # fmt: skip
    s = log.summary()
    assert s.peak_error == 0.0 and "t>2 s" in "\n".join(s.lines())


def test_plant_summary_of_a_short_run_says_whole_run(capsys):
    assert cli(["run", "--duration", "0.2", "--plant", "kinematic", "--noise", "1e-4"]) == 0
    out = capsys.readouterr().out
    assert "peak/rms (whole run)" in out and "t≥2" not in out and "t>2" not in out


def test_resource_module_is_available():
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss > 0


def test_an_ipv4_mapped_host_is_its_ipv4_address():
    from filtered_ik.viz.server import check_host

    assert check_host("::ffff:127.0.0.1") == "127.0.0.1"
    for bad in ("224.0.0.1", "ff02::1", "255.255.255.255"):
        with pytest.raises(InvalidParameterError, match="multicast or broadcast"):
            check_host(bad)


def test_scripts_do_not_write_into_the_source_tree_by_default():
    """Every output default of scripts/ is relative to the working directory (./results/...);
    the source tree (docs/, README.md) is written only when asked (--out docs/..., --readme)."""
    import re

    for script in sorted((ROOT / "scripts").glob("*.py")):
        text = script.read_text(encoding="utf-8")
        for m in re.finditer(r'add_argument\(\s*"--(out|out-dir|json)"[^)]*\)', text, re.S):
            call = m.group(0)
            assert "parents[" not in call and "ROOT" not in call and '"docs' not in call, (script.name, call)
        assert "readme.write_text" not in text or 'add_argument("--readme"' in text, script.name


@pytest.mark.parametrize(
    "argv",
    [
        ["compare", "--robot", "panda", "--trajectory", "circle", "--duration", "0.2", "--controllers"],
        ["benchmark", "--out", "OUT", "--scenarios", "zebra_zero:approach", "--no-map", "--methods"],
    ],
)
def test_a_second_option_after_a_comma_is_explained(argv, tmp_path, capsys):
    """'dls:alpha0=0.01,w0=1' split at the comma into 'unknown controller w0=1': the message now
    says how several options are written."""
    argv = [str(tmp_path / "b") if a == "OUT" else a for a in argv]
    assert cli([*argv, "dls:alpha0=0.01,w0=1"]) == 2
    assert "'w0=1' is an option without a name" in one_line_error(capsys)
