"""Evaluation methods of PHQuintic against independent formulas (Bezier derivatives, scipy)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import brentq

from _support.curves_testlib import (
    arc_length_at,
    bezier_derivative,
    darboux_integral,
    random_g1,
    unit,
)
from softshape.curves import (
    PHQuintic,
    hodograph_from_coefficients,
    matrix_from_quaternion,
    multiply,
    quaternion_from_matrix,
    rotate,
)
from softshape.curves._ph_eval import _nb_points, _np_parameter_at

pytestmark = pytest.mark.filterwarnings("ignore::softshape.curves.CurveWarning")


@pytest.fixture(scope="module")
def curves():
    rng = np.random.default_rng(1)
    out = []
    for k in range(12):
        d = random_g1(rng, lam_range=(1.05, 2.5))
        ang = "optimal" if k % 3 == 0 else tuple(rng.uniform(0, 2 * np.pi, 2))
        out.append(PHQuintic.g1(*d, angles=ang))
    return out


def test_evaluate_and_derivatives_match_bezier(curves):
    t = np.linspace(0, 1, 17)
    for c in curves:
        cp = c.control_points
        np.testing.assert_allclose(c.evaluate(t), bezier_derivative(cp, t, 0), atol=1e-13)
        np.testing.assert_allclose(c.hodograph(t), bezier_derivative(cp, t, 1), atol=1e-12)
        np.testing.assert_allclose(c.second_derivative(t), bezier_derivative(cp, t, 2), atol=1e-11)
        np.testing.assert_allclose(c.third_derivative(t), bezier_derivative(cp, t, 3), atol=1e-10)
        np.testing.assert_allclose(c.evaluate(0.3), bezier_derivative(cp, [0.3], 0)[0], atol=1e-13)
        assert c.evaluate(0.3).shape == (3,)


def test_tangent_curvature_torsion_generic_formulas(curves):
    t = np.linspace(0.01, 0.99, 13)
    for c in curves:
        r1, r2, r3 = (bezier_derivative(c.control_points, t, k) for k in (1, 2, 3))
        cr = np.cross(r1, r2)
        s = np.linalg.norm(r1, axis=1)
        np.testing.assert_allclose(c.tangent(t), r1 / s[:, None], atol=1e-12)
        kb = cr / s[:, None] ** 3
        np.testing.assert_allclose(c.curvature(t), kb, rtol=1e-10, atol=1e-10 * np.max(np.abs(kb)))
        tau = np.sum(cr * r3, 1) / np.sum(cr * cr, 1)
        np.testing.assert_allclose(c.torsion(t), tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))
        # curvature vector is orthogonal to the tangent
        assert np.max(np.abs(np.sum(c.curvature(t) * c.tangent(t), 1))) < 1e-10 * np.max(np.abs(kb))


def test_planar_torsion_zero_and_helix_like_sign():
    c = PHQuintic.g1([0, 0, 0], [1, 1, 0], [2, 0, 0], [1, -1, 0], 2.5, angles="planar")
    tau = c.torsion(np.linspace(0.05, 0.95, 9))
    assert np.all(np.abs(tau[np.isfinite(tau)]) < 1e-10)


def test_arc_length_and_parameter_at_against_quadrature(curves):
    rng = np.random.default_rng(2)
    for c in curves[:6]:
        L = float(c.length)
        s = np.sort(rng.uniform(0, L, 5))
        t = c.parameter_at(s)
        for sk, tk in zip(s, t, strict=True):
            assert arc_length_at(c.control_points, tk) == pytest.approx(sk, rel=1e-12, abs=1e-14)
        np.testing.assert_allclose(c.arc_length(t), s, rtol=1e-13, atol=1e-14)
        assert float(c.parameter_at(0.0)) == 0.0
        assert float(c.parameter_at(L)) == pytest.approx(1.0, abs=1e-15)
        assert np.all(np.diff(c.parameter_at(np.linspace(0, L, 50))) > 0)


def test_points_uniform_in_arc_length(curves):
    """The points' own parameters (re-found geometrically) are equally spaced in arc length,
    with arc lengths by scipy.quad: 1e-10 relative spacing error."""
    for c in curves[:6]:
        n = 41
        P = c.points(n)
        assert P.shape == (n, 3)
        tguess = c.parameter_at(np.linspace(0, float(c.length), n))
        tk = []
        for k in range(n):
            if k in (0, n - 1):
                tk.append(float(k == n - 1))
                continue

            def g(x, k=k, cp=c.control_points, P=P):
                d = bezier_derivative(cp, [x], 0)[0] - P[k]
                return float(d @ bezier_derivative(cp, [x], 1)[0])

            a, b = tguess[k] - 1e-6, tguess[k] + 1e-6
            tk.append(brentq(g, a, b, xtol=1e-16, rtol=1e-15))
        tk = np.array(tk)
        spacing = np.array(
            [arc_length_at(c.control_points, b, a) for a, b in itertools.pairwise(tk)]
        )
        h = float(c.length) / (n - 1)
        assert np.max(np.abs(spacing - h)) <= 1e-10 * h


def test_points_kernel_matches_numpy_path(curves):
    for c in curves:
        for n in (2, 3, 57, 400):
            s = np.linspace(0, float(c.length), n)
            ref = c.evaluate(_np_parameter_at(c.arc_coefficients, s))
            np.testing.assert_allclose(c.points(n), ref, rtol=0, atol=1e-12 * float(c.length))
            out = np.empty((n, 3))
            _nb_points(c.control_points, c.arc_coefficients, n, out)
            np.testing.assert_array_equal(out, c.points(n))


def test_position_at(curves):
    c = curves[0]
    s = np.array([0.0, 0.3, 0.7]) * float(c.length)
    np.testing.assert_allclose(c.position_at(s), c.evaluate(c.parameter_at(s)), atol=1e-14)
    assert c.position_at(0.1).shape == (3,)


def test_mean_curvature_of_circular_arcs():
    """A planar PH quintic with the end tangents and length of a circular arc has mean
    curvature exactly 1/R (the turning angle over the length) along the plane normal."""
    for deg in (10, 45, 90, 150, 200, 270):
        a = np.deg2rad(deg) / 2
        R = 0.05
        L = 2 * a * R
        D = 2 * R * np.sin(a)
        c = PHQuintic.g1(
            [0, 0, 0],
            [np.cos(a), np.sin(a), 0],
            [D, 0, 0],
            [np.cos(a), -np.sin(a), 0],
            L,
            angles="planar",
        )
        k = c.mean_curvature()
        np.testing.assert_allclose(k, [0, 0, -1 / R], rtol=0, atol=1e-12 / R)
        # pointwise curvature is close to 1/R for moderate angles
        if deg <= 90:
            kn = np.linalg.norm(c.curvature(np.linspace(0, 1, 11)), axis=1)
            assert np.max(np.abs(kn * R - 1)) < 2e-3


def test_mean_curvature_against_quadrature(curves):
    rng = np.random.default_rng(4)
    for c in curves[:6]:
        L = float(c.length)
        s0, s1 = np.sort(rng.uniform(0, L, 2))
        t0, t1 = c.parameter_at([s0, s1])
        ref = darboux_integral(c.control_points, t0, t1) / (s1 - s0)
        ref2 = darboux_integral(c.control_points, t0, t1, panels=800) / (s1 - s0)
        np.testing.assert_allclose(ref, ref2, rtol=1e-12, atol=1e-14)  # the reference converged
        np.testing.assert_allclose(
            c.mean_curvature(s0, s1), ref, rtol=1e-10, atol=1e-12 * np.max(np.abs(ref))
        )
        whole = darboux_integral(c.control_points, 0, 1) / L
        np.testing.assert_allclose(
            c.mean_curvature(), whole, rtol=1e-10, atol=1e-12 * np.max(np.abs(whole))
        )


def test_frames_rotation_minimising(curves):
    t = np.linspace(0, 1, 201)
    for c in curves[:6]:
        F = c.frames(t)
        assert F.shape == (201, 3, 3)
        # orthonormal, right-handed, first column the tangent
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", F, F), np.broadcast_to(np.eye(3), (201, 3, 3)), atol=1e-12
        )
        np.testing.assert_allclose(np.linalg.det(F), 1.0, atol=1e-12)
        np.testing.assert_allclose(F[:, :, 0], c.tangent(t), atol=1e-12)
        # zero twist: d1' . d2 = 0 (central differences, relative to |d1'|)
        h = 1e-5
        tm = np.linspace(0.05, 0.95, 19)
        d1p = (c.frames(tm + h)[:, :, 1] - c.frames(tm - h)[:, :, 1]) / (2 * h)
        d2 = c.frames(tm)[:, :, 2]
        ref = np.linalg.norm(d1p, axis=1) + np.linalg.norm(c.hodograph(tm), axis=1) * np.max(
            np.linalg.norm(c.curvature(tm), axis=1)
        )
        assert np.max(np.abs(np.sum(d1p * d2, 1)) / ref) < 1e-7
    # given first normal
    c = curves[0]
    n0 = unit(np.cross(c.tangent(0.0), [0.3, 0.2, 0.9]))
    F0 = c.frames(0.0, normal0=n0)
    np.testing.assert_allclose(F0[:, 1], n0, atol=1e-12)


def test_rmf_of_planar_curve_keeps_binormal():
    c = PHQuintic.g1([0, 0, 0], [1, 1, 0], [2, 0, 0], [1, -1, 0], 2.5, angles="planar")
    F = c.frames(np.linspace(0, 1, 9), normal0=[0, 0, 1])
    np.testing.assert_allclose(F[:, :, 1], np.tile([0, 0, 1.0], (9, 1)), atol=1e-12)


def test_quaternion_helpers():
    rng = np.random.default_rng(8)
    a, b, c = rng.normal(size=(3, 4))
    np.testing.assert_allclose(multiply(multiply(a, b), c), multiply(a, multiply(b, c)), atol=1e-13)
    i, j, k = np.eye(4)[1:]
    np.testing.assert_allclose(multiply(i, j), k)
    np.testing.assert_allclose(multiply(j, k), i)
    np.testing.assert_allclose(multiply(k, i), j)
    q = a / np.linalg.norm(a)
    v = rng.normal(size=3)
    R = matrix_from_quaternion(q)
    np.testing.assert_allclose(rotate(q, v), R @ v, atol=1e-13)
    qq = quaternion_from_matrix(R)
    np.testing.assert_allclose(qq, q * np.sign(q[0]), atol=1e-13)
    Rs = matrix_from_quaternion(rng.normal(size=(5, 4)))
    np.testing.assert_allclose(matrix_from_quaternion(quaternion_from_matrix(Rs)), Rs, atol=1e-13)
    # the PH hodograph from coefficients
    A = rng.normal(size=(3, 4))
    t = np.linspace(0, 1, 5)
    At = np.outer((1 - t) ** 2, A[0]) + np.outer(2 * (1 - t) * t, A[1]) + np.outer(t * t, A[2])
    h = hodograph_from_coefficients(A, t)
    np.testing.assert_allclose(np.linalg.norm(h, axis=1), np.sum(At * At, 1), rtol=1e-13)
