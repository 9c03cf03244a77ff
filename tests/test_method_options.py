"""The method-study options of the filtered inverse (issue 19, docs/method.md): the σ_f gain,
the leak (σ_f² I − KᵀK)₊, the K̇ feed-forward, the per-mode step bound and the row-space split;
and that with the options off the paper's law is unchanged bit for bit."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from floor_kernels import compiled_numpy_and_off

from filtered_ik.controllers.filtered import FilteredInverseController, arm_reach
from filtered_ik.errors import InvalidParameterError
from filtered_ik.estimator.filtered_inverse import FilteredInverse
from filtered_ik.linalg import svd_full
from filtered_ik.robot.bundled import load_robot


def close(actual, expected, rtol, scale=None):
    expected = np.asarray(expected, float)
    s = float(np.abs(expected).max()) if scale is None else scale
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * max(s, 1e-300))


def psd_part(A):
    """(A)₊: the positive part of a symmetric matrix."""
    w, Q = np.linalg.eigh(A)
    return (Q * np.maximum(w, 0.0)) @ Q.T


def leaky_derivative(theta, K, gamma, floor):
    """Θ̇ = −Γ(S_ℓKᵀ + KᵀS_r + M_nΘ + ΘM_m), M = (σ_f² I − ·)₊ (an independent oracle)."""
    m, n = K.shape
    Mn = psd_part(floor**2 * np.eye(n) - K.T @ K)
    Mm = psd_part(floor**2 * np.eye(m) - K @ K.T)
    sl = (theta @ K - np.eye(n)) @ K.T
    sr = K.T @ (K @ theta - np.eye(m))
    return -gamma * (sl + sr + Mn @ theta + theta @ Mm)


@pytest.mark.slow
@pytest.mark.parametrize("shape", [(3, 3), (3, 7), (6, 7), (3, 2)])
def test_leak_exact_step_matches_fine_rk4(shape):
    rng = np.random.default_rng(sum(shape))
    m, n = shape
    U, _, Vt = np.linalg.svd(rng.normal(size=shape))
    r = min(m, n)
    s = np.array([1.0, 0.3, 0.02, 0.005, 0.2, 0.1][:r])  # modes above and below σ_f
    K = U[:, :r] @ np.diag(s) @ Vt[:r]
    th0 = rng.normal(size=(n, m))
    gamma, T, floor = 3.0, 0.4, 0.1
    est = FilteredInverse(m, n, gamma, theta0=th0, floor=floor, jit=False)
    est.update(K, T)
    th, h = th0.copy(), T / 1000
    for _ in range(1000):  # RK4 on the oracle's law
        k1 = leaky_derivative(th, K, gamma, floor)
        k2 = leaky_derivative(th + 0.5 * h * k1, K, gamma, floor)
        k3 = leaky_derivative(th + 0.5 * h * k2, K, gamma, floor)
        k4 = leaky_derivative(th + h * k3, K, gamma, floor)
        th = th + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    close(est.theta, th, 1e-9)


def test_leak_fixed_point_is_the_inverse_above_the_floor_and_damped_below():
    rng = np.random.default_rng(1)
    m, n, floor = 3, 6, 0.05
    U, _, Vt = np.linalg.svd(rng.normal(size=(m, n)))
    s = np.array([0.8, 0.2, 0.01])
    K = U @ np.diag(s) @ Vt[:m]
    est = FilteredInverse(m, n, 1e5, theta0=rng.normal(size=(n, m)), floor=floor, jit=False)
    for _ in range(200):
        est.update(K, 1e-2)
    expected = Vt[:m].T @ np.diag(s / np.maximum(s, floor) ** 2) @ U.T
    close(est.theta, expected, 1e-12)
    # the null-space rows of Θ (rows of V beyond r) have decayed too
    assert np.abs(Vt[m:] @ est.theta).max() <= 1e-12 * np.abs(expected).max()


@pytest.mark.slow
def test_leak_keeps_theta_bounded_through_singularities():
    """Θ stays O(1/σ_f) on a K that passes through and sits at rank loss (P2–P4 with the leak;
    P1 is replaced: with K ≡ 0 the leak lets Θ decay to 0 instead of holding it)."""
    floor, dt = 0.02, 1e-3
    est = FilteredInverse(3, 3, 2.5 / (dt * floor**2), floor=floor, jit=False)
    worst = 0.0
    for k in range(3000):
        t = k * dt
        K = np.diag([0.5, 0.3, 0.2 * np.cos(3.0 * t) ** 3])  # σ₃ passes 0 and stays near it
        est.update(K, dt)
        worst = max(worst, float(np.linalg.norm(est.theta, 2)))
    assert worst <= 1.0 / floor * (1 + 1e-9)
    theta_before = est.theta.copy()
    est.update(np.zeros((3, 3)), dt)
    assert np.linalg.norm(est.theta) < np.linalg.norm(theta_before)  # decays, never grows


@pytest.mark.parametrize("c", [2.5, 20.0])
def test_floor_gain_converges_modes_above_the_floor_within_a_tick(c):
    """Γ dt σ_f² = c: from Θ = 0 one tick leaves each diagonal mode at (1 − e^{−2cσ²/σ_f²})/σ
    (composite law), i.e. to rounding for c = 20 on every σ ≥ σ_f."""
    robot = load_robot("ur5")
    dt, floor = 1e-3, 0.05
    ctrl = FilteredInverseController(robot, dt, sigma_floor=floor, floor_rate=c, jit=False)
    assert ctrl.estimator.gamma_scalar == pytest.approx(c / (dt * floor**2), rel=1e-15)
    rng = np.random.default_rng(2)
    U, _, Vt = np.linalg.svd(rng.normal(size=(3, 6)))
    s = np.array([0.9, 0.2, floor])
    K = U @ np.diag(s) @ Vt[:3]
    ctrl.estimator.update(K, dt)
    d = np.diag(Vt[:3] @ ctrl.theta @ U)
    close(d, -np.expm1(-2 * c * (s / floor) ** 2) / s, 1e-13)
    if c == 20.0:
        close(d, 1.0 / s, 1e-15)


@pytest.mark.slow
def test_feedforward_tracks_a_rotating_inverse():
    """K(t) = R(ωt) Σ, Σ constant: without the feed-forward Θ lags K⁺ by O(ω/(Γσ²)); with it the
    lag is O(ω² dt/(Γσ²)) (the first-order update errs by O((ωdt)²) per tick) and vanishes as
    dt → 0, while the plain filter's does not."""
    sig = np.diag([0.5, 0.2])

    def lag(ff, dt):
        est = FilteredInverse(2, 2, 300.0, feedforward=bool(ff), jit=False)
        for k in range(round(1.0 / dt)):
            a = 2.0 * k * dt
            R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            K = R @ sig
            est.update(K, dt)
        return float(np.linalg.norm(est.theta - np.linalg.inv(K)) / np.linalg.norm(np.linalg.inv(K)))

    plain, ff = lag(False, 1e-3), lag(True, 1e-3)
    assert plain > 0.01  # the plain filter visibly lags ...
    assert lag(False, 5e-4) > 0.9 * plain  # ... whatever dt
    assert ff < 0.01 * plain
    assert lag(True, 5e-4) < 0.6 * ff  # first order in dt: halving dt halves the lag


