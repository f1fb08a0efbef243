"""Tests of softshape.planning.contour: closed forms, drawn images, invariants, errors."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from softshape._validation import SoftshapeError
from softshape.planning.contour import Contour, ContourError, contour_from_points
from softshape.planning.contour_readers import (
    contour_from_csv,
    contour_from_depth,
    contour_from_image,
)

needs_skimage = pytest.mark.skipif(
    importlib.util.find_spec("skimage") is None,
    reason="scikit-image (the 'vision' extra) is not installed",
)


def imsave(path, arr):
    io = pytest.importorskip("skimage.io")
    io.imsave(path, arr, check_contrast=False)


def imread(path):
    return pytest.importorskip("skimage.io").imread(path)


# ------------------------------------------------------------------------------- helpers


def circle_points(n: int, r: float, phase: float = 0.0, c=(0.0, 0.0)) -> np.ndarray:
    th = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([c[0] + r * np.cos(th), c[1] + r * np.sin(th)])


def polygon_length(p: np.ndarray, closed: bool) -> float:
    q = np.vstack([p, p[:1]]) if closed else p
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())


# image geometry shared by the image and depth tests (pixels)
H, W = 240, 320
A_PX, B_PX = 101.3, 62.7  # semi-axes along columns / rows
CX, CY = 161.4, 118.2  # centre (column, row)
MM_PER_PX = 0.4


def ellipse_image(supersample: int = 1) -> np.ndarray:
    """Coverage of each pixel by the ellipse, 1 = inside (binary when supersample = 1)."""
    r, c = np.mgrid[0:H, 0:W].astype(float)
    acc = np.zeros((H, W))
    for i in range(supersample):
        for j in range(supersample):
            rr = r + (i + 0.5) / supersample - 0.5
            cc = c + (j + 0.5) / supersample - 0.5
            acc += ((cc - CX) / A_PX) ** 2 + ((rr - CY) / B_PX) ** 2 <= 1.0
    return acc / supersample**2


@pytest.fixture(scope="module")
def ellipse_tree():
    """Dense samples of the analytic ellipse in metres (image y flipped up), as a KD-tree.

    400 000 samples on a ~530 px perimeter: the sampling adds < 1e-5 px to distances.
    """
    s = MM_PER_PX * 1e-3
    t = np.linspace(0.0, 2 * np.pi, 400_000, endpoint=False)
    cols = CX + A_PX * np.cos(t)
    rows = CY + B_PX * np.sin(t)
    return cKDTree(np.column_stack([cols * s, (H - 1 - rows) * s]))


def max_distance_px(contour: Contour, tree) -> float:
    d, _ = tree.query(contour.points_m)
    return float(d.max() / (MM_PER_PX * 1e-3))


# ------------------------------------------------------------------------------- import


def test_import_does_not_load_skimage():
    code = (
        "import sys, softshape.planning, softshape.planning.contour_readers; "
        "import softshape.planning.objects as o; o.builtin_object('mango').curvature(); "
        "print('skimage' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_skimage_names_the_extra(monkeypatch):
    for mod in ("skimage", "skimage.measure", "skimage.filters", "skimage.io", "skimage.color"):
        monkeypatch.setitem(sys.modules, mod, None)
    with pytest.raises(ImportError, match=r"softshape\[vision\]"):
        contour_from_image(ellipse_image(), mm_per_px=MM_PER_PX)
    with pytest.raises(ImportError, match="vision"):
        contour_from_depth(ellipse_image(), mm_per_px=MM_PER_PX, depth_window_mm=(0.5, 2))


# ------------------------------------------------------------------------------- Contour


def test_contour_class_checks():
    sq = np.array([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]])
    c = Contour(sq, name="sq")
    assert c.points_m.flags.writeable is False
    assert c.n_points == 4
    assert "sq" in repr(c)
    with pytest.raises(ContourError, match="counter-clockwise"):
        Contour(sq[::-1])
    with pytest.raises(ContourError, match="repeats its first point"):
        Contour(np.vstack([sq, sq[:1]]))
    with pytest.raises(ContourError, match="at least 3"):
        Contour(sq[:2])
    with pytest.raises(ContourError, match="repeats point 1 consecutively"):
        Contour(np.vstack([sq[:2], sq[1:]]))
    with pytest.raises(ContourError, match="non-finite"):
        Contour(np.where(sq == 0.1, np.nan, sq))
    assert issubclass(ContourError, SoftshapeError)


def test_rectangle_closed_forms():
    w, h = 0.12, 0.05
    c = contour_from_points([[0, 0], [w, 0], [w, h], [0, h]])
    assert c.length_m == pytest.approx(2 * (w + h), rel=1e-14)
    assert c.area_m2 == pytest.approx(w * h, rel=1e-14)
    np.testing.assert_allclose(c.centroid_m, [w / 2, h / 2], rtol=1e-14)
    np.testing.assert_allclose(
        c.second_moment_m4, [[h * w**3 / 12, 0], [0, w * h**3 / 12]], rtol=1e-12, atol=1e-20
    )
    np.testing.assert_allclose(c.principal_axis, [1, 0], atol=1e-12)
    np.testing.assert_allclose(c.bounds_m, [0, 0, w, h])
    assert c.size_m == pytest.approx(w)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 90.0, 135.0, -60.0])
def test_principal_axis_of_rotated_rectangle(angle_deg):
    a = np.deg2rad(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    base = np.array([[-0.06, -0.02], [0.06, -0.02], [0.06, 0.02], [-0.06, 0.02]])
    c = contour_from_points(base @ rot.T + [0.3, -0.1])
    e = c.principal_axis
    assert np.linalg.norm(e) == pytest.approx(1.0, abs=1e-14)
    expect = np.array([np.cos(a), np.sin(a)])
    if expect[0] < -1e-12 or (abs(expect[0]) <= 1e-12 and expect[1] < 0):
        expect = -expect  # the documented sign rule
    np.testing.assert_allclose(e, expect, atol=1e-9)


def test_principal_axis_isotropic_is_x():
    c = contour_from_points(circle_points(360, 0.05, phase=0.123))
    np.testing.assert_array_equal(c.principal_axis, [1.0, 0.0])
    sq = contour_from_points([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]])
    np.testing.assert_array_equal(sq.principal_axis, [1.0, 0.0])


def test_points_normalisation_mm_and_orientation():
    pts_mm = np.array([[0, 0], [0, 40], [40, 40], [40, 40], [40, 0], [0, 0]])  # CW, dups
    c = contour_from_points(pts_mm, units="mm", name="sq")
    np.testing.assert_allclose(
        c.points_m, [[0, 0], [0.04, 0], [0.04, 0.04], [0, 0.04]], atol=1e-15
    )  # duplicates dropped, reversed to CCW keeping the first point
    assert c.area_m2 == pytest.approx(0.04**2)
    assert c.name == "sq"


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[0, 0], [0.01, 0]], "only 2 distinct"),
        ([[0, 0], [0.01, 0], [0.01, 0], [0, 0]], "only 2 distinct"),
        ([[0.01, 0.01]] * 5, "coincide"),
        (np.empty((0, 2)), "empty"),
        ([[0, 0], [0.01, 0], [0.02, 0], [0.03, 0]], "collinear"),
        ([[0, 0], [0.01, np.nan], [0, 0.01]], "non-finite"),
        ([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], r"shape \(3, 3\)"),
        ([[0, 0], [0.05, 0.05], [0.05, 0], [0, 0.05]], "intersects itself"),  # bow tie
        (  # touches itself at a vertex (two squares sharing a corner, traced as one loop)
            [
                [0, 0],
                [0.02, 0],
                [0.02, 0.02],
                [0.04, 0.02],
                [0.04, 0.04],
                [0.02, 0.04],
                [0.02, 0.02],
                [0, 0.02],
            ],
            "intersects itself",
        ),
        ([[0, 0], [0.04, 0], [0.04, 0.04], [0.02, 0.04], [0.03, 0.04], [0, 0.04]], "doubles back"),
        ([[0, 0], [0.5e-3, 0], [0, 0.5e-3]], "implausibly small"),
        ([[0, 0], [6, 0], [0, 6]], "implausibly large"),
    ],
)
def test_points_errors(points, match):
    with pytest.raises(ContourError, match=match):
        contour_from_points(points)


def test_points_units_errors():
    with pytest.raises(ContourError, match="units"):
        contour_from_points([[0, 0], [1, 0], [0, 1]], units="cm")
    # a mango in mm given as metres: the size check names the units
    with pytest.raises(ContourError, match=r"90000 mm across.*implausibly large") as exc:
        contour_from_points(circle_points(50, 45.0))
    assert "units='m'" in str(exc.value)


def _brute_force_simple(p: np.ndarray) -> bool:
    """Independent O(N^2) test: solve every non-adjacent segment pair's 2x2 system."""
    n = len(p)
    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            c, d = p[j], p[(j + 1) % n]
            m = np.column_stack([b - a, c - d])
            if abs(np.linalg.det(m)) < 1e-18:
                continue  # parallel: not generated by the random construction below
            t, u = np.linalg.solve(m, c - a)
            if 0 <= t <= 1 and 0 <= u <= 1:
                return False
    return True


