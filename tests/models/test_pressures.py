"""The inverse step: pressures from section curvatures (corrected Eq. 41)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from softshape.models.pressures import (
    BOUND_RTOL,
    section_system,
    single_chamber_pressure,
    solve_section_pressures,
)

E, I, PSI = 0.4e6, 1.6e-8, 4.8e-6


def finger_system(kappa, moment_load=(0.0, 0.0), stiffening=True):
    return section_system(
        kappa=np.array([kappa, 0.0]),
        moment_load=np.array(moment_load),
        psi_m3=np.array([PSI]),
        angle_rad=np.array([np.pi / 2]),
        youngs_modulus_pa=E,
        second_moment_m4=(I, I),
        pressure_stiffening=stiffening,
    )


@pytest.mark.parametrize("kappa", [0.0, 1.0, 10.0, 25.0, 36.0])
def test_single_chamber_closed_form(kappa):
    a, b = finger_system(kappa)
    r = solve_section_pressures(a, b, np.array([[0.0, 55e3]]))
    expected = E * I * kappa / (PSI - I * kappa)  # ph-method.md, "The inverse step"
    assert r.success
    np.testing.assert_allclose(r.pressures_pa, [expected], rtol=1e-12, atol=1e-9)
    # and the forward law gives the curvature back: Psi P / ((E + P) I)
    p = r.pressures_pa[0]
    np.testing.assert_allclose(PSI * p / ((E + p) * I), kappa, rtol=1e-12, atol=1e-12)


def test_single_chamber_without_stiffening():
    a, b = finger_system(10.0, stiffening=False)
    r = solve_section_pressures(a, b, np.array([[0.0, 55e3]]))
    np.testing.assert_allclose(r.pressures_pa, [E * I * 10.0 / PSI], rtol=1e-12)


@pytest.mark.parametrize(
    ("kappa", "why"),
    [
        (40.0, "beyond the curvature at max pressure"),
        (PSI / I + 5, "beyond Psi/I"),
        (-5.0, "wrong bending direction for a one-sided chamber"),
    ],
)
def test_unreachable_single_chamber(kappa, why):
    a, b = finger_system(kappa)
    r = solve_section_pressures(a, b, np.array([[0.0, 55e3]]))
    assert not r.success, why
    assert 0.0 <= r.pressures_pa[0] <= 55e3 and np.isfinite(r.pressures_pa[0])
    assert r.residual_nm > 0 and r.saturated[0]
    assert "not reachable" in r.message


def test_load_moment_is_carried():
    # a load moment m_load along +d1 helps the bend: less pressure needed for the same curvature
    a0, b0 = finger_system(10.0)
    a1, b1 = finger_system(10.0, moment_load=(1e-3, 0.0))
    bounds = np.array([[0.0, 55e3]])
    p0 = solve_section_pressures(a0, b0, bounds).pressures_pa[0]
    p1 = solve_section_pressures(a1, b1, bounds).pressures_pa[0]
    assert p1 < p0
    # (E + P) I kappa = Psi P + m_load holds
    np.testing.assert_allclose((E + p1) * I * 10.0, PSI * p1 + 1e-3, rtol=1e-12)


def cbha_section(kappa_vec, psi=3.6e-5, e=1.1e9, i=8e-10):
    return section_system(
        kappa=np.asarray(kappa_vec),
        moment_load=np.zeros(2),
        psi_m3=np.full(3, psi),
        angle_rad=np.radians([90.0, 210.0, 330.0]),
        youngs_modulus_pa=e,
        second_moment_m4=(i, i),
        pressure_stiffening=True,
    )


def test_three_chambers_smallest_pressures_seeded():
    rng = np.random.default_rng(7)
    bounds = np.tile([0.0, 150e3], (3, 1))
    for _ in range(50):
        # a curvature that some pressures within bounds produce
        p_true = rng.uniform(0, 150e3, 3)
        a_dir = np.stack([np.sin(np.radians([90, 210, 330])), -np.cos(np.radians([90, 210, 330]))])
        kappa = 3.6e-5 * (a_dir @ p_true) / ((1.1e9 + p_true.sum()) * 8e-10)
        a, b = cbha_section(kappa)
        r = solve_section_pressures(a, b, bounds)
        assert r.success
        np.testing.assert_allclose(a @ r.pressures_pa, b, atol=1e-9 * np.abs(b).max() + 1e-12)
        assert np.all(r.pressures_pa >= 0) and np.all(r.pressures_pa <= 150e3)
        # no smaller feasible pressure vector exists (independent QP solve)
        cons = {"type": "eq", "fun": lambda p, a=a, b=b: (a @ p - b) / np.abs(b).max()}
        q = minimize(
            lambda p: (p @ p) / 1e10,
            p_true,
            constraints=[cons],
            bounds=[(0, 150e3)] * 3,
            method="SLSQP",
            options={"ftol": 1e-14},
        )
        assert q.success
        assert r.pressures_pa @ r.pressures_pa <= q.x @ q.x * (1 + 1e-6) + 1e-6
        # the smallest answer leaves at least one chamber at zero pressure
        assert r.pressures_pa.min() < 1e-6 * 150e3


def test_three_chambers_unreachable_is_bounded():
    a, b = cbha_section([50.0, 0.0])
    r = solve_section_pressures(a, b, np.tile([0.0, 150e3], (3, 1)))
    assert not r.success and np.all(np.isfinite(r.pressures_pa))
    assert np.all(r.pressures_pa >= 0) and np.all(r.pressures_pa <= 150e3)
    assert r.saturated.any()


def test_passive_section():
    a = np.zeros((2, 0))
    assert solve_section_pressures(a, np.zeros(2), np.zeros((0, 2))).success
    assert not solve_section_pressures(a, np.array([1.0, 0.0]), np.zeros((0, 2))).success


def _two_chambers(p_needed, psi=4.8e-6):
    # chambers at 90 and 180 degrees, no curvature: A = Psi [d1 d2], the pressures are unique
    a, _ = section_system(
        kappa=np.zeros(2),
        moment_load=np.zeros(2),
        psi_m3=np.full(2, psi),
        angle_rad=np.radians([90.0, 180.0]),
        youngs_modulus_pa=E,
        second_moment_m4=(I, I),
        pressure_stiffening=True,
    )
    return a, a @ np.asarray(p_needed, dtype=float)


@pytest.mark.parametrize("n_chambers", [1, 2])
@pytest.mark.parametrize(
    ("beyond", "reached"), [(0.5, True), (0.99, True), (1.5, False), (100.0, False)]
)
def test_bound_tolerance_in_pressure_terms(n_chambers, beyond, reached):
    """A pressure beyond a bound by less than BOUND_RTOL of the range counts as reached."""
    lo, hi = 0.0, 55e3
    dp = beyond * BOUND_RTOL * (hi - lo)
    for needed, at in ((-dp, lo), (hi + dp, hi)):
        if n_chambers == 1:
            a, b = finger_system(0.0)
            b = a[:, 0] * needed  # the moment that `needed` Pa would make
        else:
            a, b = _two_chambers([needed, 0.5 * hi])
        bounds = np.tile([lo, hi], (n_chambers, 1))
        r = solve_section_pressures(a, b, bounds)
        assert r.success is reached, (needed, r.message)
        assert r.pressures_pa[0] == at and r.saturated[0]
        assert np.all(r.pressures_pa >= lo) and np.all(r.pressures_pa <= hi)
        # the reported residual is that of the bounded answer, never hidden
        np.testing.assert_allclose(
            r.residual_nm, np.linalg.norm(a @ r.pressures_pa - b), rtol=1e-12, atol=1e-18
        )
        assert r.residual_nm > 0
        assert ("not reachable" in r.message) is not reached


def test_single_chamber_pressure_matches_the_section_solver():
    a, b = finger_system(12.0, moment_load=(2e-3, 0.0))
    p, res, ok = single_chamber_pressure(a[0, 0], a[1, 0], b[0], b[1], 0.0, 55e3)
    r = solve_section_pressures(a, b, np.array([[0.0, 55e3]]))
    assert ok and r.success and p == r.pressures_pa[0] and res == r.residual_nm
