"""Hard cases converge (load continuation, multiple shooting) or fail cleanly."""

from __future__ import annotations

import numpy as np
import pytest

from _support.elastica import elastica_dead_tip_force
from _support.rod_cases import CBHA_G, FEA_G, cbha, fea1, unit_rod
from softshape.mechanics import Loads, PointLoad, RodChamber, RodSection, RodSpec, solve_statics
from softshape.mechanics.bvp_reference import solve_statics_bvp


def _equilibrium_error(sol, gravity):
    """Largest violation of m' + d3 x n = 0 on the stations (trapezoid), relative to |n| L."""
    s, R, n, m = sol.s_m, sol.R, sol.n, sol.m
    h = np.diff(s)
    ok = h > 0
    f = np.cross(R[:, :, 2], n)
    res = (m[1:] - m[:-1]) + 0.5 * h[:, None] * (f[1:] + f[:-1])
    return np.abs(res[ok]).max() / (np.abs(n).max() * sol.length_m)


@pytest.mark.parametrize("alpha", [30.0, 300.0])
def test_large_tip_force_elastica(alpha):
    """Far beyond simple shooting's reach (perturbations grow like exp(sqrt(alpha)))."""
    sol = solve_statics(unit_rod(), [], Loads(gravity=(0, 0, 0), tip_force=(0.0, alpha, 0.0)))
    assert sol.success, sol.message
    assert sol.segments > 1
    ref = elastica_dead_tip_force(alpha)
    assert sol.tip_position[1] == pytest.approx(ref.deflection, abs=1e-6)
    assert 1 - sol.tip_position[2] == pytest.approx(ref.shortening, abs=1e-6)


@pytest.mark.parametrize("payload_kg", [2.0, 10.0, 50.0])
def test_large_payload_on_the_cbha(payload_kg):
    spec = cbha()
    loads = Loads(gravity=CBHA_G, tip_force=(0.0, 0.0, -9.81 * payload_kg))
    sol = solve_statics(spec, [150e3, 0, 0, 0, 0, 0], loads)
    assert sol.success, sol.message
    assert _equilibrium_error(sol, CBHA_G) < 1e-4
    # a heavy payload pulls the tip below the base, hanging nearly straight down for 50 kg
    if payload_kg >= 10:
        assert sol.tip_position[2] < 0
    if payload_kg >= 50:
        assert sol.R[-1, 2, 2] < -0.95


def test_load_continuation_with_simple_shooting():
    """Forced to one shooting segment, Newton from the straight rod fails for alpha = 30 and
    the solver continues in the load factor along the stable branch."""
    alpha = 30.0
    sol = solve_statics(
        unit_rod(), [], Loads(gravity=(0, 0, 0), tip_force=(0.0, alpha, 0.0)), segments=1
    )
    assert sol.success, sol.message
    assert "continuation" in sol.message
    ref = elastica_dead_tip_force(alpha)
    assert sol.tip_position[1] == pytest.approx(ref.deflection, abs=1e-6)


def test_heavy_payload_on_the_soft_finger_agrees_with_a_fine_solve():
    spec = fea1()
    loads = Loads(gravity=FEA_G, tip_force=(0.0, -9.81 * 5.0, 0.0))  # 5 kg on a soft finger
    sol = solve_statics(spec, [55e3], loads)
    fine = solve_statics(spec, [55e3], loads, tol_m=1e-11, steps=3000)
    assert sol.success and fine.success, (sol.message, fine.message)
    s = np.linspace(0, spec.length_m, 101)
    assert np.abs(sol.at(s) - fine.at(s)).max() <= 1e-6 * spec.length_m


@pytest.mark.parametrize("pressure", [120e3, 1e6])
def test_bends_past_180_degrees_with_loads(pressure):
    spec = fea1()
    loads = Loads(gravity=FEA_G, tip_force=(0.2, -0.5, 0.0))
    sol = solve_statics(spec, [pressure], loads)
    assert sol.success, sol.message
    d3 = sol.R[:, :, 2]
    turn = np.unwrap(np.arctan2(d3[:, 1], d3[:, 0]))
    assert abs(turn[-1] - turn[0]) > np.pi  # past 180 degrees (1 MPa: several turns)
    fine = solve_statics(spec, [pressure], loads, tol_m=1e-12, steps=4000)
    s = np.linspace(0, spec.length_m, 101)
    assert np.abs(sol.at(s) - fine.at(s)).max() <= 1e-6 * spec.length_m
    assert np.abs(sol.p[:, 2]).max() <= 1e-12


def _steel_and_soft(order):
    steel = RodSection.solid_circle(
        length_m=0.1,
        radius_m=0.8e-3,
        youngs_modulus_pa=200e9,
        poisson_ratio=0.33,
        density_kg_m3=7870,
    )
    soft = RodSection.solid_circle(
        length_m=0.1, radius_m=5e-3, youngs_modulus_pa=0.4e6, poisson_ratio=0.45, density_kg_m3=1150
    )
    secs = (steel, soft) if order == "steel-soft" else (soft, steel)
    k = secs.index(soft)
    base = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # d3 = +x
    return RodSpec(
        sections=secs,
        chambers=[RodChamber(section=k, angle_rad=0.3, psi_m3=1e-7)],
        base_rotation=base,
    )


