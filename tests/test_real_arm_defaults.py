"""Real-arm defaults: limits on and the floor law (docs/method.md) keep commands bounded and
smooth beyond reach; the paper's Zebra set-up keeps the paper's settings."""

import warnings

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik.controllers.filtered import PAPER_GAMMA, REAL_ARM_GAMMA_DT, arm_reach
from filtered_ik.limits import PositionLimit, VelocityLimit
from filtered_ik.settings import REAL_ARM
from filtered_ik.trajectories.scenarios import singular


def test_defaults_differ_between_real_arms_and_the_paper_model(panda, zebra):
    real = fi.FilteredInverseController(panda, 1e-3)
    assert [type(lim) for lim in real.limits] == [PositionLimit, VelocityLimit]
    # the floor law: Γ = c/(dt σ_f²) of K̃ = W K, W from the arm's reach, the leak and the demand floor
    floor, c = REAL_ARM.sigma_floor, REAL_ARM.floor_rate
    assert real.estimator.gamma_scalar == pytest.approx(c / (1e-3 * floor**2), rel=1e-15)
    assert fi.FilteredInverseController(panda, 2e-3).estimator.gamma_scalar == pytest.approx(c / (2e-3 * floor**2))
    cfg = real.config()
    assert cfg["sigma_floor"] == floor and cfg["floor_rate"] == c and cfg["leak"] is True
    assert cfg["demand"] == REAL_ARM.demand and cfg["limit_demand"] == REAL_ARM.limit_demand
    assert cfg["escape"] == REAL_ARM.escape == 0.5  # the fold escape (docs/method.md §9)
    assert fi.FilteredInverseController(panda, 1e-3, task="pose").escape == 0.5  # 6 ≤ 7 joints
    assert cfg["length"] == pytest.approx(arm_reach(panda), rel=1e-15)
    # Γ given, or the floor turned off: the scalar-Γ law without the floor law's parts
    plain = fi.FilteredInverseController(panda, 1e-3, sigma_floor=0)
    assert plain.estimator.gamma_scalar == pytest.approx(REAL_ARM_GAMMA_DT / 1e-3)
    assert plain.length is None and not plain.leak and plain.demand is None and plain.escape is None
    assert fi.FilteredInverseController(panda, gamma=1e3, limit_demand=0).config()["limit_demand"] is None
    paper = fi.FilteredInverseController(zebra, 1e-3)
    assert paper.limits == [] and paper.estimator.gamma_scalar == PAPER_GAMMA
    assert fi.DLSController(panda).limits and not fi.DLSController(zebra).limits
    off = fi.PseudoInverseController(panda, position_limits=False, velocity_limits=False)
    assert off.limits == []


def test_limits_argument_is_checked(panda):
    with pytest.raises(fi.FilteredIKError, match="either limits"):
        fi.DLSController(panda, limits=[], position_limits=True)
    with pytest.raises(fi.FilteredIKError, match="Limit objects"):
        fi.DLSController(panda, limits=["position"])
    with pytest.raises(fi.FilteredIKError, match="limit_damping"):
        fi.DLSController(panda, limit_damping=-1.0)


@pytest.mark.slow
def test_panda_pose_stretch_is_bounded_and_smooth_by_default(panda):
    sc = singular(panda, "pose")
    with warnings.catch_warnings():
        warnings.simplefilter("error", fi.errors.FilteredIKWarning)
        log = fi.simulate(panda, fi.FilteredInverseController(panda, 1e-3, task="pose"), sc.trajectory, sc.q0)
    s = log.summary()
    assert np.all(np.abs(log.dq) <= panda.velocity_limit * (1 + 1e-9))  # measured peak 2.175 = the limit
    assert s.sign_flip_rate < 5.0  # measured 0.6 /s (was ~230 /s over the run)
    assert s.peak_joint_acceleration < 300.0  # measured 102 rad/s² (was 3.5e5)
    assert s.min_position_margin > 0.0
    # tracking recovers as soon as the target is reachable again: an ideal (unbounded) law
    # loses it over 2.45–7.71 s and 12.45–17.71 s; the default ends within 0.1 s of that
    assert len(s.lost) == 2
    for (a, b), (a0, b0) in zip(s.lost, ((2.45, 7.71), (12.45, 17.71)), strict=True):
        assert a >= a0 - 0.1 and b <= b0 + 0.1
    assert s.final_error < 1e-4


