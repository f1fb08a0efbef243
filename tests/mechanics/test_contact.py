"""Contact statics against independent computations, invariants and the contact-free solver.

The oracles are root searches on a tip force with the plain rod solver (no contact code): the
tip force that puts the tip on the obstacle's surface with the force along the surface normal.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from softshape import SoftshapeError
from softshape._status import ContactStatus
from softshape.mechanics import Loads, solve_statics
from softshape.mechanics.contact import solve_contact_statics
from softshape.mechanics.obstacles import Cylinder, Plane, Sphere

NO_G = Loads(gravity=(0, 0, 0))


@pytest.fixture(scope="module")
def spec(fea1):
    # fea-1: base at the origin pointing along +x, bending towards -y (curvature ~ P)
    return fea1.rod_spec()


def _tip_contact_oracle(spec, P, centre, radius, x0):
    """Tip force (magnitude, angle in x-y) holding the tip on a cylinder along z."""

    def residual(x):
        f = x[0] * np.array([np.cos(x[1]), np.sin(x[1]), 0.0])
        sol = solve_statics(spec, P, Loads(gravity=(0, 0, 0), tip_force=f), tol_m=1e-10)
        d = sol.p[-1] - centre
        return [np.linalg.norm(d[:2]) - radius, np.arctan2(d[1], d[0]) - x[1]]

    x = fsolve(residual, x0, xtol=1e-13)
    assert np.max(np.abs(residual(x))) < 1e-12
    return x


def test_untouched_obstacles_leave_the_solution_identical(spec):
    free = solve_statics(spec, [30e3], NO_G, tol_m=8.7e-9)
    far = [Sphere((1.0, 1.0, 0.0), 0.1), Plane((0, -0.5, 0), (0, 1, 0))]
    for obstacles in ([], far):
        cs = solve_contact_statics(spec, [30e3], NO_G, obstacles)
        assert cs.success and cs.status == ContactStatus.CONVERGED
        assert cs.contacts == () and cs.max_penetration_m == 0.0
        for name in ("s_m", "p", "R", "n", "m", "u"):
            np.testing.assert_array_equal(getattr(cs.rod, name), getattr(free, name))
        np.testing.assert_array_equal(cs.obstacle_forces_n, np.zeros((len(obstacles), 3)))


def test_c_clip_on_a_cylinder_matches_the_tip_force_root_search(spec):
    """Natural curvature above the cylinder's, clamped tangent: base and tip touch."""
    P, R = [40e3], 0.045
    assert spec.intrinsic_curvature(P)[0, 0] > 1 / R
    centre = np.array([0.0, -R, 0.0])
    # a gap tolerance of 1e-9 m: the force is then known to ~1e-7 N (tip compliance ~0.02 m/N)
    cs = solve_contact_statics(spec, P, NO_G, [Cylinder(centre, R)], tol_m=1e-9)
    assert cs.success, cs.message
    assert len(cs.contacts) == 1
    c = cs.contacts[0]
    assert c.s_m == pytest.approx(spec.length_m) and c.obstacle == 0
    F, th = _tip_contact_oracle(spec, P, centre, R, x0=[1.0, -0.3])
    np.testing.assert_allclose(c.force_n, F * np.array([np.cos(th), np.sin(th), 0]), atol=2e-6 * F)
    np.testing.assert_allclose(c.normal, [np.cos(th), np.sin(th), 0], atol=2e-6)
    # the middle lifts off; nothing penetrates
    s = np.linspace(0.1, 0.9, 9) * spec.length_m
    d, _ = Cylinder(centre, R).signed_distance(cs.rod.at(s))
    assert d.min() > 0.0 and d[4] > 5e-4
    assert cs.max_penetration_m <= 1e-6 * spec.length_m
    # the obstacle feels the opposite force, the clamp the rest
    np.testing.assert_allclose(cs.obstacle_forces_n[0], -c.force_n)
    np.testing.assert_allclose(cs.rod.n[0], c.force_n, atol=1e-9)


def test_no_contact_below_the_wrap_pressure(spec):
    R = 0.045
    cyl = Cylinder((0.0, -R, 0.0), R)
    # curvature below the cylinder's: the finger curls away from the surface
    p_wrap = brentq(lambda p: spec.intrinsic_curvature([p])[0, 0] - 1 / R, 1e3, 55e3)
    below = solve_contact_statics(spec, [0.95 * p_wrap], NO_G, [cyl])
    above = solve_contact_statics(spec, [1.05 * p_wrap], NO_G, [cyl])
    assert below.success and below.contacts == ()
    assert above.success and len(above.contacts) >= 1