def test_feedforward_leaves_modes_below_the_floor_alone():
    """On modes with σ < converged_floor the feed-forward adds nothing (bounded near singularities)."""
    K0 = np.diag([0.5, 1e-3])
    K1 = np.diag([0.5, 2e-3])
    a = FilteredInverse(2, 2, 10.0, feedforward=True, converged_floor=0.01, theta0=np.diag([2.0, 40.0]), jit=False)
    b = FilteredInverse(2, 2, 10.0, theta0=np.diag([2.0, 40.0]), jit=False)
    a.update(K0, 1e-3)
    b.update(K0, 1e-3)
    a.update(K1, 1e-3)
    b.update(K1, 1e-3)
    close(a.theta[1, 1], b.theta[1, 1], 1e-14)


@pytest.mark.parametrize("row_space", [False, True])
def test_step_bound_caps_each_modal_step(row_space):
    rng = np.random.default_rng(3)
    m, n, dt, eta = 3, 7, 1e-3, 0.3
    est = FilteredInverse(
        m, n, 1e4, theta0=rng.normal(size=(n, m)) * 50, step_bound=eta, row_space=row_space, jit=False
    )
    for _ in range(20):
        K = rng.normal(size=(m, n)) * np.array([[1.0], [0.1], [1e-3]])
        z = rng.normal(size=n) if row_space else None  # without the split only Θ's command is bounded
        u = est.update_and_command(K, dt, rng.normal(size=m), z)
        _, s, V = svd_full(K)
        c = V[:, :m].T @ u
        assert np.all(np.abs(c) <= eta * s / dt * (1 + 1e-12) + 1e-12 * np.abs(u).max())


def test_row_space_split_is_exact_for_the_exact_inverse():
    """With Θ = K⁺ the split command is the pseudoinverse's K⁺v + (I − K⁺K)z."""
    rng = np.random.default_rng(4)
    K = rng.normal(size=(3, 7))
    Kp = np.linalg.pinv(K)
    v, z = rng.normal(size=3), rng.normal(size=7)
    est = FilteredInverse(3, 7, 1.0, theta0=Kp, row_space=True, jit=False)
    est.update_and_command(K, 1e-300, v, z)  # dt → 0: Θ stays K⁺
    est.reset(Kp)
    u = est.update_and_command(K, 1e-300, v, z, modified=False)
    close(u, Kp @ v + z - Kp @ (K @ z), 1e-10)


def _old_exact_scalar(theta, K, h):
    """The composite-law ZOH step as it was before the options (the oracle of bit identity)."""
    U, s, V = svd_full(K)
    m, n = K.shape
    r = min(m, n)
    sn, sm = np.zeros(n), np.zeros(m)
    sn[:r] = s
    sm[:r] = s
    sn *= sn
    sm *= sm
    x = np.add(sn[:, None], sm[None, :])
    x *= -h
    E = np.expm1(x, out=x)
    dpsi = V.T @ theta @ U
    dpsi *= E
    dpsi.reshape(-1)[:: m + 1][:r] -= E.reshape(-1)[:: m + 1][:r] / np.maximum(s, 1e-300)
    return theta + V @ dpsi @ U.T


def test_options_off_are_bit_identical_to_the_paper_law():
    rng = np.random.default_rng(5)
    est = FilteredInverse(3, 3, 1.5e5, jit=False)
    theta = np.zeros((3, 3))
    for _ in range(50):
        K = rng.normal(size=(3, 3)) * 0.3
        v = rng.normal(size=3)
        u = est.update_and_command(K, 1e-3, v)
        theta = _old_exact_scalar(theta, K, 1.5e5 * 1e-3)
        assert np.array_equal(est.theta, theta)
        assert np.array_equal(u, theta @ (theta.T @ (K.T @ v)))


def test_paper_profile_is_unchanged():
    ctrl = FilteredInverseController(load_robot("zebra_zero"))
    cfg = ctrl.config()
    assert cfg["gamma"] == 1.5e5 and cfg["sigma_floor"] is None and cfg["length"] is None
    assert not (cfg["feedforward"] or cfg["row_space"] or cfg["leak"]) and cfg["step_bound"] is None


def test_weighting_leaves_the_exact_inverse_unchanged():
    """u of K̃ = W K with ṽ = W v equals u of K with v once Θ has converged (full row rank)."""
    robot = load_robot("ur5")
    q = robot.default_q0
    a = FilteredInverseController(robot, task="pose", sigma_floor=1e-3, floor_rate=40.0, length="reach", jit=False)
    b = FilteredInverseController(robot, task="pose", sigma_floor=1e-3, floor_rate=40.0, length=1.0, jit=False)
    p = robot.pose(q)
    target = p.homogeneous.copy()
    target[:3, 3] += [0.01, -0.02, 0.005]
    for _ in range(3):
        ua, ub = a.step(q, target, np.zeros(6)), b.step(q, target, np.zeros(6))
    close(ua, ub, 1e-9)
    assert a.manipulability == pytest.approx(b.manipulability, rel=1e-9)
    assert arm_reach(robot) == pytest.approx(a.length)


def test_bad_options_are_refused():
    robot = load_robot("ur5")
    with pytest.raises(InvalidParameterError, match="not both"):
        FilteredInverseController(robot, gamma=1e4, sigma_floor=0.05)
    with pytest.raises(InvalidParameterError, match="sigma_floor"):
        FilteredInverseController(robot, sigma_floor=0, leak=True)
    with pytest.raises(InvalidParameterError, match="length"):
        FilteredInverseController(robot, length="far")
    with pytest.raises(InvalidParameterError, match=">= 0"):
        FilteredInverseController(robot, sigma_floor=-1.0)
    with pytest.raises(InvalidParameterError, match="exact integrator"):
        FilteredInverse(3, 3, 1.0, integrator="euler", floor=0.1, jit=False)


