"""Test helpers: headless Chromium through selenium, and reading a meshcat page's scene graph.

``HAVE_CHROMIUM`` / ``browser`` mark: browser tests skip only when Chromium (or selenium) is
absent and CI is not set; under ``CI=true`` they run and fail if the browser is missing.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from filtered_ik.viz.screenshot import FLAGS as CHROMIUM_FLAGS

CHROMIUM_BINARY = "/usr/lib/chromium/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
HAVE_CHROMIUM = os.path.exists(CHROMIUM_BINARY) and os.path.exists(CHROMEDRIVER)
try:
    import selenium  # noqa: F401

    HAVE_SELENIUM = True
except ImportError:
    HAVE_SELENIUM = False

_needs_chromium = pytest.mark.skipif(
    not (HAVE_CHROMIUM and HAVE_SELENIUM) and os.environ.get("CI") != "true",
    reason="apt-get install chromium chromium-driver; pip install selenium (required when CI=true)",
)


def browser(test: Any) -> Any:
    """Mark a test as driving Chromium: skipped without it (unless CI=true), and slow."""
    return pytest.mark.slow(_needs_chromium(test))


FLAGS = list(CHROMIUM_FLAGS)  # the same headless set-up as the package's screenshot capture

#: World placement (column-major 4×4) of every geometry node, by path below /meshcat.
_POSES_JS = """
viewer.scene.updateMatrixWorld(true);
var out = {};
viewer.scene.traverse(function (o) {
  if (o.parent && (o.parent.name === 'visuals' || o.parent.name === 'collisions')) {
    var p = [], n = o;
    while (n && n.name !== 'meshcat') { p.unshift(n.name); n = n.parent; }
    out[p.join('/')] = Array.from(o.matrixWorld.elements);
  }
});
return out;
"""


class Browser:
    """One headless Chromium for many page loads; a context manager."""

    def __init__(self, width: int = 900, height: int = 560) -> None:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM_BINARY
        self.profile = tempfile.mkdtemp(prefix="filtered-ik-chromium-")
        for a in [*FLAGS, f"--user-data-dir={self.profile}"]:
            opts.add_argument(a)
        self.driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
        self.driver.execute_cdp_cmd(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )

    def load(self, url: str | Path, timeout: float = 60.0) -> None:
        """Open ``url`` (or a file) and wait until the replay overlay reports ready."""
        from selenium.webdriver.support.ui import WebDriverWait

        target = str(url) if "://" in str(url) else Path(url).resolve().as_uri()
        self.driver.get(target)
        WebDriverWait(self.driver, timeout, poll_frequency=0.05).until(
            lambda d: d.execute_script("return !!(window.filteredIK && window.filteredIK.ready)")
        )

    def seek(self, t: float) -> dict[str, Any]:
        """Pause the replay at sim time ``t`` [s]; return the overlay's state."""
        self.driver.execute_script("window.filteredIK.seek(arguments[0])", float(t))
        self.driver.execute_async_script(
            "var cb = arguments[0]; requestAnimationFrame(function () { requestAnimationFrame(cb); });"
        )
        return dict(self.driver.execute_script("return window.filteredIK.state()"))

    def node_poses(self) -> dict[str, np.ndarray]:
        """World pose (4×4, meshcat's y-up frame) of each geometry node, keyed by path."""
        raw = self.driver.execute_script(_POSES_JS)
        return {k: np.array(v).reshape(4, 4).T for k, v in raw.items()}

    def text(self, css: str) -> str:
        return str(self.driver.execute_script("return document.querySelector(arguments[0]).textContent", css))

    def screenshot(self, png: str | Path) -> Path:
        self.driver.save_screenshot(str(png))
        return Path(png)

    def close(self) -> None:
        self.driver.quit()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: meshcat's root turns world (x, y, z) (z up) into three.js's y-up frame (x, z, −y).
Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])


def image_stats(png: str | Path, below: int = 0) -> dict[str, Any]:
    """Pixel counts: distinct colours, share of the commonest colour, and counts/bounding boxes
    of strongly red-, green-, blue-dominant and near-black pixels (rows from ``below`` down)."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(np.int32)[below:]
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    flat = a.reshape(-1, 3)
    _, counts = np.unique(flat, axis=0, return_counts=True)
    masks = {
        "red": (r > 100) & (r > 2 * g) & (r > 2 * b),
        "green": (g > 100) & (g > 2 * r) & (g > 2 * b),
        "blue": (b > 100) & (b > 2 * r) & (b > 2 * g),
        "dark": (np.maximum(np.maximum(r, g), b) < 90),
    }
    stats: dict[str, Any] = {
        "size": (a.shape[1], a.shape[0]),
        "distinct_colours": len(counts),
        "top_colour_frac": float(counts.max() / flat.shape[0]),
    }
    for name, m in masks.items():
        ys, xs = np.nonzero(m)
        stats[name] = int(m.sum())
        stats[name + "_bbox"] = (
            (int(xs.min()), int(ys.min()) + below, int(xs.max()), int(ys.max()) + below) if xs.size else None
        )
    return stats


def assert_rendered(png: str | Path, min_distinct: int = 50, max_top_frac: float = 0.9, below: int = 0) -> dict:
    """Stats of ``png``; fails the test if it is blank (one flat colour: no WebGL)."""
    s = image_stats(png, below)
    assert s["distinct_colours"] >= min_distinct and s["top_colour_frac"] <= max_top_frac, (
        f"{png} looks blank: {s}"
    )
    return s


def diff_pixels(a: str | Path, b: str | Path, threshold: int = 40, below: int = 0) -> int:
    """Number of pixels (rows from ``below`` down) whose summed |ΔRGB| exceeds ``threshold``."""
    from PIL import Image

    x = np.asarray(Image.open(a).convert("RGB")).astype(np.int32)[below:]
    y = np.asarray(Image.open(b).convert("RGB")).astype(np.int32)[below:]
    assert x.shape == y.shape, f"image sizes differ: {x.shape} vs {y.shape}"
    return int((np.abs(x - y).sum(axis=2) > threshold).sum())
