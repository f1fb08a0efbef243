"""The browser app in a real headless Chromium: the page loads, the robot is drawn, a pressure
slider moves the shape and its numbers, dragging the target's tip or one of its control points
gives new pressures and errors, a grasp is planned and drawn, a robot file is loaded and drawn.
Screenshots are saved in ``tests/artifacts/app_*.png``."""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest

from _support.browser import (
    PAGE_TIMEOUT_S,
    color_mask,
    free_port,
    launch,
    new_page,
    screenshot,
    wait_still,
    why_no_browser,
)

pytestmark = pytest.mark.slow

_REASON = why_no_browser()
if _REASON is not None:
    pytest.skip(_REASON, allow_module_level=True)
pytest.importorskip("viser", reason="the 'app' extra (viser) is not installed")

from playwright.sync_api import sync_playwright  # noqa: E402
from scipy import ndimage  # noqa: E402

from softshape.app.server import OBJECT_RGB, PREDICTED_RGB, ROD_RGB, serve  # noqa: E402

TUBE = Path(__file__).resolve().parents[1] / "data" / "robots" / "tube.toml"

VIEWPORT = {"width": 1100, "height": 750}
PANEL_X = 700  # the control panel is right of this (pixels); the scene is left of it


@pytest.fixture(scope="module")
def app():
    a = serve("fea-1", port=free_port())
    yield a
    a.stop()


@pytest.fixture(scope="module")
def page(app):
    with sync_playwright() as pw:
        browser = launch(pw)
        pg = new_page(browser, viewport=VIEWPORT)
        pg.goto(app.url)
        pg.wait_for_selector("text=tip (rod)")
        # the notice "software WebGL rendering detected" (SwiftShader) covers part of the scene
        notice = pg.locator(".mantine-Notification-closeButton")
        if notice.count():
            notice.first.click()
        yield pg
        browser.close()


def _settle(app, page, *, shown=None, seconds: float = 1.0) -> None:
    """Wait for the server's last solve, until the page shows it (``shown(text)`` true),
    then at least ``seconds`` and until the scene stops changing (software WebGL on a busy
    machine takes its time; the bounds are against a hang, not a measure of speed)."""
    assert app.wait_idle(PAGE_TIMEOUT_S)
    end = time.monotonic() + PAGE_TIMEOUT_S
    while shown is not None and not shown(page.inner_text("body")):
        assert time.monotonic() < end, "the page did not show the new state"
        time.sleep(0.2)
    time.sleep(seconds)
    assert wait_still(page), "the scene kept changing"


def _tip_rod_mm(page) -> np.ndarray:
    m = re.search(r"tip \(rod\): ([-\d.]+), ([-\d.]+), ([-\d.]+) mm", page.inner_text("body"))
    assert m, "no rod tip on the page"
    return np.array([float(v) for v in m.groups()])


def _inverse_kpa(page) -> float:
    m = re.search(r"inverse pressures: ([-\d.]+) kPa", page.inner_text("body"))
    assert m, "no inverse pressures on the page"
    return float(m.group(1))


def _scene(img: np.ndarray) -> np.ndarray:
    """The 3D scene: left of the panel, without the axes triad in the lower left corner."""
    out = img[:, :PANEL_X].copy()
    out[-120:, :120] = 255
    return out


def test_page_draws_the_robot(app, page):
    _settle(app, page, shown=lambda text: "inverse pressures" in text, seconds=3.0)
    img = screenshot(page, "app_1_loaded")
    rod = color_mask(_scene(img), ROD_RGB)
    assert rod.sum() > 500, f"the robot's colour covers {rod.sum()} pixels"
    ys, xs = np.nonzero(rod)
    # a straight robot at zero pressure: a tall thin stroke (up is the base tangent)
    assert np.ptp(ys) > 4 * np.ptp(xs)
    text = page.inner_text("body")
    assert "P1 [kPa]" in text and "payload [g]" in text
    np.testing.assert_allclose(_tip_rod_mm(page), app.model.forward_view.rod_m[-1] * 1e3, atol=0.06)


