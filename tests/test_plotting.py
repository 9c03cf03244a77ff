"""Figures: a Figure returned (file optional, atomic), log axes that show 1e-5 m and cm, the
joint-speed panel, near-singular intervals shaded, unsupported formats refused before a run."""

import math

import numpy as np
import pytest

import filtered_ik as fi
from filtered_ik.cli import main
from filtered_ik.errors import InvalidParameterError
from filtered_ik.viz.plotting import check_figure_format, plot_logs
from filtered_ik.viz.singular import intervals, singular_threshold


@pytest.fixture(scope="module")
def logs():
    robot = fi.load_robot("zebra_zero")
    q0 = [0.0, math.pi / 2, -math.pi]
    return [
        fi.simulate(robot, c, fi.paper_trajectory(2), q0, 10.0)
        for c in (fi.FilteredInverseController(robot), fi.DLSController(robot))
    ]


@pytest.mark.slow
def test_plot_returns_a_figure_with_three_log_panels(logs, tmp_path):
    fig = plot_logs(logs, title="II")
    ax_e, ax_w, ax_v = fig.axes[:3]
    assert [ax.get_yscale() for ax in (ax_e, ax_w, ax_v)] == ["log", "log", "log"]
    lo, hi = ax_e.get_ylim()
    assert lo < 1e-5 and hi > 1e-1  # both the tracking (1e-5 m) and the transient (cm) scale
    assert ax_v.get_ylabel().startswith("max |q̇ᵢ|") and "rad/s" in ax_v.get_ylabel()
    assert [t.get_text() for t in ax_e.get_legend().get_texts()][:2] == ["filtered inverse", "DLS"]
    assert not list(tmp_path.iterdir())  # no path: nothing written


@pytest.mark.slow
def test_singular_intervals_are_shaded(logs):
    threshold = singular_threshold(logs)
    spans = [iv for lg in logs for iv in intervals(lg.t, lg.manipulability < threshold)]
    assert len(spans) >= 2  # trajectory II crosses the shoulder singularity at ~8 s (and ~16 s)
    assert any(a <= 8.0 <= b for a, b in spans)
    fig = plot_logs(logs)
    shaded = [p for p in fig.axes[0].patches if p.get_alpha() and p.get_alpha() < 0.5]
    assert len(shaded) == len(spans)


def test_intervals():
    t = np.arange(6.0)
    assert intervals(t, np.array([0, 1, 1, 0, 1, 1], bool)) == [(1.0, 2.0), (4.0, 5.0)]
    assert intervals(t, np.zeros(6, bool)) == []


@pytest.mark.slow
def test_figure_written_atomically_in_its_format(logs, tmp_path):
    out = tmp_path / "fig.svg"
    plot_logs(logs, out)
    assert out.read_text().lstrip().startswith("<?xml")
    assert [p.name for p in tmp_path.iterdir()] == ["fig.svg"]


def test_unsupported_format_refused_before_any_run(tmp_path, capsys):
    with pytest.raises(InvalidParameterError, match=r"unsupported format 'out'.*\.png"):
        check_figure_format("x.out")
    code = main(
        ["run", "--robot", "zebra_zero", "--trajectory", "paper-2", "--csv", str(tmp_path / "a.csv"),
         "--plot", str(tmp_path / "x.out")]
    )  # fmt: skip
    assert code == 2
    out, err = capsys.readouterr()
    assert "simulating" not in out and "unsupported format" in err
    assert not list(tmp_path.iterdir())