def test_finger_pressed_onto_a_plane_matches_the_tip_force_root_search(spec):
    P, y_table = [30e3], -0.03
    table = Plane((0.0, y_table, 0.0), (0.0, 1.0, 0.0))
    cs = solve_contact_statics(spec, P, NO_G, [table], tol_m=1e-9)
    assert cs.success, cs.message
    assert [c.s_m for c in cs.contacts] == [pytest.approx(spec.length_m)]

    def tip_gap(F):
        sol = solve_statics(spec, P, Loads(gravity=(0, 0, 0), tip_force=(0, F, 0)), tol_m=1e-10)
        return sol.p[-1, 1] - y_table

    F = brentq(tip_gap, 0.0, 2.5, xtol=1e-12)
    np.testing.assert_allclose(cs.contacts[0].force_n, [0, F, 0], atol=2e-6 * F)
    assert cs.max_penetration_m <= 1e-6 * spec.length_m


def test_contact_under_gravity_balances_the_weight(spec):
    g = Loads(gravity=(0, -9.81, 0))
    table = Plane((0.0, -0.03, 0.0), (0.0, 1.0, 0.0))
    cs = solve_contact_statics(spec, [25e3], g, [table])
    assert cs.success, cs.message
    weight = spec.sections[0].linear_density_kg_m * spec.length_m * np.array([0, -9.81, 0])
    total = sum(c.force_n for c in cs.contacts)
    np.testing.assert_allclose(cs.rod.n[0], total + weight, atol=1e-8)
    for c in cs.contacts:  # compressive, along the normal
        assert c.force_n @ c.normal > 0
        np.testing.assert_allclose(np.cross(c.force_n, c.normal), 0.0, atol=1e-12)


def test_wrapping_stretch_is_compressive_and_does_not_penetrate(spec):
    """Natural curvature well above the cylinder's: a stretch lies on it near the base."""
    R = 0.03
    cs = solve_contact_statics(spec, [55e3], NO_G, [Cylinder((0.0, -R, 0.0), R)])
    assert cs.success, cs.message
    s = np.array([c.s_m for c in cs.contacts])
    assert len(s) >= 3 and s[0] < 0.3 * spec.length_m and s[-1] == pytest.approx(spec.length_m)
    assert all(c.force_n @ c.normal > 0 for c in cs.contacts)
    assert cs.max_penetration_m <= 1e-6 * spec.length_m
    # the contact-free rod under the same pressure would be deep inside the cylinder
    free = solve_statics(spec, [55e3], NO_G)
    d, _ = Cylinder((0.0, -R, 0.0), R).signed_distance(free.p)
    assert d.min() < -1e-3


def test_cbha_pressed_against_a_sphere_and_a_cylinder(cbha):
    spec = cbha.rod_spec()
    P = [0.0, 60e3, 0.0, 0.0, 60e3, 0.0]
    free = solve_statics(spec, P, NO_G)
    tip = free.p[-1]
    # a ball and a vertical post just beyond the free tip, on the side it bends towards
    bend = (tip - spec.base_position_m) * np.array([1, 1, 0])
    bend /= np.linalg.norm(bend)
    for ob in (Sphere(tip + 0.02 * bend, 0.025), Cylinder(tip + 0.02 * bend, 0.025)):
        d0, _ = ob.signed_distance(free.p)
        assert d0.min() < -1e-3  # the free rod would penetrate
        cs = solve_contact_statics(spec, P, NO_G, [ob])
        assert cs.success, cs.message
        assert cs.contacts and cs.max_penetration_m <= 1e-6 * spec.length_m
        for c in cs.contacts:
            assert c.force_n @ c.normal > 0
        total = sum(c.force_n for c in cs.contacts)
        np.testing.assert_allclose(cs.obstacle_forces_n[0], -total)


def test_obstacle_containing_the_base_is_refused(spec):
    with pytest.raises(SoftshapeError, match=r"obstacles\[0\] contains the base"):
        solve_contact_statics(spec, [10e3], NO_G, [Sphere((0.0, 0.0, 0.0), 0.01)])
    with pytest.raises(SoftshapeError, match="overlaps the clamped base"):
        solve_contact_statics(
            spec, [10e3], NO_G, [Plane((0, -0.001, 0), (0, 1, 0))], radius_m=0.004
        )
    with pytest.raises(SoftshapeError, match="expected a sequence"):
        solve_contact_statics(spec, [10e3], NO_G, 3.0)