def test_pressure_slider_moves_the_shape_and_its_numbers(app, page):
    before_img = _scene(screenshot(page, "app_2a_before_slider"))
    before_tip = _tip_rod_mm(page)
    slider = page.get_by_role("slider").first
    box = slider.bounding_box()
    assert box is not None
    # the first slider is P1; click 80 % along its track
    track = page.locator(".mantine-Slider-root").first.bounding_box()
    assert track is not None
    page.mouse.click(track["x"] + 0.8 * track["width"], track["y"] + track["height"] / 2)
    _settle(
        app, page, shown=lambda text: f"pressures: {app.model.pressures_pa[0] / 1e3:.1f}" in text
    )
    img = _scene(screenshot(page, "app_2b_after_slider"))
    p_kpa = app.model.pressures_pa[0] / 1e3
    assert 30.0 < p_kpa < 55.0, f"P1 = {p_kpa} kPa after clicking at 80 % of 0-55 kPa"
    tip = _tip_rod_mm(page)
    np.testing.assert_allclose(tip, app.model.forward_view.rod_m[-1] * 1e3, atol=0.06)
    assert np.linalg.norm(tip - before_tip) > 10.0  # mm: the robot bends
    moved = color_mask(img, ROD_RGB) ^ color_mask(before_img, ROD_RGB)
    assert moved.sum() > 300, f"{moved.sum()} pixels of the robot changed"


def _handle_pixels(img: np.ndarray) -> np.ndarray:
    """The drag handles' plane squares (blue: the plane's normal is the view axis), (H, W)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (b > 150) & (b - r > 60) & (b - g > 20)


def _handle_centre(img: np.ndarray) -> tuple[float, float]:
    """The tip handle's plane square (the only handle before control points are shown)."""
    ys, xs = np.nonzero(_handle_pixels(img))
    assert xs.size > 30, "no handle on the page"
    return float(np.median(xs)), float(np.median(ys))


def test_dragging_the_tip_gives_new_pressures(app, page):
    img = screenshot(page, "app_3a_before_drag")
    before_kpa = _inverse_kpa(page)
    before_p = app.model.inverse_view.pressures_pa.copy()
    x, y = _handle_centre(_scene(img))
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 11):  # towards the side fea-1 bends to (left on the page)
        page.mouse.move(x - 8 * k, y + 3 * k)
        time.sleep(0.05)
    page.mouse.up()
    _settle(
        app,
        page,
        shown=lambda text: (
            f"inverse pressures: {app.model.inverse_view.pressures_pa[0] / 1e3:.2f}" in text
        ),
    )
    img = _scene(screenshot(page, "app_3b_after_drag"))
    iv = app.model.inverse_view
    assert np.abs(iv.pressures_pa - before_p).max() > 500.0  # Pa
    assert _inverse_kpa(page) == pytest.approx(iv.pressures_pa[0] / 1e3, abs=0.006)
    assert _inverse_kpa(page) != before_kpa
    assert np.isfinite(iv.sme_m) and f"mean error {iv.sme_m * 1e3:.2f} mm" in page.inner_text(
        "body"
    )
    assert color_mask(img, PREDICTED_RGB).sum() > 200  # the predicted shape is drawn


def _drag(page, x: float, y: float, dx: float, dy: float, steps: int = 10) -> None:
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, steps + 1):
        page.mouse.move(x + dx * k / steps, y + dy * k / steps)
        time.sleep(0.05)
    page.mouse.up()


def _numbers(pattern: str, text: str) -> tuple[float, ...]:
    m = re.search(pattern, text)
    assert m, f"no {pattern!r} on the page"
    return tuple(float(v) for v in m.groups())


_ERRORS = r"mean error ([-\d.]+) mm, max ([-\d.]+) mm"


