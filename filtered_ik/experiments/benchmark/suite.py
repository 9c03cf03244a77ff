"""One call runs a benchmark sweep and writes everything: ``filtered-ik benchmark`` calls this."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ...atomic import check_names, move_into
from ...errors import InvalidParameterError, OutputError
from . import report
from .sweep import (
    RunResult,
    code_commit,
    default_specs,
    parse_scheduler,
    read_results,
    run_sweep,
    saved_results,
    spec_key,
    write_results,
    write_text,
)


def run_benchmark(
    out: str | Path,
    methods: Sequence[str] | None = None,
    scenario_ids: Sequence[str] | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    variants: Sequence[str] | None = None,
    with_map: bool = True,
    progress: Callable[[str], None] | None = None,
    limits: Sequence[str] = (),
    reuse: str | Path | None = None,
    rerun: Sequence[str] = (),
) -> dict[str, Path]:
    """Run the suite (:func:`~filtered_ik.experiments.benchmark.sweep.default_specs`) and
    write ``out``/table.csv, table.parquet, table.md, run.json, series.json and plots/.

    Args:
        out: Output folder (created; must not be an existing file).
        methods, scenario_ids, variants: Subsets (default: all available / the default suite).
        jobs: Local worker processes; ``scheduler``: Dask scheduler address instead.
        with_map: Also run the Γ × dt map.
        limits: Joint limits for every method (:attr:`~filtered_ik.experiments.benchmark.sweep.RunSpec.limits`).
        reuse: A folder an earlier run wrote: its rows of the same specs are kept instead of run
            again (:func:`~filtered_ik.experiments.benchmark.sweep.saved_results`), except those
            of the methods in ``rerun``; run.json says how many and from which commit.
    """
    out = check_out_folder(out)
    check_names(out, OUTPUT_NAMES, "benchmark output", folders=("plots",))  # a planted link refused first
    kwargs = {} if variants is None else {"variants": tuple(variants)}
    specs = default_specs(methods, scenario_ids, with_map=with_map, limits=limits, **kwargs)  # every name checked
    if not specs:
        raise InvalidParameterError("the chosen methods and scenarios give no runs")
    if isinstance(scheduler, str):
        parse_scheduler(scheduler)
    if rerun and reuse is None:
        raise InvalidParameterError(
            "rerun (--rerun) names methods to run again among reused rows: give reuse (--reuse DIR)"
        )
    unknown = sorted(set(rerun) - {s.method for s in specs}) if rerun else []
    if unknown:
        raise InvalidParameterError(
            f"rerun (--rerun) names {', '.join(unknown)}, not a method of this benchmark "
            f"({', '.join(sorted({s.method for s in specs}))})"
        )
    extra: dict[str, Any] = {"commit": code_commit()}  # the code that runs: HEAD now, not when writing
    start = time.perf_counter()
    if reuse is None:
        results = run_sweep(specs, jobs=jobs, scheduler=scheduler, progress=progress)
        elapsed = time.perf_counter() - start
    else:
        saved: dict[Any, RunResult]
        saved, old = saved_results(Path(reuse))
        saved = {k: v for k, v in saved.items() if k[1] not in set(rerun)}
        todo = [s for s in specs if spec_key(s) not in saved]
        fresh = iter(run_sweep(todo, jobs=jobs, scheduler=scheduler, progress=progress)) if todo else iter(())
        elapsed = time.perf_counter() - start
        results = [saved[spec_key(s)] if spec_key(s) in saved else next(fresh) for s in specs]
        extra["reused"] = (
            f"{len(specs) - len(todo)} rows reused from {Path(reuse).name}/ "
            f"(commit {old.get('commit', 'unknown')}), {len(todo)} run here in {elapsed:.0f} s"
        )
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".benchmark-", dir=out))
    try:  # the whole set is written beside the old one, then moved into place
        write_results(results, staging, elapsed, extra)
        write_report(staging)
        return publish(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def check_out_folder(out: str | Path) -> Path:
    """``out`` as a folder a benchmark can write into, checked before the sweep runs:
    refused (:class:`~filtered_ik.errors.OutputError`) when it is a file, a dangling link,
    under a file, or on a folder that refuses new files."""
    text = str(out)
    if not text.strip():
        raise OutputError("--out is empty; give a folder to write into")
    p = Path(out).expanduser()
    if p.is_symlink() and not p.exists():
        raise OutputError(
            f"--out '{p}' is a dangling symbolic link (to '{os.readlink(p)}'); remove it or give a folder"
        )
    if p.exists() and not p.is_dir():
        raise OutputError(f"--out '{p}' exists and is not a folder; give a folder to write into")
    existing = p
    while not existing.exists():
        if existing.is_symlink():
            raise OutputError(f"--out '{p}': '{existing}' is a dangling symbolic link")
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"--out '{p}': '{existing}' is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".filtered-ik-probe.", dir=existing)
    except OSError as exc:
        raise OutputError(
            f"cannot write into --out '{p}': '{existing}' refuses new files ({exc.strerror})"
        ) from None
    os.close(fd)
    os.unlink(probe)
    return p


def publish(staging: Path, out: Path) -> dict[str, Path]:
    """Move every file of ``staging`` to the same place under ``out`` (renames on one file
    system: they need no space, so a full disk fails while staging, leaving the old set)."""
    moved: dict[str, Path] = {}
    files = sorted(f for f in staging.rglob("*") if f.is_file())
    for f in files:
        rel = f.relative_to(staging)
        # folders below out opened O_NOFOLLOW (a planted plots/ link refused), the entry at the
        # name replaced by the rename (a planted link replaced, never followed)
        moved[rel.as_posix()] = move_into(f, out, out / rel)
    names = {
        "table.csv": "csv",
        "table.parquet": "parquet",
        "series.json": "series",
        "run.json": "run",
        "table.md": "table",
    }
    paths = {names.get(k, f"plot{i}"): v for i, (k, v) in enumerate(moved.items())}
    return paths


#: What :func:`run_benchmark` writes into its folder (names it picks: never followed if links).
OUTPUT_NAMES = ("table.csv", "table.parquet", "series.json", "run.json", "table.md", "plots")


def write_report(out: str | Path) -> dict[str, Path]:
    """(Re)write ``out``/table.md and plots/ from the table.parquet, series.json and run.json
    that :func:`run_benchmark` wrote there."""
    out = Path(out)
    df, series, info = read_results(out)
    paths = {"table": write_text(out / "table.md", report.table_markdown(df, info), "table.md", inside=out)}
    plots = report.plot_scenarios(series, out / "plots", inside=out)
    plots += report.plot_gamma_dt_map(df, out / "plots", inside=out)
    for i, p in enumerate(plots):
        paths[f"plot{i}"] = p
    return paths
