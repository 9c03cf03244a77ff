"""Benchmark scenarios: ids, the singular configurations they use, trajectories, reachability oracle."""

import math

import numpy as np
import pytest
from numeric import assert_close

from filtered_ik.errors import InvalidParameterError
from filtered_ik.experiments.benchmark import scenarios as bs


def test_ur5_singular_configurations_are_singular(ur5):
    for q in (bs.UR5_SHOULDER, (0.0, -math.pi / 2, 0.0, -math.pi / 2, -math.pi / 2, 0.0)):
        s = np.linalg.svd(ur5.jacobian(np.array(q), "pose"), compute_uv=False)
        assert s[-1] < 1e-9 * s[0]


def test_pass_goes_through_the_singular_pose_at_a_quarter_period():
    sc = bs.build("ur5:wrist-pass", None, (("period", 2.0), ("cycles", 0.5)))
    q_s = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0, 0.0])
    T_s = sc.robot.pose(q_s)
    assert_close(sc.trajectory.position(0.5), T_s.translation, rtol=1e-9)
    assert_close(sc.trajectory.orientation(0.5), T_s.rotation, rtol=1e-9)
    # starts where the arm is: no start-up transient
    assert_close(sc.robot.pose(sc.q0).translation, sc.trajectory.position(0.0), rtol=1e-6)
    assert sc.duration == 1.0 and sc.oracle_reachable.all()


def test_there_and_back_velocity_is_the_derivative_of_position():
    R = np.eye(3)
    Rb = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    tr = bs.ThereAndBack(np.zeros(3), R, np.array([0.1, 0.0, 0.2]), Rb, 0.2, 0.5, 0.3)
    t = np.linspace(0.0, tr.duration, 401)
    h = 1e-6
    assert_close(tr.velocity(t), (tr.position(t + h) - tr.position(t - h)) / (2 * h), rtol=1e-6)
    assert_close(tr.orientation(0.2 + 0.5 + 0.1), Rb, rtol=1e-9)
    # back at the start to rounding of the excursion's size, 0.2 m
    assert_close(tr.position(tr.duration), np.zeros(3), rtol=1e-12, scale=0.2)


def test_out_of_reach_has_an_unreachable_window_and_is_reachable_at_both_ends():
    sc = bs.build("zebra_zero:out-of-reach", None, (("hold", 0.1), ("move", 0.4), ("stay", 0.3)))
    ok = sc.oracle_reachable
    assert ok[0] and ok[-1] and not ok.all()
    far = sc.trajectory.position(0.5 + 0.15)  # during the stay, the target is beyond the reach
    assert not sc.reachable(np.array([0.65]))[0]
    assert np.linalg.norm(far - sc.robot.fk(sc.q0)) > 0.1


@pytest.mark.parametrize(
    "sid", ["ur5", "ur5:", ":stretch", "ur5:nope", "panda:wrist-pass", "zebra_zero:stretch", "ur10:shoulder-pass"]
)
def test_bad_ids_are_refused(sid):
    with pytest.raises(InvalidParameterError):
        bs.build(sid)
