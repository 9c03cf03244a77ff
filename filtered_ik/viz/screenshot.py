"""Screenshots of viewer pages in headless Chromium (used by ``scripts/screenshot.py``).

Needs Debian's ``chromium`` (``apt-get install chromium``). WebGL renders in software through
ANGLE on SwiftShader (``--use-angle=swiftshader --enable-unsafe-swiftshader``). Chromium exits
0 even when WebGL failed: look at the picture. For a replay at a chosen moment, shoot
``replay.html#t=12.5`` (the overlay opens the replay paused there).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

from ..errors import BrowserError

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--mute-audio",
]


def chromium() -> str:
    """Path of the Chromium executable, or :class:`BrowserError` saying how to install it."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise BrowserError("chromium not found: apt-get install -y chromium")
    return exe


def screenshot(
    target: str | Path,
    png: str | Path,
    *,
    width: int = 800,
    height: int = 600,
    budget_ms: int = 3000,
    timeout: float = 60.0,
    retries: int = 1,
    fragment: str = "",
) -> Path:
    """Screenshot ``target`` (a file path or URL, plus ``#fragment``) after ``budget_ms`` of
    virtual page time [ms].

    Chromium runs in its own process group with a fresh profile; both are removed afterwards,
    also on timeout or Ctrl-C.
    """
    url = str(target) if "://" in str(target) else Path(target).resolve().as_uri()
    if fragment:
        url += "#" + fragment
    out = Path(png)
    for attempt in range(retries + 1):
        out.unlink(missing_ok=True)
        profile = tempfile.mkdtemp(prefix="filtered-ik-chromium-")
        cmd = [
            chromium(),
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={width},{height}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={out}",
            url,
        ]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            if attempt == retries:
                raise BrowserError(f"chromium timed out after {timeout} s on {url}") from None
            continue
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            shutil.rmtree(profile, ignore_errors=True)
        if out.is_file():
            return out
    raise BrowserError(f"chromium wrote no screenshot of {url}")
