#!/usr/bin/env python3
"""Servo benchmarks: compute per tick against a bare controller step, the real-time loop's period
error and missed deadlines, and (optionally) the memory of a long session.

    python scripts/servo_bench.py --out DIR [--robot panda] [--seconds 5] [--rate 1000]
                                  [--busy] [--hours 1]

1. **compute** — ``--ticks`` lock-step ticks of ``Servo.step_once`` with a twist submitted every
   tick, against the same number of bare ``controller.tick`` calls on the same arm, controller and
   limits (q̇ = u integrated in both); medians and p99 of the per-tick time and their ratio.
2. **real time** — the servo's real-time loop at ``--rate`` on the wall-clock ideal arm for
   ``--seconds``, fed at 100 Hz from another thread: period p50/p99.9, period error p99.9, compute
   p99.9, deadline misses. ``--busy`` repeats it next to a busy neighbour process (one core spun).
3. **memory** (``--hours H``) — the same loop for H hours, resident memory sampled every 10 s
   (memory.csv); the growth after the first minute is reported.

Writes ``servo_bench.json`` and ``servo_bench.md`` into ``--out`` and prints the table with the
machine line. Timings mean something only on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

import filtered_ik as fi
from filtered_ik.experiments.bench import machine
from filtered_ik.servo import KinematicRobot, Servo, Twist, servo_limits


def _controller(robot: fi.Robot, dt: float) -> fi.Controller:
    return fi.FilteredInverseController(robot, dt, task="pose", limits=servo_limits(robot))


def compute(robot: fi.Robot, dt: float, ticks: int) -> dict[str, float]:
    """Per-tick time [µs] of a bare controller tick and of a servo tick (lock-step, a twist each tick)."""
    v = np.array([0.02, 0.01, 0.0, 0.0, 0.0, 0.1])
    ctrl = _controller(robot, dt)
    ctrl.reset()
    q = robot.default_q0.copy()
    pose = robot.pose(q)
    p, R = pose.translation.copy(), pose.rotation.copy()
    bare = np.empty(ticks)
    for k in range(ticks):  # a moving target as the servo's twist would make it
        t0 = time.perf_counter_ns()
        r = ctrl.tick(q, p, R, v)
        bare[k] = time.perf_counter_ns() - t0
        q += dt * r.u
        p = p + dt * v[:3]
    clock = [0.0]
    servo = Servo(_controller(robot, dt), KinematicRobot(robot, dt), clock=lambda: clock[0])
    servo.warm_up()
    full = np.empty(ticks)
    for k in range(ticks):
        clock[0] = k * dt
        t0 = time.perf_counter_ns()
        servo.submit(Twist(v, stamp=clock[0]))
        servo.step_once(clock[0])
        full[k] = time.perf_counter_ns() - t0
    warm = slice(min(100, ticks // 10), None)  # skip the first ticks (caches)
    b, f = bare[warm] * 1e-3, full[warm] * 1e-3
    return {
        "bare_p50_us": float(np.median(b)),
        "bare_p99_us": float(np.percentile(b, 99)),
        "servo_p50_us": float(np.median(f)),
        "servo_p99_us": float(np.percentile(f, 99)),
        "ratio_p50": float(np.median(f) / np.median(b)),
    }


def real_time(robot: fi.Robot, rate: float, seconds: float) -> tuple[dict[str, float], Servo]:
    """The real-time loop at ``rate`` for ``seconds``, fed at 100 Hz by another thread."""
    dt = 1.0 / rate
    servo = Servo(_controller(robot, dt), KinematicRobot(robot, dt, clock=time.monotonic), timeout=0.2)
    stop = threading.Event()

    def feed() -> None:
        k = 0
        while not stop.is_set():
            w = 2 * math.pi / 4.0
            t = k * 0.01
            servo.submit(Twist([-0.05 * w * math.sin(w * t), 0.05 * w * math.cos(w * t), 0, 0, 0, 0], seq=k))
            k += 1
            time.sleep(0.01)

    feeder = threading.Thread(target=feed, daemon=True)
    with servo:
        feeder.start()
        time.sleep(seconds)
        stop.set()
        feeder.join()
    s = servo.stats()
    return {
        "ticks": s.ticks,
        "period_p50_us": s.period_p50 * 1e6,
        "period_p999_us": s.period_p999 * 1e6,
        "period_error_p999_us": s.period_error_p999 * 1e6,
        "period_max_us": s.period_max * 1e6,
        "compute_p50_us": s.compute_p50 * 1e6,
        "compute_p999_us": s.compute_p999 * 1e6,
        "deadline_misses": s.deadline_misses,
        "miss_percent": 100 * s.miss_fraction,
    }, servo


def rss_bytes() -> int:
    """Resident memory of this process [bytes] (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def memory(robot: fi.Robot, rate: float, hours: float, out: Path) -> dict[str, float]:
    """The loop for ``hours``; RSS every 10 s into memory.csv; growth after the first minute [MiB]."""
    dt = 1.0 / rate
    servo = Servo(_controller(robot, dt), KinematicRobot(robot, dt, clock=time.monotonic), timeout=0.2)
    rows = []
    t_end = time.monotonic() + hours * 3600
    with servo:
        t0 = time.monotonic()
        k = 0
        next_sample = t0
        while time.monotonic() < t_end:
            servo.submit(Twist([0.02 * math.cos(k * 0.01), 0.02 * math.sin(k * 0.01), 0, 0, 0, 0], seq=k))
            k += 1
            if time.monotonic() >= next_sample:
                rows.append((time.monotonic() - t0, rss_bytes()))
                next_sample += 10.0
            time.sleep(0.01)
    (out / "memory.csv").write_text("t_s,rss_bytes\n" + "".join(f"{t:.1f},{m}\n" for t, m in rows))
    after = [m for t, m in rows if t >= 60.0] or [rows[-1][1]]
    return {
        "hours": hours,
        "rss_first_minute_mib": after[0] / 2**20,
        "rss_growth_mib": (after[-1] - after[0]) / 2**20,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--rate", type=float, default=1000.0, help="real-time loop rate [Hz] [1000]")
    ap.add_argument("--seconds", type=float, default=5.0, help="real-time run length [s] [5]")
    ap.add_argument("--ticks", type=int, default=5000, help="compute-benchmark ticks [5000]")
    ap.add_argument("--busy", action="store_true", help="repeat the real-time run next to a busy process")
    ap.add_argument("--hours", type=float, default=0.0, help="also run the memory session for this long [h]")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    robot = fi.load_robot(a.robot)
    results: dict[str, Any] = {"machine": machine(), "robot": a.robot, "rate": a.rate}
    results["compute"] = compute(robot, 1.0 / a.rate, a.ticks)
    results["real_time"], servo = real_time(robot, a.rate, a.seconds)
    if a.busy:
        neighbour = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            results["real_time_busy"], _ = real_time(robot, a.rate, a.seconds)
        finally:
            neighbour.kill()
            neighbour.wait()
    if a.hours > 0:
        results["memory"] = memory(robot, a.rate, a.hours, a.out)
    (a.out / "servo_bench.json").write_text(json.dumps(results, indent=2))
    c, r = results["compute"], results["real_time"]
    lines = [
        f"Machine: {results['machine']}",
        "",
        f"| {a.robot}, filtered inverse, pose task | value |",
        "|---|---|",
        f"| bare controller tick p50 / p99 [µs] | {c['bare_p50_us']:.1f} / {c['bare_p99_us']:.1f} |",
        f"| servo tick (submit + step_once) p50 / p99 [µs] | {c['servo_p50_us']:.1f} / {c['servo_p99_us']:.1f} |",
        f"| servo / bare (p50) | {c['ratio_p50']:.2f}× |",
    ]
    for key, label in (("real_time", "idle"), ("real_time_busy", "busy neighbour")):
        if key in results:
            r = results[key]
            lines += [
                f"| {a.rate:g} Hz loop ({label}), {a.seconds:g} s: period error p99.9 [µs] | "
                f"{r['period_error_p999_us']:.0f} |",
                f"| ... deadline misses | {r['deadline_misses']} of {r['ticks']} ({r['miss_percent']:.3f} %) |",
                f"| ... compute p50 / p99.9 [µs] | {r['compute_p50_us']:.1f} / {r['compute_p999_us']:.1f} |",
            ]
    if "memory" in results:
        m = results["memory"]
        lines.append(
            f"| {m['hours']:g} h session: RSS growth after the first minute [MiB] | {m['rss_growth_mib']:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    (a.out / "servo_bench.md").write_text(text)
    print(text, end="")
    print(servo.stats().line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
