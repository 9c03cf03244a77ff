"""The floor law (the real-arm default, docs/method.md) on its compiled path: the fused
controller tick and the estimator's kernels give the numpy reference's command to 1e-9
relative over generated states — every bundled arm, position and pose tasks, limits on and
off, through near-singular and beyond-reach states — and jit=None picks the compiled path."""

import warnings

import numpy as np
import pytest

from filtered_ik.controllers.filtered import FLOOR_LAW, FilteredInverseController, arm_reach
from filtered_ik.errors import InvalidParameterError, TaskDimensionWarning
from filtered_ik.estimator import compiled as kernels
from filtered_ik.estimator.filtered_inverse import FilteredInverse
from filtered_ik.robot.bundled import BUNDLED_ARMS, load_robot

pytestmark = pytest.mark.skipif(not kernels.usable(), reason="compiled kernels not available")


def _relative(a, b):
    return float(np.abs(a - b).max()) / max(float(np.abs(b).max()), 1e-300)


def _stretched(robot, far, lo, hi):
    """q in [lo, hi] with the tip pulled toward ``far`` (beyond reach) by gradient steps on the
    distance (Jacobian transpose, step 0.5/‖J‖²), which descend monotonically: without joint
    limits the arm ends near its full-stretch singularity (σ_min < 1e-3 σ_max). (Damped Newton steps did not: they
    stalled at σ_min ≈ 0.2 on some machines' rounding.)"""
    data = robot.create_data()
    q = robot.default_q0.copy()
    for _ in range(1000):
        J = robot.frame_jacobian(data, q)[:3]
        s = np.linalg.svd(J, compute_uv=False)
        if s[-1] < 1e-3 * s[0]:  # near the fold, well below the floor, not at round-off
            break
        q = np.clip(q + 0.5 / max(s[0] ** 2, 1e-12) * (J.T @ (far - robot.fk(q))), lo, hi)
    return q


def _states(robot, task, limits):
    """(name, q, target) of the generated states: a random pose, the stretch with the target
    beyond reach (and a perturbation of it) — inside the joint limits where they are on — and
    the arm's declared singular pose if any."""
    rng = np.random.default_rng(len(robot.name))
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    q_rand = lo + (hi - lo) * rng.uniform(0.2, 0.8, size=robot.dof)
    p0 = robot.fk(robot.default_q0)
    far = p0 + 1.5 * arm_reach(robot) * np.array([1.0, 0.5, 0.2]) / np.linalg.norm([1.0, 0.5, 0.2])
    if not limits:
        lo, hi = lo - 10.0, hi + 10.0
    q_s = _stretched(robot, far, lo, hi)
    out = [("random", q_rand, robot.fk(q_rand) + np.array([0.03, -0.02, 0.01])), ("stretch", q_s, far)]
    out.append(("near-stretch", np.clip(q_s + 1e-3 * rng.normal(size=robot.dof), lo, hi), far))
    arm = BUNDLED_ARMS[robot.name]
    if arm.singular_q is not None:
        q_w = np.array(arm.singular_q)
        out.append(("wrist", q_w + 1e-4 * rng.normal(size=robot.dof), robot.fk(q_w) + np.array([0.0, 0.0, 0.02])))
    if task == "pose":
        out = [(name, q, _pose_target(robot, q, p)) for name, q, p in out]
    return out


def _pose_target(robot, q, p):
    T = robot.pose(q).homogeneous.copy()
    c, s = np.cos(0.3), np.sin(0.3)
    T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = p
    return T


