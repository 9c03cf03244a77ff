"""Reproduce the paper's three case studies (Section V, Figs. 6–8) on the Zebra-ZERO."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bundled import load_robot
from .controllers import DLSController, FilteredInverseController
from .logio import save_csv
from .plotting import plot_logs
from .atomic import write_atomic
from .simulation import SimulationLog, simulate
from .trajectories import paper_trajectory

PAPER_Q0 = np.array([0.0, math.pi / 2, -math.pi])
"""q(0) of the paper's case studies [rad]."""

PAPER_TITLES = {1: "Trajectory I (singularity free)",
                2: "Trajectory II (through the shoulder singularity)",
                3: "Trajectory III (partly outside the workspace)"}


@dataclass(frozen=True)
class PaperRun:
    """One trajectory of the paper, both methods."""

    number: int
    filtered: SimulationLog
    dls: SimulationLog


def run_case(number: int, dt: float = 1e-3, duration: float = 30.0) -> PaperRun:
    """Trajectory ``number`` (1–3) with the filtered inverse and DLS at the paper's gains."""
    robot = load_robot("zebra_zero")
    traj = paper_trajectory(number)
    logs = []
    for ctrl in (FilteredInverseController(robot, dt), DLSController(robot, dt)):
        logs.append(simulate(robot, ctrl, traj, PAPER_Q0, duration,
                             meta={"trajectory": f"paper-{number}"}))
    return PaperRun(number, logs[0], logs[1])


def summary_table(runs: list[PaperRun]) -> str:
    """Markdown table of the metrics of every run, methods side by side."""
    head = ("| trajectory | method | final ‖e‖ [cm] | peak ‖e‖, t ≥ 2 s [cm] | rms ‖e‖, t ≥ 2 s [cm] "
            "| min w [m³] | peak |q̇| [rad/s] | tracking lost (‖e‖ > 1 cm) |")
    rows = [head, "|" + "---|" * 8]
    for run in runs:
        for label, log in (("filtered inverse", run.filtered), ("DLS", run.dls)):
            s = log.summary()
            lost = ", ".join(f"{a:.1f}–{b:.1f} s" for a, b in s.lost) or "never"
            rows.append(
                f"| {_ROMAN[run.number]} | {label} | {100 * s.final_error:.4f} | "
                f"{100 * s.peak_error:.4f} | {100 * s.rms_error:.4f} | "
                f"{s.min_manipulability:.3e} | {s.peak_joint_speed:.2f} | {lost} |"
            )
    return "\n".join(rows) + "\n"


_ROMAN = {1: "I", 2: "II", 3: "III"}


def run_paper(out: str | Path, dt: float = 1e-3, duration: float = 30.0,
              html: bool = True) -> list[Path]:
    """Run all three case studies; write figures, CSV logs, a Markdown summary (and HTML
    replays when ``html`` and meshcat are available) into folder ``out``. Returns the paths."""
    from .atomic import check_writable

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    check_writable(folder / "summary.md", "summary")
    runs = [run_case(k, dt, duration) for k in (1, 2, 3)]
    written: list[Path] = []
    for run in runs:
        stem = f"trajectory_{run.number}"
        written.append(plot_logs([run.filtered, run.dls], folder / f"{stem}.png",
                                 PAPER_TITLES[run.number]))
        written.append(save_csv(run.filtered, folder / f"{stem}_filtered.csv"))
        written.append(save_csv(run.dls, folder / f"{stem}_dls.csv"))
        if html:
            from .viewer import export_html

            written.append(export_html([run.filtered, run.dls], folder / f"{stem}.html"))
    text = "# filtered-ik: the paper's case studies (Zebra-ZERO, dt = %g s)\n\n" % dt
    text += summary_table(runs)
    written.append(write_atomic(folder / "summary.md",
                                lambda p: p.write_text(text, encoding="utf-8"), "summary"))
    return written
