"""Benchmark results read back from disk (``filtered-ik benchmark --reuse DIR``,
``scripts/benchmark_families.py --merge FILE`` and ``--report-only``): checked as data before a
row of them is used.

A results folder is someone's files (docs/threat-model.md, "shared file"): each of
``table.parquet``, ``series.json``, ``run.json`` (or a family ``table.csv``) must be a regular
file, not a symbolic link, FIFO or device (opened with ``O_NOFOLLOW | O_NONBLOCK``: a FIFO
cannot hang the read), under a size cap, UTF-8 where it is text; the Parquet footer's row count
and uncompressed size are checked before the table is decoded. The table must have exactly the
columns this code writes (:data:`RESULT_COLUMNS`), text where text goes, numbers where numbers
go (none negative, none beyond :data:`MAX_VALUE`, NaN only where a run can leave one, ``inf``
only in ``recovery_s``), ``completed`` in [0, 1], a control period in
[:data:`~filtered_ik.validation.MIN_DT`, :data:`~filtered_ik.validation.MAX_DT`] and no two rows
of the same run. Anything else is one :class:`~filtered_ik.errors.InvalidParameterError`
naming the file and what is wrong (the CLI: exit 2, one line) — never a table made of rows
that could not have come from a run.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InvalidParameterError
from ...validation import MAX_DT, MIN_DT

#: The columns of a results table, in the order
#: :func:`~filtered_ik.experiments.benchmark.sweep.run_one` writes them.
RESULT_COLUMNS = (
    "group", "method", "scenario", "variant", "robot", "task", "dt", "lam", "noise_rad", "delay_ticks", "plant",
    "limits", "stops", "params", "gamma", "seed", "completed", "status", "fault", "fault_joint", "fault_time_s",
    "saturated_share", "rms_error_m", "max_error_m", "rms_rot_error_rad", "peak_joint_speed", "peak_command_speed",
    "peak_speed_ratio", "peak_joint_accel", "chatter_hz", "position_violation_s", "velocity_violation_s",
    "recovery_s", "us_per_step", "run_s",
)  # fmt: skip
#: Columns holding text (the rest hold numbers).
TEXT_COLUMNS = frozenset(
    ("group", "method", "scenario", "variant", "robot", "task", "plant", "limits", "stops", "params", "status",
     "fault", "fault_joint")
)  # fmt: skip
#: Text columns that may be empty (an empty cell of a CSV reads as missing).
OPTIONAL_TEXT = frozenset(("params", "fault", "fault_joint"))
#: Number columns every run fills (the rest may be NaN: a run too short for the metric, no Γ).
REQUIRED_NUMBERS = frozenset(("dt", "lam", "noise_rad", "delay_ticks", "seed", "completed", "run_s"))
#: Number columns that are whole numbers.
INTEGER_COLUMNS = frozenset(("delay_ticks", "seed", "path_seed"))
#: The one column a run can fill with +inf (never recovered).
INFINITE_OK = frozenset(("recovery_s",))
#: Largest magnitude of a number in a results table: a run that overflows is stopped (its
#: status says so) before its metrics get near float64's 1.8e308; 1e308 is a corrupted cell.
MAX_VALUE = 1e300
#: Largest text cell [characters].
MAX_TEXT = 400
#: Largest results file read [bytes]: a suite table is ~0.3 MB, its series ~2 MB.
MAX_FILE_BYTES = {"table.parquet": 64 * 2**20, "series.json": 256 * 2**20, "run.json": 2**20, "csv": 64 * 2**20}
#: Most rows (and series) in a results table.
MAX_ROWS = 1_000_000


def read_file(path: Path, cap: int, what: str) -> bytes:
    """The bytes of ``path``, a regular file (not a link, FIFO or device) of at most ``cap``
    bytes, else one :class:`InvalidParameterError` saying which and what it is."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        if path.is_symlink():
            raise InvalidParameterError(
                f"'{path}' is a symbolic link; {what} must be a regular file (copy the file in place)"
            ) from None
        raise InvalidParameterError(f"cannot read {what} '{path}': {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InvalidParameterError(f"'{path}' is not a regular file; {what} must be one")
        if st.st_size > cap:
            raise InvalidParameterError(
                f"'{path}' holds {st.st_size / 1e6:.1f} MB, over the {cap / 1e6:.0f} MB a {what} may hold"
            )
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(cap + 1)
    except OSError as exc:
        raise InvalidParameterError(f"cannot read {what} '{path}': {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if len(data) > cap:
        raise InvalidParameterError(f"'{path}' grew past the {cap / 1e6:.0f} MB a {what} may hold while read")
    return data


def _json(path: Path, what: str) -> Any:
    data = read_file(path, MAX_FILE_BYTES.get(path.name, 2**20), what)
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InvalidParameterError(f"'{path}' is not UTF-8 text (byte {exc.start}); {what} is JSON") from None
    except (ValueError, RecursionError) as exc:
        raise InvalidParameterError(f"'{path}' is not valid JSON ({str(exc)[:80]}); {what} is JSON") from None


def _parquet(path: Path) -> Any:
    import pandas as pd
    import pyarrow.parquet as pq

    data = read_file(path, MAX_FILE_BYTES["table.parquet"], "results table")
    try:
        meta = pq.ParquetFile(io.BytesIO(data)).metadata
        rows = int(meta.num_rows)
        unpacked = sum(int(meta.row_group(i).total_byte_size) for i in range(meta.num_row_groups))
    except Exception as exc:  # pyarrow's errors are many kinds (ArrowInvalid, OSError, ...): all "not Parquet"
        raise InvalidParameterError(f"'{path}' is not a Parquet table ({type(exc).__name__})") from None
    if rows > MAX_ROWS or unpacked > 8 * MAX_FILE_BYTES["table.parquet"]:
        raise InvalidParameterError(
            f"'{path}' claims {rows} rows ({unpacked / 1e6:.0f} MB unpacked), over the {MAX_ROWS} rows / "
            f"{8 * MAX_FILE_BYTES['table.parquet'] / 1e6:.0f} MB a results table may hold"
        )
    try:
        return pd.read_parquet(io.BytesIO(data))
    except Exception as exc:
        raise InvalidParameterError(f"'{path}' is not a readable Parquet table ({type(exc).__name__})") from None


def check_table(df: Any, source: Path, extra: tuple[str, ...] = ()) -> Any:
    """``df`` (a results table read from ``source``) checked against the layout this code
    writes (module doc; ``extra``: more number columns, e.g. a family's ``path_seed``), with
    empty optional text as ``""``; else one :class:`InvalidParameterError`."""
    import pandas as pd

    def bad(why: str) -> InvalidParameterError:
        return InvalidParameterError(f"'{source}' is not a filtered-ik benchmark results table: {why}")

    want = (*RESULT_COLUMNS, *extra)
    cols = [str(c) for c in df.columns]
    missing = [c for c in want if c not in cols]
    unknown = [c for c in cols if c not in want]
    if missing:
        raise bad(f"no column {', '.join(missing[:4])}"[:160] + " (written by another version? run it again)")
    if unknown or len(cols) != len(set(cols)):
        raise bad(f"unknown or repeated column {', '.join(unknown[:4]) or 'name'}"[:160])
    if len(df) == 0 or len(df) > MAX_ROWS:
        raise bad(f"{len(df)} rows (1 to {MAX_ROWS})")
    out = {}
    for c in want:
        col = df[c]
        if c in TEXT_COLUMNS:
            values = col.tolist()
            for v in values:
                empty = v is None or (isinstance(v, float) and math.isnan(v))
                if empty and c in OPTIONAL_TEXT:
                    continue
                if not isinstance(v, str) or (not v and c not in OPTIONAL_TEXT) or len(v) > MAX_TEXT:
                    raise bad(
                        f"column {c} must hold {'text' if c in OPTIONAL_TEXT else 'non-empty text'}, got {v!r:.40}"
                    )
            out[c] = ["" if not isinstance(v, str) else v for v in values]
            continue
        if col.dtype.kind not in "iuf":
            raise bad(f"column {c} must hold numbers, got {col.dtype} (e.g. {col.iloc[0]!r:.40})")
        x = col.to_numpy(dtype=float)
        nan = np.isnan(x)
        if (c in REQUIRED_NUMBERS or c in extra) and nan.any():
            raise bad(f"column {c} must be filled on every row (row {int(np.argmax(nan))} is empty or NaN)")
        v = x[~nan]
        if (v < 0).any():
            raise bad(f"column {c} holds {float(v[v < 0][0]):g}; its values are ≥ 0")
        big = np.isinf(v) if c in INFINITE_OK else np.zeros(v.shape, bool)
        if (np.abs(v[~big]) > MAX_VALUE).any():
            raise bad(f"column {c} holds {float(v[~big][np.abs(v[~big]) > MAX_VALUE][0]):g}, beyond {MAX_VALUE:g}")
        if c in INTEGER_COLUMNS and (v != np.round(v)).any():
            raise bad(f"column {c} must hold whole numbers")
        out[c] = col
    table = pd.DataFrame(out)
    if ((table["completed"] > 1.0) | (table["dt"] < MIN_DT) | (table["dt"] > MAX_DT)).any():
        raise bad(f"completed must be in [0, 1] and dt in [{MIN_DT:g}, {MAX_DT:g}] s on every row")
    key = ["group", "method", "scenario", "variant", "dt", "params", "seed", *extra]
    if table.duplicated(subset=key).any():
        row = int(np.argmax(table.duplicated(subset=key).to_numpy()))
        raise bad(
            f"row {row} repeats the run of an earlier row "
            f"({table['method'].iloc[row]} on {table['scenario'].iloc[row]})"
        )
    return table


def _check_series(series: object, source: Path) -> dict[str, dict[str, list[float]]]:
    def bad(why: str) -> InvalidParameterError:
        return InvalidParameterError(f"'{source}' is not a benchmark series file: {why}")

    if not isinstance(series, dict) or len(series) > MAX_ROWS:
        raise bad(f"it is a JSON {type(series).__name__}, not an object of series")
    for key, value in series.items():
        if key.count("|") != 2 or not isinstance(value, dict) or set(value) != {"t", "error", "joint_speed"}:
            raise bad(f"entry {key!r:.60} must map 'scenario|method|variant' to t, error, joint_speed lists")
        lengths = set()
        for name, xs in value.items():
            ok = isinstance(xs, list) and all(type(x) in (int, float) and math.isfinite(x) and x >= 0 for x in xs)
            if not ok:
                raise bad(f"{key!r:.60}: {name} must be a list of finite numbers ≥ 0")
            lengths.add(len(xs))
        if len(lengths) != 1:
            raise bad(f"{key!r:.60}: t, error and joint_speed must have the same length")
    return series


def read_results(folder: Path, purpose: str = "") -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """The checked table (a pandas DataFrame), series and run.json of a results folder
    (module doc), or one :class:`InvalidParameterError` naming the file (``purpose``: e.g.
    ``" to reuse"``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidParameterError(f"'{folder}' holds no complete benchmark results{purpose}: not a folder")
    try:
        df = check_table(_parquet(folder / "table.parquet"), folder / "table.parquet")
        series = _check_series(_json(folder / "series.json", "results series"), folder / "series.json")
        info = _json(folder / "run.json", "results run.json")
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"'{folder}' holds no complete benchmark results{purpose}: {exc}") from None
    if not isinstance(info, dict) or not isinstance(info.get("commit", ""), str):
        raise InvalidParameterError(
            f"'{folder}' holds no complete benchmark results{purpose}: run.json must be a JSON object "
            "(its commit a string)"
        )
    return df, series, info


def read_family_table(path: Path) -> Any:
    """A family sweep's ``table.csv`` (``scripts/benchmark_families.py``), checked as
    :func:`check_table` with its ``path_seed`` column and groups ``family``/``reseed``."""
    import pandas as pd

    path = Path(path)
    data = read_file(path, MAX_FILE_BYTES["csv"], "family results table")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidParameterError(f"'{path}' is not UTF-8 text (byte {exc.start}); a results table is") from None
    try:
        df = pd.read_csv(io.StringIO(text), keep_default_na=False, na_values=[""])
    except Exception as exc:  # pandas' parser errors are of several kinds: all "not a table"
        raise InvalidParameterError(
            f"'{path}' is not a CSV table ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None
    table = check_table(df, path, extra=("path_seed",))
    if not table["group"].isin(["family", "reseed"]).all():
        raise InvalidParameterError(f"'{path}': a family table's group is 'family' or 'reseed' on every row")
    return table


def read_run_info(path: Path) -> dict[str, Any]:
    """A family sweep's ``run.json`` for ``--report-only``: a JSON object with a number
    ``elapsed_s`` ≥ 0 [s] (and text ``merged``, ``commit`` where given), else one
    :class:`InvalidParameterError`."""
    path = Path(path)
    info: Any = _json(path, "results run.json")
    elapsed = info.get("elapsed_s") if isinstance(info, dict) else None
    ok = isinstance(elapsed, (int, float)) and not isinstance(elapsed, bool) and 0 <= elapsed < math.inf
    if not ok or not all(isinstance(info.get(k, ""), str) for k in ("merged", "commit")):
        raise InvalidParameterError(
            f"'{path}' is not a family run's run.json: a JSON object with elapsed_s ≥ 0 [s] and text merged/commit"
        )
    return dict(info)
