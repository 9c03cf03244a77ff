"""Selectively Damped Least Squares (Buss & Kim 2005): per-singular-value clamping with γ_max."""

import math

import numpy as np
import pytest
from baseline_helpers import orthogonal
from numeric import assert_close

from filtered_ik.controllers.sdls import SDLSController, clamp_max_abs, sdls_step
from filtered_ik.errors import InvalidParameterError


def _svd(K):
    U, s, Vt = np.linalg.svd(K, full_matrices=False)
    return U, s, Vt.T


def test_clamp_max_abs():
    np.testing.assert_allclose(clamp_max_abs(np.array([0.5, -2.0]), 1.0), [0.25, -1.0])
    np.testing.assert_allclose(clamp_max_abs(np.array([0.5, -0.2]), 1.0), [0.5, -0.2])


def test_each_singular_value_is_clamped_separately():
    # diagonal K: N_i = 1, M_i = 1, so γ_i = γ_max and φ_i = ClampMaxAbs(e_i/σ_i e_i, γ_max)
    K = np.diag([1.0, 0.5, 1e-3])
    e = np.array([0.1, 0.1, 0.1])
    dq = sdls_step(K, _svd(K), e, gamma_max=1.0, blocks=1)
    # only the near-singular component is clamped (100 → 1); a global clamp of the
    # pseudoinverse step would shrink all three to (0.001, 0.002, 1)
    assert_close(dq, [0.1, 0.2, 1.0], rtol=1e-9)


def _reference(K, e, gamma_max, blocks):
    """Buss & Kim's pseudocode, written out literally (numpy SVD, explicit loops)."""
    U, s, Vt = np.linalg.svd(K, full_matrices=False)
    n = K.shape[1]
    rows = [range(3 * b, 3 * b + 3) for b in range(blocks)]
    rho = [sum(math.sqrt(sum(K[r, j] ** 2 for r in rr)) for rr in rows) for j in range(n)]
    total = np.zeros(n)
    for i in range(len(s)):
        alpha = float(U[:, i] @ e)
        N = sum(math.sqrt(sum(U[r, i] ** 2 for r in rr)) for rr in rows)
        M = sum(abs(Vt[i, j]) * rho[j] for j in range(n)) / s[i]
        gamma = min(1.0, N / M) * gamma_max
        w = alpha / s[i] * Vt[i]
        top = np.abs(w).max()
        total += w if top <= gamma else w * gamma / top
    top = np.abs(total).max()
    return total if top <= gamma_max else total * gamma_max / top


@pytest.mark.parametrize("blocks,m,n", [(1, 3, 3), (1, 3, 7), (2, 6, 6), (2, 6, 7)])
def test_matches_the_papers_pseudocode_on_rotated_jacobians(blocks, m, n):
    s = np.array([1.5, 0.7, 0.3, 0.1, 0.02, 0.004][:m])
    U, V = orthogonal(m, 11), orthogonal(n, 12)
    S = np.zeros((m, n))
    S[np.arange(m), np.arange(m)] = s
    K = U @ S @ V.T
    e = np.linspace(0.02, -0.03, m)
    for gamma_max in (math.pi / 4, 0.05, 0.005):
        assert_close(sdls_step(K, _svd(K), e, gamma_max, blocks), _reference(K, e, gamma_max, blocks), rtol=1e-9)


def test_controller_command_is_the_step_over_dt(zebra):
    ctrl = SDLSController(zebra, dt=2e-3, gamma_max=0.01)
    K = np.diag([1.0, 0.5, 1e-3])
    v = np.array([0.05, 0.05, 0.05])
    u, X, _ = ctrl._inverse_and_command(K, v)
    assert_close(u, sdls_step(K, _svd(K), v * 2e-3, 0.01, 1) / 2e-3, rtol=1e-9)
    assert np.abs(u).max() * 2e-3 <= 0.01 * (1.0 + 1e-12)
    assert_close(X, np.linalg.inv(K), rtol=1e-9)  # the null-space projector's K⁺


def test_rejects_bad_gamma_max(zebra):
    with pytest.raises(InvalidParameterError):
        SDLSController(zebra, gamma_max=0.0)
