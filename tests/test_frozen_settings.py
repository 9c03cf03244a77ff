"""A validated setting cannot be changed in place past its constructor's check: the arrays of
the built-in limits and a matrix gain Γ are read-only, and the error says how to change them
(build a new object). Generated writes: NaN, negative, crossed and huge values, by index,
slice, in-place arithmetic and ufunc ``out=``."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.errors import InvalidParameterError
from filtered_ik.estimator.filtered_inverse import FilteredInverse
from filtered_ik.limits import AccelerationLimit, PositionLimit, VelocityLimit

BAD = st.sampled_from([np.nan, -1.0, -np.inf, 0.0, 1e308, -1e308, np.inf])
KINDS = ["position.lower", "position.upper", "velocity.limit", "acceleration.acceleration"]
WRITES = st.sampled_from(["item", "slice", "all", "imul", "iadd", "ufunc_out", "view_item"])


def _limits(robot: fi.Robot) -> dict[str, tuple[object, str]]:
    return {
        "position.lower": (PositionLimit(robot, margin=0.01), "lower"),
        "position.upper": (PositionLimit(robot, margin=0.01), "upper"),
        "velocity.limit": (VelocityLimit(robot, scale=0.5), "limit"),
        "acceleration.acceleration": (AccelerationLimit(robot, 10.0), "acceleration"),
    }


def _write(arr: np.ndarray, how: str, value: float, index: int) -> None:
    if how == "item":
        arr[index] = value
    elif how == "slice":
        arr[index:] = value
    elif how == "all":
        arr[:] = value
    elif how == "imul":
        arr *= value
    elif how == "iadd":
        arr += value
    elif how == "ufunc_out":
        np.multiply(arr, value, out=arr)
    else:
        arr[index:][0] = value  # through a view


@fuzz(quick=25, long=300)
@given(which=st.sampled_from(KINDS), how=WRITES, value=BAD, index=st.integers(0, 5))
def test_a_built_in_limits_array_cannot_be_changed_in_place(panda, which, how, value, index):
    lim, attr = _limits(panda)[which]
    arr = getattr(lim, attr)
    before = arr.copy()
    q = panda.default_q0
    box = [b.copy() for b in lim.bounds(q, np.zeros(panda.dof), 1e-3)]
    with pytest.raises(InvalidParameterError, match=r"build a new \w+Limit\(robot"):
        _write(arr, how, value, index)
    np.testing.assert_array_equal(getattr(lim, attr), before)  # nothing was written
    for a, b in zip(box, lim.bounds(q, np.zeros(panda.dof), 1e-3), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_limit_keeps_its_own_copy_of_the_callers_array_and_gives_out_copies(panda):
    a = np.full(panda.dof, 5.0)
    lim = AccelerationLimit(panda, a)
    a[:] = np.nan  # the caller's array stays theirs
    assert np.isfinite(lim.acceleration).all()
    vel = VelocityLimit(panda, limit=np.full(panda.dof, 2.0))
    lo, hi = vel.bounds(panda.default_q0, np.zeros(panda.dof), 1e-3)
    hi[:] = np.nan  # a box given out is the caller's: writing it cannot change the limit
    assert np.isfinite(vel.limit).all() and lo.flags.writeable


def test_read_only_survives_copies_and_pickling_and_arithmetic_gives_plain_arrays(panda):
    lim = PositionLimit(panda, margin=0.01)
    for other in (copy.deepcopy(lim), pickle.loads(pickle.dumps(lim))):
        with pytest.raises(InvalidParameterError, match="build a new PositionLimit"):
            other.lower[0] = np.nan
    assert type(lim.lower - 1.0) is np.ndarray and (lim.lower - 1.0).flags.writeable
    with pytest.raises(ValueError):  # the flag cannot be set back
        lim.lower.setflags(write=True)


@fuzz(quick=10, long=100)
@given(how=WRITES, value=BAD, index=st.integers(0, 2))
def test_a_matrix_gain_cannot_be_changed_in_place(how, value, index):
    est = FilteredInverse(3, 3, gamma=np.diag([1e3, 2e3, 3e3]))
    before = np.array(est.gamma)
    with pytest.raises(InvalidParameterError, match="build a new estimator or controller"):
        _write(est.gamma, how, value, index)
    np.testing.assert_array_equal(est.gamma, before)


def test_a_bad_urdf_range_is_refused_when_the_position_limit_is_built(panda):
    with pytest.raises(InvalidParameterError, match="margin"):
        PositionLimit(panda, margin=10.0)


@fuzz(quick=10, long=100)
@given(attr=st.sampled_from(["acceleration", "lower", "upper"]), how=WRITES, value=BAD, index=st.integers(0, 5))
def test_the_servos_braking_limit_is_read_only_and_checked_when_built(panda, attr, how, value, index):
    from filtered_ik.servo.braking import BrakingLimit

    lim = BrakingLimit(panda, 5.0, margin=0.01)
    with pytest.raises(InvalidParameterError, match=r"build a new BrakingLimit\(robot"):
        _write(getattr(lim, attr), how, value, index)
    if value == 1e308:
        return  # a (silly but) finite positive a_max is a valid one
    with pytest.raises(InvalidParameterError, match="acceleration must be finite and > 0"):
        BrakingLimit(panda, np.where(np.arange(panda.dof) == index % panda.dof, value, 5.0))
