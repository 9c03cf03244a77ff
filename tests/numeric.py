"""Relative floating-point comparisons for the tests.

Every numeric tolerance in the tests is relative to the scale of the compared quantity: an
absolute tolerance such as ``atol=1e-10`` next to a gain of 200 sits below one unit in the last
place of that gain, so it fails on a CPU or BLAS that rounds differently (fused multiply-add, a
different SVD order). The comparison here is

    max |actual - expected| <= rtol * S,

with S the explicit ``scale`` if given, else ``max(max|expected|, max|actual|)``. One scale for
the whole array (not per element as in ``numpy.testing.assert_allclose``): a small entry of a
large vector carries the rounding error of the large entries. Give ``scale=`` when the expected
value can be zero (a command that should vanish, an error that should be cancelled): use the
scale of the inputs that produced it, e.g. the norm of the reference velocity it cancels.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def _scale_and_error(actual: ArrayLike, expected: ArrayLike, scale: float | None) -> tuple[float, float]:
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    a, e = np.broadcast_arrays(a, e)
    if a.size == 0:
        return 1.0, 0.0
    error = float(np.max(np.abs(a - e)))
    if scale is not None:
        s = float(scale)
        if not np.isfinite(s) or s <= 0.0:
            raise AssertionError(f"scale must be a finite positive number, got {scale!r}")
        return s, error
    s = float(max(np.max(np.abs(e)), np.max(np.abs(a))))
    if s == 0.0:
        raise AssertionError(
            "both values are all zero, so the comparison has no scale: pass scale= (the "
            "physical scale of the inputs that produced them), or compare exactly with =="
        )
    return s, error


def close(actual: ArrayLike, expected: ArrayLike, rtol: float, scale: float | None = None) -> bool:
    """True when ``max|actual - expected| <= rtol * S`` (S: ``scale`` or the larger magnitude).

    NaN in either argument gives False. Raises AssertionError when both are all zero and no
    ``scale`` is given.
    """
    s, error = _scale_and_error(actual, expected, scale)
    return bool(error <= rtol * s)


def assert_close(
    actual: ArrayLike,
    expected: ArrayLike,
    *,
    rtol: float,
    scale: float | None = None,
    err_msg: str = "",
) -> None:
    """Assert ``max|actual - expected| <= rtol * S``; S is ``scale`` or max(|expected|, |actual|).

    Args:
        actual: the computed value (any array shape broadcastable with ``expected``).
        expected: the reference value.
        rtol: the allowed difference as a fraction of the scale [-].
        scale: an explicit scale in the quantity's unit, for values that can be ~0.
        err_msg: text prepended to the failure message.
    """
    s, error = _scale_and_error(actual, expected, scale)
    if not error <= rtol * s:
        prefix = f"{err_msg}: " if err_msg else ""
        raise AssertionError(
            f"{prefix}max|actual - expected| = {error:.3e} > rtol * scale = "
            f"{rtol:.1e} * {s:.3e} = {rtol * s:.3e} (relative {error / s:.3e})"
        )