@pytest.mark.parametrize("order", ["steel-soft", "soft-steel"])
def test_stiff_steel_next_to_soft_elastomer_against_solve_bvp(order):
    spec = _steel_and_soft(order)
    loads = Loads(
        gravity=(0, 0, -9.81),
        tip_force=(0.0, 0.01, -0.05),
        point_loads=[PointLoad(0.05, force=(0.0, 0.0, -0.02))],
    )
    sol = solve_statics(spec, [20e3], loads, tol_m=1e-9)
    assert sol.success, sol.message
    ref = solve_statics_bvp(spec, [20e3], loads, tol=1e-8)
    assert ref.success, ref.message
    s = np.linspace(0, spec.length_m, 81)
    assert np.abs(sol.at(s) - ref.at(s)).max() <= 1e-6 * spec.length_m


def test_3d_cbha_against_solve_bvp():
    spec = cbha()
    P = [150e3, 20e3, 0.0, 10e3, 0.0, 60e3]
    loads = Loads(
        gravity=CBHA_G,
        tip_force=(0.4, -0.2, -1.962),
        tip_moment=(0.02, 0.0, -0.01),
        point_loads=[PointLoad(0.1, force=(0.5, 0.3, 0.0), moment=(0.0, 0.05, 0.0))],
    )
    sol = solve_statics(spec, P, loads, tol_m=1e-10)
    ref = solve_statics_bvp(spec, P, loads, tol=1e-8)
    assert sol.success and ref.success
    s = np.linspace(0, spec.length_m, 61)
    assert np.abs(sol.at(s) - ref.at(s)).max() <= 1e-7 * spec.length_m
    np.testing.assert_allclose(sol.frames(s), ref.frames(s), atol=1e-6)


def test_iteration_limit_fails_cleanly():
    spec = cbha()
    loads = Loads(gravity=CBHA_G, tip_force=(0.0, 0.0, -9.81 * 20))
    sol = solve_statics(spec, [150e3, 0, 0, 0, 0, 0], loads, max_iter=1)
    assert not sol.success
    assert sol.status == 1
    assert sol.message.startswith("not converged")
    assert sol.nit <= 1
    assert sol.residual > 0
    assert np.all(np.isfinite(sol.p))
    with pytest.raises(Exception, match="jacobian=True"):
        _ = sol.tip_jacobian


def test_zero_iterations_on_an_unsolved_problem_fails():
    sol = solve_statics(fea1(), [30e3], Loads(gravity=FEA_G, tip_force=(0, -2.0, 0)), max_iter=0)
    assert not sol.success and sol.status == 1


def test_euler_buckling_is_detected():
    """A straight round rod under an axial dead compression P: stable below the clamped-free
    Euler load pi^2 EI / (4 L^2), unstable above (the solver must not return it as a solution)."""
    EI, L = 2.0, 0.5
    sec = RodSection(
        length_m=L,
        youngs_modulus_pa=EI,
        shear_modulus_pa=EI / 2.6,
        second_moment_m4=1.0,
        linear_density_kg_m=0.0,
    )
    spec = RodSpec(sections=[sec])  # d3 = +z
    P_cr = np.pi**2 * EI / (4 * L**2)
    below = solve_statics(spec, [], Loads(gravity=(0, 0, 0), tip_force=(0, 0, -0.97 * P_cr)))
    assert below.success, below.message
    np.testing.assert_allclose(below.tip_position, [0, 0, L], atol=1e-15)
    above = solve_statics(spec, [], Loads(gravity=(0, 0, 0), tip_force=(0, 0, -1.03 * P_cr)))
    assert not above.success
    assert above.status == 4
    assert "unstable" in above.message


def test_buckled_branch_is_found_with_a_small_imperfection():
    EI, L = 2.0, 0.5
    sec = RodSection(
        length_m=L,
        youngs_modulus_pa=EI,
        shear_modulus_pa=EI / 2.6,
        second_moment_m4=1.0,
        linear_density_kg_m=0.0,
    )
    spec = RodSpec(sections=[sec])
    P_cr = np.pi**2 * EI / (4 * L**2)
    sol = solve_statics(spec, [], Loads(gravity=(0, 0, 0), tip_force=(0.01 * P_cr, 0, -1.5 * P_cr)))
    assert sol.success, sol.message
    assert sol.tip_position[0] > 0.2 * L  # clearly buckled sideways
    assert _equilibrium_error(sol, (0, 0, 0)) < 1e-4


def test_warm_start_with_multiple_shooting():
    a = solve_statics(unit_rod(), [], Loads(gravity=(0, 0, 0), tip_force=(0.0, 28.0, 0.0)))
    b = solve_statics(
        unit_rod(), [], Loads(gravity=(0, 0, 0), tip_force=(0.0, 30.0, 0.0)), initial=a
    )
    cold = solve_statics(unit_rod(), [], Loads(gravity=(0, 0, 0), tip_force=(0.0, 30.0, 0.0)))
    assert a.segments > 1 and b.success and cold.success
    assert b.nit < cold.nit
    assert b.tip_position[1] == pytest.approx(elastica_dead_tip_force(30.0).deflection, abs=1e-6)
    spec = fea1()
    heavy = Loads(gravity=FEA_G, tip_force=(0.0, -9.81 * 5.0, 0.0))
    first = solve_statics(spec, [55e3], heavy, jacobian=True)
    near = solve_statics(spec, [57e3], heavy, initial=first)
    ref = solve_statics(spec, [57e3], heavy)
    assert first.segments > 1 and near.success
    np.testing.assert_allclose(near.p, ref.p, atol=1e-7)
