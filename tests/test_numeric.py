"""The relative comparison helper used by every numeric test."""

import numpy as np
import pytest
from numeric import assert_close, close


@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_fails_on_a_relative_difference_of_one_in_a_million(scale: float) -> None:
    expected = scale * np.array([1.0, -0.5, 0.25])
    actual = expected * (1.0 + 1e-6)
    with pytest.raises(AssertionError, match="relative"):
        assert_close(actual, expected, rtol=1e-9)
    assert not close(actual, expected, 1e-9)


@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_passes_on_rounding_level_differences(scale: float) -> None:
    expected = scale * np.array([1.0, -0.5, 0.25])
    actual = expected * (1.0 + 1e-12)
    assert_close(actual, expected, rtol=1e-9)
    assert close(actual, expected, 1e-9)


def test_scale_is_the_largest_magnitude_not_per_element() -> None:
    # a small entry next to a large one carries the large one's rounding
    assert_close([200.0, 1e-12], [200.0, 0.0], rtol=1e-9)


def test_refuses_all_zero_without_a_scale() -> None:
    with pytest.raises(AssertionError, match="scale="):
        assert_close(np.zeros(3), np.zeros(3), rtol=1e-9)
    with pytest.raises(AssertionError, match="scale="):
        close(0.0, 0.0, 1e-9)


def test_explicit_scale_for_values_that_should_vanish() -> None:
    assert_close([1e-13, 0.0], [0.0, 0.0], rtol=1e-9, scale=1.0)
    with pytest.raises(AssertionError):
        assert_close([1e-6, 0.0], [0.0, 0.0], rtol=1e-9, scale=1.0)
    with pytest.raises(AssertionError, match="positive"):
        assert_close([1.0], [1.0], rtol=1e-9, scale=0.0)


def test_nan_never_passes() -> None:
    assert not close([np.nan], [1.0], 1e-3)
    with pytest.raises(AssertionError):
        assert_close([1.0], [np.nan], rtol=1e-3)