def test_dragging_a_control_point_gives_new_pressures_and_errors(app, page):
    page.get_by_text("drag control points").click()
    _settle(app, page, seconds=2.0)
    img = _scene(screenshot(page, "app_5a_control_points"))
    cp_before = app.model.target_cp.copy()
    iv_before = app.model.inverse_view
    text_before = page.inner_text("body")
    # one handle per free control point (3 for fea-1's one segment) besides the tip's;
    # the tip's square is the largest
    lab, n = ndimage.label(_handle_pixels(img))
    sizes = ndimage.sum_labels(np.ones_like(lab), lab, index=range(1, n + 1))
    assert n == 1 + len(app._cp_handles) == 4, f"{n} handles on the page"
    small = [j + 1 for j in np.argsort(sizes)[:-1]]
    centres = [ndimage.center_of_mass(lab == j) for j in small]
    y, x = min(centres)  # the control point nearest the tip on the page
    _drag(page, x, y, -40.0, 0.0)
    _settle(
        app,
        page,
        shown=lambda text: (
            f"inverse pressures: {app.model.inverse_view.pressures_pa[0] / 1e3:.2f}" in text
            and app.model.inverse_view is not iv_before
        ),
    )
    img = _scene(screenshot(page, "app_5b_control_point_dragged"))
    cp = app.model.target_cp
    moved = np.linalg.norm(cp - cp_before, axis=2)
    assert moved[-1, -1] == 0.0  # the tip stays where it was
    assert moved.max() > 1e-3 and np.count_nonzero(moved > 1e-9) == 1  # one point moved (m)
    iv = app.model.inverse_view
    assert abs(iv.pressures_pa[0] - iv_before.pressures_pa[0]) > 200.0  # Pa
    text = page.inner_text("body")
    assert _inverse_kpa(page) == pytest.approx(iv.pressures_pa[0] / 1e3, abs=0.006)
    errors = _numbers(_ERRORS, text)
    np.testing.assert_allclose(errors, (iv.sme_m * 1e3, iv.max_error_m * 1e3), atol=0.006)
    assert errors != _numbers(_ERRORS, text_before)
    assert color_mask(img, PREDICTED_RGB).sum() > 200


def test_a_grasp_is_planned_and_drawn(app, page):
    page.get_by_role("button", name="plan grasp").click()
    _settle(app, page, shown=lambda text: "finger -1" in text, seconds=2.0)
    img = _scene(screenshot(page, "app_4_grasp"))
    plan = app.model.grasp
    assert plan is not None and plan.object_name == "mango"
    text = page.inner_text("body")
    for f in plan.fingers:
        assert f"finger {f.side:+d}: {f.pressures_pa[0] / 1e3:.1f} kPa" in text
    # the grasp replaces the robot: the object's outline and both fingers, no robot
    assert color_mask(img, OBJECT_RGB, tol=25).sum() > 300
    assert color_mask(img, PREDICTED_RGB).sum() > 400
    assert color_mask(img, ROD_RGB).sum() < 50


def test_a_robot_file_is_loaded_and_drawn(app, page):
    before_img = _scene(screenshot(page, "app_6a_before_robot_file"))
    # the text field in the row of the label "robot file" (viser's label names no input)
    label = page.locator("label", has_text="robot file").first
    label.locator("xpath=ancestor::div[.//input][1]//input").fill(str(TUBE))
    page.get_by_role("button", name="load robot file").click()
    _settle(app, page, shown=lambda text: "robot: tube" in text, seconds=3.0)
    img = _scene(screenshot(page, "app_6b_robot_file"))
    assert app.model.robot.name == "tube"
    text = page.inner_text("body")
    # tube's one chamber goes to 60 kPa (fea-1's to 55); the numbers are the new robot's
    assert "P1 [kPa]" in text and "60" in page.locator(".mantine-Slider-root").first.inner_text()
    tip = _tip_rod_mm(page)
    np.testing.assert_allclose(tip, app.model.forward_view.rod_m[-1] * 1e3, atol=0.06)
    assert tip[0] == pytest.approx(100.0, abs=5.0)  # 0.1 m along its base tangent (x)
    rod = color_mask(img, ROD_RGB)
    assert rod.sum() > 300, f"the new robot's colour covers {rod.sum()} pixels"
    assert (rod ^ color_mask(before_img, ROD_RGB)).sum() > 300
