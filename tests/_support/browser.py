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
from pathlib import Path

import numpy as np

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]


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


def screenshot(page, name: str) -> np.ndarray:
    """Save a screenshot as ``tests/artifacts/NAME.png``; returns its RGB pixels (H, W, 3)."""
    from PIL import Image

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    png = page.screenshot()
    (ARTIFACTS / f"{name}.png").write_bytes(png)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def color_mask(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    """Pixels within ``tol`` of a colour in every channel, shape (H, W)."""
    return np.all(np.abs(img - np.asarray(rgb, dtype=np.int16)) <= tol, axis=2)
