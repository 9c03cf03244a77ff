"""Controllers: the laws (8), (10)–(11), (47), tracking, singular J, bad input."""

import numpy as np
import pytest
from conftest import PAPER_Q0, eq49_jacobian
from numeric import assert_close, close

import filtered_ik as fi
from filtered_ik.controllers.dls import damping
from filtered_ik.errors import InvalidParameterError, NonFiniteError, ShapeError

CONTROLLERS = [fi.FilteredInverseController, fi.DLSController, fi.PseudoInverseController]


def test_dls_damping_eq11():
    assert damping(2e-3, 0.03, 1e-3) == 0.0
    assert damping(1e-3, 0.03, 1e-3) == 0.0
    assert damping(0.0, 0.03, 1e-3) == pytest.approx(0.03)
    assert damping(0.5e-3, 0.03, 1e-3) == pytest.approx(0.03 * 0.25)


def test_dls_command_eq10(zebra):
    q = np.array([0.1, 0.2, -2.9])  # near the shoulder singularity: damped
    ctrl = fi.DLSController(zebra, 1e-3)
    p = zebra.fk(q) + np.array([0.01, -0.02, 0.005])
    v_des = np.array([0.01, 0.0, -0.02])
    u = ctrl.step(q, p, v_des)
    J = eq49_jacobian(q)
    w = np.sqrt(np.linalg.det(J @ J.T))
    alpha = damping(w, 0.03, 1e-3)
    v = v_des + 5.0 * (p - zebra.fk(q))
    expected = J.T @ np.linalg.solve(J @ J.T + alpha * np.eye(3), v)
    assert_close(u, expected, rtol=1e-9)
    assert ctrl.manipulability == pytest.approx(w, rel=1e-9)


def test_pinv_command_eq6(zebra):
    q = np.array([0.3, 1.0, -2.0])
    ctrl = fi.PseudoInverseController(zebra)
    p = zebra.fk(q) + 0.01
    u = ctrl.step(q, p, np.zeros(3))
    assert close(u, np.linalg.solve(eq49_jacobian(q), 5.0 * 0.01 * np.ones(3)), 1e-9)


def test_filtered_modified_law_eq47_after_convergence(zebra):
    # At a regular q with the paper's Γ, a few exact 1 ms steps make Θ = J⁻¹ (time constants
    # 1/(2Γσ²) ≪ 1 ms), so Θ_M = Θ Θᵀ Jᵀ = J⁻¹ too and u is the inverse-Jacobian command (5).
    q = np.array([0.3, 1.0, -2.0])
    ctrl = fi.FilteredInverseController(zebra)
    p = zebra.fk(q) + 0.01
    for _ in range(50):
        u = ctrl.step(q, p, np.zeros(3))
    J = eq49_jacobian(q)
    assert_close(ctrl.theta, np.linalg.inv(J), rtol=1e-9)
    assert_close(u, np.linalg.solve(J, 0.05 * np.ones(3)), rtol=1e-9)
    unmod = fi.FilteredInverseController(zebra, modified=False)
    for _ in range(50):
        u_unmod = unmod.step(q, p, np.zeros(3))
    assert_close(u_unmod, u, rtol=1e-9)


