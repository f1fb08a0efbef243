"""The elastica with a dead tip force: Mattiasson's published table and the elliptic oracle."""

from __future__ import annotations

import numpy as np
import pytest

from _support.elastica import elastica_dead_tip_force, elastica_dead_tip_force_shape
from _support.rod_cases import unit_rod
from softshape.mechanics import Loads, RodSection, RodSpec, solve_statics

# Mattiasson (IJNME 17, 1981, Table 1), quoted in robots.md: alpha -> (v/L, (L - x)/L)
MATTIASSON = {
    1.0: (0.30172, 0.05643),
    2.0: (0.49346, 0.16064),
    5.0: (0.71379, 0.38763),
    10.0: (0.81061, 0.55500),
}


def _solve(alpha: float, *, length_m: float = 1.0, stiffness: float = 1.0, **kw):
    # the rod runs along +z from the origin; the dead force along +y is perpendicular to it
    spec = unit_rod(length_m=length_m, bending_stiffness=stiffness)
    P = alpha * stiffness / length_m**2
    sol = solve_statics(spec, [], Loads(gravity=(0, 0, 0), tip_force=(0.0, P, 0.0)), **kw)
    assert sol.success, sol.message
    return sol


@pytest.mark.parametrize("alpha", sorted(MATTIASSON))
def test_mattiasson_table_to_the_printed_digits(alpha):
    v_ref, short_ref = MATTIASSON[alpha]
    sol = _solve(alpha, tol_m=1e-10)
    v = sol.tip_position[1]
    shortening = 1.0 - sol.tip_position[2]
    assert round(v, 5) == pytest.approx(v_ref, abs=1e-12)
    assert round(shortening, 5) == pytest.approx(short_ref, abs=1e-12)
    assert abs(sol.tip_position[0]) < 1e-14


@pytest.mark.parametrize("alpha", [0.1, 1.0, 3.0, 10.0, 30.0, 100.0])
def test_tip_against_the_elliptic_integral_oracle(alpha):
    L, EI = 0.4, 0.02  # dimensional, to exercise the scaling
    sol = _solve(alpha, length_m=L, stiffness=EI, tol_m=1e-9 * L)
    ref = elastica_dead_tip_force(alpha)
    assert sol.tip_position[1] / L == pytest.approx(ref.deflection, abs=1e-8)
    assert 1 - sol.tip_position[2] / L == pytest.approx(ref.shortening, abs=1e-8)
    # tip tangent angle from the clamp tangent
    d3 = sol.tip_rotation[:, 2]
    assert np.arctan2(d3[1], d3[2]) == pytest.approx(ref.tip_angle_rad, abs=1e-7)


@pytest.mark.parametrize("alpha", [2.0, 10.0])
def test_whole_shape_against_the_oracle(alpha):
    sol = _solve(alpha, tol_m=1e-10)
    zeta = np.linspace(0.0, 1.0, 41)
    ref = elastica_dead_tip_force_shape(alpha, zeta)
    pts = sol.at(zeta)  # L = 1
    np.testing.assert_allclose(pts[:, 2], ref.x, atol=1e-8)
    np.testing.assert_allclose(pts[:, 1], ref.y, atol=1e-8)


def test_small_load_is_the_linear_cantilever():
    """alpha -> 0: v/L = alpha / 3 (Euler-Bernoulli small deflection)."""
    alpha = 1e-4
    sol = _solve(alpha, tol_m=1e-13)
    assert sol.tip_position[1] == pytest.approx(alpha / 3, rel=1e-6)


def test_weight_of_a_horizontal_cantilever_small_deflection():
    """Self weight w = mu g on a horizontal rod: tip deflection w L^4 / (8 EI) when small."""
    L, E, I, mu = 0.5, 2e11, 1e-9, 0.1
    sec = RodSection(
        length_m=L,
        youngs_modulus_pa=E,
        shear_modulus_pa=E / 2.8,
        second_moment_m4=I,
        linear_density_kg_m=mu,
    )
    base = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]).T  # d3 = +x
    sol = solve_statics(
        RodSpec(sections=[sec], base_rotation=base),
        [],
        Loads(gravity=(0.0, 0.0, -9.81)),
        tol_m=1e-12,
    )
    w = mu * 9.81
    delta = w * L**4 / (8 * E * I)
    assert delta / L < 1e-3  # small: the linear theory holds to ~1e-6 relative
    assert -sol.tip_position[2] == pytest.approx(delta, rel=1e-5)
