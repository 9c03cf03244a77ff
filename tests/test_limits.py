"""Limit objects (filtered_ik.limits) and the task-keeping enforcement, against independent oracles.

Oracles: scipy's ``linprog`` (HiGHS) decides whether K u = K u_ref fits in the box and finds the
largest task scale; quadprog solves the task-keeping QP in another formulation (u = u_ref + N y
over an orthonormal null-space basis N of K, inequality-only).
"""

import math

import numpy as np
import pytest
import quadprog
from numeric import assert_close, close
from scipy.linalg import null_space
from scipy.optimize import linprog

import filtered_ik as fi
from filtered_ik.errors import InvalidParameterError, ShapeError
from filtered_ik.limits import (
    AccelerationLimit,
    Limit,
    LimitStatus,
    PositionLimit,
    VelocityLimit,
    combine_bounds,
    enforce,
)


def _random_problem(rng, n, m, scale=2.0):
    K = rng.standard_normal((m, n))
    u_ref = rng.standard_normal(n) * scale
    lo = -rng.uniform(0.05, 2.0, n)
    hi = rng.uniform(0.05, 2.0, n)
    return K, u_ref, lo, hi


def _max_scale_lp(K, u_ref, lo, hi):
    """max s ∈ [0, 1] with K u = s K u_ref, lo ≤ u ≤ hi (scipy HiGHS LP)."""
    m, n = K.shape
    b = K @ u_ref
    c = np.r_[np.zeros(n), -1.0]
    A_eq = np.hstack([K, -b[:, None]])
    res = linprog(c, A_eq=A_eq, b_eq=np.zeros(m), bounds=[*zip(lo, hi, strict=True), (0.0, 1.0)], method="highs")
    assert res.status == 0
    return -res.fun


def _inside(u, lo, hi, rtol=1e-9):
    """u within [lo, hi] up to rounding relative to the size of the bounds."""
    slack = rtol * np.abs(np.r_[lo, hi]).max()
    return bool(np.all(u >= lo - slack) and np.all(u <= hi + slack))


def _task_kept_qp_quadprog(K, u_ref, lo, hi):
    """min ‖u − u_ref‖² s.t. K u = K u_ref, box, as u = u_ref + N y (quadprog)."""
    N = null_space(K)
    r = N.shape[1]
    G = np.eye(r) + 1e-12 * np.eye(r)  # NᵀN = I
    C = np.hstack([N.T, -N.T])  # N y ≥ lo − u_ref, −N y ≥ u_ref − hi
    bvec = np.r_[lo - u_ref, u_ref - hi]
    y = quadprog.solve_qp(G, np.zeros(r), C, bvec, 0)[0]
    return u_ref + N @ y


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_enforce_always_in_bounds_and_keeps_the_task_when_feasible(seed):
    rng = np.random.default_rng(seed)
    kept = scaled = 0
    for _ in range(60):
        n = int(rng.integers(4, 10))
        m = int(rng.choice([3, 6]))
        m = min(m, n - 1)  # redundant: n > m
        K, u_ref, lo, hi = _random_problem(rng, n, m)
        u, s, status = enforce(K, u_ref, lo, hi)
        assert _inside(u, lo, hi)  # always inside the box
        b = K @ u_ref
        task_scale = np.linalg.norm(K, 2) * np.linalg.norm(u_ref)  # the size K u can have
        s_star = _max_scale_lp(K, u_ref, lo, hi)
        if s_star > 1 - 1e-9:  # feasible: the task must be kept exactly, as close as the oracle
            assert status in (LimitStatus.FREE, LimitStatus.TASK_KEPT)
            assert_close(K @ u, b, rtol=1e-7, scale=task_scale)  # the solvers' tolerances
            if status is LimitStatus.TASK_KEPT:
                u_qp = _task_kept_qp_quadprog(K, u_ref, lo, hi)
                assert_close(u, u_qp, rtol=1e-6, scale=np.linalg.norm(u_ref))
                kept += 1
        else:  # infeasible: the task direction is kept and scaled by the largest feasible s
            assert status is LimitStatus.TASK_SCALED
            assert close(s, s_star, 1e-5, scale=1.0)  # s is a fraction in [0, 1]
            assert_close(K @ u, s * b, rtol=1e-7, scale=task_scale)
            scaled += 1
    assert kept > 0 and scaled > 0  # both branches exercised


