"""A controller is a value: a refused tick changes nothing, and copies and pickles carry on
exactly where the original would (every registered controller, compiled and numpy paths)."""

import copy
import pickle

import numpy as np
import pytest

from filtered_ik import load_robot
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import FilteredIKError


def _build(name, robot, **kw):
    if name == "pink":
        pytest.importorskip("pink")
    if name == "jparse":
        pytest.importorskip("jparse_robotics")
    return REGISTRY[name].cls(robot, task="pose", **kw)


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def _target(robot, q):
    T = robot.pose(q).homogeneous.copy()
    T[:3, 3] += [0.03, -0.02, 0.01]
    return T


@pytest.mark.parametrize("name", list(REGISTRY))
@pytest.mark.parametrize("jit", [True, False])
def test_a_refused_step_leaves_the_controller_as_it_was(ur5, name, jit):
    kw = {"jit": jit} if name == "filtered" else {}
    a, b = _build(name, ur5, **kw), _build(name, ur5, **kw)
    q = ur5.default_q0.copy()
    T, v = _target(ur5, q), np.zeros(6)
    for c in (a, b):
        c.reset(q)
        c.step(q, T, v)
    for bad in (np.array([1e308, 0, 0, 0, 0, 0]), np.full(6, np.nan), np.array([0, 0, 0, 0, 0, np.inf])):
        try:
            a.step(q, T, bad)
        except FilteredIKError:
            pass
        else:  # a method that bounds its command (SDLS) may accept a huge finite v: not refused
            assert np.isfinite(bad).all()
            a = copy.deepcopy(b)  # the accepted call moved it legitimately: compare from here on
    q1 = q + 0.01
    assert np.array_equal(a.step(q1, T, v), b.step(q1, T, v))


@pytest.mark.parametrize("name", list(REGISTRY))
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_and_pickles_continue_bit_for_bit(ur5, name, how):
    a = _build(name, ur5)
    q = ur5.default_q0.copy()
    T, v = _target(ur5, q), np.zeros(6)
    a.reset(q)
    a.step(q, T, v)
    b = copy.deepcopy(a) if how == "deepcopy" else pickle.loads(pickle.dumps(a))
    for k in range(3):
        qk = q + 0.01 * (k + 1)
        assert np.array_equal(a.step(qk, T, v), b.step(qk, T, v))
        assert a.report.position_error == b.report.position_error
    assert b.backend == a.backend
