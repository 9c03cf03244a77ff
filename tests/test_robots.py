"""Every bundled arm against an independent oracle (yourdfpy), finite differences, loading errors."""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from numeric import assert_close, close

import filtered_ik as fi
from filtered_ik.errors import (
    FilteredIKError,
    JointLimitError,
    RobotModelError,
    ShapeError,
    UnknownFrameError,
    UnknownRobotError,
)
from filtered_ik.robot.bundled import BUNDLED_ARMS, bundled_urdf_path

ARMS = list(BUNDLED_ARMS)


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    return fi.load_robot(request.param)


def test_fk_matches_yourdfpy(arm):
    urdf = yourdfpy.URDF.load(
        str(arm.urdf_path),
        build_scene_graph=True,
        load_meshes=False,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    for _ in range(50):
        q = rng.uniform(lo, hi)
        cfg = dict.fromkeys(urdf.actuated_joint_names, 0.0)
        cfg.update(zip(arm.joint_names, q, strict=True))
        urdf.update_cfg(cfg)
        T = urdf.get_transform(frame_to=arm.tip, frame_from=urdf.base_link)
        P = arm.pose(q)
        assert_close(P.translation, T[:3, 3], rtol=1e-9)
        assert_close(P.rotation, T[:3, :3], rtol=1e-9)


def test_pose_jacobian_matches_finite_differences(arm):
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(10):
        q = arm.default_q0 + rng.uniform(-0.5, 0.5, arm.dof)
        J = arm.jacobian(q, "pose")
        P = arm.pose(q)
        for i in range(arm.dof):
            dq = np.zeros(arm.dof)
            dq[i] = h
            Pp, Pm = arm.pose(q + dq), arm.pose(q - dq)
            # a column can vanish: the central difference's error is relative to the Jacobian's size
            fd = (Pp.translation - Pm.translation) / (2 * h)
            assert_close(J[:3, i], fd, rtol=1e-7, scale=np.abs(J).max())
            w = pin.log3(Pp.rotation @ Pm.rotation.T) / (2 * h)  # world angular velocity
            assert_close(J[3:, i], w, rtol=1e-7, scale=np.abs(J).max())
        assert close(arm.jacobian(q), J[:3], 1e-9)
        assert P.translation == pytest.approx(arm.fk(q))


def test_default_q0_inside_limits_and_regular(arm):
    q0 = arm.default_q0
    arm.check_configuration(q0)  # raises if outside
    task = "position" if arm.dof < 6 else "pose"
    s = np.linalg.svd(arm.jacobian(q0, task), compute_uv=False)
    assert s.min() > 0.05


def test_chain_reduction_on_panda(panda):
    assert panda.dof == 7 and panda.tip == "panda_hand_tcp"
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.upper[3] < 0  # joint 4: q = 0 is outside the Panda's limits
    with pytest.raises(JointLimitError, match="panda_joint4"):
        panda.check_configuration(np.zeros(7))


def test_continuous_joints_on_kinova():
    k = fi.load_robot("kinova")
    kinds = [j.kind for j in k.joints]
    assert kinds.count("continuous") == 3
    assert np.isinf(k.lower[k.continuous]).all()
    q = k.default_q0.copy()
    q[0] += 2 * np.pi  # a full turn of a continuous joint changes nothing
    assert_close(k.fk(q), k.fk(k.default_q0), rtol=1e-9)


@pytest.mark.slow
def test_tip_override_and_urdf_path_with_package_meshes(tmp_path):
    path = bundled_urdf_path(BUNDLED_ARMS["panda"])
    r = fi.load_robot(str(path), tip="panda_link8")
    assert r.dof == 7 and r.tip == "panda_link8"
    from filtered_ik.viz.geometry import drawn_geometry

    # package://example-robot-data/... resolved by the bounded walk up from the URDF (no
    # guessed package_dirs any more: those reached '/', see docs/threat-model.md)
    assert r.package_dirs == () and len(drawn_geometry(r, "visual").names) > 5


def test_unknown_robot_lists_available():
    with pytest.raises(UnknownRobotError, match="Available: zebra_zero, panda"):
        fi.load_robot("robbie")


def test_missing_urdf():
    with pytest.raises(RobotModelError, match="not found"):
        fi.load_robot("/nonexistent/arm.urdf")


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotModelError, match="malformed URDF"):
        fi.load_robot(str(bad))
    notxml = tmp_path / "notes.urdf"
    notxml.write_text("just some text")
    with pytest.raises(RobotModelError, match="no <robot> element"):
        fi.load_robot(str(notxml))


def _two_leaf_urdf(tmp_path):
    text = """<robot name="fork">
      <link name="base"/><link name="a"/><link name="b"/>
      <joint name="ja" type="revolute"><parent link="base"/><child link="a"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="jb" type="revolute"><parent link="base"/><child link="b"/>
        <origin xyz="0.1 0 0"/><axis xyz="0 1 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"""
    path = tmp_path / "fork.urdf"
    path.write_text(text)
    return path


def test_ambiguous_or_unknown_tip_lists_candidates(tmp_path):
    path = _two_leaf_urdf(tmp_path)
    with pytest.raises(UnknownFrameError, match=r"2 leaf links.*Candidate frames: base, a, b"):
        fi.load_robot(str(path))
    r = fi.load_robot(str(path), tip="b")
    assert r.joint_names == ("jb",) and r.locked_joints == ("ja",)
    with pytest.raises(UnknownFrameError, match="Valid frames: base, a, b"):
        fi.load_robot(str(path), tip="c")


def test_chainless_and_floating_models(tmp_path):
    path = _two_leaf_urdf(tmp_path)
    with pytest.raises(RobotModelError, match="no moving joint"):
        fi.load_robot(str(path), tip="base")
    floating = tmp_path / "floating.urdf"
    floating.write_text("""<robot name="fl"><link name="world"/><link name="body"/>
      <joint name="free" type="floating"><parent link="world"/><child link="body"/></joint>
    </robot>""")
    with pytest.raises(RobotModelError, match="floating base"):
        fi.load_robot(str(floating))


def test_configuration_checks(zebra):
    with pytest.raises(ShapeError, match=r"shape \(3,\)"):
        zebra.check_configuration([0.0, 1.0])
    with pytest.raises(FilteredIKError, match="finite"):
        zebra.check_configuration([0.0, np.nan, 1.0])
    with pytest.raises(JointLimitError, match=r"elbow = 7 not in \[-6.28319, 6.28319\]"):
        zebra.check_configuration([0.0, 1.0, 7.0])
