"""Signed distances and normals of the rigid obstacles, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from softshape import SoftshapeError
from softshape.mechanics.obstacles import Cylinder, Plane, Prism, Sphere


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_sphere_distance_and_normal(rng):
    c = np.array([0.01, -0.02, 0.03])
    ball = Sphere(c, 0.025)
    pts = rng.normal(size=(50, 3)) * 0.05
    d, n = ball.signed_distance(pts)
    np.testing.assert_allclose(d, np.linalg.norm(pts - c, axis=1) - 0.025, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    # the closest surface point lies on the sphere and the normal points out of it
    surface = pts - d[:, None] * n
    np.testing.assert_allclose(np.linalg.norm(surface - c, axis=1), 0.025, atol=1e-15)


def test_cylinder_ignores_the_axial_coordinate(rng):
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    cyl = Cylinder((0, 0, 0), 0.03, axis=(2.0, 2.0, 0.0))
    np.testing.assert_allclose(cyl.axis, axis)
    pts = rng.normal(size=(40, 3)) * 0.05
    d, n = cyl.signed_distance(pts)
    d2, n2 = cyl.signed_distance(pts + 0.7 * axis)
    np.testing.assert_allclose(d, d2, atol=1e-15)
    np.testing.assert_allclose(n, n2, atol=1e-12)
    radial = pts - (pts @ axis)[:, None] * axis
    np.testing.assert_allclose(d, np.linalg.norm(radial, axis=1) - 0.03, atol=1e-15)
    np.testing.assert_allclose(n @ axis, 0.0, atol=1e-12)


def test_plane_half_space():
    table = Plane((0, -0.05, 0), (0, 2, 0))
    d, n = table.signed_distance([[0.3, 0.0, 1.0], [0.0, -0.06, 0.0]])
    np.testing.assert_allclose(d, [0.05, -0.01])
    np.testing.assert_allclose(n, [[0, 1, 0], [0, 1, 0]])


@pytest.mark.parametrize("reverse", [False, True])
def test_prism_square_either_orientation(reverse):
    sq = np.array([[0, 0], [0.02, 0], [0.02, 0.02], [0, 0.02]], dtype=float)
    prism = Prism(sq[::-1] if reverse else sq)
    pts = np.array(
        [
            [0.01, 0.01, 0.5],  # centre: inside, 10 mm from every side
            [0.01, 0.03, 0.0],  # above the top side
            [0.03, 0.03, 0.0],  # beyond a corner
            [0.019, 0.01, 0.0],  # inside, near the right side
        ]
    )
    d, n = prism.signed_distance(pts)
    np.testing.assert_allclose(d, [-0.01, 0.01, np.hypot(0.01, 0.01), -0.001], atol=1e-15)
    np.testing.assert_allclose(n[1], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(n[2], [np.sqrt(0.5), np.sqrt(0.5), 0], atol=1e-12)
    np.testing.assert_allclose(n[3], [1, 0, 0], atol=1e-12)


def test_prism_of_a_polygonal_circle_approaches_the_cylinder():
    t = np.linspace(0, 2 * np.pi, 721)[:-1]
    poly = 0.04 * np.c_[np.cos(t), np.sin(t)]
    pts = np.array([[0.05, 0.0, 0.0], [0.0, -0.02, 0.0], [0.03, 0.03, 0.0]])
    d_p, n_p = Prism(poly).signed_distance(pts)
    d_c, n_c = Cylinder((0, 0, 0), 0.04).signed_distance(pts)
    np.testing.assert_allclose(d_p, d_c, atol=0.04 * (1 - np.cos(np.pi / 720)) + 1e-12)
    np.testing.assert_allclose(n_p, n_c, atol=5e-3)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Sphere((0, 0, 0), 0.0), "positive radius"),
        (lambda: Cylinder((0, 0, 0), -1.0), "positive radius"),
        (lambda: Sphere((0, np.nan, 0), 0.01), "center_m"),
        (lambda: Cylinder((0, 0, 0), 0.01, axis=(0, 0, 0)), "non-zero direction"),
        (lambda: Plane((0, 0, 0), (0, 0, 0)), "non-zero direction"),
        (lambda: Prism([[0, 0], [1, 1]]), "M >= 3"),
        (lambda: Prism([[0, 0], [1, 1], [2, 2]]), "no area"),
    ],
)
def test_bad_geometry_is_refused(make, match):
    with pytest.raises(SoftshapeError, match=match):
        make()