def test_demand_floor_leaves_a_mode_that_is_asked_little_undamped():
    """Mode floor² = min(σ_f², β|u_iᵀv| dt): with v along the first mode only, the second
    (σ < σ_f, asked nothing) converges to 1/σ, the first stays damped if its demand is large."""
    K = np.diag([0.01, 0.02])  # both below σ_f = 0.05
    v = np.array([100.0, 0.0])  # demand β|u₁ᵀv|dt = 4·100·1e-3 = 0.4 ≫ σ_f² on mode 1, 0 on mode 2
    est = FilteredInverse(2, 2, 2.5 / (1e-3 * 0.05**2), floor=0.05, demand=4.0, jit=False)
    for _ in range(3000):
        est.update_and_command(K, 1e-3, v)
    close(np.diag(est.theta), [0.01 / 0.05**2, 1 / 0.02], 1e-9)


def _fold_run(est, steps=3000, dt=1e-3, lam=5.0, kappa=0.3, overshoot=0.05):
    """A one-joint fold: p(s) = −κs²/2 (reach 0 at s = 0), target ``overshoot`` beyond reach.
    Returns (fold crossings: sign changes of s, peak |u| [rad/s])."""
    s, crossings, peak = 0.3, 0, 0.0
    for _ in range(steps):
        K = np.array([[-kappa * s]])
        v = np.array([lam * (overshoot + kappa * s * s / 2)])
        u = float(est.update_and_command(K, dt, v)[0])
        peak = max(peak, abs(u))
        crossings += (s + dt * u) * s < 0
        s += dt * u
    return crossings, peak


@pytest.mark.slow
@pytest.mark.parametrize("jit", [False, True])
def test_mode_speed_bounds_every_modes_command_at_the_fixed_point(jit):
    """ω (docs/method.md §8): at Θ's fixed point no mode's command exceeds ω; a mode whose
    1/σ command is slower than ω keeps it (gain 1/σ), a faster one gets δσ³/f⁴ with f = δ/ω
    (its floor lifted above σ_f), and without ω that mode moves at δ/σ."""
    rng = np.random.default_rng(5)
    U, _, Vt = np.linalg.svd(rng.normal(size=(3, 6)))
    s = np.array([0.9, 0.2, 0.01])
    K = U @ np.diag(s) @ Vt[:3]
    delta = np.array([0.5, 3.0, 0.05])  # |u_iᵀ v| [1/s]
    v = U @ delta
    dt, floor, omega = 1e-3, 0.03, 2.0
    gamma = 2.5 / (dt * floor**2)

    def modal_speeds(**kw):
        est = FilteredInverse(3, 6, gamma, floor=floor, demand=4.0, jit=jit, **kw)
        for _ in range(300):
            u = est.update_and_command(K, dt, v)
        return np.abs(Vt[:3] @ u)

    bounded, free = modal_speeds(mode_speed=omega), modal_speeds()
    assert (bounded <= omega * (1 + 1e-9)).all()
    close(bounded[0], delta[0] / s[0], 1e-9)  # slower than ω: exact inverse
    f = delta[1] / omega  # lifted floor, above σ_f
    close(bounded[1], delta[1] * s[1] ** 3 / f**4, 1e-6)
    close(free[1], delta[1] / s[1], 1e-9)  # without ω: 15 rad/s
    with pytest.raises(InvalidParameterError, match="demand"):
        FilteredInverse(3, 6, gamma, floor=floor, mode_speed=omega, jit=False)


@pytest.mark.slow
def test_fold_is_crossed_by_a_pseudoinverse_like_gain_and_not_with_the_floor():
    """§3 of docs/method.md: the Newton-like step crosses the fold when σ² < κλE dt (here
    0.3·5·0.05·1e-3 ⇒ σ < 8.7e-3) once Θ has reached 1/σ there: a gain fast enough for that
    (Γ = 1.5e8) jumps across it at tens of rad/s; with the leak's floor σ_f² > κλE dt
    (σ_f = 0.03) the gain stays ≤ 1/σ_f and the arm never crosses."""
    crossings, peak = _fold_run(FilteredInverse(1, 1, 1.5e8, jit=False))
    assert crossings >= 3 and peak > 50.0
    for demand in (None, 4.0):
        est = FilteredInverse(1, 1, 2.5 / (1e-3 * 0.03**2), floor=0.03, demand=demand, jit=False)
        crossings, peak = _fold_run(est)
        assert crossings == 0 and peak < 5.0 * 0.1 / 0.03  # λE_max/σ_f with E ≤ 0.1


def test_limit_demand_sets_the_qp_damping_from_the_commanded_task_speed(monkeypatch):
    import filtered_ik.controllers.base as base

    seen = []
    real = base.enforce

    def spy(K, u, lo, hi, **kw):
        seen.append((float(np.linalg.norm(K @ u)), kw["damping"], kw["demand_damping"]))
        return real(K, u, lo, hi, **kw)

    monkeypatch.setattr(base, "enforce", spy)
    robot = load_robot("ur5")
    q = robot.default_q0
    target = robot.pose(q).translation + np.array([0.5, 0.0, 0.0])  # far: the velocity limits bind
    for gate, expected_gate in ((None, 1.05), (2.0, 2.0), (0, 0.0)):
        seen.clear()
        ctrl = FilteredInverseController(
            robot, sigma_floor=0.03, leak=True, length="reach", limit_demand=1.0, limit_gate=gate
        )
        ctrl.step(q, target, np.zeros(3))
        assert seen, "the limits did not bind"
        speed, mu, (mu_d, g) = seen[-1]
        assert mu == ctrl.limit_damping == 1e-5  # the configured μ is passed, and not changed
        assert mu_d == pytest.approx(1.0 * ctrl.length * speed * ctrl.dt, rel=1e-12)
        assert g == expected_gate and ctrl.config()["limit_gate"] == (g or None)
    seen.clear()
    FilteredInverseController(robot, limit_demand=0).step(q, target, np.zeros(3))
    assert seen and seen[-1][2] is None  # no demand damping: the plain QP


