"""The public test vectors of shared/notes/ph-method.md.

Tolerances: fixed-angle outputs 1e-12 absolute; optimal energies 1e-9 relative; the published
Farouki et al. (2008) table to its printed digits.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from _support.curves_testlib import energy_from_control_points
from softshape._validation import SoftshapeError
from softshape.curves import PLANAR_CANDIDATES, CurveWarning, PHQuintic, planar_candidates

A = np.pi / 4
ARC = dict(
    p0=np.zeros(3),
    t0=np.array([np.cos(A), np.sin(A), 0.0]),
    p1=np.array([1.0, 0.0, 0.0]),
    t1=np.array([np.cos(A), -np.sin(A), 0.0]),
    length=1.11072073453959,
)
HALF = np.pi / 2


def _g1(d, **kw):
    return PHQuintic.g1(d["p0"], d["t0"], d["p1"], d["t1"], d["length"], **kw)


# ------------------------------------------------------------------ planar circular arc


def test_arc_length_value_is_a_over_sin_a():
    assert abs(ARC["length"] - A / np.sin(A)) < 1e-13


def test_arc_candidate_energies():
    """Printed: (pi/2, 3pi/2) 2.22144239371, (3pi/2, pi/2) 2344.7426632. The printed
    3388129.7281 of the two symmetric candidates is a 128-point Gauss-Legendre estimate of a
    near-cusp integrand (min speed 5e-4); the accurate value is checked against scipy.quad,
    and the printed one is reproduced by the same 128-point rule on our curve, which confirms
    the curves are the notes' curves."""
    ang, E = planar_candidates(ARC["p0"], ARC["t0"], ARC["p1"], ARC["t1"], ARC["length"])
    np.testing.assert_array_equal(ang, PLANAR_CANDIDATES)
    assert abs(E[1] - 2.22144239371) <= 1e-9 * 2.22144239371 + 5e-12
    assert abs(E[2] - 2344.7426632) <= 1e-9 * 2344.7426632 + 5e-8
    assert E[0] == pytest.approx(E[3], rel=1e-12)
    for k in (0, 3):
        with pytest.warns(CurveWarning, match="near-degenerate"):  # min speed 5e-4 of mean
            c = _g1(ARC, angles=tuple(PLANAR_CANDIDATES[k]))
        ref = energy_from_control_points(c.control_points)
        assert E[k] == pytest.approx(ref, rel=1e-9)
        # the notes' value: 128-point Gauss-Legendre of int kappa^2 ds
        x, w = np.polynomial.legendre.leggauss(128)
        x, w = 0.5 * (x + 1), 0.5 * w
        r1 = c.hodograph(x)
        r2 = c.second_derivative(x)
        cr = np.cross(r1, r2)
        g128 = np.sum(w * np.sum(cr * cr, 1) / np.linalg.norm(r1, axis=1) ** 5)
        assert g128 == pytest.approx(3388129.7281, abs=1e-4)


def test_arc_best_candidate_and_control_points():
    c = _g1(ARC, angles="planar")
    np.testing.assert_allclose(c.angles, [HALF, 3 * HALF], atol=0)
    expected = np.array(
        [
            [0, 0, 0],
            [0.160382099376836, 0.160382099376836, 0],
            [0.379517350784477, 0.251150892503919, 0],
            [0.620482649215523, 0.251150892503919, 0],
            [0.839617900623164, 0.160382099376836, 0],
            [1, 0, 0],
        ]
    )
    np.testing.assert_allclose(c.control_points, expected, rtol=0, atol=1e-12)
    # mu^2 = end speed
    assert float(c.speed(0.0)) == pytest.approx(1.13407270050295, abs=1e-12)
    assert float(c.speed(1.0)) == pytest.approx(1.13407270050295, abs=1e-12)
    # the circle: E = 4 a sin a, within 4e-7 relative at 90 degrees
    E = float(c.bending_energy())
    assert E == pytest.approx(2.22144239371, rel=1e-9)
    assert abs(E - 4 * A * np.sin(A)) / (4 * A * np.sin(A)) < 4.2e-7
    # fixed angles give the same curve
    c2 = _g1(ARC, angles=(HALF, 3 * HALF))
    np.testing.assert_allclose(c2.control_points, expected, atol=1e-12)


def test_arc_180_degrees_energy_close_to_circle():
    a = np.pi / 2
    c = PHQuintic.g1([0, 0, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0], a / np.sin(a), angles="planar")
    E_circle = 4 * a * np.sin(a)
    # the notes: "1e-4 at 180 degrees" (one significant digit)
    assert abs(float(c.bending_energy()) - E_circle) / E_circle < 1.5e-4
    np.testing.assert_allclose(c.angles, [HALF, 3 * HALF])