def test_enforce_returns_the_reference_untouched_inside_the_box():
    rng = np.random.default_rng(3)
    K = rng.standard_normal((3, 7))
    u_ref = rng.uniform(-0.5, 0.5, 7)
    u, s, status = enforce(K, u_ref, -np.ones(7), np.ones(7))
    assert status is LimitStatus.FREE and s == 1.0 and u is u_ref


def test_enforce_uses_the_redundancy_where_a_clamp_loses_the_task():
    rng = np.random.default_rng(7)
    K = rng.standard_normal((3, 7))
    u_ref = np.linalg.pinv(K) @ np.array([0.2, -0.1, 0.15])
    u_ref[2] = 3.0  # one joint far beyond its bound, the others have room
    u_ref -= np.linalg.pinv(K) @ (K @ u_ref - np.array([0.2, -0.1, 0.15]))
    lo, hi = -np.full(7, 1.0), np.full(7, 1.0)
    lo[2], hi[2] = -0.1, 0.1
    clamp = np.clip(u_ref, lo, hi)
    assert np.linalg.norm(K @ clamp - K @ u_ref) > 1e-2  # the per-joint clamp breaks the task
    u, _, status = enforce(K, u_ref, lo, hi)
    assert status is LimitStatus.TASK_KEPT
    assert_close(K @ u, K @ u_ref, rtol=1e-9)


def test_enforce_on_a_rank_deficient_jacobian():
    rng = np.random.default_rng(11)
    K = rng.standard_normal((6, 7))
    K[5] = K[4]  # two task rows identical (a singular pose)
    u_ref = rng.uniform(-0.5, 0.5, 7)
    u_ref[0] = 1.4
    u, _, status = enforce(K, u_ref, -np.ones(7), np.ones(7))
    assert status is LimitStatus.TASK_KEPT
    assert np.all(np.abs(u) <= 1 + 1e-9)  # the bound is 1: this slack is relative
    assert_close(K @ u, K @ u_ref, rtol=1e-9)


def test_enforce_clamps_only_when_standstill_is_outside_the_box():
    K = np.array([[1.0, 1.0, 0.0]])
    u_ref = np.array([-5.0, 0.0, 0.0])
    lo, hi = np.array([1.0, 1.0, -1.0]), np.array([2.0, 2.0, 1.0])  # K u ≥ 2 > 0 ≥ s·K u_ref
    u, s, status = enforce(K, u_ref, lo, hi)
    assert status is LimitStatus.CLAMPED and s == 0.0
    assert np.array_equal(u, np.clip(u_ref, lo, hi))


# -- limit objects ---------------------------------------------------------------------------


def test_position_limit_box(panda):
    q = panda.default_q0.copy()
    q[0] = panda.upper[0] - 0.01
    lim = PositionLimit(panda, gain=1.0)
    lo, hi = lim.bounds(q, np.zeros(7), 1e-3)
    assert hi[0] == pytest.approx(0.01 / 1e-3)
    assert close(lo, (panda.lower - q) / 1e-3, 1e-9)
    half = PositionLimit(panda, gain=0.5, margin=0.005).bounds(q, np.zeros(7), 1e-3)[1]
    assert half[0] == pytest.approx(0.5 * 0.005 / 1e-3)
    q[0] = panda.upper[0] + 0.1  # outside: may stop, never pushed
    lo, hi = lim.bounds(q, np.zeros(7), 1e-3)
    assert hi[0] == 0.0 and lo[0] < 0.0


def test_position_limit_continuous_joints_are_unbounded():
    kinova = fi.load_robot("kinova")
    lo, hi = PositionLimit(kinova).bounds(kinova.default_q0, np.zeros(6), 1e-3)
    assert np.all(np.isinf(lo[kinova.continuous])) and np.all(np.isinf(hi[kinova.continuous]))


