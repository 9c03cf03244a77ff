"""Benchmark hardening: every input and the output folder checked before the sweep, the set of
outputs written as a set (a full disk keeps the old set), schedulers that hang or lie refused
in bounded time, worker pools capped and tied to the parent."""

from __future__ import annotations

import errno
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest
from cli_helpers import cli

from filtered_ik.cli import main
from filtered_ik.errors import FilteredIKError, InvalidParameterError, OutputError
from filtered_ik.experiments.benchmark import suite, sweep
from filtered_ik.experiments.benchmark.sweep import RunResult


def _no_sweep(*_a, **_k):
    raise AssertionError("the sweep ran before the inputs were checked")


BEFORE_SWEEP = {
    "out-dangling-link": lambda t: (os.symlink(t / "nowhere", t / "link"), ["--out", str(t / "link")])[1],
    "out-parent-is-file": lambda t: ((t / "f").write_text("x"), ["--out", str(t / "f" / "sub")])[1],
    "out-is-file": lambda t: ((t / "f").write_text("x"), ["--out", str(t / "f")])[1],
    "out-empty": lambda t: ["--out", ""],
    "scenario-unknown-robot-second": lambda t: [
        "--out",
        str(t / "o"),
        "--scenarios",
        "ur5:wrist-pass,nosuch:stretch",
    ],
    "scenario-bad-kind": lambda t: ["--out", str(t / "o"), "--scenarios", "ur5:wrist-pas"],
    "method-unknown": lambda t: ["--out", str(t / "o"), "--methods", "filtered,magic"],
    "variant-unknown": lambda t: ["--out", str(t / "o"), "--variants", "clean,nosie"],
    "scheduler-empty": lambda t: ["--out", str(t / "o"), "--scheduler", ""],
    "scheduler-no-port": lambda t: ["--out", str(t / "o"), "--scheduler", "tcp://localhost"],
}


