"""Numerical filtering (Maciejewski & Klein 1988; Chiaverini 1997): damping only where σ_i < ε,
λ_i² = (1 − (σ_i/ε)²) λ_max²."""

import numpy as np
import pytest
from baseline_helpers import gains, known_svd
from numeric import assert_close

from filtered_ik.controllers.selective_damping import SelectiveDampingController, selective_damping
from filtered_ik.errors import InvalidParameterError


def test_damping_schedule_of_chiaverini():
    lam2 = selective_damping(np.array([0.1, 0.04, 0.02, 0.0]), epsilon=0.04, lam_max=0.05)
    np.testing.assert_allclose(lam2, [0.0, 0.0, (1 - 0.25) * 0.0025, 0.0025])


def test_only_the_vanishing_direction_is_damped(panda):
    ctrl = SelectiveDampingController(panda, epsilon=0.04, lam_max=0.05)
    K, U, _, V = known_svd([1.2, 0.5, 0.01], 7, seed=5)
    _, X, _ = ctrl._inverse_and_command(K, np.ones(3))
    lam2 = (1 - (0.01 / 0.04) ** 2) * 0.05**2
    expected = np.zeros((7, 3))
    expected[[0, 1, 2], [0, 1, 2]] = [1 / 1.2, 1 / 0.5, 0.01 / (0.01**2 + lam2)]
    # undamped 1/σ along the healthy directions (a constant-λ DLS would fail here), damped
    # σ/(σ² + λ²) only along u_3 (damping on the wrong direction would fail the last entry)
    assert_close(gains(X, U, V), expected, rtol=1e-9)


def test_away_from_singularity_it_is_the_exact_inverse(zebra):
    ctrl = SelectiveDampingController(zebra, epsilon=0.04, lam_max=0.05)
    K, _, _, _ = known_svd([0.8, 0.3, 0.05], 3, seed=2)
    _, X, _ = ctrl._inverse_and_command(K, np.zeros(3))
    assert_close(X, np.linalg.inv(K), rtol=1e-9)


def test_exactly_singular_direction_gets_zero_gain(zebra):
    ctrl = SelectiveDampingController(zebra)
    K, U, _, _ = known_svd([0.8, 0.3, 0.0], 3, seed=4)
    u, _, _ = ctrl._inverse_and_command(K, U[:, 2])
    # zero against the largest damped gain, 1/(2 λ_max) = 12.5 (default λ_max = 0.04), on a unit input
    assert np.all(np.isfinite(u))
    assert_close(u, 0.0, rtol=1e-10, scale=1.0 / (2.0 * 0.04))


@pytest.mark.parametrize("kw", [{"epsilon": 0.0}, {"lam_max": -0.1}])
def test_rejects_bad_parameters(zebra, kw):
    with pytest.raises(InvalidParameterError):
        SelectiveDampingController(zebra, **kw)
