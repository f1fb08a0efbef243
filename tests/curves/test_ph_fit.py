"""fit_ph: recovery of known splines, noisy data, markers, the reported distances."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from _support.curves_testlib import bezier_derivative, unit
from softshape.curves import FitResult, FitStatus, PHSpline, fit_ph

pytestmark = pytest.mark.filterwarnings("ignore::softshape.curves.CurveWarning")

LENS = np.array([57.0, 63.0])


def _planar_truth():
    n = np.array([1.0, 0, 0])
    t = np.array([0.0, 0, 1])
    P, T = [np.zeros(3)], [t]
    for R, ln in ((80.0, 57.0), (45.0, 63.0)):
        b = np.cross(n, T[-1])
        phi = ln / R
        P.append(P[-1] + R * np.sin(phi) * T[-1] + R * (1 - np.cos(phi)) * b)
        T.append(np.cos(phi) * T[-1] + np.sin(phi) * b)
    return PHSpline.g1_chain(np.array(P), np.array(T), LENS, angles="planar")


def _spatial_truth():
    P = np.array([[0, 0, 0], [5.0, 20, 50], [10, 60, 70]])
    T = unit(np.array([[0, 0, 1.0], [0.3, 0.5, 0.8], [-0.2, 0.9, 0.3]]))
    return PHSpline.g1_chain(P, T, LENS)


def _distances(curve: PHSpline, q: np.ndarray) -> np.ndarray:
    """Point-to-curve distances: the nearest of dense samples, refined by a bounded scalar
    minimisation over the local parameter with generic Bezier evaluation."""
    n = 4001
    sg = np.linspace(0, float(curve.length), n)
    tg = curve.parameter_at(sg)
    pts = curve.evaluate(tg)
    out = np.empty(len(q))
    for j, x in enumerate(q):
        i = int(np.argmin(np.linalg.norm(pts - x, axis=1)))
        best = np.inf
        for k in range(curve.n_sections):
            lo, hi = tg[max(i - 2, 0)], tg[min(i + 2, n - 1)]
            lo, hi = max(lo - k, 0.0), min(hi - k, 1.0)
            if hi <= lo:
                continue
            cp = curve.sections[k].control_points

            def f(u, cp=cp, x=x):
                return float(np.linalg.norm(bezier_derivative(cp, [u], 0)[0] - x))

            r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
            best = min(best, float(r.fun), f(lo), f(hi))
        out[j] = best
    return out


def test_recovers_planar_spline_exactly():
    truth = _planar_truth()
    q = truth.points(400)
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    assert isinstance(r, FitResult) and r.success and r.planar
    assert r.rms_m < 1e-9 * 120 and r.max_m < 1e-8 * 120
    np.testing.assert_allclose(r.curve.control_points, truth.control_points, atol=1e-7 * 120)
    np.testing.assert_allclose(r.curve.lengths, LENS, rtol=1e-13)
    np.testing.assert_allclose(r.curve.start, 0, atol=1e-15)
    np.testing.assert_allclose(r.curve.tangent(0.0), [0, 0, 1], atol=1e-15)
    assert r.nit > 0 and r.nfev >= r.nit and isinstance(r.message, str)
    assert r.status is FitStatus.CONVERGED and r.status == 0
    # the fit stays in the data plane
    np.testing.assert_allclose(r.curve.control_points[..., 0], 0, atol=1e-12)
    np.testing.assert_allclose(r.arc_lengths_m, np.linspace(0, 120, 400), atol=1e-6)


def test_recovers_spatial_spline_exactly():
    truth = _spatial_truth()
    q = truth.points(400)
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    assert r.success and not r.planar
    assert r.rms_m < 1e-9 * 120
    np.testing.assert_allclose(r.curve.control_points, truth.control_points, atol=1e-6 * 120)
    np.testing.assert_allclose(np.cos(r.curve.angles - truth.angles), 1, atol=1e-9)


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_noisy_data_fit_no_worse_than_truth(kind):
    truth = _planar_truth() if kind == "planar" else _spatial_truth()
    rng = np.random.default_rng(1 if kind == "planar" else 2)
    q = truth.points(400)
    noise = rng.normal(scale=0.2, size=q.shape)
    if kind == "planar":
        noise[:, 0] = 0.0
    q = q + noise
    r = fit_ph(
        q,
        LENS,
        base_position=[0, 0, 0],
        base_tangent=[0, 0, 1],
        planar=True if kind == "planar" else None,
    )
    d_true = _distances(truth, q)
    rms_true = float(np.sqrt(np.mean(d_true**2)))
    assert r.success
    # the truth is a member of the model family: the least-squares fit is at least as close
    assert r.rms_m <= rms_true * (1 + 1e-6)
    assert r.rms_m >= 0.8 * rms_true
    # reported distances are the point-to-curve distances
    d_fit = _distances(r.curve, q)
    np.testing.assert_allclose(r.residuals_m, d_fit, rtol=0, atol=1e-9)
    assert np.all(r.residuals_m <= d_fit + 1e-9)
    assert r.max_m == pytest.approx(float(np.max(r.residuals_m)))
    np.testing.assert_allclose(r.curve.control_points, truth.control_points, atol=1.0)


def test_markers_with_known_arc_lengths():
    truth = _spatial_truth()
    s = np.array([10.0, 25, 40, 57, 70, 85, 100, 110, 120])
    q = truth.position_at(s)
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1], arc_lengths=s)
    assert r.success and r.rms_m < 1e-8 * 120
    np.testing.assert_allclose(r.curve.position_at(s), q, atol=1e-7 * 120)
    np.testing.assert_allclose(r.arc_lengths_m, s, atol=1e-6)


def test_planar_forced_on_slightly_non_planar_data():
    truth = _planar_truth()
    rng = np.random.default_rng(5)
    q = truth.points(200) + rng.normal(scale=0.05, size=(200, 3))
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1], planar=True)
    assert r.planar and r.success
    # the fitted plane contains the base tangent and is close to x = 0
    cp = r.curve.control_points.reshape(-1, 3)
    n = np.linalg.svd(cp - cp.mean(0))[2][-1]
    assert abs(n[2]) < 1e-12 and abs(abs(n[0]) - 1) < 1e-3
    np.testing.assert_allclose(r.curve.control_points, truth.control_points, atol=0.5)
    # given plane normal
    r2 = fit_ph(
        q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1], planar=True, normal=[1, 0, 0]
    )
    np.testing.assert_allclose(r2.curve.control_points[..., 0], 0, atol=1e-12)


def test_three_sections_and_one_section():
    P = np.array([[0, 0, 0], [0, 10, 38], [5, 35, 60], [20, 60, 60]])
    T = unit(np.array([[0, 0, 1.0], [0, 0.6, 0.8], [0.2, 0.9, 0.3], [0.7, 0.7, -0.1]]))
    L = np.linalg.norm(np.diff(P, axis=0), axis=1) * 1.08
    truth = PHSpline.g1_chain(P, T, L)
    r = fit_ph(truth.points(300), L, base_position=P[0], base_tangent=T[0])
    assert r.success and r.rms_m < 1e-8 * L.sum()
    one = PHSpline.g1_chain(P[:2], T[:2], L[:1])
    r1 = fit_ph(one.points(50), L[:1], base_position=P[0], base_tangent=T[0])
    assert r1.success and r1.rms_m < 1e-8 * L[0]


def test_straight_data_give_the_straight_spline():
    q = np.outer(np.linspace(1, 120, 100), [0, 0, 1.0])
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    assert r.success and r.rms_m == 0.0
    np.testing.assert_allclose(
        r.curve.control_points[..., 2],
        [[0, 11.4, 22.8, 34.2, 45.6, 57], [57, 69.6, 82.2, 94.8, 107.4, 120]],
        atol=1e-12,
    )
    np.testing.assert_allclose(r.curve.lengths, LENS, rtol=1e-14)


def test_noisy_nearly_straight_data_do_not_fold():
    """Near the straight limit (length = chord, the boundary of the parametrisation) the
    orthogonal-distance stage could fold a section back on itself; the fit must not."""
    rng = np.random.default_rng(0)
    q = np.outer(np.linspace(1, 120, 100), [0, 0, 1.0]) + rng.normal(scale=0.05, size=(100, 3))
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    # 3-D noise of 0.05 per coordinate: distances to the line have rms 0.05 sqrt(2)
    assert r.rms_m < 1.2 * 0.05 * np.sqrt(2)
    s = np.linspace(0, 120, 2001)
    z = r.curve.position_at(s)[:, 2]
    assert np.all(np.diff(z) > 0)  # monotone along the axis: no fold


def _arc_points(p, t, b, R, ln, s):
    """Points at arc lengths s (from p) of the circular arc leaving p along t, bending to b."""
    phi = np.asarray(s) / R
    return p + R * np.sin(phi)[:, None] * t + R * (1 - np.cos(phi))[:, None] * b


@pytest.mark.parametrize("deg", [(4.0, 3.0), (15.0, 10.0), (60.0, 80.0)])
def test_two_circular_arcs_in_different_planes(deg):
    """Rod-like shapes: two constant-curvature sections bending in different planes, nearly
    straight ones included (length / chord 1.0002). The fit must be at least as close as the
    obvious member (the planar-candidate sections through the true end poses)."""
    lens = LENS
    t0 = np.array([0.0, 0, 1])
    b0 = np.array([0.0, 1, 0])
    R1, R2 = lens[0] / np.deg2rad(deg[0]), lens[1] / np.deg2rad(deg[1])
    s1 = np.linspace(0, lens[0], 190, endpoint=False)
    q1 = _arc_points(np.zeros(3), t0, b0, R1, lens[0], s1)
    p1 = _arc_points(np.zeros(3), t0, b0, R1, lens[0], [lens[0]])[0]
    phi = lens[0] / R1
    t1 = np.cos(phi) * t0 + np.sin(phi) * b0
    b1 = unit(np.cross(t1, np.array([1.0, 0.3, 0.0])))  # another bending plane
    s2 = np.linspace(0, lens[1], 210)
    q2 = _arc_points(p1, t1, b1, R2, lens[1], s2)
    q = np.vstack([q1, q2])
    p2 = q2[-1]
    t2 = np.cos(lens[1] / R2) * t1 + np.sin(lens[1] / R2) * b1
    member = PHSpline.g1_chain(
        np.array([np.zeros(3), p1, p2]),
        np.array([t0, t1, t2]),
        lens,
        angles=np.array([[np.pi / 2, 3 * np.pi / 2]] * 2),
    )
    d_member = _distances(member, q)
    r = fit_ph(q, lens, base_position=[0, 0, 0], base_tangent=t0)
    assert r.success
    assert r.rms_m <= float(np.sqrt(np.mean(d_member**2))) * (1 + 1e-6) + 1e-12
    assert r.rms_m < 1e-5 * 120
    # a warm start from that member gives the same optimum
    r2 = fit_ph(q, lens, base_position=[0, 0, 0], base_tangent=t0, initial=member)
    assert r2.rms_m == pytest.approx(r.rms_m, rel=1e-3, abs=1e-12)


def test_status_when_the_evaluation_budget_is_spent():
    truth = _spatial_truth()
    q = truth.points(400) + np.random.default_rng(3).normal(scale=0.2, size=(400, 3))
    r = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1], max_nfev=3)
    assert not r.success
    assert r.status is FitStatus.EVALUATION_LIMIT
    assert "maximum number of function evaluations" in r.message
    # the straight spline of exactly straight data is a success
    q = np.outer(np.linspace(1, 120, 50), [0, 0, 1.0])
    s = fit_ph(q, LENS, base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    assert s.success and s.status is FitStatus.CONVERGED
