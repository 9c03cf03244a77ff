"""Reports of a sweep: ``table.md`` (methods × scenarios, best in bold) and the figures.

Figures: per scenario, tip error and peak joint speed vs time for every method (clean runs
at dt = 1 ms), and per map scenario the Γ × dt map of where the filtered inverse beats the
manipulability-damped DLS (ratio of RMS tip errors in the reachable window).
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...atomic import make_folder, write_atomic
from ...controllers.registry import REGISTRY, run_style

_IDEAL = ("clean", "noise", "delay")
_PHYSICS = ("physics", "physics-noise", "physics-delay", "physics-nolimits")
#: The tables of table.md: (column, title, scale, format, variants) — lower is better.
TABLES: tuple[tuple[str, str, float, str, tuple[str, ...]], ...] = (
    ("rms_error_m", "RMS tip error in the reachable window [mm]", 1e3, "{:.3g}", _IDEAL + _PHYSICS),
    ("max_error_m", "Max tip error in the reachable window [mm]", 1e3, "{:.3g}", ("clean", "physics")),
    (
        "peak_joint_speed",
        "Peak joint speed [rad/s] (physics: the arm's, measured)",
        1.0,
        "{:.3g}",
        _IDEAL + _PHYSICS,
    ),
    ("peak_command_speed", "Peak commanded joint speed [rad/s] (physics)", 1.0, "{:.3g}", _PHYSICS),
    ("chatter_hz", "Chatter: command sign flips per joint per second [1/s]", 1.0, "{:.3g}", ("clean", "noise")),
    ("position_violation_s", "Time outside the URDF joint position limits [s]", 1.0, "{:.3g}", ("clean",)),
    ("velocity_violation_s", "Time above a URDF velocity limit [s]", 1.0, "{:.3g}", ("clean", "physics")),
    ("recovery_s", "Time to recover after the target re-enters the reach [s]", 1.0, "{:.3g}", ("clean",)),
    ("us_per_step", "µs per controller step (median)", 1.0, "{:.0f}", ("clean",)),
)


def _cell(text: str) -> str:
    """Markdown-table-safe text (HTML escaped, pipes escaped)."""
    return html.escape(text, quote=False).replace("|", "\\|")


def metric_table(df: Any, column: str, scale: float, fmt: str, variants: Sequence[str]) -> list[str]:
    """Rows scenario [variant] × method columns, the smallest finite value of a row in bold
    (every cell that prints the same as it, too).
    Runs that a plant's safety stop ended show ``fault`` (its cause and time are in the faults
    table), runs that stopped otherwise ``fail``; a metric that does not apply, ``–``."""
    suite = df[df["group"] == "suite"]
    methods = [m for m in REGISTRY if m in set(suite["method"])]
    methods += sorted(set(suite["method"]) - set(methods))
    lines = [
        "| scenario | variant | "
        + " | ".join(_cell(REGISTRY[m].label if m in REGISTRY else m) for m in methods)
        + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    for scenario in dict.fromkeys(suite["scenario"]):
        for variant in variants:
            rows = suite[(suite["scenario"] == scenario) & (suite["variant"] == variant)]
            if rows.empty:
                continue
            values: dict[str, float] = {}
            failed: dict[str, str] = {}
            for m in methods:
                r = rows[rows["method"] == m]
                if r.empty:
                    continue
                r0 = r.iloc[0]
                if r0["status"] != "ok":
                    failed[m] = "fault" if str(r0["status"]).startswith("fault:") else "fail"
                    continue
                values[m] = float(r0[column]) * scale
            finite = [v for v in values.values() if math.isfinite(v)]
            best = fmt.format(min(finite)) if finite else None  # ties at the printed precision are all bold
            cells = []
            for m in methods:
                if m in failed:
                    cells.append(failed[m])
                elif m not in values or math.isnan(values[m]):
                    cells.append("–")
                else:
                    text = "never" if math.isinf(values[m]) else fmt.format(values[m])
                    cells.append(f"**{text}**" if text == best else text)
            lines.append(f"| {_cell(scenario)} | {variant} | " + " | ".join(cells) + " |")
    return lines


def fault_tables(df: Any) -> list[str]:
    """Faults per method and variant (runs a safety stop ended / runs), then every fault's cause,
    joint and time; empty when no physics run is in ``df``."""
    suite = df[(df["group"] == "suite") & df["variant"].isin(_PHYSICS)]
    if suite.empty or "fault" not in suite:
        return []
    methods = [m for m in REGISTRY if m in set(suite["method"])]
    methods += sorted(set(suite["method"]) - set(methods))
    variants = [v for v in _PHYSICS if v in set(suite["variant"])]
    out = [
        "| variant | " + " | ".join(_cell(REGISTRY[m].label if m in REGISTRY else m) for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    for v in variants:
        cells = []
        for m in methods:
            r = suite[(suite["variant"] == v) & (suite["method"] == m)]
            cells.append(f"{int((r['fault'].fillna('') != '').sum())}/{len(r)}")
        out.append(f"| {v} | " + " | ".join(cells) + " |")
    faulted = suite[suite["fault"].fillna("") != ""]
    if not faulted.empty:
        out += ["", "| scenario | variant | method | fault | joint | t [s] |", "|---|---|---|---|---|---|"]
        for _, r in faulted.iterrows():
            label = REGISTRY[r["method"]].label if r["method"] in REGISTRY else r["method"]
            out.append(
                f"| {_cell(r['scenario'])} | {r['variant']} | {_cell(label)} | {r['fault']} | "
                f"{_cell(str(r['fault_joint']))} | {r['fault_time_s']:.3f} |"
            )
    return out


def tie_band(df: Any, scenario: str, column: str = "rms_error_m") -> float:
    """The relative tie band of a family [1]: the 90th percentile over its paths of the filtered
    inverse's spread (max − min)/median of ``column`` across the noise re-seeds of that path."""
    runs = df[(df["scenario"] == scenario) & (df["method"] == "filtered") & df["group"].isin(("family", "reseed"))]
    spreads = []
    for _, g in runs.groupby("path_seed"):
        x = g[column].to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        if x.size >= 2 and np.median(x) > 0:
            spreads.append((x.max() - x.min()) / np.median(x))
    return float(np.percentile(spreads, 90)) if spreads else math.nan


