"""The benchmark's readings, written from its tables: every figure in a sentence is a table cell.

The docs pages and the README say what the benchmark shows in sentences with figures. Written
by hand, those go stale the moment the suite is rerun; so the sentences are generated here from
the tables the suite scripts write (``table.csv`` of the default suite, the physics run, the
family sweep, the stops table), and ``scripts/benchmark_claims.py`` puts them between
``<!-- NAME:start -->`` / ``<!-- NAME:end -->`` markers. The wording that depends on the numbers
("the lowest", "the only one", "wins", "loses") is decided here from the same numbers, so a
rerun that changes who wins changes the sentence. ``tests/test_benchmark_claims.py`` checks that
the committed blocks are what the committed tables give.

Conventions: figures are printed as in the tables (3 significant digits, ``{:.3g}``); RMS errors
in mm, joint speeds in rad/s; "the lowest" means within :data:`TIE` (relative) of the smallest
value of the row, so a printed tie is not called a win.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...controllers.registry import REGISTRY
from . import report

#: Two values closer than this (relative) count as equal in a ranking [1].
TIE = 0.01
#: The method the readings are about.
OURS = "filtered"


def label(method: str) -> str:
    """The method's name in the tables (the registry's label)."""
    return REGISTRY[method].label if method in REGISTRY else method


def fmt(x: float) -> str:
    """A figure as the tables print it."""
    if math.isinf(x):
        return "∞"
    return f"{x:.3g}"


def _join(items: Sequence[str], word: str = "and") -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {word} " + items[-1]


def _ok(rows: Any) -> Any:
    return rows[rows["status"] == "ok"]


def _faulted(rows: Any) -> Any:
    return rows["fault"].fillna("").astype(str) != ""


def _suite(df: Any) -> Any:
    return df[df["group"] == "suite"]


def _methods(df: Any) -> list[str]:
    present = set(df["method"])
    return [m for m in REGISTRY if m in present] + sorted(present - set(REGISTRY))


def _cell(df: Any, scenario: str, variant: str, method: str, column: str) -> float:
    r = df[(df["scenario"] == scenario) & (df["variant"] == variant) & (df["method"] == method)]
    if r.empty or r.iloc[0]["status"] != "ok":
        return math.nan
    return float(r.iloc[0][column])


def ranking(df: Any, scenario: str, variant: str, column: str, scale: float = 1.0) -> list[tuple[str, float]]:
    """(method, value × scale) of the runs that finished, smallest first (NaN left out)."""
    rows = _ok(df[(df["scenario"] == scenario) & (df["variant"] == variant)])
    pairs = [(str(m), float(v) * scale) for m, v in zip(rows["method"], rows[column], strict=True)]
    return sorted((p for p in pairs if not math.isnan(p[1])), key=lambda p: p[1])


def _is_lowest(value: float, best: float) -> bool:
    return value <= best * (1.0 + TIE) or value == best


def scenario_reading(df: Any, scenario: str, variant: str) -> str:
    """One bullet: our RMS error and peak joint speed on a scenario, against the best of each."""
    err = ranking(df, scenario, variant, "rms_error_m", 1e3)
    speed = ranking(df, scenario, variant, "peak_joint_speed")
    ours_e = dict(err).get(OURS, math.nan)
    ours_s = dict(speed).get(OURS, math.nan)
    if math.isnan(ours_e):
        return f"- `{scenario}`: the filtered inverse did not finish ({variant})."
    best_m, best_e = err[0]
    rank = 1 + sum(1 for _, v in err if not _is_lowest(ours_e, v) and v < ours_e)
    if _is_lowest(ours_e, best_e):
        tied = [label(m) for m, v in err if m != OURS and _is_lowest(v, best_e)]
        acc = f"lowest RMS error, {fmt(ours_e)} mm" + (f" (tied with {_join(tied)})" if tied else "")
    else:
        acc = (
            f"RMS error {fmt(ours_e)} mm, rank {rank} of {len(err)} "
            f"(lowest: {label(best_m)}, {fmt(best_e)} mm; ours {fmt(ours_e / best_e)} × that)"
        )
    sbest_m, sbest = speed[0]
    if _is_lowest(ours_s, sbest):
        spd = f"the lowest peak joint speed, {fmt(ours_s)} rad/s"
    else:
        spd = f"peak joint speed {fmt(ours_s)} rad/s (lowest: {label(sbest_m)}, {fmt(sbest)})"
    worst_m, worst_s = speed[-1]
    spd += f"; highest: {label(worst_m)}, {fmt(worst_s)} rad/s" if worst_m != OURS else "; the highest of all"
    return f"- `{scenario}`: {acc}; {spd}."


def count_lowest(df: Any, variant: str, column: str, scale: float = 1.0) -> tuple[list[str], list[str]]:
    """Scenarios of ``variant`` where ours is / is not the lowest (within :data:`TIE`)."""
    yes: list[str] = []
    no: list[str] = []
    for s in dict.fromkeys(df["scenario"]):
        r = ranking(df, s, variant, column, scale)
        if not r:
            continue
        ours = dict(r).get(OURS, math.nan)
        (yes if not math.isnan(ours) and _is_lowest(ours, r[0][1]) else no).append(str(s))
    return yes, no


def suite_claims(df: Any) -> list[str]:
    """The default suite's readings (docs/benchmark.md, "What it shows")."""
    s = _suite(df)
    out: list[str] = []
    variants = [v for v in ("clean", "noise", "delay") if v in set(s["variant"])]
    if "clean" in variants:
        yes, no = count_lowest(s, "clean", "rms_error_m", 1e3)
        n = len(yes) + len(no)
        out.append(
            "**Ideal plant, clean** (rows `clean`, every method's limits off): the filtered inverse has the "
            f"lowest RMS error on {len(yes)} of the {n} scenarios"
            + (f" ({_join([f'`{x}`' for x in yes])})" if yes else "")
            + "; per scenario:"
        )
        out.append("")
        out += [scenario_reading(s, sc, "clean") for sc in dict.fromkeys(s["scenario"])]
        out.append("")
    counts = []
    for v in variants:
        yes, no = count_lowest(s, v, "rms_error_m", 1e3)
        ys, ns = count_lowest(s, v, "peak_joint_speed")
        counts.append(
            f"`{v}`: lowest RMS error on {len(yes)} of {len(yes) + len(no)}, "
            f"lowest peak joint speed on {len(ys)} of {len(ys) + len(ns)}"
        )
    if counts:
        out.append("**Per variant** (ideal plant, same scenarios): " + "; ".join(counts) + ".")
        out.append("")
    out += physics_suite_claims(s)
    us = s[(s["variant"] == "clean") & s["us_per_step"].notna()]
    if not us.empty:
        per = us.groupby("method")["us_per_step"]
        lo, hi = per.min(), per.max()
        rng = [f"{label(m)} {lo[m]:.0f}–{hi[m]:.0f}" for m in _methods(us)]
        out.append(
            "**Cost** (µs per controller step, median per run, rows `clean`; wall-clock timings on a shared "
            "machine, under the load run.json gives, so only their order is meaningful): " + "; ".join(rng) + "."
        )
    return out


