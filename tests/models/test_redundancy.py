"""Redundant chambers: the optimal inverse takes the smallest pressures among equally good ones.

The case of the newcomer's issue: the CBHA holding 200 g at its tip, asked for the shape it has
without the payload (its own weight only). The plain least squares ends with a chamber at its
150 kPa bound (P2 in the issue, P1 here); the section's common pressure (the same in its three
chambers) barely changes the shape, and a much smaller combination does as well.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import softshape
import softshape.models.inverse as inverse_module
from softshape._geometry import resample_at
from softshape.models.redundancy import (
    box_qp,
    has_redundant_chambers,
    rms_limit,
    smallest_pressures_step,
)

#: pressures [kPa] of the target shape, made under the robot's own weight only:
TARGET_KPA = (100.0, 0.0, 50.0, 0.0, 80.0, 0.0)  # the README's forward example
N_FIT = 60  # the optimal inverse's fit points (its default n_fit_points)


@pytest.fixture(autouse=True)
def _quiet_curve_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.curves.CurveWarning)
        yield


def _rms_over_length(robot, P, loads, target):
    """RMS distance [robot lengths] of the rod shape under ``P`` to ``target`` at the fit points,
    computed here through the public forward model."""
    s = np.linspace(0.0, robot.length_m, N_FIT)
    d = robot.forward(P, loads=loads).at(s) - resample_at(target, s)
    return float(np.sqrt(np.mean(np.sum(d**2, axis=-1)))) / robot.length_m


def _plain_least_squares(robot, target, loads, monkeypatch):
    """The optimal inverse without the minimum-pressure step (the behaviour before it)."""
    with monkeypatch.context() as m:
        m.setattr(inverse_module, "has_redundant_chambers", lambda r: False)
        return robot.inverse(target, loads=loads, method="optimal")


@pytest.fixture(scope="module")
def payload_case(cbha):
    pay = cbha.loads(scenario="payload-200g")
    target = cbha.forward(np.array(TARGET_KPA) * 1e3).points(400)
    return cbha, pay, target


def test_which_robots_have_redundant_chambers(fea1, fea2, cbha):
    assert has_redundant_chambers(cbha)
    assert not has_redundant_chambers(fea1) and not has_redundant_chambers(fea2)


def test_cbha_200g_pressures_well_inside_the_bounds(payload_case, monkeypatch):
    robot, pay, target = payload_case
    hi = robot.pressure_bounds_pa[:, 1]
    old = _plain_least_squares(robot, target, pay, monkeypatch)
    new = robot.inverse(target, loads=pay, method="optimal")
    # the case is the issue's: the plain least squares runs a chamber to its upper bound
    assert np.max(old.pressures_pa / hi) >= 0.999
    assert new.success, new.message
    assert np.max(new.pressures_pa / hi) < 0.75
    assert np.sum(new.pressures_pa**2) < 0.5 * np.sum(old.pressures_pa**2)
    # the shape is as good: RMS at the fit points within the step's tolerance, and the
    # user-facing errors (400 points) within 2 % of the least squares'
    rms_old = _rms_over_length(robot, old.pressures_pa, pay, target)
    rms_new = _rms_over_length(robot, new.pressures_pa, pay, target)
    assert rms_new <= rms_limit(rms_old) * (1 + 1e-9)
    assert new.sme_m <= 1.02 * old.sme_m
    assert new.max_error_m <= 1.02 * old.max_error_m


def test_cbha_200g_pressures_are_the_smallest_common_mode(payload_case, monkeypatch):
    """Independent check: shifting a section's common pressure (the same offset in its three
    chambers) never finds a combination as good with smaller pressures."""
    robot, pay, target = payload_case
    lo, hi = robot.pressure_bounds_pa.T
    old = _plain_least_squares(robot, target, pay, monkeypatch)
    limit = rms_limit(_rms_over_length(robot, old.pressures_pa, pay, target))
    P = robot.inverse(target, loads=pay, method="optimal").pressures_pa
    norm = float(np.sum((P / (hi - lo)) ** 2))
    for k in range(robot.n_sections):
        idx = list(robot.chambers_of_section(k))
        for c in np.linspace(-60e3, 60e3, 25):
            Q = P.copy()
            Q[idx] += c
            if np.any(Q < lo) or np.any(Q > hi):
                continue
            if float(np.sum((Q / (hi - lo)) ** 2)) >= norm:
                continue
            assert _rms_over_length(robot, Q, pay, target) > limit, (k, c)
    # what went is the common mode: each section's pressures about their mean are kept
    for k in range(robot.n_sections):
        idx = list(robot.chambers_of_section(k))
        d_new = P[idx] - P[idx].mean()
        d_old = old.pressures_pa[idx] - old.pressures_pa[idx].mean()
        np.testing.assert_allclose(d_new, d_old, atol=1e3)


@pytest.mark.parametrize("name", ["fea-1", "fea-2"])
def test_fingers_results_unchanged(name, monkeypatch):
    robot = softshape.load_robot(name)
    target = robot.forward(0.4 * robot.pressure_bounds_pa[:, 1]).points(400)
    old = _plain_least_squares(robot, target, None, monkeypatch)
    new = robot.inverse(target, method="optimal")
    np.testing.assert_array_equal(new.pressures_pa, old.pressures_pa)
    assert new.sme_m == old.sme_m and new.nit == old.nit


def test_box_qp_matches_bounded_least_squares():
    rng = np.random.default_rng(7)
    for _ in range(30):
        n = int(rng.integers(2, 9))
        m = rng.normal(size=(n + 3, n))
        m[:, 0] = m[:, 1] + 1e-4 * rng.normal(size=n + 3)  # nearly singular
        a = m.T @ m + 1e-3 * np.eye(n)
        b = rng.normal(size=n) * 3
        lo = rng.uniform(-1, 0, n)
        hi = lo + rng.uniform(0.2, 2, n)
        x, _ = box_qp(a, b, lo, hi)
        # the same problem as bounded linear least squares: |C^T x - C^-1 b|^2, A = C C^T
        c = np.linalg.cholesky(a)
        ref = lsq_linear(c.T, np.linalg.solve(c, b), bounds=(lo, hi), method="bvls", tol=1e-14)
        np.testing.assert_allclose(x, ref.x, atol=1e-8)
        # warm start from a neighbour's answer gives the same minimiser
        x2, _ = box_qp(a + 1e-6 * np.eye(n), b, lo, hi, start=box_qp(a, b, lo, hi)[1])
        np.testing.assert_allclose(x2, ref.x, atol=1e-5)


def test_step_on_a_linear_model_against_a_scan():
    """Linear residual with one exactly flat direction (the common mode of x0 and x1): the step
    reaches the smallest point of the flat line inside the limit."""
    j = np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.5, -0.5, 0.3]])
    x = np.array([0.9, 0.6, 0.4])
    f = np.array([0.01, -0.02, 0.0])  # residual at x (an optimum needs J^T f = 0 on free axes)
    f = f - j @ np.linalg.lstsq(j, f, rcond=None)[0]
    limit = 1.001 * float(np.linalg.norm(f)) + 1e-6
    y = smallest_pressures_step(x, f, j, zero=np.zeros(3), limit=limit)
    assert float(np.linalg.norm(f + j @ (y - x))) <= limit * (1 + 1e-12)
    # scan the flat line x + t (1, 1, 0) inside the box: its smallest point is t = -0.6
    t = np.linspace(-0.6, 0.1, 701)
    pts = x + t[:, None] * np.array([1.0, 1.0, 0.0])
    best = pts[np.argmin(np.sum(pts**2, axis=1))]
    assert float(np.sum(y**2)) <= float(np.sum(best**2)) + 1e-6
    np.testing.assert_allclose(y[:2], best[:2], atol=2e-3)