def family_table(df: Any, column: str = "rms_error_m", scale: float = 1e3) -> list[str]:
    """Per family and method: median and 90th percentile of ``column`` over the paths (× ``scale``;
    a run that stopped counts as +inf), and wins/ties/losses against the filtered inverse on the
    same paths (a tie: the two differ by less than the family's :func:`tie_band`)."""
    fam = df[df["group"] == "family"]
    methods = [m for m in REGISTRY if m in set(fam["method"])]
    out = [
        "| family | paths | tie band | method | median | p90 | "
        "the method's wins / ties / losses against the filtered inverse |",
        "|---|---|---|---|---|---|---|",
    ]
    for scenario in dict.fromkeys(fam["scenario"]):
        band = tie_band(df, scenario, column)
        sub = fam[fam["scenario"] == scenario]

        def values(m: str, sub: Any = sub) -> Any:
            r = sub[sub["method"] == m].set_index("path_seed")
            return r[column].where(r["status"] == "ok", math.inf).astype(float) * scale

        ref = values("filtered")
        for m in methods:
            x = values(m)
            cells = f"{np.median(x):.3g} | {np.percentile(x, 90, method='higher'):.3g}"  # (inf-safe)
            if m == "filtered":
                wtl = "–"
            else:
                a, b = x.align(ref, join="inner")
                both_inf = np.isinf(a) & np.isinf(b)
                rel = (a - b).abs() / np.maximum(a, b)
                tie = both_inf | (rel <= band)
                wins = int(((a < b) & ~tie).sum())
                losses = int(((a > b) & ~tie).sum())
                wtl = f"{wins} / {int(tie.sum())} / {losses}"
            label = REGISTRY[m].label if m in REGISTRY else m
            out.append(
                f"| {_cell(scenario)} | {sub['path_seed'].nunique()} | {100 * band:.2g} % | {_cell(label)} | "
                f"{cells} | {wtl} |"
            )
    return out


def table_markdown(df: Any, info: dict[str, Any]) -> str:
    """The whole table.md."""
    out = [
        "# Singularity benchmark",
        "",
        f"Machine: {info.get('machine', '?')}, {info.get('cores', '?')} cores, Python {info.get('python', '?')}, "
        f"numpy {info.get('numpy', '?')}, Pinocchio {info.get('pinocchio', '?')}; filtered inverse code path: "
        f"{info.get('filtered_code_path', '?')}; {len(df)} runs"
        + (f" in {info['elapsed_s']:.0f} s." if info.get("elapsed_s") else "."),
        "",
        "Variants: clean, noise = N(0, (5e-4 rad)²) on the measured q, delay = command applied 3 ticks late, "
        "on the ideal plant q̇ = u with every method's joint limits off; physics, physics-noise, physics-delay = "
        "the same on the MuJoCo plant (servo with gravity feed-forward, anti-windup and the safety stops, torque "
        "and joint limits) with every method at its real-arm defaults (joint position and velocity limits on; "
        "the Zebra-ZERO has none and no stops); physics-nolimits (when run) = the MuJoCo plant with every "
        "method's limits off. "
        "dt = 1 ms, λ = 5 1/s, every method at its source's default gains. Lower is better; the best of each row "
        "is in bold; `fault` = a safety stop of the plant ended the run (see the faults table), `fail` = the "
        "run diverged or stopped otherwise.",
    ]
    for column, title, scale, fmt, variants in TABLES:
        lines = metric_table(df, column, scale, fmt, variants)
        if len(lines) > 2:
            out += ["", f"## {title}", "", *lines]
    faults = fault_tables(df)
    if faults:
        out += ["", "## Faults: runs a safety stop of the physics plant ended", "", *faults]
    return "\n".join(out) + "\n"


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")[:80] or "scenario"


