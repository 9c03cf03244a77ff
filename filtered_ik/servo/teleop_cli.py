"""``filtered-ik teleop``: the options and the run (cli.py adds the sub-command from here).

The run prints the page's URL (token included) on stdout, serves until Ctrl-C or
``--duration``, then writes ``--npz`` (the whole session's log, replayable with
``filtered-ik view``) and prints the servo's timing statistics.
"""

from __future__ import annotations

import argparse
import signal
import sys
import webbrowser
from collections.abc import Callable
from pathlib import Path
from typing import Any

HELP = "drive an arm live from a browser page (viser): drag the target, watch the servo"
EPILOG = """examples:
  filtered-ik teleop --robot panda                         open the printed URL in a browser
  filtered-ik teleop --robot panda --plant mujoco --controller dls --npz session.npz
  filtered-ik teleop --robot ur5 --save-dir logs           the page's "save log" writes into logs/
  filtered-ik view session.npz                             replay a saved session

The page binds 127.0.0.1 on a random port and its URL carries a random token; reach it from
another machine with `ssh -L PORT:127.0.0.1:PORT host` rather than --host 0.0.0.0."""


def add_teleop_parser(
    sub: Any, number: Callable[..., Callable[[str], float]], count: Callable[[int, int], Callable[[str], int]]
) -> argparse.ArgumentParser:
    """Add the ``teleop`` sub-command to ``sub`` (cli.py's sub-parsers), using cli.py's
    parse-time ``number``/``count`` types."""
    p: argparse.ArgumentParser = sub.add_parser(
        "teleop", help=HELP, description=HELP, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--robot", default="panda", help="bundled arm name or URDF path [panda]")
    p.add_argument("--tip", help="controlled frame [the arm's default]")
    p.add_argument("--plant", default="kinematic", help="kinematic (q̇ = u) or mujoco (physics) [kinematic]")
    p.add_argument("--controller", default="filtered", help="first controller; the page switches live [filtered]")
    p.add_argument("--rate", type=number(0.0, 5000.0, "Hz"), default=500.0, help="servo rate [500 Hz]")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on [127.0.0.1]")
    p.add_argument("--allow-remote", action="store_true", help="allow a --host other than loopback")
    p.add_argument("--port", type=count(0, 65535), default=0, help="port; 0 picks a free one [0]")
    p.add_argument("--npz", type=Path, help="write the session's log here at the end (for `filtered-ik view`)")
    p.add_argument("--save-dir", type=Path, help="folder the page's 'save log' button writes into")
    p.add_argument("--duration", type=number(0.0, 1e7, "s"), help="end after this long [until Ctrl-C]")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    return p


def run_teleop(args: argparse.Namespace) -> int:
    """Run ``filtered-ik teleop`` (returns the exit status; Ctrl-C still saves ``--npz``)."""
    from ..atomic import check_writable
    from ..robot.bundled import load_robot
    from ..validation import choice
    from .teleop import PLANTS, TeleopSession
    from .teleop_access import check_bind_host
    from .teleop_page import TeleopPage

    choice(args.plant, PLANTS, "--plant")
    check_bind_host(args.host, args.allow_remote)
    if args.npz is not None:
        check_writable(args.npz, "--npz")
    robot = load_robot(args.robot, tip=args.tip)
    session = TeleopSession(
        robot, plant=args.plant, controller=args.controller, rate=args.rate, save_dir=args.save_dir
    )
    interrupted = False
    try:
        page = TeleopPage(session, host=args.host, port=args.port, allow_remote=args.allow_remote)
        session.start()
        print(f"teleop: {robot.name} on the {args.plant} plant, {args.controller} controller; open", flush=True)
        print(page.url, flush=True)
        if args.open:
            webbrowser.open(page.url)
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        try:
            page.serve(args.duration)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            signal.signal(signal.SIGTERM, previous)
            page.close()
    finally:
        session.close()
    if args.npz is not None:
        print(f"wrote {session.save(args.npz)}", flush=True)
    s = session.servo.stats()
    print(
        f"servo: {s.ticks} ticks at {session.servo.rate:g} Hz, period p99 {s.period_p99 * 1e3:.3f} ms, "
        f"compute p99 {s.compute_p99 * 1e3:.3f} ms, {s.deadline_misses} missed deadlines; "
        f"{session.servo.accepted} commands, {session.servo.drops.total} dropped",
        flush=True,
    )
    if interrupted:
        print("filtered-ik: interrupted", file=sys.stderr)
        return 130
    return 0


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt
