"""Headless Chromium for the browser tests: the system's browser driven by playwright.

The browser is the system's ``chromium`` (Debian's package; ``SOFTSHAPE_CHROMIUM`` names
another executable); playwright never downloads one. WebGL is rendered in software
(SwiftShader). Screenshots go to ``tests/artifacts/`` (git-ignored) for a person to look at.
"""

from __future__ import annotations

import importlib.util
import io
import os
import shutil
import socket
import time
from pathlib import Path

import numpy as np

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = [
    "--use-angle=swiftshader",  # WebGL in software
    "--enable-unsafe-swiftshader",
    "--no-sandbox",
    # no connections of the browser's own: a closed network refuses them, many at a time
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--no-first-run",
]
# what a page may take to load and draw (software WebGL on a machine busy with other tests):
# a bound against a hang, not a measure of speed
PAGE_TIMEOUT_MS = 240_000
PAGE_TIMEOUT_S = PAGE_TIMEOUT_MS / 1000


def chromium_executable() -> str | None:
    """The Chromium executable, or None."""
    env = os.environ.get("SOFTSHAPE_CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def why_no_browser() -> str | None:
    """Why the browser tests cannot run here (a missing browser or driver), or None."""
    if importlib.util.find_spec("playwright") is None:
        return "playwright is not installed (pip install -e '.[dev]')"
    if chromium_executable() is None:
        return "no Chromium executable (apt-get install chromium, or set SOFTSHAPE_CHROMIUM)"
    return None


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def launch(playwright):
    """The headless system Chromium (software WebGL)."""
    return playwright.chromium.launch(
        executable_path=chromium_executable(), headless=True, args=CHROMIUM_ARGS
    )


def new_page(browser, **kwargs):
    """A page whose waits (navigation, selectors) allow :data:`PAGE_TIMEOUT_MS`."""
    page = browser.new_page(**kwargs)
    page.set_default_timeout(PAGE_TIMEOUT_MS)
    page.set_default_navigation_timeout(PAGE_TIMEOUT_MS)
    return page


def screenshot(page, name: str) -> np.ndarray:
    """Save a screenshot as ``tests/artifacts/NAME.png``; returns its RGB pixels (H, W, 3)."""
    from PIL import Image

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    png = page.screenshot()
    (ARTIFACTS / f"{name}.png").write_bytes(png)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def wait_still(page, *, timeout_s: float = PAGE_TIMEOUT_S, interval_s: float = 0.3) -> bool:
    """Wait until two screenshots in a row are the same (the page has finished drawing);
    whether that happened within ``timeout_s``."""
    end = time.monotonic() + timeout_s
    last = page.screenshot()
    while time.monotonic() < end:
        time.sleep(interval_s)
        now = page.screenshot()
        if now == last:
            return True
        last = now
    return False


def color_mask(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    """Pixels within ``tol`` of a colour in every channel, shape (H, W)."""
    return np.all(np.abs(img - np.asarray(rgb, dtype=np.int16)) <= tol, axis=2)
