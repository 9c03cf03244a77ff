"""Well-conditioned default start poses, the singular-start warning, task-size checks, <mimic>."""

import warnings

import numpy as np
import pytest
from numeric import close

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.errors import (
    FilteredIKWarning,
    JointLimitError,
    RobotModelError,
    SingularStartWarning,
    TaskDimensionWarning,
)
from filtered_ik.experiments.paper import run_method
from filtered_ik.robot.bundled import example_robot_data_share
from filtered_ik.robot.model import SINGULAR_START_THRESHOLD

ERD = example_robot_data_share() / "example-robot-data" / "robots"

# URDF chains whose zero pose is exactly singular (σ_min = 0 there), with their tips
SINGULAR_AT_ZERO = [
    ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    ("xarm_description/urdf/xarm7.urdf", None),
    ("pr2_description/urdf/pr2.urdf", "r_gripper_tool_frame"),
]


def _sigma_min_fd(robot, q, rows):
    """σ_min of the tip Jacobian by central finite differences of the pose (an oracle)."""
    h = 1e-6
    cols = []
    for e in np.eye(robot.dof):
        a, b = robot.pose(q + h * e), robot.pose(q - h * e)
        lin = (a.translation - b.translation) / (2 * h)
        ang = fi_log3(a.rotation @ b.rotation.T) / (2 * h)
        cols.append(np.r_[lin, ang][:rows])
    return np.linalg.svd(np.column_stack(cols), compute_uv=False).min()


def fi_log3(R):
    import pinocchio as pin

    return pin.log3(R)


@pytest.mark.parametrize("name", list(fi.BUNDLED_ARMS))
def test_bundled_default_poses_are_well_conditioned(name):
    robot = fi.load_robot(name)
    rows = 6 if robot.dof >= 6 else 3  # the 3-DoF Zebra: position Jacobian
    assert _sigma_min_fd(robot, robot.default_q0, rows) >= 1e-2
    assert robot.sigma_min(robot.default_q0) == pytest.approx(
        _sigma_min_fd(robot, robot.default_q0, rows), rel=1e-5
    )
    robot.check_configuration(robot.default_q0)  # inside the limits


def test_zebra_keeps_the_papers_start():
    zebra = fi.load_robot("zebra_zero")
    assert close(zebra.default_q0, [0.0, np.pi / 2, -np.pi], 1e-9)
    assert zebra.sigma_min(zebra.default_q0, "position") == pytest.approx(0.1849, rel=5e-4)  # a 4-digit figure


@pytest.mark.parametrize(("urdf", "tip"), SINGULAR_AT_ZERO)
def test_urdf_default_start_is_inside_limits_and_well_conditioned(urdf, tip):
    robot = fi.load_robot(ERD / urdf, tip=tip)
    zero = np.clip(np.zeros(robot.dof), robot.lower, robot.upper)
    assert robot.sigma_min(zero) < 1e-6  # the old default (zero) was singular
    q0 = robot.default_q0
    robot.check_configuration(q0)
    span = np.where(np.isfinite(robot.upper - robot.lower), robot.upper - robot.lower, np.inf)
    finite = np.isfinite(span)
    assert np.all(np.minimum(q0 - robot.lower, robot.upper - q0)[finite] >= 0.25 * span[finite] * (1 - 1e-9))
    assert _sigma_min_fd(robot, q0, 6) >= 1e-2
    again = fi.load_robot(ERD / urdf, tip=tip)
    assert np.array_equal(again.default_q0, q0)  # deterministic


def test_load_robot_takes_a_start_pose(panda):
    q0 = panda.default_q0 + 0.1
    assert np.array_equal(fi.load_robot("panda", q0=q0).default_q0, q0)
    assert np.array_equal(
        fi.load_robot(ERD / SINGULAR_AT_ZERO[1][0], tip="tool0", q0=[0.1] * 6).default_q0, [0.1] * 6
    )
    with pytest.raises(JointLimitError, match="panda_joint4"):
        fi.load_robot("panda", q0=np.zeros(7))  # joint 4 upper limit < 0


