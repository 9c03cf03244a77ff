"""Colomé & Torras (T-Mech 2015) singular-value filter: σ̂ = (σ³ + νσ² + 2σ + 2σ₀)/(σ² + νσ + 2)."""

import numpy as np
import pytest
from baseline_helpers import gains, known_svd
from numeric import assert_close

from filtered_ik.controllers.svf import SingularValueFilterController, filtered_singular_value
from filtered_ik.errors import InvalidParameterError


def test_filter_values_by_hand():
    s = np.array([0.0, 1.0, 0.1])
    expected = [0.005, (1 + 10 + 2 + 0.01) / (1 + 10 + 2), (0.001 + 0.1 + 0.2 + 0.01) / (0.01 + 1 + 2)]
    assert_close(filtered_singular_value(s, 10.0, 0.005), expected, rtol=1e-12)


def test_filter_floors_at_sigma0_and_approaches_sigma():
    s = np.linspace(0.0, 5.0, 501)
    f = filtered_singular_value(s, 10.0, 0.005)
    assert np.all(f >= 0.005 * (1.0 - 1e-12)) and np.all(np.diff(f) > 0)
    assert abs(f[-1] - 5.0) < 1e-3


def test_inverse_uses_the_filtered_values_on_each_direction(panda):
    ctrl = SingularValueFilterController(panda, nu=10.0, sigma0=0.005)
    K, U, s, V = known_svd([0.9, 0.2, 1e-5], 7, seed=7)
    u, X, _ = ctrl._inverse_and_command(K, U[:, 2])
    expected = np.zeros((7, 3))
    expected[[0, 1, 2], [0, 1, 2]] = 1.0 / filtered_singular_value(s, 10.0, 0.005)
    assert_close(gains(X, U, V), expected, rtol=1e-9)  # gains reach 200: rounding scales with them
    # near σ = 0 the gain is about 1/σ₀ = 200 along the lost direction, not 1/σ = 1e5 (pinv)
    assert np.linalg.norm(u) == pytest.approx(1.0 / filtered_singular_value(np.array([1e-5]), 10.0, 0.005)[0])
    assert 190.0 < np.linalg.norm(u) < 200.0


@pytest.mark.parametrize("kw", [{"nu": 0.0}, {"sigma0": -1.0}])
def test_rejects_bad_parameters(zebra, kw):
    with pytest.raises(InvalidParameterError):
        SingularValueFilterController(zebra, **kw)
