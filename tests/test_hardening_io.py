"""Input files and output paths: waypoint files (generated), logs for `view`, meshes, outputs.
Each bad input ends in one specific FilteredIKError (CLI: one line, exit 2), never a traceback."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli, one_line_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.errors import FilteredIKError, LogSizeError, OutputError, TrajectoryError
from filtered_ik.sim import io as sim_io
from filtered_ik.trajectories.waypoints import MAX_WAYPOINT_BYTES, load_waypoints
from filtered_ik.viz.geometry import GeometryError, check_mesh_sizes, drawn_geometry, native_error_text
from filtered_ik.viz.scene import ViewerError, build_scene, robot_for

FUZZ = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
ARM = """<robot name="arm">
  <link name="base"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link>
  <link name="l1"/><link name="l2"/><link name="l3"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
</robot>"""


# -- waypoint files ----------------------------------------------------------------------------
NUMBERISH = st.one_of(
    st.from_regex(r"\A[+-]?\d{1,3}(\.\d{0,3})?([eE][+-]?\d{1,2})?\Z"),
    st.sampled_from(["0_4", "1_000", "0x10", "True", "nan", "inf", "-inf", "1e400", "9" * 400, "", " ", "1,5"]),
    st.text(alphabet="0123456789.eE+-_ ", min_size=1, max_size=8),
)


@FUZZ
@given(fields=st.lists(NUMBERISH, min_size=4, max_size=4))
def test_waypoint_csv_numbers_are_strict(tmp_path_factory, fields):
    path = tmp_path_factory.mktemp("wp") / "w.csv"
    path.write_text("t,x,y,z\n0,0,0,0\n" + ",".join(fields) + "\n", encoding="utf-8")
    try:
        wp = load_waypoints(path)
    except TrajectoryError:
        return
    # accepted: every field was a plain decimal and means exactly what float() of it means
    row = [float(f) for f in fields]
    assert np.isfinite(row).all() and "_" not in "".join(fields)
    assert wp.times[-1] == row[0] and list(wp.points[-1]) == row[1:]


@FUZZ
@given(value=st.one_of(st.booleans(), st.text(max_size=6), st.none(), st.lists(st.integers(), max_size=2)))
def test_waypoint_json_values_must_be_numbers(tmp_path_factory, value):
    import json

    path = tmp_path_factory.mktemp("wp") / "w.json"
    path.write_text(json.dumps([{"t": 0, "p": [value, 0, 0]}, {"t": 1, "p": [0, 0, 0]}]))
    with pytest.raises(TrajectoryError, match="number"):
        load_waypoints(path)


@pytest.mark.parametrize(
    "name, text, match",
    [
        ("big-int.json", '[{"t": 0, "p": [%s, 0, 0]}, {"t": 1, "p": [0, 0, 0]}]' % ("9" * 400), "400 characters"),
        ("nan.json", '[{"t": 0, "p": [NaN, 0, 0]}, {"t": 1, "p": [0, 0, 0]}]', "NaN"),
        ("field.csv", "t,x,y,z\n0," + "1" * 200_000 + ",0,0\n1,0,0,0\n", "field limit"),
        ("underscore.csv", "t,x,y,z\n0,0_4,0,0\n1,0,0,0\n", "not a number"),
    ],
)
def test_waypoint_file_refusals(tmp_path, name, text, match):
    (tmp_path / name).write_text(text, encoding="utf-8")
    with pytest.raises(TrajectoryError, match=match) as info:
        load_waypoints(tmp_path / name)
    assert len(str(info.value)) < 400  # the 400 digits are not printed back


def test_waypoint_csv_with_a_byte_order_mark(tmp_path):
    (tmp_path / "w.csv").write_bytes("\ufefft,x,y,z\n0,0,0,0\n1,0.1,0,0\n".encode())
    assert load_waypoints(tmp_path / "w.csv").points[-1][0] == 0.1


def test_waypoint_file_size_is_capped_before_reading(tmp_path):
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:
        fh.truncate(MAX_WAYPOINT_BYTES + 1)  # sparse: costs no disk; would be read whole before
    with pytest.raises(TrajectoryError, match="MiB limit"):
        load_waypoints(big)


# -- logs for view -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_log():
    robot = fi.load_robot("zebra_zero")
    return fi.simulate(robot, fi.DLSController(robot), fi.paper_trajectory(2), None, 0.2)


def test_view_shows_nan_error_as_missing_not_zero(short_log):
    log = short_log.truncated(len(short_log))
    log.error = log.error.copy()
    log.error[:] = np.nan
    overlay = build_scene([log]).overlay
    errors = overlay["runs"][0]["e"]
    assert errors and all(e is None for e in errors)


@pytest.mark.parametrize("key", ["p", "p_des"])
def test_view_refuses_non_finite_positions(short_log, key):
    log = short_log.truncated(len(short_log))
    setattr(log, key, getattr(log, key).copy())
    getattr(log, key)[3, 1] = np.inf
    with pytest.raises(ViewerError, match=f"{key} holds NaN or inf"):
        robot_for(log)


def test_view_of_a_log_with_fewer_columns_than_its_urdf(tmp_path, short_log, capsys):
    (tmp_path / "arm.urdf").write_text(
        ARM.format(mesh="none.stl").replace(
            '<visual><geometry><mesh filename="none.stl"/></geometry></visual>', ""
        )
    )
    robot = fi.load_robot(str(tmp_path / "arm.urdf"))
    log = fi.simulate(robot, fi.DLSController(robot), fi.paper_trajectory(2), None, 0.05)
    log.q, log.dq = log.q[:, :2].copy(), log.dq[:, :2].copy()
    log.meta = dict(log.meta, **{k: log.meta[k][:2] for k in ("joint_names", "lower", "upper", "velocity_limit")})
    sim_io.save_npz(log, tmp_path / "cut.npz")
    assert cli(["view", str(tmp_path / "cut.npz"), "--html", str(tmp_path / "x.html")]) == 2
    assert "columns" in one_line_error(capsys)


@pytest.mark.slow
def test_npz_budget_is_the_real_cost(tmp_path):
    """A layout-consistent log just over the budget (streamed into the zip: a 270 MB member
    that compresses to 0.3 MB) is refused from its headers: the 1 GB claim holds."""
    import zipfile

    rows = sim_io.MAX_LOG_BYTES // 48 + 1
    zf = zipfile.ZipFile(tmp_path / "big.npz", "w", zipfile.ZIP_DEFLATED)
    with zf, zf.open("q.npy", "w", force_zip64=True) as fh:
        header = {"descr": "<f8", "fortran_order": False, "shape": (rows, 6)}
        np.lib.format.write_array_header_2_0(fh, header)
        chunk = bytes(1 << 20)
        left = rows * 48
        while left > 0:
            fh.write(chunk[: min(left, len(chunk))])
            left -= len(chunk)
    with pytest.raises(LogSizeError, match="under 1 GB"):
        sim_io.check_npz(tmp_path / "big.npz")
    assert sim_io.MAX_LOG_BYTES <= 2**28


# -- meshes ------------------------------------------------------------------------------------
def test_bad_mesh_names_the_file_not_assimp_cpp(tmp_path):
    (tmp_path / "arm.urdf").write_text(ARM.format(mesh="bad.stl"))
    (tmp_path / "bad.stl").write_bytes(os.urandom(3000))
    robot = fi.load_robot(str(tmp_path / "arm.urdf"))
    with pytest.raises(GeometryError) as info:
        drawn_geometry(robot)
    text = str(info.value)
    assert "bad.stl" in text and "assimp.cpp" not in text and "\n" not in text


def test_native_error_text_keeps_the_message_only():
    exc = ValueError(
        "From file: /x/assimp.cpp\nin function: f\nat line: 91\nmessage: Could not load m.stl\nHint: x"
    )
    assert native_error_text(exc) == "Could not load m.stl"
    assert native_error_text(RuntimeError("first line\nsecond")) == "first line"


def test_mesh_size_is_capped_before_loading(tmp_path, monkeypatch):
    from filtered_ik.viz import geometry

    (tmp_path / "arm.urdf").write_text(ARM.format(mesh="huge.stl"))
    with open(tmp_path / "huge.stl", "wb") as fh:
        fh.truncate(geometry.MAX_MESH_FILE_BYTES + 1)
    with pytest.raises(GeometryError, match="MB limit"):
        check_mesh_sizes(tmp_path / "arm.urdf", ())


# -- outputs -----------------------------------------------------------------------------------
def test_csv_onto_the_urdfs_mesh_file_is_refused(tmp_path, capsys):
    (tmp_path / "arm.urdf").write_text(ARM.format(mesh="m.stl"))
    (tmp_path / "m.stl").write_bytes(b"solid x\nendsolid x\n")
    before = (tmp_path / "m.stl").read_bytes()
    code = cli(
        ["run", "--urdf", str(tmp_path / "arm.urdf"), "--duration", "0.01", "--csv", str(tmp_path / "m.stl")]
    )
    assert code == 2 and "mesh of arm.urdf" in one_line_error(capsys)
    assert (tmp_path / "m.stl").read_bytes() == before


@pytest.mark.parametrize("option", ["--csv", "--npz", "--plot", "--html"])
def test_output_with_a_trailing_slash_is_a_clear_error(tmp_path, option, capsys):
    code = cli(["run", "--duration", "0.01", option, str(tmp_path / "newdir") + "/"])
    assert code == 2 and "names a folder" in one_line_error(capsys)
    assert not (tmp_path / "newdir").exists()


def test_output_in_a_folder_that_refuses_files_is_checked_before_the_run(capsys):
    if not Path("/sys").is_dir():
        pytest.skip("no /sys")
    assert cli(["run", "--duration", "0.01", "--csv", "/sys/x.csv"]) == 2
    assert "refuses new files" in one_line_error(capsys) or "not writable" in capsys.readouterr().err


@pytest.mark.slow
def test_every_command_prints_with_an_ascii_stdout(tmp_path):
    env = dict(os.environ, PYTHONIOENCODING="ascii", LC_ALL="C", PYTHONPATH=str(Path(__file__).parents[1]))
    for argv in (["robots"], ["run", "--duration", "0.05"], ["run", "--help"]):
        r = subprocess.run([sys.executable, "-m", "filtered_ik", *argv], capture_output=True, text=True, env=env,
                           timeout=300)  # fmt: skip
        assert r.returncode == 0 and "Traceback" not in r.stderr, (argv, r.stderr[-500:])


@pytest.mark.slow
def test_bad_mplbackend_is_one_line(tmp_path):
    env = dict(os.environ, MPLBACKEND="nosuch", PYTHONPATH=str(Path(__file__).parents[1]))
    argv = [sys.executable, "-m", "filtered_ik", "run", "--duration", "0.01", "--plot", str(tmp_path / "x.png")]
    r = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "MPLBACKEND" in r.stderr


def test_all_errors_are_filtered_ik_errors():
    for exc in (GeometryError, ViewerError, OutputError, TrajectoryError, LogSizeError):
        assert issubclass(exc, FilteredIKError)
    assert math.isfinite(sim_io.MAX_LOG_BYTES)


def test_outputs_are_written_even_when_printing_the_summary_fails(tmp_path, monkeypatch):
    """A stdout that fails mid-summary (the reader of a pipe left; an encoding error before
    the streams were made tolerant) cannot cost the run's files."""
    import io

    class Failing(io.StringIO):
        def write(self, s: str) -> int:
            if "steps" in s:  # the first summary line
                raise BrokenPipeError(32, "Broken pipe")
            return super().write(s)

    monkeypatch.setattr(sys, "stdout", Failing())
    code = cli(["run", "--duration", "0.01", "--csv", str(tmp_path / "o.csv"), "--npz", str(tmp_path / "o.npz")])
    assert code == 141
    assert (tmp_path / "o.csv").read_text().startswith("t,q1") and (tmp_path / "o.npz").stat().st_size > 0


def test_view_html_onto_the_logs_own_mesh_file_is_refused(tmp_path, capsys):
    from test_hardening_robot import arm

    text = arm().replace('<link name="base"/>', '<link name="base"><visual><geometry><mesh filename="m.stl"/>'
                         "</geometry></visual></link>")  # fmt: skip
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "m.stl").write_bytes(b"solid x\nendsolid x\n")
    assert (
        cli(["run", "--urdf", str(tmp_path / "arm.urdf"), "--duration", "0.01", "--npz", str(tmp_path / "a.npz")])
        == 0
    )
    capsys.readouterr()
    assert cli(["view", str(tmp_path / "a.npz"), "--html", str(tmp_path / "m.stl")]) == 2
    assert "mesh of arm.urdf" in one_line_error(capsys)
    assert (tmp_path / "m.stl").read_bytes() == b"solid x\nendsolid x\n"