def test_self_intersection_agrees_with_brute_force():
    rng = np.random.default_rng(7)
    n_simple = n_bad = 0
    for _ in range(60):
        n = int(rng.integers(5, 40))
        th = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = rng.uniform(0.02, 0.05, n)
        p = np.column_stack([r * np.cos(th), r * np.sin(th)])  # star-shaped: simple
        if rng.random() < 0.7:  # swap two vertices: usually creates crossings
            i, j = rng.choice(n, 2, replace=False)
            p[[i, j]] = p[[j, i]]
        simple = _brute_force_simple(p)
        if simple:
            n_simple += 1
            c = contour_from_points(p)
            assert c.n_points == n
        else:
            n_bad += 1
            with pytest.raises(ContourError, match="intersects itself"):
                contour_from_points(p)
    assert n_simple > 10 and n_bad > 10


def test_self_intersection_large_polygon_detected():
    p = circle_points(4000, 0.05)
    p[2000] = [0.06, 0.0]  # a spike across the start point's segments
    with pytest.raises(ContourError, match="intersects itself"):
        contour_from_points(p)
    assert contour_from_points(circle_points(4000, 0.05)).n_points == 4000


# ------------------------------------------------------------------------------- resampling


def square_point(s: np.ndarray, side: float) -> np.ndarray:
    """Closed form: the CCW square [0, side]^2 from (0, 0) at arc length s."""
    s = np.mod(s, 4 * side)
    k = np.floor(s / side)
    u = s - k * side
    x = np.select([k == 0, k == 1, k == 2, k == 3], [u, side + 0 * u, side - u, 0 * u])
    y = np.select([k == 0, k == 1, k == 2, k == 3], [0 * u, u, side + 0 * u, side - u])
    return np.stack([x, y], axis=-1)


