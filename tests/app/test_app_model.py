"""The app's computations without a browser: forward shapes of the sliders, the inverse of a
dragged target, grasps, robot choice; and ``softshape app`` serving on 127.0.0.1."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import softshape
from _support.browser import free_port
from softshape._validation import SoftshapeError
from softshape.app.model import AppModel, load_object
from softshape.control.trajectory import bezier_points
from softshape.robots.files import builtin_robot_names

ROBOT_FILE = Path(__file__).resolve().parents[1] / "data" / "robots"


@pytest.fixture(scope="module")
def model():
    return AppModel("fea-1")


def test_forward_view_is_the_models_shapes(model, fea1):
    fv = model.forward([30e3], payload_kg=0.05)
    s = np.linspace(0, fea1.length_m, fv.rod_m.shape[0])
    loads = fea1.loads(payload_kg=0.05)
    np.testing.assert_allclose(fv.rod_m, fea1.forward([30e3], loads=loads).at(s), atol=1e-12)
    ph = fea1.forward([30e3], loads=loads, model="ph-eb")
    np.testing.assert_allclose(fv.ph_eb_m, ph.at(s), atol=1e-12)
    assert fv.tip_gap_m == pytest.approx(np.linalg.norm(fv.rod_m[-1] - fv.ph_eb_m[-1]))
    assert fv.payload_kg == 0.05 and fv.success
    # a slider past its bound is held at it
    assert model.forward([1e6]).pressures_pa[0] == fea1.pressure_bounds_pa[0, 1]
    with pytest.raises(SoftshapeError, match="payload"):
        model.forward(payload_kg=-1.0)


def test_a_target_from_the_shape_is_reached_at_its_pressures(model):
    model.forward([25e3], payload_kg=0.0)
    model.target_from_shape()
    iv = model.solve_inverse()
    assert iv.success
    assert iv.pressures_pa[0] == pytest.approx(25e3, rel=0.02)
    assert iv.sme_m < 1e-4


def test_dragging_the_tip_towards_more_bending_raises_the_pressure(model):
    more = model.forward([30e3], payload_kg=0.0).ph_eb_m[-1]  # the tip at 30 kPa
    model.forward([20e3])
    model.target_from_shape()
    p0 = model.solve_inverse().pressures_pa[0]
    base_cp = model.target_cp[0, :2].copy()
    iv = model.move_tip(more)
    assert 22e3 < iv.pressures_pa[0] and p0 == pytest.approx(20e3, rel=0.02)
    np.testing.assert_allclose(iv.target_m[-1], more, atol=1e-12)
    np.testing.assert_array_equal(model.target_cp[0, :2], base_cp)  # base pose kept
    assert np.isfinite(iv.sme_m) and iv.max_error_m >= iv.sme_m


def test_moving_a_shared_control_point_moves_it_in_both_sections(cbha):
    m = AppModel(cbha)
    m.forward(np.full(cbha.n_chambers, 20e3))
    m.target_from_shape()
    x = m.target_cp[0, 5] + [0.005, 0.0, 0.0]
    iv = m.move_control_point(0, 5, x)
    np.testing.assert_array_equal(m.target_cp[1, 0], x)
    assert iv.pressures_pa.shape == (cbha.n_chambers,)
    with pytest.raises(SoftshapeError, match="no such point"):
        m.move_control_point(5, 0, x)


def test_grasps_and_objects(model):
    plan = model.plan_grasp("ball")
    assert plan.object_name == "ball" and len(plan.fingers) == 2
    assert model.grasp is plan
    with pytest.raises(SoftshapeError, match="mm per pixel"):
        load_object("photo.png")
    # a photograph (the bundled apple, 0.32 mm/px: 80 mm wide) through the photo pipeline
    apple = Path(softshape.__file__).parent / "data" / "photos" / "apple.jpg"
    c = load_object(str(apple), mm_per_px=0.32)
    width = np.ptp(np.asarray(c.points_m)[:, 0])
    assert 0.06 < width < 0.10
    plan = model.plan_grasp(str(apple), mm_per_px=0.32)
    assert plan.object_name == "apple" and len(plan.fingers) == 2
    with pytest.raises(SoftshapeError):
        load_object("no-such-object")


def test_robot_choice_from_builtins_and_files(tmp_path):
    m = AppModel("fea-2")
    assert m.robot_choices[: len(builtin_robot_names())] == list(builtin_robot_names())
    src = next(ROBOT_FILE.glob("*.toml"), None)
    if src is None:
        pytest.skip("no robot file in tests/data/robots")
    r = m.set_robot(src)
    assert str(src) in m.robot_choices and m.robot_key == str(src)
    assert m.pressures_pa.shape == (r.n_chambers,) and not np.any(m.pressures_pa)


def test_a_new_robot_comes_with_its_default_target_and_inverse():
    m = AppModel("fea-2")
    m.forward([20e3, 0.0])
    m.move_tip(m.target_cp[-1, -1] + [0.0, 0.01, 0.0])  # fea-2's target and inverse moved on
    r = m.set_robot(ROBOT_FILE / "tube.toml")
    iv = m.inverse_view
    assert iv is not None, "no inverse after loading a robot: the page shows no target"
    # the target is the new robot's PH-EB shape at zero pressure, and so is its inverse
    np.testing.assert_allclose(iv.control_points_m, m.forward_view.control_points_m, atol=1e-12)
    np.testing.assert_allclose(iv.target_m, bezier_points(m.target_cp), atol=1e-12)
    assert iv.pressures_pa.shape == (r.n_chambers,) and iv.success
    np.testing.assert_allclose(iv.pressures_pa, 0.0, atol=0.01 * r.pressure_bounds_pa[0, 1])
    assert iv.sme_m < 1e-4
    np.testing.assert_allclose(iv.predicted_m[-1], m.forward_view.rod_m[-1], atol=1e-3)


@pytest.mark.slow
def test_softshape_app_serves_on_localhost_and_says_where(tmp_path):
    pytest.importorskip("viser", reason="the 'app' extra (viser) is not installed")
    port = free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "softshape", "app", "--robot", "fea-1", "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        url = None
        t0 = time.monotonic()
        lines = []
        while url is None and time.monotonic() - t0 < 180:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"serving on (http://\S+)", line)
            url = m.group(1) if m else None
        assert url == f"http://127.0.0.1:{port}", "".join(lines)
        with urllib.request.urlopen(url, timeout=30) as r:
            page = r.read().decode("utf-8", "replace")
        assert r.status == 200 and "<html" in page.lower()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_server_switches_robots_loads_files_and_reports_errors():
    pytest.importorskip("viser", reason="the 'app' extra (viser) is not installed")
    from softshape.app.server import serve

    app = serve("fea-1", port=free_port(), host="127.0.0.1")
    try:
        app.robot_dd.value = "cbha"
        app._worker.submit(app._change_robot)
        assert app.wait_idle(120)
        assert app.model.robot.name == "cbha" and len(app.sliders) == 6
        app._worker.submit(app._plan_grasp)  # cbha is no planar finger: said on the page
        assert app.wait_idle(60) and "not a planar finger" in app.status_md.content
        src = next(ROBOT_FILE.glob("*.toml"))
        app.robot_file.value = str(src)
        app._worker.submit(app._load_robot_file)
        assert app.wait_idle(120) and app.robot_dd.value == str(src)
        # the new robot's target and inverse are drawn and listed without a drag
        p = app.model.inverse_view.pressures_pa
        assert f"inverse pressures: {p[0] / 1e3:.2f} kPa" in app.inverse_md.content
        assert app.server.scene.get_handle_by_name("/target/shape") is not None
        app.robot_file.value = str(src.with_name("missing.toml"))
        app._worker.submit(app._load_robot_file)
        assert app.wait_idle(60) and "no such file" in app.status_md.content
        app.drag_cps.value = True
        app._worker.submit(app._show_cp_handles)
        assert app.wait_idle(60) and len(app._cp_handles) == 5 * len(app.model.robot.sections) - 2
    finally:
        app.stop()


def test_a_robot_loaded_after_a_grasp_is_shown():
    pytest.importorskip("viser", reason="the 'app' extra (viser) is not installed")
    from softshape.app.server import serve

    app = serve("fea-1", port=free_port(), host="127.0.0.1")
    try:
        app._worker.submit(app._plan_grasp)
        assert app.wait_idle(60) and app._groups["grasp"].visible
        assert not app._groups["robot"].visible
        app.robot_file.value = str(next(ROBOT_FILE.glob("*.toml")))
        app._worker.submit(app._load_robot_file)
        assert app.wait_idle(120)
        assert app._groups["robot"].visible and app._groups["target"].visible
        assert not app._groups["grasp"].visible
    finally:
        app.stop()
