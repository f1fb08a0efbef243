"""The validation report's interactive page (plotly) in a real headless Chromium, offline: it
loads, draws the CBHA shapes (screenshot pixels of their colours) and rotates when dragged.
Screenshots are saved in ``tests/artifacts/validation_*.png``."""

from __future__ import annotations

import time

import numpy as np
import pytest

from _support.browser import (
    PAGE_TIMEOUT_S,
    color_mask,
    launch,
    new_page,
    screenshot,
    why_no_browser,
)

pytestmark = pytest.mark.slow

_REASON = why_no_browser()
if _REASON is not None:
    pytest.skip(_REASON, allow_module_level=True)
pytest.importorskip("plotly", reason="the 'interactive' extra (plotly) is not installed")

from playwright.sync_api import sync_playwright  # noqa: E402

from softshape.validation.interactive import write_interactive  # noqa: E402

RED = (255, 0, 0)  # the desired shapes
BLUE = (65, 105, 225)  # PH modeling (royalblue)


def _case(robot, p_kpa: list[float], payload_kg: float) -> dict:
    """Figure arrays of one case from the models (the structure of the report's results)."""
    loads = robot.loads(payload_kg=payload_kg)
    P = np.array(p_kpa) * 1e3
    rod = robot.forward(P, loads=loads, model="rod")
    ph = robot.forward(P, loads=loads, model="ph-eb")
    s = np.linspace(0, robot.length_m, 60)
    return {
        "target": rod.at(s),
        "ph": ph.at(s),
        "ph_eb": ph.at(s),
        "ph_loads_ignored": robot.forward(P, model="ph-eb").at(s),
        "ph_eb_load_aware": ph.at(s),
        "control_points": ph.curve.control_points,
    }


def _red(img: np.ndarray) -> np.ndarray:
    """The desired shape's pixels in the left scene (the free case)."""
    return color_mask(img[:, : img.shape[1] // 2], RED, tol=30)


def _drawn(page, name: str, done, timeout_s: float = PAGE_TIMEOUT_S) -> np.ndarray:
    """Screenshots until ``done(pixels)`` (software WebGL on a busy machine takes its time;
    the bound is against a hang); the last one is saved as ``name``."""
    end = time.monotonic() + timeout_s
    while True:
        img = screenshot(page, name)
        if done(img) or time.monotonic() > end:
            return img
        time.sleep(0.5)


def test_validation_page_draws_and_rotates_offline(cbha, tmp_path):
    results = {
        "cbha_free": {"figure": _case(cbha, [60, 10, 10, 40, 10, 10], 0.0)},
        "cbha_payload": {"figure": _case(cbha, [60, 10, 10, 40, 10, 10], 0.2)},
    }
    path, note = write_interactive(results, tmp_path / "cbha_interactive.html")
    assert path is not None, note
    assert (tmp_path / "plotly.min.js").is_file()  # beside the page: no network needed
    with sync_playwright() as pw:
        browser = launch(pw)
        page = new_page(browser, viewport={"width": 1200, "height": 700})
        page.route("http*://**", lambda route: route.abort())  # offline, as a lab PC may be
        page.goto(path.resolve().as_uri())
        page.wait_for_selector(".js-plotly-plot .gl-container canvas")
        last: list[np.ndarray] = []

        def settled(im: np.ndarray) -> bool:  # drawn, and the same as the screenshot before
            same = bool(last) and np.array_equal(last[-1], im)
            last.append(im)
            return same and _red(im).sum() > 80

        img = _drawn(page, "validation_1_loaded", settled)
        text = page.inner_text("body")
        assert "CBHA free case" in text and "PH-EB modeling" in text
        left = img[:, : img.shape[1] // 2]
        before = _red(img)
        assert before.sum() > 80
        assert color_mask(left, BLUE, tol=30).sum() > 30
        # drag in the left scene: the view turns
        box = page.locator(".js-plotly-plot").first.bounding_box()
        assert box is not None
        x, y = box["x"] + 0.25 * box["width"], box["y"] + 0.55 * box["height"]
        page.mouse.move(x, y)
        page.mouse.down()
        for k in range(1, 11):
            page.mouse.move(x + 12 * k, y + 3 * k)
            time.sleep(0.03)
        page.mouse.up()
        img2 = _drawn(page, "validation_2_rotated", lambda im: (_red(im) ^ before).sum() > 80)
        after = _red(img2)
        browser.close()
    assert after.sum() > 80
    assert (before ^ after).sum() > 80, "the drawing did not change when dragged"
