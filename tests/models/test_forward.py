"""Forward models of the built-in robots: rod and PH-EB, against robots.md and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import softshape
from softshape.mechanics.loads import Loads

NO_G = Loads(gravity=(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("robot", "pressures_kpa", "loads", "tip_mm"),
    [
        ("fea-1", [30], "none", (46.29, -59.60, 0.0)),
        ("fea-1", [30], "default", (45.19, -60.21, 0.0)),
        ("fea-2", [30, 30], "none", (28.15, -86.38, 0.0)),
        ("cbha", [150, 0, 0, 0, 0, 0], "default", (0.0, -195.4, 203.5)),
        ("cbha", [150, 0, 0, 0, 0, 0], "payload", (0.0, -204.9, 189.6)),
    ],
)
@pytest.mark.parametrize("model", ["rod", "ph-eb"])
def test_robots_md_reference_tips(robot, pressures_kpa, loads, tip_mm, model):
    r = softshape.load_robot(robot)
    ld = r.loads(scenario="payload-200g") if loads == "payload" else None
    ld = NO_G if loads == "none" else ld
    shp = r.forward(np.array(pressures_kpa) * 1e3, loads=ld, model=model)
    assert shp.success
    # to the printed digits (robots.md rounds to 0.01 mm or 0.1 mm)
    digits = 0.1 if robot == "cbha" else 0.01
    np.testing.assert_allclose(shp.tip_position * 1e3, tip_mm, atol=digits / 2 + 1e-9)


@pytest.mark.parametrize("name", ["fea-1", "fea-2", "cbha"])
def test_ph_eb_interpolates_rod_section_ends_and_keeps_lengths(name):
    r = softshape.load_robot(name)
    rng = np.random.default_rng(11)
    for _ in range(5):
        P = rng.uniform(r.pressure_bounds_pa[:, 0], r.pressure_bounds_pa[:, 1])
        for loads in (NO_G, None):
            rod = r.forward(P, loads=loads)
            ph = r.forward(P, loads=loads, model="ph-eb")
            br = r.section_breaks_m
            np.testing.assert_allclose(ph.at(br), rod.at(br), atol=1e-9 * r.length_m)
            np.testing.assert_allclose(ph.curve.lengths, r.section_lengths_m, rtol=1e-12)
            assert ph.curve.control_points.shape == (r.n_sections, 6, 3)
            # the PH-EB shape is close to the rod shape everywhere (same tip poses, smooth)
            d = np.linalg.norm(ph.points(400) - rod.points(400), axis=1)
            assert d.mean() < 0.005 * r.length_m


def test_ph_eb_unloaded_is_closed_form_and_matches_arcs():
    r = softshape.load_robot("fea-1")
    P = [40e3]
    ph = r.forward(P, loads=NO_G, model="ph-eb")
    assert ph.nit == 0 and "closed form" in ph.message
    kappa = 4.8e-6 * 40e3 / ((0.4e6 + 40e3) * 1.6e-8)
    th = kappa * 0.087
    np.testing.assert_allclose(
        ph.tip_position, [np.sin(th) / kappa, -(1 - np.cos(th)) / kappa, 0.0], atol=1e-12
    )
    # a circular arc is reproduced closely, not exactly, by the best planar PH candidate:
    # the radius deviates by 3.1e-4 relative at this 136 degree bend
    s = np.linspace(0, 0.087, 200)
    pts = ph.at(s)
    centre = np.array([0.0, -1 / kappa, 0.0])
    np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), 1 / kappa, rtol=5e-4)


def test_planar_robot_stays_planar():
    r = softshape.load_robot("fea-2")
    shp = r.forward([10e3, 50e3], model="ph-eb")
    assert np.max(np.abs(shp.points(100)[:, 2])) < 1e-12


def test_forward_bad_input():
    r = softshape.load_robot("fea-2")
    with pytest.raises(softshape.SoftshapeError, match="model"):
        r.forward([0, 0], model="fem")
    with pytest.raises(softshape.SoftshapeError, match="55"):
        r.forward([0, 60e3])
    with pytest.raises(softshape.SoftshapeError, match="2 chamber"):
        r.forward([0.0])
    with pytest.raises(softshape.SoftshapeError, match="non-finite"):
        r.forward([np.inf, 0.0])
    with pytest.raises(softshape.SoftshapeError, match="Loads"):
        r.forward([0, 0], loads={"gravity": 0})


def test_rod_jacobian_through_forward():
    r = softshape.load_robot("cbha")
    P = np.array([60e3, 10e3, 5e3, 20e3, 1e3, 90e3])
    shp = r.forward(P, jacobian=True)
    J = shp.tip_jacobian[:3]
    h = 10.0
    for i in range(6):
        dp = np.zeros(6)
        dp[i] = h
        fd = (r.forward(P + dp).tip_position - r.forward(P - dp).tip_position) / (2 * h)
        np.testing.assert_allclose(J[:, i], fd, atol=1e-6 * np.abs(J).max())


def test_unloaded_3d_sections_use_the_optimal_member_in_closed_form():
    """Without loads the cbha's sections are exact arcs: the best planar candidate in each
    arc's plane (the closed-form branch of forward) is the energy-optimal PH quintic."""
    from softshape.curves import PHSpline
    from softshape.models.arcs import section_end_poses

    r = softshape.load_robot("cbha")
    rng = np.random.default_rng(4)
    for _ in range(30):
        P = rng.uniform(0, 150e3, 6)
        ph = r.forward(P, loads=NO_G, model="ph-eb")
        # the same closed-form section end poses, with the global energy minimisation
        _, ustar = r.rod_spec().section_stiffness(P)
        pos, rots = section_end_poses(
            ustar,
            r.section_lengths_m,
            base_position_m=r.base_position_m,
            base_rotation=r.base_rotation,
        )
        opt = PHSpline.g1_chain(pos, rots[:, :, 2], r.section_lengths_m, angles="optimal")
        np.testing.assert_allclose(ph.curve.control_points, opt.control_points, atol=1e-12)
        np.testing.assert_allclose(
            ph.curve.section_bending_energies(), opt.section_bending_energies(), rtol=1e-12
        )