@pytest.mark.slow
@pytest.mark.parametrize("limits", [True, False])
@pytest.mark.parametrize("task", ["position", "pose"])
@pytest.mark.parametrize("arm", sorted(BUNDLED_ARMS))
def test_compiled_floor_law_gives_the_numpy_command(arm, task, limits):
    """From each generated state, 60 ticks (q moved by the command) from Θ = 0: the commands,
    Θ and w agree to 1e-9 relative on every tick."""
    robot = load_robot(arm)
    kw = {} if robot.real_arm else dict(FLOOR_LAW)  # the paper's Zebra: the floor law asked for
    if not limits:
        kw["limits"] = []
    dt = 1e-3
    with warnings.catch_warnings():  # a pose task on the 3-joint Zebra warns that it cannot track it
        warnings.simplefilter("ignore", TaskDimensionWarning)
        fast = FilteredInverseController(robot, dt, task=task, **kw)
        slow = FilteredInverseController(robot, dt, task=task, jit=False, **kw)
    assert fast.leak and fast.demand and fast.length is not None
    # the fused tick where m ≤ n, else the estimator's compiled floor kernel (Kᵀ factorised)
    assert fast.backend == "compiled" and slow.backend == "numpy"
    v = np.zeros(fast.m)
    sigma_min = np.inf
    for name, q0, target in _states(robot, task, limits):
        q = q0.copy()
        for c in (fast, slow):
            c.reset(q)
        for _ in range(60):
            ua, ub = fast.step(q, target, v), slow.step(q, target, v)
            assert _relative(ua, ub) <= 1e-9, name
            assert _relative(fast.theta, slow.theta) <= 1e-9, name
            assert fast.manipulability == pytest.approx(slow.manipulability, rel=1e-9, abs=1e-15)
            sigma_min = min(sigma_min, float(slow.estimator.singular_values[-1]))
            q = q + dt * ub
    if not limits and fast.m <= robot.dof:  # the states went below the floor (the stretch: σ̃ → 0)
        assert sigma_min < float(FLOOR_LAW["sigma_floor"])  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", [(3, 3), (3, 7), (6, 7), (6, 3), (1, 1)])
@pytest.mark.parametrize("law", ["composite", "right", "left"])
def test_estimator_floor_kernel_matches_numpy(shape, law):
    """Random K with σ from 1 down to 1e-5 (above and below σ_f, so the demand floor lowers
    some modes' floors and not others), wide and tall, each law: Θ and the command agree."""
    m, n = shape
    rng = np.random.default_rng(m * 10 + n)
    gamma = 2.5 / (1e-3 * 0.03**2)
    fast = FilteredInverse(m, n, gamma, law=law, floor=0.03, demand=4.0, jit=True)
    slow = FilteredInverse(m, n, gamma, law=law, floor=0.03, demand=4.0, jit=False)
    assert fast.backend == "compiled"
    r = min(m, n)
    for k in range(40):
        U, _, Vt = np.linalg.svd(rng.normal(size=shape))
        s = np.sort(10 ** rng.uniform(-5, 0, size=r))[::-1]
        K = U[:, :r] @ np.diag(s) @ Vt[:r]
        v = rng.normal(size=m) * 10 ** rng.uniform(-3, 0)
        z = rng.normal(size=n) if n > m else None
        ua, ub = fast.update_and_command(K, 1e-3, v, z), slow.update_and_command(K, 1e-3, v, z)
        assert _relative(ua, ub) <= 1e-9
        if k % 7 == 0:  # update() alone: the leak without the demand floor
            fast.update(K, 1e-3)
            slow.update(K, 1e-3)
        assert _relative(fast.theta, slow.theta) <= 1e-9
        np.testing.assert_allclose(fast.singular_values, slow.singular_values, rtol=1e-12, atol=1e-15)


def test_the_real_arm_default_runs_compiled_and_the_numpy_only_options_refuse_it():
    robot = load_robot("panda")
    ctrl = FilteredInverseController(robot)
    assert ctrl.backend == "compiled" and ctrl.config()["path"] == "compiled"
    assert FilteredInverseController(robot, task="pose", jit=True).backend == "compiled"
    assert FilteredInverseController(robot, step_bound=0.5).backend == "numpy"  # jit=None picks numpy
    with pytest.raises(InvalidParameterError, match="numpy path only"):
        FilteredInverseController(robot, row_space=True, jit=True)