def test_resample_square_closed_form():
    side = 0.1
    c = contour_from_points([[0, 0], [side, 0], [side, side], [0, side]])
    for n in (4, 7, 10, 33):
        r = c.resample(n)
        s = np.arange(n) * 4 * side / n
        np.testing.assert_allclose(r.points_m, square_point(s, side), atol=1e-15)
    r = c.resample(spacing_m=0.0123)
    assert r.n_points == round(0.4 / 0.0123)


def test_resample_uniform_along_polyline():
    """Guarantee: resampled points sit at s_k = k L / n *along the original polyline*."""
    rng = np.random.default_rng(3)
    th = np.sort(rng.uniform(0, 2 * np.pi, 50))
    p = np.column_stack(
        [(0.04 + 0.01 * np.sin(3 * th)) * np.cos(th), (0.04 + 0.01 * np.sin(3 * th)) * np.sin(th)]
    )
    c = contour_from_points(p)
    n = 137
    r = c.resample(n)
    s = c.closest_s(r.points_m)
    expect = np.arange(n) * c.length_m / n
    err = (s - expect + c.length_m / 2) % c.length_m - c.length_m / 2
    assert np.max(np.abs(err)) / c.length_m < 1e-12
    assert r.length_m <= c.length_m + 1e-15  # corners cut: never longer


def test_resample_circle_chords_nearly_uniform():
    c = contour_from_points(circle_points(2000, 0.045))
    r = c.resample(301)
    seg = r.segment_lengths_m
    # chords between points on a 2000-gon: relative spread O((h/r)^2) with h the 2000-gon's side
    h = 2 * np.pi / 2000
    assert np.ptp(seg) / seg.mean() < h**2
    np.testing.assert_allclose(np.linalg.norm(r.points_m, axis=1), 0.045, rtol=h**2)


@pytest.mark.parametrize(
    "bad",
    [
        {},
        {"n": 10, "spacing_m": 0.01},
        {"n": 2},
        {"n": 3.5},
        {"spacing_m": 0.0},
        {"spacing_m": -1},
        {"spacing_m": 1e-12},
    ],
)
def test_resample_errors(bad):
    c = contour_from_points(circle_points(30, 0.05))
    with pytest.raises(ContourError):
        c.resample(**bad)


# ------------------------------------------------------------------------------- queries


