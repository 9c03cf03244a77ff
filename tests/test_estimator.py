"""The filtered-inverse estimator: exact update, convergence, P1, Euler safety, bad input."""

import numpy as np
import pytest
from numeric import assert_close

from filtered_ik.errors import (
    FilteredIKError,
    InvalidParameterError,
    NonFiniteError,
    ShapeError,
    UnstableStepError,
)
from filtered_ik.estimator.filtered_inverse import FilteredInverse


def fine_euler(K, theta0, gamma, law, T, substeps):
    est = FilteredInverse(K.shape[0], K.shape[1], gamma, law=law, integrator="euler", theta0=theta0)
    h = T / substeps
    for _ in range(substeps):
        est.update(K, h)
    return est.theta.copy()


@pytest.mark.slow
@pytest.mark.parametrize("law", ["composite", "right", "left"])
@pytest.mark.parametrize("shape", [(3, 3), (3, 7), (7, 3), (6, 7), (2, 5)])
def test_exact_matches_fine_euler(law, shape):
    rng = np.random.default_rng(hash((law, shape)) % 2**32)
    m, n = shape
    K = rng.normal(size=shape)
    th0 = rng.normal(size=(n, m))
    gamma, T = 0.7, 0.3
    exact = FilteredInverse(m, n, gamma, law=law, theta0=th0)
    exact.update(K, T)
    a = fine_euler(K, th0, gamma, law, T, 5000)
    b = fine_euler(K, th0, gamma, law, T, 10000)
    # Euler is first order: its error halves with the step; Richardson extrapolation 2b − a
    # is second order and must agree closely with the exact update.
    assert_close(2 * b - a, exact.theta, rtol=1e-5)
    assert_close(b, exact.theta, rtol=1e-2)


@pytest.mark.slow
def test_exact_matches_fine_euler_matrix_gain():
    rng = np.random.default_rng(5)
    K = rng.normal(size=(3, 5))
    A = rng.normal(size=(5, 5))
    G = A @ A.T / 5 + 0.5 * np.eye(5)
    th0 = rng.normal(size=(5, 3))
    for law in ("composite", "right", "left"):
        exact = FilteredInverse(3, 5, G, law=law, theta0=th0)
        exact.update(K, 0.2)
        a = fine_euler(K, th0, G, law, 0.2, 5000)
        b = fine_euler(K, th0, G, law, 0.2, 10000)
        assert_close(2 * b - a, exact.theta, rtol=1e-5)


def test_matrix_gain_equal_to_scalar_gain_times_identity():
    rng = np.random.default_rng(6)
    K = rng.normal(size=(3, 4))
    th0 = rng.normal(size=(4, 3))
    a = FilteredInverse(3, 4, 2.5, theta0=th0)
    b = FilteredInverse(3, 4, 2.5 * np.eye(4), theta0=th0)
    for _ in range(5):
        a.update(K, 0.1)
        b.update(K, 0.1)
    assert_close(a.theta, b.theta, rtol=1e-9)


def test_square_converges_to_inverse():
    rng = np.random.default_rng(7)
    K = rng.normal(size=(3, 3)) + 2 * np.eye(3)
    est = FilteredInverse(3, 3, 1.0)
    for _ in range(400):
        est.update(K, 0.5)
    assert_close(est.theta, np.linalg.inv(K), rtol=1e-9)


@pytest.mark.parametrize("shape", [(3, 7), (7, 3)])
def test_composite_converges_to_pseudoinverse(shape):
    rng = np.random.default_rng(8)
    K = rng.normal(size=shape)
    est = FilteredInverse(*shape, 1.0, theta0=rng.normal(size=shape[::-1]))
    for _ in range(400):
        est.update(K, 0.5)
    assert_close(est.theta, np.linalg.pinv(K), rtol=1e-9)


def _null_projectors(K):
    P = np.linalg.pinv(K)
    return np.eye(K.shape[1]) - P @ K, np.eye(K.shape[0]) - K @ P


