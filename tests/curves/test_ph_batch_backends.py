"""Batch construction, and agreement of the numba kernels with the pure-numpy reference path."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from _support import curves_reference as ref
from _support.curves_testlib import random_g1, unit
from softshape import SoftshapeError
from softshape.curves import (
    CurveWarning,
    PHQuintic,
    canonical_frame,
    family_coefficients,
    family_energy,
    optimal_angles,
)
from softshape.curves.angles import _np_family_coefficients

pytestmark = pytest.mark.filterwarnings("ignore::softshape.curves.CurveWarning")


def _data(n, seed=0, lam=(1.05, 3.0)):
    rng = np.random.default_rng(seed)
    return [random_g1(rng, lam_range=lam) for _ in range(n)]


def test_batch_equals_single_all_modes():
    cases = _data(40, seed=1)
    P0, T0, P1, T1, L = (np.array([c[i] for c in cases]) for i in range(5))
    rng = np.random.default_rng(2)
    ang = rng.uniform(0, 2 * np.pi, (40, 2))
    for angles in ("optimal", ang):
        b = PHQuintic.g1(P0, T0, P1, T1, L, angles=angles)
        assert b.shape == (40,) and len(b) == 40
        assert b.control_points.shape == (40, 6, 3) and b.coefficients.shape == (40, 3, 4)
        for k in range(40):
            a = angles if isinstance(angles, str) else tuple(ang[k])
            s = PHQuintic.g1(P0[k], T0[k], P1[k], T1[k], L[k], angles=a)
            np.testing.assert_array_equal(b[k].control_points, s.control_points)
            np.testing.assert_array_equal(b.angles[k], s.angles)


def test_batch_planar_and_broadcasting():
    rng = np.random.default_rng(3)
    th = rng.uniform(-1.5, 1.5, (2, 3))
    t1 = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=-1)
    p1 = np.stack([np.ones_like(th), rng.normal(size=(2, 3)), np.zeros_like(th)], axis=-1)
    L = np.linalg.norm(p1, axis=-1) * 1.3
    b = PHQuintic.g1([0, 0, 0], [1, 0, 0], p1, t1, L, angles="planar")
    assert b.shape == (2, 3)
    assert b.points(7).shape == (2, 3, 7, 3)
    assert b.evaluate(np.linspace(0, 1, 5)).shape == (2, 3, 5, 3)
    assert b.evaluate(0.5).shape == (2, 3, 3)
    assert b.bending_energy().shape == (2, 3)
    assert b.mean_curvature().shape == (2, 3, 3)
    assert b.frames(np.linspace(0, 1, 4)).shape == (2, 3, 4, 3, 3)
    assert b.parameter_at([0.0, 0.5]).shape == (2, 3, 2)
    np.testing.assert_allclose(b.length, L, rtol=1e-13)
    np.testing.assert_allclose(b.control_points[..., 2], 0, atol=1e-14)
    s = PHQuintic.g1([0, 0, 0], [1, 0, 0], p1[1, 2], t1[1, 2], L[1, 2], angles="planar")
    np.testing.assert_array_equal(b[1, 2].control_points, s.control_points)
    np.testing.assert_array_equal(b.points(7)[1, 2], s.points(7))
    assert float(b.bending_energy()[1, 2]) == float(s.bending_energy())
    np.testing.assert_allclose(b.mean_curvature()[1, 2], s.mean_curvature(), rtol=0, atol=0)
    assert len(list(b[0])) == 3


def test_batch_c1():
    rng = np.random.default_rng(4)
    d0 = rng.normal(size=(5, 3))
    d1 = rng.normal(size=(5, 3))
    p1 = rng.normal(size=(5, 3))
    b = PHQuintic.c1(np.zeros(3), d0, p1, d1)
    for k in range(5):
        s = PHQuintic.c1(np.zeros(3), d0[k], p1[k], d1[k])
        np.testing.assert_array_equal(b[k].control_points, s.control_points)
        np.testing.assert_allclose(s.hodograph(0.0), d0[k], atol=1e-13)
        np.testing.assert_allclose(s.control_points[5], p1[k], atol=1e-13)
    ph = rng.uniform(0, 6, (5, 2))
    b = PHQuintic.c1(np.zeros(3), d0, p1, d1, phases=ph)
    np.testing.assert_array_equal(b.angles, ph)


def test_fixed_angle_kernel_matches_numpy_reference():
    rng = np.random.default_rng(5)
    for k, (p0, t0, p1, t1, L) in enumerate(_data(200, seed=6, lam=(1.001, 5.0))):
        psi = rng.uniform(0, 2 * np.pi, 2)
        normal = None if k % 2 else unit(rng.normal(size=3))
        c = PHQuintic.g1(p0, t0, p1, t1, L, angles=tuple(psi), normal=normal)
        A, cp = ref.g1_reference(p0, t0, p1, t1, L, psi[0], psi[1], normal=normal)
        scale = max(1.0, float(np.max(np.abs(cp))))
        np.testing.assert_allclose(c.control_points, cp, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(c.coefficients, A, rtol=0, atol=1e-12 * np.sqrt(scale))


def test_energy_landscape_numba_matches_numpy():
    rng = np.random.default_rng(7)
    for p0, t0, p1, t1, L in _data(20, seed=8, lam=(1.01, 4.0)):
        a = rng.uniform(0, 2 * np.pi, (2, 30))
        e_nb = family_energy(p0, t0, p1, t1, L, a[0], a[1])
        e_np = ref.family_energy(p0, t0, p1, t1, L, a[0], a[1])
        np.testing.assert_allclose(e_nb, e_np, rtol=1e-10)
        # and the world-frame curves have those energies
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CurveWarning)
            c = PHQuintic.g1(np.tile(p0, (30, 1)), t0, p1, t1, np.full(30, L), angles=a.T)
        np.testing.assert_allclose(c.bending_energy(), e_nb, rtol=1e-10)


def test_grid_energy_of_real_quartics_matches_the_complex_rule():
    """The grid's energy (|w|^2 and sigma expanded into real quartics, reordered sum) equals
    the complex-form rule and the numpy reference: to 1e-12 where the 32-point rule is accurate
    (it agrees with 24 points to 1e-10), to 1e-9 for every member (near-cuspidal members lose
    digits to the expansion)."""
    from softshape.curves._angle_kernels import (
        _W16,
        _W24,
        _W32,
        _X16,
        _X24,
        _X32,
        _nb_energy_poly,
        _nb_energy_rule,
        _nb_hopf_power,
    )

    rng = np.random.default_rng(11)
    P = np.empty(6, np.complex128)
    smooth = 0
    for p0, t0, p1, t1, L in _data(20, seed=12, lam=(1.01, 4.0)):
        a = rng.uniform(0, 2 * np.pi, (30, 2))
        A = family_coefficients(p0, t0, p1, t1, L, a[:, 0], a[:, 1])
        e_np = ref.energy_fast(A)
        for k in range(A.shape[0]):
            _nb_hopf_power(np.ascontiguousarray(A[k]), P)
            e_poly = _nb_energy_poly(P, _X16, _W16)
            assert e_poly == pytest.approx(_nb_energy_rule(P, 0.0, 1.0, _X16, _W16), rel=1e-9)
            assert e_poly == pytest.approx(e_np[k], rel=1e-9)
            e32 = _nb_energy_rule(P, 0.0, 1.0, _X32, _W32)
            if abs(e32 - _nb_energy_rule(P, 0.0, 1.0, _X24, _W24)) <= 1e-10 * e32:
                smooth += 1
                assert _nb_energy_poly(P, _X32, _W32) == pytest.approx(e32, rel=1e-12)
    assert smooth > 50


def test_optimal_angles_numba_matches_numpy():
    for p0, t0, p1, t1, L in _data(12, seed=9):
        x, y, e = optimal_angles(p0, t0, p1, t1, L)
        xn, yn, en = ref.optimal_angles(p0, t0, p1, t1, L)
        assert e == pytest.approx(en, rel=1e-10)
        assert abs(np.cos(x - xn) - 1) < 1e-9 and abs(np.cos(y - yn) - 1) < 1e-9
        c = PHQuintic.g1(p0, t0, p1, t1, L)
        assert float(c.bending_energy()) == pytest.approx(e, rel=1e-10)
        np.testing.assert_allclose(np.cos(c.angles - [x, y]), 1, atol=1e-12)


def test_canonical_frame_conventions():
    R, D = canonical_frame([0, 0, 0], [0, 0, 1], [0, 3, 4], [0, 1, 0])
    assert D == 5.0
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R[0], [0, 0.6, 0.8])
    tc = R @ np.array([0, 0, 1.0])
    assert abs(tc[2]) < 1e-15 and tc[1] > 0  # t0 in the canonical xy-plane, phi_c = 0
    # t0 along the chord: the roll comes from t1
    R2, _ = canonical_frame([0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 1])
    tf = R2 @ (np.array([0, 1, 1.0]) / np.sqrt(2))
    assert abs(tf[2]) < 1e-15 and tf[1] > 0
    # given normal
    R3, _ = canonical_frame([0, 0, 0], [1, 1, 0], [2, 0, 0], [1, -1, 0], normal=[0, 0, -2])
    np.testing.assert_allclose(R3[2], [0, 0, -1])


def test_numpy_family_coefficients_length():
    rng = np.random.default_rng(10)
    tc = unit(np.array([0.6, 0.8, 0.0]))
    tf = unit(rng.normal(size=3))
    A, _rho = _np_family_coefficients(tc, tf, 1.7, rng.uniform(0, 6, 9), rng.uniform(0, 6, 9))
    a0, a1, a2 = A[:, 0], A[:, 1], A[:, 2]
    L = (
        np.sum(a0 * a0, 1)
        + np.sum(a0 * a1, 1)
        + (2 * np.sum(a0 * a2, 1) + 4 * np.sum(a1 * a1, 1)) / 6
        + np.sum(a1 * a2, 1)
        + np.sum(a2 * a2, 1)
    ) / 5
    np.testing.assert_allclose(L, 1.7, rtol=1e-13)
    assert np.all(ref.energy_accurate(A) > 0)


def test_warm_started_optimum_matches_full_search():
    # nearly planar data (the loaded sections of a sweep: a flat valley of the energy through
    # the planar member): the warm-started search, from the planar member or from given
    # angles near the optimum (a neighbouring curve's), returns the full search's optimum
    rng = np.random.default_rng(5)
    for _ in range(40):
        phi = rng.uniform(0.2, 1.5)
        R = 0.057 / phi
        p1 = np.array([0.0, R * (1 - np.cos(phi)), R * np.sin(phi)]) + rng.normal(0, 2e-4, 3)
        t1 = np.array([0.0, np.sin(phi), np.cos(phi)]) + rng.normal(0, 3e-3, 3)
        args = ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], p1, t1, 0.06)
        full = PHQuintic.g1(*args)
        for start in ("planar", full.angles + rng.normal(0, 0.05, 2)):
            warm = PHQuintic.g1(*args, start=start)
            np.testing.assert_allclose(np.cos(warm.angles - full.angles), 1, atol=1e-11)
            np.testing.assert_allclose(warm.control_points, full.control_points, atol=1e-8 * 0.06)
    with pytest.raises(SoftshapeError):
        PHQuintic.g1(*args, angles="planar", start="planar")


def test_planar_rule_takes_the_lowest_accurate_energy_of_the_four_candidates():
    # the candidates' accurate energies are taken in the order of their fast ones, cut off at
    # the lowest so far: still the lowest (numpy reference energies), and the lowest index
    # among equal energies (mirror-symmetric data: candidates 0 and 3 are mirror images)
    rng = np.random.default_rng(8)
    h = 0.5 * np.pi
    cands = [(h, h), (h, 3 * h), (3 * h, h), (3 * h, 3 * h)]
    cases = []
    for _ in range(30):
        a, b = rng.uniform(-1.4, 1.4, 2)
        p1 = np.array([1.0, rng.uniform(-0.5, 0.5), 0.0])
        t0 = np.array([np.cos(a), np.sin(a), 0.0])
        t1 = np.array([np.cos(b), np.sin(b), 0.0])
        cases.append((np.zeros(3), t0, p1, t1, np.linalg.norm(p1) * rng.uniform(1.05, 2.5)))
    for th, L in ((0.3, 1.2), (0.5, 1.4)):  # symmetric about the chord's bisector
        t0 = np.array([np.cos(th), np.sin(th), 0.0])
        cases.append((np.zeros(3), t0, np.array([1.0, 0, 0]), t0 * [1, -1, 1], L))
    ties = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        for p0, t0, p1, t1, L in cases:
            q = PHQuintic.g1(p0, t0, p1, t1, L, angles="planar")
            e = np.array([float(ref.family_energy(p0, t0, p1, t1, L, x, y)) for x, y in cands])
            low = np.flatnonzero(e <= e.min() * (1 + 1e-12))
            ties += low.size > 1
            assert any(np.abs(q.angles - cands[k]).max() < 1e-15 for k in low)
            np.testing.assert_allclose(float(q.bending_energy()), e.min(), rtol=1e-10)
            # the compiled energies in index order, the first lowest: the same candidate
            ek = [float(family_energy(p0, t0, p1, t1, L, x, y)) for x, y in cands]
            np.testing.assert_array_equal(q.angles, cands[int(np.argmin(ek))])
    assert ties == 2
