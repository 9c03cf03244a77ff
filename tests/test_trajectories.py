"""Trajectories: analytic velocities against finite differences, waypoint files, bad input."""

import json

import numpy as np
import pinocchio as pin
import pytest
from numeric import assert_close, close

import filtered_ik as fi
from filtered_ik.errors import InvalidParameterError, TrajectoryError
from filtered_ik.trajectories.scenarios import resolve_trajectory, singular
from filtered_ik.trajectories.waypoints import Waypoints, load_waypoints

T = np.linspace(0.05, 9.7, 37)
H = 1e-5


def check_velocities(traj, times=T):
    fd = (traj.position(times + H) - traj.position(times - H)) / (2 * H)
    assert_close(traj.velocity(times), fd, rtol=1e-5)  # the central difference's accuracy
    assert traj.position(float(times[3])) == pytest.approx(traj.position(times)[3])
    if traj.has_orientation:
        Rp, Rm = traj.orientation(times + H), traj.orientation(times - H)
        w_fd = np.array([pin.log3(a @ b.T) / (2 * H) for a, b in zip(Rp, Rm, strict=True)])
        assert_close(traj.angular_velocity(times), w_fd, rtol=1e-5)
        R = traj.orientation(times)
        assert_close(np.einsum("kji,kjl->kil", R, R), np.eye(3), rtol=1e-12)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_paper_trajectories(k):
    traj = fi.paper_trajectory(k)
    check_velocities(traj)
    p0 = traj.position(0.0)
    expected = {1: [0.2286, 0.0, 0.1144], 2: [0.0, 0.0, 0.25], 3: [0.4786, 0.0, 0.1144]}[k]
    assert_close(p0, expected, rtol=1e-9)


def test_circle_geometry_and_velocity():
    c = fi.circle((0.1, 0.2, 0.3), 0.05, normal=(0, 1, 1), period=4.0)
    check_velocities(c)
    p = c.position(np.linspace(0, 4, 200))
    assert close(np.linalg.norm(p - [0.1, 0.2, 0.3], axis=1), 0.05, 1e-9)
    # in the plane to rounding of the positions' size times |normal|
    assert_close((p - [0.1, 0.2, 0.3]) @ np.array([0, 1, 1]), 0.0, rtol=1e-12, scale=np.abs(p).max() * np.sqrt(2))
    assert close(c.position(0.0), c.position(4.0), 1e-9)
    with pytest.raises(InvalidParameterError):
        fi.circle((0, 0, 0), -0.1)
    with pytest.raises(InvalidParameterError):
        fi.circle((0, 0, 0), 0.1, normal=(0, 0, 0))


def test_line_with_orientation_interpolation():
    Ra = np.eye(3)
    Rb = pin.exp3(np.array([0.3, -0.5, 0.9]))
    line = fi.Line((0, 0, 0), (0.2, -0.1, 0.05), 5.0, Ra, Rb)
    check_velocities(line, np.linspace(0.05, 6.0, 30))
    assert close(line.position(5.0), [0.2, -0.1, 0.05], 1e-9)
    assert_close(line.orientation(5.0), Rb, rtol=1e-9)
    assert np.allclose(line.velocity(7.0), 0.0)


def test_waypoints_interpolation(tmp_path):
    times = np.array([0.0, 1.0, 2.5, 4.0])
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0], [0, 0.1, 0.1]], float)
    rots = np.array([pin.exp3(np.array([0, 0, a])) for a in (0.0, 0.5, 1.0, 0.2)])
    wp = Waypoints(times, pts, rots)
    check_velocities(wp, np.linspace(0.01, 3.99, 50))
    assert_close(wp.position(times), pts, rtol=1e-12)
    assert np.allclose(wp.velocity(np.array([0.0, 4.0, 5.0])), 0.0)
    # C1 at an inner waypoint
    assert_close(wp.velocity(1.0 - 1e-9), wp.velocity(1.0 + 1e-9), rtol=1e-5)