@pytest.mark.parametrize("shape", [(3, 7), (6, 7), (6, 3)])
def test_estimator_mode_speed_kernel_matches_numpy(shape):
    """The mode-speed bound ω (docs/method.md §8) on the compiled kernel: random K with σ
    from 1 down to 1e-5 and demands large enough that the bound lifts floors above σ_f on
    some modes and not on others; Θ and the command agree with numpy to 1e-9 relative."""
    m, n = shape
    rng = np.random.default_rng(m * 10 + n + 1)
    gamma = 2.5 / (1e-3 * 0.03**2)
    kw = dict(floor=0.03, demand=4.0, mode_speed=0.5)
    fast = FilteredInverse(m, n, gamma, jit=True, **kw)
    slow = FilteredInverse(m, n, gamma, jit=False, **kw)
    r = min(m, n)
    lifted = 0
    for _ in range(40):
        U, _, Vt = np.linalg.svd(rng.normal(size=shape))
        s = np.sort(10 ** rng.uniform(-5, 0, size=r))[::-1]
        K = U[:, :r] @ np.diag(s) @ Vt[:r]
        v = rng.normal(size=m) * 10 ** rng.uniform(-2, 0)
        ua, ub = fast.update_and_command(K, 1e-3, v), slow.update_and_command(K, 1e-3, v)
        assert _relative(ua, ub) <= 1e-9
        assert _relative(fast.theta, slow.theta) <= 1e-9
        lifted += int((np.abs(U[:, :r].T @ v) / 0.5 > 0.03).sum())
    assert lifted > 0  # the bound lifted some floor above σ_f


@pytest.mark.slow
@pytest.mark.parametrize("task", ["position", "pose"])
@pytest.mark.parametrize("arm", ["panda", "ur5"])
def test_compiled_mode_speed_gives_the_numpy_command(arm, task):
    """The controller's fused tick with ``mode_speed`` = 0.3 rad/s from the generated states
    (limits off): commands and Θ agree with the numpy reference to 1e-9 relative."""
    robot = load_robot(arm)
    kw = {"limits": [], "mode_speed": 0.3}
    fast = FilteredInverseController(robot, 1e-3, task=task, **kw)
    slow = FilteredInverseController(robot, 1e-3, task=task, jit=False, **kw)
    assert fast.backend == "compiled" and fast.config()["mode_speed"] == 0.3
    v = np.zeros(fast.m)
    for name, q0, target in _states(robot, task, False):
        q = q0.copy()
        for c in (fast, slow):
            c.reset(q)
        for _ in range(60):
            ua, ub = fast.step(q, target, v), slow.step(q, target, v)
            assert _relative(ua, ub) <= 1e-9, name
            assert _relative(fast.theta, slow.theta) <= 1e-9, name
            q = q + 1e-3 * ub


@pytest.mark.parametrize("arm", sorted(BUNDLED_ARMS))
def test_frame_hessian_is_the_second_order_kinematics(arm):
    """H[a, b] = d/dt (J(q + t b) a) from J alone (docs/method.md §9): the compiled kernel and
    the numpy reference agree to 1e-12 and match a central difference of Pinocchio's
    Jacobian (error O(ε²), ε = 1e-5) to 1e-7 relative, H[v, v] and the bilinear H[a, b]."""
    from filtered_ik.estimator.filtered_inverse import frame_hessian

    robot = load_robot(arm)
    rng = np.random.default_rng(len(arm))
    data = robot.create_data()
    out = np.empty(6)
    for _ in range(3):
        q = robot.default_q0 + 0.5 * rng.normal(size=robot.dof)
        a, b = rng.normal(size=robot.dof), rng.normal(size=robot.dof)
        J = np.ascontiguousarray(robot.frame_jacobian(data, q))
        for x, y in ((a, a), (a, b)):
            ref = frame_hessian(J, x, y)
            kernels.frame_hessian(J, x, y, out)
            eps = 1e-5
            step = robot.frame_jacobian(data, q + eps * y) - robot.frame_jacobian(data, q - eps * y)
            fd = step @ x / (2 * eps)
            assert _relative(out, ref) <= 1e-12
            assert _relative(ref, fd) <= 1e-7


