#!/usr/bin/env python3
"""Servo benchmarks: compute per tick against a bare controller step, the real-time loop's period
error and missed deadlines, and (optionally) the memory of a long session.

    python scripts/servo_bench.py --out DIR [--robot panda] [--seconds 5] [--rate 1000]
                                  [--feeder process,thread,none] [--busy] [--priority N|0] [--hours 1]

1. **compute** — ``--ticks`` lock-step ticks of ``Servo.submit`` + ``Servo.step_once`` with a
   twist every tick (built before the timer: the sender's work, in its own thread in real use),
   against the same number of bare public ``controller.tick`` calls on the same arm, controller,
   limits and task (q̇ = u integrated in both, outside the bare timer; inside the servo's, as the
   ideal arm's ``write_command`` — timed alone too); medians and p99 and their ratio, and the
   same for ``step_once`` alone (the loop thread's share: ``submit`` runs in the sender's thread,
   or in the loop only when a channel message arrives).
2. **real time** — the servo's real-time loop at ``--rate`` on the wall-clock ideal arm for
   ``--seconds``, fed at 100 Hz by each ``--feeder`` (comma-separated; default
   ``process,thread``): ``process`` — a sender in another process through the servo's command
   channel (``Servo.listen``, ``CommandSender``: no GIL shared); ``thread`` — a thread of this
   process calling ``Servo.submit`` (it shares the GIL; under SCHED_FIFO one below the loop);
   ``none`` — one command before the start, fresh for the whole run (the loop alone). Period
   p50/p99.9, period error p99.9, compute p99.9, deadline misses. ``--busy`` repeats it next to
   a busy neighbour process (one core spun). Each run twice: at the normal scheduling policy
   (``Servo``'s default), and with ``Servo(priority=N)`` (SCHED_FIFO N, default 50, where
   permitted — the table says if not; ``--priority 0`` skips it).
3. **memory** (``--hours H``) — the same loop for H hours, resident memory sampled every 10 s
   (memory.csv); the growth after the first minute is reported.

Writes ``servo_bench.json`` and ``servo_bench.md`` into ``--out`` and prints the table with the
machine line. Timings mean something only on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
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
from filtered_ik.servo.realtime import set_fifo, set_timer_slack
from filtered_ik.servo.servo import DEFAULT_SPIN


def _controller(robot: fi.Robot, dt: float) -> fi.Controller:
    return fi.FilteredInverseController(robot, dt, task="pose", limits=servo_limits(robot))


def compute(robot: fi.Robot, dt: float, ticks: int, block: int = 250) -> dict[str, Any]:
    """Per-tick time [µs] of a bare controller tick and of a servo tick (lock-step, a twist each
    tick), interleaved: blocks of ``block`` bare ticks and ``block`` servo ticks in turn, so that
    both see the same machine load; the ratio of the medians over all ticks and the median of
    the blocks' ratios."""
    v = np.array([0.02, 0.01, 0.0, 0.0, 0.0, 0.1])
    ctrl = _controller(robot, dt)
    ctrl.reset()
    q = robot.default_q0.copy()
    pose = robot.pose(q)
    p, R = pose.translation.copy(), pose.rotation.copy()
    clock = [0.0]
    servo = Servo(_controller(robot, dt), KinematicRobot(robot, dt), clock=lambda: clock[0])
    servo.warm_up()
    commands = [Twist(v, stamp=k * dt) for k in range(ticks)]
    arm = KinematicRobot(robot, dt)  # the ideal arm's own share of a servo tick
    u = np.zeros(robot.dof)
    bare, full, plant = np.empty(ticks), np.empty(ticks), np.empty(ticks)
    loop = np.empty(ticks)  # step_once alone: what the loop thread does (submit is the sender's)
    ratios, loop_ratios = [], []
    perf = time.perf_counter_ns
    for b0 in range(0, ticks, block):
        b1 = min(ticks, b0 + block)
        for k in range(b0, b1):  # a moving target as the servo's twist would make it
            t0 = perf()
            r = ctrl.tick(q, p, R, v)
            bare[k] = perf() - t0
            q += dt * r.u
            p = p + dt * v[:3]
        for k in range(b0, b1):
            clock[0] = k * dt
            cmd = commands[k]
            t0 = perf()
            servo.submit(cmd)
            t1 = perf()
            servo.step_once(clock[0])
            t2 = perf()
            full[k] = t2 - t0
            loop[k] = t2 - t1
        for k in range(b0, b1):
            t0 = perf()
            arm.read_state()
            arm.write_command(k * dt, u)
            plant[k] = perf() - t0
        if b0 >= block:  # the first block warms the caches
            ratios.append(float(np.median(full[b0:b1]) / np.median(bare[b0:b1])))
            loop_ratios.append(float(np.median(loop[b0:b1]) / np.median(bare[b0:b1])))
    assert servo.status_counts[fi.servo.ServoStatus.FAULT] == 0
    warm = slice(min(block, ticks // 10), None)
    b, f, a, lp = bare[warm] * 1e-3, full[warm] * 1e-3, plant[warm] * 1e-3, loop[warm] * 1e-3
    return {
        "bare_p50_us": float(np.median(b)),
        "bare_p99_us": float(np.percentile(b, 99)),
        "servo_p50_us": float(np.median(f)),
        "servo_p99_us": float(np.percentile(f, 99)),
        "ratio_p50": float(np.median(f) / np.median(b)),
        "ratio_blocks_median": float(np.median(ratios)) if ratios else float("nan"),
        "loop_p50_us": float(np.median(lp)),
        "loop_p99_us": float(np.percentile(lp, 99)),
        "loop_ratio_p50": float(np.median(lp) / np.median(b)),
        "loop_ratio_blocks_median": float(np.median(loop_ratios)) if loop_ratios else float("nan"),
        "blocks": len(ratios),
        "arm_p50_us": float(np.median(a)),
        "backend": servo.backend,
        "fused": servo.fused,
        "controller_path": servo.controller.backend,
    }


FEEDERS = ("process", "thread", "none")
"""Where the 100 Hz command source of the real-time runs lives (see the module docstring)."""

#: The out-of-process feeder: the channel's address on stdin, READY when connected, then the
#: same 100 Hz stream as the thread feeder once the parent writes GO.
FEEDER_PROCESS = """
import json, math, sys, time
from filtered_ik.servo.channel import ChannelAddress, CommandSender
from filtered_ik.servo.commands import Twist
sender = CommandSender(ChannelAddress.from_dict(json.loads(sys.stdin.readline())))
print("READY", flush=True)
sys.stdin.readline()
k = 0
w = 2 * math.pi / 4.0
next_send = time.monotonic()
while True:
    t = k * 0.01
    sender.send(Twist([-0.05 * w * math.sin(w * t), 0.05 * w * math.cos(w * t), 0, 0, 0, 0], seq=k))
    k += 1
    next_send += 0.01
    time.sleep(max(0.0, next_send - time.monotonic()))
"""


def real_time(
    robot: fi.Robot, rate: float, seconds: float, priority: int | None = None, feeder: str = "process"
) -> tuple[dict[str, Any], Servo]:
    """The real-time loop at ``rate`` for ``seconds``, fed at 100 Hz by ``feeder`` (:data:`FEEDERS`)."""
    dt = 1.0 / rate
    servo = Servo(
        _controller(robot, dt),
        KinematicRobot(robot, dt, clock=time.monotonic),
        timeout=seconds + 5.0 if feeder == "none" else 0.2,
        priority=priority,
    )
    stop = threading.Event()
    feeder_scheduling = ["normal"]
    child: subprocess.Popen[str] | None = None
    if feeder == "process":
        servo.listen()
        assert servo.channel is not None
        child = subprocess.Popen(
            [sys.executable, "-c", FEEDER_PROCESS], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        assert child.stdin is not None and child.stdout is not None
        child.stdin.write(json.dumps(servo.channel.address.to_dict()) + "\n")  # the key on a pipe only
        child.stdin.flush()
        if child.stdout.readline().strip() != "READY":
            child.kill()
            raise RuntimeError("the feeder process did not start")
        feeder_scheduling[0] = "another process, normal"
    elif feeder == "none":
        servo.submit(Twist([0.0, 0.05 * 2 * math.pi / 4.0, 0, 0, 0, 0], seq=0))
        feeder_scheduling[0] = "none (one command)"

    def feed() -> None:
        if priority is not None:  # below the loop: a sender preempted while it holds the GIL stalls the loop
            why = set_fifo(max(1, priority - 1))
            feeder_scheduling[0] = why or f"SCHED_FIFO {max(1, priority - 1)}"
        k = 0
        while not stop.is_set():
            w = 2 * math.pi / 4.0
            t = k * 0.01
            servo.submit(Twist([-0.05 * w * math.sin(w * t), 0.05 * w * math.cos(w * t), 0, 0, 0, 0], seq=k))
            k += 1
            time.sleep(0.01)

    thread = threading.Thread(target=feed, daemon=True)
    load = os.getloadavg()[0]
    try:
        with servo:
            if child is not None:
                assert child.stdin is not None
                child.stdin.write("GO\n")
                child.stdin.flush()
            elif feeder == "thread":
                thread.start()
            time.sleep(seconds)
            stop.set()
            if thread.is_alive():
                thread.join()
    finally:
        if child is not None:
            child.kill()
            child.wait()
    servo.close()
    s = servo.stats()
    channel = servo.channel
    return {
        "ticks": s.ticks,
        "period_p50_us": s.period_p50 * 1e6,
        "period_p999_us": s.period_p999 * 1e6,
        "period_error_p999_us": s.period_error_p999 * 1e6,
        "period_max_us": s.period_max * 1e6,
        "compute_p50_us": s.compute_p50 * 1e6,
        "compute_p999_us": s.compute_p999 * 1e6,
        "deadline_misses": s.deadline_misses,
        "skipped": s.skipped,
        "deadlines": s.ticks + s.skipped,
        "miss_percent": 100 * s.miss_fraction,
        "scheduling": servo.scheduling,
        "feeder": feeder,
        "feeder_scheduling": feeder_scheduling[0],
        "accepted": servo.accepted,
        "drops": servo.drops.total,
        "channel_refused": channel.counts.refused if channel is not None else 0,
        "load_before": load,
        "load_after": os.getloadavg()[0],
    }, servo


def platform_probe(
    rate: float, seconds: float, priority: int | None, spin: float = DEFAULT_SPIN
) -> dict[str, Any]:
    """The machine's own floor: a thread running the servo loop's schedule (timer slack 1 µs,
    sleep until ``spin`` before each deadline, then spin; SCHED_FIFO ``priority`` where given)
    with no tick. Lateness of each wake-up against its deadline, and the stalls seen while
    spinning (gaps > 50 µs between two clock reads: the thread was not running)."""
    period, spin_ns = round(1e9 / rate), round(spin * 1e9)
    result: dict[str, Any] = {}

    def run() -> None:
        set_timer_slack()
        result["scheduling"] = (set_fifo(priority) or f"SCHED_FIFO {priority}") if priority else "normal"
        clock = time.monotonic_ns
        late = np.empty(int(seconds * rate) + 1)
        gaps = worst = missed = skipped = 0
        deadline = clock() + period
        for k in range(late.shape[0]):
            remaining = deadline - clock()
            if remaining > spin_ns:
                time.sleep((remaining - spin_ns) * 1e-9)
            prev = clock()
            while True:
                now = clock()
                if now - prev > 50_000:
                    gaps += 1
                    worst = max(worst, now - prev)
                prev = now
                if now >= deadline:
                    break
            late[k] = now - deadline
            missed += int(late[k] > period)
            deadline += period
            now = clock()
            if now - deadline >= period:
                behind = (now - deadline) // period + 1
                skipped += behind
                deadline += behind * period
        us = late * 1e-3
        result.update(
            late_p50_us=float(np.median(us)),
            late_p999_us=float(np.percentile(us, 99.9)),
            late_max_us=float(us.max()),
            missed=missed + skipped,
            deadlines=int(late.shape[0]) + skipped,
            spin_stalls=gaps,
            spin_stall_max_us=worst * 1e-3,
        )

    load = os.getloadavg()[0]
    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    result["load_before"], result["load_after"] = load, os.getloadavg()[0]
    return result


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
    path = out / "memory.csv"
    with servo, path.open("w") as csv:
        csv.write("t_s,rss_bytes,ticks,deadline_misses\n")
        t0 = time.monotonic()
        k = 0
        next_sample = t0
        while time.monotonic() < t_end:
            servo.submit(Twist([0.02 * math.cos(k * 0.01), 0.02 * math.sin(k * 0.01), 0, 0, 0, 0], seq=k))
            k += 1
            if time.monotonic() >= next_sample:
                rows.append((time.monotonic() - t0, rss_bytes()))
                st = servo.stats(1)
                csv.write(f"{rows[-1][0]:.1f},{rows[-1][1]},{st.ticks},{st.deadline_misses}\n")
                csv.flush()  # readable while it runs
                next_sample += 10.0
            time.sleep(0.01)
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
    ap.add_argument(
        "--feeder",
        default="process,thread",
        help="command sources of the real-time runs, comma-separated: process (another process, through "
        "the command channel), thread (a thread of this process), none (one command) [process,thread]",
    )
    ap.add_argument("--busy", action="store_true", help="repeat the real-time run next to a busy process")
    ap.add_argument("--hours", type=float, default=0.0, help="also run the memory session for this long [h]")
    ap.add_argument(
        "--priority",
        type=int,
        default=50,
        help="also run the loop under SCHED_FIFO at this priority (1-99; 0: no) [50]",
    )
    ap.add_argument("--skip-timing", action="store_true", help="only the memory session (with --hours)")
    a = ap.parse_args()
    feeders = [f.strip() for f in a.feeder.split(",") if f.strip()]
    if not feeders or any(f not in FEEDERS for f in feeders):
        ap.error(f"--feeder takes a comma-separated list of {', '.join(FEEDERS)}, got {a.feeder!r}")
    a.out.mkdir(parents=True, exist_ok=True)
    robot = fi.load_robot(a.robot)
    results: dict[str, Any] = {"machine": machine(), "robot": a.robot, "rate": a.rate}
    if a.hours > 0 and a.skip_timing:
        results["memory"] = memory(robot, a.rate, a.hours, a.out)
        (a.out / "servo_bench.json").write_text(json.dumps(results, indent=2))
        m = results["memory"]
        print(f"{m['hours']:g} h session: RSS growth after the first minute {m['rss_growth_mib']:.2f} MiB")
        return 0
    results["compute"] = compute(robot, 1.0 / a.rate, a.ticks)
    policies: list[tuple[str, int | None]] = [("", None)]
    if a.priority:
        policies.append(("_fifo", a.priority))
    for suffix, priority in policies:
        results["platform" + suffix] = platform_probe(a.rate, a.seconds, priority)
        for feeder in feeders:  # keys real_time_<feeder>[_fifo]
            results[f"real_time_{feeder}{suffix}"], servo = real_time(robot, a.rate, a.seconds, priority, feeder)
    if a.busy:
        neighbour = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            for suffix, priority in policies:
                for feeder in feeders:
                    key = f"real_time_busy_{feeder}{suffix}"
                    results[key], _ = real_time(robot, a.rate, a.seconds, priority, feeder)
        finally:
            neighbour.kill()
            neighbour.wait()
    if a.hours > 0:
        results["memory"] = memory(robot, a.rate, a.hours, a.out)
    (a.out / "servo_bench.json").write_text(json.dumps(results, indent=2))
    c = results["compute"]
    lines = [
        f"Machine: {results['machine']}",
        "",
        f"| {a.robot}, filtered inverse, pose task | value |",
        "|---|---|",
        f"| bare controller tick (public tick(), {c['controller_path']} path) p50 / p99 [µs] | "
        f"{c['bare_p50_us']:.1f} / {c['bare_p99_us']:.1f} |",
        f"| servo tick (submit + step_once, {c['backend']} servo path, fused: {c['fused']}) p50 / p99 [µs] | "
        f"{c['servo_p50_us']:.1f} / {c['servo_p99_us']:.1f} |",
        f"| servo / bare (p50; median of {c['blocks']} interleaved blocks' ratios) | "
        f"{c['ratio_p50']:.2f}× ({c['ratio_blocks_median']:.2f}×) |",
        f"| ... of which the ideal arm's read_state + write_command p50 [µs] | {c['arm_p50_us']:.1f} |",
        f"| (servo − ideal arm) / bare (p50) | {(c['servo_p50_us'] - c['arm_p50_us']) / c['bare_p50_us']:.2f}× |",
        f"| the loop thread's tick alone (step_once; submit is the sender's) p50 / p99 [µs] | "
        f"{c['loop_p50_us']:.1f} / {c['loop_p99_us']:.1f} |",
        f"| loop tick / bare (p50; median of the blocks' ratios) | "
        f"{c['loop_ratio_p50']:.2f}× ({c['loop_ratio_blocks_median']:.2f}×) |",
    ]
    for key in ("platform", "platform_fifo"):
        if key in results:
            pr = results[key]
            lines += [
                f"| machine floor ({pr['scheduling']}; the loop's sleep + spin, no tick; load "
                f"{pr['load_before']:.1f}→{pr['load_after']:.1f}): wake-up lateness p50 / p99.9 / max [µs] | "
                f"{pr['late_p50_us']:.0f} / {pr['late_p999_us']:.0f} / {pr['late_max_us']:.0f} |",
                f"| ... missed deadlines; stalls > 50 µs while spinning (longest) | {pr['missed']} of "
                f"{pr['deadlines']} ({100 * pr['missed'] / pr['deadlines']:.3f} %); {pr['spin_stalls']} "
                f"({pr['spin_stall_max_us']:.0f} µs) |",
            ]
    runs = [(f"real_time_{f}{p}", "as run") for p in ("", "_fifo") for f in feeders]
    runs += [(f"real_time_busy_{f}{p}", "busy neighbour") for p in ("", "_fifo") for f in feeders]
    for key, label in runs:
        if key in results:
            r = results[key]
            lines += [
                f"| {a.rate:g} Hz loop, {r['feeder']} feeder ({label}; {r['scheduling']}, feeder "
                f"{r['feeder_scheduling']}; load "
                f"{r['load_before']:.1f}→{r['load_after']:.1f}), {a.seconds:g} s: period error p99.9 [µs] | "
                f"{r['period_error_p999_us']:.0f} |",
                f"| ... missed deadlines (late ticks + skipped) | {r['deadline_misses']} of {r['deadlines']} "
                f"({r['miss_percent']:.3f} %; {r['skipped']} skipped) |",
                f"| ... period max [µs] | {r['period_max_us']:.0f} |",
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