def test_limit_gate_resolves_from_the_profile_and_refuses_what_it_cannot_do():
    robot = load_robot("ur5")
    assert FilteredInverseController(robot).limit_gate == 1.05
    assert FilteredInverseController(robot, limit_demand=0).limit_gate is None
    assert FilteredInverseController(load_robot("zebra_zero")).limit_gate is None  # the paper: no QP damping
    with pytest.raises(InvalidParameterError, match="needs limit_demand"):
        FilteredInverseController(robot, limit_demand=0, limit_gate=2.0)
    with pytest.raises(InvalidParameterError, match="must be >= 1"):
        FilteredInverseController(robot, limit_gate=0.5)
    for bad in (-1.0, math.nan, math.inf, "1.05", True):
        with pytest.raises(InvalidParameterError, match="limit_gate"):
            FilteredInverseController(robot, limit_gate=bad)


def test_floor_law_config_records_every_gain_and_the_numpy_only_options_refuse_jit():
    import json

    from filtered_ik.controllers.filtered import FLOOR_LAW

    robot = load_robot("panda")
    ctrl = FilteredInverseController(robot, **FLOOR_LAW, jit=False)
    assert ctrl.backend == "numpy"
    cfg = json.loads(json.dumps(ctrl.config()))
    assert cfg["sigma_floor"] == 0.03 and cfg["leak"] and cfg["demand"] == 4.0 and cfg["limit_demand"] == 1.0
    assert cfg["floor_rate"] == 2.5 and cfg["length"] == pytest.approx(arm_reach(robot))
    assert ctrl.estimator.gamma_scalar == pytest.approx(2.5 / (1e-3 * 0.03**2), rel=1e-15)
    with pytest.raises(InvalidParameterError, match="numpy path only"):
        FilteredInverseController(robot, feedforward=True, jit=True)
    # never silently ignored: the estimator refuses them on the compiled path too
    from filtered_ik.estimator import compiled

    if compiled.usable():
        with pytest.raises(InvalidParameterError, match="numpy path only"):
            FilteredInverse(3, 7, 1.0, floor=0.03, step_bound=0.5)
        assert FilteredInverse(3, 7, 1.0, floor=0.03, demand=4.0).backend == "compiled"


def test_cli_takes_the_floor_law_options(capsys):
    from filtered_ik.cli import main

    spec = "filtered:sigma_floor=0.03:length=reach:leak=on:demand=4:limit_demand=1"
    code = main(
        ["compare", "--robot", "ur5", "--trajectory", "singular", "--duration", "0.05", "--controllers", spec]
    )
    assert code == 0, capsys.readouterr().err
    code = main(["compare", "--robot", "ur5", "--duration", "0.05", "--controllers", "filtered:leak=off:demand=4"])
    assert code == 2  # demand without the leak: one line on stderr
    assert "leak" in capsys.readouterr().err


def test_escape_needs_the_leak_and_is_recorded():
    """The fold escape κ_e (docs/method.md §9) acts on the modes below the leak's floor, on a
    wide or a tall K: refused without the leak and with Euler; recorded in ``config()``; 0
    turns it off."""
    robot = load_robot("ur5")
    assert FilteredInverseController(robot, escape=0.5).config()["escape"] == 0.5
    assert FilteredInverseController(robot, escape=0).escape is None
    zebra = load_robot("zebra_zero")  # 3 joints: a pose task's K is tall, and may still fold
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tall = FilteredInverseController(zebra, task="pose", escape=0.5, sigma_floor=0.03, leak=True)
    assert tall.escape == 0.5 and tall.estimator.escape == 0.5
    assert FilteredInverse(6, 3, 1.0, floor=0.03, escape=0.5).escape == 0.5
    with pytest.raises(InvalidParameterError, match="leak"):
        FilteredInverseController(robot, escape=0.5, leak=False)
    with pytest.raises(InvalidParameterError, match="integrator"):
        FilteredInverse(3, 6, 1.0, floor=0.03, escape=0.5, integrator="euler")


PLANAR_2R = """<robot name="planar_2r">
  <link name="base"/><link name="upper"/><link name="fore"/><link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3.0" upper="3.0" effort="10" velocity="3.0"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3.0" upper="3.0" effort="10" velocity="3.0"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="0.25 0 0"/></joint>
</robot>"""


@pytest.mark.slow
def test_escape_leaves_the_fold_of_a_tall_task(tmp_path):
    """A planar 2R arm on a position task (K 3×2, rank 2 at most: tall) driven to full stretch
    by a target beyond reach, which then comes back inside: with the escape the arm follows it
    back (recovered, error window RMS under 20 mm); without it the arm stays on the fold (the
    stretched elbow's mode is damped to σ³/f⁴ and never leaves: not recovered). The compiled
    update with its compiled escape gives the numpy path's command on every tick."""
    from filtered_ik.experiments.benchmark import metrics, scenarios
    from filtered_ik.experiments.benchmark.loop import run_loop

    urdf = tmp_path / "planar_2r.urdf"
    urdf.write_text(PLANAR_2R)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = scenarios.build(f"{urdf}:out-of-reach", None, (("duration", 5.0),))
        runs = {
            name: FilteredInverseController(sc.robot, 1e-3, task=sc.task, **kw)
            for name, kw in (("escape", {}), ("numpy", {"jit": False}), ("off", {"escape": 0}))
        }
        traces = {name: run_loop(ctrl, sc, 0.0, 0, 0) for name, ctrl in runs.items()}
    assert runs["escape"].m > runs["escape"].n and runs["escape"].escape == 0.5
    got = {name: metrics.compute(tr, sc, 1e-3) for name, tr in traces.items()}
    assert np.isfinite(got["escape"]["recovery_s"]) and got["escape"]["rms_error_m"] < 0.02
    assert got["off"]["recovery_s"] == np.inf and got["off"]["rms_error_m"] > 3 * got["escape"]["rms_error_m"]
    u_fast, u_ref = np.asarray(traces["escape"].u), np.asarray(traces["numpy"].u)
    scale = np.abs(u_ref).max(axis=1, keepdims=True) + 1e-300
    assert (np.abs(u_fast - u_ref) <= 1e-9 * scale).all()


