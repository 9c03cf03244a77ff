"""MoveIt Servo's singularity rule (filtered_ik.servo.moveit_rule) against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from filtered_ik.errors import InvalidParameterError
from filtered_ik.servo.moveit_rule import moveit_velocity_scale


def diag_jacobian(s_min: float) -> np.ndarray:
    """2×3 Jacobian with singular values 1 and s_min (κ = 1/s_min), u_min = e₂."""
    return np.array([[1.0, 0.0, 0.0], [0.0, s_min, 0.0]])


def test_below_the_lower_threshold_nothing_is_scaled():
    assert moveit_velocity_scale(diag_jacobian(1 / 10), np.array([0.0, 1.0])) == (1.0, "ok")


def test_linear_slow_down_toward_and_halt_at_the_hard_stop():
    J = diag_jacobian(1 / 23.5)  # κ = 23.5, half-way between 17 and 30
    scale, status = moveit_velocity_scale(J, np.array([0.0, 1.0]))
    assert scale == pytest.approx(0.5, rel=1e-12) and status == "decelerate-approaching"
    assert moveit_velocity_scale(diag_jacobian(1 / 30.0), np.array([0.0, 1.0])) == (0.0, "halt")
    assert moveit_velocity_scale(np.array([[1.0, 0, 0], [0, 0, 0]]), np.array([0.0, 1.0])) == (0.0, "halt")


def test_leaving_is_slowed_less_once_the_probe_fixes_the_sign():
    # κ grows as joint 2 grows (s_min = e^(−dq₂)/23.5): moving along −e₂ leaves the singularity
    def after(dq):
        return diag_jacobian(np.exp(-dq[1]) / 23.5)

    J = diag_jacobian(1 / 23.5)
    toward, st1 = moveit_velocity_scale(J, np.array([0.0, 1.0]), jacobian_after=after)
    away, st2 = moveit_velocity_scale(J, np.array([0.0, -1.0]), jacobian_after=after)
    assert st1 == "decelerate-approaching" and toward == pytest.approx(0.5, rel=1e-12)
    # leaving: upper' = 17 + 13·2 = 43 → 1 − 6.5/26
    assert st2 == "decelerate-leaving" and away == pytest.approx(1 - 6.5 / 26, rel=1e-12)


def test_bad_arguments_are_refused():
    with pytest.raises(InvalidParameterError):
        moveit_velocity_scale(np.eye(3), np.zeros(2))
    with pytest.raises(InvalidParameterError):
        moveit_velocity_scale(np.eye(3), np.zeros(3), lower=30, upper=17)