@pytest.mark.parametrize("case", list(BEFORE_SWEEP))
def test_benchmark_inputs_checked_before_the_sweep(case, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(suite, "run_sweep", _no_sweep)
    argv = BEFORE_SWEEP[case](tmp_path)
    assert cli(["benchmark", "--no-map", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("filtered-ik") and "\n" not in err and "Traceback" not in err


def _fake_results() -> list[RunResult]:
    row = {
        "group": "suite", "method": "filtered", "scenario": "ur5:wrist-pass", "variant": "clean",
        "robot": "ur5", "task": "pose", "dt": 1e-3, "lam": 5.0, "noise_rad": 0.0, "delay_ticks": 0,
        "plant": "ideal", "params": "", "gamma": float("nan"), "seed": 1, "status": "ok",
        "rms_error_m": 1e-3, "max_error_m": 2e-3, "peak_joint_speed": 1.0, "chatter_hz": 0.0,
        "position_violation_s": 0.0, "velocity_violation_s": 0.0, "recovery_s": 0.1, "us_per_step": 10.0,
        "limits": "off", "stops": "off", "completed": 1.0, "fault": "", "fault_joint": "",
        "fault_time_s": float("nan"), "saturated_share": float("nan"), "rms_rot_error_rad": 0.0,
        "peak_command_speed": 1.0, "peak_speed_ratio": 0.5, "peak_joint_accel": 10.0, "run_s": 0.5,
    }  # fmt: skip
    # a complete row: the report reads the set back checked as data (saved.check_table)
    return [RunResult(row, {"t": [0.0, 1.0], "error": [1e-3, 1e-3], "joint_speed": [0.1, 0.2]})]


def _old_set(out: Path) -> dict[str, bytes]:
    out.mkdir()
    files = {"table.csv": b"old csv", "table.parquet": b"old parquet", "table.md": b"old md", "run.json": b"{}"}
    for name, data in files.items():
        (out / name).write_bytes(data)
    return files


@pytest.mark.parametrize("fail_at", ["table.md", "plot", "series.json"])
def test_disk_full_mid_benchmark_keeps_the_old_set(fail_at, tmp_path, monkeypatch):
    out = tmp_path / "out"
    old = _old_set(out)
    monkeypatch.setattr(suite, "run_sweep", lambda *a, **k: _fake_results())
    monkeypatch.setattr(suite, "default_specs", lambda *a, **k: ["one"])

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device")

    if fail_at == "table.md":
        monkeypatch.setattr(suite.report, "table_markdown", full)
    elif fail_at == "plot":
        monkeypatch.setattr(suite.report, "plot_scenarios", full)
    else:
        monkeypatch.setattr(sweep.json, "dumps", full)
    with pytest.raises(OSError):
        suite.run_benchmark(out, with_map=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # no staging folder left either


@pytest.mark.slow
def test_benchmark_writes_the_whole_set(tmp_path, monkeypatch):
    out = tmp_path / "out"
    _old_set(out)
    monkeypatch.setattr(suite, "run_sweep", lambda *a, **k: _fake_results())
    monkeypatch.setattr(suite, "default_specs", lambda *a, **k: ["one"])
    paths = suite.run_benchmark(out, with_map=False)
    assert paths["table"] == out / "table.md" and (out / "table.md").read_bytes() != b"old md"
    assert (out / "table.csv").read_bytes() != b"old csv" and (out / "plots").is_dir()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


# -- schedulers --------------------------------------------------------------------------------
def _server(reply: bytes | None):
    """A TCP server on a free port that accepts and then says ``reply`` (or nothing)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if reply:
                c.sendall(reply)

    threading.Thread(target=serve, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


@pytest.mark.slow
@pytest.mark.parametrize("reply", [None, b"\xff" * 64, b"HTTP/1.1 200 OK\r\n\r\n"], ids=["silent", "huge", "http"])
def test_scheduler_that_does_not_speak_dask_is_refused_in_bounded_time(reply, monkeypatch):
    monkeypatch.setattr(sweep, "PROBE_FIRST_BYTES_S", 1.0)
    srv, address = _server(reply)
    try:
        t0 = time.monotonic()
        with pytest.raises(InvalidParameterError, match=r"Dask|sent nothing"):
            sweep.probe_scheduler(address)
        assert time.monotonic() - t0 < 10.0
    finally:
        srv.close()


def test_scheduler_probe_accepts_a_real_dask_scheduler():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        sweep.probe_scheduler(cluster.scheduler_address)


@pytest.mark.slow
def test_scheduler_refused_from_the_cli_within_bounded_time(monkeypatch, capsys):
    monkeypatch.setattr(sweep, "PROBE_FIRST_BYTES_S", 1.0)
    srv, address = _server(None)
    try:
        t0 = time.monotonic()
        code = main(["benchmark", "--out", "/tmp/unused-x", "--methods", "dls", "--scenarios",
                     "zebra_zero:paper-2", "--variants", "clean", "--no-map", "--scheduler", address])  # fmt: skip
        assert code == 2 and time.monotonic() - t0 < 60.0
        assert "sent nothing" in capsys.readouterr().err
    finally:
        srv.close()


# -- pools -------------------------------------------------------------------------------------
def test_jobs_over_the_core_count_are_capped_with_a_note(monkeypatch):
    lines: list[str] = []
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    monkeypatch.setattr(sweep, "run_one", lambda spec: RunResult({"spec": spec.method}))
    specs = [sweep.RunSpec("dls", "ur5:wrist-pass"), sweep.RunSpec("pinv", "ur5:wrist-pass")]
    out = sweep.run_sweep(specs, jobs=64, progress=lines.append)
    assert [r.row["spec"] for r in out] == ["dls", "pinv"]
    assert "capped to the 1 CPU cores" in lines[0]


HELPER = """
import os, signal, time

def hang(i, spec):
    with open(spec, "a") as fh:
        fh.write(f"{os.getpid()}\\n")
    time.sleep(600)
    return i, None

def die(i, spec):
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie waiting for its reaper is dead too
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_pool_workers_die_when_the_parent_is_killed(tmp_path):
    (tmp_path / "poolhelper.py").write_text(HELPER)
    pids = tmp_path / "pids.txt"
    parent = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        import poolhelper
        from filtered_ik.experiments.benchmark.sweep import pool_map
        for _ in pool_map([{str(pids)!r}] * 2, 2, poolhelper.hang):
            pass
    """)
    proc = subprocess.Popen([sys.executable, "-c", parent])
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not pids.exists() or len(pids.read_text().split()) < 2):
            time.sleep(0.2)
        workers = [int(x) for x in pids.read_text().split()]
        assert len(workers) == 2 and all(_alive(w) for w in workers)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.1)
        assert not [w for w in workers if _alive(w)]
    finally:
        proc.kill()


@pytest.mark.slow
def test_a_killed_pool_worker_raises_broken_pool(tmp_path, monkeypatch):
    (tmp_path / "poolhelper.py").write_text(HELPER)
    monkeypatch.syspath_prepend(str(tmp_path))
    import poolhelper  # type: ignore[import-not-found]

    with pytest.raises(BrokenProcessPool):
        list(sweep.pool_map(["x", "y"], 2, poolhelper.die))


def test_a_killed_pool_worker_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    def broken(*_a, **_k):
        raise BrokenProcessPool("A process in the process pool was terminated abruptly")

    monkeypatch.setattr(suite, "run_sweep", broken)
    code = main(["benchmark", "--out", str(tmp_path / "o"), "--methods", "dls",
                 "--scenarios", "zebra_zero:paper-2", "--variants", "clean", "--no-map"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 1 and "worker process died" in err and "\n" not in err


def test_every_benchmark_error_is_a_filtered_ik_error():
    assert issubclass(OutputError, FilteredIKError)