ELBOW_3R = Path(__file__).resolve().parents[1] / "scripts" / "urdf" / "elbow_3r.urdf"


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["2r", "3r"])
def test_curvature_escape_leaves_the_fold_within_the_velocity_limits(tmp_path, arm):
    """With the velocity limits on, the escape's departure sized by the fold's curvature
    (docs/method.md §11) brings an arm back from full stretch when the target returns:
    on a planar 2R (tall K, the estimator's compiled call) and a spatial 3R elbow arm (square K,
    the controller's fused tick), the error-window RMS is under 0.6× and the recovery shorter
    than with §10's law (``curvature_escape=False``, ``curvature_floor=0``), the limits step
    after it keeps every joint within its velocity limit, and the compiled command equals the
    numpy one to 1e-9 relative on every tick."""
    from filtered_ik.experiments.benchmark import metrics, scenarios
    from filtered_ik.experiments.benchmark.loop import run_loop

    if arm == "2r":
        urdf = tmp_path / "planar_2r.urdf"
        urdf.write_text(PLANAR_2R)
    else:
        urdf = ELBOW_3R
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = scenarios.build(f"{urdf}:out-of-reach", None, (("duration", 5.0),))
        runs = {
            name: FilteredInverseController(sc.robot, 1e-3, task=sc.task, **kw)
            for name, kw in (
                ("sized", {}),
                ("numpy", {"jit": False}),
                ("off", {"curvature_escape": False, "curvature_floor": 0}),  # §10's law
            )
        }
        traces = {name: run_loop(ctrl, sc, 0.0, 0, 0) for name, ctrl in runs.items()}
    sized = runs["sized"]
    assert sized.velocity_limits and sized.curvature_escape and sized.config()["curvature_escape"] is True
    assert sized.backend == "compiled" and (sized.m > sized.n) == (arm == "2r")
    got = {name: metrics.compute(tr, sc, 1e-3) for name, tr in traces.items()}
    assert got["sized"]["rms_error_m"] < 0.6 * got["off"]["rms_error_m"]
    assert got["sized"]["recovery_s"] < got["off"]["recovery_s"]
    u_fast, u_ref = np.asarray(traces["sized"].u), np.asarray(traces["numpy"].u)
    assert (np.abs(u_fast) <= sc.robot.velocity_limit * (1 + 1e-9)).all()
    scale = np.abs(u_ref).max(axis=1, keepdims=True) + 1e-300
    assert (np.abs(u_fast - u_ref) <= 1e-9 * scale).all()


@pytest.mark.slow
@pytest.mark.parametrize("case", ["3r", "ur5-pose"])
def test_curvature_floor_tracks_closer_to_a_gently_curved_fold(case):
    """With the velocity limits on, the demand floor that reads the fold's curvature
    (docs/method.md §13) tracks a stretch closer to the fold: the 3R elbow arm (square K) and
    the UR5 pose task (the controller's fused tick) are more accurate than with
    ``curvature_floor=0`` (measured 0.111 → 0.100 mm and 0.332 → 0.288 mm), every joint stays
    within its velocity limit, the compiled command equals the numpy one to 1e-9 relative on
    every tick, and with the velocity limits off the option changes nothing, bit for bit."""
    from filtered_ik.experiments.benchmark import metrics, scenarios
    from filtered_ik.experiments.benchmark.loop import run_loop

    arm, task = (str(ELBOW_3R), None) if case == "3r" else ("ur5", "pose")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = scenarios.build(f"{arm}:stretch", task, (("duration", 5.0),))

        def run(**kw):
            ctrl = FilteredInverseController(sc.robot, 1e-3, task=sc.task, **kw)
            return ctrl, run_loop(ctrl, sc, 0.0, 0, 0)

        (ctrl, curved), (_, numpy_path), (_, flat) = run(), run(jit=False), run(curvature_floor=0)
        (_, free), (_, free_flat) = run(limits=[]), run(limits=[], curvature_floor=0)
    assert ctrl.backend == "compiled" and ctrl.curvature_floor == 0.25 and ctrl.config()["curvature_floor"] == 0.25
    got = {name: metrics.compute(tr, sc, 1e-3)["rms_error_m"] for name, tr in (("curved", curved), ("flat", flat))}
    assert got["curved"] < 0.95 * got["flat"]
    u, u_ref = np.asarray(curved.u), np.asarray(numpy_path.u)
    assert (np.abs(u) <= sc.robot.velocity_limit * (1 + 1e-9)).all()
    # relative to each tick's command, and to the run's where a tick's is at rounding level (the start)
    scale = np.abs(u_ref).max(axis=1, keepdims=True) + 1e-12 * np.abs(u_ref).max()
    assert (np.abs(u - u_ref) <= 1e-9 * scale).all()
    assert np.array_equal(np.asarray(free.u), np.asarray(free_flat.u))  # no velocity limit: off


