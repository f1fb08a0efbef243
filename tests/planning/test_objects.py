"""Tests of the built-in objects (softshape.planning.objects)."""

from __future__ import annotations

import numpy as np
import pytest

from softshape.planning.contour import Contour, ContourError
from softshape.planning.objects import (
    BALL_DIAMETER_M,
    BUILTIN_OBJECTS,
    MANGO_SIZE_M,
    builtin_object,
    mango_curve,
)


def test_names():
    assert set(BUILTIN_OBJECTS) == {"ball", "mango"}
    for name in BUILTIN_OBJECTS:
        c = builtin_object(name)
        assert isinstance(c, Contour)
        assert c.name == name and c.source == f"builtin:{name}"
    assert builtin_object(" Mango ").name == "mango"


def test_unknown_name_lists_known():
    with pytest.raises(ContourError, match=r"unknown built-in object 'apple'.*'ball', 'mango'"):
        builtin_object("apple")


@pytest.mark.parametrize("bad", [0, 15, 2.5, True, "100"])
def test_bad_n_points(bad):
    with pytest.raises(ContourError, match="n_points"):
        builtin_object("ball", n_points=bad)


# ------------------------------------------------------------------------------- ball


@pytest.mark.parametrize("n", [16, 720, 5000])
def test_ball_length_and_geometry(n):
    r = BALL_DIAMETER_M / 2
    c = builtin_object("ball", n_points=n)
    assert c.n_points == n
    np.testing.assert_allclose(np.linalg.norm(c.points_m, axis=1), r, rtol=1e-15)
    # inscribed regular n-gon: exact closed form, and pi*d up to its O(1/n^2) deficit
    assert c.length_m == pytest.approx(2 * n * r * np.sin(np.pi / n), rel=1e-13)
    deficit = np.pi**2 / (6 * n**2)  # 1 - sin(x)/x with x = pi/n, leading term
    assert c.length_m == pytest.approx(np.pi * 0.090, rel=1.01 * deficit)
    assert c.length_m < np.pi * 0.090
    assert c.area_m2 == pytest.approx(0.5 * n * r**2 * np.sin(2 * np.pi / n), rel=1e-13)
    np.testing.assert_allclose(c.centroid_m, 0.0, atol=1e-15)


def test_ball_default_length_is_pi_times_90_mm():
    c = builtin_object("ball")
    assert c.n_points == 720
    assert c.length_m == pytest.approx(np.pi * 90e-3, rel=1.01 * np.pi**2 / (6 * 720**2))
    assert c.size_m == pytest.approx(90e-3, rel=1e-12)


def test_ball_curvature():
    c = builtin_object("ball")
    theta = 2 * np.pi / c.n_points
    assert np.max(np.abs(c.curvature() * 0.045 - 1)) <= theta**2 / 8


# ------------------------------------------------------------------------------- mango


def test_mango_analytic_bounding_box():
    """Dense sampling of the analytic curve (2e6 points): exactly 105 mm x 75 mm, centred."""
    p = mango_curve(np.linspace(0, 2 * np.pi, 2_000_001))
    lo, hi = p.min(axis=0), p.max(axis=0)
    np.testing.assert_allclose(lo, [-0.0525, -0.0375], atol=1e-12)
    np.testing.assert_allclose(hi, [0.0525, 0.0375], atol=1e-12)
    assert MANGO_SIZE_M == (0.105, 0.075)


def analytic_curvature(t: np.ndarray) -> np.ndarray:
    """Curvature of mango_curve from central differences in t (independent of the class)."""
    h = 1e-4
    p0, pm, pp = mango_curve(t), mango_curve(t - h), mango_curve(t + h)
    d1 = (pp - pm) / (2 * h)
    d2 = (pp - 2 * p0 + pm) / h**2
    return (d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]) / np.linalg.norm(d1, axis=-1) ** 3


def test_mango_shape_properties():
    t = np.linspace(0, 2 * np.pi, 20_000, endpoint=False)
    k = analytic_curvature(t)
    assert np.all(k > 0)  # convex
    r_min, r_max = 1 / k.max(), 1 / k.min()
    assert 0.010 < r_min < 0.020  # the tip
    assert r_max / r_min > 5  # clearly varying curvature
    assert abs(np.angle(np.exp(1j * t[np.argmax(k)]))) < 0.3  # sharpest near the tip (+x)
    np.testing.assert_allclose(mango_curve(0.0), [0.0525, mango_curve(0.0)[1]])


def test_mango_contour_on_curve_and_bbox():
    c = builtin_object("mango")
    x, y = c.points_m[:, 0], c.points_m[:, 1]
    # each vertex is on the analytic curve: x = 52.5 mm cos t gives t up to sign
    t = np.arccos(np.clip(x / 0.0525, -1, 1))
    ya, yb = mango_curve(t)[:, 1], mango_curve(-t)[:, 1]
    assert np.max(np.minimum(np.abs(y - ya), np.abs(y - yb))) < 1e-12
    # polygon bounding box: the analytic one, less the sagitta h^2 / (8 R) of a chord at most
    h = c.segment_lengths_m.max()
    sag = h**2 / (8 * 0.010)
    b = c.bounds_m
    np.testing.assert_allclose(b, [-0.0525, -0.0375, 0.0525, 0.0375], atol=sag)
    assert b[2] - b[0] == pytest.approx(0.105, abs=2 * sag)
    assert b[3] - b[1] == pytest.approx(0.075, abs=2 * sag)


def test_mango_uniform_in_arc_length():
    c = builtin_object("mango", n_points=720)
    # reference arc length of the analytic curve by a fine polyline (1e6 chords)
    tt = np.linspace(0, 2 * np.pi, 1_000_001)
    length = np.linalg.norm(np.diff(mango_curve(tt), axis=0), axis=1).sum()
    h = length / 720
    seg = c.segment_lengths_m
    # chord of an arc h with curvature radius >= 10 mm: h (1 - h^2/(24 R^2)) <= chord <= h
    assert np.all(seg <= h * (1 + 1e-8))
    assert np.all(seg >= h * (1 - h**2 / (24 * 0.010**2)) * (1 - 1e-8))


def test_mango_area_centroid_axis():
    c = builtin_object("mango", n_points=2000)
    p = mango_curve(np.linspace(0, 2 * np.pi, 200_000, endpoint=False))
    x, y = p[:, 0], p[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert c.area_m2 == pytest.approx(area, rel=1e-5)
    assert 0.7 * np.pi / 4 * 0.105 * 0.075 < c.area_m2 < np.pi / 4 * 0.105 * 0.075 * 1.1
    e = c.principal_axis
    assert abs(np.degrees(np.arctan2(e[1], e[0]))) < 5  # long axis along x
    assert np.all(c.curvature() > 0)
