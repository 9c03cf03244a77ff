"""Reproduce the paper's three case studies (Section V, Figs. 6–8) on the Zebra-ZERO."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomic import write_atomic
from .bundled import load_robot
from .controllers import DLSController, FilteredInverseController
from .errors import OutputError
from .logio import save_csv
from .plotting import plot_logs
from .simulation import SimulationLog, Summary, simulate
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


def summary_table(rows: list[tuple[int, str, Summary]]) -> str:
    """Markdown table of the metrics of every run (trajectory, method, summary), side by side."""
    head = ("| trajectory | method | final ‖e‖ [cm] | peak ‖e‖, t ≥ 2 s [cm] | rms ‖e‖, t ≥ 2 s [cm] "
            "| min w [m³] | peak joint speed [rad/s] | tracking lost (‖e‖ > 1 cm) |")
    out = [head, "|" + "---|" * 8]
    for number, label, s in rows:
        lost = ", ".join(f"{a:.1f}–{b:.1f} s" for a, b in s.lost) or "never"
        out.append(
            f"| {_ROMAN[number]} | {label} | {100 * s.final_error:.4f} | "
            f"{100 * s.peak_error:.4f} | {100 * s.rms_error:.4f} | "
            f"{s.min_manipulability:.3e} | {s.peak_joint_speed:.2f} | {lost} |"
        )
    return "\n".join(out) + "\n"


_ROMAN = {1: "I", 2: "II", 3: "III"}


def write_case(number: int, folder: Path, dt: float = 1e-3, duration: float = 30.0,
               html: bool = True) -> tuple[list[Path], list[tuple[int, str, Summary]]]:
    """Run trajectory ``number`` with both methods and write its figure, CSVs (and HTML)."""
    run = run_case(number, dt, duration)
    stem = f"trajectory_{number}"
    written = [plot_logs([run.filtered, run.dls], folder / f"{stem}.png", PAPER_TITLES[number]),
               save_csv(run.filtered, folder / f"{stem}_filtered.csv"),
               save_csv(run.dls, folder / f"{stem}_dls.csv")]
    if html:
        from .viewer import export_html

        written.append(export_html([run.filtered, run.dls], folder / f"{stem}.html"))
    rows = [(number, "filtered inverse", run.filtered.summary()),
            (number, "DLS", run.dls.summary())]
    return written, rows


def run_paper(out: str | Path, dt: float = 1e-3, duration: float = 30.0,
              html: bool = True, workers: int | None = None) -> list[Path]:
    """Run all three case studies; write figures, CSV logs, HTML replays (``html``) and a
    Markdown summary into folder ``out``, the trajectories in parallel processes.
    Returns the paths written."""
    from concurrent.futures import ProcessPoolExecutor

    from .atomic import check_writable

    folder = Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder '{folder}': {exc}") from exc
    check_writable(folder / "summary.md", "summary")
    workers = workers or min(3, os.cpu_count() or 1)
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(write_case, (1, 2, 3), [folder] * 3, [dt] * 3,
                                    [duration] * 3, [html] * 3))
    else:
        results = [write_case(k, folder, dt, duration, html) for k in (1, 2, 3)]
    written = [p for paths, _ in results for p in paths]
    rows = [r for _, rs in results for r in rs]
    text = f"# filtered-ik: the paper's case studies (Zebra-ZERO, dt = {dt:g} s)\n\n"
    text += summary_table(rows)
    written.append(write_atomic(folder / "summary.md",
                                lambda p: p.write_text(text, encoding="utf-8"), "summary"))
    return written
