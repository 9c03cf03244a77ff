"""The J-PARSE adapter calls jparse-robotics unchanged."""

import numpy as np
import pytest
from baseline_helpers import known_svd
from numeric import assert_close

jparse = pytest.importorskip("jparse_robotics")

from filtered_ik.controllers.jparse import JParseController  # noqa: E402
from filtered_ik.errors import InvalidParameterError  # noqa: E402


def test_inverse_is_the_packages(zebra):
    K, _, _, _ = known_svd([1.0, 0.5, 0.01], 3, seed=8)
    v = np.array([0.1, 0.2, -0.1])
    u, _, _ = JParseController(zebra, gamma=0.1)._inverse_and_command(K, v)
    assert_close(u, jparse.JParseCore(gamma=0.1).compute(K) @ v, rtol=1e-9)


def test_well_conditioned_jacobian_gives_the_inverse(zebra):
    K, _, _, _ = known_svd([1.0, 0.8, 0.5], 3, seed=2)
    v = np.array([0.1, 0.2, -0.1])
    u, _, _ = JParseController(zebra, gamma=0.1)._inverse_and_command(K, v)
    assert_close(u, np.linalg.solve(K, v), rtol=1e-9)


def test_singular_direction_command_is_bounded(zebra):
    K, U, _, _ = known_svd([1.0, 0.5, 0.0], 3, seed=8)
    u, _, _ = JParseController(zebra)._inverse_and_command(K, U[:, 2])
    assert np.all(np.isfinite(u)) and np.linalg.norm(u) <= (1.0 / 0.1) * (1.0 + 1e-9)


@pytest.mark.parametrize("gamma", [0.0, 1.0, -0.5])
def test_rejects_bad_gamma(zebra, gamma):
    with pytest.raises(InvalidParameterError):
        JParseController(zebra, gamma=gamma)