@pytest.mark.parametrize("law, shape", [("right", (3, 7)), ("left", (7, 3))])
def test_one_sided_laws_leave_a_residual_the_composite_law_removes(law, shape):
    # Right law (29): rate Γσ_i*² per row of Ψ, zero for the n − m null rows: on a fat K the
    # part of Θ₀ in Nul(K), (I − K⁺K) Θ₀, is never corrected. Left law (32), tall K: likewise
    # Θ₀ (I − K K⁺). The composite law (34) removes both.
    rng = np.random.default_rng(9)
    m, n = shape
    K = rng.normal(size=shape)
    th0 = rng.normal(size=(n, m))
    N, M = _null_projectors(K)
    residual = N @ th0 if law == "right" else th0 @ M
    one_sided = FilteredInverse(m, n, 1.0, law=law, theta0=th0)
    comp = FilteredInverse(m, n, 1.0, theta0=th0)
    for _ in range(400):
        one_sided.update(K, 0.5)
        comp.update(K, 0.5)
    assert np.linalg.norm(residual) > 0.5
    assert_close(one_sided.theta, np.linalg.pinv(K) + residual, rtol=1e-9)
    assert_close(comp.theta, np.linalg.pinv(K), rtol=1e-9)


def test_rank_deficient_composite_keeps_only_the_invisible_part():
    rng = np.random.default_rng(11)
    K = rng.normal(size=(4, 2)) @ rng.normal(size=(2, 5))  # rank 2
    th0 = rng.normal(size=(5, 4))
    N, M = _null_projectors(K)
    est = FilteredInverse(4, 5, 1.0, theta0=th0)
    for _ in range(400):
        est.update(K, 0.5)
    assert_close(est.theta, np.linalg.pinv(K) + N @ th0 @ M, rtol=1e-8)


def test_p1_zero_K_leaves_theta_exactly_unchanged():
    rng = np.random.default_rng(12)
    th0 = rng.normal(size=(7, 3))
    for law in ("composite", "right", "left"):
        for gamma in (1.5e5, np.diag(np.arange(1.0, 8.0))):
            est = FilteredInverse(3, 7, gamma, law=law, theta0=th0)
            for dt in (1e-6, 1e-3, 1.0, 1e6):
                est.update(np.zeros((3, 7)), dt)
            assert np.array_equal(est.theta, th0)


def test_exact_update_is_stable_for_any_dt():
    rng = np.random.default_rng(13)
    K = rng.normal(size=(3, 3))
    est = FilteredInverse(3, 3, 1.5e5)
    for dt in (1e-3, 1.0, 1e3, 1e9):
        est.update(K, dt)
        assert np.all(np.isfinite(est.theta))
    assert_close(est.theta, np.linalg.inv(K), rtol=1e-9)


def test_small_singular_values_follow_the_scalar_solution():
    # K = diag(1, 1e-9): mode 2 follows ḋ = −2Γσ²d + 2Γσ exactly: d(t) = (1 − e^{−2Γσ²t})/σ
    # ≈ 2Γσt. The update must get that right to relative precision (no 1/σ cancellation).
    s = 1e-9
    K = np.diag([1.0, s])
    est = FilteredInverse(2, 2, 1.5e5)
    est.update(K, 1e-3)
    expected = -np.expm1(-2 * 1.5e5 * s * s * 1e-3) / s
    assert est.theta[1, 1] == pytest.approx(expected, rel=1e-12)
    assert est.theta[0, 0] == pytest.approx(1.0, rel=1e-12)


def test_euler_refuses_unstable_step_with_advice():
    K = np.diag([0.6, 0.5, 0.1])
    est = FilteredInverse(3, 3, 1.5e5, integrator="euler")
    with pytest.raises(UnstableStepError) as info:
        est.update(K, 1e-3)
    msg = str(info.value)
    assert "dt <" in msg and "exact" in msg
    assert np.array_equal(est.theta, np.zeros((3, 3)))  # nothing half-done
    limit = 2.0 / (2 * 1.5e5 * 0.36)
    est.update(K, 0.9 * limit)  # just inside the stability bound: accepted
    assert np.all(np.isfinite(est.theta))
    with pytest.raises(UnstableStepError):
        est.update(K, 1.01 * limit)


