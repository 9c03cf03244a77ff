"""URDF loading: what Pinocchio or urdfdom would accept silently, crash on, or print over our
error, and what a first-day user is told about the chain they got."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import filtered_ik as fi
from filtered_ik.errors import ChainWarning, RobotModelError, SingularStartWarning

FUZZ = settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])

LIM = 'lower="{lo}" upper="{hi}" velocity="1" effort="1"'


def arm(lo="-3", hi="3", inertial="", extra="", tool_joint="tool_fixed", tool="tool", finger="") -> str:
    """A 3-DoF arm (base yaw, shoulder, elbow) with a 0.25 m tool offset; well-conditioned."""
    lim = LIM.format(lo=lo, hi=hi)
    return f"""<robot name="arm">
  <link name="base"/><link name="l1">{inertial}</link><link name="l2"/><link name="l3"/>
  <link name="{tool}"/>{finger}
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit {lim}/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit {lim}/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit {lim}/></joint>
  <joint name="{tool_joint}" type="fixed"><parent link="l3"/><child link="{tool}"/><origin xyz="0.25 0 0"/></joint>
  {extra}
</robot>"""


def load(tmp_path, text, **kw):
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return fi.load_robot(str(path), **kw)


@pytest.mark.parametrize(
    "inertial",
    [
        '<inertial><mass value="nan"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>',
        '<inertial><mass value="1"/><inertia ixx="nan" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>',
        '<inertial><origin xyz="inf 0 0"/><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" '
        'izz="1"/></inertial>',
    ],
    ids=["mass", "inertia", "origin"],
)
def test_nan_inertials_are_refused(tmp_path, inertial):
    with pytest.raises(RobotModelError, match="not a finite number"):
        load(tmp_path, arm(inertial=inertial))


def test_an_element_urdfdom_drops_is_refused_and_its_message_is_ours(tmp_path, capfd):
    bad = '<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="x"/></inertial>'
    with pytest.raises(RobotModelError) as info:
        load(tmp_path, arm(inertial=bad))
    assert "\n" not in str(info.value)
    assert capfd.readouterr().err == ""  # urdfdom's multi-line complaint does not precede our error


def test_urdfdom_parse_errors_come_after_ours_on_one_line(tmp_path, capfd):
    text = arm(extra='<joint name="x" type="fixed"><parent link="l3"/><child link="nolink"/></joint>')
    with pytest.raises(RobotModelError, match=r"urdfdom: .*nolink") as info:
        load(tmp_path, text, tip="tool")
    assert str(info.value).startswith("Pinocchio cannot build") and "\n" not in str(info.value)
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("big", ["1e308", "1.7976931348623157e308", "3.4e38", "1e16"])
def test_huge_limits_mean_unlimited(tmp_path, big):
    robot = load(tmp_path, arm(lo=f"-{big}", hi=big))
    assert np.all(np.isinf(robot.lower)) and np.all(np.isinf(robot.upper))
    assert np.isfinite(robot.default_q0).all() and robot.sigma_min(robot.default_q0) > 1e-3


def test_a_locked_joint_named_like_a_link_is_locked_by_id(tmp_path):
    """anymal_c / b1-z1: a joint to lock shares its name with a link (Pinocchio raised
    'Several frames match the filter')."""
    finger = '<link name="finger"/>'
    extra = (
        '<joint name="tool" type="prismatic"><parent link="l3"/><child link="finger"/>'
        '<axis xyz="0 1 0"/><limit lower="0" upper="0.04" velocity="1" effort="1"/></joint>'
    )
    robot = load(tmp_path, arm(finger=finger, extra=extra), tip="tool")
    assert robot.dof == 3 and robot.locked_joints == ("tool",) and robot.joint_names == ("j1", "j2", "j3")
    assert np.isfinite(robot.fk(robot.default_q0)).all()
    from filtered_ik.viz.geometry import drawn_geometry

    drawn_geometry(robot)  # the drawing's own reduction of the full model works too


def test_an_automatic_tip_through_a_gripper_joint_is_warned_with_the_fix(tmp_path):
    text = arm(
        finger='<link name="jaw"/>',
        extra='<joint name="gripper_joint" type="revolute"><parent link="tool"/><child link="jaw"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>',
    )
    with pytest.warns(ChainWarning, match=r"gripper_joint.*tip='tool'") as rec:
        robot = load(tmp_path, text)
    assert robot.tip == "jaw" and robot.tip_chosen and robot.dof == 4
    assert "j1, j2, j3, gripper_joint" in str(rec[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ChainWarning)
        assert load(tmp_path, text, tip="tool").dof == 3  # the fix it names works, silently


def planar_3r() -> str:
    rows = []
    for i, x in enumerate((0.0, 0.3, 0.3), start=1):
        rows.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" velocity="1" effort="1"/></joint>'
        )
    rows.append(
        '<joint name="t" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>'
    )
    links = "".join(f'<link name="l{i}"/>' for i in range(4)) + '<link name="tip"/>'
    return f'<robot name="planar">{links}{"".join(rows)}</robot>'


def test_a_chain_singular_everywhere_is_warned_at_load_and_not_sent_back_to_its_start(tmp_path):
    with pytest.warns(ChainWarning, match="singular for the position task at every"):
        robot = load(tmp_path, planar_3r())
    with pytest.warns(SingularStartWarning) as rec:
        robot.check_start(robot.default_q0, "position")
    text = str(rec[0].message)
    assert "default start pose is singular for this task too" in text and "Start elsewhere" not in text


def test_the_start_advice_names_the_default_when_it_is_better(tmp_path):
    robot = load(tmp_path, arm())
    q = np.zeros(3)  # stretched straight up the z axis... at q = 0 the arm points along x: elbow 0
    q[2] = 0.0
    with pytest.warns(SingularStartWarning, match="Start elsewhere, e.g. robot.default_q0"):
        robot.check_start(q, "position")


@pytest.fixture(scope="module")
def panda():
    return fi.load_robot("panda")


@FUZZ
@given(st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7))
def test_the_reach_bound_contains_every_configuration(panda, q):
    centre, radius = panda.reach_bound()
    assert np.linalg.norm(panda.fk(np.array(q)) - centre) <= radius * (1 + 1e-12)


def test_robot_pose_is_an_se3(panda):
    T = panda.pose(panda.default_q0)
    assert isinstance(T, pin.SE3) and "SE3" in (type(panda).pose.__doc__ or "")
