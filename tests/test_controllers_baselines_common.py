"""What every baseline shares with the paper's controllers: finite at exact singularity, bad input refused,
a registry entry, and tracking a reachable target."""

import importlib.util
import re

import numpy as np
import pytest

from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import InvalidParameterError, NonFiniteError, ShapeError
from filtered_ik.sim.runner import simulate
from filtered_ik.trajectories.base import Line

BASELINES = ["dls-const", "nf", "sdls", "svf", "jt", "pink", "jparse"]
NEEDS = {"pink": "pink", "jparse": "jparse_robotics"}


def _cls(name):
    if name in NEEDS and importlib.util.find_spec(NEEDS[name]) is None:
        pytest.skip(f"{name} needs {NEEDS[name]}")
    return REGISTRY[name].cls


@pytest.mark.parametrize("name", BASELINES)
def test_registry_entry(name):
    spec = REGISTRY[name]
    assert spec.cls.name == name and spec.colour.startswith("#") and len(spec.colour) == 7
    module = __import__(spec.cls.__module__, fromlist=["_"])
    assert re.search(r"(19|20)\d\d", (module.__doc__ or "") + (spec.cls.__doc__ or "")), "cite the source"


@pytest.mark.parametrize("name", BASELINES)
def test_exactly_singular_configuration_gives_a_finite_command(zebra, name):
    q = np.array([0.0, np.pi / 2, -np.pi / 2])  # arm straight up: tip on the z axis
    ctrl = _cls(name)(zebra)
    ctrl.reset(q)
    u = ctrl.step(q, zebra.fk(q) + np.array([0.01, 0.0, -0.01]), np.zeros(3))
    assert np.all(np.isfinite(u))


@pytest.mark.parametrize("name", BASELINES)
def test_step_rejects_bad_input(zebra, name):
    ctrl = _cls(name)(zebra)
    q = np.array([0.0, 1.0, -2.0])
    with pytest.raises(ShapeError):
        ctrl.step(np.zeros(2), np.zeros(3), np.zeros(3))
    with pytest.raises(NonFiniteError):
        ctrl.step(q, [np.nan, 0, 0], np.zeros(3))
    with pytest.raises(InvalidParameterError):
        _cls(name)(zebra, dt=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("arm,task", [("zebra", "position"), ("ur5", "pose"), ("panda", "position")])
def test_tracks_a_reachable_line(request, name, arm, task):
    robot = request.getfixturevalue(arm)
    q0 = robot.default_q0
    p0 = robot.fk(q0)
    log = simulate(
        robot, _cls(name)(robot, 1e-3, task=task), Line(p0, p0 + np.array([0.03, 0.02, -0.02]), 1.0), q0, 1.5
    )
    # constant damping and the transpose lag by design; the others converge like the pseudoinverse
    assert log.error[-1] < (2e-3 if name in ("jt", "dls-const") else 2e-4)