def test_curvature_floor_is_the_demand_floor_over_the_folds_own_curvature():
    """The numpy step's floors on the 3R elbow arm near full stretch: f_j² = min(σ_f², β
    max(|c_j|, c_min) |ũ_jᵀṽ| dt) for the modes below σ_f, c_j = ũ_jᵀ W H[v_j, v_j] from
    central finite differences of Pinocchio's frame Jacobian (an independent oracle); the modes
    above σ_f and c_min = 0 keep the demand floor min(σ_f², β |ũ_jᵀṽ| dt)."""
    import pinocchio as pin

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(ELBOW_3R)
    ell = arm_reach(robot)
    data = robot.create_data()

    def frame_jacobian(qq):
        return pin.computeFrameJacobian(
            robot.model, data, robot.to_pinocchio(qq), robot.tip_frame_id, pin.LOCAL_WORLD_ALIGNED
        )

    q = robot.default_q0.copy()
    q[2] = 0.05  # the elbow nearly straight: σ̃ ≈ 0.01, below the floor
    J = frame_jacobian(q)
    weights = np.full(3, 1.0 / ell)
    K = weights[:, None] * J[:3]
    v = np.array([0.05, -0.02, 0.03]) * weights
    beta, floor, dt = 4.0, 0.03, 1e-3
    for c_min in (0.25, 0.0):
        est = FilteredInverse(3, 3, 2.5 / (dt * floor**2), floor=floor, demand=beta, escape=0.5, jit=False)
        est.update_and_command(
            K, dt, v, None, fold=(np.ascontiguousarray(J), weights, 5.0, True, c_min, 0.0, np.zeros(3), 0.0)
        )
        U, s, Vt = np.linalg.svd(K)
        assert s[-1] < floor  # the case has a mode below the floor
        for j in range(3):
            d = abs(U[:, j] @ v)
            scale = 1.0
            if c_min > 0 and s[j] < floor:
                vj, eps = Vt[j], 1e-6
                H = (frame_jacobian(q + eps * vj) - frame_jacobian(q - eps * vj)) @ vj / (2 * eps)
                scale = max(abs(U[:, j] @ (weights * H[:3])), c_min)
            expected = min(floor**2, beta * scale * d * dt)
            assert est._mode_f2[j] == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize(
    "option, value, default",
    [("curvature_floor", 0.25, 0.25), ("crossing_hold", 0.02, 0.01), ("fold_step", 0.25, 0.5)],
)
def test_curvature_options_resolve_from_the_profile_and_refuse_what_they_cannot_do(option, value, default):
    """The options that read the escape's curvature (§13, §14): the real-arm profile's value
    with or without limits, none with the escape off or on the paper's model, 0 turns them
    off, a value is kept, and without the escape or with a bad value they are refused naming
    the option."""
    robot = load_robot("ur5")
    assert getattr(FilteredInverseController(robot), option) == default
    assert getattr(FilteredInverseController(robot, limits=[]), option) == default  # resolved either way
    assert getattr(FilteredInverseController(robot, **{option: value}), option) == value
    assert getattr(FilteredInverseController(robot, escape=0), option) is None
    assert FilteredInverseController(robot, **{option: 0}).config()[option] is None
    assert getattr(FilteredInverseController(load_robot("zebra_zero")), option) is None  # the paper's law
    with pytest.raises(InvalidParameterError, match="needs escape"):
        FilteredInverseController(robot, escape=0, **{option: value})
    for bad in (-value, math.nan, math.inf, str(value), True):
        with pytest.raises(InvalidParameterError, match=option):
            FilteredInverseController(robot, **{option: bad})


def _crossing_case(rng, m, n):
    """A random frame Jacobian J (6×n) whose weighted task rows K̃ = diag(w) J[:m] have one
    singular value far below σ_f/2 = 0.015, and K̃'s factors in the kernels' wide form."""
    J = rng.normal(size=(6, n))
    w = rng.uniform(0.5, 2.0, size=m)
    U, s, Vt = np.linalg.svd(w[:, None] * J[:m], full_matrices=False)
    s[-1] = rng.uniform(1e-4, 1e-2)  # a mode close to a singularity
    s[:-1] = np.maximum(s[:-1], 0.1)
    J[:m] = (U * s) @ Vt / w[:, None]
    return J, w


def test_crossing_hold_keeps_each_flat_modes_speed_and_nothing_else():
    """The crossing hold's kernel (docs/method.md §14) on generated cases, wide and tall K̃:
    every mode with σ_j < σ_f/2, |c_j| < c_max and a demand share |u_jᵀṽ| ≤ HOLD_SHARE ‖ṽ‖ ends
    with |v_jᵀu| ≥ e^{−λdt}|v_jᵀu_last| (exactly that where it was slower, unchanged where it
    was faster), the command moves only along those v_j, and with c_max = 0 (no mode flat),
    a demand along the mode above the share (not a crossing the target makes) or every
    σ_j ≥ σ_f/2 nothing moves."""
    from filtered_ik.estimator import compiled as kernels

    rng = np.random.default_rng(14)
    floor2, decay = 0.03**2, float(np.exp(-5.0 * 1e-3))
    kinds = set()
    for m, n in [(6, 6), (3, 6), (6, 7), (3, 3)]:
        for i in range(40):
            J, w = _crossing_case(rng, m, n)
            K = w[:, None] * J[:m]
            U, s, Vt = np.linalg.svd(K, full_matrices=False)
            B = K.T @ U  # the kernels' W = K̃ᵀU: v_j = W_j / σ_j
            u, u_last = rng.normal(size=n), rng.normal(size=n) * rng.uniform(0.1, 10.0)
            u_last[:] += 5.0 * rng.normal() * Vt[-1]  # a fast last command along the near-singular mode
            v = rng.normal(size=m)
            share = rng.uniform(0.0, 0.2) if i % 2 else rng.uniform(0.2, 1.0)  # of the rest's norm
            rest = v - (U[:, -1] @ v) * U[:, -1]
            v = rest + share * np.linalg.norm(rest) * rng.choice([-1.0, 1.0]) * U[:, -1]
            crossed = abs(U[:, -1] @ v) <= kernels.HOLD_SHARE * np.linalg.norm(v)
            tol = 1e-9 * (np.abs(u).max() + np.abs(u_last).max())  # v_j = W_j/σ_j rounds to ~ε‖K‖/σ_j
            for c_max in (1e9, 0.0):
                got = u.copy()
                kernels.crossing_hold(
                    U, B, s * s, floor2, np.ascontiguousarray(J), w, c_max, decay, u_last, v, got
                )
                held = [j for j in range(len(s)) if s[j] ** 2 < floor2 / 4 and c_max > 0 and crossed]
                assert held == ([len(s) - 1] if c_max > 0 and crossed else [])
                kinds.add((c_max > 0, bool(crossed)))
                for j in range(len(s)):
                    vj = Vt[j]
                    want = decay * (vj @ u_last)
                    if j in held and abs(want) > abs(vj @ u):
                        assert abs(vj @ got - want) <= tol
                    else:
                        assert abs(vj @ got - vj @ u) <= tol
                rest = got - u - sum(((got - u) @ Vt[j]) * Vt[j] for j in held)
                assert np.abs(rest).max() <= tol  # only along the held v_j
            got = u.copy()  # no mode that close to a singularity: nothing to hold
            kernels.crossing_hold(
                U, B, np.maximum(s, 0.02) ** 2, floor2, np.ascontiguousarray(J), w, 1e9, decay, u_last, v, got
            )
            assert np.array_equal(got, u)
    assert kinds == {(True, True), (True, False), (False, True), (False, False)}


