"""Jacobian transpose u = α Jᵀ v with Buss's α = ⟨v, JJᵀv⟩/⟨JJᵀv, JJᵀv⟩."""

import numpy as np
import pytest
from baseline_helpers import known_svd
from numeric import assert_close

from filtered_ik.controllers.transpose import JacobianTransposeController, buss_gain
from filtered_ik.errors import InvalidParameterError


def test_gain_by_hand_on_a_diagonal_jacobian():
    K = np.diag([2.0, 1.0, 0.5])
    assert buss_gain(K, np.array([1.0, 0.0, 0.0])) == pytest.approx(0.25)  # KKᵀv = 4 e₁
    v = np.array([1.0, 1.0, 0.0])  # KKᵀv = (4, 1, 0): α = 5/17
    assert buss_gain(K, v) == pytest.approx(5.0 / 17.0)


def test_gain_minimises_the_task_residual_along_the_transpose_direction():
    K, _, _, _ = known_svd([1.1, 0.4, 0.05], 5, seed=9)
    v = np.array([0.3, -0.1, 0.2])
    a = buss_gain(K, v)
    residual = [np.linalg.norm(K @ (b * K.T @ v) - v) for b in np.linspace(0.0, 3 * a, 3001)]
    b_best = np.linspace(0.0, 3 * a, 3001)[int(np.argmin(residual))]
    assert b_best == pytest.approx(a, rel=2e-3)


def test_command_and_fixed_gain(zebra):
    K = np.diag([2.0, 1.0, 0.5])
    v = np.array([1.0, 1.0, 0.0])
    u, _, _ = JacobianTransposeController(zebra)._inverse_and_command(K, v)
    np.testing.assert_allclose(u, 5.0 / 17.0 * K.T @ v)
    u, _, _ = JacobianTransposeController(zebra, alpha=2.0)._inverse_and_command(K, v)
    np.testing.assert_allclose(u, 2.0 * K.T @ v)


def test_command_in_the_null_space_of_the_transpose_is_zero(zebra):
    K, U, _, _ = known_svd([1.0, 0.5, 0.0], 3, seed=1)
    u, _, _ = JacobianTransposeController(zebra)._inverse_and_command(K, U[:, 2])
    # zero against |Kᵀ v| along a healthy direction (σ₁ |v| = 1)
    assert_close(u, 0.0, rtol=1e-10, scale=1.0)


def test_rejects_bad_alpha(zebra):
    with pytest.raises(InvalidParameterError):
        JacobianTransposeController(zebra, alpha=-1.0)