def test_point_tangent_normal_on_circle():
    r = 0.045
    c = contour_from_points(circle_points(720, r, c=(0.01, -0.02)))
    s = np.linspace(-0.3, 0.6, 257)
    p = c.point_at(s)
    # points on the polygon: between the inscribed radius and r
    d = np.linalg.norm(p - [0.01, -0.02], axis=1)
    assert np.all(d <= r * (1 + 1e-14)) and np.all(d >= r * np.cos(np.pi / 720) * (1 - 1e-14))
    np.testing.assert_allclose(c.point_at(s + 3 * c.length_m), p, atol=1e-14)
    phi = 2 * np.pi * np.mod(s, c.length_m) / c.length_m  # polar angle of the arc point
    t = c.tangent_at(s)
    np.testing.assert_allclose(t, np.column_stack([-np.sin(phi), np.cos(phi)]), atol=2e-5)
    nrm = c.normal_at(s)
    np.testing.assert_allclose(nrm, np.column_stack([np.cos(phi), np.sin(phi)]), atol=2e-5)
    np.testing.assert_allclose(np.einsum("ij,ij->i", t, nrm), 0, atol=1e-15)
    assert c.point_at(0.0).shape == (2,) and c.tangent_at(0.0).shape == (2,)
    assert c.normal_at(np.zeros((3, 4))).shape == (3, 4, 2)


def test_normal_is_outward_on_nonconvex_shape():
    th = 2 * np.pi * np.arange(400) / 400
    rad = 0.04 * (1 + 0.5 * np.cos(2 * th))  # peanut: concave waist
    c = contour_from_points(np.column_stack([rad * np.cos(th), rad * np.sin(th)]))
    s = c.s_m
    eps = 1e-4
    out = c.point_at(s) + eps * c.normal_at(s)
    inn = c.point_at(s) - eps * c.normal_at(s)

    def inside(q):  # even-odd ray casting, independent of the class
        x, y = q[:, 0:1], q[:, 1:2]
        p0, p1 = c.points_m, np.roll(c.points_m, -1, axis=0)
        cond = (p0[:, 1] > y) != (p1[:, 1] > y)
        xint = p0[:, 0] + (y - p0[:, 1]) * (p1[:, 0] - p0[:, 0]) / (p1[:, 1] - p0[:, 1])
        return (np.sum(cond & (x < xint), axis=1) % 2) == 1

    assert not inside(out).any()
    assert inside(inn).all()


def test_closest_s_recovers_arc_length():
    c = contour_from_points(circle_points(500, 0.05))
    s = np.linspace(0, c.length_m, 50, endpoint=False) + 1e-4
    q = c.point_at(s)  # on the polygon
    np.testing.assert_allclose(c.closest_s(q), s, atol=1e-12)
    # points pushed outwards along the normal of a vertex map back to that vertex
    sv = c.s_m[::25]
    q = c.point_at(sv) + 0.003 * c.normal_at(sv)
    np.testing.assert_allclose(c.closest_s(q), sv, atol=1e-9)
    assert c.closest_s(q[:8].reshape(2, 4, 2)).shape == (2, 4)


# ------------------------------------------------------------------------------- arcs


def test_arc_length_and_ends():
    c = contour_from_points(circle_points(360, 0.045, phase=0.01))
    L = c.length_m
    for s0 in (0.0, 0.05, L - 0.01, -0.02):
        for ln in (0.003, 0.087, L / 2, L):
            for direction in (1, -1):
                a = c.arc(s0, ln, direction=direction)
                assert polygon_length(a, closed=False) == pytest.approx(ln, rel=1e-12)
                np.testing.assert_allclose(a[0], c.point_at(s0), atol=1e-15)
                np.testing.assert_allclose(a[-1], c.point_at(s0 + direction * ln), atol=1e-15)
                # every interior point is a contour vertex, ordered along the direction
                s_in = c.closest_s(a[1:-1])
                ds = np.mod(direction * (s_in - s0), L)
                assert np.all(np.diff(ds) > 0)


def test_arc_direction_reverses_and_wraps():
    c = contour_from_points(circle_points(100, 0.05))
    L = c.length_m
    fwd = c.arc(L - 0.02, 0.05)  # crosses s = 0
    back = c.arc(0.03, 0.05, direction=-1)
    np.testing.assert_allclose(back, fwd[::-1], atol=1e-15)
    assert any(np.allclose(p, c.points_m[0], atol=1e-15) for p in fwd)
    # start by vertex index
    np.testing.assert_allclose(c.arc(5, 0.02)[0], c.points_m[5])
    np.testing.assert_allclose(c.arc(-1, 0.02)[0], c.points_m[-1])
    np.testing.assert_allclose(c.arc(5, 0.02), c.arc(float(c.s_m[5]), 0.02), atol=1e-15)


