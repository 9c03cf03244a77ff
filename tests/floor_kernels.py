"""The estimators the kernel-agreement tests compare: the floor law's compiled call against its
numpy step (docs/method.md §7), and a numpy one with the option under test turned off."""

from __future__ import annotations

import pytest

from filtered_ik.estimator.filtered_inverse import FilteredInverse

Estimators = tuple[FilteredInverse, FilteredInverse, FilteredInverse]


def compiled_numpy_and_off(m: int, n: int, dt: float = 1e-3) -> Estimators:
    """(compiled, numpy, numpy) estimators of an m×n K with the real-arm floor law's kernel
    options (σ_f = 0.03, β = 4, κ_e = 0.5, c = Γ dt σ_f² = 2.5); skips where numba is missing."""
    floor = 0.03
    kw = dict(floor=floor, demand=4.0, escape=0.5)
    gamma = 2.5 / (dt * floor**2)
    fast = FilteredInverse(m, n, gamma, jit=True, **kw)
    if fast.backend != "compiled":
        pytest.skip("numba is not installed")
    return fast, FilteredInverse(m, n, gamma, jit=False, **kw), FilteredInverse(m, n, gamma, jit=False, **kw)
