"""Saving and loading :class:`~filtered_ik.simulation.SimulationLog` as CSV and NPZ.

A log of a plant run (``log.physics``) gets the plant's columns after the usual ones (CSV) and
its arrays as ``physics_*`` (NPZ); logs without a plant are written exactly as before.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_atomic
from ..errors import LogSizeError, OutputError
from .log import LOG_ARRAYS, SimulationLog

_DERIVED_FIELDS = ("acceleration", "position_margin", "velocity_margin")
"""Arrays computed from the log (:mod:`filtered_ik.sim.metrics`), stored in the NPZ too."""


def csv_columns(log: SimulationLog) -> list[str]:
    """Column names: ``t, q1…qn, dq1…dqn, error, manipulability, p_x…, pd_x…`` then
    ``rot_error`` (pose tasks), the limit flags ``position_limited``, ``velocity_limited`` and,
    when the run enforced another kind of limit (:func:`has_other_limits`), ``other_limited``,
    the joint accelerations ``ddq1…ddqn``
    (Δu/dt [rad/s²]) and the limit margins ``position_margin`` [rad or m], ``velocity_margin``
    [rad/s] (see :mod:`filtered_ik.sim.metrics`)."""
    n = log.dof
    cols = [
        "t",
        *[f"q{i + 1}" for i in range(n)],
        *[f"dq{i + 1}" for i in range(n)],
        "error",
        "manipulability",
        "p_x",
        "p_y",
        "p_z",
        "pd_x",
        "pd_y",
        "pd_z",
    ]
    if log.meta.get("task") == "pose":
        cols.append("rot_error")
    return [
        *cols,
        "position_limited",
        "velocity_limited",
        *(["other_limited"] if has_other_limits(log) else []),
        *[f"ddq{i + 1}" for i in range(n)],
        "position_margin",
        "velocity_margin",
        *_physics_columns(log),
    ]


def has_other_limits(log: SimulationLog) -> bool:
    """Whether the log gets an ``other_limited`` CSV column: its run enforced a limit that is
    neither position- nor velocity-type (``meta["other_limits"]``, set by
    :func:`~filtered_ik.sim.simulate`) or such a limit changed a command. Runs without one
    (the paper's) keep the columns they always had."""
    return bool(log.meta.get("other_limits")) or bool(log.other_limited.any())


def _physics_columns(log: SimulationLog) -> list[str]:
    """Plant columns: true q ``qt*``, true q̇ ``qdt*``, applied command ``ua*``, torque ``tau*``
    (plants with dynamics), ``saturated``, the plant's tip ``tip_*``, ``error_true`` and
    ``rot_error_true`` (pose tasks)."""
    tr = log.physics
    if tr is None:
        return []
    n = log.dof
    cols = [
        *[f"qt{i + 1}" for i in range(n)],
        *[f"qdt{i + 1}" for i in range(n)],
        *[f"ua{i + 1}" for i in range(n)],
    ]
    if tr.tau.shape[0] == len(log):
        cols += [f"tau{i + 1}" for i in range(n)]
    cols += ["saturated", "tip_x", "tip_y", "tip_z", "error_true"]
    if log.meta.get("task") == "pose":
        cols.append("rot_error_true")
    return cols


def log_table(log: SimulationLog) -> np.ndarray:
    """The log as one (N, columns) float array in :func:`csv_columns` order."""
    parts = [log.t[:, None], log.q, log.dq, log.error[:, None], log.manipulability[:, None], log.p, log.p_des]
    if log.meta.get("task") == "pose":
        parts.append(log.rot_error[:, None])
    parts += [log.position_limited[:, None].astype(float), log.velocity_limited[:, None].astype(float)]
    if has_other_limits(log):
        parts.append(log.other_limited[:, None].astype(float))
    parts += [log.acceleration, log.position_margin[:, None], log.velocity_margin[:, None]]
    tr = log.physics
    if tr is not None:
        parts += [tr.q, tr.qd, tr.u]
        if tr.tau.shape[0] == len(log):
            parts.append(tr.tau)
        parts += [tr.saturated[:, None].astype(float), tr.tip, tr.error[:, None]]
        if log.meta.get("task") == "pose":
            parts.append(tr.rot_error[:, None])
    return np.hstack(parts)


def save_csv(log: SimulationLog, path: str | Path, *, inside: str | Path | None = None) -> Path:
    """Write the log as CSV with a header row (atomically). A partial run gets a comment line.
    ``inside``: the output folder the user named, when this file name was picked by the tool
    (no symbolic link below it is followed, :func:`filtered_ik.atomic.atomic_path`)."""
    cols = csv_columns(log)
    table = log_table(log)
    n = log.dof
    fmt = ["%.6f", *["%.10g"] * (2 * n), "%.10g", "%.10g", *["%.10g"] * 6]
    if "rot_error" in cols:
        fmt.append("%.10g")
    fmt += ["%d"] * (3 if "other_limited" in cols else 2) + ["%.10g"] * (n + 2)
    fmt += ["%d" if c == "saturated" else "%.10g" for c in _physics_columns(log)]

    def writer(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, table, fmt=fmt, delimiter=",")
            if log.partial:
                fh.write(f"# partial: {log.stop_reason}\n")

    return write_atomic(path, writer, "CSV log", inside=inside)


def save_npz(log: SimulationLog, path: str | Path) -> Path:
    """Write every array of the log and its metadata (JSON) to a compressed ``.npz``."""
    meta = {**log.meta, "partial": log.partial, "stop_reason": log.stop_reason}
    arrays = {k: getattr(log, k) for k in LOG_ARRAYS}
    if log.physics is not None:
        from ..plant.base import PER_TICK_FIELDS

        arrays.update({f"physics_{k}": getattr(log.physics, k) for k in PER_TICK_FIELDS})
        arrays["physics_effort"] = log.physics.effort
        meta["physics_meta"] = log.physics.meta

    def writer(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            derived = {k: getattr(log, k) for k in _DERIVED_FIELDS}  # for readers without filtered-ik
            np.savez_compressed(fh, **arrays, **derived, meta=np.array(json.dumps(meta)))

    return write_atomic(path, writer, "NPZ log")


#: Largest total (uncompressed) size of a log's arrays that :func:`load_npz` reads [bytes]:
#: checked from the zip directory and the .npy headers before anything is decompressed. Set so
#: that what a log costs *in use* stays under 1 GB: ``filtered-ik view --html`` of a log at this
#: cap peaks at ~0.6 GB resident and ~10 s (measured on a 3-DoF log), loading
#: alone at ~1.05× (a 2 GiB cap let a 1.7 MB archive cost 2.75 GB and 264 s).
MAX_LOG_BYTES = 256 * 2**20


def _not_a_log(p: Path, why: str) -> OutputError:
    return OutputError(f"'{p}' is not a filtered-ik log (.npz written by `filtered-ik run --npz`): {why}")


def check_npz(path: str | Path, max_bytes: int = MAX_LOG_BYTES) -> int:
    """Total uncompressed size [bytes] of the arrays in ``path``, from the zip directory and
    each member's ``.npy`` header only (``numpy.lib.format``; nothing is decompressed).

    ``numpy.load`` trusts an archive: a 2 MB zip bomb inflates to gigabytes and a header that
    claims shape (10¹², 3) ends in MemoryError. Raises :class:`LogSizeError` when the declared
    contents exceed ``max_bytes``, when a header claims more data than its member holds, or
    when a member is not a plain (non-object) ``.npy`` array; :class:`OutputError` when the
    file is not a zip archive or a header is corrupt."""
    p = Path(path)
    total = 0
    for name, (shape, dtype, stored) in _member_headers(p, max_bytes).items():
        if dtype.hasobject:
            raise LogSizeError(f"'{p}': member '{name}.npy' holds Python objects; logs hold numbers only")
        nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if nbytes > stored:
            raise LogSizeError(
                f"'{p}': member '{name}.npy' claims shape {shape} ({nbytes} bytes) but holds {stored} bytes"
            )
        total += nbytes
    return total


def _member_headers(p: Path, max_bytes: int) -> dict[str, tuple[tuple[int, ...], np.dtype, int]]:
    """Shape, dtype and stored (uncompressed) size of every array in the .npz, read from the
    headers only; the declared total is checked against ``max_bytes`` before any is opened."""
    import zipfile

    try:
        zf = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise _not_a_log(p, f"not a zip archive ({exc})") from None
    out = {}
    with zf:
        infos = zf.infolist()
        declared = sum(i.file_size for i in infos)
        if declared > max_bytes:
            raise LogSizeError(
                f"'{p}' would unpack to {declared / 1e6:.0f} MB (limit {max_bytes / 1e6:.0f} MB, which keeps "
                "a replay under 1 GB); not loading it. Record shorter runs or decimate the log (--log-every)"
            )
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise LogSizeError(f"'{p}' holds '{info.filename}', which is not an .npy array")
            try:
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                    else:
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            except Exception as exc:
                raise _not_a_log(p, f"member {info.filename} is corrupt ({type(exc).__name__})") from None
            out[info.filename[:-4]] = (tuple(shape), dtype, info.file_size)
    return out


def _check_layout(p: Path, shapes: dict[str, tuple[tuple[int, ...], np.dtype]]) -> None:
    missing = [k for k in (*LOG_ARRAYS, "meta") if k not in shapes and k not in _OPTIONAL_ARRAYS]
    if missing:
        raise _not_a_log(p, f"missing {', '.join(missing)}")
    total = sum(int(np.prod(sh, dtype=float)) * dt.itemsize for sh, dt in shapes.values())
    if total > MAX_LOG_BYTES:
        raise _not_a_log(p, f"its arrays claim {total / 1e9:.3g} GB, over the {MAX_LOG_BYTES / 1e9:.3g} GB limit")
    t_shape, q_shape = shapes["t"][0], shapes["q"][0]
    if len(t_shape) != 1 or len(q_shape) != 2 or t_shape[0] == 0:
        raise _not_a_log(p, f"t must be (N,) with N ≥ 1 and q (N, n); got {t_shape} and {q_shape}")
    n_rows, n = t_shape[0], q_shape[1]
    want: dict[str, tuple[int, ...]] = {
        "q": (n_rows, n),
        "dq": (n_rows, n),
        "p": (n_rows, 3),
        "p_des": (n_rows, 3),
    }
    flags = ("position_limited", "velocity_limited", "other_limited")
    for k in ("t", "error", "rot_error", "manipulability", *flags):
        if k in shapes:
            want[k] = (n_rows,)
    for k, shape in want.items():
        if shapes[k][0] != shape:
            raise _not_a_log(p, f"{k} has shape {shapes[k][0]}, expected {shape} (N = {n_rows} rows of t)")
        if shapes[k][1].kind not in "fib":
            raise _not_a_log(p, f"{k} holds {shapes[k][1]}, not numbers")


_OPTIONAL_ARRAYS = ("other_limited",)
"""Arrays a log written by an older filtered-ik lacks (loaded as all False)."""


def _check_meta(p: Path, meta: object, n: int) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise _not_a_log(p, f"meta is a JSON {type(meta).__name__}, not an object")
    for key in ("robot", "controller", "task", "trajectory"):
        if not isinstance(meta.get(key), str):
            raise _not_a_log(p, f"meta[{key!r}] must be a string, got {meta.get(key)!r:.60}")
    dt = meta.get("dt")
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
        raise _not_a_log(p, f"meta['dt'] must be a number > 0 [s], got {dt!r:.60}")
    names = meta.get("joint_names")
    if names is not None and (not isinstance(names, list) or len(names) != n):
        raise _not_a_log(p, f"meta['joint_names'] must list the {n} joints of q")
    from ..robot.bundled import BUNDLED_ARMS

    arm = BUNDLED_ARMS.get(meta["robot"])
    if arm is not None and len(arm.q0) != n:
        raise _not_a_log(p, f"it says robot {meta['robot']!r} ({len(arm.q0)} joints) but q has {n} columns")
    return meta


def load_npz(path: str | Path) -> SimulationLog:
    """Read a log written by :func:`save_npz`, checking its layout (array shapes consistent,
    meta a JSON object with robot/controller/task/trajectory strings and dt > 0, the robot's
    DoF matching q) before the arrays are decompressed."""
    p = Path(path)
    if not p.is_file():
        raise OutputError(f"log file not found: '{p}'")
    check_npz(p)
    shapes = {name: (shape, dtype) for name, (shape, dtype, _) in _member_headers(p, MAX_LOG_BYTES).items()}
    _check_layout(p, shapes)
    try:
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: data[k] for k in LOG_ARRAYS if k in data.files}  # other_limited: newer logs
            meta = json.loads(str(data["meta"]))
            physics = _load_physics(data, meta)
    except (OSError, ValueError, KeyError, EOFError, RecursionError) as exc:
        raise _not_a_log(p, str(exc)[:200]) from exc
    meta = _check_meta(p, meta, arrays["q"].shape[1])
    if not all(np.isfinite(arrays[k]).all() for k in ("t", "q")):
        raise _not_a_log(p, "t or q holds NaN or inf")
    partial = bool(meta.pop("partial", False))
    reason = str(meta.pop("stop_reason", ""))
    return SimulationLog(**arrays, meta=meta, partial=partial, stop_reason=reason, physics=physics)


def _load_physics(data: Any, meta: dict[str, Any]) -> Any:
    if "physics_effort" not in data.files:
        return None
    from ..plant.base import PER_TICK_FIELDS, PlantTrace

    return PlantTrace(
        **{k: data[f"physics_{k}"] for k in PER_TICK_FIELDS},
        effort=data["physics_effort"],
        meta=dict(meta.pop("physics_meta", {})),
    )