@pytest.mark.parametrize("m, n", [(6, 6), (3, 2), (6, 5)])
def test_crossing_hold_is_the_same_in_the_estimators_compiled_call_and_numpy(m, n):
    """The estimator's own compiled call (the path of a tall K) and its numpy step apply the
    crossing hold alike: 20 generated ticks with a mode below σ_f/2 that the demand crosses
    (a small share of it along the mode), every mode taken as flat (c_max = 1e9), commands
    equal to 1e-9 relative, and the hold acted (the command differs from the one without it)."""
    rng = np.random.default_rng(m * 10 + n)
    dt = 1e-3
    fast, ref, off = compiled_numpy_and_off(m, n, dt)
    moved = 0.0
    for _ in range(20):
        J, w = _crossing_case(rng, min(m, 6), n) if m <= n else _crossing_case_tall(rng, m, n)
        K = w[:, None] * J[:m]
        v, last = rng.normal(size=m) * 0.1, rng.normal(size=n)
        u_min = np.linalg.svd(K, full_matrices=False)[0][:, -1]  # the near-singular mode's u_j
        v -= 0.99 * (u_min @ v) * u_min  # a demand that crosses it (the share test passes)
        fold = (np.ascontiguousarray(J), w, 5.0, False, 0.0, 1e9, last, 0.0)
        u_fast = fast.update_and_command(K, dt, v, None, fold=fold)
        u_ref = ref.update_and_command(K, dt, v, None, fold=fold)
        u_off = off.update_and_command(K, dt, v, None, fold=(*fold[:5], 0.0, last, 0.0))
        assert np.abs(u_fast - u_ref).max() <= 1e-9 * np.abs(u_ref).max()
        moved = max(moved, float(np.abs(u_ref - u_off).max() / np.abs(u_ref).max()))
    assert moved > 1e-3


def _crossing_case_tall(rng, m, n):
    """As :func:`_crossing_case` for a tall K̃ (m > n): one of its n singular values small."""
    J = rng.normal(size=(6, n))
    w = rng.uniform(0.5, 2.0, size=m)
    U, s, Vt = np.linalg.svd(w[:, None] * J[:m], full_matrices=False)
    s[-1] = rng.uniform(1e-4, 1e-2)
    s[:-1] = np.maximum(s[:-1], 0.1)
    J[:m] = (U * s) @ Vt / w[:, None]
    return J, w


@pytest.mark.slow
@pytest.mark.parametrize("limits", [True, False])
def test_crossing_hold_carries_a_wrist_pass_through_without_extra_flips(limits):
    """The UR5's fast wrist pass (docs/method.md §14): the hold keeps the wrist joints from
    reversing twice per crossing — chatter ≤ 1 flip/s where it is ≥ 1.5 without the hold
    (measured 1.00 vs 1.67) — at the same accuracy (within 1e-3 relative); on the approach,
    whose target stops at the wrist singularity, it costs no accuracy (within 1 %); the fused
    tick's commands equal the numpy path's to 1e-9 relative on every tick."""
    from filtered_ik.experiments.benchmark import metrics, scenarios
    from filtered_ik.experiments.benchmark.loop import run_loop

    lim = {} if limits else {"limits": []}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        passing = scenarios.build("ur5:wrist-pass", None, (("amplitude", 0.1), ("cycles", 1.0), ("period", 2.0)))
        approach = scenarios.build("ur5:approach", None, ())

        def run(sc, **kw):
            ctrl = FilteredInverseController(sc.robot, 1e-3, task=sc.task, **lim, **kw)
            tr = run_loop(ctrl, sc, 0.0, 0, 0)
            return ctrl, tr, metrics.compute(tr, sc, 1e-3)

        (ctrl, held, m_held), (_, ref, _), (_, _, m_free) = (
            run(passing),
            run(passing, jit=False),
            run(passing, crossing_hold=0),
        )
        (_, _, a_held), (_, _, a_free) = run(approach), run(approach, crossing_hold=0)
    assert ctrl.backend == "compiled" and ctrl.crossing_hold == 0.01
    assert m_held["chatter_hz"] <= 1.0 < 1.5 <= m_free["chatter_hz"]
    assert m_held["rms_error_m"] == pytest.approx(m_free["rms_error_m"], rel=1e-3)
    assert a_held["rms_error_m"] <= 1.01 * a_free["rms_error_m"]
    u, u_ref = np.asarray(held.u), np.asarray(ref.u)
    # relative to each tick's command, and to the run's where a tick's is at rounding level (the start)
    scale = np.maximum(np.abs(u_ref).max(axis=1, keepdims=True), 1e-6 * np.abs(u_ref).max())
    assert (np.abs(u - u_ref) <= 1e-9 * scale).all()


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["ur5", "ur10"])
def test_crossing_hold_leaves_a_singularity_the_target_does_not_cross(arm):
    """The wrist singularity sweep (the ``singular`` pose trajectory of
    ``scripts/physics_table.py``, limits on): it starts 25–28 mm off the path and the arm comes
    to the wrist singularity while still closing that error, with a finite demand along the
    vanishing direction. Holding the last command there carried the arm the wrong way (UR5
    3.84 → 30.0 mm RMS before the hold read the demand's share); now the hold does not act on
    it: the same RMS error to 1e-3 relative, where the fast wrist pass still gets its calm
    (:func:`test_crossing_hold_carries_a_wrist_pass_through_without_extra_flips`)."""
    from filtered_ik.sim.runner import simulate
    from filtered_ik.trajectories.scenarios import resolve_trajectory

    robot = load_robot(arm)
    rms = []
    for kw in ({"crossing_hold": 0}, {}):  # on by default
        ctrl = FilteredInverseController(robot, 1e-3, task="pose", **kw)
        assert ctrl.crossing_hold == (None if kw else 0.01)
        traj, q0 = resolve_trajectory("singular", robot, robot.default_q0, task="pose")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = simulate(robot, ctrl, traj, q0, None, meta={})
        rms.append(float(np.sqrt(np.mean(np.asarray(log.error) ** 2))))
    assert rms[0] > 1e-3  # the start error: a sweep the arm does not follow at first
    assert rms[1] == pytest.approx(rms[0], rel=1e-3)


