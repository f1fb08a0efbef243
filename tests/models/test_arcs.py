"""Closed-form circular-arc sections against planar geometry and numerical integration."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from softshape.models.arcs import arc_points, section_end_poses


def test_planar_arc_closed_form():
    # curvature about d1 turns d3 towards -d2 (docs/conventions.md)
    kappa, length = 12.0, 0.087
    pos, rots = section_end_poses(
        np.array([[kappa, 0.0, 0.0]]),
        np.array([length]),
        base_position_m=np.zeros(3),
        base_rotation=np.eye(3),
    )
    th = kappa * length
    np.testing.assert_allclose(
        pos[1], [0.0, -(1 - np.cos(th)) / kappa, np.sin(th) / kappa], atol=1e-15
    )
    np.testing.assert_allclose(rots[1][:, 2], [0.0, -np.sin(th), np.cos(th)], atol=1e-15)


def test_matches_ode_integration_3d():
    rng = np.random.default_rng(3)
    u = rng.normal(0, 10, (2, 3))
    lengths = np.array([0.17, 0.13])
    r0 = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    r0 *= np.sign(np.linalg.det(r0))
    p0 = rng.normal(size=3)
    s = np.linspace(0, 0.3, 31)
    p, r = arc_points(u, lengths, s, base_position_m=p0, base_rotation=r0)

    def rhs(t, y):
        k = 0 if t < 0.17 else 1
        rr = y[3:].reshape(3, 3)
        ux = np.array([[0, -u[k, 2], u[k, 1]], [u[k, 2], 0, -u[k, 0]], [-u[k, 1], u[k, 0], 0]])
        return np.concatenate([rr[:, 2], (rr @ ux).ravel()])

    y0 = np.concatenate([p0, r0.ravel()])
    sol1 = solve_ivp(rhs, (0, 0.17), y0, rtol=1e-12, atol=1e-13, dense_output=True)
    sol2 = solve_ivp(rhs, (0.17, 0.3), sol1.y[:, -1], rtol=1e-12, atol=1e-13, dense_output=True)
    for si, pi, ri in zip(s, p, r, strict=True):
        y = sol1.sol(si) if si <= 0.17 else sol2.sol(si)
        np.testing.assert_allclose(pi, y[:3], atol=1e-9)
        np.testing.assert_allclose(ri, y[3:].reshape(3, 3), atol=1e-8)


def test_straight_and_tiny_curvature_are_stable():
    for kappa in (0.0, 1e-9, 1e-4):
        pos, _ = section_end_poses(
            np.array([[kappa, 0.0, 0.0]]),
            np.array([0.1]),
            base_position_m=np.zeros(3),
            base_rotation=np.eye(3),
        )
        th = kappa * 0.1
        expected_y = -(0.1 * th / 2) if kappa else 0.0  # first order
        np.testing.assert_allclose(pos[1, 2], 0.1 * (1 - th**2 / 6), rtol=1e-12)
        np.testing.assert_allclose(pos[1, 1], expected_y, rtol=1e-6, atol=1e-18)


def test_section_end_poses_take_batch_axes():
    rng = np.random.default_rng(3)
    u = rng.normal(scale=20.0, size=(4, 2, 3, 3))  # a (4, 2) batch of 3-section robots
    u[0, 0, 1] = 0.0  # a straight section
    lengths = np.array([0.03, 0.05, 0.04])
    base_p = np.array([0.01, -0.02, 0.0])
    base_r = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    pos, rots = section_end_poses(u, lengths, base_position_m=base_p, base_rotation=base_r)
    assert pos.shape == (4, 2, 4, 3) and rots.shape == (4, 2, 4, 3, 3)
    for idx in np.ndindex(4, 2):
        p1, r1 = section_end_poses(u[idx], lengths, base_position_m=base_p, base_rotation=base_r)
        np.testing.assert_allclose(pos[idx], p1, rtol=0, atol=1e-15)
        np.testing.assert_allclose(rots[idx], r1, rtol=0, atol=1e-15)
        # and the end poses are those of arc_points at the section ends
        s = np.concatenate([[0.0], np.cumsum(lengths)])
        pa, ra = arc_points(u[idx], lengths, s, base_position_m=base_p, base_rotation=base_r)
        np.testing.assert_allclose(pa, p1, atol=1e-14)
        np.testing.assert_allclose(ra, r1, atol=1e-13)
