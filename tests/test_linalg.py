"""The small decompositions of filtered_ik.linalg against numpy's, including the shapes eigenpy
turns into vectors (a one-row or one-column matrix)."""

import numpy as np
import pytest

from filtered_ik.linalg import svd_thin
from tests.numeric import assert_close


@pytest.mark.parametrize("shape", [(1, 7), (7, 1), (1, 1), (2, 7), (6, 6)])
def test_svd_thin_factors_are_matrices_that_rebuild_k(shape):
    """U (m×r) and V (n×r) stay 2-D for r = 1 (eigenpy gives an m×1 factor as a 1-D array, and
    a one-row task, e.g. a height task, then broke every SVD controller)."""
    m, n = shape
    r = min(m, n)
    K = np.random.default_rng(1).normal(size=shape)
    U, s, V = svd_thin(K)
    assert U.shape == (m, r) and s.shape == (r,) and V.shape == (n, r)
    assert_close((U * s) @ V.T, K, rtol=1e-12)
    assert_close(s, np.linalg.svd(K, compute_uv=False), rtol=1e-12)
