#!/usr/bin/env python3
"""Screenshot the teleop page (``filtered-ik teleop``) in headless Chromium, with the arm moved.

Starts ``filtered-ik teleop --robot ROBOT`` in a subprocess, opens the printed URL in headless
Chromium (the tests' recipe: tests/browser.py), sends a target through the page's inputs and
"go" button, waits until the tip is within 1 mm, and writes ``DIR/teleop.png``. Prints the
browser→servo latency of that command (page event → first servo tick using it).

    python scripts/teleop_screenshot.py --out docs [--robot panda] [--latency 20]

``--latency N`` then sends N more targets (small steps, one at a time through the "go" button)
and prints the distribution of page event → server receipt and → servo apply.

Needs chromium, chromium-driver, selenium and the teleop extra (viser).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from selenium.common.exceptions import TimeoutException

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.browser import Browser  # noqa: E402  (the tests' headless Chromium recipe)
from tests.teleop_driver import TeleopPageDriver, TeleopProcess  # noqa: E402

TARGETS = {"panda": (0.45, 0.15, 0.35), "ur5": (0.35, 0.25, 0.35), "kinova": (0.3, 0.2, 0.5)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for teleop.png")
    ap.add_argument("--robot", default="panda", choices=sorted(TARGETS))
    ap.add_argument("--width", type=int, default=1100)
    ap.add_argument("--height", type=int, default=860)
    ap.add_argument("--latency", type=int, default=0, help="also time N more commands")
    ap.add_argument("--rate", default="500", help="servo rate [Hz]")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    target = np.array(TARGETS[args.robot])
    proc = TeleopProcess("--robot", args.robot, "--rate", args.rate, "--duration", "900")
    try:
        with Browser(args.width, args.height) as b:
            page = TeleopPageDriver(b, proc.url)
            if args.latency:
                latency(page, target, args.latency)
            t_click = page.go(target)
            page.settle(target, tol=1e-3, timeout=120)
            received, applied = page.last_command()
            print(
                f"browser→servo latency {1e3 * (applied - t_click):.1f} ms "
                f"(page event → received {1e3 * (received - t_click):.1f} ms → applied)"
            )
            # dismiss viser's "software WebGL" notice, then give the renderer a few frames
            close = "document.querySelectorAll('.mantine-Notification-closeButton').forEach(b => b.click());"
            b.driver.execute_script(close)
            b.driver.set_script_timeout(60)
            frames = (
                "var cb = arguments[0], n = 0; (function f() { ++n > 5 ? cb() : requestAnimationFrame(f); })();"
            )
            b.driver.execute_async_script(frames)
            time.sleep(1.0)
            for attempt in range(3):  # a loaded machine can starve the renderer past selenium's 10 s
                try:
                    png = b.screenshot(args.out / "teleop.png")
                    break
                except TimeoutException:
                    if attempt == 2:
                        raise
            print(f"wrote {png}: {args.robot}, tip at {page.tip()} (target {target})")
    finally:
        proc.stop()


def latency(page: TeleopPageDriver, around: np.ndarray, n: int) -> None:
    """Send ``n`` targets (1 cm steps around ``around``) and print the latency distribution."""
    rec, app = [], []
    for k in range(n):
        p = around + np.array([0.01 * (k % 2), 0.0, 0.0])
        previous = page.read("last command [unix s]")
        t = page.go(p)
        page.wait(lambda previous=previous: page.read("last command [unix s]") != previous)
        r, a = page.last_command()
        rec.append(r - t)
        app.append(a - t)
    for name, xs in (("page → receipt", rec), ("page → servo applies", app)):
        ms = 1e3 * np.array(xs)
        print(
            f"{name}: median {np.median(ms):.1f} ms, p90 {np.percentile(ms, 90):.1f} ms, "
            f"max {ms.max():.1f} ms over {n} commands"
        )


if __name__ == "__main__":
    main()