@pytest.mark.slow
def test_the_paper_gamma_on_a_real_arm_still_chatters_without_the_fix(panda):
    """The cause, pinned: at the paper's Γ the filter is the pseudoinverse beyond reach, and the
    discrete loop alternates even inside the velocity limits."""
    sc = singular(panda, "pose")
    ctrl = fi.FilteredInverseController(panda, 1e-3, task="pose", gamma=PAPER_GAMMA)
    s = fi.simulate(panda, ctrl, sc.trajectory, sc.q0, 8.0).summary()
    assert s.sign_flip_rate > 100.0


@pytest.mark.slow
def test_redundant_arm_on_a_lift_keeps_the_task_within_its_limits():
    """A saturated joint is compensated by the others (the per-joint clamp lost the task)."""
    from pathlib import Path

    arm = fi.load_robot(Path(__file__).resolve().parents[1] / "scripts" / "urdf" / "arm7_on_lift.urdf")
    assert arm.joints[0].kind == "prismatic" and arm.dof == 8
    q0 = arm.default_q0.copy()
    q0[0] = arm.upper[0] - 0.01  # the lift 1 cm from its top
    T0 = arm.pose(q0)
    up = fi.Line(T0.translation, T0.translation + np.array([0.0, 0.0, 0.1]), duration=1.5)  # needs the lift
    ctrl = fi.FilteredInverseController(arm, 1e-3, task="pose")
    log = fi.simulate(arm, ctrl, up, q0, 2.5)
    slack = 1e-12 * np.maximum(np.abs(arm.lower), np.abs(arm.upper))  # rounding of q's size
    assert np.all(log.q >= arm.lower - slack) and np.all(log.q <= arm.upper + slack)
    assert np.all(np.abs(log.dq) <= arm.velocity_limit * (1 + 1e-9))
    assert log.position_limited.any()  # the lift did hit its limit ...
    # ... and the arm kept the tip on the line: measured 0.028 mm peak when the lift stops. The
    # limits QP's demand damping (limit_demand) is gated to ill-conditioned free joints
    # (limit_gate, docs/method.md §12); here they are well conditioned, and applied on every
    # binding tick (limit_gate=0) it costs 0.33 mm
    assert log.error.max() < 1e-4 and log.error[-1] < 5e-5
    ungated = fi.simulate(arm, fi.FilteredInverseController(arm, 1e-3, task="pose", limit_gate=0), up, q0, 2.5)
    assert ungated.error.max() > 2e-4
    free = fi.simulate(arm, fi.FilteredInverseController(arm, 1e-3, task="pose", limits=[]), up, q0, 2.5)
    assert free.q[:, 0].max() > arm.upper[0] + 0.05  # measured: 8 cm past the top without limits


def test_acceleration_limit_bounds_the_change_of_the_command(panda):
    from filtered_ik.limits import AccelerationLimit

    limits = [PositionLimit(panda), VelocityLimit(panda), AccelerationLimit(panda, 20.0)]
    ctrl = fi.FilteredInverseController(panda, 1e-3, task="pose", limits=limits)
    sc = singular(panda, "pose")
    log = fi.simulate(panda, ctrl, sc.trajectory, sc.q0, 4.0)
    assert np.abs(np.diff(log.dq, axis=0)).max() / 1e-3 <= 20.0 * (1 + 1e-7)
    assert np.abs(log.dq[0]).max() <= 20.0 * 1e-3 * (1 + 1e-9)  # from rest
