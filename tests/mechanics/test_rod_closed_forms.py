"""Closed-form checks of the rod solver: unloaded arcs, pure end moments, planarity, symmetry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from _support.elastica import circular_arc_tip
from _support.rod_cases import CBHA_G, FEA_BASE, FEA_G, cbha, fea1, fea2
from softshape.mechanics import Loads, PointLoad, RodChamber, RodSection, RodSpec, solve_statics

NO_LOADS = Loads(gravity=(0.0, 0.0, 0.0))


def _arc_stations(R0, p0, u_mat, s):
    """Exact constant-curvature solution: R = R0 exp(s [u]), p = p0 + R0 int exp(t [u]) e3."""
    u = np.asarray(u_mat, dtype=float)
    k = np.linalg.norm(u)
    e3 = np.array([0.0, 0.0, 1.0])
    s = np.asarray(s, dtype=float)[:, None]
    a = np.cross(u, e3)
    b = np.cross(u, a)
    ks = k * s
    c1 = (1 - np.cos(ks)) / k**2
    c2 = (s - np.sin(ks) / k) / k**2
    local = s * e3 + c1 * a + c2 * b
    R = R0 @ Rotation.from_rotvec(s * u).as_matrix()
    return p0 + local @ R0.T, R


def _multi_arc(spec: RodSpec, pressures, s_query):
    """Chain the closed-form arcs of the sections; u*_k from robots.md's formula."""
    P = np.asarray(pressures, dtype=float)
    R, p = spec.base_rotation.copy(), spec.base_position_m.copy()
    out_p = np.empty((len(s_query), 3))
    out_R = np.empty((len(s_query), 3, 3))
    start = 0.0
    for k, sec in enumerate(spec.sections):
        Pk = sum(P[j] for j, c in enumerate(spec.chambers) if c.section == k)
        E = sec.youngs_modulus_pa + (Pk if sec.pressure_stiffening else 0.0)
        Ix, Iy = sec.second_moment_m4
        M = sum(
            c.psi_m3 * P[j] * np.array([np.sin(c.angle_rad), -np.cos(c.angle_rad), 0.0])
            for j, c in enumerate(spec.chambers)
            if c.section == k
        ) + np.zeros(3)
        u = M / np.array([E * Ix, E * Iy, sec.shear_modulus_pa * (Ix + Iy)])
        end = start + sec.length_m
        sel = (s_query >= start) & (s_query <= end)
        if np.linalg.norm(u) == 0:
            out_p[sel] = p + np.outer(s_query[sel] - start, R[:, 2])
            out_R[sel] = R
            p_end, R_end = p + sec.length_m * R[:, 2], R
        else:
            out_p[sel], out_R[sel] = _arc_stations(R, p, u, s_query[sel] - start)
            pe, Re = _arc_stations(R, p, u, np.array([sec.length_m]))
            p_end, R_end = pe[0], Re[0]
        p, R, start = p_end, R_end, end
    return out_p, out_R


def _three_section_3d_spec() -> RodSpec:
    """Three sections, anisotropic, chambers at odd angles, a tilted base."""
    secs = [
        RodSection(
            length_m=0.05,
            youngs_modulus_pa=2e5,
            shear_modulus_pa=7e4,
            second_moment_m4=(1.0e-8, 1.5e-8),
            linear_density_kg_m=0.1,
        ),
        RodSection(
            length_m=0.07,
            youngs_modulus_pa=5e5,
            shear_modulus_pa=1.7e5,
            second_moment_m4=(2.0e-8, 1.0e-8),
            linear_density_kg_m=0.2,
            pressure_stiffening=False,
        ),
        RodSection(
            length_m=0.04,
            youngs_modulus_pa=3e5,
            shear_modulus_pa=1e5,
            second_moment_m4=1.2e-8,
            linear_density_kg_m=0.1,
        ),
    ]
    chambers = [
        RodChamber(section=0, angle_rad=0.3, psi_m3=3e-6),
        RodChamber(section=0, angle_rad=2.5, psi_m3=2e-6),
        RodChamber(section=1, angle_rad=-1.2, psi_m3=4e-6),
        RodChamber(section=2, angle_rad=4.0, psi_m3=3.5e-6),
    ]
    R0 = Rotation.from_rotvec([0.3, -0.7, 0.4]).as_matrix()
    return RodSpec(
        sections=secs, chambers=chambers, base_position_m=(0.01, -0.02, 0.03), base_rotation=R0
    )