def map_claims(df: Any) -> list[str]:
    """The Γ × dt map: per scenario, the cells where ours beats the paper's DLS at the same dt."""
    m = df[(df["group"] == "map") & (df["status"] == "ok")]
    out = []
    for sc in dict.fromkeys(m["scenario"]):
        sub = m[m["scenario"] == sc]
        dls = sub[sub["method"] == "dls"].set_index("dt")
        ours = sub[sub["method"] == OURS]
        cells = better = gentle = 0
        worst = (0.0, math.nan, math.nan)
        for _, r in ours.iterrows():
            if r["dt"] not in dls.index:
                continue
            d = dls.loc[r["dt"]]
            ratio = float(r["rms_error_m"]) / float(d["rms_error_m"])
            cells += 1
            better += ratio < 1.0
            gentle += ratio < 1.0 and float(r["peak_joint_speed"]) <= float(d["peak_joint_speed"])
            if ratio > worst[0]:
                worst = (ratio, float(r["gamma"]), float(r["dt"]))
        if not cells:
            continue
        text = (
            f"- `{sc}`: the filtered inverse's RMS error is below DLS's in {better} of {cells} cells, {gentle} of "
            f"them with no higher peak joint speed"
        )
        if worst[0] >= 1.0:
            text += (
                f"; its worst cell: Γ = {worst[1]:.3g}, dt = {1e3 * worst[2]:g} ms, {fmt(worst[0])} × DLS's error"
            )
        out.append(text + ".")
    return out


