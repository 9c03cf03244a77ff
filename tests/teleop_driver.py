"""Drive the teleop page (``filtered-ik teleop``) from headless Chromium, through its DOM.

The page is viser's client; its GUI rows are a ``<label>`` and an ``<input>`` in one
``.mantine-Flex-root`` row, so a field is found by its label text. viser's client sends at
most one GUI message per 50 ms and keeps only the newest, so every input set here waits for
the server's echo (the "inputs [m]" readout) before the next one: no sleeps, no lost values.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tests.browser import Browser

ROOT = Path(__file__).resolve().parents[1]

_READ = """
var t = arguments[0];
var l = Array.from(document.querySelectorAll('label')).find(function (x) { return x.textContent === t; });
if (!l) return null;
var e = l.closest('.mantine-Flex-root').querySelector('input');
return e ? e.value : null;
"""

_INPUT = """
var t = arguments[0];
var l = Array.from(document.querySelectorAll('label')).find(function (x) { return x.textContent === t; });
return l ? l.closest('.mantine-Flex-root').querySelector('input') : null;
"""

_SET = """
var t = arguments[0], v = arguments[1];
var l = Array.from(document.querySelectorAll('label')).find(function (x) { return x.textContent === t; });
var e = l.closest('.mantine-Flex-root').querySelector('input');
var setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
setter.call(e, v);
e.dispatchEvent(new Event('input', {bubbles: true}));
"""

_CLICK = """
var t = arguments[0];
var b = Array.from(document.querySelectorAll('button')).find(function (x) { return x.textContent.trim() === t; });
var now = Date.now();
b.click();
return now;
"""


def vec(text: str | None) -> np.ndarray:
    """Numbers of a readout such as ``+0.30689 -0.00000 +0.48688``."""
    return np.array([float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text or "")])


class TeleopProcess:
    """``filtered-ik teleop`` in a subprocess; :attr:`url` is the page URL it printed."""

    def __init__(self, *args: str, timeout: float = 120.0) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        cmd = [sys.executable, "-u", "-m", "filtered_ik.cli", "teleop", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.lines: list[str] = []
        end = time.monotonic() + timeout
        self.url = ""
        while time.monotonic() < end:
            line = self.proc.stdout.readline() if self.proc.stdout else ""
            if not line:
                break
            self.lines.append(line)
            if line.startswith("http://"):
                self.url = line.strip()
                return
        self.proc.kill()
        raise AssertionError(
            f"teleop printed no URL: {self.lines} {self.proc.stderr.read() if self.proc.stderr else ''}"
        )

    def stop(self, timeout: float = 60.0) -> tuple[int, str, str]:
        """Ctrl-C the process; (exit status, rest of stdout, stderr)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, "".join(self.lines) + out, err


class TeleopPageDriver:
    """The page in a :class:`~tests.browser.Browser`: read readouts, set inputs, click buttons."""

    def __init__(self, browser: Browser, url: str, timeout: float = 120.0) -> None:
        from selenium.webdriver.support.ui import WebDriverWait

        self.browser = browser
        self.d = browser.driver
        self.d.get(url)
        WebDriverWait(self.d, timeout, poll_frequency=0.1).until(lambda d: self.read("tip [m]") not in (None, ""))

    def read(self, label: str) -> str | None:
        return self.d.execute_script(_READ, label)  # type: ignore[no-any-return]

    def wait(self, what: Any, timeout: float = 30.0, poll: float = 0.05) -> Any:
        """Poll ``what()`` until it returns something truthy (returned), else AssertionError."""
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            last = what()
            if last:
                return last
            time.sleep(poll)
        raise AssertionError(f"timed out after {timeout} s (last value {last!r})")

    def set_input(self, label: str, value: float) -> None:
        self.d.execute_script(_SET, label, repr(float(value)))

    def click(self, text: str) -> float:
        """Click the button labelled ``text``; the page's ``Date.now()`` just before [s]."""
        return float(self.d.execute_script(_CLICK, text)) / 1e3

    def stage(self, p: np.ndarray, timeout: float = 30.0) -> None:
        """Put ``p`` (3,) [m] into the target inputs, each confirmed by the server's echo."""
        for i, axis in enumerate("xyz"):
            self.set_input(f"target {axis} [m]", p[i])
            self.wait(lambda i=i: abs(vec(self.read("inputs [m]"))[i] - p[i]) < 1e-5, timeout)

    def go(self, p: np.ndarray, timeout: float = 30.0) -> float:
        """Send target ``p`` through the inputs and the "go" button; returns the click's page
        time [s, Unix] once the server reports the target."""
        self.stage(np.asarray(p, dtype=float), timeout)
        t = self.click("go to x, y, z")
        self.wait(lambda: np.abs(vec(self.read("target [m]")) - p).max() < 1e-5, timeout)
        return t

    def choose(self, label: str, option: str, timeout: float = 30.0) -> None:
        """Pick ``option`` in the dropdown labelled ``label`` (a Mantine Select: open, click)."""
        from selenium.webdriver.common.by import By

        field = self.d.execute_script(_INPUT, label)
        field.click()
        opt = self.wait(
            lambda: next(
                (o for o in self.d.find_elements(By.CSS_SELECTOR, "[role=option]") if o.text.strip() == option),
                None,
            ),
            timeout,
        )
        opt.click()

    def hold(self, text: str, seconds: float) -> None:
        """Press the button labelled ``text`` with the mouse, hold it ``seconds`` [s], release."""
        from selenium.webdriver.common.action_chains import ActionChains
        from selenium.webdriver.common.by import By

        button = next(b for b in self.d.find_elements(By.TAG_NAME, "button") if b.text.strip() == text)
        ActionChains(self.d).move_to_element(button).click_and_hold().pause(seconds).release().perform()

    def key(self, k: str) -> None:
        """Press key ``k`` on the page (outside any input, where viser's hotkeys listen)."""
        from selenium.webdriver.common.action_chains import ActionChains

        self.d.execute_script("document.activeElement && document.activeElement.blur();")
        ActionChains(self.d).send_keys(k).perform()

    def tip(self) -> np.ndarray:
        return vec(self.read("tip [m]"))

    def settle(self, p: np.ndarray, tol: float = 1e-3, timeout: float = 60.0) -> np.ndarray:
        """Wait until the tip is within ``tol`` [m] of ``p``; returns the tip."""
        self.wait(lambda: float(np.linalg.norm(self.tip() - p)) < tol, timeout, poll=0.1)
        return self.tip()

    def last_command(self) -> tuple[float, float]:
        """(received, applied) wall times [s] of the last target, from the page."""
        r = vec(self.read("last command [unix s]"))
        return float(r[0]), float(r[1])