@pytest.mark.parametrize(
    ("spec_fn", "pressures"),
    [
        (fea1, [30e3]),
        (fea1, [200e3]),  # a curl of about 300 degrees
        (fea2, [55e3, 20e3]),
        (cbha, [150e3, 40e3, 0.0, 10e3, 0.0, 120e3]),
        (_three_section_3d_spec, [40e3, 25e3, 60e3, 80e3]),
    ],
)
def test_unloaded_sections_are_circular_arcs(spec_fn, pressures):
    spec = spec_fn()
    L = spec.length_m
    sol = solve_statics(spec, pressures, NO_LOADS, tol_m=1e-11 * L)
    assert sol.success, sol.message
    p_ref, R_ref = _multi_arc(spec, pressures, sol.s_m)
    assert np.abs(sol.p - p_ref).max() <= 1e-9 * L
    assert np.abs(sol.R - R_ref).max() <= 1e-9
    # curvature Psi P / ((E + P) I) of every section, and m = n = 0
    kinv_ref = []
    for k, sec in enumerate(spec.sections):
        Pk = sum(p for p, c in zip(pressures, spec.chambers, strict=True) if c.section == k)
        E = sec.youngs_modulus_pa + (Pk if sec.pressure_stiffening else 0.0)
        kinv_ref.append(E)
    for k in range(spec.n_sections):
        a, b = spec.section_breaks_m[k], spec.section_breaks_m[k + 1]
        inside = (sol.s_m > a) & (sol.s_m < b)
        M = sum(
            c.psi_m3 * p * np.array([np.sin(c.angle_rad), -np.cos(c.angle_rad), 0.0])
            for p, c in zip(pressures, spec.chambers, strict=True)
            if c.section == k
        )
        Ix, Iy = spec.sections[k].second_moment_m4
        u_ref = np.asarray(M) / np.array([kinv_ref[k] * Ix, kinv_ref[k] * Iy, 1.0])
        np.testing.assert_allclose(
            sol.u[inside],
            np.broadcast_to(u_ref, (inside.sum(), 3)),
            rtol=1e-12,
            atol=1e-12 * np.abs(u_ref).max(),
        )
    assert np.abs(sol.m).max() == 0.0
    assert np.abs(sol.n).max() == 0.0


def test_single_chamber_curvature_formula():
    """|u*| = Psi P / ((E + P) I) for fea-1 (the paper's Eqs. 2, 6, 9)."""
    spec = fea1()
    P = 42e3
    sol = solve_statics(spec, [P], NO_LOADS)
    kappa = 4.8e-6 * P / ((0.4e6 + P) * 1.6e-8)
    np.testing.assert_allclose(np.linalg.norm(sol.u, axis=1), kappa, rtol=1e-13)


@pytest.mark.parametrize("mu_angle", [0.5, 2.0, 4.5, 7.0])
def test_end_moment_gives_circular_arc(mu_angle):
    """A tip moment about a principal axis: arc of curvature M/EI (robots.md closed form)."""
    L, E = 0.25, 3e6
    Ix, Iy = 2e-9, 5e-9
    sec = RodSection(
        length_m=L,
        youngs_modulus_pa=E,
        shear_modulus_pa=1e6,
        second_moment_m4=(Ix, Iy),
        linear_density_kg_m=0.5,
    )
    R0 = Rotation.from_rotvec([0.2, 0.9, -0.4]).as_matrix()
    spec = RodSpec(sections=[sec], base_rotation=R0, base_position_m=(0.1, 0.2, 0.3))
    M = mu_angle * E * Iy / L  # about d2 (its bending stiffness E Iy)
    d1, d2, d3 = R0.T
    loads = Loads(gravity=(0, 0, 0), tip_moment=M * d2)
    sol = solve_statics(spec, [], loads, tol_m=1e-10 * L)
    assert sol.success, sol.message
    ref = circular_arc_tip(M, length_m=L, bending_stiffness_nm2=E * Iy)
    # a moment +M about d2 turns d3 towards +d1 (R' = R [u], u = (0, M/EI, 0))
    tip = sol.tip_position - spec.base_position_m
    assert tip @ d3 == pytest.approx(ref.x_m, abs=1e-9 * L)
    assert tip @ d1 == pytest.approx(ref.y_m, abs=1e-9 * L)
    assert abs(tip @ d2) <= 1e-12 * L
    np.testing.assert_allclose(sol.u[:, 1], M / (E * Iy), rtol=1e-10)
    np.testing.assert_allclose(sol.m, np.broadcast_to(M * d2, sol.m.shape), atol=1e-12 * M)


