"""Chatter and effort metrics (filtered_ik.sim.metrics), in Summary, the CLI, CSV and NPZ."""

import numpy as np
import pytest
from numeric import assert_close, close

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.sim import metrics


def test_acceleration_flips_and_change_on_a_known_signal():
    dt = 1e-3
    t = np.arange(1000) * dt
    dq = np.column_stack([np.where(np.arange(1000) % 2, 1.0, -1.0), 0.5 * t, np.zeros(1000)])
    acc = metrics.joint_acceleration(dq, dt)
    assert np.all(acc[0] == 0.0)
    assert close(np.abs(acc[1:, 0]), 2.0 / dt, 1e-9) and close(acc[1:, 1], 0.5, 1e-9)
    assert list(metrics.sign_flips(dq)) == [999, 0, 0]
    assert metrics.sign_flip_rate(dq, dt) == pytest.approx(999 / 1.0)
    assert metrics.mean_command_change(dq) == pytest.approx(2.0)


def test_flips_ignore_a_joint_idling_near_zero():
    dq = np.array([[1.0], [1e-9], [-1e-9], [1e-9], [1.0], [-1.0]])
    assert list(metrics.sign_flips(dq)) == [1]


def test_margins():
    q = np.array([[0.0, 0.5], [0.9, -1.2]])
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert close(metrics.position_margin(q, lower, upper), [0.5, -0.2], 1e-9)
    dq = np.array([[0.5, -2.5], [0.1, 0.1]])
    assert close(metrics.velocity_margin(dq, np.array([2.0, 2.0])), [-0.5, 1.9], 1e-9)


def test_summary_cli_csv_and_npz_carry_them(tmp_path, zebra, capsys):
    log = fi.simulate(zebra, fi.DLSController(zebra), fi.paper_trajectory(2), None, 1.0)
    s = log.summary()
    assert s.peak_joint_acceleration == pytest.approx(np.abs(np.diff(log.dq, axis=0)).max() / 1e-3)
    assert s.min_position_margin == pytest.approx(np.min(np.minimum(log.q - zebra.lower, zebra.upper - log.q)))
    assert s.min_velocity_margin == pytest.approx(np.min(zebra.velocity_limit - np.abs(log.dq)))
    assert s.sign_flip_rate >= 0.0 and s.mean_command_change > 0.0
    csv, npz = tmp_path / "a.csv", tmp_path / "a.npz"
    assert main(["run", "--duration", "0.5", "--csv", str(csv), "--npz", str(npz)]) == 0
    out = capsys.readouterr().out
    for label in ("peak joint accel.", "sign flips", "mean |Δu| per tick", "min limit margin"):
        assert label in out
    header = csv.read_text().splitlines()[0].split(",")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    loaded = fi.load_npz(npz)
    for i in range(3):
        # the CSV prints %.10g: 5e-10 relative per entry
        assert_close(table[:, header.index(f"ddq{i + 1}")], loaded.acceleration[:, i], rtol=1e-9)
    assert_close(table[:, header.index("position_margin")], loaded.position_margin, rtol=1e-9)
    with np.load(npz) as raw:
        assert close(raw["velocity_margin"], loaded.velocity_margin, 1e-9)