@pytest.mark.slow
@pytest.mark.parametrize("task", ["position", "pose"])
@pytest.mark.parametrize("arm", ["panda", "ur5", "kinova"])
def test_compiled_escape_gives_the_numpy_command(arm, task):
    """The fold escape κ_e = 0.1 (docs/method.md §9) in the fused tick: from the generated
    states and from the stretch with the target back inside reach (an inward demand at the
    fold, where the escape acts), commands and Θ agree with the numpy reference to 1e-9
    relative on every tick, and the escape changed the command on some of them."""
    robot = load_robot(arm)
    kw = {"limits": [], "escape": 0.1}
    fast = FilteredInverseController(robot, 1e-3, task=task, **kw)
    slow = FilteredInverseController(robot, 1e-3, task=task, jit=False, **kw)
    plain = FilteredInverseController(robot, 1e-3, task=task, limits=[], escape=0)
    assert fast.backend == "compiled" and fast.config()["escape"] == 0.1 and plain.escape is None
    v = np.zeros(fast.m)
    states = _states(robot, task, False)
    _, q_s, far = states[1]  # the stretch, at the fold
    far = far[:3, 3] if task == "pose" else far
    p_s = robot.fk(q_s)
    inside = p_s - 0.05 * (far - p_s) / np.linalg.norm(far - p_s)  # 5 cm back along the fold's normal
    states.append(("back inside", q_s, _pose_target(robot, q_s, inside) if task == "pose" else inside))
    changed = 0
    for name, q0, target in states:
        q = q0.copy()
        for c in (fast, slow, plain):
            c.reset(q)
        for _ in range(60):
            ua, ub = fast.step(q, target, v), slow.step(q, target, v)
            assert _relative(ua, ub) <= 1e-9, name
            assert _relative(fast.theta, slow.theta) <= 1e-9, name
            changed += int(_relative(plain.step(q, target, v), ub) > 1e-6)
            q = q + 1e-3 * ub
    if (arm, task) == ("ur5", "pose"):  # the escape acted (the UR5 pose stretch leaves the fold inward)
        assert changed > 0


@pytest.mark.slow
@pytest.mark.parametrize("task", ["position", "pose"])
def test_estimator_compiled_escape_gives_the_numpy_command(task):
    """The estimator's own compiled call with the fold escape (the path of a tall K, and of a
    wide one outside the controller's fused tick) replays the numpy estimator's ticks of the
    UR5 stretch with the target back inside reach: same command to 1e-9 relative, same Θ, and
    (pose) the escape changed the command on some ticks."""
    robot = load_robot("ur5")
    ref = FilteredInverseController(robot, 1e-3, task=task, limits=[], escape=0.1, jit=False)
    est = ref.estimator
    fast = FilteredInverse(
        est.m, est.n, est.gamma_scalar, floor=est.floor, demand=est.demand, escape=est.escape, jit=True
    )
    assert fast.backend == "compiled"
    calls = []
    numpy_call = est.update_and_command

    def spy(K, dt, v, z=None, **kw):
        theta = est.theta.copy()
        u = numpy_call(K, dt, v, z, **kw)
        calls.append(
            (K.copy(), dt, v.copy(), None if z is None else z.copy(), kw, theta, u.copy(), est.theta.copy())
        )
        return u

    est.update_and_command = spy
    _, q_s, beyond = _states(robot, task, False)[1]  # the stretch, at the fold
    far = beyond[:3, 3] if task == "pose" else beyond
    p_s = robot.fk(q_s)
    inside = p_s - 0.05 * (far - p_s) / np.linalg.norm(far - p_s)
    q, v = q_s.copy(), np.zeros(ref.m)
    for target in (beyond, _pose_target(robot, q_s, inside) if task == "pose" else inside):
        for _ in range(60):
            q = q + 1e-3 * ref.step(q, target, v)
    assert len(calls) == 120 and all(c[4].get("fold") is not None for c in calls)
    plain = FilteredInverse(est.m, est.n, est.gamma_scalar, floor=est.floor, demand=est.demand, jit=True)
    changed = 0
    for K, dt, vv, z, kw, theta, u, theta_after in calls:
        fast.restore(theta)
        assert _relative(fast.update_and_command(K, dt, vv, z, **kw), u) <= 1e-9
        assert _relative(fast.theta, theta_after) <= 1e-9
        plain.restore(theta)
        changed += int(_relative(plain.update_and_command(K, dt, vv, z, modified=kw["modified"]), u) > 1e-6)
    if task == "pose":  # the escape acted (the UR5 pose stretch leaves the fold inward)
        assert changed > 0
