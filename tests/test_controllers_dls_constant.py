"""Constant-damping DLS (Wampler 1986; Nakamura & Hanafusa 1986): J* = Jᵀ(JJᵀ + λ²I)⁻¹."""

import numpy as np
import pytest
from baseline_helpers import gains, known_svd
from numeric import assert_close

from filtered_ik.controllers.dls_constant import ConstantDLSController
from filtered_ik.errors import InvalidParameterError


def test_inverse_is_the_damped_least_squares_formula(zebra):
    ctrl = ConstantDLSController(zebra, damping=0.01)
    K, U, s, V = known_svd([0.9, 0.3, 0.02], 3)
    v = np.array([0.1, -0.2, 0.05])
    u, X, _ = ctrl._inverse_and_command(K, v)
    assert_close(X, K.T @ np.linalg.inv(K @ K.T + 0.01 * np.eye(3)), rtol=1e-9)
    assert_close(u, X @ v, rtol=1e-9)
    # every direction damped by the same λ²: gain σ/(σ² + λ²) on the diagonal, nothing across
    assert_close(gains(X, U, V), np.diag(s / (s**2 + 0.01)), rtol=1e-9)


def test_rank_deficient_jacobian_gives_zero_gain_along_the_lost_direction(zebra):
    ctrl = ConstantDLSController(zebra, damping=2.5e-3)
    K, U, _, V = known_svd([1.0, 0.5, 0.0], 3, seed=3)
    u, X, _ = ctrl._inverse_and_command(K, U[:, 2])
    # zero against the largest gain DLS can apply, 1/(2λ) = 10, on the unit input
    assert np.all(np.isfinite(u))
    assert_close(u, 0.0, rtol=1e-10, scale=1.0 / (2.0 * np.sqrt(2.5e-3)))
    assert gains(X, U, V)[0, 0] == pytest.approx(1.0 / (1.0 + 2.5e-3))


@pytest.mark.parametrize("kw", [{"damping": 0.0}, {"damping": -1.0}, {"damping": float("nan")}])
def test_rejects_bad_damping(zebra, kw):
    with pytest.raises(InvalidParameterError):
        ConstantDLSController(zebra, **kw)