def test_singular_start_warns_once_with_the_reason(ur5):
    hold = fi.Harmonic(ur5.fk(np.zeros(6)))
    with pytest.warns(SingularStartWarning, match=r"σ_min of the Jacobian = .* < 0.001"):
        fi.simulate(ur5, fi.FilteredInverseController(ur5, task="pose"), hold, np.zeros(6), 0.01)
    assert issubclass(SingularStartWarning, FilteredIKWarning)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FilteredIKWarning)
        fi.simulate(
            ur5, fi.FilteredInverseController(ur5, task="pose"), fi.Harmonic(ur5.fk(ur5.default_q0)), None, 0.01
        )
    assert ur5.sigma_min(ur5.default_q0, "pose") > 100 * SINGULAR_START_THRESHOLD


def test_cli_prints_the_warning_as_one_line(capsys):
    code = main(["run", "--robot", "ur5", "--task", "pose", "--duration", "0.01", "--q0", "0,0,0,0,0,0"])
    assert code == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(err) == 1 and err[0].startswith("filtered-ik: warning: ur5: the start pose is at or near")


@pytest.mark.slow
def test_paper_runs_stay_inside_the_zebra_limits():
    zebra = fi.load_robot("zebra_zero")
    log = run_method(2, "filtered")  # trajectory II takes shoulder_pitch to 3.94 rad
    assert log.q[:, 1].max() > 3.9
    assert np.all(log.q >= zebra.lower + 1.9) and np.all(log.q <= zebra.upper - 1.9)


# -- task size ---------------------------------------------------------------------------------


def _planar_2r(tmp_path):
    path = tmp_path / "planar2r.urdf"
    path.write_text("""<robot name="planar2r">
      <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="5"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="5"/></joint>
      <joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
    </robot>""")
    return path


def test_task_larger_than_the_arm_warns(tmp_path, zebra, panda):
    with pytest.warns(TaskDimensionWarning, match=r"3 joints but the pose task has 6 dimensions"):
        fi.FilteredInverseController(zebra, task="pose")
    arm = fi.load_robot(_planar_2r(tmp_path))
    with pytest.warns(TaskDimensionWarning, match=r"2 joints but the position task has 3"):
        fi.DLSController(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FilteredIKWarning)
        fi.FilteredInverseController(panda, task="pose")
        fi.FilteredInverseController(zebra, task="position")


@pytest.mark.slow
def test_dls_is_not_damped_forever_when_m_exceeds_n(tmp_path):
    arm = fi.load_robot(_planar_2r(tmp_path), q0=[0.3, 1.2])
    centre = arm.fk([0.3, 1.2]) + np.array([0.05, 0.0, 0.0])
    path = fi.circle(centre, 0.05, period=5.0, start_angle=np.pi)  # in the arm's plane, reachable
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TaskDimensionWarning)
        logs = {
            cls.name: fi.simulate(arm, cls(arm, 1e-3), path, None, 10.0)
            for cls in (fi.DLSController, fi.PseudoInverseController)
        }
    assert logs["pinv"].summary().peak_error < 1e-4
    assert logs["dls"].summary().peak_error < 2 * logs["pinv"].summary().peak_error + 1e-5  # was 2.1e-2 m


# -- mimic joints ------------------------------------------------------------------------------


def _mimic_urdf(tmp_path, on_chain):
    mimic = '<mimic joint="j1" multiplier="1.0"/>'
    path = tmp_path / "mimic.urdf"
    path.write_text(f"""<robot name="mimic">
      <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/><link name="finger"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="5"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="5"/>
        {mimic if on_chain else ""}</joint>
      <joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
      <joint name="jf" type="revolute"><parent link="l1"/><child link="finger"/>
        <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="5"/>
        {"" if on_chain else mimic}</joint>
    </robot>""")
    return path


def test_mimic_joint_on_the_chain_is_refused(tmp_path):
    with pytest.raises(RobotModelError, match=r"joint 'j2' on the chain to 'tip' mimics 'j1'"):
        fi.load_robot(_mimic_urdf(tmp_path, on_chain=True), tip="tip")


def test_mimic_joint_off_the_chain_is_locked(tmp_path):
    arm = fi.load_robot(_mimic_urdf(tmp_path, on_chain=False), tip="tip")
    assert arm.joint_names == ("j1", "j2") and arm.locked_joints == ("jf",)
