"""PHSpline: chains of PH quintics with G1 joints."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from _support.curves_testlib import arc_length_at, darboux_integral, unit
from softshape.curves import PHQuintic, PHSpline

pytestmark = pytest.mark.filterwarnings("ignore::softshape.curves.CurveWarning")


def _circle_poses(R, lengths):
    """Poses on a circle of radius R in the plane x = 0, starting at 0 along z."""
    n = np.array([1.0, 0, 0])
    t = np.array([0.0, 0, 1])
    b = np.cross(n, t)
    P, T = [np.zeros(3)], [t]
    s = 0.0
    for ln in lengths:
        s += ln
        phi = s / R
        P.append(R * np.sin(phi) * t + R * (1 - np.cos(phi)) * b)
        T.append(np.cos(phi) * t + np.sin(phi) * b)
    return np.array(P), np.array(T)


@pytest.fixture(scope="module")
def spatial():
    rng = np.random.default_rng(3)
    P = np.cumsum(np.vstack([np.zeros(3), rng.normal(size=(3, 3))]), axis=0)
    T = unit(rng.normal(size=(4, 3)))
    L = np.linalg.norm(np.diff(P, axis=0), axis=1) * rng.uniform(1.2, 1.8, 3)
    return PHSpline.g1_chain(P, T, L), P, T, L


def test_chain_interpolates_poses_and_lengths(spatial):
    s, P, T, L = spatial
    assert s.n_sections == 3
    np.testing.assert_allclose(s.lengths, L, rtol=1e-13)
    assert float(s.length) == pytest.approx(L.sum(), rel=1e-13)
    np.testing.assert_allclose(s.breaks_m, np.r_[0, np.cumsum(L)], rtol=1e-13)
    np.testing.assert_allclose(s.evaluate(np.arange(4.0)), P, atol=1e-12)
    np.testing.assert_allclose(s.tangent(np.array([0.0, 1, 2, 3])), T, atol=1e-12)
    # G1: tangent from the left of each joint equals the tangent from the right
    for k in range(2):
        np.testing.assert_allclose(
            s.sections[k].tangent(1.0), s.sections[k + 1].tangent(0.0), atol=1e-12
        )
    assert s.control_points.shape == (3, 6, 3)
    assert s.coefficients.shape == (3, 3, 4)
    assert s.angles.shape == (3, 2)
    # sections are the single-curve constructions
    for k in range(3):
        q = PHQuintic.g1(P[k], T[k], P[k + 1], T[k + 1], L[k])
        np.testing.assert_array_equal(s.sections[k].control_points, q.control_points)


def test_arc_length_parametrisation(spatial):
    s, _P, _T, L = spatial
    sv = np.array([0.0, 0.3 * L[0], L[0], L[0] + 0.5 * L[1], L.sum()])
    t = s.parameter_at(sv)
    np.testing.assert_allclose(s.arc_length(t), sv, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(t[[0, 2, 4]], [0, 1, 3], atol=1e-13)
    np.testing.assert_allclose(s.position_at(sv), s.evaluate(t), atol=1e-13)
    # independent check within section 1
    k = 1
    u = t[3] - k
    assert arc_length_at(s.sections[k].control_points, u) == pytest.approx(0.5 * L[1], rel=1e-12)


def test_points_uniform_over_the_whole_spline(spatial):
    s, P, _T, L = spatial
    n = 301
    pts = s.points(n)
    ref = s.position_at(np.linspace(0, L.sum(), n))
    np.testing.assert_allclose(pts, ref, atol=1e-12 * L.sum())
    np.testing.assert_allclose(pts[[0, -1]], P[[0, -1]], atol=1e-13)


def test_energy_and_mean_curvature(spatial):
    s, _P, _T, L = spatial
    E = [float(q.bending_energy()) for q in s.sections]
    assert float(s.bending_energy()) == pytest.approx(sum(E), rel=1e-14)
    np.testing.assert_allclose(s.section_bending_energies(), E)
    W = s.section_mean_curvatures()
    for k in range(3):
        ref = darboux_integral(s.sections[k].control_points, 0, 1) / L[k]
        np.testing.assert_allclose(W[k], ref, rtol=1e-10, atol=1e-13)
    # over an interval that spans a joint: the length-weighted combination
    a, b = 0.5 * L[0], L[0] + 0.25 * L[1]
    ta = float(s.sections[0].parameter_at(a))
    tb = float(s.sections[1].parameter_at(0.25 * L[1]))
    ref = (
        darboux_integral(s.sections[0].control_points, ta, 1)
        + darboux_integral(s.sections[1].control_points, 0, tb)
    ) / (b - a)
    np.testing.assert_allclose(s.mean_curvature(a, b), ref, rtol=1e-10, atol=1e-13)
    whole = (W * L[:, None]).sum(0) / L.sum()
    np.testing.assert_allclose(s.mean_curvature(), whole, rtol=1e-12, atol=1e-14)


def test_two_phalanges_on_a_circle_planar():
    R = 120 / (2 * np.pi / 3)
    P, T = _circle_poses(R, [57.0, 63.0])
    s = PHSpline.g1_chain(P, T, [57.0, 63.0], angles="planar")
    W = s.section_mean_curvatures()
    # each section: turning angle / length = 1/R exactly, about the plane normal: the curve
    # leaves along z bending towards -y, so the rotation axis is z x (-y) = +x
    np.testing.assert_allclose(W, np.tile([1 / R, 0, 0], (2, 1)), atol=1e-14)
    F = s.section_frames(normal0=[1, 0, 0])
    assert F.shape == (3, 3, 3)
    # in the section start frames (tangent, d1 = x, d2): the bending is about d1
    Ws = s.section_mean_curvatures(frame="start", normal0=[1, 0, 0])
    np.testing.assert_allclose(Ws, np.tile([0, 1 / R, 0], (2, 1)), atol=1e-14)
    Wm = s.section_mean_curvatures(frame="material", normal0=[1, 0, 0])
    np.testing.assert_allclose(Wm, Ws, atol=1e-12)
    # the spline is in the plane x = 0
    np.testing.assert_allclose(s.control_points[..., 0], 0, atol=1e-13)


def test_material_frame_mean_curvature_is_the_strain_mean():
    """For a helix-like spatial spline, the material mean equals a direct quadrature of
    F(s)^T kappa b over the section in arc length."""
    rng = np.random.default_rng(9)
    P = np.array([[0, 0, 0], [0.3, 0.2, 1.0], [0.9, 0.1, 1.8]])
    T = unit(np.array([[0, 0, 1.0], [0.4, 0.2, 1.0], [0.9, -0.5, 0.6]]))
    s = PHSpline.g1_chain(P, T, [1.3, 1.1])
    Wm = s.section_mean_curvatures(frame="material", normal0=[1, 0, 0])
    F0 = s.section_frames(normal0=[1, 0, 0])
    for k, q in enumerate(s.sections):
        u = np.linspace(0, 1, 4001)
        F = q.frames(u, normal0=F0[k, :, 1])
        kb = q.curvature(u)
        ds = np.linalg.norm(q.hodograph(u), axis=1)
        f = np.einsum("nji,nj->ni", F, kb) * ds[:, None]
        ref = (f[0] + f[-1] + 2 * f[1:-1].sum(0)) / 2 * (u[1] - u[0]) / float(q.length)
        np.testing.assert_allclose(Wm[k], ref, atol=1e-6 * np.max(np.abs(ref)))
        assert abs(Wm[k, 0]) < 1e-12
    _ = rng


def test_frames_continuous_across_joints(spatial):
    s, _P, _T, _L = spatial
    eps = 1e-9
    for k in (1, 2):
        Fl = s.frames(k - eps)
        Fr = s.frames(float(k))
        np.testing.assert_allclose(Fl, Fr, atol=1e-7)
    F = s.frames(np.linspace(0, 3, 31), normal0=[0, 1, 0])
    assert F.shape == (31, 3, 3)
    np.testing.assert_allclose(np.linalg.det(F), 1, atol=1e-12)


def test_from_quintics_and_batch():
    R = 80.0
    P, T = _circle_poses(R, [40.0, 50.0])
    q0 = PHQuintic.g1(P[0], T[0], P[1], T[1], 40.0, angles="planar")
    q1 = PHQuintic.g1(P[1], T[1], P[2], T[2], 50.0, angles="planar")
    s = PHSpline.from_quintics([q0, q1])
    np.testing.assert_array_equal(
        s.control_points, np.stack([q0.control_points, q1.control_points])
    )
    # a batch of 4 splines with different radii
    Rs = [60.0, 80.0, 100.0, 150.0]
    PP, TT = zip(*[_circle_poses(r, [40.0, 50.0]) for r in Rs], strict=True)
    b = PHSpline.g1_chain(np.array(PP), np.array(TT), [40.0, 50.0], angles="planar")
    assert b.shape == (4,)
    assert b.points(11).shape == (4, 11, 3)
    W = b.section_mean_curvatures()
    assert W.shape == (4, 2, 3)
    np.testing.assert_allclose(
        np.linalg.norm(W, axis=-1), np.tile(1 / np.array(Rs)[:, None], (1, 2)), rtol=1e-12
    )
    one = b.take(1)
    np.testing.assert_allclose(one.points(11), s.points(11), atol=1e-12)
    np.testing.assert_allclose(b.mean_curvature()[1], s.mean_curvature(), atol=1e-15)
    np.testing.assert_allclose(
        b.parameter_at([0.0, 45.0])[1], s.parameter_at([0.0, 45.0]), atol=1e-14
    )


def test_kernel_block_is_the_sections_kept_with_the_spline(spatial):
    made = PHSpline.g1_chain(*spatial[1:])
    # g1_chain writes a single spline's sections into its block: no copy on first use, the
    # sections are read-only views of it
    blk = made._kernel_block()
    assert made._kernel_block() is blk
    assert all(np.shares_memory(blk, q.control_points) for q in made.sections)
    assert all(np.shares_memory(blk, q._arc) for q in made.sections)
    assert not any(q.control_points.flags.writeable for q in made.sections)
    # a spline of the same sections in the same order reuses that block (no copy)
    s = PHSpline(made.sections)
    assert s._block is None
    assert s._kernel_block() is made._kernel_block()
    # sections in another order, or of another spline: a block of their own, a copy
    n = made.n_sections
    again = PHSpline.g1_chain(*spatial[1:])  # the same curves in another block
    for secs in (made.sections[::-1], (made.sections[0], *again.sections[1:])):
        mixed = PHSpline(secs)
        own = mixed._kernel_block()
        assert own is mixed._kernel_block()  # built once
        assert own is not blk and not np.shares_memory(own, blk)
        np.testing.assert_array_equal(own[: 18 * n].reshape(n, 6, 3), mixed.control_points)
        np.testing.assert_array_equal(
            own[18 * n :].reshape(n, 6), np.stack([q._arc for q in mixed.sections])
        )
    rebuilt = PHSpline(tuple(dataclasses.replace(q) for q in made.sections))
    s = rebuilt
    blk = s._kernel_block()
    np.testing.assert_array_equal(blk, made._kernel_block())
    assert blk.shape == (24 * n,) and blk.dtype == np.float64 and blk.flags.c_contiguous
    np.testing.assert_array_equal(blk[: 18 * n].reshape(n, 6, 3), s.control_points)
    np.testing.assert_array_equal(
        blk[18 * n :].reshape(n, 6), np.stack([q._arc for q in s.sections])
    )
    assert s._kernel_block() is blk  # built once
    # a copy of the spline's data, not a view of the (read-only) sections
    assert not any(np.shares_memory(blk, q.control_points) for q in s.sections)
    # another spline made from it does not inherit the block; a pickled one carries it
    other = dataclasses.replace(s, sections=s.sections[:2])
    assert other._kernel_block().shape == (48,)
    back = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(back._kernel_block(), blk)
    assert "_block" not in repr(s)
    # a batch has none
    Rs = [60.0, 80.0]
    PP, TT = zip(*[_circle_poses(r, [40.0, 50.0]) for r in Rs], strict=True)
    b = PHSpline.g1_chain(np.array(PP), np.array(TT), [40.0, 50.0], angles="planar")
    assert b._kernel_block() is None
