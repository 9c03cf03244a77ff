"""The file loaders with generated files: waypoints (CSV/JSON), NPZ logs and URDFs. Each
gives its object (finite, consistent) or one specific FilteredIKError; never a raw
exception, a NaN in the result, or an unbounded read."""

from __future__ import annotations

import functools
import io
import json
import zipfile

import numpy as np
import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.errors import FilteredIKError
from filtered_ik.trajectories.waypoints import load_waypoints


def _specific(exc: BaseException) -> None:
    assert isinstance(exc, FilteredIKError), f"{type(exc).__name__}: {str(exc)[:300]}"
    assert type(exc) is not FilteredIKError and str(exc).strip()


# -- waypoints -------------------------------------------------------------------------------------
NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**6), 10**6).map(str),
    st.sampled_from(["", " ", "nan", "inf", "-inf", "1e400", "0x10", "1_0", "+", "1e", ".", "−1", "１", '"1"']),
)
JSON_VALUE = st.recursive(
    st.one_of(
        st.floats(allow_nan=False, allow_infinity=False, width=32),
        st.integers(-(10**6), 10**6),
        st.booleans(),
        st.none(),
        st.text(max_size=5),
    ),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.sampled_from(["t", "p", "quat", "x"]), inner, max_size=4)
    ),
    max_leaves=12,
)


@st.composite
def waypoint_json(draw):
    n = draw(st.integers(0, 5))
    rows = []
    t = 0.0
    for _ in range(n):
        t += draw(st.sampled_from([0.5, 1.0, 0.0, -1.0]))
        row = {"t": t, "p": [draw(st.floats(-1, 1)) for _ in range(3)]}
        if draw(st.booleans()):
            row["quat"] = [0.0, 0.0, 0.0, 1.0]
        if draw(st.integers(0, 3)) == 0:  # one hostile field
            row[draw(st.sampled_from(["t", "p", "quat"]))] = draw(JSON_VALUE)
        rows.append(row)
    data: object = rows if draw(st.booleans()) else {"waypoints": rows}
    if draw(st.integers(0, 5)) == 0:
        data = draw(JSON_VALUE)
    return json.dumps(data)


@st.composite
def waypoint_csv(draw):
    header = draw(st.sampled_from(["t,x,y,z", "t,x,y,z,qx,qy,qz,qw", "t,x,y", "\ufefft,x,y,z", "x,y,z,t", ""]))
    width = len(header.split(","))
    lines = [header]
    for k in range(draw(st.integers(0, 5))):
        cells = [str(float(k))] + [str(draw(st.floats(-1, 1))) for _ in range(width - 1)]
        if draw(st.integers(0, 2)) == 0:
            cells[draw(st.integers(0, width - 1))] = draw(NUMBER_TEXT)
        if draw(st.integers(0, 6)) == 0:
            cells.append("0")
        lines.append(",".join(cells))
    if draw(st.integers(0, 6)) == 0:
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(["# comment", "", '"', "a,b\x00"])))
    return "\n".join(lines) + "\n"


def _check_waypoints(wp) -> None:
    t = np.asarray(wp.times if hasattr(wp, "times") else wp.t)
    assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0), t
    ts = np.linspace(float(t[0]), float(t[-1]), 7)
    assert np.all(np.isfinite(wp.position(ts)))


@fuzz(quick=12, long=600)
@given(text=st.one_of(waypoint_json(), waypoint_csv()))
def test_generated_waypoint_files_load_or_are_refused(tmp_path, text):
    path = tmp_path / ("w.json" if text.lstrip().startswith(("[", "{", '"')) or text[:1].isdigit() else "w.csv")
    path.write_text(text, encoding="utf-8")
    try:
        wp = load_waypoints(path)
    except BaseException as exc:
        _specific(exc)
        return
    _check_waypoints(wp)


# -- NPZ logs --------------------------------------------------------------------------------------
@functools.cache
def _good_npz() -> bytes:
    robot = fi.load_robot("zebra_zero")
    log = fi.simulate(robot, fi.DLSController(robot), fi.Harmonic(robot.fk(robot.default_q0)), None, 0.02)
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        **{k: getattr(log, k) for k in fi.sim.io.LOG_ARRAYS},
        meta=np.array(json.dumps(dict(log.meta, partial=False))),
    )
    return buf.getvalue()


def _members() -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(_good_npz())) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, allow_pickle=True)
    return buf.getvalue()


MUTATIONS = [
    "drop",
    "nan",
    "shape",
    "dtype-str",
    "dtype-complex",
    "object",
    "meta-garbage",
    "meta-list",
    "meta-nan-dt",
    "meta-deep",
    "truncate",
    "header-lie",
    "extra-member",
    "empty",
]


