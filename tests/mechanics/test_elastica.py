"""Closed-form elastica oracles against published values and an independent shooting solve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from _support.elastica import (
    circular_arc_tip,
    elastica_dead_tip_force,
    elastica_dead_tip_force_shape,
)
from softshape._validation import SoftshapeError

# Mattiasson, IJNME 17 (1981), Table 1, as quoted in shared/notes/robots.md:
# alpha = P L^2 / EI -> (v / L, (L - x) / L)
MATTIASSON = {
    1.0: (0.30172, 0.05643),
    2.0: (0.49346, 0.16064),
    5.0: (0.71379, 0.38763),
    10.0: (0.81061, 0.55500),
}


@pytest.mark.parametrize("alpha", sorted(MATTIASSON))
def test_mattiasson_table_to_printed_digits(alpha: float) -> None:
    v, sh = MATTIASSON[alpha]
    tip = elastica_dead_tip_force(alpha)
    # Five printed decimals: agreement to half a unit of the last digit.
    assert abs(tip.deflection - v) <= 0.5e-5
    assert abs(tip.shortening - sh) <= 0.5e-5


def test_vectorised_matches_scalar() -> None:
    alphas = np.array([[0.0, 1.0], [5.0, 10.0]])
    tip = elastica_dead_tip_force(alphas)
    assert tip.deflection.shape == (2, 2)
    for idx in np.ndindex(alphas.shape):
        one = elastica_dead_tip_force(float(alphas[idx]))
        assert tip.deflection[idx] == one.deflection
        assert tip.shortening[idx] == one.shortening
        assert tip.tip_angle_rad[idx] == one.tip_angle_rad


@pytest.mark.parametrize("alpha", [1e-4, 1e-3, 1e-2])
def test_small_load_is_linear_cantilever(alpha: float) -> None:
    # Linear beam theory: v = P L^3 / (3 EI), tip angle P L^2 / (2 EI); the elastica
    # departs from it at relative order alpha^2, the shortening is of order alpha^2.
    tip = elastica_dead_tip_force(alpha)
    assert abs(tip.deflection / (alpha / 3.0) - 1.0) < alpha**2
    assert abs(tip.tip_angle_rad / (alpha / 2.0) - 1.0) < alpha**2
    assert 0.0 < tip.shortening < alpha**2


def test_zero_load() -> None:
    tip = elastica_dead_tip_force(0.0)
    assert (tip.deflection, tip.shortening, tip.tip_angle_rad) == (0.0, 0.0, 0.0)


def test_large_load_limit() -> None:
    # For a very large load the rod aligns with the force: v / L -> 1, x / L -> sqrt(2/alpha)
    # (the boundary layer at the clamp), tip angle -> pi/2. Monotone in alpha.
    alphas = np.array([10.0, 100.0, 1e3, 1e4, 1e6])
    tip = elastica_dead_tip_force(alphas)
    assert np.all(np.diff(tip.deflection) > 0)
    assert np.all(np.diff(tip.tip_angle_rad) >= 0)
    assert np.all(tip.tip_angle_rad < np.pi / 2 + 1e-15)
    x = 1.0 - tip.shortening
    np.testing.assert_allclose(x[-2:], np.sqrt(2.0 / alphas[-2:]), rtol=1e-6)
    np.testing.assert_allclose(
        tip.deflection[-2:], 1.0 - (2.0 - np.sqrt(2.0)) / np.sqrt(alphas[-2:]), rtol=1e-12
    )


def _shoot(alpha: float, zeta: np.ndarray) -> np.ndarray:
    """Independent shooting solve of theta'' = -alpha cos(theta), theta(0)=0, theta'(1)=0.

    State (theta, theta', x, y) in zeta = s / L; returns (x, y, theta) at ``zeta``.
    """

    def rhs(_z, y):
        th, w, _, _ = y
        return [w, -alpha * np.cos(th), np.cos(th), np.sin(th)]

    def run(c, t_eval=None):
        return solve_ivp(
            rhs,
            (0.0, 1.0),
            [0.0, c, 0.0, 0.0],
            method="DOP853",
            rtol=1e-12,
            atol=1e-13,
            t_eval=t_eval,
        )

    # The base curvature c = alpha * x_tip lies in (0, alpha]. theta'(1) changes sign more than
    # once over that range (other roots are equilibria that bend against the force or loop);
    # keep the root whose tangent stays in [0, pi/2], the stable cantilever.
    grid = np.linspace(1e-9, alpha, 41)
    end = np.array([run(c).y[1, -1] for c in grid])
    for i in np.flatnonzero(np.diff(np.sign(end)) != 0):
        c = brentq(lambda c: run(c).y[1, -1], grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14)
        sol = run(c, t_eval=zeta)
        if np.all(sol.y[0] >= -1e-12) and np.all(sol.y[0] <= np.pi / 2):
            break
    else:
        raise AssertionError("shooting found no admissible root")
    return np.vstack([sol.y[2], sol.y[3], sol.y[0]])


@pytest.mark.parametrize("alpha", [0.3, 3.0, 15.0])
def test_against_shooting(alpha: float) -> None:
    zeta = np.linspace(0.0, 1.0, 11)
    ref = _shoot(alpha, zeta)
    tip = elastica_dead_tip_force(alpha)
    assert abs(tip.deflection - ref[1, -1]) < 1e-9
    assert abs(tip.shortening - (1.0 - ref[0, -1])) < 1e-9
    assert abs(tip.tip_angle_rad - ref[2, -1]) < 1e-9
    shape = elastica_dead_tip_force_shape(alpha, zeta)
    np.testing.assert_allclose(shape.x, ref[0], atol=1e-9)
    np.testing.assert_allclose(shape.y, ref[1], atol=1e-9)
    np.testing.assert_allclose(shape.theta_rad, ref[2], atol=1e-8)


def test_shape_is_inextensible_and_ends_at_tip() -> None:
    alpha = 7.0
    zeta = np.linspace(0.0, 1.0, 4001)
    shape = elastica_dead_tip_force_shape(alpha, zeta)
    tip = shape.tip
    assert shape.x[0] == 0.0 and abs(shape.y[0]) < 1e-15
    assert abs(shape.x[-1] - (1.0 - tip.shortening)) < 1e-12
    assert abs(shape.y[-1] - tip.deflection) < 1e-12
    # |dp/ds| = 1 and the tangent angle agrees with the positions (central differences).
    h = zeta[1] - zeta[0]
    dx = (shape.x[2:] - shape.x[:-2]) / (2 * h)
    dy = (shape.y[2:] - shape.y[:-2]) / (2 * h)
    np.testing.assert_allclose(np.hypot(dx, dy), 1.0, atol=1e-5)
    np.testing.assert_allclose(np.arctan2(dy, dx), shape.theta_rad[1:-1], atol=1e-5)


def test_circular_arc_against_quadrature() -> None:
    length, ei = 0.3, 0.02
    for moment in [0.01, 0.1, -0.05, 0.4]:
        kappa = moment / ei
        x = quad(lambda s, k=kappa: np.cos(k * s), 0.0, length, epsabs=1e-14)[0]
        y = quad(lambda s, k=kappa: np.sin(k * s), 0.0, length, epsabs=1e-14)[0]
        tip = circular_arc_tip(moment, length_m=length, bending_stiffness_nm2=ei)
        assert abs(tip.x_m - x) < 1e-13
        assert abs(tip.y_m - y) < 1e-13
        assert tip.tip_angle_rad == pytest.approx(kappa * length, rel=1e-15)
        assert tip.curvature_1_m == pytest.approx(kappa, rel=1e-15)


def test_circular_arc_limits() -> None:
    tip = circular_arc_tip(
        np.array([0.0, 1e-10, 2 * np.pi]), length_m=1.0, bending_stiffness_nm2=1.0
    )
    assert tip.x_m[0] == 1.0 and tip.y_m[0] == 0.0
    assert tip.y_m[1] == pytest.approx(0.5e-10, rel=1e-9)  # y ~ L mu / 2
    assert abs(tip.x_m[2]) < 1e-15 and abs(tip.y_m[2]) < 1e-15  # a full circle closes


def test_bad_input() -> None:
    with pytest.raises(SoftshapeError, match="alpha"):
        elastica_dead_tip_force(-1.0)
    with pytest.raises(SoftshapeError, match="alpha"):
        elastica_dead_tip_force(np.nan)
    with pytest.raises(SoftshapeError, match="alpha"):
        elastica_dead_tip_force("heavy")
    with pytest.raises(SoftshapeError, match="zeta"):
        elastica_dead_tip_force_shape(1.0, [0.0, 1.5])
    with pytest.raises(SoftshapeError, match="length_m"):
        circular_arc_tip(1.0, length_m=-1.0, bending_stiffness_nm2=1.0)
    with pytest.raises(SoftshapeError, match="bending_stiffness_nm2"):
        circular_arc_tip(1.0, length_m=1.0, bending_stiffness_nm2=0.0)
    with pytest.raises(SoftshapeError, match="moment_nm"):
        circular_arc_tip([1.0, np.inf], length_m=1.0, bending_stiffness_nm2=1.0)