# ------------------------------------------------------------------ the finger

FINGER = dict(
    p0=np.zeros(3),
    t0=np.array([0.0, 0.0, 1.0]),
    p1=np.array([0.0, 55.38592019597957, 55.38592019597958]),
    t1=np.array([0.0, 1.0, 0.0]),
    length=87.0,
)


def test_finger_control_points_energy_mean_curvature():
    c = _g1(FINGER, angles="planar")
    inner = np.array(
        [
            [0, 0, 17.7658203138982],
            [0, 7.10969441416755, 34.9301409929097],
            [0, 20.4557792030698, 48.2762257818120],
            [0, 37.6200998820814, 55.3859201959796],
        ]
    )
    np.testing.assert_allclose(c.control_points[1:5], inner, rtol=0, atol=1e-12 * 87 + 1e-12)
    np.testing.assert_allclose(c.control_points[0], FINGER["p0"], atol=1e-12)
    np.testing.assert_allclose(c.control_points[5], FINGER["p1"], atol=1e-12)
    E = float(c.bending_energy())
    assert E == pytest.approx(0.0283609439917, abs=1e-12)
    assert E == pytest.approx(0.0283609439917, rel=1e-9)
    assert abs(E - (np.pi / 2) ** 2 / 87) / E < 1e-6  # the arc: theta^2 / L
    np.testing.assert_allclose(c.mean_curvature(), [-0.0180551301930, 0, 0], atol=1e-12)
    # planar: turning angle / length exactly
    assert abs(np.linalg.norm(c.mean_curvature()) - (np.pi / 2) / 87) < 1e-14


# ------------------------------------------------------------------ two phalanges


def test_two_phalanges_break_and_mean_curvatures():
    th = 2 * np.pi / 3
    R = 120 / th
    D = 2 * R * np.sin(th / 2)
    a = th / 2
    c = PHQuintic.g1(
        [0, 0, 0],
        [np.cos(a), np.sin(a), 0],
        [D, 0, 0],
        [np.cos(a), -np.sin(a), 0],
        120.0,
        angles="planar",
    )
    z1 = float(c.parameter_at(57.0))
    assert z1 == pytest.approx(0.474578161221, abs=1e-12)
    assert abs(z1 - 0.475) > 1e-4  # not l1 / L
    k1 = np.linalg.norm(c.mean_curvature(0.0, 57.0))
    k2 = np.linalg.norm(c.mean_curvature(57.0, 120.0))
    assert k1 == pytest.approx(0.0174553799969, abs=1e-12)
    assert k2 == pytest.approx(0.0174514038503, abs=1e-12)
    # the circle: 1/R, and the length-weighted mean is exactly the turning angle / L
    assert (57 * k1 + 63 * k2) / 120 == pytest.approx(th / 120, abs=1e-14)
    assert abs(k1 - 1 / R) < 3e-6 and abs(k2 - 1 / R) < 3e-6


# ------------------------------------------------------------------ parallel tangents

PAR = dict(
    p0=np.zeros(3),
    t0=np.array([0.0, 1.0, 0.0]),
    p1=np.array([1.0, 0.0, 0.0]),
    t1=np.array([0.0, 1.0, 0.0]),
    length=2.0,
)


@pytest.mark.parametrize(("dpsi", "mu2"), [(0.0, 4.5), (np.pi, 2.25)])
def test_parallel_tangents_linear_equation(dpsi, mu2):
    for psi0 in (0.0, 0.7, 2.0):
        c = _g1(PAR, angles=(psi0, psi0 + dpsi))
        assert float(c.speed(0.0)) == pytest.approx(mu2, abs=1e-12)
        assert float(c.speed(1.0)) == pytest.approx(mu2, abs=1e-12)
        assert float(c.length) == pytest.approx(2.0, rel=1e-13)


def test_parallel_tangents_planar_candidate_and_optimum():
    c = _g1(PAR, angles=(HALF, HALF))
    expected = np.array(
        [
            [0, 0, 0],
            [0, 0.9, 0],
            [1.16189500386223, 0.130947501931113, 0],
            [-0.161895003862225, -0.130947501931113, 0],
            [1, -0.9, 0],
            [1, 0, 0],
        ]
    )
    np.testing.assert_allclose(c.control_points, expected, atol=1e-12)
    assert float(c.bending_energy()) == pytest.approx(23.6253079513, abs=1e-9)
    opt = _g1(PAR)
    assert float(opt.bending_energy()) == pytest.approx(16.7258837862, rel=1e-9)
    # the optimum is not planar
    assert np.max(np.abs(opt.control_points[:, 2])) > 0.05


