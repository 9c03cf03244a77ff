"""The compiled controller ticks (filtered_ik/controllers/compiled.py) compute what the Python
path and the numpy oracles compute, on every input form, and leave bad input to the
validated path's specific errors."""

import numpy as np
import pinocchio as pin
import pytest
from numeric import assert_close, close
from oracles import reference_command

from filtered_ik import CONTROLLERS, FilteredIKError, FilteredInverseController, load_robot
from filtered_ik.errors import InvalidParameterError, NonFiniteError, ShapeError
from filtered_ik.estimator import compiled as est_kernels
from filtered_ik.experiments.bench import bench_inputs

pytestmark = pytest.mark.skipif(not est_kernels.usable(), reason="compiled kernels not usable here")


@pytest.mark.parametrize("name", ["filtered", "dls", "pinv"])  # the baselines of the benchmark run numpy
def test_every_controller_ticks_compiled_by_default(name):
    assert CONTROLLERS[name](load_robot("panda"), task="pose").backend == "compiled"


@pytest.mark.parametrize("task", ["position", "pose"])
def test_filtered_compiled_follows_the_numpy_path_over_a_run(task):
    """300 ticks along a moving target: Θ, the warm-started factorisation and the command stay
    equal to rounding to the numpy backend's."""
    robot = load_robot("panda")
    fast = FilteredInverseController(robot, task=task)
    slow = FilteredInverseController(robot, task=task, jit=False)
    assert fast.backend == "compiled" and slow.backend == "numpy"
    q = robot.default_q0.copy()
    fast.reset(q)
    slow.reset(q)
    T0 = robot.pose(q)
    for k in range(300):
        p = T0.translation + 0.05 * np.array([np.sin(k / 50), np.cos(k / 50) - 1, 0.0])
        target = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.001 * k])) @ T0.rotation, p) if task == "pose" else p
        v = np.zeros(fast.m)
        a, b = fast.step(q, target, v), slow.step(q, target, v)
        # scale: the command's size, at least |Θ| × the target's speed (0.05 m × 20 rad/s = 1 m/s),
        # since the first command is ~0 (the target starts at the tip and v = 0)
        scale = max(np.abs(a).max(), np.abs(b).max(), np.abs(slow.theta).max() * 1.0)
        assert_close(a, b, rtol=1e-7, scale=scale, err_msg=f"tick {k}")
        q = q + 1e-3 * a
    assert_close(fast.theta, slow.theta, rtol=1e-7)
    r_fast, r_slow = fast.report, slow.report
    assert close(r_fast.position_error, r_slow.position_error, 1e-9)
    # an angle: rounding is relative to its range, π [rad] (the error can be ~0 on a position task)
    assert close(r_fast.rotation_error, r_slow.rotation_error, 1e-7, scale=np.pi)
    assert r_fast.manipulability == pytest.approx(r_slow.manipulability, rel=1e-9)
    np.testing.assert_allclose(fast.estimator.singular_values, slow.estimator.singular_values, rtol=1e-9)
    assert_close(r_fast.position, r_slow.position, rtol=1e-12)


@pytest.mark.parametrize("name", ["dls", "pinv"])
@pytest.mark.parametrize("offset", [0.0, 1e-4, 1e-7])
def test_baselines_match_the_oracle_near_the_zebra_singularity(name, offset):
    """Zebra with the elbow stretched (q3 → 0, a singular arm) approached to 1e-7 rad: the
    one-sided Jacobi factorisation keeps the small σ accurate."""
    robot = load_robot("zebra_zero")
    q = np.array([0.3, 0.4, offset])
    ctrl = CONTROLLERS[name](robot, task="position")
    ctrl.reset(q)
    p = robot.fk(q) + np.array([0.01, 0.0, -0.01])
    v = np.array([0.001, 0.0, 0.0])
    u = ctrl.step(q, p, v)
    ref = reference_command(ctrl, q, p, None, v, None)
    assert_close(u, ref, rtol=1e-6)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_input_form_gives_the_same_command(name):
    robot = load_robot("ur5")
    q, target, R, p, v = bench_inputs(robot, "pose")
    forms = {
        "SE3": target,
        "4x4": target.homogeneous,
        "4x4 F-order": np.asfortranarray(target.homogeneous),
        "nested list": target.homogeneous.tolist(),
    }
    results = {}
    for label, t in forms.items():
        ctrl = CONTROLLERS[name](robot, task="pose")
        ctrl.reset(q)
        results[label] = ctrl.step(q, t, v)
    ctrl = CONTROLLERS[name](robot, task="pose")
    ctrl.reset(q)
    results["list q, tick()"] = ctrl.tick(q, p, R, v).u
    qs = np.zeros((robot.dof, 2))
    qs[:, 0] = q
    ctrl = CONTROLLERS[name](robot, task="pose")
    ctrl.reset(q)
    results["strided q"] = ctrl.step(qs[:, 0], target, list(v))
    for label, u in results.items():
        assert_close(u, results["SE3"], rtol=1e-12, err_msg=label)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_bad_input_still_gets_its_specific_error_and_leaves_state_alone(name):
    robot = load_robot("panda")
    q, target, _, _, v = bench_inputs(robot, "pose")
    ctrl = CONTROLLERS[name](robot, task="pose")
    ctrl.reset(q)
    before = ctrl.step(q, target, v)
    ctrl.reset(q)
    bad_R = target.homogeneous.copy()
    bad_R[:3, :3] *= 1.01
    flipped = target.homogeneous.copy()
    flipped[:3, 0] *= -1.0
    bottom = target.homogeneous.copy()
    bottom[3, 0] = 0.5
    nan_q = q.copy()
    nan_q[2] = np.nan
    cases = [
        ((q, bad_R, v), InvalidParameterError, "rotation"),
        ((q, flipped, v), InvalidParameterError, "rotation"),
        ((q, pin.SE3(target.rotation * 1.01, target.translation), v), InvalidParameterError, "rotation"),
        ((q, bottom, v), InvalidParameterError, "bottom row"),
        ((nan_q, target, v), NonFiniteError, "finite"),
        ((q, target, np.full(6, np.inf)), NonFiniteError, "finite"),
        ((q[:-1], target, v), ShapeError, "shape"),
        ((q, target, v[:3]), ShapeError, "shape"),
        ((q, np.eye(3), v), ShapeError, "4×4"),
    ]
    for args, error, words in cases:
        with pytest.raises(error, match=words):
            ctrl.step(*args)
    np.testing.assert_allclose(ctrl.step(q, target, v), before, rtol=1e-12)  # nothing was advanced


def test_position_task_bad_targets():
    robot = load_robot("zebra_zero")
    ctrl = CONTROLLERS["filtered"](robot, task="position")
    q = np.array([0.1, 1.2, -2.0])
    ctrl.reset(q)
    for bad in (np.array([0.1, np.nan, 0.2]), np.zeros(4), "abc"):
        with pytest.raises(FilteredIKError):
            ctrl.step(q, bad, np.zeros(3))
