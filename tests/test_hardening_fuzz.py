"""Generated inputs for the file loaders (NPZ logs, URDFs): each gives a result or one specific
FilteredIKError — never another exception, NaN in the model, or unbounded memory."""

from __future__ import annotations

import io
import json
import warnings
import zipfile

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.errors import FilteredIKError
from filtered_ik.sim.io import load_npz

FUZZ = settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
LOG_KEYS = ("t", "q", "dq", "p", "p_des", "error", "rot_error", "manipulability", "position_limited",
            "velocity_limited")  # fmt: skip

SHAPES = st.one_of(
    st.tuples(st.integers(0, 5)),
    st.tuples(st.integers(0, 5), st.integers(0, 4)),
    st.just((10**12, 3)),
    st.just(()),
)
DTYPES = st.sampled_from(["<f8", "<f4", "|b1", "<i8", "<c16", "|O", "<U3"])


def _npy(shape: tuple[int, ...], dtype: str, claim: tuple[int, ...] | None = None) -> bytes:
    buf = io.BytesIO()
    header = {"descr": dtype, "fortran_order": False, "shape": claim if claim is not None else shape}
    np.lib.format.write_array_header_2_0(buf, header)
    size = int(np.prod(shape)) * (8 if dtype == "|O" else np.dtype(dtype).itemsize)
    return buf.getvalue() + bytes(min(size, 10_000))


@FUZZ
@given(
    members=st.dictionaries(st.sampled_from([*LOG_KEYS, "meta", "junk"]), st.tuples(SHAPES, DTYPES), max_size=12),
    meta=st.one_of(
        st.none(),
        st.just({"robot": "zebra_zero", "controller": "c", "task": "position", "trajectory": "x", "dt": 1e-3}),
        st.text(max_size=5),
    ),
)
def test_npz_loader_gives_a_log_or_one_specific_error(tmp_path_factory, members, meta):
    path = tmp_path_factory.mktemp("npz") / "x.npz"
    with zipfile.ZipFile(path, "w") as zf:
        for name, (shape, dtype) in members.items():
            zf.writestr(f"{name}.npy", _npy(shape, dtype))
        if meta is not None:
            buf = io.BytesIO()
            np.save(buf, np.array(json.dumps(meta)))
            zf.writestr("meta.npy", buf.getvalue())
    try:
        log = load_npz(path)
    except FilteredIKError:
        return
    assert np.isfinite(log.t).all() and np.isfinite(log.q).all()


NUM = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["1e308", "-1e308", "nan", "inf", "", "x", "0", "1e-300", "3 4", "0_1"]),
)


@FUZZ
@given(lower=NUM, upper=NUM, velocity=NUM, axis=st.sampled_from(["0 0 1", "0 0 0", "nan 0 1", "1 1", "0 1 0"]),
       origin=st.sampled_from(["0 0 0.3", "nan 0 0", "1e308 0 0", "0 0"]), mass=NUM)  # fmt: skip
def test_urdf_numbers_give_a_robot_or_one_specific_error(
    tmp_path_factory, lower, upper, velocity, axis, origin, mass
):
    lim = f'<limit lower="{lower}" upper="{upper}" velocity="{velocity}" effort="1"/>'
    text = f"""<robot name="f">
  <link name="a"/><link name="b"><inertial><mass value="{mass}"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link><link name="c"/><link name="d"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>{lim}</joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="{origin}"/>
    <axis xyz="{axis}"/>{lim}</joint>
  <joint name="j3" type="fixed"><parent link="c"/><child link="d"/><origin xyz="0.3 0 0"/></joint>
</robot>"""
    path = tmp_path_factory.mktemp("urdf") / "f.urdf"
    path.write_text(text)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # chain and start warnings are not the contract here
            robot = fi.load_robot(str(path))
    except FilteredIKError:
        return
    assert np.isfinite(robot.default_q0).all() and np.isfinite(robot.fk(robot.default_q0)).all()
    assert np.all(robot.lower < robot.upper) and not np.isnan(robot.velocity_limit).any()