def test_waypoint_files(tmp_path):
    csvf = tmp_path / "w.csv"
    csvf.write_text("t,x,y,z\n0,0,0,0\n1,0.1,0,0\n2,0.1,0.1,0\n")
    wp = load_waypoints(csvf)
    assert wp.duration == 2.0 and not wp.has_orientation
    js = tmp_path / "w.json"
    js.write_text(
        json.dumps(
            {
                "waypoints": [
                    {"t": 0, "p": [0, 0, 0], "quat": [0, 0, 0, 1]},
                    {"t": 2, "p": [0.1, 0, 0], "quat": [0, 0, 0.2474, 0.9689]},
                ]
            }
        )
    )
    wj = load_waypoints(js)
    assert wj.has_orientation
    check_velocities(wj, np.linspace(0.01, 1.99, 20))


@pytest.mark.parametrize(
    "name, text, needle",
    [
        ("empty.csv", "", "is empty"),
        ("header.csv", "time,a,b,c\n0,0,0,0\n1,1,1,1\n", "header must start with t,x,y,z"),
        ("one.csv", "t,x,y,z\n0,0,0,0\n", "at least 2"),
        ("order.csv", "t,x,y,z\n0,0,0,0\n2,0,0,1\n1,0,1,0\n", "strictly increasing"),
        ("nan.csv", "t,x,y,z\n0,0,0,0\n1,nan,0,0\n", "finite"),
        ("text.csv", "t,x,y,z\n0,0,0,0\n1,a,0,0\n", "not a number"),
        ("short.csv", "t,x,y,z\n0,0,0\n1,0,0,0\n", "values, header has"),
        ("bad.json", "{not json", "malformed JSON"),
        ("keys.json", '[{"time": 0, "p": [0, 0, 0]}]', 'needs "t"'),
        (
            "mixed.json",
            '[{"t": 0, "p": [0,0,0], "quat": [0,0,0,1]}, {"t": 1, "p": [0,0,1]}]',
            "every waypoint or for none",
        ),
        (
            "zero.json",
            '[{"t": 0, "p": [0,0,0], "quat": [0,0,0,0]}, {"t": 1, "p": [0,0,1], "quat": [0,0,0,1]}]',
            "non-zero",
        ),
        ("w.txt", "t,x,y,z\n", "must end in .csv or .json"),
    ],
)
def test_bad_waypoint_files(tmp_path, name, text, needle):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(TrajectoryError, match=needle):
        load_waypoints(f)


def test_missing_waypoint_file(tmp_path):
    with pytest.raises(TrajectoryError, match="not found"):
        load_waypoints(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    "name, task",
    [("zebra_zero", "position"), ("panda", "position"), ("panda", "pose"), ("ur5", "pose"), ("kinova", "pose")],
)
def test_singular_scenarios(name, task):
    robot = fi.load_robot(name)
    sc = singular(robot, task)
    check_velocities(sc.trajectory, np.linspace(0.05, 7.9, 40))
    robot.check_configuration(sc.q0)
    assert sc.description


def test_generic_trajectories_start_at_the_tip(panda):
    args = dict(task="pose", radius=0.1, period=10.0, normal=(0, 0, 1), center=None, end=None)
    for name in ("circle", "line"):
        traj, q0 = resolve_trajectory(name, panda, panda.default_q0, **args)
        assert_close(traj.position(0.0), panda.fk(q0), rtol=1e-9)
    with pytest.raises(InvalidParameterError, match="Valid: paper-1"):
        resolve_trajectory("spiral", panda, panda.default_q0, **args)


def test_singular_scenario_follows_the_arm_not_its_name(ur5):
    """A bundled URDF given by path gets the same scenario as the bundled name (the wrist)."""
    by_path = fi.load_robot(str(ur5.urdf_path), tip="tool0")
    assert by_path.name != "ur5"
    a, b = singular(ur5, "pose"), singular(by_path, "pose")
    assert "wrist" in a.description and a.description == b.description
    assert close(a.q0, b.q0, 1e-9)
    assert close(a.trajectory.position(np.linspace(0, 8, 9)), b.trajectory.position(np.linspace(0, 8, 9)), 1e-9)
