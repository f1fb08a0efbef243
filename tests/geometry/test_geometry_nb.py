"""softshape._geometry_nb: the numba twins agree with softshape._geometry (seeded)."""

from __future__ import annotations

import numpy as np
import pytest

from softshape import _geometry as g
from softshape import _geometry_nb as gnb

RNG = np.random.default_rng(20261217)


def _pure(u: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], u])


@pytest.mark.parametrize("k", range(4))
def test_products_agree_with_the_numpy_product(k):
    a, b = RNG.normal(size=(2, 4))
    u = RNG.normal(size=3)
    np.testing.assert_allclose(gnb.qmul(*a, *b), g.quaternion_multiply(a, b), rtol=1e-14)
    np.testing.assert_allclose(
        gnb.qmul_conj(*a, *b),
        g.quaternion_multiply(a, g.quaternion_conjugate(b)),
        rtol=1e-14,
        atol=1e-15,
    )
    np.testing.assert_allclose(
        gnb.qmul_pure(*a, *u), g.quaternion_multiply(a, _pure(u)), rtol=1e-14, atol=1e-15
    )
    np.testing.assert_allclose(
        gnb.pure_qmul(*u, *a), g.quaternion_multiply(_pure(u), a), rtol=1e-14, atol=1e-15
    )
    out = np.empty(4)
    gnb.qmul_into(a, b, out)
    np.testing.assert_allclose(out, g.quaternion_multiply(a, b), rtol=1e-14)


def test_matrix_from_quaternion_is_homogeneous_and_matches_numpy():
    q = RNG.normal(size=4) * 3.7  # not of unit norm
    R = np.empty((3, 3))
    gnb.matrix_from_quaternion(*q, R)
    np.testing.assert_allclose(R, g.matrix_from_quaternion(q), atol=1e-14)


def test_quaternion_tangents_are_the_kernels_third_column_bit_for_bit():
    # a batch of non-unit quaternions: the numpy twin of the kernel's frame, the same floats,
    # and (to rounding) the third column of the normalised rotation
    q = RNG.normal(size=(5, 7, 4)) * RNG.uniform(0.5, 2.0, size=(5, 7, 1))
    got = g.quaternion_tangents(q)
    assert got.shape == (5, 7, 3)
    R = np.empty((3, 3))
    for idx in np.ndindex(5, 7):
        gnb.matrix_from_quaternion(*q[idx], R)
        np.testing.assert_array_equal(got[idx], R[:, 2])
    np.testing.assert_allclose(got, g.matrix_from_quaternion(q)[..., :, 2], atol=1e-15)


def test_matrix_derivative_matches_central_differences():
    q = RNG.normal(size=4)
    dq = RNG.normal(size=4)
    R = np.empty((3, 3))
    dR = np.empty((3, 3))
    gnb.matrix_from_quaternion(*q, R)
    gnb.matrix_from_quaternion_derivative(*q, *dq, R, dR)
    h = 1e-6
    Rp, Rm = np.empty((3, 3)), np.empty((3, 3))
    gnb.matrix_from_quaternion(*(q + h * dq), Rp)
    gnb.matrix_from_quaternion(*(q - h * dq), Rm)
    np.testing.assert_allclose(dR, (Rp - Rm) / (2 * h), atol=1e-8)


@pytest.mark.parametrize("branch", range(4))
def test_quaternion_from_matrix_every_branch(branch):
    # a rotation whose largest of (trace, R00, R11, R22) selects each branch of Shepperd's method
    axis = np.eye(3)[branch - 1] if branch else RNG.normal(size=3)
    angle = 0.3 if branch == 0 else 2.9
    R = g.rotation_exp(angle * axis / np.linalg.norm(axis))
    q = gnb.quaternion_from_matrix(np.ascontiguousarray(R))
    assert q[0] >= 0.0
    np.testing.assert_allclose(q, g.quaternion_from_matrix(R), atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-13, 1e-6, 0.7, 3.0])
def test_quaternion_exp_is_the_so3_exponential(angle):
    axis = RNG.normal(size=3)
    t = angle * axis / np.linalg.norm(axis)
    q = np.array(gnb.quaternion_exp(*t))
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(g.matrix_from_quaternion(q), g.rotation_exp(t), atol=1e-15)
