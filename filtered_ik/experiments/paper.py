"""Reproduce the paper's three case studies (Section V, Figs. 6–8) on the Zebra-ZERO."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_atomic
from ..controllers import DLSController, FilteredInverseController
from ..errors import OutputError
from ..plant.base import Plant
from ..robot.bundled import PAPER_Q0, load_robot
from ..robot.model import Robot
from ..sim.io import save_csv
from ..sim.log import SimulationLog
from ..sim.runner import simulate
from ..sim.summary import Summary
from ..trajectories.base import paper_trajectory
from ..viz.plotting import plot_logs

PAPER_TITLES = {
    1: "Trajectory I (singularity free)",
    2: "Trajectory II (through the shoulder singularity)",
    3: "Trajectory III (partly outside the workspace)",
}


@dataclass(frozen=True)
class PaperRun:
    """One trajectory of the paper, both methods."""

    number: int
    filtered: SimulationLog
    dls: SimulationLog


def run_method(
    number: int, method: str, dt: float = 1e-3, duration: float = 30.0, plant: str = "ideal"
) -> SimulationLog:
    """Trajectory ``number`` (1–3) with ``method`` (``filtered`` or ``dls``) at the paper's gains,
    on the ideal plant q̇ = u (the paper's) or with ``plant="mujoco"`` on the Zebra's dynamics
    (:func:`paper_plant`)."""
    robot = load_robot("zebra_zero")
    cls = FilteredInverseController if method == "filtered" else DLSController
    return simulate(
        robot,
        cls(robot, dt),
        paper_trajectory(number),
        PAPER_Q0,
        duration,
        meta={"trajectory": f"paper-{number}"},
        plant=paper_plant(robot, dt) if plant == "mujoco" else None,
    )


def paper_plant(robot: Robot, dt: float) -> Plant:
    """The physics plant of ``filtered-ik paper --plant mujoco``: MuJoCo with the Zebra's
    (plausible, documented) inertias and efforts, a small-motor armature of 0.01 kg·m², the
    feed-forward servo at 10 Hz, gravity and torque limits; joint limits are not enforced
    because the paper states none (the ideal runs leave the URDF's generous limits too:
    trajectory II takes q2 to 3.94 rad > π)."""
    from ..plant.mujoco import MujocoPlant

    return MujocoPlant(robot, dt, armature=0.01, joint_limits=False)


def run_case(number: int, dt: float = 1e-3, duration: float = 30.0) -> PaperRun:
    """Trajectory ``number`` (1–3) with the filtered inverse and DLS at the paper's gains."""
    return PaperRun(number, run_method(number, "filtered", dt, duration), run_method(number, "dls", dt, duration))


def summary_table(rows: list[tuple[int, str, Summary]]) -> str:
    """Markdown table of the metrics of every run (trajectory, method, summary), side by side."""
    head = (
        "| trajectory | method | final ‖e‖ [cm] | peak ‖e‖, t ≥ 2 s [cm] | rms ‖e‖, t ≥ 2 s [cm] "
        "| min w [m³] | peak joint speed [rad/s] | tracking lost (‖e‖ > 1 cm) |"
    )
    physics = any(s.physics is not None for _, _, s in rows)
    if physics:
        head += " true peak ‖e‖ [cm] | peak \\|τ\\|/limit | torque saturated | flail |"
    out = [head, "|" + "---|" * (12 if physics else 8)]
    for number, label, s in rows:
        lost = ", ".join(f"{a:.1f}–{b:.1f} s" for a, b in s.lost) or "never"
        line = (
            f"| {_ROMAN[number]} | {label} | {100 * s.final_error:.4f} | "
            f"{100 * s.peak_error:.4f} | {100 * s.rms_error:.4f} | "
            f"{s.min_manipulability:.3e} | {s.peak_joint_speed:.2f} | {lost} |"
        )
        if physics and s.physics is not None:
            ph = s.physics
            ratio = "—" if ph.peak_torque_ratio is None else f"{ph.peak_torque_ratio:.2f}"
            flail = "none" if ph.flail_time is None else f"from {ph.flail_time:.1f} s"
            line += f" {100 * ph.true_peak_error:.4f} | {ratio} | {100 * ph.saturated_share:.2f} % | {flail} |"
        out.append(line)
    return "\n".join(out) + "\n"


_ROMAN = {1: "I", 2: "II", 3: "III"}


def _simulate_and_save(
    number: int, method: str, folder: Path, dt: float, duration: float, plant: str = "ideal"
) -> tuple[SimulationLog, Path]:
    log = run_method(number, method, dt, duration, plant)
    return log, save_csv(log, folder / f"trajectory_{number}_{method}.csv", inside=folder)


def _output(run: PaperRun, folder: Path, kind: str) -> Path:
    """Write one output of a trajectory: its figure (``png``) or its HTML replay (``html``)."""
    stem = f"trajectory_{run.number}"
    if kind == "png":
        plot_logs([run.filtered, run.dls], folder / f"{stem}.png", PAPER_TITLES[run.number], inside=folder)
        return folder / f"{stem}.png"
    from ..viz.viewer import export_html

    return export_html([run.filtered, run.dls], folder / f"{stem}.html", inside=folder)


def _preload(html: bool) -> None:
    """Import the heavy modules (and load the compiled step) before the workers fork."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot

    from ..estimator import compiled as kernels

    if kernels.usable():  # the one decision (a kernel that failed: nothing to load)
        robot = load_robot("zebra_zero")
        ctrl = FilteredInverseController(robot)
        ctrl.reset(PAPER_Q0)
        ctrl.step(PAPER_Q0, robot.fk(PAPER_Q0), np.zeros(3))
    if html:
        from ..viz.export import preload

        preload()


def _quiet_worker() -> None:
    """Worker start-up: exit at once, without a traceback, on Ctrl-C (the parent reports the
    interruption) and when the parent dies (Linux: PR_SET_PDEATHSIG), so no worker outlives it."""
    import signal

    signal.signal(signal.SIGINT, lambda *_: os._exit(130))
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # not Linux: the pool's own shutdown still applies
        pass


def run_paper(
    out: str | Path,
    dt: float = 1e-3,
    duration: float = 30.0,
    html: bool = True,
    workers: int | None = None,
    plant: str = "ideal",
) -> list[Path]:
    """Run all three case studies; write figures, CSV logs, HTML replays (``html``) and a
    Markdown summary into folder ``out``, the trajectories in parallel processes.
    ``plant="mujoco"`` runs them on the Zebra's dynamics (:func:`paper_plant`).
    Returns the paths written."""
    from concurrent.futures import ProcessPoolExecutor

    from ..atomic import check_names

    folder = Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder '{folder}': {exc}") from exc
    names = [f"trajectory_{k}{tail}" for k in (1, 2, 3) for tail in ("_filtered.csv", "_dls.csv", ".png", ".html")]
    check_names(folder, [*names, "summary.md"], "paper output")  # a planted link refused before any run
    if not os.access(folder, os.W_OK):
        raise OutputError(f"cannot write into output folder '{folder}': not writable")
    workers = workers or min(3, os.cpu_count() or 1)
    _preload(html)  # imported once here, inherited by the forked workers
    jobs = [(k, method) for k in (1, 2, 3) for method in ("filtered", "dls")]
    args = ([k for k, _ in jobs], [mth for _, mth in jobs], [folder] * 6, [dt] * 6, [duration] * 6, [plant] * 6)
    kinds = ["html", "png"] if html else ["png"]
    if workers > 1:  # six simulations, then the figures and replays, balanced over workers
        with ProcessPoolExecutor(max_workers=workers, initializer=_quiet_worker) as pool:
            sims = list(pool.map(_simulate_and_save, *args))
            runs = [PaperRun(k, sims[2 * i][0], sims[2 * i + 1][0]) for i, k in enumerate((1, 2, 3))]
            jobs_out = [(run, kind) for kind in kinds for run in runs]
            outputs = list(
                pool.map(_output, [r for r, _ in jobs_out], [folder] * len(jobs_out), [k for _, k in jobs_out])
            )
    else:
        sims = [_simulate_and_save(*a) for a in zip(*args, strict=True)]
        runs = [PaperRun(k, sims[2 * i][0], sims[2 * i + 1][0]) for i, k in enumerate((1, 2, 3))]
        outputs = [_output(run, folder, kind) for kind in kinds for run in runs]
    written = [path for _, path in sims] + outputs
    rows = [
        (run.number, label, log.summary())
        for run in runs
        for label, log in (("filtered inverse", run.filtered), ("DLS", run.dls))
    ]
    text = f"# filtered-ik: the paper's case studies (Zebra-ZERO, dt = {dt:g} s)\n\n"
    if plant == "mujoco":
        text = (
            f"# filtered-ik: the paper's case studies on the Zebra-ZERO's dynamics (MuJoCo, dt = {dt:g} s)\n\n"
            "Plant: MuJoCo, feed-forward joint servo (10 Hz), armature 0.01 kg·m², gravity, torque limits "
            "from the URDF effort, joint limits not enforced (the paper states none); "
            "the Zebra's inertias and efforts are plausible values, not measured (see its URDF).\n\n"
        )
    text += summary_table(rows)
    written.append(
        write_atomic(
            folder / "summary.md", lambda p: p.write_text(text, encoding="utf-8"), "summary", inside=folder
        )
    )
    return written