def test_arc_uniform_n():
    c = contour_from_points([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]])
    a = c.arc(0.05, 0.2, n=21)
    np.testing.assert_allclose(a, square_point(0.05 + np.linspace(0, 0.2, 21), 0.1), atol=1e-15)
    a = c.arc(0.05, 0.2, direction=-1, n=5)
    np.testing.assert_allclose(a, square_point(0.05 - np.linspace(0, 0.2, 5), 0.1), atol=1e-15)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((0.0, 1.0), {}, "exceeds the contour length"),
        ((0.0, 0.0), {}, "positive"),
        ((0.0, -0.01), {}, "positive"),
        ((0.0, 0.01), {"direction": 0}, "direction"),
        ((0.0, 0.01), {"direction": 2}, "direction"),
        ((100, 0.01), {}, "out of range"),
        ((True, 0.01), {}, "start"),
        ((0.0, 0.01), {"n": 1}, "n = 1"),
        ((float("nan"), 0.01), {}, "finite"),
    ],
)
def test_arc_errors(args, kwargs, match):
    c = contour_from_points(circle_points(50, 0.05))
    with pytest.raises(ContourError, match=match):
        c.arc(*args, **kwargs)


# ------------------------------------------------------------------------------- curvature


@pytest.mark.parametrize("n", [64, 128, 720])
def test_circle_curvature(n):
    """Cubic-spline interpolation of a sampled circle: |κ r - 1| <= θ²/8, θ = 2π/n.

    (The leading error term of the periodic spline's second derivative on a sampled sinusoid
    is θ²/12.)
    """
    r = 0.045
    c = contour_from_points(circle_points(n, r, phase=0.3))
    k = c.curvature()
    theta = 2 * np.pi / n
    assert np.max(np.abs(k * r - 1)) <= theta**2 / 8


def test_curvature_converges_second_order_ellipse_and_peanut():
    a, b = 0.06, 0.03
    errs_e, errs_p = [], []
    for n in (128, 720):
        t = 2 * np.pi * np.arange(n) / n
        c = contour_from_points(np.column_stack([a * np.cos(t), b * np.sin(t)]))
        ke = a * b / (a * a * np.sin(t) ** 2 + b * b * np.cos(t) ** 2) ** 1.5
        errs_e.append(np.max(np.abs(c.curvature() / ke - 1)))
        rad = 0.04 * (1 + 0.5 * np.cos(2 * t))  # polar curve r(θ), concave at the waist
        r1, r2 = -0.04 * np.sin(2 * t), -0.08 * np.cos(2 * t)
        kp = (rad**2 + 2 * r1**2 - rad * r2) / (rad**2 + r1**2) ** 1.5
        cp = contour_from_points(np.column_stack([rad * np.cos(t), rad * np.sin(t)]))
        errs_p.append(np.max(np.abs(cp.curvature() - kp)) / np.max(np.abs(kp)))
        if n == 720:
            assert np.all(np.sign(cp.curvature()) == np.sign(kp))
            assert kp.min() < 0  # the test shape really has concave parts
    ratio = (720 / 128) ** 2
    assert errs_e[0] / errs_e[1] > 0.8 * ratio and errs_p[0] / errs_p[1] > 0.8 * ratio
    assert errs_e[1] < 1e-4 and errs_p[1] < 1e-3


def test_curvature_sign_of_cw_input_is_normalised():
    p = circle_points(200, 0.05)[::-1]
    assert np.all(contour_from_points(p).curvature() > 0)


# ------------------------------------------------------------------------------- images


@needs_skimage
@pytest.mark.parametrize("polarity", ["light-on-dark", "dark-on-light"])
def test_image_ellipse_within_one_pixel(ellipse_tree, polarity):
    img = ellipse_image()
    gray = 30 + 180 * img if polarity == "light-on-dark" else 230 - 200 * img
    c = contour_from_image(gray, mm_per_px=MM_PER_PX)
    assert max_distance_px(c, ellipse_tree) < 1.0
    assert c.area_m2 > 0 and c.source == "image:array"
    # resampled uniformly at one pixel along the traced (staircase) polyline: the new chords
    # cut its corners, so they are at most one pixel and a little shorter on average
    seg = c.segment_lengths_m
    assert seg.max() <= MM_PER_PX * 1e-3 * (1 + 1e-9)
    assert seg.mean() >= 0.95 * MM_PER_PX * 1e-3