def fault_counts(s: Any, variant: str) -> dict[str, tuple[int, int]]:
    """method → (runs a safety stop ended, runs) on ``variant``."""
    rows = s[s["variant"] == variant]
    return {m: (int(_faulted(g).sum()), len(g)) for m, g in rows.groupby("method")}


def _fault_sentence(s: Any, variant: str) -> str:
    counts = fault_counts(s, variant)
    order = [m for m in _methods(s[s["variant"] == variant])]
    fewest = min(c for c, _ in counts.values())
    best = [label(m) for m in order if counts[m][0] == fewest]
    n = max(t for _, t in counts.values())
    cells = ", ".join(f"{label(m)} {counts[m][0]}" for m in order)
    lead = (
        f"the filtered inverse alone has the fewest ({fewest} of {n})"
        if best == [label(OURS)]
        else f"the fewest: {_join(best)} ({fewest} of {n})"
    )
    return f"runs a safety stop ended, of {n}: {cells} — {lead}"


def physics_suite_claims(s: Any) -> list[str]:
    """Faults and accuracy of the default suite's physics variants (limits on)."""
    lines = []
    for v in ("physics", "physics-noise", "physics-delay"):
        if v not in set(s["variant"]):
            continue
        yes, no = count_lowest(s, v, "rms_error_m", 1e3)
        finished = _ok(s[(s["variant"] == v) & (s["method"] == OURS)])
        lines.append(
            f"- `{v}`: {_fault_sentence(s, v)}. Among the runs that finished, the filtered inverse has the lowest "
            f"RMS error on {len(yes)} of {len(yes) + len(no)} scenarios (it finished {len(finished)})."
        )
    if not lines:
        return []
    head = "**Physics plant, real-arm defaults** (rows `physics*`, joint limits on; faults table of table.md):"
    return [head, "", *lines, ""]


def family_summary(df: Any) -> list[dict[str, Any]]:
    """Per family: paths, tie band, our median / p90 RMS error [mm], and per other method its
    median and wins / ties / losses against ours (as :func:`report.family_table`)."""
    fam = df[df["group"] == "family"]
    out: list[dict[str, Any]] = []
    for scenario in dict.fromkeys(fam["scenario"]):
        band = report.tie_band(df, scenario, "rms_error_m")
        sub = fam[fam["scenario"] == scenario]

        def values(m: str, sub: Any = sub) -> Any:
            r = sub[sub["method"] == m].set_index("path_seed")
            return r["rms_error_m"].where(r["status"] == "ok", math.inf).astype(float) * 1e3

        ref = values(OURS)
        others: list[dict[str, Any]] = []
        for m in _methods(sub):
            if m == OURS:
                continue
            x = values(m)
            a, b = x.align(ref, join="inner")
            tie = (np.isinf(a) & np.isinf(b)) | ((a - b).abs() / np.maximum(a, b) <= band)
            wtl = (int(((a < b) & ~tie).sum()), int(tie.sum()), int(((a > b) & ~tie).sum()))
            others.append({"method": m, "median": float(np.median(x)), "wtl": wtl})
        paths = int(sub["path_seed"].nunique())
        out.append(
            {
                "scenario": str(scenario),
                "paths": paths,
                "band": band,
                "median": float(np.median(ref)),
                "p90": float(np.percentile(ref, 90, method="higher")),
                "others": others,
                "beat": [o["method"] for o in others if o["wtl"][0] > paths / 2],
                "lost": [o["method"] for o in others if o["wtl"][2] > paths / 2],
            }
        )
    return out


def family_claims(df: Any) -> list[str]:
    """Per family: our median and p90, and every method's median and wins / ties / losses against ours."""
    out = []
    for f in family_summary(df):
        parts = "; ".join(
            f"{label(o['method'])} {fmt(o['median'])} mm ({o['wtl'][0]} / {o['wtl'][1]} / {o['wtl'][2]})"
            for o in f["others"]
        )
        verdict = []
        if f["beat"]:
            verdict.append(
                f"More accurate than the filtered inverse on most paths: {_join([label(m) for m in f['beat']])}."
            )
        if f["lost"]:
            verdict.append(f"Less accurate on most paths: {_join([label(m) for m in f['lost']])}.")
        out.append(
            f"- `{f['scenario']}` ({f['paths']} paths, tie band {100 * f['band']:.2g} %): the filtered inverse's "
            f"median RMS error {fmt(f['median'])} mm (p90 {fmt(f['p90'])}); the others' medians and wins / ties / "
            "losses "
            f"against it: {parts}. " + " ".join(verdict)
        )
    return [line.rstrip() for line in out]


