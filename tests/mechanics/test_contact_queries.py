"""The compiled queries of the contact solver against plain references written here: the
polygon distance with its bounding boxes (against the loop over every edge) and the choice of
new candidate stations."""

from __future__ import annotations

import numpy as np
import pytest

from softshape.mechanics import Prism
from softshape.mechanics._contact_kernels import new_candidates_nb
from softshape.mechanics.obstacles import Obstacle


def _plain_polygon(prism: Prism, pts: np.ndarray):
    """Signed distance and blended normal over every edge (vectorised), even-odd inside."""
    a = prism.polygon_m
    b = np.roll(a, -1, axis=0)
    e = b - a
    q = pts[:, None, :2]
    t = np.clip(np.sum((q - a) * e, axis=2) / np.sum(e * e, axis=1), 0.0, 1.0)
    d2 = np.sum((q - (a + t[..., None] * e)) ** 2, axis=2)
    k = np.argmin(d2, axis=1)  # the first of equally near edges
    tk = t[np.arange(len(pts)), k]
    vn = prism._vertex_normals
    n = (1 - tk)[:, None] * vn[k] + tk[:, None] * vn[(k + 1) % len(a)]
    n /= np.linalg.norm(n, axis=1)[:, None]
    qy, qx = pts[:, None, 1], pts[:, None, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (qy - a[:, 1]) * e[:, 0] / e[:, 1]
    cross = ((a[:, 1] > qy) != (b[:, 1] > qy)) & (x_cross > qx)
    inside = np.count_nonzero(cross, axis=1) % 2 == 1
    d = np.sqrt(d2[np.arange(len(pts)), k])
    return np.where(inside, -d, d), n


@pytest.mark.parametrize("seed", range(8))
def test_bounded_polygon_query_equals_the_loop_over_every_edge(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(3, 300))
    t = np.sort(rng.uniform(0.0, 2 * np.pi, m))
    r = 0.03 * (1 + 0.4 * rng.uniform(-1, 1, m)) if seed % 2 else np.full(m, 0.03)
    poly = np.c_[r * np.cos(t), 0.7 * r * np.sin(t)] + rng.uniform(-0.05, 0.05, 2)
    if seed % 4 == 0:  # coordinates shared by many vertices: ties and rays through vertices
        poly = np.round(poly, 3)
        poly = poly[np.any(poly != np.roll(poly, 1, axis=0), axis=1)]
    prism = Prism(poly)
    pts = np.c_[rng.uniform(-0.1, 0.1, (400, 2)), np.zeros(400)]
    pts[:60, :2] = prism.polygon_m[rng.integers(0, len(prism.polygon_m), 60)]  # vertices
    pts[60:120, 1] = prism.polygon_m[rng.integers(0, len(prism.polygon_m), 60), 1]
    walk = np.cumsum(rng.normal(0.0, 0.002, (300, 2)), axis=0) + poly.mean(axis=0)
    pts = np.r_[pts, np.c_[walk, np.zeros(300)]]  # a curve's stations: the seeded bound
    d, n = prism.signed_distance(pts)
    d_ref, n_ref = _plain_polygon(prism, pts)
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.sign(d), np.sign(d_ref))
    np.testing.assert_allclose(n[:, :2], n_ref, rtol=0, atol=1e-12)


def test_new_candidates_deepest_of_each_stretch_then_the_coarse_near_surface():
    dense = np.full((2, 20), 1.0)
    dense[0, 2:6] = [-0.2, -0.5, -0.5, -0.1]  # a stretch: its first deepest station, 3
    dense[0, 9:11] = [-0.3, -0.4]  # a stretch whose deepest station is taken: the next, 9
    dense[1, 14:16] = [-0.6, -0.2]
    dense[1, 3] = 1e-4  # near the surface, on the coarse grid
    dense[0, 7] = -1e-9  # within the tolerance: near, not penetrating
    taken = np.zeros((2, 20), dtype=np.bool_)
    taken[0, 10] = True
    coarse = np.array([3, 7, 11, 15, 19])
    out = np.empty((40, 2), dtype=np.int64)
    c = new_candidates_nb(dense, coarse, taken, 1e-6, 1e-3, out)
    got = [tuple(r) for r in out[:c].tolist()]
    # the stretches per obstacle (0: stations 3 and 9, 1: station 14), then the coarse
    # stations within the margin of the surface ((7, 0) and (3, 1); (15, 1) is deep)
    assert got == [(3, 0), (9, 0), (14, 1), (7, 0), (3, 1)]


def test_prism_normal_derivative_is_the_central_difference_in_all_three_axes():
    t = np.linspace(0.0, 2 * np.pi, 181)[:-1]
    prism = Prism(0.03 * np.c_[np.cos(t), 0.8 * np.sin(t)])
    rng = np.random.default_rng(5)
    pts = np.c_[rng.uniform(-0.05, 0.05, (60, 2)), rng.normal(size=60)]
    D = prism.normal_derivative(pts)
    np.testing.assert_array_equal(D, Obstacle.normal_derivative(prism, pts))
    assert np.abs(D[:, :2, :2]).max() > 1.0  # [1/m]: the outline's curvature is seen