def test_base_resting_on_the_surface_is_allowed(spec):
    # the finger's surface touches the table at the clamp: a finger clamped against an object
    cs = solve_contact_statics(
        spec, [20e3], NO_G, [Plane((0, 0.004, 0), (0, -1, 0))], radius_m=0.004
    )
    assert cs.success and cs.contacts == ()


def _elastica_tip_on_table(EI, kappa0, L, y_table, guess):
    """Independent planar elastica (solve_ivp + fsolve): the tip held at height ``y_table`` by
    a vertical tip force ``f`` (a frictionless table), ``m(L) = 0``; the rod clamped at the
    origin along +x with natural curvature ``kappa0``. Returns ``(f, m(0), tip, shape)``."""

    def run(x, dense=False):
        m0, f = x

        def rhs(_s, y):
            _, _, th, m = y
            return [np.cos(th), np.sin(th), kappa0 + m / EI, -np.cos(th) * f]

        return solve_ivp(rhs, (0, L), [0, 0, 0, m0], rtol=1e-12, atol=1e-15, dense_output=dense)

    def residual(x):
        y = run(x).y[:, -1]
        return [y[3] / (EI / L), (y[1] - y_table) / L]

    x = fsolve(residual, guess, xtol=1e-12)
    assert np.max(np.abs(residual(x))) < 1e-11
    out = run(x, dense=True)
    return x[1], x[0], out.y[:2, -1], out.sol


@pytest.mark.slow  # 2-3 s: the direct attempt with dead loads fails slowly first
def test_a_push_beyond_the_dead_load_limit_holds_the_tip_on_the_table(spec, fea1):
    """fea-1 at 40 kPa pressed onto a table 40 mm below: as a dead load the tip force buckles
    the free rod at 87.5 % of the pressure; with the tip held on the table the solve reaches
    the full pressure, and matches an independent elastica with the tip on the table."""
    P = 40e3
    cs = solve_contact_statics(spec, [P], NO_G, [Plane((0, -0.04, 0), (0, 1, 0))])
    assert cs.success, cs.message
    assert [c.s_m for c in cs.contacts] == [pytest.approx(spec.length_m)]
    assert cs.max_penetration_m <= 1e-6 * spec.length_m
    f = cs.contacts[0].force_n
    # beyond the 2.01 N at which the dead-load continuation stopped
    assert f[1] > 2.1 and abs(f[0]) < 1e-12 and abs(f[2]) < 1e-12
    sec, ch = fea1.sections[0], fea1.chambers[0]
    EI = (sec.youngs_modulus_pa + P) * sec.second_moment_m4[0]
    L = fea1.length_m
    f_ref, m0_ref, tip_ref, shape = _elastica_tip_on_table(
        EI, -ch.psi_m3 * P / EI, L, -0.04, (0.9 * cs.rod.m[0, 2], 0.9 * f[1])
    )
    assert f[1] == pytest.approx(f_ref, rel=1e-7)
    assert cs.rod.m[0, 2] == pytest.approx(m0_ref, rel=1e-7)
    np.testing.assert_allclose(cs.rod.p[-1, :2], tip_ref, atol=1e-7 * L)
    s = np.linspace(0, L, 30)
    np.testing.assert_allclose(cs.rod.at(s)[:, :2], shape(s)[:2].T, atol=1e-7 * L)


def test_contact_force_is_the_energy_derivative_of_the_obstacle_position(spec):
    """Virtual work: moving the table by dy changes the rod's elastic energy by F dy."""
    P = [30e3]
    K, ustar = spec.section_stiffness(P)

    def energy(y):
        cs = solve_contact_statics(spec, P, NO_G, [Plane((0, y, 0), (0, 1, 0))], tol_m=1e-10)
        assert cs.success
        du = cs.rod.u - ustar[0]
        e = 0.5 * np.einsum("ij,j,ij->i", du, K[0], du)
        return float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(cs.rod.s_m))), cs

    y0, dy = -0.03, 2e-5
    _, cs = energy(y0)
    force_on_table = cs.obstacle_forces_n[0, 1]  # pushes the table down (-y)
    dU = (energy(y0 + dy)[0] - energy(y0 - dy)[0]) / (2 * dy)
    assert dU == pytest.approx(-force_on_table, rel=1e-5)