# ------------------------------------------------------------------ errors


def test_error_vectors():
    with pytest.raises(SoftshapeError, match="length"):
        PHQuintic.g1([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0], 0.5)
    c = PHQuintic.g1([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0], 1.0)
    np.testing.assert_allclose(
        c.control_points, np.outer([0, 0.2, 0.4, 0.6, 0.8, 1.0], [1, 0, 0]), atol=1e-15
    )
    # along an arbitrary chord
    p1 = np.array([1.0, 2.0, -2.0])
    c = PHQuintic.g1([0, 0, 0], p1, p1, p1 * 7, 3.0)
    np.testing.assert_allclose(c.control_points, np.outer(np.arange(6) / 5, p1), atol=1e-14)
    assert float(c.bending_energy()) == 0.0
    with pytest.raises(SoftshapeError, match="straight segment"):
        PHQuintic.g1([0, 0, 0], [1, 0.1, 0], [1, 0, 0], [1, 0, 0], 1.0)


# ------------------------------------------------------------------ Farouki et al. 2008

FAROUKI = [
    ((1, 0, 1), (0, 1, 1), (1, 1, 1), 1.8254, 1.8164, 3.4003, 1.2782),
    ((-0.8, 0.3, 1.2), (0.5, -1.3, -1), (1, 1, 1), 2.3597, 2.3551, 8.5180, 8.3022),
    ((0.4, -1.5, -1.2), (-1.2, -0.6, -1.2), (1, 1, 1), 2.8780, 2.8754, 16.1802, 16.1459),
    (
        (-0.8, 0.3, 1.2),
        (0.5, -1.3, -1),
        (0.15396, -0.60997, 0.40867),
        1.1469,
        1.1469,
        7.7459,
        7.1044,
    ),
    ((10, 0, 10), (0, 1, 1), (1, 1, 1), 3.3489, 3.2865, 20.7990, 15.6567),
]


def _farouki_energies(c: PHQuintic) -> tuple[float, float]:
    def parts(t: float) -> tuple[float, float]:
        r1 = c.hodograph(t)
        r2 = c.second_derivative(t)
        r3 = c.third_derivative(t)
        cr = np.cross(r1, r2)
        s = np.linalg.norm(r1)
        return float(cr @ cr / s**6 * s), float((cr @ r3 / (cr @ cr)) ** 2 * s)

    ek = quad(lambda t: parts(t)[0], 0, 1, epsabs=0, epsrel=1e-12, limit=200)[0]
    et = quad(lambda t: parts(t)[1], 0, 1, epsabs=0, epsrel=1e-12, limit=200)[0]
    return ek + et, ek


def _printed(value: float, printed: float) -> bool:
    """value rounds to the printed 4 decimals."""
    return abs(value - printed) <= 0.5e-4 + 1e-12


@pytest.mark.parametrize("row", FAROUKI, ids=[f"case{i + 1}" for i in range(5)])
def test_farouki_2008_table(row):
    di, df, pf, Lmax, L_bv, E_bv, Ermf_bv = row

    def neg_len(beta: float) -> float:
        return -float(PHQuintic.c1([0, 0, 0], di, pf, df, phases=(0.0, beta)).length)

    betas = np.linspace(0, 2 * np.pi, 145)
    b0 = betas[int(np.argmin([neg_len(b) for b in betas]))]
    r = minimize_scalar(neg_len, bracket=(b0 - 0.05, b0, b0 + 0.05), tol=1e-12)
    assert _printed(-r.fun, Lmax)
    c = PHQuintic.c1([0, 0, 0], di, pf, df)  # phases="bv"
    assert _printed(float(c.length), L_bv)
    E, Ermf = _farouki_energies(c)
    assert _printed(E, E_bv)
    assert _printed(Ermf, Ermf_bv)
    # C1 data interpolated exactly
    np.testing.assert_allclose(c.control_points[0], 0, atol=1e-15)
    np.testing.assert_allclose(c.control_points[5], pf, atol=1e-13)
    np.testing.assert_allclose(c.hodograph(0.0), di, atol=1e-13)
    np.testing.assert_allclose(c.hodograph(1.0), df, atol=1e-13)


def test_c1_length_depends_on_phase_difference_only():
    di, df, pf = (1, 0, 1), (0, 1, 1), (1, 1, 1)
    for beta in (0.3, 1.7, 4.0):
        Ls = [
            float(PHQuintic.c1([0, 0, 0], di, pf, df, phases=(p, p + beta)).length)
            for p in (0.0, 0.9, 3.1)
        ]
        assert max(Ls) - min(Ls) < 1e-14