def test_bad_inputs():
    with pytest.raises(InvalidParameterError):
        FilteredInverse(3, 3, 0.0)
    with pytest.raises(InvalidParameterError):
        FilteredInverse(3, 3, -1.0)
    with pytest.raises(InvalidParameterError):
        FilteredInverse(3, 3, float("nan"))
    with pytest.raises(InvalidParameterError, match="Valid: composite, right, left"):
        FilteredInverse(3, 3, law="middle")
    with pytest.raises(InvalidParameterError, match="exact, euler"):
        FilteredInverse(3, 3, integrator="rk4")
    with pytest.raises(ShapeError):
        FilteredInverse(3, 3, theta0=np.zeros((2, 3)))
    with pytest.raises(ShapeError):
        FilteredInverse(3, 4, np.eye(3))
    with pytest.raises(InvalidParameterError, match="positive definite"):
        FilteredInverse(2, 2, np.diag([1.0, -1.0]))
    with pytest.raises(InvalidParameterError, match="symmetric"):
        FilteredInverse(2, 2, np.array([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ShapeError):
        FilteredInverse(0, 3)
    est = FilteredInverse(3, 3)
    with pytest.raises(ShapeError):
        est.update(np.zeros((3, 4)), 1e-3)
    with pytest.raises(NonFiniteError):
        est.update(np.full((3, 3), np.nan), 1e-3)
    for dt in (0.0, -1e-3, float("inf"), float("nan")):
        with pytest.raises(InvalidParameterError):
            est.update(np.eye(3), dt)
    assert issubclass(UnstableStepError, FilteredIKError)


@pytest.mark.parametrize("law", ["composite", "right", "left"])
@pytest.mark.parametrize("shape", [(1, 1), (3, 3), (3, 7), (7, 3), (6, 7), (2, 5)])
def test_compiled_update_equals_numpy_update(law, shape):
    from filtered_ik.estimator import compiled as kernels

    if not kernels.AVAILABLE:
        pytest.skip("numba not installed (the fast extra)")
    rng = np.random.default_rng(sum(shape))
    m, n = shape
    th0 = rng.normal(size=(n, m))
    a = FilteredInverse(m, n, 1.5e5, law=law, theta0=th0)
    b = FilteredInverse(m, n, 1.5e5, law=law, theta0=th0, jit=False)
    Ks = [rng.normal(size=shape) * 0.3, np.zeros(shape), rng.normal(size=shape) * 1e-5]
    for K in Ks:
        for dt in (1e-3, 1e-7, 10.0):
            a.update(K, dt)
            b.update(K, dt)
            assert_close(a.theta, b.theta, rtol=1e-9)
    assert_close(a.singular_values, b.singular_values, rtol=1e-9)


@pytest.mark.parametrize("jit", [True, False])
@pytest.mark.parametrize("modified", [True, False])
@pytest.mark.parametrize("shape", [(3, 3), (3, 7), (6, 7), (6, 6)])
def test_update_and_command_is_update_then_eq47_plus_eq9(jit, modified, shape):
    """One tick of the estimator equals update() followed by u = ΘΘᵀKᵀv (47) (or Θv) plus
    (I − ΘK)z (9), on both backends."""
    from filtered_ik.estimator import compiled as kernels

    if jit and not kernels.AVAILABLE:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(sum(shape) + modified)
    m, n = shape
    th0 = rng.normal(size=(n, m))
    a = FilteredInverse(m, n, 1.5e5, theta0=th0, jit=jit)
    b = FilteredInverse(m, n, 1.5e5, theta0=th0, jit=False)
    for k in range(4):
        J = np.asfortranarray(rng.normal(size=(6, n)) * 0.3)
        K = J[:m]  # laid out as the controller passes it
        v, z = rng.normal(size=m), rng.normal(size=n)
        zz = z if k % 2 else None
        u = a.update_and_command(K, 1e-3, v, zz, modified=modified)
        theta = b.update(np.array(K), 1e-3)
        expected = theta @ (theta.T @ (K.T @ v)) if modified else theta @ v
        if zz is not None:
            expected = expected + (np.eye(n) - theta @ K) @ z
        assert_close(u, expected, rtol=1e-9)
        assert_close(a.theta, b.theta, rtol=1e-9)
        assert_close(a.singular_values, np.linalg.svd(K, compute_uv=False), rtol=1e-9)


def test_interrupt_wrapped_by_numba_is_raised_as_keyboard_interrupt():
    from filtered_ik.estimator.compiled import reraise_interrupt

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise SystemError("returned a result with an exception set") from inner
    except SystemError as exc:
        with pytest.raises(KeyboardInterrupt):
            reraise_interrupt(exc)
    with pytest.raises(SystemError, match="other"):
        reraise_interrupt(SystemError("other"))
