"""MoveIt Servo's singularity scaling (moveit_servo utils/common.cpp, velocityScalingFactorForSingularity)
against an independent reimplementation written from the C++ source, on matrices with a known SVD."""

from __future__ import annotations

import math

import numpy as np
import pytest
from baseline_helpers import known_svd, orthogonal

from filtered_ik.controllers.registry import REGISTRY
from filtered_ik.controllers.servo_scaling import (
    DECELERATE_APPROACHING,
    DECELERATE_LEAVING,
    HALT,
    NO_WARNING,
    ServoScalingController,
    velocity_scaling_factor,
)
from filtered_ik.errors import InvalidParameterError
from filtered_ik.robot.bundled import load_robot


def moveit_reference(J, v, q, jacobian_at, lower=17.0, hard=30.0, leaving=2.0, step=0.01):
    """The C++ rule line by line, in numpy (np.linalg.svd, np.linalg.inv of diag(s))."""
    dims = v.size
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    pinv = Vt.T @ np.linalg.inv(np.diag(s)) @ U.T
    towards = U[:, dims - 1].copy()
    cond = s[0] / s[dims - 1]
    s_next = np.linalg.svd(jacobian_at(q + pinv @ (towards * step)), compute_uv=False)
    if s_next[0] / s_next[dims - 1] <= cond:
        towards *= -1
    moving_towards = towards @ v > 0
    upper = hard if moving_towards else lower + (hard - lower) * leaving
    if lower < cond < hard:
        return 1.0 - (cond - lower) / (upper - lower), moving_towards
    if cond >= hard:
        return 0.0, None
    return 1.0, None


def family(m, n, kappa, c, seed):
    """J(q) = U diag(σ(q)) Vᵀ with σ_m(q) = σ₁/κ + c·v_mᵀq: stepping along v_m changes κ."""
    s = np.geomspace(1.0, 1.0 / kappa, m)
    J0, U, s, V = known_svd(list(s), n, seed)

    def jacobian_at(q):
        sq = s.copy()
        sq[-1] = s[-1] + c * float(V[:, m - 1] @ q)
        S = np.zeros((m, n))
        S[np.arange(m), np.arange(m)] = sq
        return U @ S @ V.T

    return J0, U, V, jacobian_at


def test_moveit_defaults():
    ctrl = ServoScalingController(load_robot("ur5"), 1e-3, task="pose")
    assert (ctrl.lower_threshold, ctrl.hard_stop_threshold, ctrl.leaving_multiplier, ctrl.step_scale) == (
        17.0,
        30.0,
        2.0,
        0.01,
    )
    assert "servo-scaling" in REGISTRY and REGISTRY["servo-scaling"].cls is ServoScalingController


@pytest.mark.parametrize("c", [0.05, -0.05])  # small: the 0.01 step must not jump past σ = 0
def test_thresholds_and_the_leaving_multiplier(c):
    J, U, _V, jac = family(3, 7, 20.0, c, seed=3)
    q0 = np.zeros(7)
    towards = -np.sign(c) * U[:, 2]  # stepping +v_m raises σ_m (c > 0): towards is −u_m
    scale, status = velocity_scaling_factor(J, towards, lambda dq: jac(q0 + dq))
    assert status == DECELERATE_APPROACHING and scale == pytest.approx(1 - 3 / 13, rel=1e-9)
    scale, status = velocity_scaling_factor(J, -towards, lambda dq: jac(q0 + dq))
    assert status == DECELERATE_LEAVING and scale == pytest.approx(1 - 3 / 26, rel=1e-9)  # upper 17 + 13·2
    scale, _ = velocity_scaling_factor(J, -towards, lambda dq: jac(q0 + dq), leaving_multiplier=1.0)
    assert scale == pytest.approx(1 - 3 / 13, rel=1e-9)


@pytest.mark.parametrize("kappa, expected", [(5.0, (1.0, NO_WARNING)), (30.0, (0.0, HALT)), (1e6, (0.0, HALT))])
def test_below_the_band_full_speed_above_it_halt(kappa, expected):
    J, U, _, jac = family(6, 7, kappa, 0.3, seed=1)
    for v in (U[:, 5], -U[:, 5]):  # halting ignores the direction
        scale, status = velocity_scaling_factor(J, v, jac)
        assert (scale, status) == (pytest.approx(expected[0]), expected[1])
    assert velocity_scaling_factor(np.zeros((3, 7)), np.ones(3)) == (0.0, HALT)  # κ = ∞


