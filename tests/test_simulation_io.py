"""simulate(), its log, CSV/NPZ output, partial runs and atomic writes."""

import csv

import numpy as np
import pytest
from conftest import PAPER_Q0
from numeric import assert_close, close

import filtered_ik as fi
from filtered_ik.errors import InvalidParameterError, JointLimitError, OutputError, ShapeError
from filtered_ik.sim.io import load_npz, save_csv, save_npz
from filtered_ik.sim.log import SimulationError
from filtered_ik.trajectories.base import Harmonic


@pytest.fixture(scope="module")
def short_log(zebra):
    return fi.simulate(zebra, fi.FilteredInverseController(zebra), fi.paper_trajectory(1), PAPER_Q0, 2.0)


def test_log_shapes_and_consistency(zebra, short_log):
    log = short_log
    assert len(log) == 2001 and log.q.shape == (2001, 3) and log.dq.shape == (2001, 3)
    assert close(np.diff(log.t), 1e-3, 1e-9)
    # the plant is q_{k+1} = q_k + dt u_k
    assert_close(log.q[1:], log.q[:-1] + 1e-3 * log.dq[:-1], rtol=1e-12)
    # logged p is the FK of the logged q, and error is ‖p_d − p‖
    k = 1234
    assert_close(log.p[k], zebra.fk(log.q[k]), rtol=1e-9)
    assert log.error[k] == pytest.approx(np.linalg.norm(log.p_des[k] - log.p[k]), rel=1e-12)
    assert log.manipulability[k] == pytest.approx(zebra.manipulability(log.q[k]), rel=1e-9)


def test_csv_columns_and_values(short_log, tmp_path):
    path = save_csv(short_log, tmp_path / "run.csv")
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:10] == ["t", "q1", "q2", "q3", "dq1", "dq2", "dq3", "error", "manipulability", "p_x"]
    assert "pd_z" in header
    assert len(rows) == len(short_log) + 1
    last = dict(zip(header, map(float, rows[-1]), strict=True))
    assert last["t"] == pytest.approx(2.0)
    assert last["error"] == pytest.approx(short_log.error[-1], rel=1e-9)


def test_npz_round_trip(short_log, tmp_path):
    back = load_npz(save_npz(short_log, tmp_path / "run.npz"))
    assert np.array_equal(back.q, short_log.q) and back.meta["controller"] == "filtered"
    assert not back.partial


def test_non_finite_target_stops_the_run_and_keeps_the_log(zebra):
    class Broken(Harmonic):
        def position(self, t):
            p = super().position(t)
            p[np.asarray(t) >= 0.5] = np.nan
            return p

    traj = Broken((0.3, 0.0, 0.1), label="broken")
    with pytest.raises(SimulationError, match=r"non-finite target at t = 0\.5") as info:
        fi.simulate(zebra, fi.DLSController(zebra), traj, PAPER_Q0, 1.0)
    log = info.value.log
    assert log.partial and len(log) == 500 and np.isfinite(log.q).all()


def test_simulate_rejects_bad_input(zebra):
    ctrl = fi.DLSController(zebra)
    traj = fi.paper_trajectory(1)
    with pytest.raises(ShapeError):
        fi.simulate(zebra, ctrl, traj, [0.0, 1.0], 1.0)
    with pytest.raises(JointLimitError, match="shoulder_pitch"):
        fi.simulate(zebra, ctrl, traj, [0.0, 7.0, -1.0], 1.0)
    with pytest.raises(InvalidParameterError):
        fi.simulate(zebra, ctrl, traj, PAPER_Q0, 0.0)
    with pytest.raises(InvalidParameterError):
        fi.simulate(zebra, ctrl, traj, PAPER_Q0, -1.0)
    other = fi.load_robot("zebra_zero")
    with pytest.raises(InvalidParameterError, match="another Robot"):
        fi.simulate(other, ctrl, traj, PAPER_Q0, 1.0)


