"""A refused call leaves every object exactly as it was, and the API keeps the rules the CLI
keeps. These are the lead's items of issue 22 (controllers/base.py, controllers/compiled.py,
estimator/*): written by the hardening pass as plain (failing) tests, to be made to pass there."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik.errors import FilteredIKError, InvalidParameterError
from filtered_ik.estimator.filtered_inverse import FilteredInverse


@pytest.fixture(scope="module")
def ur5():
    return fi.load_robot("ur5")


def _target(robot, q):
    return robot.pose(q)


def test_a_refused_step_leaves_the_controller_bit_identical(ur5):
    """v_des = 1e308 is refused; the next commands equal those of a twin that never saw it."""
    q = ur5.default_q0.copy()
    target = _target(ur5, q + 0.05)
    a = fi.FilteredInverseController(ur5, 1e-3, task="pose")
    b = fi.FilteredInverseController(ur5, 1e-3, task="pose")
    for c in (a, b):
        c.reset(q)
        c.step(q, target, np.zeros(6))
    with pytest.raises(FilteredIKError):
        a.step(q, target, np.full(6, 1e308))
    for _ in range(3):
        ua = a.step(q, target, np.zeros(6))
        ub = b.step(q, target, np.zeros(6))
        assert np.array_equal(ua, ub), np.abs(ua - ub).max()


def test_compiled_and_numpy_estimators_agree_for_a_huge_K():
    """K = 1e200·I: both code paths give the same Θ (or both refuse it the same way)."""
    K = 1e200 * np.eye(3)
    out = []
    for jit in (True, False):
        est = FilteredInverse(3, 3, 1.5e5, jit=jit)
        try:
            out.append(("ok", est.update(K, 1e-3).copy()))
        except FilteredIKError as exc:
            out.append(("refused", type(exc)))
    assert out[0][0] == out[1][0], out
    if out[0][0] == "ok":
        scale = max(float(np.abs(out[1][1]).max()), 1e-300)
        np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-9, atol=1e-9 * scale)


def _signature_count() -> int:
    """Compiled specialisations of every numba kernel in the package's compiled modules."""
    import importlib

    total = 0
    for name in (
        "filtered_ik.estimator.compiled",
        "filtered_ik.controllers.compiled",
        "filtered_ik.limits.compiled",
    ):
        mod = importlib.import_module(name)
        for obj in vars(mod).values():
            sigs = getattr(obj, "signatures", None)
            if isinstance(sigs, list):
                total += len(sigs)
    return total


def test_a_strided_q_runs_the_already_compiled_kernel(ur5):
    """q given as a column slice (non-contiguous) must not compile a second specialisation
    (30 s, then 60x slower per step): it is made contiguous once, at the boundary."""
    c = fi.FilteredInverseController(ur5, 1e-3, task="pose")
    q = ur5.default_q0.copy()
    target = _target(ur5, q + 0.05)
    c.reset(q)
    u_contiguous = c.step(q, target, np.zeros(6)).copy()
    before = _signature_count()
    c.reset(q)
    Q = np.tile(q, (2, 1)).T.copy()  # (6, 2): Q[:, 0] is a strided view of q
    u_strided = c.step(Q[:, 0], target, np.zeros(6))
    assert np.array_equal(u_contiguous, u_strided)
    assert _signature_count() == before


@pytest.mark.parametrize(
    "clone", [copy.deepcopy, lambda c: pickle.loads(pickle.dumps(c))], ids=["deepcopy", "pickle"]
)
def test_a_controller_can_be_copied_and_pickled(ur5, clone):
    c = fi.FilteredInverseController(ur5, 1e-3, task="pose")
    q = ur5.default_q0.copy()
    target = _target(ur5, q + 0.05)
    c.reset(q)
    c.step(q, target, np.zeros(6))
    d = clone(c)
    assert np.array_equal(c.step(q, target, np.zeros(6)), d.step(q, target, np.zeros(6)))


@pytest.mark.parametrize("dt", [10.0, 1.5, 1e-7, True])
def test_the_api_keeps_the_control_period_rule_of_the_cli(ur5, dt):
    """One rule in one place (filtered_ik.validation.control_period, 1 µs … 1 s): the CLI
    refuses --dt 10, the API must too (it accepted dt = 10)."""
    with pytest.raises(InvalidParameterError, match="dt"):
        fi.DLSController(ur5, dt)


@pytest.mark.parametrize("gamma", [True, 1 + 0j, np.array([[True, False], [False, True]])])
def test_the_filter_gain_is_a_real_number(gamma):
    """Γ = True was taken as 1.0, a complex Γ lost its imaginary part: the estimator's gain
    goes through filtered_ik.validation.as_real_array / real_number like every other number."""
    with pytest.raises(InvalidParameterError):
        FilteredInverse(2, 2, gamma)