def physics_claims(df: Any) -> list[str]:
    """The physics run's readings (docs/physics-benchmark.md, "What the numbers say")."""
    s = _suite(df)
    out: list[str] = []
    if "physics" in set(s["variant"]):
        out.append(
            "**Real-arm defaults on the physics plant** (faults table, row `physics`): "
            f"{_fault_sentence(s, 'physics')}."
        )
        out.append("")
        faults = s[(s["variant"] == "physics") & _faulted(s)]
        for sc in dict.fromkeys(s["scenario"]):
            f = faults[faults["scenario"] == sc]
            ours = _cell(s, sc, "physics", OURS, "rms_error_m") * 1e3
            err = ranking(s, sc, "physics", "rms_error_m", 1e3)
            text = f"- `{sc}`: "
            if f.empty:
                text += "no method faulted"
            else:
                causes = f.groupby("fault").size()
                t0, t1 = f["fault_time_s"].min(), f["fault_time_s"].max()
                when = f"t = {t0:.3f} s" if t0 == t1 else f"t = {t0:.3f}–{t1:.3f} s"
                text += (
                    f"{len(f)} of {len(s[(s['variant'] == 'physics') & (s['scenario'] == sc)])} runs faulted "
                    f"at {when} (" + ", ".join(f"{c} {k}" for c, k in causes.items()) + ")"
                )
            if math.isnan(ours):
                text += "; the filtered inverse faulted."
            else:
                better = [(m, v) for m, v in err if m != OURS and not _is_lowest(ours, v) and v < ours]
                text += f"; the filtered inverse finished, RMS error {fmt(ours)} mm"
                if better:
                    text += "; finished closer: " + ", ".join(f"{label(m)} {fmt(v)} mm" for m, v in better) + "."
                elif len(err) == 1:
                    text += ", the only run that finished."
                else:
                    text += ", the lowest of the runs that finished."
            out.append(text)
        out.append("")
    if "clean" in set(s["variant"]):
        yes, no = count_lowest(s, "clean", "rms_error_m", 1e3)
        ys, _ = count_lowest(s, "clean", "peak_joint_speed")
        out.append(
            "**Ideal plant** (rows `clean`, limits off): the filtered inverse has the lowest RMS error on "
            f"{len(yes)} of {len(yes) + len(no)} scenarios and the lowest peak joint speed on {len(ys)}:"
        )
        out.append("")
        out += [scenario_reading(s, sc, "clean") for sc in dict.fromkeys(s["scenario"])]
        out.append("")
    if "physics-nolimits" in set(s["variant"]):
        f = s[(s["variant"] == "physics-nolimits") & (s["method"] == OURS) & _faulted(s)]
        why = "; ".join(
            f"{r['fault']} on `{r['fault_joint']}` at {r['fault_time_s']:.3f} s (`{r['scenario']}`)"
            for _, r in f.iterrows()
        )
        out.append(
            "**Every method's limits off** (row `physics-nolimits`, the first round's setting, now with the "
            "stops): "
            f"{_fault_sentence(s, 'physics-nolimits')}" + (f"; the filtered inverse's: {why}" if why else "") + "."
        )
    return out


