"""Every registered controller's constructor with generated arguments: a controller whose
first step is a finite command (or one specific FilteredIKError), or one specific
FilteredIKError from the constructor itself, never a raw TypeError/ValueError."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import FilteredIKError


@functools.cache
def robot(name: str) -> fi.Robot:
    return fi.load_robot(name)


SCALARS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1e-3, 0.5, 1.0, 10.0, 1e4]),
    st.integers(-(10**30), 10**30),
    st.booleans(),
    st.sampled_from(["1e5", "abc", "", "nan", "0_4", "\x00"]),
    st.none(),
    st.complex_numbers(max_magnitude=1e3),
    st.lists(st.floats(-10, 10), max_size=7),
    st.sampled_from(["composite", "exact", "euler", "gradient", "position", "pose", "exact2"]),
    st.builds(lambda n: np.full(n, 0.3), st.integers(0, 7)),
    st.just(object()),
)
COMMON = ("dt", "lam", "posture_gain", "task", "limit_damping", "position_limits", "velocity_limits", "rest")


@st.composite
def constructions(draw):
    method = draw(st.sampled_from(sorted(REGISTRY)))
    arm = draw(st.sampled_from(["zebra_zero", "ur5"]))
    names = draw(st.lists(st.sampled_from((*COMMON, *REGISTRY[method].options)), max_size=3, unique=True))
    return method, arm, {name: draw(SCALARS) for name in names}


def _specific(exc: BaseException) -> bool:
    return isinstance(exc, FilteredIKError) and type(exc) is not FilteredIKError


@fuzz(quick=20, long=800)
@given(constructions())
def test_a_constructor_gives_a_working_controller_or_one_specific_error(case):
    method, arm, kwargs = case
    _construct_and_step(method, arm, kwargs)


def _construct_and_step(method: str, arm: str, kwargs: dict) -> None:
    r = robot(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            ctrl = REGISTRY[method].cls(r, **kwargs)
        except ImportError:
            return  # an optional peer (pink, jparse) not installed
        except BaseException as exc:
            assert _specific(exc), f"{method}({kwargs}) raised {type(exc).__name__}: {exc}"
            assert str(exc).strip() and "\n" not in str(exc).strip(), repr(str(exc))
            return
        q = r.default_q0
        target = r.fk(q) + 0.01 if ctrl.m == 3 else r.pose(q).homogeneous
        try:
            ctrl.reset(q)
            u = ctrl.step(q, target, np.zeros(ctrl.m))
        except BaseException as exc:
            assert _specific(exc), f"{method}({kwargs}).step raised {type(exc).__name__}: {exc}"
            return
    assert isinstance(u, np.ndarray) and u.shape == (r.dof,) and np.all(np.isfinite(u)), (kwargs, u)
    assert isinstance(ctrl.config(), dict)


@pytest.mark.parametrize(
    ("method", "kwargs"),
    [
        ("dls", {"position_limits": np.zeros(3)}),
        ("dls", {"velocity_limits": np.zeros(0)}),
        ("filtered", {"gamma": "abc"}),
        ("filtered", {"gamma": object()}),
    ],
    ids=["position_limits-array", "velocity_limits-empty", "gamma-text", "gamma-object"],
)
def test_known_constructor_defects_in_lead_files(method, kwargs):
    _construct_and_step(method, "zebra_zero", kwargs)
