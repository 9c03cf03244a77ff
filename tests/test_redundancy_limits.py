"""Null-space posture term (9) and joint position/velocity limits."""

import numpy as np
import pytest
from numeric import assert_close

import filtered_ik as fi

CONTROLLERS = [fi.FilteredInverseController, fi.DLSController, fi.PseudoInverseController]


def _unconstrained(cls):
    """Eq. (9) as written: no limits, and X = K⁺ — for the filtered inverse the paper's Γ, at
    which Θ converges within the test's few ticks (the real-arm default Γ = 3/dt lags by design)."""
    return {"limits": [], "gamma": 1.5e5} if cls is fi.FilteredInverseController else {"limits": []}


@pytest.mark.parametrize("task", ["position", "pose"])
@pytest.mark.parametrize("cls", CONTROLLERS)
def test_null_space_motion_does_not_disturb_the_task(panda, cls, task):
    q = panda.default_q0 + np.array([0.3, -0.2, 0.25, 0.2, -0.3, 0.2, 0.3])
    T = panda.pose(q)
    target = T.translation if task == "position" else T.homogeneous
    ctrl = cls(panda, 1e-3, task=task, posture_gain=2.0, **_unconstrained(cls))
    ctrl.reset(q)
    for _ in range(3):  # lets Θ settle at this q (filtered)
        u = ctrl.step(q, target, np.zeros(ctrl.m))
    J = panda.jacobian(q, task)
    assert np.linalg.norm(u) > 0.1  # it does move the joints ...
    assert np.linalg.norm(J @ u) < 1e-8 * np.linalg.norm(u)  # ... inside Nul(J)
    assert (panda.default_q0 - q) @ u > 0  # ... towards the rest posture


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_posture_pull_over_time_keeps_the_tip(panda, cls):
    q0 = panda.default_q0 + np.array([0.3, -0.2, 0.25, 0.2, -0.3, 0.2, 0.3])
    hold = fi.Harmonic(panda.fk(q0))
    log = fi.simulate(panda, cls(panda, 1e-3, posture_gain=2.0, **_unconstrained(cls)), hold, q0, 2.0)
    assert log.error.max() < 1e-5  # first-order disturbance only
    d0 = np.linalg.norm(log.q[0] - panda.default_q0)
    d1 = np.linalg.norm(log.q[-1] - panda.default_q0)
    assert d1 < 0.8 * d0  # measured 0.67 → 0.43 rad
    no_pull = fi.simulate(panda, cls(panda, 1e-3, posture_gain=0.0), hold, q0, 2.0)
    assert_close(no_pull.q[-1], q0, rtol=1e-9)


@pytest.mark.slow
def test_position_limits_never_left(panda):
    q0 = panda.default_q0.copy()
    q0[0] = panda.upper[0] - 0.05  # joint 1 close to its upper limit (2.8973 rad)
    c, s = np.cos(0.6), np.sin(0.6)  # target: the tip turned 0.6 rad further about z
    far = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ panda.fk(q0)
    ctrl = fi.FilteredInverseController(panda, 1e-3, position_limits=True, posture_gain=0.0)
    log = fi.simulate(panda, ctrl, fi.Harmonic(far), q0, 3.0)
    slack = 1e-12 * np.maximum(np.abs(panda.lower), np.abs(panda.upper))  # rounding of q's size
    assert np.all(log.q <= panda.upper + slack) and np.all(log.q >= panda.lower - slack)
    assert log.position_limited.any()
    assert log.summary().position_limited_steps > 0
    assert log.error[-1] < 1e-4  # the other joints take over
    free = fi.simulate(
        panda, fi.FilteredInverseController(panda, 1e-3, posture_gain=0.0, limits=[]), fi.Harmonic(far), q0, 3.0
    )
    assert np.any(free.q > panda.upper + 1e-3)  # without limits it would leave them


def test_velocity_limits_keep_the_task_in_least_squares(panda):
    from scipy.optimize import lsq_linear

    q = panda.default_q0
    target = panda.fk(q) + np.array([0.3, 0.1, -0.2])
    free = fi.DLSController(panda, 1e-3, limits=[]).step(q, target, np.zeros(3))
    ctrl = fi.DLSController(panda, 1e-3, velocity_limits=True, position_limits=False)
    lim = ctrl.step(q, target, np.zeros(3))
    assert np.max(np.abs(free) / panda.velocity_limit) > 1 and ctrl.report.velocity_limited
    assert np.all(np.abs(lim) <= panda.velocity_limit * (1 + 1e-9))
    # oracle: min ‖K(u − u_free)‖² + μ‖u − u_free‖² over the box (scipy bounded least squares)
    K, mu = panda.jacobian(q), ctrl.limit_damping
    A = np.vstack([K, np.sqrt(mu) * np.eye(7)])
    ref = lsq_linear(A, A @ free, bounds=(-panda.velocity_limit, panda.velocity_limit), tol=1e-12).x
    assert_close(lim, ref, rtol=1e-6)  # the solvers' tolerances


@pytest.mark.slow
def test_velocity_limits_through_the_singular_trajectory(panda):
    from filtered_ik.trajectories.scenarios import singular

    sc = singular(panda, "position")
    log = fi.simulate(panda, fi.PseudoInverseController(panda, 1e-3, velocity_limits=True), sc.trajectory, sc.q0)
    assert np.all(np.abs(log.dq) <= panda.velocity_limit * (1 + 1e-9))
    assert log.velocity_limited.sum() > 0


def test_continuous_joints_with_limits_on():
    k = fi.load_robot("kinova")
    ctrl = fi.FilteredInverseController(k, 1e-3, task="pose", position_limits=True, velocity_limits=True)
    log = fi.simulate(k, ctrl, fi.circle(k.fk(k.default_q0) - [0.05, 0, 0], 0.05), None, 3.0)
    assert np.isfinite(log.q).all() and log.summary().peak_error < 1e-3
