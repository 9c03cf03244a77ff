"""A user's Limit kind: a box and/or linear rows G u ≤ h, enforced by every controller on both
code paths, named in what the controller reports."""

import numpy as np
import pytest

from filtered_ik import load_robot
from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.limits import Limit, LimitStatus, PositionLimit, VelocityLimit, enforce


class TotalSpeed(Limit):
    """Σ_i |u_i| ≤ s_max, as rows: ±u_1 ± u_2 … ≤ s_max is 2^n rows; here the 2n-row relaxation
    u_i − t_i ≤ 0 is not linear in u alone, so use the n-row inner box of the 1-norm ball
    together with the linear rows ±Σ u_i ≤ s_max (a plane pair)."""

    name = "total-speed"

    def __init__(self, n, s_max):
        self.n, self.s_max = n, s_max

    def bounds(self, q, u_prev, dt):
        return np.full(self.n, -np.inf), np.full(self.n, np.inf)

    def constraint(self, q, u_prev, dt):
        G = np.vstack([np.ones(self.n), -np.ones(self.n)])
        return G, np.array([self.s_max, self.s_max])


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_enforce_keeps_general_rows_and_the_task_where_it_can():
    rng = np.random.default_rng(3)
    K = rng.standard_normal((3, 7))
    u_ref = rng.standard_normal(7)
    G = np.ones((1, 7))
    h = np.array([0.5 * float(u_ref.sum())]) if u_ref.sum() > 0 else np.array([-0.5 * float(u_ref.sum())])
    G = G if u_ref.sum() > 0 else -G
    lo, hi = np.full(7, -10.0), np.full(7, 10.0)
    u, _, status = enforce(K, u_ref, lo, hi, G=G, h=h)
    assert status is LimitStatus.TASK_KEPT
    assert float((G @ u)[0]) <= h[0] * (1 + 1e-9)
    np.testing.assert_allclose(K @ u, K @ u_ref, rtol=1e-7, atol=1e-7 * np.abs(K @ u_ref).max())
    ud, _, status = enforce(K, u_ref, lo, hi, G=G, h=h, damping=1e-5)
    assert status is LimitStatus.TASK_KEPT and float((G @ ud)[0]) <= h[0] * (1 + 1e-9)


@pytest.mark.parametrize("name", ["filtered", "dls", "pinv", "sdls", "pink"])
def test_every_controller_enforces_a_user_limit(panda, name):
    if name == "pink":
        pytest.importorskip("pink")
    lim = TotalSpeed(panda.dof, 0.05)
    ctrl = REGISTRY[name].cls(panda, task="position", limits=[PositionLimit(panda), VelocityLimit(panda), lim])
    q = panda.default_q0.copy()
    ctrl.reset(q)
    goal = panda.fk(q) + np.array([0.2, 0.0, 0.0])
    hit = 0
    for _ in range(50):
        u = ctrl.step(q, goal, np.zeros(3))
        assert abs(float(u.sum())) <= 0.05 * (1 + 1e-6)
        hit += "total-speed" in ctrl.limited_by
        q = q + ctrl.dt * u
    assert hit > 0
    assert any("TotalSpeed" in text for text in ctrl.config()["limits"])


def test_a_non_velocity_limit_is_logged_as_other_not_as_velocity(panda):
    ctrl = REGISTRY["dls"].cls(panda, task="position", limits=[TotalSpeed(panda.dof, 0.01)])
    q = panda.default_q0.copy()
    ctrl.reset(q)
    r = ctrl.tick(q, panda.fk(q) + np.array([0.1, 0, 0]), None, np.zeros(3))
    assert not r.velocity_limited and not r.position_limited
    assert r.other_limited  # it changed the command: the tick says so
    assert ctrl.limited_by == ("total-speed",)


def test_a_bad_constraint_is_refused_clearly(panda):
    class Bad(TotalSpeed):
        def constraint(self, q, u_prev, dt):
            return np.ones((2, 3)), np.ones(2)

    ctrl = REGISTRY["dls"].cls(panda, task="position", limits=[Bad(panda.dof, 1.0)])
    q = panda.default_q0.copy()
    ctrl.reset(q)
    with pytest.raises(Exception, match="constraint"):
        ctrl.step(q, panda.fk(q) + 0.1, np.zeros(3))


