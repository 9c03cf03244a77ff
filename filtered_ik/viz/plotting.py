"""Figures in the layout of the paper's Figs. 6–8, extended: ‖e‖ [m] on a log axis (so both the
10⁻⁵ m tracking and the cm start transient show), w (log axis), and the peak joint speed max_i |q̇_i|
[rad/s], with the near-singular intervals (:mod:`filtered_ik.viz.singular`) shaded."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_atomic
from ..errors import InvalidParameterError
from ..sim.log import SimulationLog
from .run_style import run_styles
from .singular import intervals, singular_threshold

#: Floor of the log error axis [m]: errors below it (exact tracking) are drawn on it.
ERROR_FLOOR = 1e-9


def supported_formats() -> tuple[str, ...]:
    """File suffixes matplotlib can write (``png``, ``pdf``, ``svg``, ...)."""
    from matplotlib.figure import Figure

    return tuple(sorted(Figure().canvas.get_supported_filetypes()))


def check_figure_format(path: str | Path) -> str:
    """The format of figure ``path`` (from its suffix), or :class:`InvalidParameterError`
    listing the supported ones. Call it before any run, so a bad name costs nothing."""
    fmt = Path(path).suffix.lstrip(".").lower()
    formats = supported_formats()
    if fmt not in formats:
        raise InvalidParameterError(
            f"cannot write a figure as '{Path(path).name}': unsupported format '{fmt or '(none)'}'. "
            f"Use one of: {', '.join('.' + f for f in formats)}"
        )
    return fmt


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` points of (t, y) that keep every bin's minimum and maximum, so
    spikes stay visible on the plot (30 001 points per run draw slowly and look the same)."""
    n = t.shape[0]
    bins = max_points // 2
    if n <= max_points:
        return t, y
    edges = np.linspace(0, n, bins + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    tt = np.repeat(t[edges[:-1]], 2)
    yy = np.column_stack([lo, hi]).ravel()
    return tt, yy


def plot_logs(
    logs: Sequence[SimulationLog],
    path: str | Path | None = None,
    title: str = "",
    *,
    inside: str | Path | None = None,
) -> Any:
    """Three stacked panels, all runs on each: tracking error ‖e‖ [m] (log axis), manipulability
    w [m³ for position tasks] (log axis, the near-singular threshold dotted), peak joint speed
    max_i |q̇_i| [rad/s] (log axis); intervals where a run is near singular
    (:func:`~filtered_ik.viz.singular.singular_threshold`) shaded grey.

    Returns the matplotlib ``Figure``; when ``path`` is given it is also written there,
    atomically, in the format of its suffix (:func:`check_figure_format`); ``inside``: the
    output folder the user named when the tool picked the file name (no link below it followed).
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fmt = check_figure_format(path) if path is not None else "png"
    fig = Figure(figsize=(7.2, 7.0))
    ax_e, ax_w, ax_v = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [1.4, 1.0, 1.0]})
    threshold = singular_threshold(logs)
    w_floor = max(threshold * 1e-5, 1e-300)  # exact zeros of w drawn on the axis floor
    for log, style in zip(logs, run_styles(logs), strict=True):
        kw = {"color": style.colour, "ls": style.line_style, "lw": 1.3, "label": style.label}
        ax_e.plot(*envelope(log.t, np.maximum(log.error, ERROR_FLOOR)), **kw)
        ax_w.plot(*envelope(log.t, np.maximum(log.manipulability, w_floor)), **kw)
        speed = np.abs(log.dq).max(axis=1) if log.dq.size else np.zeros(len(log))
        ax_v.plot(*envelope(log.t, np.maximum(speed, 1e-6)), **kw)
        for a, b in intervals(log.t, log.manipulability < threshold):
            for ax in (ax_e, ax_w, ax_v):
                ax.axvspan(a, max(b, a + 1e-3 * float(log.t[-1] or 1.0)), color="0.55", alpha=0.18, lw=0)
    ax_e.set_yscale("log")
    ax_e.set_ylabel("‖e‖ [m]")
    pose = bool(logs) and logs[0].meta.get("task") == "pose"
    ax_w.set_ylabel("w = √det(JJᵀ)" if pose else "w = √det(JJᵀ) [m³]")
    ax_w.set_yscale("log")
    ax_w.axhline(threshold, color="0.4", lw=0.8, ls=(0, (2, 2)))
    ax_v.set_yscale("log")
    ax_v.set_ylabel("max |q̇ᵢ| [rad/s]")
    ax_v.set_xlabel("t [s]")
    for ax in (ax_e, ax_w, ax_v):
        ax.grid(True, which="major", alpha=0.3)
    handles, labels = ax_e.get_legend_handles_labels()
    handles.append(Patch(color="0.55", alpha=0.3))
    labels.append(f"near singular (w < {threshold:.2g})")
    ax_e.legend(handles, labels, loc="upper right", fontsize=8)
    if title:
        ax_e.set_title(title)
    fig.tight_layout()
    if path is not None:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format=fmt), "figure", inside=inside)
    return fig