@needs_skimage
@pytest.mark.parametrize("polarity", ["light-on-dark", "dark-on-light"])
def test_image_antialiased_ellipse_subpixel(ellipse_tree, polarity):
    """With 4x4 area coverage (anti-aliased edges) the contour is within a quarter pixel."""
    img = ellipse_image(supersample=4)
    gray = img if polarity == "light-on-dark" else 1 - img
    c = contour_from_image(gray, mm_per_px=MM_PER_PX)
    assert max_distance_px(c, ellipse_tree) < 0.25


@needs_skimage
def test_image_y_axis_points_up_and_origin_bottom_left():
    img = np.zeros((100, 60))
    img[10:20, 30:50] = 1.0  # near the top of the image (small rows)
    c = contour_from_image(img, mm_per_px=1.0)
    x0, y0, x1, y1 = c.bounds_m * 1e3
    assert 29 <= x0 <= 30 and 49 <= x1 <= 50
    # rows 10..19 -> y = 99 - row: 80..89
    assert 79 <= y0 <= 80 and 89 <= y1 <= 90


@needs_skimage
def test_image_files_rgb_and_options(tmp_path, ellipse_tree):
    img = ellipse_image()
    rgb = np.stack([40 + 150 * img, 50 + 150 * img, 30 + 160 * img], axis=-1).astype(np.uint8)
    f = tmp_path / "obj.png"
    imsave(f, rgb)
    c = contour_from_image(f, mm_per_px=MM_PER_PX)
    assert c.name == "obj" and c.source == f"image:{f}"
    assert max_distance_px(c, ellipse_tree) < 1.0
    np.save(tmp_path / "obj.npy", 1.0 - img)
    assert (
        max_distance_px(contour_from_image(tmp_path / "obj.npy", mm_per_px=MM_PER_PX), ellipse_tree)
        < 1.0
    )
    # explicit threshold and polarity
    dark = 1.0 - img
    c = contour_from_image(dark, mm_per_px=MM_PER_PX, threshold=0.5, invert=True)
    assert max_distance_px(c, ellipse_tree) < 1.0
    with pytest.raises(ContourError, match="touches the image border"):
        contour_from_image(dark, mm_per_px=MM_PER_PX, invert=False)  # picks the background
    c = contour_from_image(img, mm_per_px=MM_PER_PX, spacing_m=2e-3)
    assert 0.95 * 2e-3 <= c.segment_lengths_m.mean() <= 2e-3 * (1 + 1e-9)


@needs_skimage
def test_image_keeps_largest_object_and_fills_holes(ellipse_tree):
    img = ellipse_image()
    img[100:130, 150:170] = 0.0  # a hole inside the object
    img[5:15, 5:15] = 1.0  # a smaller second object
    c = contour_from_image(img, mm_per_px=MM_PER_PX)
    assert max_distance_px(c, ellipse_tree) < 1.0


@needs_skimage
def test_image_errors(tmp_path):
    img = ellipse_image()
    with pytest.raises(ContourError, match=r"no object found.*uniform"):
        contour_from_image(np.zeros((50, 50)), mm_per_px=0.5)
    with pytest.raises(ContourError, match="no object found"):
        contour_from_image(np.zeros((0, 0)), mm_per_px=0.5)
    with pytest.raises(ContourError, match=r"no object found.*threshold"):
        contour_from_image(img, mm_per_px=0.5, threshold=2.0)
    cut = img.copy()
    cut[:, :80] = 0.0
    cut[100:130, 0:80] = 1.0  # joined to the ellipse, reaching the left edge
    with pytest.raises(
        ContourError,
        match=r"touches the image border at the left edge "
        r"\(column 0, rows 100-129\).*would be cut",
    ):
        contour_from_image(cut, mm_per_px=0.5)
    for bad in (0.0, -0.5, float("nan"), float("inf"), "abc"):
        with pytest.raises(ContourError, match="mm_per_px"):
            contour_from_image(img, mm_per_px=bad)
    tiny = np.zeros((40, 40))
    tiny[20:22, 20:22] = 1.0
    with pytest.raises(ContourError, match="only 2 px across"):
        contour_from_image(tiny, mm_per_px=0.5)
    with pytest.raises(
        ContourError, match=r"mm across \(\d+ px at 0.001 mm/px\).*implausibly small"
    ):
        contour_from_image(img, mm_per_px=0.001)  # ~0.2 mm object
    with pytest.raises(
        ContourError, match=r"\d+ mm across \(202 px at 100 mm/px\).*implausibly large"
    ):
        contour_from_image(img, mm_per_px=100.0)  # ~20 m object
    with pytest.raises(ContourError, match="invert"):
        contour_from_image(img, mm_per_px=0.5, invert="yes")
    with pytest.raises(ContourError, match="file not found"):
        contour_from_image(tmp_path / "missing.png", mm_per_px=0.5)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"this is not a png")
    with pytest.raises(ContourError, match=r"junk\.png: cannot read as an image"):
        contour_from_image(junk, mm_per_px=0.5)
    bad_npy = tmp_path / "bad.npy"
    bad_npy.write_bytes(b"nope")
    with pytest.raises(ContourError, match=r"bad\.npy: cannot read as \.npy"):
        contour_from_image(bad_npy, mm_per_px=0.5)
    with pytest.raises(ContourError, match="shape"):
        contour_from_image(np.zeros((4, 4, 4, 4)), mm_per_px=0.5)