def test_velocity_and_acceleration_boxes(panda):
    v = VelocityLimit(panda, scale=0.5)
    lo, hi = v.bounds(panda.default_q0, np.zeros(7), 1e-3)
    assert close(hi, 0.5 * panda.velocity_limit, 1e-9) and close(lo, -hi, 1e-9)
    a = AccelerationLimit(panda, 10.0)
    u_prev = np.full(7, 0.3)
    lo, hi = a.bounds(panda.default_q0, u_prev, 1e-3)
    assert close(lo, 0.29, 1e-9) and close(hi, 0.31, 1e-9)


def test_combine_bounds_earlier_limits_take_priority(panda):
    q = panda.default_q0.copy()
    q[0] = panda.upper[0] - 1e-4  # 0.1 mm from the bound
    u_prev = np.zeros(7)
    u_prev[0] = 1.0  # moving towards it at 1 rad/s: a 10 rad/s² limit cannot stop in time
    lo, hi = combine_bounds([PositionLimit(panda, gain=1.0), AccelerationLimit(panda, 10.0)], q, u_prev, 1e-3)
    assert np.all(lo <= hi)
    assert hi[0] == pytest.approx(0.1)  # the position bound holds, the acceleration gives way
    assert lo[0] == hi[0]


def test_a_new_kind_of_limit_is_one_class(panda):
    class Frozen(Limit):
        name = "frozen"

        def bounds(self, q, u_prev, dt):
            lo, hi = np.full(7, -np.inf), np.full(7, np.inf)
            lo[3] = hi[3] = 0.0
            return lo, hi

        def margin(self, q, u, dt):
            return -np.abs(u[:, 3])

    lo, hi = combine_bounds([VelocityLimit(panda), Frozen()], panda.default_q0, np.zeros(7), 1e-3)
    assert lo[3] == hi[3] == 0.0 and hi[0] == panda.velocity_limit[0]


@pytest.mark.parametrize(
    ("make", "error"),
    [
        (lambda r: PositionLimit(r, gain=0.0), InvalidParameterError),
        (lambda r: PositionLimit(r, gain=1.5), InvalidParameterError),
        (lambda r: PositionLimit(r, margin=-1.0), InvalidParameterError),
        (lambda r: PositionLimit(r, margin=10.0), InvalidParameterError),
        (lambda r: VelocityLimit(r, scale=0.0), InvalidParameterError),
        (lambda r: VelocityLimit(r, limit=[1.0, 2.0]), ShapeError),
        (lambda r: AccelerationLimit(r, -1.0), InvalidParameterError),
        (lambda r: AccelerationLimit(r, float("nan")), InvalidParameterError),
    ],
)
def test_bad_limit_parameters(panda, make, error):
    with pytest.raises(error):
        make(panda)
    assert issubclass(error, fi.FilteredIKError)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_damped_enforcement_is_the_bounded_least_squares_solution(seed):
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(100 + seed)
    for _ in range(40):
        n = int(rng.integers(4, 10))
        m = min(int(rng.choice([3, 6])), n - 1)
        K, u_ref, lo, hi = _random_problem(rng, n, m)
        mu = 1e-4
        u, _, status = enforce(K, u_ref, lo, hi, damping=mu)
        assert _inside(u, lo, hi)
        if status is LimitStatus.FREE:
            continue
        A = np.vstack([K, np.sqrt(mu) * np.eye(n)])
        ref = lsq_linear(A, A @ u_ref, bounds=(lo, hi), tol=1e-13, lsmr_tol="auto").x
        cost, cost_ref = np.sum((A @ (u - u_ref)) ** 2), np.sum((A @ (ref - u_ref)) ** 2)
        assert cost <= cost_ref * (1 + 1e-6) + 1e-12 * float(np.sum((A @ u_ref) ** 2))
        if _max_scale_lp(K, u_ref, lo, hi) > 1 - 1e-9:  # feasible: the task is kept up to O(μ)
            b = K @ u_ref
            assert np.linalg.norm(K @ u - b) <= 1e-2 * (1 + np.linalg.norm(b))


