"""softshape._geometry: round trips, closed forms and invariants (seeded)."""

from __future__ import annotations

import numpy as np
import pytest

from softshape import _geometry as g

RNG = np.random.default_rng(20261216)


def _random_quaternions(*shape: int) -> np.ndarray:
    q = RNG.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _matrix_closed_form(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_matrix_from_quaternion_closed_form_and_batch_axes():
    q = _random_quaternions(5, 7)
    R = g.matrix_from_quaternion(q)
    assert R.shape == (5, 7, 3, 3)
    np.testing.assert_allclose(R[2, 3], _matrix_closed_form(q[2, 3]), atol=1e-14)
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-13
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)


def test_quaternion_round_trip_canonical_sign():
    q = _random_quaternions(200)
    back = g.quaternion_from_matrix(g.matrix_from_quaternion(q))
    assert np.all(back[:, 0] >= 0)
    np.testing.assert_allclose(back, q * np.sign(q[:, :1]), atol=1e-12)


def test_quaternion_product_is_composition_of_rotations():
    p, q = _random_quaternions(50), _random_quaternions(50)
    Rp, Rq = g.matrix_from_quaternion(p), g.matrix_from_quaternion(q)
    np.testing.assert_allclose(
        g.matrix_from_quaternion(g.quaternion_multiply(p, q)), Rp @ Rq, atol=1e-12
    )
    ident = g.quaternion_multiply(q, g.quaternion_conjugate(q))
    np.testing.assert_allclose(ident, np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-14)


def test_skew_is_the_cross_product():
    a, b = RNG.normal(size=(2, 30, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", g.skew(a), b), np.cross(a, b), atol=1e-14)


def test_exp_log_round_trip_and_closed_form():
    w = RNG.normal(size=(100, 3))
    w *= (RNG.uniform(0, np.pi - 1e-3, size=100) / np.linalg.norm(w, axis=1))[:, None]
    np.testing.assert_allclose(g.rotation_log(g.rotation_exp(w)), w, atol=1e-10)
    # Rodrigues: R = I + sin(t) K + (1 - cos(t)) K^2 for a unit axis
    t, axis = 0.7, np.array([0.0, 0.6, 0.8])
    K = g.skew(axis)
    np.testing.assert_allclose(
        g.rotation_exp(t * axis),
        np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K,
        atol=1e-15,
    )


@pytest.mark.parametrize("anti", [False, True])
def test_smallest_rotations_map_a_to_b_about_their_normal(anti):
    a = RNG.normal(size=(40, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = -a if anti else RNG.normal(size=(40, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    R = g.smallest_rotations(a, b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, a), b, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    if not anti:  # the axis a x b is fixed: the rotation is the smallest one
        n = np.cross(a, b)
        np.testing.assert_allclose(np.einsum("nij,nj->ni", R, n), n, atol=1e-12)


def test_transport_frames_turns_d3_to_the_tangent():
    F = g.matrix_from_quaternion(_random_quaternions(10))
    t = RNG.normal(size=(10, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    out = g.transport_frames(F, t)
    np.testing.assert_allclose(out[:, :, 2], t, atol=1e-12)
    # d1 stays perpendicular to the turning axis' plane change: frames stay orthonormal
    np.testing.assert_allclose(
        np.swapaxes(out, 1, 2) @ out, np.broadcast_to(np.eye(3), out.shape), atol=1e-12
    )


def test_resampling_of_a_circle_is_uniform_in_arc_length():
    th = np.sort(RNG.uniform(0, np.pi, 300))
    th[0], th[-1] = 0.0, np.pi
    pts = np.c_[np.cos(th), np.sin(th), np.zeros_like(th)]
    q = g.resample_uniform(pts, 51)
    d = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert np.ptp(d) < 1e-3 * d.mean()
    np.testing.assert_array_equal(q[[0, -1]], pts[[0, -1]])
    c = g.polyline_arc_lengths(pts)
    assert c[0] == 0.0 and c[-1] == pytest.approx(np.pi, rel=1e-4)


def test_resample_uniform_repeated_and_bad_points():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]])
    np.testing.assert_allclose(g.resample_uniform(p, 5)[:, 0], [0, 0.5, 1, 1.5, 2])
    assert np.all(np.isnan(g.resample_uniform(np.zeros((3, 3)), 4)))
    p[1, 1] = np.nan
    assert np.all(np.isnan(g.resample_uniform(p, 4)))


def test_smallest_rotation_of_one_pair_equals_the_batched_formula():
    a = RNG.normal(size=(20, 3))
    b = RNG.normal(size=(20, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[3] = -a[3]
    batch = g.smallest_rotations(a, b)
    for k in range(20):
        np.testing.assert_allclose(g.smallest_rotations(a[k], b[k]), batch[k], atol=1e-15)
        assert g.smallest_rotations(a[k : k + 1], b[k : k + 1]).shape == (1, 3, 3)