def _save(fig: Any, path: Path, inside: Path | None) -> Path:
    """Lay ``fig`` out, write it as a PNG at ``path`` (atomically) and close it; returns ``path``."""
    import matplotlib.pyplot as plt

    def write(p: Path) -> None:
        fig.savefig(p, dpi=110, format="png")

    fig.tight_layout()
    write_atomic(path, write, "benchmark figure", inside=inside)
    plt.close(fig)
    return path


def _make(out: Path, inside: Path | None) -> None:
    if inside is None:
        out.mkdir(parents=True, exist_ok=True)
    else:
        make_folder(inside, out)  # plots/ picked by the tool: a planted link is refused


def plot_scenarios(series: dict[str, dict[str, list[float]]], out: Path, inside: Path | None = None) -> list[Path]:
    """One figure per scenario: tip error and peak joint speed vs time, every method (clean).
    ``inside``: the output folder the user named, above ``out`` (no link below it followed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_scenario: dict[str, list[tuple[str, dict[str, list[float]]]]] = {}
    for key, s in series.items():
        scenario, method, variant = key.rsplit("|", 2)
        if variant == "clean":
            by_scenario.setdefault(scenario, []).append((method, s))
    paths = []
    _make(out, inside)
    for scenario, runs in by_scenario.items():
        fig, (ax_e, ax_u) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for i, (method, s) in enumerate(runs):
            label, colour, style = run_style(method, i)
            t = np.asarray(s["t"])
            ax_e.semilogy(t, np.maximum(np.asarray(s["error"]), 1e-9), style, color=colour, label=label, lw=1)
            ax_u.semilogy(t, np.maximum(np.asarray(s["joint_speed"]), 1e-6), style, color=colour, lw=1)
        ax_e.set_ylabel("tip error ‖p_d − p‖ [m]")
        ax_u.set_ylabel("max_i |u_i| [rad/s]")
        ax_u.set_xlabel("t [s]")
        ax_e.set_title(scenario)
        ax_e.legend(fontsize=7, ncol=2)
        paths.append(_save(fig, out / f"{_safe_name(scenario)}.png", inside))
    return paths


def plot_gamma_dt_map(df: Any, out: Path, inside: Path | None = None) -> list[Path]:
    """Per map scenario: log₁₀(RMS error filtered / RMS error DLS) over Γ × dt; < 0 (blue)
    where the filtered inverse tracks better; cells marked ✓ where its peak joint speed is also
    no higher."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = df[df["group"] == "map"]
    paths: list[Path] = []
    _make(out, inside)
    for scenario in dict.fromkeys(m["scenario"]):
        sub = m[m["scenario"] == scenario]
        f = sub[sub["method"] == "filtered"]
        d = sub[sub["method"] == "dls"]
        gammas = sorted(set(f["gamma"]))
        dts = sorted(set(f["dt"]))
        if not gammas or not dts or d.empty:
            continue
        ratio = np.full((len(gammas), len(dts)), np.nan)
        faster = np.zeros_like(ratio, dtype=bool)
        for i, g in enumerate(gammas):
            for j, dt in enumerate(dts):
                fr = f[(f["gamma"] == g) & (f["dt"] == dt)]
                dr = d[d["dt"] == dt]
                if fr.empty or dr.empty or fr.iloc[0]["status"] != "ok":
                    continue
                if dr.iloc[0]["status"] != "ok":
                    ratio[i, j] = -3.0  # DLS failed: filtered wins outright
                    faster[i, j] = True
                    continue
                ratio[i, j] = math.log10(
                    max(fr.iloc[0]["rms_error_m"], 1e-12) / max(dr.iloc[0]["rms_error_m"], 1e-12)
                )
                faster[i, j] = fr.iloc[0]["peak_joint_speed"] <= dr.iloc[0]["peak_joint_speed"]
        fig, ax = plt.subplots(figsize=(6, 4))
        lim = max(0.5, float(np.nanmax(np.abs(ratio))) if np.isfinite(ratio).any() else 0.5)
        im = ax.imshow(ratio, cmap="coolwarm", vmin=-lim, vmax=lim, origin="lower", aspect="auto")
        for i in range(len(gammas)):
            for j in range(len(dts)):
                text = (
                    "fail"
                    if np.isnan(ratio[i, j])
                    else f"{10 ** ratio[i, j]:.2g}×" + (" ✓" if faster[i, j] else "")
                )
                ax.text(j, i, text, ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(dts)), [f"{dt * 1e3:g}" for dt in dts])
        ax.set_yticks(range(len(gammas)), [f"{g:.2g}" for g in gammas])
        ax.set_xlabel("dt [ms]")
        ax.set_ylabel("Γ [1/(m² s)]")
        ax.set_title(f"{scenario}: RMS error filtered / DLS (✓: peak speed also ≤ DLS)", fontsize=9)
        fig.colorbar(im, ax=ax, label="log₁₀ ratio (< 0: filtered better)")
        paths.append(_save(fig, out / f"gamma_dt_{_safe_name(scenario)}.png", inside))
    return paths
