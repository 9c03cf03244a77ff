"""The CLI argument space, in process (``main(argv)``): generated argv for ``run``,
``compare``, ``view`` and ``benchmark`` exits 0, 1 or 2; on 2 exactly one error line on
stderr (after any one-line warnings); never a traceback. Runs are kept short
(``--duration`` ≤ 0.05 s) and the benchmark's sweep is stubbed (the argument checks before
it are what is fuzzed)."""

from __future__ import annotations

import functools

import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.experiments.benchmark import suite, sweep

GARBAGE = ["", " ", "nan", "inf", "-inf", "-1", "0", "1e400", "1e-400", "abc", "0_4", "１", "1,2", "--", "-", "é"]
NUMBER = st.one_of(st.sampled_from(GARBAGE), st.floats(-1e3, 1e3).map(lambda x: f"{x:g}"))
OPTIONS = {
    "--robot": st.sampled_from(["zebra_zero", "ur5", "panda", "nope", "", "../x", "zebra_zero "]),
    "--task": st.sampled_from(["position", "pose", "both", ""]),
    "--trajectory": st.sampled_from(["paper-1", "paper-2", "circle", "line", "singular", "x.csv", "nope", ""]),
    "--controller": st.sampled_from(["filtered", "dls", "pinv", "jt", "svf", "nope", ""]),
    "--dt": NUMBER,
    "--lam": NUMBER,
    "--gamma": NUMBER,
    "--alpha0": NUMBER,
    "--radius": NUMBER,
    "--period": NUMBER,
    "--posture-gain": NUMBER,
    "--q0": st.sampled_from(["0,1.5,-3", "0,0", "a,b,c", "nan,0,0", "1e400,0,0", "", "-1,1.5,-3"]),
    "--limits": st.sampled_from(["on", "off", "maybe", ""]),
    "--law": st.sampled_from(["composite", "right", "left", "x"]),
    "--integrator": st.sampled_from(["exact", "euler", "x"]),
    "--log-every": st.sampled_from(["1", "0", "-1", "10", "1e3", "x"]),
    "--plant": st.sampled_from(["ideal", "kinematic", "nope"]),
    "--noise": NUMBER,
    "--latency": st.sampled_from(["0", "1", "-1", "x", "10"]),
    "--seed": st.sampled_from(["0", "-1", "x", "99"]),
}


def _argv(draw, command: str, tmp) -> list[str]:
    argv = [command, "--duration", draw(st.sampled_from(["0.02", "0.05", "0", "-1", "x", "nan"]))]
    for name in draw(st.lists(st.sampled_from(sorted(OPTIONS)), max_size=4, unique=True)):
        if command == "compare" and name == "--controller":
            argv += [
                "--controllers",
                draw(st.sampled_from(["filtered,dls", "dls:alpha0=0.1", "x:y=z", ",", "dls:"])),
            ]
            continue
        argv += [name, draw(OPTIONS[name])]
    if draw(st.booleans()):
        argv += ["--csv", str(tmp / draw(st.sampled_from(["a.csv", "sub/a.csv", "", "."])))]
    return argv


def _call(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own exits (--help, bad choices)
        code = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return code, out, err


def _check(argv: list[str], code: int, out: str, err: str) -> None:
    assert "Traceback" not in err and "Traceback" not in out, (argv, err[-2000:])
    assert code in (0, 1, 2), (argv, code, err[-500:])
    if (
        code == 2
    ):  # one error line; one-line warnings given before it (e.g. a pose task on 3 joints) may precede it
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        errors = [ln for ln in lines if not ln.startswith("filtered-ik: warning:")]
        assert len(errors) == 1 and errors[0].startswith("filtered-ik"), (argv, err)


@pytest.mark.slow
@fuzz(quick=6, long=200)
@given(data=st.data(), command=st.sampled_from(["run", "compare"]))
def test_generated_run_and_compare_argv(tmp_path, capsys, data, command):
    argv = _argv(data.draw, command, tmp_path)
    _check(argv, *_call(argv, capsys))


@functools.cache
def _log_path(folder: str) -> str:
    robot = fi.load_robot("zebra_zero")
    log = fi.simulate(robot, fi.DLSController(robot), fi.Harmonic(robot.fk(robot.default_q0)), None, 0.02)
    return str(fi.save_npz(log, f"{folder}/good.npz"))


@fuzz(quick=4, long=100)
@given(
    logs=st.lists(
        st.sampled_from(["good", "missing.npz", "garbage.npz", "dir", "empty.npz"]), min_size=1, max_size=3
    ),
    extra=st.lists(
        st.sampled_from(
            [["--speed", "0"], ["--speed", "nan"], ["--speed", "2"], ["--html", "HTML"], ["--host", "evil"]]
        ),
        max_size=2,
    ),
)
def test_generated_view_argv(tmp_path_factory, capsys, logs, extra):
    folder = tmp_path_factory.mktemp("view")
    (folder / "garbage.npz").write_bytes(b"PK\x03\x04garbage")
    (folder / "empty.npz").write_bytes(b"")
    paths = {"good": _log_path(str(tmp_path_factory.getbasetemp())), "dir": str(folder)}
    argv = ["view", *(paths.get(x, str(folder / x)) for x in logs)]
    for pair in extra:
        argv += [pair[0], str(folder / "r.html") if pair[1] == "HTML" else pair[1]]
    if "--html" not in argv:
        argv += ["--html", str(folder / "r.html")]  # never start a live server here
    _check(argv, *_call(argv, capsys))


@pytest.fixture(scope="module")
def stub_sweep():
    specs = sweep.default_specs(["dls"], ["zebra_zero:approach"], with_map=False, variants=("clean",))
    results = sweep.run_sweep(specs)
    return lambda *a, **k: results


@pytest.mark.slow
@fuzz(quick=5, long=150)
@given(
    data=st.data(),
)
def test_generated_benchmark_argv_fail_before_the_sweep_or_write(tmp_path, capsys, monkeypatch, stub_sweep, data):
    monkeypatch.setattr(suite, "run_sweep", stub_sweep)
    argv = ["benchmark", "--out", str(tmp_path / data.draw(st.sampled_from(["out", "", "a/b", "."])))]
    argv += ["--methods", data.draw(st.sampled_from(["dls", "dls,nope", "", ",", "filtered,dls"]))]
    argv += ["--scenarios", data.draw(st.sampled_from(["zebra_zero:approach", "ur5:nope", "", "nope:x", ":"]))]
    argv += ["--variants", data.draw(st.sampled_from(["clean", "clean,bogus", "", "physics"]))]
    argv += data.draw(st.sampled_from([["--no-map"], [], ["--jobs", "0"], ["--jobs", "x"], ["--scheduler", ""]]))
    _check(argv, *_call(argv, capsys))


@pytest.mark.parametrize("command", ["run", "compare", "view", "benchmark", "paper", "bench", "robots", ""])
def test_every_help_exits_0(capsys, command):
    code, out, err = _call([command, "--help"] if command else ["--help"], capsys)
    assert code == 0 and "usage" in out and not err