@pytest.mark.parametrize("rows", [False, True])
def test_demand_damping_applies_only_where_it_holds_the_command(rows):
    """``demand_damping`` = (μ_d, ρ): the QP with μ where its correction ‖u_μ − u_ref‖ is within
    ρ of the μ_d QP's and its free joints' Jacobian has σ_min(K_F)² ≥ G μ_d, else the μ_d QP.
    Oracle: both QPs by scipy's bounded least squares, σ by scipy; the property behind the
    ratio, ‖u_μ − u_ref‖ ≥ ‖u_μd − u_ref‖ and ‖K(u_μ − u_ref)‖ ≤ ‖K(u_μd − u_ref)‖ for μ < μ_d;
    both branches occur; ρ < 1 is always μ_d."""
    from scipy.linalg import svdvals
    from scipy.optimize import lsq_linear

    from filtered_ik.limits.enforcement import FREE_CONDITIONING

    def oracle(K, u_ref, lo, hi, mu):
        A = np.vstack([K, np.sqrt(mu) * np.eye(K.shape[1])])
        return lsq_linear(A, A @ u_ref, bounds=(lo, hi), tol=1e-14, lsmr_tol="auto").x

    rng = np.random.default_rng(7)
    mu = 1e-5
    branches = {"light": 0, "damped": 0, "conditioning": 0}  # the last: only the σ test damps
    for _ in range(60):
        n = int(rng.integers(3, 8))
        m = int(rng.integers(2, n + 1))
        K, u_ref, lo, hi = _random_problem(rng, n, m)
        kw = {"G": np.zeros((1, n)), "h": np.array([1.0])} if rows else {}  # a row that never binds
        mu_d = float(10.0 ** rng.uniform(-4, -1))
        if enforce(K, u_ref, lo, hi, damping=mu, **kw)[2] is LimitStatus.FREE:
            continue
        light, damped = oracle(K, u_ref, lo, hi, mu), oracle(K, u_ref, lo, hi, mu_d)
        d_light, d_damped = np.linalg.norm(light - u_ref), np.linalg.norm(damped - u_ref)
        scale = 1.0 + float(np.abs(u_ref).max())
        assert d_light >= d_damped * (1 - 1e-6) - 1e-9 * scale  # less damping: never closer to u_ref
        e_light, e_damped = np.linalg.norm(K @ (light - u_ref)), np.linalg.norm(K @ (damped - u_ref))
        assert e_light <= e_damped * (1 + 1e-6) + 1e-9 * scale  # and never a larger task error
        ratio = d_light / max(d_damped, 1e-300)
        if ratio < 1 + 1e-6:
            continue  # the two coincide: nothing to tell apart
        rho = float(ratio * 10.0 ** rng.uniform(-0.3, 0.3))  # on either side of the measured ratio
        if abs(rho / ratio - 1) < 1e-3:
            continue
        got, _, _ = enforce(K, u_ref, lo, hi, damping=mu, demand_damping=(mu_d, max(rho, 1.0)), **kw)
        free = (light > lo + 1e-7 * scale) & (light < hi - 1e-7 * scale)
        smin2 = svdvals(K[:, free])[-1] ** 2 if free.any() else np.inf
        if abs(smin2 / (FREE_CONDITIONING * mu_d) - 1) < 1e-6:
            continue  # on the conditioning test's edge: rounding decides
        keep_light = max(rho, 1.0) >= ratio and smin2 >= FREE_CONDITIONING * mu_d
        branches["light" if keep_light else "damped"] += 1
        branches["conditioning"] += max(rho, 1.0) >= ratio and not keep_light
        assert_close(got, light if keep_light else damped, rtol=1e-6, scale=scale)
        always, _, _ = enforce(K, u_ref, lo, hi, damping=mu, demand_damping=(mu_d, 0.0), **kw)
        assert_close(always, damped, rtol=1e-6, scale=scale)
        small, _, _ = enforce(K, u_ref, lo, hi, damping=mu, demand_damping=(mu / 2, 10.0), **kw)
        assert_close(small, light, rtol=1e-6, scale=scale)  # μ_d ≤ μ: the QP with μ
    assert branches["light"] >= 5 and branches["damped"] >= 5 and branches["conditioning"] >= 2, branches