@pytest.mark.parametrize("m, n", [(3, 7), (6, 6), (6, 7), (3, 3)])
def test_agrees_with_the_reference_on_known_svds(m, n):
    rng = np.random.default_rng(m * 10 + n)
    for trial in range(40):
        kappa = float(rng.uniform(8.0, 40.0))
        # |c| small enough that the 0.01 step does not jump past σ_m = 0 (there κ_next = κ and the
        # outcome is the SVD library's sign convention, in MoveIt too)
        c = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.002, 0.05))
        J, _, _, jac = family(m, n, kappa, c, seed=trial)
        q = rng.standard_normal(n) * 1e-3
        J = jac(q)
        v = orthogonal(m, trial + 99)[:, 0] * rng.uniform(0.01, 1.0)
        lower, hard, leaving = 17.0, 30.0, float(rng.choice([0.5, 1.0, 2.0, 3.0]))
        ref, _ = moveit_reference(J, v, q, jac, lower, hard, leaving)
        got, _ = velocity_scaling_factor(J, v, lambda dq, q=q, jac=jac: jac(q + dq), leaving_multiplier=leaving)
        assert got == pytest.approx(ref, rel=1e-9, abs=1e-12), (trial, kappa, c, leaving)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_controller_command_is_the_scaled_pseudoinverse(direction):
    # the UR5 near its elbow stretch, position task: κ ≈ 12.3, and the sign check's two steps
    # change κ in opposite directions (+3.0 / −2.0), so the direction is unambiguous; the
    # thresholds are lowered (5, 20) to put κ in the band
    robot = load_robot("ur5")
    q = np.array([0.0, -math.pi / 2, 0.05, -math.pi / 2, -math.pi / 2, 0.0])
    opts = {"lower_threshold": 5.0, "hard_stop_threshold": 20.0, "posture_gain": 0.0}
    opts |= {"position_limits": False, "velocity_limits": False}  # the command itself, no posture or limits
    ctrl = ServoScalingController(robot, 1e-3, **opts)
    ctrl.reset(q)

    def jac(qq):
        return robot.jacobian(qq, "position")

    J = jac(q)
    v_des = direction * 0.05 * np.linalg.svd(J)[0][:, -1]  # along (or against) the least responsive direction
    u = ctrl.step(q, robot.fk(q), v_des)  # on the path: v = v_des
    ref, towards = moveit_reference(J, v_des, q, jac, lower=5.0, hard=20.0)
    assert ctrl.status == (DECELERATE_APPROACHING if towards else DECELERATE_LEAVING)
    assert 0.0 < ctrl.scale < 1.0 and ctrl.scale == pytest.approx(ref, rel=1e-9)
    expected = ref * np.linalg.pinv(J, rcond=1e-12) @ v_des
    np.testing.assert_allclose(u, expected, rtol=1e-8, atol=1e-8 * np.abs(expected).max())
    assert ctrl.config()["hard_stop_threshold"] == 20.0


@pytest.mark.parametrize(
    "kwargs",
    [{"lower_threshold": 30.0, "hard_stop_threshold": 17.0}, {"leaving_multiplier": 0.0}, {"step_scale": -1}],
)
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(InvalidParameterError):
        ServoScalingController(load_robot("ur5"), 1e-3, **kwargs)
    with pytest.raises(InvalidParameterError):
        velocity_scaling_factor(np.ones((7, 3)), np.ones(7))
    with pytest.raises(InvalidParameterError):
        velocity_scaling_factor(np.ones((3, 7)), np.array([1.0, math.nan, 0.0]))


@pytest.mark.parametrize(("arm", "task"), [("panda", "pose"), ("ur5", "pose"), ("panda", "position")])
def test_agrees_with_the_reference_on_real_arms_at_moveits_defaults(arm, task):
    # random configurations of a real arm (κ in MoveIt's 17…30 band on a share of them) and random
    # commands; the sign check is unambiguous where the steps along ±u_m move κ in opposite
    # directions. Where both lower (or both raise) κ, MoveIt's own outcome depends on its SVD
    # routine's sign convention, so there the two implementations may differ, as MoveIt on two
    # Eigen versions could.
    robot = load_robot(arm)
    rng = np.random.default_rng(1)

    def jac(qq):
        return robot.jacobian(qq, task)

    def kappa(qq):
        s = np.linalg.svd(jac(qq), compute_uv=False)
        return s[0] / s[-1]

    checked = in_band = ambiguous = 0
    for _ in range(150):
        q = robot.default_q0 + rng.normal(scale=0.8, size=robot.default_q0.size)
        J = jac(q)
        v = rng.normal(size=J.shape[0])
        k = kappa(q)
        step = np.linalg.pinv(J) @ (np.linalg.svd(J)[0][:, -1] * 0.01)
        if (kappa(q + step) - k) * (kappa(q - step) - k) >= 0.0:
            ambiguous += 1
            continue
        ref, _ = moveit_reference(J, v, q, jac)
        got, _ = velocity_scaling_factor(J, v, lambda dq, q=q: jac(q + dq))
        assert got == pytest.approx(ref, rel=1e-9, abs=1e-12), (q, k)
        checked += 1
        in_band += 17.0 < k < 30.0
    assert ambiguous <= 20 and checked >= 130
    assert in_band >= (1 if task == "position" else 20)  # the decelerating band is exercised
