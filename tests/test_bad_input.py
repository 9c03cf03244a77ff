"""Every row of docs/bad_input.md: the wrong value, the specific error, a message naming the fix,
and nothing written. The table and this file list the same row ids (checked below)."""

import json
import math
import os
import re
import threading
from pathlib import Path

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik import errors as E  # noqa: N812 (E.Error reads well in the table)
from filtered_ik.atomic import check_distinct
from filtered_ik.plant import make_plant
from filtered_ik.sim.io import load_npz, save_csv, save_npz
from filtered_ik.trajectories.base import Trajectory, WithOrientation
from filtered_ik.trajectories.waypoints import Waypoints, load_waypoints

DOC = Path(__file__).resolve().parents[1] / "docs" / "bad_input.md"
Q0 = np.array([0.0, math.pi / 2, -math.pi])


def zebra():
    return fi.load_robot("zebra_zero")


def tiny_log():
    r = zebra()
    return fi.simulate(r, fi.DLSController(r), fi.paper_trajectory(1), Q0, 0.01)


def write(tmp, name, text):
    """An input file, under tmp/in (outputs would land in tmp itself)."""
    (tmp / "in").mkdir(exist_ok=True)
    p = tmp / "in" / name
    p.write_text(text)
    return p


TWO_LEAVES = """<robot name="fork"><link name="base"/><link name="a"/><link name="b"/>
<joint name="ja" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<joint name="jb" type="revolute"><parent link="base"/><child link="b"/><axis xyz="0 1 0"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
FLOATING = """<robot name="fl"><link name="world"/><link name="body"/>
<joint name="free" type="floating"><parent link="world"/><child link="body"/></joint></robot>"""

# id: (call(tmp_path), exception type, regex the message must match)
CASES = {
    "gamma-nonpositive": (
        lambda t: fi.FilteredInverse(3, 3, 0.0),
        E.InvalidParameterError,
        r"gamma \(Γ\) must be finite and > 0",
    ),
    "gamma-nan": (lambda t: fi.FilteredInverse(3, 3, float("nan")), E.InvalidParameterError, r"finite and > 0"),
    "gamma-not-spd": (
        lambda t: fi.FilteredInverse(2, 2, np.diag([1.0, -2.0])),
        E.InvalidParameterError,
        r"positive definite.*-2",
    ),
    "gamma-matrix-shape": (lambda t: fi.FilteredInverse(3, 4, np.eye(3)), E.ShapeError, r"must be 4×4"),
    "gamma-asymmetric": (
        lambda t: fi.FilteredInverse(2, 2, np.array([[1.0, 0.5], [0.0, 1.0]])),
        E.InvalidParameterError,
        r"\(Γ \+ Γᵀ\)/2",
    ),
    "law-unknown": (
        lambda t: fi.FilteredInverse(3, 3, law="up"),
        E.InvalidParameterError,
        r"Valid: composite, right, left",
    ),
    "integrator-unknown": (
        lambda t: fi.FilteredInverse(3, 3, integrator="rk4"),
        E.InvalidParameterError,
        r"Valid: exact, euler",
    ),
    "theta0-shape": (lambda t: fi.FilteredInverse(3, 7, theta0=np.zeros((3, 7))), E.ShapeError, r"shape \(7, 3\)"),
    "theta0-nan": (
        lambda t: fi.FilteredInverse(3, 3, theta0=np.full((3, 3), np.nan)),
        E.NonFiniteError,
        r"finite",
    ),
    "K-shape": (lambda t: fi.FilteredInverse(3, 3).update(np.eye(4), 1e-3), E.ShapeError, r"shape \(3, 3\)"),
    "K-nan": (
        lambda t: fi.FilteredInverse(3, 3).update(np.full((3, 3), np.inf), 1e-3),
        E.NonFiniteError,
        r"finite",
    ),
    "update-dt": (
        lambda t: fi.FilteredInverse(3, 3).update(np.eye(3), -1e-3),
        E.InvalidParameterError,
        r"dt must be finite and > 0",
    ),
    "euler-unstable": (
        lambda t: fi.FilteredInverse(3, 3, integrator="euler").update(np.eye(3), 1e-3),
        E.UnstableStepError,
        r"Use dt < .* or integrator='exact'",
    ),
    "controller-dt": (
        lambda t: fi.DLSController(zebra(), 0.0),
        E.InvalidParameterError,
        r"dt \(control period\) must be in \[1e-06, 1\] s",
    ),
    "controller-lam": (lambda t: fi.DLSController(zebra(), lam=-5), E.InvalidParameterError, r"lam .* > 0"),
    "dls-alpha0": (
        lambda t: fi.DLSController(zebra(), alpha0=0),
        E.InvalidParameterError,
        r"alpha0 .* > 0 \[m²\]",
    ),
    "dls-w0": (lambda t: fi.DLSController(zebra(), w0=-1), E.InvalidParameterError, r"w0 .* > 0"),
    "posture-gain": (lambda t: fi.DLSController(zebra(), posture_gain=-1), E.InvalidParameterError, r">= 0"),
    "limit-gate": (
        lambda t: fi.FilteredInverseController(fi.load_robot("ur5"), limit_gate=0.5),
        E.InvalidParameterError,
        r"limit_gate \(ρ\) .* must be >= 1 .* or 0",
    ),
    "curvature-floor": (
        lambda t: fi.FilteredInverseController(fi.load_robot("ur5"), escape=0, curvature_floor=0.25),
        E.InvalidParameterError,
        r"curvature_floor \(c_min\) reads the reach map's curvature the escape computes: it needs escape",
    ),
    "crossing-hold": (
        lambda t: fi.FilteredInverseController(fi.load_robot("ur5"), escape=0, crossing_hold=0.01),
        E.InvalidParameterError,
        r"crossing_hold \(c_max\) reads the reach map's curvature the escape computes: it needs escape",
    ),
    "fold-step": (
        lambda t: fi.FilteredInverseController(fi.load_robot("ur5"), escape=0, fold_step=0.5),
        E.InvalidParameterError,
        r"fold_step \(η\) reads the reach map's curvature the escape computes: it needs escape",
    ),
    "demand-damping": (
        lambda t: fi.limits.enforce(
            np.eye(2), np.array([2.0, 0.0]), -np.ones(2), np.ones(2), damping=1e-5, demand_damping=(math.nan, 1.05)
        ),
        E.InvalidParameterError,
        r"demand_damping must be \(mu_d, rho\): two finite numbers >= 0",
    ),
    "task-unknown": (
        lambda t: fi.DLSController(zebra(), task="wrench"),
        E.InvalidParameterError,
        r"Valid: position, pose",
    ),
    "step-q-shape": (
        lambda t: fi.DLSController(zebra()).step(np.zeros(2), np.zeros(3), np.zeros(3)),
        E.ShapeError,
        r"q must have shape \(3,\)",
    ),
    "step-target-nan": (
        lambda t: fi.DLSController(zebra()).step(Q0, [0, np.nan, 0], np.zeros(3)),
        E.NonFiniteError,
        r"p_des must be finite",
    ),
    "step-v-shape": (
        lambda t: fi.DLSController(zebra()).step(Q0, np.zeros(3), np.zeros(6)),
        E.ShapeError,
        r"v_des must have shape \(3,\)",
    ),
    "pose-not-rotation": (
        lambda t: fi.DLSController(zebra(), task="pose").step(Q0, np.diag([2.0, 2, 2, 1]), np.zeros(6)),
        E.InvalidParameterError,
        r"rotation matrix",
    ),
    "robot-unknown": (
        lambda t: fi.load_robot("robbie"),
        E.UnknownRobotError,
        r"Available: zebra_zero, panda, ur5, ur10, kinova",
    ),
    "urdf-missing": (
        lambda t: fi.load_robot(str(t / "none.urdf")),
        E.RobotModelError,
        r"not found.*existing \.urdf",
    ),
    "urdf-malformed": (
        lambda t: fi.load_robot(str(write(t, "m.urdf", "<robot><link></robot>"))),
        E.RobotModelError,
        r"malformed URDF.*Fix the XML",
    ),
    "urdf-not-robot": (
        lambda t: fi.load_robot(str(write(t, "n.urdf", "<a/>"))),
        E.RobotModelError,
        r"no <robot> element",
    ),
    "tip-unknown": (
        lambda t: fi.load_robot("panda", tip="hand"),
        E.UnknownFrameError,
        r"Valid frames: .*panda_hand",
    ),
    "tip-ambiguous": (
        lambda t: fi.load_robot(str(write(t, "f.urdf", TWO_LEAVES))),
        E.UnknownFrameError,
        r"choose the tip with tip=.*Candidate frames",
    ),
    "floating-base": (
        lambda t: fi.load_robot(str(write(t, "fl.urdf", FLOATING))),
        E.RobotModelError,
        r"floating base",
    ),
    "chainless": (
        lambda t: fi.load_robot(str(write(t, "c.urdf", TWO_LEAVES)), tip="base"),
        E.RobotModelError,
        r"no moving joint.*Choose a tip",
    ),
    "q0-length": (lambda t: fi.simulate(*_sim_args(), q0=[0.0, 1.0]), E.ShapeError, r"q0 must have shape \(3,\)"),
    "q0-limits": (
        lambda t: fi.simulate(*_sim_args(), q0=[0.0, 7.0, -1.0]),
        E.JointLimitError,
        r"shoulder_pitch = 7 not in \[-6.28319, 6.28319\].*default q0",
    ),
    "q0-nan": (lambda t: fi.simulate(*_sim_args(), q0=[0.0, np.nan, 0.0]), E.NonFiniteError, r"q0 must be finite"),
    "duration": (
        lambda t: fi.simulate(*_sim_args(), q0=Q0, duration=0.0),
        E.InvalidParameterError,
        r"duration must be finite and > 0 \[s\]",
    ),
    "controller-robot": (
        lambda t: fi.simulate(zebra(), fi.DLSController(zebra()), fi.paper_trajectory(1), Q0, 1.0),
        E.InvalidParameterError,
        r"another Robot",
    ),
    "waypoints-empty": (
        lambda t: load_waypoints(write(t, "e.csv", "")),
        E.TrajectoryError,
        r"empty: give at least 2",
    ),
    "waypoints-order": (
        lambda t: load_waypoints(write(t, "o.csv", "t,x,y,z\n0,0,0,0\n2,0,0,1\n1,0,1,0\n")),
        E.TrajectoryError,
        r"strictly increasing.*Sort the rows",
    ),
    "waypoints-json": (
        lambda t: load_waypoints(write(t, "j.json", "{oops")),
        E.TrajectoryError,
        r"malformed JSON",
    ),
    "waypoints-header": (
        lambda t: load_waypoints(write(t, "h.csv", "a,b,c,d\n0,0,0,0\n")),
        E.TrajectoryError,
        r"header must start with t,x,y,z",
    ),
    "circle-radius": (
        lambda t: fi.circle((0, 0, 0), 0.0),
        E.InvalidParameterError,
        r"radius must be finite and > 0 \[m\]",
    ),
    "output-folder-missing": (
        lambda t: save_csv(tiny_log(), t / "no" / "x.csv"),
        E.OutputError,
        r"folder .* does not exist",
    ),
    "output-is-folder": (lambda t: save_npz(tiny_log(), t), E.OutputError, r"is a folder; give a file name"),
    "output-parent-is-file": (
        lambda t: save_csv(tiny_log(), write(t, "f", "x") / "x.csv"),
        E.OutputError,
        r"does not exist",
    ),
    "log-not-npz": (lambda t: load_npz(write(t, "l.npz", "text")), E.OutputError, r"not a filtered-ik log"),
}


def chain_urdf(n, axis="0 0 1", limit='lower="-1" upper="1"', extra_fixed=0):
    """A serial chain of n revolute joints (and extra_fixed fixed joints hanging off the base)."""
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 0.1"/><axis xyz="{axis}"/><limit {limit} effort="1" velocity="1"/></joint>'
        for i in range(n)
    )
    fixed = "".join(
        f'<link name="f{i}"/><joint name="fj{i}" type="fixed"><parent link="l0"/><child link="f{i}"/></joint>'
        for i in range(extra_fixed)
    )
    return f'<robot name="chain">{links}{joints}{fixed}</robot>'


def fifo(t):
    (t / "in").mkdir(exist_ok=True)
    path = t / "in" / "pipe"
    os.mkfifo(path)
    return path


def dangling(t):
    (t / "in").mkdir(exist_ok=True)
    link = t / "in" / "link.csv"
    link.symlink_to(t / "nowhere.csv")
    return link


def npz_log(t, name, meta=None, **arrays):
    """A log .npz in tmp/in with some arrays or meta replaced."""
    log = tiny_log()
    data = {k: getattr(log, k) for k in ("t", "q", "dq", "p", "p_des", "error", "rot_error", "manipulability")}
    data |= {"position_limited": log.position_limited, "velocity_limited": log.velocity_limited}
    data |= arrays
    (t / "in").mkdir(exist_ok=True)
    path = t / "in" / name
    np.savez_compressed(
        path, **data, meta=np.array(json.dumps({**log.meta, **(meta or {})} if meta != "list" else [1]))
    )
    return path


def npy_renamed(t):
    """An .npy file renamed .npz, in tmp/in."""
    (t / "in").mkdir(exist_ok=True)
    np.save(t / "in" / "a.npy", np.zeros(3))
    return (t / "in" / "a.npy").rename(t / "in" / "a.npz")


class BadOrientation(Trajectory):
    """Position fine, orientation 2·I (not a rotation)."""

    has_orientation = True
    duration = 1.0

    def position(self, t):
        return np.tile([0.3, 0.0, 0.2], (np.size(t), 1))

    def velocity(self, t):
        return np.zeros((np.size(t), 3))

    def orientation(self, t):
        return np.broadcast_to(2 * np.eye(3), (np.size(t), 3, 3)).copy()

    def angular_velocity(self, t):
        return np.zeros((np.size(t), 3))


def concurrent_step(t):
    """Step one controller from a second thread while the first is inside step()."""
    r = zebra()
    ctrl = fi.DLSController(r)
    ctrl.reset(Q0)
    inside, release = threading.Event(), threading.Event()
    original = ctrl._inverse_and_command

    def slow(K, v):
        inside.set()
        release.wait(10)
        return original(K, v)

    ctrl._inverse_and_command = slow
    original_fast = ctrl._fast_tick  # the compiled tick, where it runs, blocks the same way

    def slow_fast(*args):
        inside.set()
        release.wait(10)
        return original_fast(*args)

    ctrl._fast_tick = slow_fast
    worker = threading.Thread(target=ctrl.step, args=(Q0, r.fk(Q0), np.zeros(3)))
    worker.start()
    inside.wait(10)
    try:
        ctrl.step(Q0, r.fk(Q0), np.zeros(3))
    finally:
        release.set()
        worker.join()


NEW_CASES = {
    # security: outputs never replace something that is not a regular file
    "output-fifo": (lambda t: save_csv(tiny_log(), fifo(t)), E.OutputError, r"FIFO \(named pipe\): refused"),
    "output-dangling-link": (
        lambda t: save_csv(tiny_log(), dangling(t)),
        E.OutputError,
        r"dangling symbolic link",
    ),
    "output-name-too-long": (lambda t: save_csv(tiny_log(), t / ("x" * 300)), E.OutputError, r"longer than 255"),
    "output-is-input": (
        lambda t: check_distinct(
            [("--html", t / "in" / ".." / "in" / "a.npz")], [("log", write(t, "a.npz", "x"))]
        ),
        E.OutputError,
        r"same file as input log",
    ),
    "output-twice": (
        lambda t: check_distinct([("--csv", t / "x.npz"), ("--npz", t / "x.npz")]),
        E.OutputError,
        r"--npz .* same file as output --csv",
    ),
    # resource exhaustion: refused before allocating
    "urdf-too-many-dof": (
        lambda t: fi.load_robot(str(write(t, "long.urdf", chain_urdf(65)))),
        E.RobotModelError,
        r"65 joints, over the limit of 64",
    ),
    "urdf-too-many-joints": (
        lambda t: fi.load_robot(str(write(t, "wide.urdf", chain_urdf(2, extra_fixed=4100)))),
        E.RobotModelError,
        r"4102 joints, over the limit of 4096",
    ),
    "urdf-too-big": (
        lambda t: fi.load_robot(str(write(t, "big.urdf", chain_urdf(2) + " " * (17 * 2**20)))),
        E.RobotModelError,
        r"over the 16 MiB limit",
    ),
    "run-memory": (
        lambda t: fi.simulate(*_sim_args(), q0=Q0, duration=10.0, max_log_bytes=10_000),
        E.ResourceLimitError,
        r"needs 1.31 MB \(10001 rows × 3 joints\), over max_log_bytes = 10000: log one tick in 132 "
        r"\(log_every=132",
    ),
    "run-steps-overflow": (
        lambda t: fi.simulate(*_sim_args(), q0=Q0, duration=1e308),
        E.InvalidParameterError,
        r"over the limit of 2e\+09: use a larger dt",
    ),
    "log-every": (
        lambda t: fi.simulate(*_sim_args(), q0=Q0, duration=0.01, log_every=0),
        E.InvalidParameterError,
        r"log_every must be an integer >= 1",
    ),
    # URDF limits that Pinocchio drops silently
    "urdf-lower-above-upper": (
        lambda t: fi.load_robot(str(write(t, "lu.urdf", chain_urdf(2, limit='lower="1" upper="-1"')))),
        E.RobotModelError,
        r"lower limit 1 > upper limit -1; swap them",
    ),
    "urdf-zero-axis": (
        lambda t: fi.load_robot(str(write(t, "za.urdf", chain_urdf(2, axis="0 0 0")))),
        E.RobotModelError,
        r"zero axis .*give its unit axis",
    ),
    "urdf-all-locked": (
        lambda t: fi.load_robot(str(write(t, "eq.urdf", chain_urdf(2, limit='lower="0.3" upper="0.3"')))),
        E.RobotModelError,
        r"lower == upper: nothing to control",
    ),
    "urdf-velocity-negative": (
        lambda t: fi.load_robot(str(write(t, "vn.urdf", chain_urdf(2).replace('velocity="1"', 'velocity="-2"')))),
        E.RobotModelError,
        r"velocity limit -2 < 0",
    ),
    # non-rotations
    "line-scaled-rotation": (
        lambda t: fi.Line((0, 0, 0), (0.1, 0, 0), 1.0, 3 * np.eye(3), np.eye(3)),
        E.InvalidParameterError,
        r"start_rotation must be a rotation matrix .*not orthonormal",
    ),
    "line-reflection": (
        lambda t: fi.Line((0, 0, 0), (0.1, 0, 0), 1.0, np.eye(3), np.diag([1.0, 1.0, -1.0])),
        E.InvalidParameterError,
        r"end_rotation .* a reflection \(det R = −1\)",
    ),
    "orientation-reflection": (
        lambda t: WithOrientation(fi.paper_trajectory(1), np.diag([-1.0, 1.0, 1.0])),
        E.InvalidParameterError,
        r"rotation must be a rotation matrix",
    ),
    "trajectory-not-rotation": (
        lambda t: fi.simulate(
            panda := fi.load_robot("panda"), fi.DLSController(panda, task="pose"), BadOrientation()
        ),
        E.InvalidParameterError,
        r"trajectory orientation\(t\) from t = 0 s\[0\] must be a rotation matrix",
    ),
    "waypoint-rotations": (
        lambda t: Waypoints([0.0, 1.0], np.zeros((2, 3)), np.array([np.eye(3), np.diag([1.0, -1.0, 1.0])])),
        E.TrajectoryError,
        r"waypoint rotations\[1\] .* reflection",
    ),
    "pose-bottom-row": (
        lambda t: fi.DLSController(zebra(), task="pose").step(
            Q0, np.vstack([np.eye(4)[:3], [5.0, 6.0, 7.0, 0.0]]), np.zeros(6)
        ),
        E.InvalidParameterError,
        r"bottom row \[0, 0, 0, 1\], got \[5.0, 6.0, 7.0, 0.0\]",
    ),
    "pose-p-quat": (
        lambda t: fi.DLSController(zebra(), task="pose").step(
            Q0, (np.zeros(3), np.array([0, 0, 0, 1.0])), np.zeros(6)
        ),
        E.ShapeError,
        r"\(p, quat\) pair.*XYZQUATToSE3",
    ),
    "waypoints-partial-quaternion": (
        lambda t: load_waypoints(write(t, "q.csv", "t,x,y,z,qx,qy\n0,0,0,0,0,0\n1,0,0,1,0,0\n")),
        E.TrajectoryError,
        r"t,x,y,z,qx,qy,qz,qw \(a full quaternion\), got t,x,y,z,qx,qy",
    ),
    "waypoints-json-deep": (
        lambda t: load_waypoints(write(t, "deep.json", "[" * 200_000 + "]" * 200_000)),
        E.TrajectoryError,
        r"nested too deeply",
    ),
    # strict numbers, bounded sizes (issue 22)
    "waypoints-csv-underscore": (
        lambda t: load_waypoints(write(t, "u.csv", "t,x,y,z\n0,0_4,0,0\n1,0,0,0\n")),
        E.TrajectoryError,
        r"'0_4' is not a number",
    ),
    "waypoints-json-bool": (
        lambda t: load_waypoints(write(t, "b.json", '[{"t": 0, "p": [true, 0, 0]}, {"t": 1, "p": [0, 0, 0]}]')),
        E.TrajectoryError,
        r"p must be a real number, got True",
    ),
    "waypoints-json-text-number": (
        lambda t: load_waypoints(write(t, "s.json", '[{"t": "1e5", "p": [0, 0, 0]}, {"t": 2e5, "p": [0, 0, 0]}]')),
        E.TrajectoryError,
        r"t must be a real number, got '1e5'",
    ),
    "waypoints-json-huge-int": (
        lambda t: load_waypoints(write(t, "i.json", '[{"t": 0, "p": [%s, 0, 0]}]' % ("9" * 400))),
        E.TrajectoryError,
        r"a number of 400 characters",
    ),
    "waypoints-csv-huge-field": (
        lambda t: load_waypoints(write(t, "f.csv", "t,x,y,z\n0," + "1" * 200_000 + ",0,0\n")),
        E.TrajectoryError,
        r"field larger than field limit",
    ),
    "api-bool-number": (
        lambda t: make_plant("kinematic", fi.load_robot("zebra_zero"), 1e-3, noise=True),
        E.InvalidParameterError,
        r"must be a number >= 0, got True \(bool\)",
    ),
    "api-complex-vector": (
        lambda t: fi.load_robot("zebra_zero").fk(np.array([0.1 + 1j, 0.0, 0.0])),
        E.InvalidParameterError,
        r"must hold real numbers, got an array of dtype complex128",
    ),
    "api-bool-array": (
        lambda t: fi.load_robot("zebra_zero").fk(np.array([True, False, True])),
        E.InvalidParameterError,
        r"must hold real numbers, got an array of dtype bool",
    ),
    "plant-latency-huge": (
        lambda t: make_plant("kinematic", fi.load_robot("zebra_zero"), 1e-3, latency=10**8),
        E.InvalidParameterError,
        r"latency must be a whole number of ticks in \[0, 1000000\]",
    ),
    "plant-dt-over-1s": (
        lambda t: make_plant("kinematic", fi.load_robot("zebra_zero"), 10.0),
        E.InvalidParameterError,
        r"dt must be in \[1e-06, 1\] s",
    ),
    # thread safety
    "concurrent-step": (
        concurrent_step,
        E.ConcurrentUseError,
        r"stepped from two threads at once; use one per thread",
    ),
    # API calls that used to end in a raw traceback
    "K-list-shape": (
        lambda t: fi.FilteredInverse(3, 3).update([[1.0, 0.0], [0.0, 1.0]], 1e-3),
        E.ShapeError,
        r"K must have shape \(3, 3\)",
    ),
    "update-dt-text": (
        lambda t: fi.FilteredInverse(3, 3).update(np.eye(3), "fast"),
        E.InvalidParameterError,
        r"dt must be a positive number, got 'fast'",
    ),
    "tip-not-a-name": (
        lambda t: fi.load_robot("zebra_zero", tip=3),
        E.UnknownFrameError,
        r"tip must be a frame name",
    ),
    "meta-not-json": (
        lambda t: fi.simulate(*_sim_args(), q0=Q0, duration=0.01, meta={"when": object()}),
        E.InvalidParameterError,
        r"meta must hold JSON-safe values",
    ),
    "trajectory-function": (
        lambda t: fi.simulate(*_sim_args()[:2], lambda time: np.zeros(3), Q0, 0.01),
        E.InvalidParameterError,
        r"trajectory must be a filtered_ik Trajectory",
    ),
    "robot-close-match": (
        lambda t: fi.load_robot("pandas"),
        E.UnknownRobotError,
        r"Did you mean 'panda'\?",
    ),
    "tip-many-frames-capped": (
        lambda t: fi.load_robot(str(write(t, "wide2.urdf", chain_urdf(2, extra_fixed=2000))), tip="f19999"),
        E.UnknownFrameError,
        r"^unknown tip frame 'f19999'\. Did you mean .{0,400}\(\d+ more\)$",
    ),
    # malformed logs
    "log-empty": (lambda t: load_npz(write(t, "e.npz", "")), E.OutputError, r"not a zip archive"),
    "log-truncated": (
        lambda t: load_npz(write(t, "tr.npz", "PK\x03\x04" + "x" * 50)),
        E.OutputError,
        r"not a filtered-ik log",
    ),
    "log-npy-renamed": (
        lambda t: load_npz(npy_renamed(t)),
        E.OutputError,
        r"not a zip archive",
    ),
    "log-meta-not-dict": (lambda t: load_npz(npz_log(t, "m.npz", "list")), E.OutputError, r"meta is a JSON list"),
    "log-dt-text": (
        lambda t: load_npz(npz_log(t, "d.npz", {"dt": "fast"})),
        E.OutputError,
        r"meta\['dt'\] must be",
    ),
    "log-dt-zero": (lambda t: load_npz(npz_log(t, "z.npz", {"dt": 0})), E.OutputError, r"number > 0 \[s\], got 0"),
    "log-q-rows": (
        lambda t: load_npz(npz_log(t, "q.npz", q=np.zeros((5, 3)))),
        E.OutputError,
        r"q has shape \(5, 3\), expected \(11, 3\)",
    ),
    "log-robot-dof": (
        lambda t: load_npz(
            npz_log(t, "p.npz", q=np.zeros((11, 7)), dq=np.zeros((11, 7)), meta={"joint_names": list("abcdefg")})
        ),
        E.OutputError,
        r"robot 'zebra_zero' \(3 joints\) but q has 7 columns",
    ),
}


def _meshed_urdf(t, mesh):
    return write(
        t,
        "arm.urdf",
        f"""<robot name="arm">
  <link name="base"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link>
  <link name="tip"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>
    <origin xyz="0 0 0.3"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>""",
    )


def _replay_of(log):
    from filtered_ik.viz.scene import frame_indices

    return frame_indices(log, 30.0, 1.0)


VIEWER_CASES = {
    # viewer: meshes only from the URDF's own folders, bounded replays (issue 10, items 3 and 7)
    "mesh-absolute-path": (
        lambda t: _drawn(_meshed_urdf(t, "/etc/hostname")),
        E.RobotModelError,
        r"outside",
    ),
    "mesh-package-traversal": (
        lambda t: _drawn(_meshed_urdf(t, "package://../../../etc/hostname")),
        E.RobotModelError,
        r"outside|\.\.",
    ),
    "replay-too-many-frames": (
        lambda t: _replay_of(_long_clock(tiny_log())),
        E.InvalidParameterError,
        r"needs .* frames; the limit is 18000",
    ),
}


def _drawn(urdf):
    from filtered_ik.viz.geometry import drawn_geometry

    return drawn_geometry(fi.load_robot(str(urdf)), "visual")


def _long_clock(log):
    log.t[-1] = 1e5  # a log claiming a 28-hour replay
    return log


CASES |= NEW_CASES | VIEWER_CASES


def _sim_args():
    r = zebra()
    return r, fi.DLSController(r), fi.paper_trajectory(1)


CLI_CASES = {
    "cli-host-not-ip": (["run", "--view", "--host", "999.1.1.1"], "is not an IP address"),
    "cli-host-empty": (["run", "--view", "--host", ""], "--host is empty"),
    "cli-view-html-is-input": (["view", "in/a.npz", "--html", "in/a.npz"], "is the same file as input log"),
    "cli-view-not-a-log": (["view", "in/a.npz", "--html", "o.html"], "is not a filtered-ik log"),
    "cli-replay-too-long": (["run", "--duration", "1000", "--html", "o.html"], "needs more than 18000 frames"),
    "cli-controller": (["run", "--controller", "magic"], "Valid: filtered, dls, pinv"),
    "cli-dt-text": (["run", "--dt", "abc"], "invalid float value"),
    "cli-q0-text": (["run", "--q0", "a,b,c"], "comma-separated numbers"),
    "cli-limits": (["run", "--limits", "maybe"], "expected on or off"),
    "cli-paper-out": (["paper", "--out", "FILE/sub"], "cannot create output folder"),
    "cli-limits-yes": (["run", "--limits", "yes"], "expected on or off, got 'yes'"),
    "cli-q0-space": (["run", "--q0", "1 2,0,0"], "comma-separated numbers"),
    "cli-center-length": (["run", "--trajectory", "circle", "--center", "-1,2"], "expected 3 comma-separated"),
    "cli-dt-subnormal": (["run", "--dt", "1e-320"], "--dt: must be a finite number in [1e-06, 1] [s]"),
    "cli-duration-huge": (["run", "--duration", "1e308"], "--duration: must be a finite number in (0, 1e+07]"),
    "cli-period-huge": (["run", "--trajectory", "circle", "--period", "1e308"], "--period: must be a finite"),
    "cli-gamma-inf": (["run", "--gamma", "inf"], "--gamma: must be a finite number"),
    "cli-bench-calls-0": (["bench", "--calls", "0"], "--calls: must be a whole number in [1,"),
    "cli-bench-repeats-0": (["bench", "--repeats", "0"], "--repeats: must be a whole number in [1,"),
    "cli-bench-calls-negative": (["bench", "--calls", "-5"], "--calls: must be a whole number in [1,"),
    "cli-log-every-0": (["run", "--log-every", "0"], "--log-every: must be a whole number in [1,"),
    "cli-plot-format": (["run", "--csv", "o.csv", "--plot", "x.out"], "unsupported format 'out'"),
    "cli-csv-is-input": (
        ["run", "--trajectory", "in/wp.csv", "--csv", "in/wp.csv"],
        "same file as input --trajectory",
    ),
    "cli-csv-npz-same": (["run", "--csv", "x.npz", "--npz", "./x.npz"], "same file as output --csv"),
    "cli-view-html-is-log": (["view", "in/a.npz", "--html", "in/../in/a.npz"], "same file as input log"),
    "cli-output-fifo": (["run", "--csv", "in/pipe"], "FIFO (named pipe): refused"),
    "cli-view-bad-log": (["view", "in/a.npz", "--html", "out.html"], "not a filtered-ik log"),
    "cli-tip-suggest": (["run", "--robot", "panda", "--tip", "panda_hnd"], "Did you mean 'panda_hand'"),
    "cli-robot-suggest": (["run", "--robot", "zebra"], "Did you mean 'zebra_zero'"),
    "cli-controllers-syntax": (["compare", "--controllers", "filtered:gamma"], "options are key=value"),
    "cli-controllers-option": (["compare", "--controllers", "filtered:gama=1"], "Did you mean 'gamma'"),
    "cli-controllers-value": (
        ["compare", "--controllers", "dls:alpha0=big"],
        "alpha0 (α₀) must be a positive number, got 'big'",
    ),
    "cli-seed-negative": (["run", "--seed", "-1", "--noise", "0.01"], "--seed: must be a whole number in [0,"),
    "cli-latency-huge": (["run", "--latency", "100000000"], "--latency: must be a whole number in [0, 1000000]"),
    "cli-latency-longer-than-run": (
        ["run", "--plant", "kinematic", "--latency", "1000"],
        "no command would reach",
    ),
    "cli-q0-underscore": (["run", "--q0", "0_4,1,1"], "comma-separated numbers"),
    "cli-dt-300-digits": (["run", "--dt", "9" * 300], "…(300 digits)"),
    "cli-csv-trailing-slash": (["run", "--csv", "newdir/"], "names a folder"),
    "cli-host-multicast": (["run", "--view", "--host", "224.0.0.1"], "multicast or broadcast"),
    "cli-benchmark-out-under-file": (
        ["benchmark", "--out", "FILE/sub", "--methods", "dls", "--scenarios", "zebra_zero:paper-2", "--no-map"],
        "is a file, not a folder",
    ),
    "cli-benchmark-second-scenario": (
        ["benchmark", "--out", "o", "--scenarios", "ur5:wrist-pass,nosuch:stretch", "--no-map"],
        "nosuch",
    ),
    "cli-scheduler-empty": (["benchmark", "--out", "o", "--scheduler", ""], "--scheduler is empty"),
}


def _files(folder):
    return sorted(p.relative_to(folder) for p in folder.rglob("*"))


@pytest.mark.parametrize("row", list(CASES))
def test_api_row(row, tmp_path):
    call, exc, pattern = CASES[row]
    with pytest.raises(exc, match=pattern) as info:
        call(tmp_path)
    assert isinstance(info.value, E.FilteredIKError)
    written = [p for p in _files(tmp_path) if p.parts[0] != "in"]
    assert written == []  # nothing written or half-written (input files live in in/)


@pytest.mark.parametrize("row", list(CLI_CASES))
def test_cli_row(row, tmp_path, capsys, monkeypatch):
    from filtered_ik.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("a file, not a folder")
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "wp.csv").write_text("t,x,y,z\n0,0.3,0,0.2\n1,0.3,0.05,0.2\n")
    (tmp_path / "in" / "a.npz").write_text("not a log")
    os.mkfifo(tmp_path / "in" / "pipe")
    before = {p: (p.stat().st_mode, p.read_bytes() if p.is_file() else b"") for p in tmp_path.rglob("*")}
    args, needle = CLI_CASES[row]
    if args[0] == "run" and "--duration" not in args:
        args = [*args, "--duration", "0.01"]
    try:
        code = main(args)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0] and len(err[0]) < 520, err
    after = {p: (p.stat().st_mode, p.read_bytes() if p.is_file() else b"") for p in tmp_path.rglob("*")}
    assert after == before  # nothing written, nothing replaced, no file type or mode changed


# Behaviour rows: what a hostile input gets when the right answer is to work (each asserts it).
def _devnull_written_through(t):
    dev = t / "null"
    os.mknod(dev, 0o666 | 0o020000, os.makedev(1, 3))  # a character device like /dev/null
    save_csv(tiny_log(), dev)
    assert os.path.exists(dev) and (os.stat(dev).st_mode & 0o170000) == 0o020000  # still a device


def _symlink_target_written(t):
    real = t / "real.csv"
    real.write_text("old")
    link = t / "link.csv"
    link.symlink_to(real)
    save_csv(tiny_log(), link)
    assert link.is_symlink() and real.read_text().startswith("t,q1")


def _mode_kept(t):
    out = t / "private.csv"
    out.write_text("old")
    out.chmod(0o600)
    save_csv(tiny_log(), out)
    assert (out.stat().st_mode & 0o777) == 0o600


def _long_name_ok(t):
    out = t / ("n" * 248 + ".csv")  # 252 bytes: valid, and the temporary name must fit too
    save_csv(tiny_log(), out)
    assert out.read_text().startswith("t,q1") and len(list(t.iterdir())) == 1


def _equal_limits_lock(t):
    text = chain_urdf(3).replace('name="j1" type="revolute"', 'name="j1" type="revolute" x="1"')
    text = text.replace(
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1"', '<axis xyz="0 0 1"/><limit lower="0.4" upper="0.4"', 2
    )
    r = fi.load_robot(str(write(t, "lock.urdf", text)))
    assert r.dof == 1 and set(r.locked_joints) == {"j0", "j1"}


def _continuous_no_warning(t):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = fi.load_robot("kinova")
        fi.simulate(r, fi.DLSController(r), fi.circle(r.fk(r.default_q0) - [0.05, 0, 0], 0.05), duration=0.01)


def _link_and_joint_same_name(t):
    text = chain_urdf(2).replace(
        '<joint name="j1"',
        '<joint name="l2" type="fixed"><parent link="l2"/><child link="tipx"/></joint>'
        '<link name="tipx"/><joint name="j1"',
    )
    r = fi.load_robot(str(write(t, "same.urdf", text)), tip="l2")
    assert r.tip == "l2" and r.model.frames[r.tip_frame_id].name == "l2"


def _numpy_scalar_meta(t):
    log = fi.simulate(*_sim_args(), q0=Q0, duration=0.01, meta={"seed": np.int64(3), "x": np.float32(0.5)})
    save_npz(log, t / "m.npz")
    assert load_npz(t / "m.npz").meta["seed"] == 3


def _list_K_accepted(t):
    theta = fi.FilteredInverse(2, 2).update([[1.0, 0.0], [0.0, 2.0]], 1e-3)
    assert theta.shape == (2, 2) and np.isfinite(theta).all()


def _log_text_escaped_in_html(t):
    from filtered_ik.viz.viewer import export_html

    log = tiny_log()
    log.meta["trajectory"] = "<img src=x onerror=alert(1)></script><script>alert(2)</script>"
    html = export_html([log], t / "r.html").read_text(encoding="utf-8")
    assert "<img src=x" not in html and "</script><script>alert(2)" not in html


BEHAVIOUR = {
    "html-log-text-escaped": _log_text_escaped_in_html,
    "devnull-written-through": _devnull_written_through,
    "symlink-target-written": _symlink_target_written,
    "mode-kept": _mode_kept,
    "long-file-name": _long_name_ok,
    "urdf-equal-limits-lock": _equal_limits_lock,
    "continuous-no-warning": _continuous_no_warning,
    "tip-link-and-joint": _link_and_joint_same_name,
    "meta-numpy-scalar": _numpy_scalar_meta,
    "K-list": _list_K_accepted,
}


@pytest.mark.parametrize("row", list(BEHAVIOUR))
def test_behaviour_row(row, tmp_path):
    BEHAVIOUR[row](tmp_path)


def test_doc_table_lists_exactly_these_rows():
    ids = re.findall(r"^\| `([A-Za-z0-9-]+)` \|", DOC.read_text(encoding="utf-8"), re.M)
    assert len(ids) >= 30
    assert sorted(ids) == sorted([*CASES, *CLI_CASES, *BEHAVIOUR])
