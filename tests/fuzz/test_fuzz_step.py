"""step() with generated q / targets / v_des: a finite command of the right shape, or one
specific FilteredIKError subclass with the controller exactly as before (its next command
bit-identical to a twin that never saw the refused call)."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pinocchio as pin
import pytest
from fuzz_profile import fuzz
from hypothesis import given
from hypothesis import strategies as st
from numeric import assert_close

import filtered_ik as fi
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import FilteredIKError

ARMS = {"zebra_zero": "position", "ur5": "pose"}


@functools.cache
def robot(name: str) -> fi.Robot:
    return fi.load_robot(name)


@functools.cache
def twins(method: str, arm: str) -> tuple[fi.Controller, fi.Controller] | None:
    cls = REGISTRY[method].cls
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cls(robot(arm), task=ARMS[arm]), cls(robot(arm), task=ARMS[arm])
    except (ImportError, FilteredIKError):  # an optional peer (pink, jparse) not installed
        return None


def _good(arm: str, k: int) -> tuple[np.ndarray, object, np.ndarray]:
    """A valid (q, p_des, v_des) near the default pose, the k-th of a fixed family."""
    r = robot(arm)
    q = r.default_q0 + 0.01 * np.sin(np.arange(r.dof) + k)
    if ARMS[arm] == "position":
        return q, r.fk(r.default_q0) + 0.01 * np.cos(np.arange(3) + k), 0.01 * np.ones(3)
    target = r.pose(r.default_q0).homogeneous.copy()
    target[:3, 3] += 0.01 * np.cos(np.arange(3) + k)
    return q, target, 0.01 * np.ones(6)


# -- generated variants of one argument ----------------------------------------------------------
def _strided(a: np.ndarray) -> np.ndarray:
    big = np.zeros((2 * a.size,) if a.ndim == 1 else (a.shape[0], 2 * a.shape[1]))
    if a.ndim == 1:
        big[::2] = a
        return big[::2]
    big[:, ::2] = a
    return big[:, ::2]


EQUIVALENT = {  # the same numbers in another container: must give the float64 result, bit for bit
    "list": lambda a: a.tolist(),
    "tuple": lambda a: tuple(a.tolist()) if a.ndim == 1 else a.tolist(),
    "fortran": np.asfortranarray,
    "strided": _strided,
    "readonly": lambda a: np.frombuffer(a.tobytes(), dtype=float).reshape(a.shape),
    "big-endian": lambda a: a.astype(">f8"),
    "column-view": lambda a: np.repeat(a[:, None], 2, axis=1)[:, 0] if a.ndim == 1 else a.T.copy().T,
}

REFUSED = {  # must be refused with one FilteredIKError subclass, the controller untouched
    "nan": lambda a: np.where(np.arange(a.size).reshape(a.shape) == 0, np.nan, a),
    "inf": lambda a: np.where(np.arange(a.size).reshape(a.shape) == a.size - 1, -np.inf, a),
    "too-short": lambda a: a.ravel()[:-1],
    "too-long": lambda a: np.append(a.ravel(), 0.0),
    "extra-axis": lambda a: a[None],
    "empty": lambda a: np.zeros((0,)),
    "scalar": lambda a: 0.5,
    "none": lambda a: None,
}

NOT_NUMBERS = {  # not numbers at all: today a raw TypeError/ValueError, or numeric strings parsed
    "string": lambda a: "0.1 0.2 0.3",
    "strings": lambda a: np.array([str(x) for x in a.ravel()]).reshape(a.shape),
    "object": lambda a: np.array([*a.ravel()[:-1], "x"], dtype=object),
    "dict": lambda a: {"q": a},
    "ragged": lambda a: [a.ravel()[:1].tolist(), a.ravel()[1:].tolist()],
}

SUSPECT = {  # numbers of the wrong kind: silently truncated or reinterpreted today
    "complex": lambda a: a + 1j,
    "bool": lambda a: a > a.mean(),
}

EXTREME = {  # finite but absurd: a finite command, or a refusal that leaves the controller as it was
    "huge": lambda a: a * 1e300,
    "max": lambda a: np.full(a.shape, np.finfo(float).max),
    "tiny": lambda a: a * 1e-320,
    "big": lambda a: a + 1e8,
}


def _check_result(u: object, n: int) -> None:
    assert isinstance(u, np.ndarray) and u.shape == (n,) and u.dtype == np.float64, u
    assert np.all(np.isfinite(u)), u


def _check_refusal(exc: BaseException) -> None:
    assert isinstance(exc, FilteredIKError), f"{type(exc).__name__}: {exc}"
    assert type(exc) is not FilteredIKError, "refused with the base class, not a specific one"
    assert str(exc).strip() and "\n" not in str(exc).strip(), repr(str(exc))


def _run(method: str, arm: str, which: int, variant, k: int):
    """Step twin A with the variant on argument ``which`` and twin B with the canonical
    arguments; returns (outcome of A, command of B, next commands of A and B)."""
    pair = twins(method, arm)
    if pair is None:
        pytest.skip(f"{method} not available")
    a, b = pair
    q0 = robot(arm).default_q0
    good = _good(arm, k)
    for c in (a, b):
        c.reset(q0)
        c.step(*_good(arm, 99))  # some history in Θ and the warm starts
    args = list(good)
    base = np.asarray(args[which], dtype=float)
    args[which] = variant(base)
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)  # silent truncation is a failure too
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's overflow notes: the outcome is what counts
        try:
            outcome: object = a.step(*args)
        except BaseException as exc:
            outcome = exc
    nxt = _good(arm, k + 1)
    return outcome, b, a, nxt, good


@st.composite
def cases(draw, table):
    method = draw(st.sampled_from(sorted(REGISTRY)))
    arm = draw(st.sampled_from(sorted(ARMS)))
    which = draw(st.sampled_from([0, 1, 2]))
    name = draw(st.sampled_from(sorted(table)))
    return method, arm, which, name, draw(st.integers(0, 50))


@fuzz(quick=14, long=600)
@given(cases(EQUIVALENT))
def test_the_same_numbers_in_another_container_give_the_same_command(case):
    method, arm, which, name, k = case
    outcome, b, a, nxt, good = _run(method, arm, which, EQUIVALENT[name], k)
    if isinstance(outcome, BaseException):
        raise AssertionError(f"{name} refused: {type(outcome).__name__}: {outcome}")
    _check_result(outcome, robot(arm).dof)
    expected = b.step(*good)
    assert_close(outcome, expected, rtol=1e-9)  # the compiled and numpy paths differ in rounding only
    assert_close(a.step(*nxt), b.step(*nxt), rtol=1e-9)


def _refused_and_untouched(table, case):
    method, arm, which, name, k = case
    outcome, b, a, nxt, _ = _run(method, arm, which, table[name], k)
    assert isinstance(outcome, BaseException), f"{name} on argument {which} accepted: {outcome}"
    _check_refusal(outcome)
    # the refused call left the controller exactly as it was (B never saw it)
    assert a.step(*nxt).tobytes() == b.step(*nxt).tobytes(), f"{name} refused but the state moved"


@pytest.mark.slow
@fuzz(quick=16, long=800)
@given(cases(REFUSED))
def test_malformed_input_is_refused_with_one_specific_error_and_no_state_change(case):
    _refused_and_untouched(REFUSED, case)


@fuzz(quick=8, long=300)
@given(cases(NOT_NUMBERS))
def test_input_that_is_not_numbers_is_refused_with_one_specific_error(case):
    _refused_and_untouched(NOT_NUMBERS, case)


@fuzz(quick=6, long=200)
@given(cases(SUSPECT))
def test_numbers_of_the_wrong_kind_are_refused(case):
    _refused_and_untouched(SUSPECT, case)


@fuzz(quick=10, long=400)
@given(cases(EXTREME))
def test_extreme_values_give_a_finite_command_or_a_refusal_with_no_state_change(case):
    method, arm, which, name, k = case
    outcome, b, a, nxt, _ = _run(method, arm, which, EXTREME[name], k)
    if isinstance(outcome, BaseException):
        _check_refusal(outcome)
        assert a.step(*nxt).tobytes() == b.step(*nxt).tobytes(), f"{name} refused but the state moved"
    else:
        _check_result(outcome, robot(arm).dof)


def test_an_se3_target_is_the_same_as_its_matrix():
    pair = twins("filtered", "ur5")
    assert pair is not None
    a, b = pair
    q, target, v = _good("ur5", 3)
    for c in (a, b):
        c.reset(robot("ur5").default_q0)
    assert a.step(q, pin.SE3(target), v).tobytes() == b.step(q, target, v).tobytes()