def test_unwritable_output_leaves_nothing(short_log, tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        save_csv(short_log, tmp_path / "missing" / "x.csv")
    with pytest.raises(OutputError, match="folder"):
        save_csv(short_log, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_previous_file(short_log, tmp_path, monkeypatch):
    target = tmp_path / "run.csv"
    target.write_text("previous")

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savetxt", boom)
    with pytest.raises(KeyboardInterrupt):
        save_csv(short_log, target)
    assert target.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]


# -- streaming, decimation, memory estimate ------------------------------------------------------
def test_chunked_run_equals_one_chunk_and_decimation_keeps_every_kth_tick(zebra, monkeypatch):
    import filtered_ik.sim.runner as runner

    def run(chunk, every):
        monkeypatch.setattr(runner, "CHUNK_STEPS", chunk)
        ctrl = fi.FilteredInverseController(zebra)
        return fi.simulate(zebra, ctrl, fi.paper_trajectory(2), PAPER_Q0, 1.0, log_every=every)

    whole = run(10_000, 1)
    chunked = run(7, 1)  # 1001 ticks in chunks of 7: boundaries everywhere
    np.testing.assert_array_equal(whole.q, chunked.q)
    np.testing.assert_array_equal(whole.t, chunked.t)
    thin = run(13, 3)
    kept = np.r_[np.arange(0, 1001, 3), 1000]  # every 3rd tick and the last one
    assert len(thin) == kept.size == 335
    assert_close(thin.t, kept * 1e-3, rtol=1e-12)
    np.testing.assert_array_equal(thin.q, whole.q[kept])
    np.testing.assert_array_equal(thin.error, whole.error[kept])
    assert thin.meta["log_every"] == 3


def test_memory_estimate_is_the_size_of_the_log(zebra, panda):
    from filtered_ik.sim.log import LOG_ARRAYS
    from filtered_ik.sim.runner import log_bytes_per_row

    for robot in (zebra, panda):
        log = fi.simulate(robot, fi.DLSController(robot), fi.paper_trajectory(1), robot.default_q0, 0.05)
        nbytes = sum(getattr(log, k).nbytes for k in LOG_ARRAYS)
        assert nbytes == len(log) * log_bytes_per_row(robot.dof)


def test_progress_is_reported_per_chunk(zebra, monkeypatch):
    import filtered_ik.sim.runner as runner

    monkeypatch.setattr(runner, "CHUNK_STEPS", 100)
    calls = []
    fi.simulate(
        zebra,
        fi.DLSController(zebra),
        fi.paper_trajectory(1),
        PAPER_Q0,
        0.25,
        progress=lambda d, n: calls.append((d, n)),
    )
    assert calls == [(100, 251), (200, 251), (251, 251)]


def test_interrupt_in_a_later_chunk_keeps_the_rows_before_it(zebra, monkeypatch):
    import filtered_ik.sim.runner as runner
    from filtered_ik.sim.log import SimulationInterrupted

    monkeypatch.setattr(runner, "CHUNK_STEPS", 50)
    ctrl = fi.DLSController(zebra)
    original = ctrl.tick
    count = [0]

    def tick(*a):
        count[0] += 1
        if count[0] == 123:
            raise KeyboardInterrupt
        return original(*a)

    ctrl.tick = tick
    with pytest.raises(SimulationInterrupted) as info:
        fi.simulate(zebra, ctrl, fi.paper_trajectory(1), PAPER_Q0, 1.0, log_every=2)
    log = info.value.log
    assert log.partial and len(log) == 61  # ticks 0, 2, …, 120 of the 122 completed
    np.testing.assert_allclose(log.t[-1], 0.120)


# -- what a log records ---------------------------------------------------------------------------
def test_meta_records_the_controller_config_and_survives_npz(zebra, tmp_path):
    ctrl = fi.FilteredInverseController(zebra, gamma=2e4, law="right", lam=3.0)
    log = fi.simulate(zebra, ctrl, fi.paper_trajectory(1), PAPER_Q0, 0.01, meta={"label": "mine"})
    save_npz(log, tmp_path / "c.npz")
    cfg = load_npz(tmp_path / "c.npz").meta["config"]
    assert cfg["gamma"] == 2e4 and cfg["law"] == "right" and cfg["lam"] == 3.0 and cfg["integrator"] == "exact"
    assert cfg["path"] in ("compiled", "numpy") and cfg["dt"] == 1e-3
    dls = fi.DLSController(zebra, alpha0=0.01).config()
    assert dls["alpha0"] == 0.01 and dls["w0"] == 1e-3 and dls["controller"] == "dls"


# -- the summary ----------------------------------------------------------------------------------
def _log_with_error(t, error, rot=None, task="position"):
    n = t.size
    z = np.zeros((n, 3))
    return fi.SimulationLog(
        t=t, q=z, dq=z, p=z, p_des=z, error=error, rot_error=np.zeros(n) if rot is None else rot,
        manipulability=np.ones(n), position_limited=np.zeros(n, bool), velocity_limited=np.zeros(n, bool),
        meta={"task": task},
    )  # fmt: skip


def test_summary_of_a_run_shorter_than_the_settle_time_judges_the_whole_run():
    t = np.arange(1001) * 1e-3  # 1 s
    s = _log_with_error(t, np.where(t < 0.3, 0.05, 0.0)).summary()
    assert s.settle_time == 0.0 and s.peak_error == 0.05
    assert s.lost == ((0.0, 0.299),)
    text = "\n".join(s.lines())
    assert "whole run" in text and "1.00–1.00" not in text and "t>2 s" not in text


def test_summary_merges_intervals_and_uses_the_settle_time_given():
    t = np.arange(15001) * 1e-3
    e = np.zeros_like(t)
    e[(t > 6.07) & (t < 6.08)] = 0.02
    e[(t > 6.085) & (t < 14.86)] = 0.02  # 5 ms gap: one episode
    s = _log_with_error(t, e).summary(settle_time=3.0)
    assert len(s.lost) == 1 and s.lost[0][0] == pytest.approx(6.071) and s.lost[0][1] == pytest.approx(14.859)
    assert "peak error (t>3 s)" in "\n".join(s.lines())
    held = _log_with_error(t, np.zeros_like(t)).summary(settle_time=3.0)
    assert "after t = 3 s" in held.lines()[-1]


def test_summary_verdict_includes_the_rotation_error_of_pose_tasks():
    t = np.arange(5001) * 1e-3
    rot = np.where(t > 3.0, 0.2, 0.0)  # position perfect, orientation off by 0.2 rad after 3 s
    s = _log_with_error(t, np.zeros_like(t), rot, task="pose").summary()
    assert s.peak_rot_error == 0.2 and s.lost and s.lost[0][0] == pytest.approx(3.001)
    text = "\n".join(s.lines())
    assert "peak rot. error" in text and "rot. error > 0.05 rad" in text
    assert not _log_with_error(t, np.zeros_like(t), rot, task="position").summary().lost
