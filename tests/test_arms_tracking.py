"""Every controller on real arms: circles tracked, singular trajectories survived.

Measured at dt = 1 ms, 10 s circle of radius 0.1 m starting at the tip (steady state: t ≥ 2 s):
  panda position: peak ‖e‖ 5.8e-6 m (all three controllers)
  panda pose:     peak ‖e‖ 5.1e-6 m, rotation error ≤ 1.7e-6 rad
  ur5 pose:       peak ‖e‖ 5.4e-6 m
Singular trajectories, peak joint speed filtered / DLS / pinv [rad/s]:
  panda position (stretch): 87 / 1067 / 2840
  panda pose (stretch):     179 / 719 / 11372
  ur5 pose (wrist):         5.1 / 6.1 / 282
"""

import pytest

import filtered_ik as fi
from filtered_ik.trajectories.scenarios import resolve_trajectory

pytestmark = pytest.mark.slow  # full tracking runs on every arm

CIRCLE = dict(radius=0.1, period=10.0, normal=(0, 0, 1), center=None, end=None)


def _run(robot, cls, task, name, **kwargs):
    traj, q0 = resolve_trajectory(name, robot, robot.default_q0, task=task, **CIRCLE)
    return fi.simulate(robot, cls(robot, 1e-3, task=task, **kwargs), traj, q0)


@pytest.mark.parametrize("cls", [fi.FilteredInverseController, fi.DLSController, fi.PseudoInverseController])
@pytest.mark.parametrize("arm, task", [("panda", "position"), ("panda", "pose"), ("ur5", "pose")])
def test_circle_tracked(arm, task, cls):
    robot = fi.load_robot(arm)
    log = _run(robot, cls, task, "circle")
    s = log.summary()
    assert s.peak_error < 5e-5  # measured ≈ 5e-6 m
    assert not s.lost
    if task == "pose":
        assert log.rot_error[log.t >= 2.0].max() < 1e-4
    assert s.peak_joint_speed < 1.0


@pytest.mark.parametrize("arm, task", [("panda", "position"), ("panda", "pose"), ("ur5", "pose")])
def test_filtered_bounded_where_pinv_is_not(arm, task):
    robot = fi.load_robot(arm)
    # the unconstrained laws at the paper's Γ (real-arm defaults bound both: test_real_arm_defaults.py)
    f = _run(robot, fi.FilteredInverseController, task, "singular", gamma=1.5e5, limits=[]).summary()
    p = _run(robot, fi.PseudoInverseController, task, "singular", limits=[]).summary()
    assert f.min_manipulability < 5e-4  # deep in the singular neighbourhood (w₀ = 1e-3)
    assert f.peak_joint_speed < 250.0
    assert p.peak_joint_speed > 10 * f.peak_joint_speed
    assert f.final_error < 1e-4  # and tracking recovers afterwards