def test_limits_from_text_specs(panda):
    from filtered_ik.errors import InvalidParameterError
    from filtered_ik.limits import AccelerationLimit
    from filtered_ik.limits.spec import build_limits

    lims = build_limits(["position:margin=0.05", "velocity:scale=0.5", "acceleration:acceleration=10"], panda)
    assert [type(x) for x in lims] == [PositionLimit, VelocityLimit, AccelerationLimit]
    assert lims[1].scale == 0.5 and lims[0].margin_value == 0.05
    user = build_limits([f"{__name__}.TotalSpeedFromRobot:s_max=0.2"], panda)[0]
    assert isinstance(user, TotalSpeedFromRobot) and user.s_max == 0.2
    for bad in ("nope", "velocity:scale", "velocity:scale=2", "os.path", "velocity:scale=1_0"):
        with pytest.raises(InvalidParameterError):
            build_limits([bad], panda)


class TotalSpeedFromRobot(TotalSpeed):
    """The spec form builds Class(robot, **options)."""

    def __init__(self, robot, s_max=1.0):
        super().__init__(robot.dof, s_max)


def test_the_cli_takes_limit_specs(panda, tmp_path, capsys):
    from filtered_ik.cli import main

    csv = tmp_path / "run.csv"
    args = ["run", "--robot", "panda", "--trajectory", "circle", "--duration", "0.3", "--csv", str(csv)]
    assert main([*args, "--limit", "position", "--limit", "velocity:scale=0.25"]) == 0

    data = np.genfromtxt(csv, delimiter=",", names=True)
    dq = np.column_stack([data[n] for n in data.dtype.names if n.startswith("dq")])
    assert np.abs(dq).max() <= 0.25 * panda.velocity_limit.max() * (1 + 1e-9)
    assert main([*args, "--limit", "velocity", "--limits", "on"]) == 2
    assert "not both" in capsys.readouterr().err


@pytest.mark.slow
def test_the_benchmark_takes_limits_and_method_options():
    from filtered_ik.experiments.benchmark.sweep import default_specs, run_one

    specs = default_specs(
        ["filtered:gamma=1e3", "dls"], ["ur5:wrist-pass"], variants=("clean",), with_map=False,
        limits=("position", "velocity:scale=0.5"),
    )  # fmt: skip
    assert {s.method for s in specs} == {"filtered", "dls"}
    f = next(s for s in specs if s.method == "filtered")
    assert f.params == (("gamma", 1000.0),) and f.limits == ("position", "velocity:scale=0.5")
    row = run_one(f).row
    assert row["gamma"] == 1000.0 and "limits=position+velocity:scale=0.5" in row["params"]
    from filtered_ik.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="no option"):
        default_specs(["dls:gamma=1"], ["ur5:wrist-pass"], with_map=False)


class _Box(Limit):
    """A user's box limit returning whatever it is given (for the refusal tests)."""

    name = "given-box"

    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi

    def bounds(self, q, u_prev, dt):
        return self.lo, self.hi


@pytest.mark.parametrize(
    "lo, hi",
    [
        (np.zeros(3), np.ones(3)),  # the wrong length: was a broadcasting error
        (np.full(7, np.nan), np.full(7, np.nan)),  # NaN: was silently no limit
        (np.ones(7), -np.ones(7)),  # lo > hi: the command was −inf
        (np.full(7, np.inf), np.full(7, np.inf)),  # no finite point: the command was +inf
        (None, None),
    ],
)
@pytest.mark.parametrize("name", ["dls", "filtered"])
def test_a_bad_box_is_refused_naming_the_limit(panda, name, lo, hi):
    from filtered_ik.errors import InvalidParameterError

    ctrl = REGISTRY[name].cls(panda, task="position", limits=[_Box(lo, hi)])
    q = panda.default_q0.copy()
    ctrl.reset(q)
    with pytest.raises(InvalidParameterError, match=r"'given-box' \(_Box\): bounds\(\) must give"):
        ctrl.step(q, panda.fk(q) + 0.05, np.zeros(3))


def test_a_row_that_no_command_meets_is_refused(panda):
    """h = −inf: G u ≤ −inf has no solution; it was silently dropped (the command unchanged)."""
    from filtered_ik.errors import InvalidParameterError

    class Impossible(TotalSpeed):
        def constraint(self, q, u_prev, dt):
            return np.ones((1, self.n)), np.array([-np.inf])

    ctrl = REGISTRY["dls"].cls(panda, task="position", limits=[Impossible(panda.dof, 1.0)])
    q = panda.default_q0.copy()
    ctrl.reset(q)
    with pytest.raises(InvalidParameterError, match="h = −inf"):
        ctrl.step(q, panda.fk(q) + 0.05, np.zeros(3))