@fuzz(quick=12, long=500)
@given(
    mutation=st.sampled_from(MUTATIONS),
    which=st.sampled_from(["t.npy", "q.npy", "error.npy", "meta.npy", "p.npy"]),
)
def test_generated_npz_logs_load_or_are_refused(tmp_path, mutation, which):
    members = _members()
    if mutation == "drop":
        members.pop(which)
    elif mutation in ("nan", "shape", "dtype-str", "dtype-complex", "object") and which != "meta.npy":
        arr = np.load(io.BytesIO(members[which]))
        arr = {
            "nan": lambda a: np.where(np.arange(a.size).reshape(a.shape) == 0, np.nan, a),
            "shape": lambda a: a.ravel()[:-1],
            "dtype-str": lambda a: a.astype(str),
            "dtype-complex": lambda a: a + 1j,
            "object": lambda a: a.astype(object),
        }[mutation](arr)
        members[which] = _npy(arr)
    elif mutation.startswith("meta"):
        text = {
            "meta-garbage": "{not json",
            "meta-list": "[1, 2]",
            "meta-nan-dt": json.dumps(
                {"robot": "zebra_zero", "controller": "dls", "task": "position", "trajectory": "x", "dt": "NaN"}
            ),
            "meta-deep": "[" * 100_000 + "]" * 100_000,
        }[mutation]
        members["meta.npy"] = _npy(np.array(text))
    elif mutation == "truncate":
        members[which] = members[which][: len(members[which]) // 2]
    elif mutation == "header-lie":
        raw = members[which]
        members[which] = raw.replace(b"(", b"(1000000000, ", 1) if b"(" in raw else raw
    elif mutation == "extra-member":
        members["evil.txt"] = b"x"
    elif mutation == "empty":
        members = {}
    path = tmp_path / "log.npz"
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    try:
        log = fi.load_npz(path)
    except BaseException as exc:
        _specific(exc)
        return
    assert np.all(np.isfinite(log.t)) and np.all(np.isfinite(log.q)) and log.q.shape[0] == log.t.shape[0]


# -- URDFs -----------------------------------------------------------------------------------------
URDF_NUMBER = st.one_of(
    st.floats(-10, 10).map(lambda x: f"{x:.6g}"),
    st.sampled_from(["0", "1", "-1", "nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "", "abc", "1 2", "0x1"]),
)


@st.composite
def urdfs(draw):
    n = draw(st.integers(1, 4))
    parts = ['<robot name="fuzz">', '<link name="l0"/>']
    for i in range(1, n + 1):
        jtype = draw(
            st.sampled_from(["revolute", "revolute", "prismatic", "continuous", "fixed", "floating", "bogus"])
        )
        axis = " ".join(draw(URDF_NUMBER) for _ in range(3)) if draw(st.booleans()) else "0 0 1"
        lo, hi = draw(URDF_NUMBER), draw(URDF_NUMBER)
        parent = f"l{i - 1}" if draw(st.integers(0, 8)) else draw(st.sampled_from(["l0", "nope", f"l{i}"]))
        xyz = " ".join(draw(URDF_NUMBER) for _ in range(3)) if draw(st.integers(0, 3)) == 0 else "0 0 0.2"
        parts.append(
            f'<joint name="j{i}" type="{jtype}"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            f'<limit lower="{lo}" upper="{hi}" effort="1" velocity="{draw(URDF_NUMBER)}"/></joint>'
        )
        mass = draw(URDF_NUMBER)
        parts.append(
            f'<link name="l{i}"><inertial><mass value="{mass}"/>'
            '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
    if draw(st.integers(0, 5)) == 0:
        parts.insert(
            draw(st.integers(1, len(parts))),
            draw(st.sampled_from(['<link name="l1"/>', "<joint/>", "&bogus;", "<!-- x -->"])),
        )
    parts.append("</robot>")
    return "\n".join(parts)


@fuzz(quick=14, long=600)
@given(text=urdfs())
def test_generated_urdfs_load_or_are_refused(tmp_path, text):
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    try:
        robot = fi.load_robot(path)
    except BaseException as exc:
        _specific(exc)
        return
    q = robot.default_q0
    assert q.shape == (robot.dof,) and np.all(np.isfinite(q))
    assert np.all(np.isfinite(robot.fk(q))) and np.all(np.isfinite(robot.jacobian(q)))


KNOWN_WAYPOINT_CASES = {
    "400-digit.json": '[{"t": 0, "p": [0, 0, 0]}, {"t": 1' + "0" * 400 + ', "p": [0, 0, 0]}]',
    "bool.json": json.dumps([{"t": 0, "p": [True, 0, 0]}, {"t": 1, "p": [0, 0, 0]}]),
    "numeric-text.json": json.dumps([{"t": 0, "p": ["1e5", 0, 0]}, {"t": 1, "p": [0, 0, 0]}]),
    "long-field.csv": "t,x,y,z\n0,0,0,0\n1,0,0," + "1" * 200_000 + "\n",
    "digit-separator.csv": "t,x,y,z\n0,0_4,0,0\n1,0,0,0\n",
}


@pytest.mark.parametrize("name", sorted(KNOWN_WAYPOINT_CASES))
def test_known_waypoint_defects_are_refused(tmp_path, name):
    path = tmp_path / name
    path.write_text(KNOWN_WAYPOINT_CASES[name])
    with pytest.raises(FilteredIKError) as info:
        load_waypoints(path)
    _specific(info.value)
