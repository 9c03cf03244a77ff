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


def test_every_default_of_the_profiles_can_be_set_from_the_cli():
    """Each field of the robot profiles (filtered_ik.settings) that the filtered inverse takes
    as a constructor option is one the CLI and the benchmark accept (``--methods
    filtered:crossing_hold=0``): a default a user cannot turn off is one they cannot study."""
    import dataclasses

    from filtered_ik.controllers.filtered import FilteredInverseController
    from filtered_ik.settings import Profile

    fields = {f.name for f in dataclasses.fields(Profile)}
    taken = fields & set(controller_options(FilteredInverseController))
    assert {"sigma_floor", "escape", "curvature_floor", "crossing_hold"} <= taken
    missing = taken - set(REGISTRY["filtered"].options) - {"lam", "posture_gain", "limit_damping"}
    assert not missing, f"profile options the CLI cannot set: {sorted(missing)}"


@pytest.mark.slow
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


def _signature_gains(cls):
    """Every parameter a constructor in the class's MRO takes after robot and dt (read here
    from the signatures, independently of controller_options)."""
    out = {}
    for klass in cls.__mro__:
        if issubclass(klass, Controller) and "__init__" in vars(klass):
            for p in inspect.signature(klass.__init__).parameters.values():
                if p.name not in ("self", "robot", "dt") and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
                    out.setdefault(p.name, p.default)
    return out


@pytest.mark.parametrize("name", list(REGISTRY))
def test_config_records_the_value_of_every_float_gain_given(panda, name):
    """Each float gain of the constructors' signatures, given a value other than its default,
    appears in config() with that value (the log holds the gains actually used)."""
    cls = REGISTRY[name].cls
    _build(name, panda)  # skips when the peer's package is missing
    gains = _signature_gains(cls)
    assert set(gains) <= set(_build(name, panda, task="pose").config())
    for option, default in gains.items():
        if isinstance(default, float):
            value = default * 1.25 if default else 0.25
            try:
                ctrl = _build(name, panda, task="pose", **{option: value})
            except FilteredIKError:  # a value its own checks refuse (e.g. a threshold ordering)
                continue
            recorded = ctrl.config()[option]
            assert recorded == value, f"{name}: {option}={value} recorded as {recorded!r}"


def test_a_gain_passed_by_keyword_but_not_keyword_only_is_recorded(panda):
    """A contributor's gain written as a plain parameter after dt is recorded and settable by
    name (controller_options), and one not stored as an attribute is refused by config() with
    how to fix it (not an AttributeError)."""

    class Positional(Controller):
        name = "positional"

        def __init__(self, robot, dt=1e-3, damping=0.1, **kwargs):
            super().__init__(robot, dt, **kwargs)
            self.damping = float(damping)

        def _inverse_and_command(self, K, v):
            X = np.linalg.pinv(K)
            return X @ v, X, 1.0

    class Forgetful(Positional):
        def __init__(self, robot, dt=1e-3, *, gain=2.0, **kwargs):
            super().__init__(robot, dt, **kwargs)

    assert controller_options(Positional) == ("damping",)
    assert Positional(panda, 1e-3, 0.3).config()["damping"] == 0.3
    with pytest.raises(FilteredIKError, match=r"store it as self\.gain"):
        Forgetful(panda).config()


@pytest.mark.parametrize(
    "name, gains",
    [
        ("filtered", {"lam": 10.0, "posture_gain": 0.5}),
        ("dls", {"lam": 10.0, "posture_gain": 0.5, "alpha0": 0.5, "w0": 0.05}),
        ("pinv", {"lam": 10.0, "posture_gain": 0.0, "rcond": 0.5}),
        ("sdls", {"lam": 10.0, "posture_gain": 0.5}),
        ("pink", {"lam": 10.0, "damping": 1e-3, "lm_damping": 0.5}),
        ("jparse", {"lam": 10.0, "gamma": 0.9, "singular_gain": 2.0}),
    ],
)
def test_a_gain_set_after_building_is_the_gain_used(panda, name, gains):
    """ctrl.lam = 10 after construction: the command equals that of a controller built with
    lam = 10, on whichever path runs (the compiled tick's constants used to keep the built
    value while config() recorded the new one), and config() records it."""
    q = panda.default_q0 + 0.05
    rest = panda.default_q0 + 0.1
    built = _build(name, panda, limits=[], rest=rest, **gains)
    changed = _build(name, panda, limits=[])
    for key, value in gains.items():
        setattr(changed, key, value)
    changed.rest = rest
    assert changed.backend == built.backend
    target = panda.fk(q) + np.array([0.02, -0.01, 0.01])
    for ctrl in (built, changed):
        ctrl.reset(q)
    for _ in range(3):
        ub, uc = built.step(q, target, np.zeros(3)), changed.step(q, target, np.zeros(3))
        np.testing.assert_allclose(uc, ub, rtol=1e-12, atol=1e-12 * np.abs(ub).max())
        q = q + 1e-3 * ub
    cfg = changed.config()
    assert all(cfg[k] == v for k, v in gains.items()) and cfg["rest"] == rest.tolist()


@pytest.mark.parametrize("name", ["filtered", "dls", "pink"])
def test_dt_is_fixed_once_built(panda, name):
    """ctrl.dt = … after building changed the filtered inverse's command only without numba
    (its compiled step holds Γ·dt); it is refused with what to do instead."""
    ctrl = _build(name, panda, limits=[])
    with pytest.raises(FilteredIKError, match="dt is fixed once a controller is built"):
        ctrl.dt = 1e-2
    assert ctrl.dt == 1e-3 and ctrl.config()["dt"] == 1e-3


@pytest.mark.parametrize(
    "option, value",
    [
        ("modified", False),
        ("sigma_floor", 0.05),
        ("floor_rate", 1.0),
        ("length", 0.5),
        ("leak", False),
        ("demand", 2.0),
        ("escape", 0.1),
        ("curvature_escape", False),
        ("curvature_floor", 1.0),
        ("crossing_hold", 0.05),
        ("fold_step", 0.25),
        ("jit", False),
    ],
)
def test_filtered_options_its_tick_holds_are_fixed_once_built(panda, option, value):
    """ctrl.modified = False after building was used by the numpy tick and ignored by the
    compiled one (config() recorded it either way); the options the tick holds are refused with
    what to do, and the refused assignment leaves the command as it was."""
    q = panda.default_q0 + 0.05
    target = panda.fk(q) + np.array([0.02, -0.01, 0.01])
    ctrl, twin = _build("filtered", panda, limits=[]), _build("filtered", panda, limits=[])
    before = ctrl.config()[option]
    with pytest.raises(FilteredIKError, match=f"{option} is fixed once a FilteredInverseController is built"):
        setattr(ctrl, option, value)
    assert ctrl.config()[option] == before
    for c in (ctrl, twin):
        c.reset(q)
    np.testing.assert_array_equal(ctrl.step(q, target, np.zeros(3)), twin.step(q, target, np.zeros(3)))
