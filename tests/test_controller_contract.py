"""Contracts every registered controller keeps, tested over the whole registry: registering
a controller is enough to have it tested here."""

import inspect
import json

import numpy as np
import pytest

from filtered_ik import load_robot
from filtered_ik.controllers.base import Controller, controller_options
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.errors import FilteredIKError

COMMON = {"controller", "task", "dt", "lam", "posture_gain", "rest", "limits", "limit_damping", "path"}


def _build(name, robot, **kw):
    if name == "pink":
        pytest.importorskip("pink")
    if name == "jparse":
        pytest.importorskip("jparse_robotics")
    return REGISTRY[name].cls(robot, **kw)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.mark.parametrize("name", list(REGISTRY))
def test_config_records_every_gain_and_is_json(panda, name):
    ctrl = _build(name, panda, task="pose")
    cfg = ctrl.config()
    options = set(controller_options(type(ctrl)))
    assert options == set(REGISTRY[name].options) | (options - set(REGISTRY[name].options))
    missing = (COMMON | options) - set(cfg)
    assert not missing, f"{name}.config() lacks {sorted(missing)}"
    assert json.loads(json.dumps(cfg)) == cfg
    assert cfg["controller"] == name


@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_cli_option_is_a_constructor_option(name):
    cls = REGISTRY[name].cls
    assert issubclass(cls, Controller)
    # the constructor's own keywords and those it passes on to a base below Controller (Pink's
    # and mink's dampings are PeerQPController's), as controller_options reads them
    keywords = {
        p.name
        for klass in cls.__mro__
        if issubclass(klass, Controller) and klass is not Controller and "__init__" in vars(klass)
        for p in inspect.signature(klass.__init__).parameters.values()
        if p.kind is p.KEYWORD_ONLY
    }
    for option in REGISTRY[name].options:
        assert option in keywords, f"registry option {option!r} is not a {name} constructor argument"


@pytest.mark.parametrize("name", list(REGISTRY))
def test_tracks_a_reachable_target_and_refuses_bad_input(panda, name):
    ctrl = _build(name, panda, task="position")
    q = panda.default_q0.copy()
    ctrl.reset(q)
    goal = panda.fk(q) + np.array([0.02, -0.02, 0.02])
    for _ in range(3000):
        q = q + ctrl.dt * ctrl.step(q, goal, np.zeros(3))
    assert np.linalg.norm(panda.fk(q) - goal) < 0.05 * 0.0346  # within 5 % of the 34.6 mm start error
    for bad_q, bad_p in ((np.full(panda.dof, np.nan), goal), (q, [np.inf, 0, 0]), (q[:3], goal)):
        with pytest.raises(FilteredIKError):
            ctrl.step(bad_q, bad_p, np.zeros(3))


@pytest.mark.parametrize("name", list(REGISTRY))
def test_bounded_at_an_exact_singularity(name):
    """At the Zebra's shoulder singularity (Trajectory II's start) every command is finite."""
    robot = load_robot("zebra_zero")
    ctrl = _build(name, robot, task="position")
    q = np.array([0.0, np.pi / 2, -np.pi])
    ctrl.reset(q)
    try:
        u = ctrl.step(q, robot.fk(q) + np.array([0.0, 0.01, -0.01]), np.zeros(3))
    except FilteredIKError:
        return  # refusing is allowed; a NaN or a crash is not
    assert np.isfinite(u).all()