@needs_skimage
def test_image_scale_error_names_size_and_scale():
    img = ellipse_image()
    with pytest.raises(ContourError) as exc:
        contour_from_image(img, mm_per_px=0.002)
    msg = str(exc.value)
    assert "0.002 mm/px" in msg and "mm across" in msg and "px" in msg


# ------------------------------------------------------------------------------- depth


def depth_map() -> np.ndarray:
    """Object (the ellipse) 640-680 mm from the camera on a table at 800 mm, with holes."""
    img = ellipse_image()
    r, c = np.mgrid[0:H, 0:W]
    dome = 640 + 40 * (((c - CX) / A_PX) ** 2 + ((r - CY) / B_PX) ** 2)
    d = np.where(img > 0, dome, 800.0 + 0.01 * c)
    rng = np.random.default_rng(1)
    d[rng.random(d.shape) < 0.01] = 0.0  # missing readings everywhere
    return d


@needs_skimage
def test_depth_npy_png_array(tmp_path, ellipse_tree):
    d = depth_map()
    c = contour_from_depth(d, mm_per_px=MM_PER_PX, depth_window_mm=(600, 700))
    assert max_distance_px(c, ellipse_tree) < 1.0
    np.save(tmp_path / "depth.npy", d.astype(np.float32))
    c = contour_from_depth(tmp_path / "depth.npy", mm_per_px=MM_PER_PX, depth_window_mm=(600, 700))
    assert max_distance_px(c, ellipse_tree) < 1.0 and c.name == "depth"
    png = tmp_path / "depth16.png"
    imsave(png, np.round(d).astype(np.uint16))
    assert imread(png).dtype == np.uint16
    c = contour_from_depth(png, mm_per_px=MM_PER_PX, depth_window_mm=(600, 700))
    assert max_distance_px(c, ellipse_tree) < 1.0
    assert c.source == f"depth:{png}"


@needs_skimage
def test_depth_errors(tmp_path):
    d = depth_map()
    with pytest.raises(ContourError, match=r"no object found.*window \[100, 200\] mm"):
        contour_from_depth(d, mm_per_px=0.4, depth_window_mm=(100, 200))
    with pytest.raises(ContourError, match="no valid depth"):
        contour_from_depth(np.zeros((20, 20)), mm_per_px=0.4, depth_window_mm=(100, 200))
    with pytest.raises(ContourError, match="touches the image border"):
        contour_from_depth(d, mm_per_px=0.4, depth_window_mm=(600, 900))  # takes the table
    for win in ((700, 600), (-1, 600), (600, float("nan")), (600,)):
        with pytest.raises(ContourError, match="depth_window_mm"):
            contour_from_depth(d, mm_per_px=0.4, depth_window_mm=win)
    with pytest.raises(ContourError, match="mm_per_px"):
        contour_from_depth(d, mm_per_px=0, depth_window_mm=(600, 700))
    with pytest.raises(ContourError, match="single-channel"):
        contour_from_depth(np.zeros((20, 20, 3)), mm_per_px=0.4, depth_window_mm=(1, 2))
    with pytest.raises(ContourError, match="file not found"):
        contour_from_depth(tmp_path / "none.png", mm_per_px=0.4, depth_window_mm=(1, 2))


