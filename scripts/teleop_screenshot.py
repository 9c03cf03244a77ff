#!/usr/bin/env python3
"""Screenshot the teleop page (``filtered-ik teleop``) in headless Chromium, with the arm moved.

Starts ``filtered-ik teleop --robot ROBOT`` in a subprocess, opens the printed URL in headless
Chromium (the tests' recipe: tests/browser.py), sends a target through the page's inputs and
"go" button, waits until the tip is within 1 mm, and writes ``DIR/teleop.png``. Prints the
browser→servo latency of that command (page event → first servo tick using it).

    python scripts/teleop_screenshot.py --out docs [--robot panda]

Needs chromium, chromium-driver, selenium and the teleop extra (viser).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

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
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    target = np.array(TARGETS[args.robot])
    proc = TeleopProcess("--robot", args.robot, "--duration", "600")
    try:
        with Browser(args.width, args.height) as b:
            page = TeleopPageDriver(b, proc.url)
            t_click = page.go(target)
            page.settle(target, tol=1e-3, timeout=120)
            received, applied = page.last_command()
            # dismiss viser's "software WebGL" notice, then give the renderer a few frames
            close = "document.querySelectorAll('.mantine-Notification-closeButton').forEach(b => b.click());"
            b.driver.execute_script(close)
            b.driver.set_script_timeout(60)
            frames = (
                "var cb = arguments[0], n = 0; (function f() { ++n > 5 ? cb() : requestAnimationFrame(f); })();"
            )
            b.driver.execute_async_script(frames)
            time.sleep(1.0)
            png = b.screenshot(args.out / "teleop.png")
            print(f"wrote {png}: {args.robot}, tip at {page.tip()} (target {target})")
            print(
                f"browser→servo latency {1e3 * (applied - t_click):.1f} ms "
                f"(page event → received {1e3 * (received - t_click):.1f} ms → applied)"
            )
    finally:
        proc.stop()


if __name__ == "__main__":
    main()