def _in_plane_loads():
    return Loads(gravity=FEA_G, tip_force=(0.3, -0.8, 0.0), tip_moment=(0.0, 0.0, 0.01))


@pytest.mark.parametrize("pressure", [0.0, 30e3, 55e3, 150e3])
def test_planar_robot_stays_planar(pressure):
    spec = fea1()
    sol = solve_statics(spec, [pressure], _in_plane_loads())
    assert sol.success, sol.message
    assert np.abs(sol.p[:, 2]).max() <= 1e-12 * spec.length_m
    # d1 = -z is the normal of the bending plane and stays so; d2, d3 turn in the plane
    np.testing.assert_allclose(
        sol.R[:, :, 0], np.broadcast_to(FEA_BASE[:, 0], (len(sol.s_m), 3)), atol=1e-12
    )
    assert np.abs(sol.u[:, 1:]).max() <= 1e-9 * np.abs(sol.u[:, 0]).max() + 1e-12
    assert np.abs(sol.n[:, 2]).max() == 0.0
    assert np.abs(sol.m[:, :2]).max() <= 1e-12 * np.abs(sol.m).max() + 1e-18


def test_cbha_first_chamber_bends_in_the_yz_plane():
    spec = cbha()
    sol = solve_statics(
        spec, [150e3, 0, 0, 0, 0, 0], Loads(gravity=CBHA_G, tip_force=(0, 0.5, -1.962))
    )
    assert sol.success
    assert np.abs(sol.p[:, 0]).max() <= 1e-12 * spec.length_m
    assert sol.tip_position[1] < 0  # away from the chamber, which sits at +d2 = +y


def test_mirror_symmetry_of_the_cbha_chambers():
    """Chambers at 210 and 330 deg are mirror images about the yz-plane (x -> -x)."""
    spec = cbha()
    loads = Loads(gravity=CBHA_G, tip_force=(0.0, 0.3, -1.962))
    a = solve_statics(spec, [10e3, 120e3, 30e3, 0.0, 60e3, 5e3], loads)
    b = solve_statics(spec, [10e3, 30e3, 120e3, 0.0, 5e3, 60e3], loads)
    assert a.success and b.success
    mirrored = a.p * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(b.p, mirrored, atol=1e-12 * spec.length_m)
    assert abs(a.tip_position[0]) > 1e-3  # the case is genuinely 3D


def test_rotating_the_whole_problem_rotates_the_solution():
    """Objectivity: rotate base frame and all load vectors by Q, the shape rotates by Q."""
    spec = _three_section_3d_spec()
    Q = Rotation.from_rotvec([1.1, -0.3, 0.5]).as_matrix()
    spec_q = RodSpec(
        sections=spec.sections,
        chambers=spec.chambers,
        base_position_m=Q @ spec.base_position_m,
        base_rotation=Q @ spec.base_rotation,
    )
    g, F, M = np.array([0.0, -9.81, 0.0]), np.array([0.1, 0.05, -0.2]), np.array([0.0, 0.01, 0.0])
    pl = PointLoad(0.09, force=(0.0, 0.2, 0.1), moment=(0.005, 0.0, 0.0))
    P = [40e3, 25e3, 60e3, 80e3]
    a = solve_statics(
        spec, P, Loads(gravity=g, tip_force=F, tip_moment=M, point_loads=[pl]), tol_m=1e-10
    )
    b = solve_statics(
        spec_q,
        P,
        Loads(
            gravity=Q @ g,
            tip_force=Q @ F,
            tip_moment=Q @ M,
            point_loads=[PointLoad(0.09, Q @ pl.force, Q @ pl.moment)],
        ),
        tol_m=1e-10,
    )
    assert a.success and b.success
    np.testing.assert_allclose(b.p, a.p @ Q.T, atol=1e-9)
    np.testing.assert_allclose(b.R, Q @ a.R, atol=1e-8)
    np.testing.assert_allclose(b.u, a.u, atol=1e-6 * np.abs(a.u).max())
