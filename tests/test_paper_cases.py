"""The paper's three case studies end as the paper describes (figures measured at dt = 1 ms).

Measured (filtered inverse / DLS), errors after the 2 s start transient:
  I:   peak ‖e‖ 1.7e-5 m / 1.7e-5 m, min w 1.6e-2 / 1.6e-2 m³ (DLS never damps)
  II:  peak ‖e‖ 1.7e-5 / 4.1e-3 m; min w 1.5e-8 / 1.7e-8 m³ (both pass the singularity)
  III: ‖e‖ > 1 cm on 6.1–14.9 s and 27.0–30 s for both (the unreachable part);
       in between (15.5–26.5 s) both track again.
"""

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik.experiments.paper import run_case

pytestmark = pytest.mark.slow  # each test runs whole trajectories (or serves a page): the full suite runs them


@pytest.fixture(scope="module")
def cases():
    return {k: run_case(k) for k in (1, 2, 3)}


def test_trajectory_1_both_track(cases):
    for log in (cases[1].filtered, cases[1].dls):
        s = log.summary()
        assert s.peak_error < 1e-4  # measured 1.7e-5 m
        assert s.final_error < 1e-5
        assert s.min_manipulability > 1e-2  # > w0 = 1e-3: far from singularities
        assert not s.lost


def test_trajectory_2_filtered_tracks_through_shoulder_singularity(cases):
    f, d = cases[2].filtered.summary(), cases[2].dls.summary()
    assert f.min_manipulability < 1e-6  # passes (almost) exactly through w = 0
    assert f.peak_error < 1e-4  # measured 1.7e-5 m
    assert f.peak_joint_speed < 10.0  # bounded (measured 7.4 rad/s, at the start)
    assert d.peak_error < 1e-2  # DLS tracks too, with damping-induced error
    assert not f.lost and not d.lost


def test_trajectory_3_saturates_and_recovers(cases):
    for log in (cases[3].filtered, cases[3].dls):
        s = log.summary()
        assert len(s.lost) >= 2
        a, b = s.lost[0]
        assert 5.5 < a < 6.6 and 14.0 < b < 15.5  # unreachable part
        t = log.t
        feasible = (t > 16.0) & (t < 26.0)
        assert log.error[feasible].max() < 1e-3  # reachable again: tracks
        out = (t > 8.0) & (t < 13.0)
        assert log.manipulability[out].min() < 1e-4  # stretched out: near singular
        assert np.all(np.isfinite(log.dq))
    f = cases[3].filtered.summary()
    assert f.peak_joint_speed < 10.0


def test_pinv_blows_up_where_filtered_does_not(zebra):
    traj = fi.paper_trajectory(3)
    q0 = [0.0, np.pi / 2, -np.pi]
    pinv = fi.simulate(zebra, fi.PseudoInverseController(zebra), traj, q0, 16.0).summary()
    filt = fi.simulate(zebra, fi.FilteredInverseController(zebra), traj, q0, 16.0).summary()
    assert pinv.peak_joint_speed > 100 * filt.peak_joint_speed
