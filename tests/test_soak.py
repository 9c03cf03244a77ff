"""Short version of scripts/soak.py: a minute at singularities stays finite and bounded."""

import math

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik.experiments.soak import soak, zebra_oscillation
from filtered_ik.trajectories.scenarios import singular

pytestmark = pytest.mark.slow  # the soak runs long closed loops


def test_short_soak():
    # 65 s ends the Zebra on the base axis (inside the workspace); 60 s ends the Panda's
    # stretch period back at its start. Both: tracking must have recovered by then.
    zebra = soak("zebra_zero", zebra_oscillation(), np.array([0.0, math.pi / 2, -math.pi]), 65.0)
    sc = singular(fi.load_robot("panda"), "position")
    panda = soak("panda", sc.trajectory, sc.q0, 60.0)
    for r in (zebra, panda):
        assert r.rss_end_mb - r.rss_start_mb < 50.0
        assert r.final_error_m < 1e-3
        assert r.max_error_m > 0.1  # the paths do leave the workspace
    assert zebra.steps == 65_000 and panda.steps == 60_000
    assert zebra.max_theta_norm < 1e3 and zebra.peak_joint_speed < 50.0
    assert panda.max_theta_norm < 1e3 and panda.peak_joint_speed < 250.0