def test_filtered_theta_lags_and_stays_bounded_at_singularity(zebra):
    q = np.array([0.3, 0.4, np.arcsin(0.2794 * np.cos(0.4) / 0.3936) - 0.4])  # w = 0
    ctrl = fi.FilteredInverseController(zebra)
    ctrl.reset(q)
    for _ in range(100):
        u = ctrl.step(q, zebra.fk(q) + 0.01, np.zeros(3))
    assert np.all(np.isfinite(u)) and np.linalg.norm(ctrl.theta) < 1e3


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_exactly_singular_jacobian_gives_finite_command(zebra, cls):
    q = np.array([0.0, np.pi / 2, -np.pi / 2])  # arm straight up: tip on the z axis, w = 0
    # w = 0 to rounding against w at a regular pose
    assert close(zebra.manipulability(q), 0.0, 1e-10, scale=zebra.manipulability(np.array([0.3, 1.0, -2.0])))
    ctrl = cls(zebra)
    ctrl.reset(q)
    u = ctrl.step(q, zebra.fk(q) + np.array([0.01, 0.0, -0.01]), np.zeros(3))
    assert np.all(np.isfinite(u))


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_step_rejects_bad_input(zebra, cls):
    ctrl = cls(zebra)
    with pytest.raises(ShapeError):
        ctrl.step(np.zeros(2), np.zeros(3), np.zeros(3))
    with pytest.raises(ShapeError):
        ctrl.step(PAPER_Q0, np.zeros(4), np.zeros(3))
    with pytest.raises(ShapeError):
        ctrl.step(PAPER_Q0, np.zeros(3), np.zeros(6))
    with pytest.raises(NonFiniteError):
        ctrl.step(PAPER_Q0, [np.nan, 0, 0], np.zeros(3))
    with pytest.raises(NonFiniteError):
        ctrl.step(PAPER_Q0, np.zeros(3), [0, np.inf, 0])
    with pytest.raises(NonFiniteError):
        ctrl.step([np.nan, 0, 0], np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("cls", CONTROLLERS)
@pytest.mark.parametrize(
    "kw", [{"dt": 0.0}, {"dt": -1e-3}, {"lam": 0.0}, {"lam": -5.0}, {"posture_gain": -1.0}, {"task": "velocity"}]
)
def test_constructor_rejects_bad_parameters(zebra, cls, kw):
    with pytest.raises(InvalidParameterError):
        cls(zebra, **kw)


@pytest.mark.parametrize("kw", [{"gamma": 0.0}, {"gamma": -1.0}, {"law": "up"}, {"integrator": "rk4"}])
def test_filtered_rejects_bad_parameters(zebra, kw):
    with pytest.raises(InvalidParameterError):
        fi.FilteredInverseController(zebra, **kw)


@pytest.mark.parametrize("kw", [{"alpha0": 0.0}, {"w0": -1.0}])
def test_dls_rejects_bad_parameters(zebra, kw):
    with pytest.raises(InvalidParameterError):
        fi.DLSController(zebra, **kw)


def test_euler_filtered_controller_refuses_paper_gain_at_1ms(zebra):
    from filtered_ik.errors import UnstableStepError

    ctrl = fi.FilteredInverseController(zebra, 1e-3, integrator="euler")
    with pytest.raises(UnstableStepError, match="exact"):
        ctrl.step(PAPER_Q0, zebra.fk(PAPER_Q0), np.zeros(3))


def test_reported_tip_is_a_snapshot(zebra):
    # Pinocchio hands out views into its data; the controller must copy what it reports
    ctrl = fi.FilteredInverseController(zebra, task="pose")
    q1, q2 = PAPER_Q0, PAPER_Q0 + 0.3
    T = zebra.pose(q1).homogeneous
    ctrl.step(q1, T, np.zeros(6))
    p1, R1 = ctrl.position.copy(), ctrl.rotation.copy()
    seen_p, seen_R = ctrl.position, ctrl.rotation
    ctrl.step(q2, T, np.zeros(6))
    assert close(p1, zebra.fk(q1), 1e-9) and close(ctrl.position, zebra.fk(q2), 1e-9)
    assert close(R1, zebra.pose(q1).rotation, 1e-9)
    # each tick's report is its own snapshot: the earlier one is not overwritten
    assert np.array_equal(seen_p, p1) and np.array_equal(seen_R, R1) and seen_p is not ctrl.position


@pytest.mark.parametrize("task", ["position", "pose"])
def test_compiled_and_numpy_filtered_steps_agree(panda, task):
    from filtered_ik.estimator import compiled as kernels

    if not kernels.AVAILABLE:
        pytest.skip("numba not installed (the fast extra)")
    q = panda.default_q0.copy()
    T = panda.pose(q)
    target = T.translation + 0.02 if task == "position" else pin_target(T)
    a = fi.FilteredInverseController(panda, task=task)
    b = fi.FilteredInverseController(panda, task=task, jit=False)
    assert a.estimator.backend == "compiled" and b.estimator.backend == "numpy"
    for _ in range(20):
        ua = a.step(q, target, np.zeros(a.m))
        ub = b.step(q, target, np.zeros(b.m))
        assert_close(ua, ub, rtol=1e-9)
        q = q + 1e-3 * ua
    assert_close(a.theta, b.theta, rtol=1e-9)


def pin_target(T):
    M = T.homogeneous.copy()
    M[:3, 3] += 0.02
    return M


def test_first_pose_step_compiles_no_second_kernel(panda):
    from filtered_ik.estimator import compiled

    if not compiled.AVAILABLE:
        pytest.skip("numba not installed")
    ctrl = fi.FilteredInverseController(panda, task="pose")  # warms up at construction
    before = len(compiled.update_and_command.signatures)
    q = panda.default_q0.copy()
    T = panda.pose(q)
    ctrl.reset(q)
    ctrl.step(q, T, np.zeros(6))  # SE3 target
    ctrl.step(q, T.homogeneous, np.zeros(6))  # 4×4 target
    fi.simulate(panda, ctrl, fi.circle(T.translation - [0.05, 0, 0], 0.05), q, 0.01)
    assert len(compiled.update_and_command.signatures) == before


def test_config_is_json_safe_and_names_the_code_path(zebra):
    import json

    for ctrl in (
        fi.FilteredInverseController(zebra, gamma=np.diag([1e5, 2e5, 3e5])),
        fi.FilteredInverseController(zebra, jit=False),
        fi.DLSController(zebra),
        fi.PseudoInverseController(zebra, rcond=1e-9),
    ):
        cfg = json.loads(json.dumps(ctrl.config()))
        assert (
            cfg["controller"] == ctrl.name
            and cfg["dt"] == ctrl.dt
            and cfg["path"] in ("compiled", "compiled update", "numpy")
        )
    assert fi.FilteredInverseController(zebra, jit=False).config()["path"] == "numpy"
    assert fi.FilteredInverseController(zebra, gamma=np.diag([1e5, 2e5, 3e5])).config()["gamma"][1][1] == 2e5