# ------------------------------------------------------------------------------- CSV


def test_csv_mm_and_m(tmp_path):
    pts = circle_points(90, 45.0)  # mm
    f = tmp_path / "ball_mm.csv"
    pts = pts.tolist()
    f.write_text("# a ball\nx_mm,y_mm\n" + "\n".join(f"{x!r},{y!r}" for x, y in pts) + "\n")
    c = contour_from_csv(f)
    np.testing.assert_allclose(c.points_m, np.array(pts) * 1e-3, rtol=1e-15, atol=1e-18)
    assert c.name == "ball_mm" and c.source == f"csv:{f}"
    g = tmp_path / "ball_m.csv"
    rows = "\n".join(f"{i};{x / 1e3!r};{y / 1e3!r}" for i, (x, y) in enumerate(pts))
    g.write_text("id; X_M ;Y_M\n" + rows)  # ';' separator, extra column, case, spaces
    c2 = contour_from_csv(g, name="b")
    np.testing.assert_allclose(c2.points_m, c.points_m, rtol=1e-15, atol=1e-18)
    assert c2.name == "b"
    h = tmp_path / "cw_mm.csv"  # clockwise, closed, with column order swapped
    h.write_text("y_mm,x_mm\n" + "\n".join(f"{y},{x}" for x, y in [*pts[::-1], pts[-1]]))
    c3 = contour_from_csv(h)
    assert c3.area_m2 == pytest.approx(c.area_m2, rel=1e-12) and c3.n_points == 90


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("# only a comment\n", "empty"),
        ("0,0\n10,0\n0,10\n", "line 1 is not a header"),
        ("x,y\n0,0\n10,0\n0,10\n", r"expected exactly one of the column pairs"),
        ("x_mm,y_mm,x_m,y_m\n0,0,0,0\n1,0,1,0\n0,1,0,1\n", "both"),
        ("x_mm,y_mm\n0,0\n10,abc\n0,10\n", r"line 3: y_mm = 'abc' is not a number"),
        ("x_mm,y_mm\n0,0\n10\n0,10\n", r"line 3: no value for y_mm"),
        ("x_mm,y_mm\n0,0\n10,nan\n0,10\n", "line 3: y_mm = 'nan' is not finite"),
        ("x_mm,y_mm\n0,0\n10,0\n", "2 point row"),
        ("x_mm,y_mm\n0,0\n50,50\n50,0\n0,50\n", "intersects itself"),
        ("x_m,y_m\n0,0\n45,0\n0,45\n", r"45000 mm across.*units='m'.*implausibly large"),
    ],
)
def test_csv_errors(tmp_path, text, match):
    f = tmp_path / "pts.csv"
    f.write_text(text)
    with pytest.raises(ContourError, match=match) as exc:
        contour_from_csv(f)
    assert str(f) in str(exc.value)


def test_csv_unreadable(tmp_path):
    with pytest.raises(ContourError, match=r"missing\.csv: file not found"):
        contour_from_csv(tmp_path / "missing.csv")
    b = tmp_path / "bin.csv"
    b.write_bytes(b"\xff\xfe\x00\x81\x00garbage")
    with pytest.raises(ContourError, match="not a UTF-8 text file"):
        contour_from_csv(b)
    with pytest.raises(ContourError, match="cannot read"):
        contour_from_csv(tmp_path)  # a directory


def test_small_loops_are_cut_out_and_a_figure_eight_is_refused():
    from softshape.planning.contour import normalise_polygon, remove_small_loops, signed_area

    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    p = np.column_stack([np.cos(t), np.sin(t)]) * 50.0
    # a fold: points 40 and 41 swapped (the outline crosses itself there)
    folded = p.copy()
    folded[[40, 41]] = folded[[41, 40]]
    # and a spike that doubles back on itself
    folded = np.insert(folded, 120, folded[119] + 3 * (folded[119] - folded[118]), axis=0)
    folded = np.insert(folded, 121, folded[119], axis=0)
    with pytest.raises(ContourError, match="itself"):
        normalise_polygon(folded)
    out, cut = remove_small_loops(folded, max_points=10)
    assert cut == 2
    normalise_polygon(out)  # simple now
    assert len(out) >= 198 and abs(signed_area(out) / signed_area(p) - 1) < 1e-3
    eight = np.column_stack([np.sin(t), np.sin(t) * np.cos(t)]) * 50.0
    with pytest.raises(ContourError, match="intersects itself"):
        remove_small_loops(eight, max_points=10)