@pytest.mark.parametrize("jit", [True, False])
def test_crossing_hold_remembers_the_command_at_the_entry_into_its_region(jit):
    """The hold's memory (docs/method.md §14): outside the hold region (every σ̃_j ≥ σ_f/2) it
    is the tick's command; inside, it keeps the command of the tick before the arm entered,
    decayed by e^{−λ dt} per tick, whatever the law commands there — on the fused tick and on
    the numpy path alike (a memory that followed the command would keep the peaks of a noisy
    one)."""
    robot = load_robot("ur5")
    ctrl = FilteredInverseController(robot, task="pose", crossing_hold=0.01, jit=jit)
    if jit and ctrl.backend != "compiled":
        pytest.skip("numba is not installed")
    decay = math.exp(-ctrl.lam * ctrl.dt)
    q = robot.default_q0.copy()
    target = robot.pose(q).homogeneous
    target[:3, 3] += 0.01
    twist = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    ctrl.reset(q)
    u0 = ctrl.step(q, target, twist).copy()
    assert np.array_equal(ctrl._last, u0)  # outside the region: the command itself
    q_sing = q.copy()
    q_sing[4] = 0.004  # next to the wrist singularity: σ̃_min < σ_f/2
    target = robot.pose(q_sing).homogeneous
    target[:3, 3] += 0.01
    commands = []
    for k in range(1, 6):
        commands.append(ctrl.step(q_sing, target, twist).copy())
        assert ctrl.estimator.singular_values.min() < ctrl.estimator.floor / 2
        np.testing.assert_allclose(ctrl._last, decay**k * u0, rtol=1e-12, atol=0.0)
    assert np.abs(np.array(commands) - u0).max() > 1e-3 * np.abs(u0).max()  # the law moved on


@pytest.mark.slow
def test_crossing_hold_costs_nothing_under_sensor_noise_on_the_physics_plant():
    """The benchmark's ``physics-noise`` row of the UR5 wrist pass (MuJoCo, 5e-4 rad sensor
    noise, limits on): a memory that followed the command kept the noise's peaks along the flat
    mode and lost 2.3× (0.0242 → 0.0566 mm RMS); the entry memory stays within 5 % of the hold
    off (measured 0.0244 mm) and keeps the clean physics row's gain (0.0115 → 0.0109 mm)."""
    pytest.importorskip("mujoco")
    from filtered_ik.experiments.benchmark.sweep import RunSpec, run_one

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = {
            (variant, hold): run_one(
                RunSpec("filtered", "ur5:wrist-pass", variant, params=(("crossing_hold", hold),))
            ).row["rms_error_m"]
            for variant in ("physics-noise", "physics")
            for hold in (0.0, 0.01)
        }
    assert rows["physics-noise", 0.01] <= 1.05 * rows["physics-noise", 0.0]
    assert rows["physics", 0.01] < rows["physics", 0.0]


def test_crossing_hold_state_is_reset_and_copied():
    """The last command the hold reads is the controller's state: after reset() a run repeats
    bit for bit, and a copy made mid-run continues exactly as the original."""
    import copy

    robot = load_robot("ur5")
    ctrl = FilteredInverseController(robot, task="pose")
    q0 = robot.default_q0.copy()
    q0[4] = 0.004  # next to the wrist singularity: the hold acts
    target = robot.pose(q0).homogeneous
    target[:3, 3] += 0.01
    twist = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])  # a rotation the wrist crossing serves

    def run(c, q, k):
        out = []
        for _ in range(k):
            u = c.step(q, target, twist)
            q = q + 1e-3 * u
            out.append(u.copy())
        return q, np.array(out)

    ctrl.reset(q0)
    _, first = run(ctrl, q0.copy(), 30)
    ctrl.reset(q0)
    q_mid, again = run(ctrl, q0.copy(), 15)
    twin = copy.deepcopy(ctrl)
    _, rest = run(ctrl, q_mid.copy(), 15)
    _, rest_twin = run(twin, q_mid.copy(), 15)
    assert np.array_equal(first[:15], again)
    assert np.array_equal(first[15:], rest)
    assert np.array_equal(rest, rest_twin)


def test_curvature_speed_closes_the_demand_on_the_folds_second_order_model():
    """ṡ = 2d/(σ + √(σ² + 2cd dt)) solves σ ṡ dt + ½ c (ṡ dt)² = d dt for inward demands (d c > 0),
    tends to d/σ far from the fold and is √(2d/(c dt)) on it (σ = 0): generated values."""
    from filtered_ik.estimator import compiled as kernels

    rng = np.random.default_rng(11)
    for _ in range(200):
        sigma, c, dt = 10 ** rng.uniform(-6, 0), 10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-4, -2)
        d = np.sign(rng.standard_normal()) * 10 ** rng.uniform(-4, 1)
        c *= np.sign(d)
        sd = kernels.curvature_speed(sigma, c, d, dt)
        assert np.sign(sd) == np.sign(d)
        residual = sigma * sd * dt + 0.5 * c * (sd * dt) ** 2 - d * dt
        assert abs(residual) <= 1e-9 * (abs(d) * dt + sigma * abs(sd) * dt)
    assert kernels.curvature_speed(0.0, 2.0, 0.5, 1e-3) == pytest.approx(
        np.sqrt(2 * 0.5 / (2.0 * 1e-3)), rel=1e-12
    )
    assert kernels.curvature_speed(1.0, 1e-6, 0.5, 1e-3) == pytest.approx(0.5, rel=1e-6)


def test_curvature_escape_resolves_from_the_profile_and_refuses_what_it_cannot_do():
    """On by default on a real arm (acting where a velocity limit is enforced: the same
    commands as ``curvature_escape=False`` without one), off without the escape and on the
    paper's profile; True without the escape or not a bool: a clear error that says what it
    needs."""
    robot = load_robot("ur5")
    assert FilteredInverseController(robot).curvature_escape is True
    assert FilteredInverseController(robot, escape=0).curvature_escape is False
    assert FilteredInverseController(load_robot("zebra_zero")).curvature_escape is False
    q0 = robot.default_q0.copy()
    q0[2] = 0.0  # the UR5's elbow stretched: on the fold, with a target back inside
    target = 0.9 * robot.fk(q0)
    ticks = {}
    for flag in (True, False):
        ctrl = FilteredInverseController(robot, velocity_limits=False, curvature_escape=flag)
        assert ctrl.curvature_escape is flag
        q, us = q0.copy(), []
        for _ in range(100):
            us.append(ctrl.step(q, target, np.zeros(3)))
            q = q + 1e-3 * us[-1]
        ticks[flag] = np.array(us)
    np.testing.assert_array_equal(ticks[True], ticks[False])
    with pytest.raises(InvalidParameterError, match="needs escape"):
        FilteredInverseController(robot, escape=0, curvature_escape=True)
    with pytest.raises(InvalidParameterError, match="True or False"):
        FilteredInverseController(robot, curvature_escape="yes")
