"""End to end, in real headless Chromium: for every bundled arm and a hand-written meshed URDF,
a 3-run HTML replay loaded 4 times puts every drawn link where Pinocchio's forward kinematics
of the log puts it (within 1 mm), read from the page's own three.js scene graph."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from browser import Y_UP, Browser, browser
from numeric import close

import filtered_ik as fi
from filtered_ik.viz.export import export_html
from filtered_ik.viz.geometry import drawn_geometry
from filtered_ik.viz.scene import frame_indices, run_offsets

pytestmark = pytest.mark.slow  # drives Chromium

ARMS = [
    "zebra_zero",
    "panda",
    "ur5",
    "ur10",
    "kinova",
    str(Path(__file__).parent / "data" / "meshed_arm" / "meshed_arm.urdf"),
]
DURATION = 0.6  # s: short runs, the arm still moves (start transient)
PROBE_T = 0.4  # s, a frame time at 30 frames/s (12/30)
LOADS = 4


@pytest.fixture(scope="module")
def chromium():
    with Browser(width=320, height=240) as b:  # small: software WebGL renders every frame
        yield b


def _three_runs(robot):
    traj = fi.circle(robot.fk(robot.default_q0), 0.05, period=2.0)
    q0 = robot.default_q0 + 0.05  # start off the path: every joint moves in the transient
    return [
        fi.simulate(robot, c, traj, q0, DURATION)
        for c in (fi.FilteredInverseController(robot), fi.DLSController(robot), fi.PseudoInverseController(robot))
    ]


def _expected_poses(robot, logs, t):
    """World pose of every drawn geometry object per run at sim time t, from the robot's own
    Pinocchio model (joint placements oMi ∘ geometry placement), plus the run's offset."""
    drawn = drawn_geometry(robot)
    offsets = run_offsets(logs)
    data = robot.model.createData()
    out = {}
    for i, log in enumerate(logs):
        k = int(frame_indices(log, 30.0, 1.0)[round(t * 30)])
        pin.forwardKinematics(robot.model, data, robot.to_pinocchio(log.q[k]))
        for obj, name in zip(drawn.geom_model.geometryObjects, drawn.names, strict=True):
            joint = robot.model.getJointId(drawn.model.names[obj.parentJoint])
            M = (data.oMi[joint] * obj.placement).homogeneous
            M[:3, 3] += offsets[i]
            out[f"run{i}/robot/{drawn.group}/{name}"] = M
    return out


@browser
@pytest.mark.parametrize("arm", ARMS, ids=lambda a: Path(a).stem)
def test_every_link_where_pinocchio_puts_it(arm, chromium, tmp_path):
    robot = fi.load_robot(arm)
    logs = _three_runs(robot)
    moved = np.abs(logs[0].q[int(PROBE_T / 1e-3)] - logs[0].q[0]).max()
    assert moved > 1e-3  # the probe time is not the start pose
    html = export_html(logs, tmp_path / "replay.html")
    expected = _expected_poses(robot, logs, PROBE_T)
    probe_points = np.array([[0, 0, 0, 1], [0.1, 0, 0, 1], [0, 0.1, 0, 1], [0, 0, 0.1, 1.0]]).T
    for load in range(LOADS):
        chromium.load(html)
        state = chromium.seek(PROBE_T)
        assert close(state["time"], PROBE_T, 1e-9)
        seen = chromium.node_poses()
        assert set(seen) == set(expected), f"load {load}: nodes differ"
        worst = 0.0
        for name, M in expected.items():
            world = np.linalg.inv(Y_UP) @ seen[name]  # y-up page frame → z-up world
            worst = max(worst, float(np.abs(world @ probe_points - M @ probe_points).max()))
        assert worst < 1e-3, f"load {load}: a link is {worst * 1e3:.2f} mm off"