@pytest.mark.parametrize(("name", "loaded"), [("cbha", True), ("cbha", False), ("fea-2", True)])
def test_ph_eb_shape_stations_are_the_curve_evaluated(name, loaded):
    # the compiled station builder against the spline's own (numpy) evaluation: at the global
    # parameters k + j / 8, arc length, point, unit tangent (d3) and curvature vector R u
    r = softshape.load_robot(name)
    lo, hi = r.pressure_bounds_pa.T
    P = lo + np.random.default_rng(5).uniform(0.2, 0.8, lo.shape) * (hi - lo)
    shape = r.forward(P, loads=None if loaded else NO_G, model="ph-eb")
    c = shape.curve
    t = (np.arange(c.n_sections)[:, None] + np.linspace(0.0, 1.0, 9)).reshape(-1)
    t[8::9] -= 1e-15  # a section's last station, evaluated on that section
    np.testing.assert_allclose(shape.s_m, c.arc_length(t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(shape.p, c.evaluate(t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(shape.R[:, :, 2], c.tangent(t), rtol=0, atol=1e-12)
    kb = np.einsum("nij,nj->ni", shape.R, shape.u)
    np.testing.assert_allclose(kb, c.curvature(t), rtol=1e-9, atol=1e-9)
    # frames stay orthonormal, start at the clamp and are continuous across the joints
    RRt = shape.R @ shape.R.transpose(0, 2, 1)
    np.testing.assert_allclose(RRt, np.broadcast_to(np.eye(3), RRt.shape), atol=1e-13)
    np.testing.assert_allclose(shape.R[0], r.base_rotation, atol=1e-15)
    np.testing.assert_allclose(shape.R[8:-1:9], shape.R[9::9], atol=1e-13)
