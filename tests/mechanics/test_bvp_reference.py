"""The solve_bvp reference rod solver against closed forms, invariants and the SoRoSim data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

from _support.elastica import (
    circular_arc_tip,
    elastica_dead_tip_force,
    elastica_dead_tip_force_shape,
)
from softshape._validation import SoftshapeError
from softshape.io.sorosim import SOROSIM_RODS, load_sorosim_statics, sorosim_loads, sorosim_rod_spec
from softshape.mechanics.bvp_reference import solve_statics_bvp
from softshape.mechanics.loads import Loads, PointLoad
from softshape.mechanics.rod import RodChamber, RodSection, RodSpec, solve_statics

NO_G = (0.0, 0.0, 0.0)
# Mattiasson, IJNME 17 (1981), Table 1 (robots.md): alpha -> (v / L, (L - x) / L)
MATTIASSON = {
    1.0: (0.30172, 0.05643),
    2.0: (0.49346, 0.16064),
    5.0: (0.71379, 0.38763),
    10.0: (0.81061, 0.55500),
}


def _section(length=1.0, ei=1.0, *, mu=0.0, stiffening=False, iy=None):
    ix = ei  # E = 1 Pa unless stated, so I carries the stiffness
    return RodSection(
        length_m=length,
        youngs_modulus_pa=1.0,
        shear_modulus_pa=1.0 / 2.9,
        second_moment_m4=(ix, ix if iy is None else iy),
        linear_density_kg_m=mu,
        pressure_stiffening=stiffening,
    )


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


# -- closed forms -----------------------------------------------------------------------------


@pytest.mark.parametrize("mu_bend", [0.5, 2.0, 4.5])
def test_end_moment_is_circular_arc(mu_bend: float) -> None:
    length, ei = 0.3, 0.02
    moment = mu_bend * ei / length
    spec = RodSpec(sections=[_section(length, ei)])  # d3 = +z, d1 = +x, d2 = +y
    # A moment about +d2 = +y turns d3 = +z towards +x (right-hand rule).
    sol = solve_statics_bvp(spec, [], Loads(gravity=NO_G, tip_moment=(0, moment, 0)))
    assert sol.success, sol.message
    tip = circular_arc_tip(moment, length_m=length, bending_stiffness_nm2=ei)
    np.testing.assert_allclose(sol.tip_position, [tip.y_m, 0.0, tip.x_m], atol=1e-9 * length)
    # Every node on the arc: p(s) = ((1 - cos k s) / k, 0, sin(k s) / k)
    k = tip.curvature_1_m
    ref = np.stack([(1 - np.cos(k * sol.s_m)) / k, 0 * sol.s_m, np.sin(k * sol.s_m) / k], -1)
    np.testing.assert_allclose(sol.p, ref, atol=1e-9 * length)
    np.testing.assert_allclose(sol.m, np.broadcast_to([0, moment, 0], sol.m.shape), atol=1e-12)
    assert sol.max_rms_residual <= 1e-8


def test_pressurised_sections_are_arcs() -> None:
    # Two sections, pressure stiffening on: curvature Psi P / ((E + P) I) per section, the
    # second arc continuing tangentially from the end of the first (composed in closed form).
    e, i1, i2 = 4e5, 1.6e-8, 0.9e-8
    secs = [
        RodSection(
            length_m=0.05,
            youngs_modulus_pa=e,
            shear_modulus_pa=e / 2.9,
            second_moment_m4=i1,
            linear_density_kg_m=0.2,
            pressure_stiffening=True,
        ),
        RodSection(
            length_m=0.07,
            youngs_modulus_pa=e,
            shear_modulus_pa=e / 2.9,
            second_moment_m4=i2,
            linear_density_kg_m=0.2,
            pressure_stiffening=True,
        ),
    ]
    chambers = [
        RodChamber(section=0, angle_rad=np.pi / 2, psi_m3=4.8e-6),
        RodChamber(section=1, angle_rad=np.pi / 2, psi_m3=4.8e-6),
    ]
    spec = RodSpec(sections=secs, chambers=chambers)
    P = np.array([55e3, 40e3])
    sol = solve_statics_bvp(spec, P, Loads(gravity=NO_G), tol=1e-8)
    assert sol.success, sol.message
    kappa = 4.8e-6 * P / ((e + P) * np.array([i1, i2]))
    # beta = 90 deg: moment about +d1 = +x, d3 = +z turns towards -y. theta = bend angle.
    theta1 = kappa[0] * 0.05
    p1 = np.array([0.0, -(1 - np.cos(theta1)) / kappa[0], np.sin(theta1) / kappa[0]])

    def arc(s):
        s = np.asarray(s)
        first = np.stack(
            [0 * s, -(1 - np.cos(kappa[0] * s)) / kappa[0], np.sin(kappa[0] * s) / kappa[0]], -1
        )
        t = s - 0.05
        th = theta1 + kappa[1] * t
        second = p1 + np.stack(
            [
                0 * t,
                -(np.cos(theta1) - np.cos(th)) / kappa[1],
                (np.sin(th) - np.sin(theta1)) / kappa[1],
            ],
            -1,
        )
        return np.where((s <= 0.05)[..., None], first, second)

    np.testing.assert_allclose(sol.p, arc(sol.s_m), rtol=0, atol=1e-9 * 0.12)
    total = theta1 + kappa[1] * 0.07
    assert total > np.pi  # bent past 180 degrees
    d3 = sol.tip_rotation[:, 2]
    np.testing.assert_allclose(d3, [0.0, -np.sin(total), np.cos(total)], atol=1e-9)


@pytest.mark.parametrize("alpha", [1.0, 2.0, 5.0, 10.0])
def test_dead_tip_force_elastica(alpha: float) -> None:
    # Rod along +z, dead force along +x perpendicular to the clamp tangent.
    length, ei = 0.4, 0.03
    force = alpha * ei / length**2
    spec = RodSpec(sections=[_section(length, ei)])
    sol = solve_statics_bvp(spec, [], Loads(gravity=NO_G, tip_force=(force, 0, 0)))
    assert sol.success, sol.message
    v = sol.tip_position[0] / length
    shortening = 1.0 - sol.tip_position[2] / length
    # Mattiasson's Table 1 to its five printed decimals (robots.md) ...
    assert abs(v - MATTIASSON[alpha][0]) <= 0.5e-5
    assert abs(shortening - MATTIASSON[alpha][1]) <= 0.5e-5
    # ... and the elliptic-integral solution everywhere, to 1e-9 L.
    tip = elastica_dead_tip_force(alpha)
    assert abs(v - tip.deflection) < 1e-9 and abs(shortening - tip.shortening) < 1e-9
    shape = elastica_dead_tip_force_shape(alpha, np.clip(sol.s_m / length, 0, 1))
    np.testing.assert_allclose(sol.p[:, 0] / length, shape.y, atol=1e-9)
    np.testing.assert_allclose(sol.p[:, 2] / length, shape.x, atol=1e-9)
    np.testing.assert_allclose(sol.p[:, 1], 0.0, atol=1e-15)  # stays planar


def test_point_force_mid_span_is_half_length_elastica() -> None:
    # No load beyond s0: the outer part is straight and free of stress, the inner part is a
    # cantilever of length s0 with the force at its tip.
    length, ei, s0, alpha = 1.0, 1.0, 0.6, 3.0
    force = alpha * ei / s0**2
    spec = RodSpec(sections=[_section(length, ei)])
    loads = Loads(gravity=NO_G, point_loads=[PointLoad(s0, force=(force, 0, 0))])
    sol = solve_statics_bvp(spec, [], loads)
    assert sol.success, sol.message
    tip = elastica_dead_tip_force(alpha)
    p0 = sol.at([s0])[0]
    np.testing.assert_allclose(p0, [tip.deflection * s0, 0, (1 - tip.shortening) * s0], atol=1e-9)
    th = tip.tip_angle_rad
    np.testing.assert_allclose(
        sol.tip_position, p0 + (length - s0) * np.array([np.sin(th), 0, np.cos(th)]), atol=1e-9
    )
    outer = sol.s_m > s0 + 1e-12
    np.testing.assert_allclose(sol.n[outer], 0.0, atol=1e-10)
    np.testing.assert_allclose(sol.m[outer], 0.0, atol=1e-10)


def test_point_moment_on_second_section() -> None:
    # Point moment at a section boundary: the first section is an arc, the second straight.
    spec = RodSpec(sections=[_section(0.2, 0.01), _section(0.3, 0.05)])
    moment = 0.04
    loads = Loads(gravity=NO_G, point_loads=[PointLoad(0.2, moment=(0, moment, 0))])
    sol = solve_statics_bvp(spec, [], loads)
    assert sol.success, sol.message
    arc = circular_arc_tip(moment, length_m=0.2, bending_stiffness_nm2=0.01)
    th = arc.tip_angle_rad
    np.testing.assert_allclose(sol.at([0.2])[0], [arc.y_m, 0, arc.x_m], atol=1e-10)
    np.testing.assert_allclose(
        sol.tip_position, [arc.y_m + 0.3 * np.sin(th), 0, arc.x_m + 0.3 * np.cos(th)], atol=1e-10
    )


def test_small_gravity_is_linear_beam() -> None:
    # Uniform load q on a cantilever: w(L) = q L^4 / (8 EI) to first order.
    length, ei, mu, g = 1.0, 1.0, 1.0, 1e-3
    spec = RodSpec(sections=[_section(length, ei, mu=mu)])
    sol = solve_statics_bvp(spec, [], Loads(gravity=(-g, 0, 0)))
    w = -sol.tip_position[0]
    assert w == pytest.approx(mu * g * length**4 / (8 * ei), rel=1e-5)


# -- invariants -------------------------------------------------------------------------------


def _loaded_3d_case():
    secs = [
        RodSection(
            length_m=0.17,
            youngs_modulus_pa=1.1e9,
            shear_modulus_pa=1.1e9 / 2.9,
            second_moment_m4=8e-10,
            linear_density_kg_m=0.6,
        ),
        RodSection(
            length_m=0.13,
            youngs_modulus_pa=1.1e9,
            shear_modulus_pa=1.1e9 / 2.9,
            second_moment_m4=(5e-10, 7e-10),
            linear_density_kg_m=0.45,
        ),
    ]
    chambers = [
        RodChamber(section=k, angle_rad=np.deg2rad(b), psi_m3=psi)
        for k, psi in ((0, 3.6e-5), (1, 2.4e-5))
        for b in (90, 210, 330)
    ]
    spec = RodSpec(sections=secs, chambers=chambers)
    P = np.array([150e3, 20e3, 0.0, 0.0, 60e3, 10e3])
    loads = Loads(
        gravity=(0, 0, -9.81),
        tip_force=(0.3, 0, -1.962),
        tip_moment=(0.01, -0.02, 0.03),
        point_loads=[PointLoad(0.1, force=(0.2, -0.4, 0.1), moment=(0, 0.05, -0.01))],
    )
    return spec, P, loads


def test_global_equilibrium_3d() -> None:
    spec, P, loads = _loaded_3d_case()
    sol = solve_statics_bvp(spec, P, loads, tol=1e-10)
    assert sol.success, sol.message
    g = np.asarray(loads.gravity)
    pl = loads.point_loads[0]
    # Base force: every external force (self weight integrated piecewise exactly).
    n0 = loads.tip_force + pl.force + (0.6 * 0.17 + 0.45 * 0.13) * g
    np.testing.assert_allclose(sol.n[0], n0, atol=1e-9)
    # Base moment about the clamp: moments plus lever arms of the forces (the self weight's
    # by Simpson's rule over each section on the interpolated centreline).
    weight = np.zeros(3)
    for a, b, mu_k in ((0.0, 0.17, 0.6), (0.17, 0.3, 0.45)):
        s = np.linspace(a, b, 2001)
        weight += simpson(np.cross(sol.at(s), mu_k * g), x=s, axis=0)
    p_pl = sol.at([pl.s_m])[0]
    m0 = (
        loads.tip_moment
        + pl.moment
        + np.cross(sol.tip_position, loads.tip_force)
        + np.cross(p_pl, pl.force)
        + weight
    )
    np.testing.assert_allclose(sol.m[0], m0, rtol=0, atol=1e-9 * np.abs(m0).max())
    # Frames stay rotations; tangent is dp/ds.
    r = sol.R
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", r, r), np.broadcast_to(np.eye(3), r.shape), atol=1e-8
    )


def test_rigid_motion_equivariance() -> None:
    spec, P, loads = _loaded_3d_case()
    Q = _rot([1.0, -2.0, 0.5], 0.9)
    shift = np.array([0.1, -0.2, 0.3])
    moved = RodSpec(
        sections=spec.sections, chambers=spec.chambers, base_position_m=shift, base_rotation=Q
    )
    mloads = Loads(
        gravity=Q @ loads.gravity,
        tip_force=Q @ loads.tip_force,
        tip_moment=Q @ loads.tip_moment,
        point_loads=[
            PointLoad(pl.s_m, force=Q @ pl.force, moment=Q @ pl.moment) for pl in loads.point_loads
        ],
    )
    a = solve_statics_bvp(spec, P, loads)
    b = solve_statics_bvp(moved, P, mloads)
    assert a.success and b.success
    s = np.linspace(0, 0.3, 13)
    np.testing.assert_allclose(b.at(s), a.at(s) @ Q.T + shift, atol=1e-9)
    np.testing.assert_allclose(b.frames(s), Q @ a.frames(s), atol=1e-8)


def test_splitting_a_section_changes_nothing() -> None:
    one = RodSpec(sections=[_section(0.5, 0.02, mu=0.3)])
    two = RodSpec(sections=[_section(0.2, 0.02, mu=0.3), _section(0.3, 0.02, mu=0.3)])
    loads = Loads(gravity=(0, -9.81, -3.0), tip_force=(0.05, 0.02, 0), tip_moment=(0, 0, 0.004))
    a = solve_statics_bvp(one, [], loads)
    b = solve_statics_bvp(two, [], loads)
    s = np.linspace(0, 0.5, 11)
    np.testing.assert_allclose(a.at(s), b.at(s), atol=1e-9 * 0.5)


def test_planar_robot_stays_planar() -> None:
    sec = _section(0.087, 1.0, mu=0.23)
    spec = RodSpec(
        sections=[sec],
        chambers=[RodChamber(section=0, angle_rad=np.pi / 2, psi_m3=0.1)],
        base_rotation=np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),  # d3 = +x, d1 = -z
    )
    loads = Loads(gravity=(0, -9.81, 0), tip_force=(0.1, -0.3, 0))
    sol = solve_statics_bvp(spec, [30.0], loads)
    assert sol.success
    np.testing.assert_allclose(sol.p[:, 2], 0.0, atol=1e-14)


def test_agrees_with_main_solver() -> None:
    # Two independent implementations of the same equations (shooting vs collocation).
    spec, P, loads = _loaded_3d_case()
    ref = solve_statics_bvp(spec, P, loads, tol=1e-10)
    main = solve_statics(spec, P, loads, tol_m=1e-9)
    assert main.success, main.message
    s = np.linspace(0.0, 0.3, 31)
    np.testing.assert_allclose(main.at(s), ref.at(s), atol=1e-6 * 0.3)


# -- the SoRoSim reference shapes ---------------------------------------------------------------


@pytest.mark.parametrize("rod_name", sorted(SOROSIM_RODS))
def test_sorosim_cases(rod_name: str) -> None:
    rod = SOROSIM_RODS[rod_name]
    spec = sorosim_rod_spec(rod)
    cases = load_sorosim_statics(rod.path)
    for c in (cases[i] for i in (0, 17, 42, 73, 99)):
        sol = solve_statics_bvp(spec, [], sorosim_loads(c), tol=1e-6)
        assert sol.success, (c.index, sol.message)
        err = np.abs(sol.at(c.s_m) - c.positions_m).max()
        assert err < 1e-3 * rod.length_m, (c.index, err / rod.length_m)
        # Orientations: the tangents agree for both rods. The full frames agree for the steel
        # rod; the TPU file's twist is that of a torsion-free rod (SoRoSim's TPU model does not
        # twist), which does not change an isotropic rod's centreline.
        frames = sol.frames(c.s_m)
        tangent = np.einsum("ni,ni->n", frames[:, :, 2], c.frames()[:, :, 2])
        assert np.arccos(np.clip(tangent, -1, 1)).max() < 5e-3
        if rod_name == "SpringSteelRod":
            rel = np.einsum("nji,njk->nik", frames, c.frames())
            angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
            assert angle.max() < 5e-3


# -- failure and bad input ----------------------------------------------------------------------


def test_failure_is_reported_not_raised() -> None:
    spec = RodSpec(sections=[_section(1.0, 1.0)])
    loads = Loads(gravity=NO_G, tip_force=(200.0, 0, 0))  # alpha = 200
    sol = solve_statics_bvp(spec, [], loads, max_nodes=30, max_continuation_steps=2)
    assert not sol.success
    assert "failed" in sol.message
    with pytest.raises(SoftshapeError, match="failed"):
        sol.at([0.5])


def test_hard_load_converges_with_continuation() -> None:
    spec = RodSpec(sections=[_section(1.0, 1.0)])
    sol = solve_statics_bvp(spec, [], Loads(gravity=NO_G, tip_force=(200.0, 0, 0)), tol=1e-6)
    assert sol.continuation_steps > 1  # the straight guess is too far for a direct solve
    assert sol.success, sol.message
    tip = elastica_dead_tip_force(200.0)
    assert abs(sol.tip_position[0] - tip.deflection) < 1e-6
    assert abs(sol.tip_position[2] - (1 - tip.shortening)) < 1e-6


def test_bad_input() -> None:
    spec = RodSpec(sections=[_section()], chambers=[RodChamber(section=0, angle_rad=0, psi_m3=1)])
    ok = Loads(gravity=NO_G)
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        solve_statics_bvp(spec, [1.0, 2.0], ok)
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        solve_statics_bvp(spec, [np.nan], ok)
    with pytest.raises(SoftshapeError, match="gravity"):
        solve_statics_bvp(spec, [1.0], Loads())
    with pytest.raises(SoftshapeError, match=r"point_loads\[0\]\.s_m"):
        solve_statics_bvp(spec, [1.0], Loads(gravity=NO_G, point_loads=[PointLoad(1.5)]))
    with pytest.raises(SoftshapeError, match="tol"):
        solve_statics_bvp(spec, [1.0], ok, tol=0.0)
    with pytest.raises(SoftshapeError, match="spec"):
        solve_statics_bvp("rod", [1.0], ok)
    with pytest.raises(SoftshapeError, match="loads"):
        solve_statics_bvp(spec, [1.0], {"gravity": NO_G})
    sol = solve_statics_bvp(spec, [0.1], ok)
    with pytest.raises(SoftshapeError, match="s_m"):
        sol.at([2.0])