@pytest.mark.parametrize(
    "bad", [(math.nan, 1.05), (1e-4, math.inf), (-1e-4, 1.05), (1e-4, -1.0), (1e-4,), "ab", 3.0, (1e-4, "x")]
)
def test_demand_damping_refuses_what_is_not_two_finite_non_negative_numbers(bad):
    K, u_ref = np.eye(2), np.array([2.0, 0.0])
    with pytest.raises(InvalidParameterError, match="demand_damping must be"):
        enforce(K, u_ref, -np.ones(2), np.ones(2), damping=1e-5, demand_damping=bad)


def test_compiled_box_matches_combine_bounds(panda):
    from filtered_ik.limits.compiled import fused_box, limit_bit

    limits = [
        PositionLimit(panda, gain=0.7, margin=0.01),
        VelocityLimit(panda, scale=0.8),
        AccelerationLimit(panda, 5.0),
    ]
    box = fused_box(limits, 7)
    if box is None:
        pytest.skip("numba not installed: the numpy path is the only one")
    rng = np.random.default_rng(5)
    for _ in range(200):
        q = rng.uniform(panda.lower - 0.05, panda.upper + 0.05)  # inside and just outside
        u_prev = rng.uniform(-3, 3, 7)
        u = rng.uniform(-3, 3, 7)
        code, lo, hi = box(q, u_prev, 1e-3, u)
        lo_ref, hi_ref = combine_bounds(limits, q, u_prev, 1e-3)
        assert np.array_equal(lo, lo_ref) and np.array_equal(hi, hi_ref)
        slack = 1e-12 * np.abs(np.r_[lo_ref, hi_ref]).max()  # a strict violation, not rounding
        assert (code == 0) == bool(np.all((u >= lo_ref - slack) & (u <= hi_ref + slack)))
        own = [
            np.any((u < b[0] - slack) | (u > b[1] + slack))
            for b in (lim.bounds(q, u_prev, 1e-3) for lim in limits)
        ]
        assert [bool(code & limit_bit(k)) for k in range(len(limits))] == [bool(o) for o in own]

    class Custom(VelocityLimit):  # a user kind (even a subclass) takes the generic path
        pass

    assert fused_box([Custom(panda)], 7) is None


def test_compiled_active_set_agrees_with_daqp(monkeypatch):
    import filtered_ik.limits.enforcement as enforcement

    if enforcement._compiled_qp is None:
        pytest.skip("numba not installed: DAQP is the only path")
    rng = np.random.default_rng(9)
    for _ in range(300):
        n = int(rng.integers(3, 12))
        m = min(int(rng.choice([3, 6])), n)
        K, u_ref, lo, hi = _random_problem(rng, n, m, scale=3.0)
        lo[0], hi[0] = -np.inf, np.inf  # an unlimited (continuous) joint
        u_fast, _, status = enforce(K, u_ref, lo, hi, damping=1e-4)
        with monkeypatch.context() as mp:
            mp.setattr(enforcement, "_compiled_qp", None)
            u_daqp, _, status_daqp = enforce(K, u_ref, lo, hi, damping=1e-4)
        assert status == status_daqp
        assert_close(u_fast, u_daqp, rtol=1e-6)  # both solvers' tolerances, relative to |u|


def test_a_built_in_limit_is_fixed_once_built():
    """The compiled box copies a built-in limit's values when a controller is made: setting one
    later (lim.gain = …, lim.bounds = f) would change the command only without numba, so it is
    refused; pickling and copying still work."""
    import copy
    import pickle

    import numpy as np

    from filtered_ik import load_robot
    from filtered_ik.errors import InvalidParameterError
    from filtered_ik.limits import AccelerationLimit, PositionLimit, VelocityLimit

    panda = load_robot("panda")
    for lim, attr in (
        (PositionLimit(panda), "gain"),
        (VelocityLimit(panda), "limit"),
        (AccelerationLimit(panda, 10.0), "acceleration"),
        (VelocityLimit(panda), "bounds"),
    ):
        with pytest.raises(InvalidParameterError, match="fixed once built"):
            setattr(lim, attr, 0.5)
        for twin in (pickle.loads(pickle.dumps(lim)), copy.deepcopy(lim)):
            q = panda.default_q0
            for a, b in zip(twin.bounds(q, np.zeros(7), 1e-3), lim.bounds(q, np.zeros(7), 1e-3), strict=True):
                np.testing.assert_array_equal(a, b)
