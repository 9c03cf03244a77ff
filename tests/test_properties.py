"""Property-based tests (hypothesis) of the estimator and of the controllers at singular J."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.errors import UnstableStepError
from filtered_ik.estimator.filtered_inverse import FilteredInverse

LAWS = ("composite", "right", "left")
# FIK_EXAMPLES=2000 python -m pytest tests/test_properties.py  for a deeper search
EXAMPLES = int(os.environ.get("FIK_EXAMPLES", "60"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def gain(rng, n, log_gamma, matrix):
    """Γ: a scalar, or an SPD n×n matrix with eigenvalues within a factor 10 of 10^log_gamma."""
    if not matrix:
        return 10.0**log_gamma
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (Q * (10.0**log_gamma * rng.uniform(0.1, 1.0, n))) @ Q.T


@st.composite
def matrices(draw, max_dim=7):
    """K = U diag(s) Vᵀ of random shape, rank (rank drops included), scale 1e-6…1e3."""
    m = draw(st.integers(1, max_dim))
    n = draw(st.integers(1, max_dim))
    r = draw(st.integers(0, min(m, n)))
    seed = draw(st.integers(0, 2**32 - 1))
    scale = 10.0 ** draw(st.floats(-6, 3))
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = scale * rng.uniform(0.1, 1.0, r)  # condition number of the non-zero part ≤ 10
    return (U[:, :r] * s) @ V[:, :r].T, rng


@st.composite
def sequences(draw):
    """A K(t) sequence: random matrices of one shape, passing through 0, flipping sign."""
    K, rng = draw(matrices())
    m, n = K.shape
    steps = draw(st.integers(1, 8))
    seq = []
    for _ in range(steps):
        kind = draw(st.sampled_from(["same", "zero", "flip", "new", "rank1"]))
        if kind == "zero":
            seq.append(np.zeros((m, n)))
        elif kind == "flip":
            seq.append(-K)
        elif kind == "new":
            seq.append(K + 0.3 * np.abs(K).max() * rng.normal(size=(m, n)))
        elif kind == "rank1":
            seq.append(np.outer(rng.normal(size=m), rng.normal(size=n)) * np.abs(K).max())
        else:
            seq.append(K)
    return seq, rng


@pytest.mark.slow
@SETTINGS
@given(sequences(), st.sampled_from(LAWS), st.floats(-6, 0), st.floats(0, 6), st.booleans())
def test_exact_update_stays_finite(seq_rng, law, log_dt, log_gamma, matrix):
    seq, rng = seq_rng
    m, n = seq[0].shape
    est = FilteredInverse(m, n, gain(rng, n, log_gamma, matrix), law=law, theta0=rng.normal(size=(n, m)))
    for K in seq:
        theta = est.update(K, 10.0**log_dt)
        assert np.all(np.isfinite(theta))


@pytest.mark.slow
@SETTINGS
@given(sequences(), st.sampled_from(LAWS), st.floats(-6, 0), st.floats(0, 6), st.booleans())
def test_euler_steps_stably_or_refuses(seq_rng, law, log_dt, log_gamma, matrix):
    seq, rng = seq_rng
    m, n = seq[0].shape
    gamma, dt = gain(rng, n, log_gamma, matrix), 10.0**log_dt
    est = FilteredInverse(m, n, gamma, law=law, integrator="euler", theta0=rng.normal(size=(n, m)))
    for K in seq:
        before = est.theta.copy()
        rate = est.stability_rate(K)
        try:
            est.update(K, dt)
        except UnstableStepError as exc:
            assert dt * rate >= 2.0 and "integrator='exact'" in str(exc)
            assert np.array_equal(est.theta, before)  # a refused step changes nothing
            continue
        assert dt * rate < 2.0
        assert np.all(np.isfinite(est.theta))
        # a stable Euler step does not amplify the distance to the fixed point of this K
        if law == "composite" and rate > 0 and not matrix:
            target = np.linalg.pinv(K)
            N = np.eye(n) - target @ K
            M = np.eye(m) - K @ target
            fixed = target + N @ before @ M
            assert np.linalg.norm(est.theta - fixed) <= np.linalg.norm(before - fixed) * (
                1 + 1e-9
            ) + 1e-9 * np.linalg.norm(fixed)


@SETTINGS
@given(matrices(), st.sampled_from(LAWS), st.sampled_from(["exact", "euler"]), st.floats(-6, 0), st.booleans())
def test_p1_zero_input_is_exactly_neutral(K_rng, law, integrator, log_dt, matrix):
    K, rng = K_rng
    m, n = K.shape
    th0 = rng.normal(size=(n, m)) * 10.0 ** rng.uniform(-6, 3)
    est = FilteredInverse(m, n, gain(rng, n, 5.0, matrix), law=law, integrator=integrator, theta0=th0)
    est.update(np.zeros((m, n)), 10.0**log_dt)
    assert np.array_equal(est.theta, th0)


@SETTINGS
@given(matrices())
def test_composite_converges_to_pinv_plus_invisible_part(K_rng):
    K, rng = K_rng
    m, n = K.shape
    th0 = rng.normal(size=(n, m)) / max(np.abs(K).max(), 1e-12)
    s = np.linalg.svd(K, compute_uv=False)
    nonzero = s[s > 1e-9 * max(s.max(initial=0), 1e-300)]
    gamma = 1.0
    # exact steps are stable for any dt: 60 steps of 1/(Γσ_min²) converge every mode
    dt = 1.0 / (gamma * nonzero.min() ** 2) if nonzero.size else 1.0
    est = FilteredInverse(m, n, gamma, theta0=th0)
    for _ in range(60):
        est.update(K, dt)
    P = np.linalg.pinv(K, rcond=1e-9)
    N = np.eye(n) - P @ K
    M = np.eye(m) - K @ P
    expected = P + N @ th0 @ M
    tol = 1e-7 * max(np.abs(expected).max(), 1.0)
    assert np.abs(est.theta - expected).max() < tol


@pytest.mark.slow
@settings(max_examples=max(30, EXAMPLES // 2), deadline=None)
@given(st.integers(1, 4), st.integers(1, 4), st.integers(0, 2**32 - 1), st.sampled_from(LAWS))
def test_exact_matches_fine_euler(m, n, seed, law):
    rng = np.random.default_rng(seed)
    K = rng.normal(size=(m, n))
    th0 = rng.normal(size=(n, m))
    gamma, T = 1.0, 0.2
    exact = FilteredInverse(m, n, gamma, law=law, theta0=th0)
    exact.update(K, T)
    rate = exact.stability_rate(K)
    assume(rate * T < 8.0)  # fine Euler affordable: ≤ 4000 substeps for 1e-3 accuracy
    runs = []
    for sub in (2000, 4000):
        e = FilteredInverse(m, n, gamma, law=law, integrator="euler", theta0=th0)
        for _ in range(sub):
            e.update(K, T / sub)
        runs.append(e.theta.copy())
    richardson = 2 * runs[1] - runs[0]
    assert np.abs(richardson - exact.theta).max() < 1e-5 * max(1.0, np.abs(exact.theta).max())


@pytest.mark.parametrize("cls", [fi.DLSController, fi.PseudoInverseController, fi.FilteredInverseController])
@settings(max_examples=25, deadline=None)
@given(q1=st.floats(-3, 3), q2=st.floats(-1.5, 1.5), d=st.floats(-0.05, 0.05))
def test_controllers_finite_at_exactly_singular_jacobian(cls, q1, q2, d):
    robot = fi.load_robot("zebra_zero")
    # the forearm straight above/below the shoulder: tip on the base z axis (w = 0 exactly
    # up to rounding) or the arm fully stretched (q3 = −π/2)
    for q in (np.array([q1, q2, np.arcsin(0.2794 * np.cos(q2) / 0.3936) - q2]), np.array([q1, q2, -np.pi / 2])):
        ctrl = cls(robot)
        ctrl.reset(q)
        u = ctrl.step(q, robot.fk(q) + d, np.full(3, d))
        assert np.all(np.isfinite(u))