def stops_claims(stops: Any) -> list[str]:
    """Readings of the stops table (``servo_stops.py``'s stops.csv: the stops off, what they would see)."""
    out: list[str] = []
    ours = stops[(stops["method"] == OURS) & (stops["limits"] == "on") & (stops["stops"] == "off")]
    if not ours.empty:
        clean = ours[ours["exceeds"] == "none"]

        def peak(col: str, unit: str) -> str:
            k = ours[col].idxmax()
            return f"{fmt(float(ours.loc[k, col]))}{unit} (`{ours.loc[k, 'scenario']}`)"

        out.append(
            "- the filtered inverse with its limits on exceeds none of the default stop limits on "
            f"{len(clean)} of {len(ours)} real-arm scenarios"
            + (
                f" (it exceeds them on {_join([f'`{x}`' for x in ours[ours['exceeds'] != 'none']['scenario']])})"
                if len(clean) < len(ours)
                else ""
            )
            + f"; its largest measured speed ratio {peak('speed_ratio', '')}, following error "
            f"{peak('following_error_rad', ' rad')}, torque rate {peak('torque_rate_per_s', '/s')};"
        )
    dls = stops[(stops["method"] == "dls") & (stops["limits"] == "on") & (stops["stops"] == "off")]
    over = dls[dls["exceeds"] != "none"]
    if not over.empty:
        parts = []
        for _, r in over.iterrows():
            mine = ours[ours["scenario"] == r["scenario"]]
            cmp = ""
            if not mine.empty:
                o = float(mine.iloc[0]["rms_mm"])
                cmp = f", RMS {fmt(r['rms_mm'])} mm against the filtered inverse's {fmt(o)} mm" + (
                    " (closer)" if r["rms_mm"] < o else ""
                )
            parts.append(f"`{r['scenario']}`: {r['exceeds']}{cmp}")
        out.append("- DLS with its limits on exceeds: " + "; ".join(parts) + ";")
    old = stops[(stops["method"] == "dls") & (stops["limits"] == "off") & (stops["anti_windup"] == "off")]
    if not old.empty:
        i = old["speed_ratio"].idxmax()
        out.append(
            "- DLS with its limits off on the first round's servo (anti-windup off) reaches "
            f"{fmt(old.loc[i, 'speed_ratio'])} × "
            f"its speed limit on `{old.loc[i, 'scenario']}` (RMS {fmt(old.loc[i, 'rms_mm'])} mm);"
        )
    judge = stops[stops["effort_scale"] < 1.0]
    on, off = judge[judge["stops"] == "on"], judge[judge["stops"] == "off"]
    if not on.empty and not off.empty:
        a, b = on.iloc[0], off.iloc[0]
        out.append(
            f"- a deliberately saturated arm (`{a['scenario']}`, {label(str(a['method']))} with its limits off, "
            f"torque limits × {a['effort_scale']:g}, anti-windup on) with the stops on ends `{a['end']}`; "
            f"with them off it reaches {fmt(b['speed_ratio'])} × its speed limit and a following error of "
            f"{fmt(b['following_error_rad'])} rad."
        )
    return out


def readme_claims(suite: Any, families: Any | None = None) -> list[str]:
    """Two or three sentences for the README, each naming the rows and settings it comes from."""
    s = _suite(suite)
    out = []
    yes, no = count_lowest(s, "clean", "rms_error_m", 1e3)
    ys, ns = count_lowest(s, "clean", "peak_joint_speed")
    out.append(
        "On the ideal plant (clean, limits off) the filtered inverse has the lowest RMS tip error on "
        f"{len(yes)} of {len(yes) + len(no)} singular scenarios and the lowest peak joint speed on {len(ys)} of "
        f"{len(ys) + len(ns)}."
    )
    if "physics" in set(s["variant"]):
        counts = fault_counts(s, "physics")
        n = max(t for _, t in counts.values())
        none = [m for m in _methods(s) if counts.get(m, (1, 0))[0] == 0]
        some = {m: c for m, (c, _) in counts.items() if c > 0}
        text = (
            "On the MuJoCo plant with the real-arm defaults (joint limits on; a servo with anti-windup and "
            f"safety stops), no run of {_join([('the ' if m == OURS else '') + label(m) for m in none], 'or')} "
            "was ended by a safety stop"
        )
        if some:
            text += (
                f", while the {len(some)} other methods were stopped on {min(some.values())}–{max(some.values())} "
                f"of the {n} scenarios"
            )
        out.append(text + ".")
    if families is not None:
        groups: dict[tuple[str, ...], list[str]] = {}
        paths = 0
        for f in family_summary(families):
            groups.setdefault(tuple(f["beat"]), []).append(f"`{f['scenario']}`")
            paths = max(paths, f["paths"])
        bits = []
        for beat, fams in groups.items():
            if beat:
                bits.append(f"{_join([label(m) for m in beat])} track more closely on most paths of {_join(fams)}")
            else:
                bits.append(f"no method is more accurate on most paths of {_join(fams)}")
        if bits:
            out.append(
                f"Over {paths} seeded paths per family (ideal plant, sensor noise, ties within the re-seeding "
                "noise), " + "; ".join(bits) + "."
            )
    return [" ".join(out)]
