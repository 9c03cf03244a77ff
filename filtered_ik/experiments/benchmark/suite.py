"""One call runs a benchmark sweep and writes everything: ``filtered-ik benchmark`` calls this."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ...errors import InvalidParameterError
from . import report
from .sweep import default_specs, run_sweep, write_results, write_text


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
) -> dict[str, Path]:
    """Run the suite (:func:`~filtered_ik.experiments.benchmark.sweep.default_specs`) and
    write ``out``/table.csv, table.parquet, table.md, run.json, series.json and plots/.

    Args:
        out: Output folder (created; must not be an existing file).
        methods, scenario_ids, variants: Subsets (default: all available / the default suite).
        jobs: Local worker processes; ``scheduler``: Dask scheduler address instead.
        with_map: Also run the Γ × dt map.
        limits: Joint limits for every method (:attr:`~filtered_ik.experiments.benchmark.sweep.RunSpec.limits`).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(f"--out '{out}' exists and is not a folder; give a folder to write into")
    kwargs = {} if variants is None else {"variants": tuple(variants)}
    specs = default_specs(methods, scenario_ids, with_map=with_map, limits=limits, **kwargs)
    if not specs:
        raise InvalidParameterError("the chosen methods and scenarios give no runs")
    start = time.perf_counter()
    results = run_sweep(specs, jobs=jobs, scheduler=scheduler, progress=progress)
    elapsed = time.perf_counter() - start
    paths = write_results(results, out, elapsed)
    return paths | write_report(out)


def write_report(out: str | Path) -> dict[str, Path]:
    """(Re)write ``out``/table.md and plots/ from the table.parquet, series.json and run.json
    that :func:`run_benchmark` wrote there."""
    import pandas as pd

    out = Path(out)
    try:
        df = pd.read_parquet(out / "table.parquet")
        info = json.loads((out / "run.json").read_text(encoding="utf-8"))
        series = json.loads((out / "series.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InvalidParameterError(f"'{out}' holds no complete benchmark results: {exc}") from None
    paths = {"table": write_text(out / "table.md", report.table_markdown(df, info), "table.md")}
    plots = report.plot_scenarios(series, out / "plots") + report.plot_gamma_dt_map(df, out / "plots")
    for i, p in enumerate(plots):
        paths[f"plot{i}"] = p
    return paths
