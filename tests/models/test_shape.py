"""softshape.models.Shape: the general forward result (stations, interpolation, Jacobians)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from softshape._validation import SoftshapeError
from softshape.mechanics import (
    Loads,
    RodChamber,
    RodSection,
    RodSpec,
    StationJacobians,
    solve_statics,
)
from softshape.models.shape import Shape

RADIUS = 0.05
LENGTH = 0.2  # more than half a turn of the circle


def _circle(s):
    """Circle of radius RADIUS in the xy-plane, tangent +x at the origin, bending towards +y.

    Frame: d3 tangent, d1 = -z (normal of the plane), d2 = d3 x d1... kept right-handed.
    """
    phi = s / RADIUS
    p = np.stack([RADIUS * np.sin(phi), RADIUS * (1 - np.cos(phi)), 0 * phi], axis=-1)
    d3 = np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=-1)
    d1 = np.broadcast_to([0.0, 0.0, -1.0], d3.shape)
    d2 = np.cross(d3, d1)
    R = np.stack([d1, d2, d3], axis=-1)
    # R' = R [u]: rotation about d1 = -z with rate -1/r... d3' = u2 d1 - u1 d2 = (1/r) n
    u = np.broadcast_to([-1.0 / RADIUS, 0.0, 0.0], d3.shape)
    return p, R, u


def _circle_shape(n_stations, with_u):
    s = np.linspace(0, LENGTH, n_stations)
    p, R, u = _circle(s)
    return Shape(s_m=s, p=p, R=R, u=u if with_u else None, model="circle")


def test_circle_helper_is_consistent():
    s = np.linspace(0, LENGTH, 7)
    p, R, u = _circle(s)
    np.testing.assert_allclose(np.linalg.det(R), 1.0)
    # p'' = u2 d1 - u1 d2 = curvature towards the centre
    centre = np.array([0.0, RADIUS, 0.0])
    pp = u[:, 1, None] * R[:, :, 0] - u[:, 0, None] * R[:, :, 1]
    np.testing.assert_allclose(pp, (centre - p) / RADIUS**2, atol=1e-12)


def _hermite_bound(h, with_u):
    """Interpolation error bounds on a circle (|p^(k)| = kappa^(k-1)): quintic Hermite
    h^6 max|p^(6)| / 46080, cubic h^4 max|p^(4)| / 384."""
    kappa = 1.0 / RADIUS
    return h**6 * kappa**5 / 46080 if with_u else h**4 * kappa**3 / 384


@pytest.mark.parametrize("with_u", [True, False])
def test_interpolation_of_a_circle(with_u):
    shp = _circle_shape(17, with_u)
    s = np.linspace(0, LENGTH, 333)
    p_ref, R_ref, _ = _circle(s)
    err = np.abs(shp.at(s) - p_ref).max()
    assert err <= 1.05 * _hermite_bound(LENGTH / 16, with_u)
    R = shp.frames(s)
    np.testing.assert_allclose(
        np.einsum("kji,kjl->kil", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    assert np.abs(R - R_ref).max() <= (1e-6 if with_u else 1e-3)
    np.testing.assert_allclose(shp.tangents(s), R[:, :, 2])


def test_points_are_uniform_in_arc_length_base_first():
    shp = _circle_shape(9, True)
    pts = shp.points(11)
    p_ref, _, _ = _circle(np.linspace(0, LENGTH, 11))
    np.testing.assert_allclose(pts, p_ref, atol=1.05 * _hermite_bound(LENGTH / 8, True))
    np.testing.assert_array_equal(pts[0], shp.p[0])
    np.testing.assert_array_equal(pts[-1], shp.tip_position)
    np.testing.assert_array_equal(shp.tip_rotation, shp.R[-1])
    assert shp.length_m == pytest.approx(LENGTH)


def test_validation_and_missing_data():
    s = np.linspace(0, 0.1, 4)
    p, R, _ = _circle(s)
    with pytest.raises(SoftshapeError, match=r"Shape\.s_m"):
        Shape(s_m=s[::-1], p=p, R=R)
    with pytest.raises(SoftshapeError, match=r"Shape\.p"):
        Shape(s_m=s, p=p[:, :2], R=R)
    with pytest.raises(SoftshapeError, match=r"Shape\.R"):
        Shape(s_m=s, p=p, R=R[:3])
    with pytest.raises(SoftshapeError, match="at least 2"):
        Shape(s_m=s[:1], p=p[:1], R=R[:1])
    with pytest.raises(TypeError):
        Shape(s, p, R)  # keyword-only
    shp = Shape(s_m=s, p=p, R=R)
    assert shp.success and not shp.has_internal_wrench and not shp.has_jacobian
    with pytest.raises(SoftshapeError, match="internal forces"):
        shp.internal_force()
    with pytest.raises(SoftshapeError, match="internal moments"):
        shp.internal_moment([0.05])
    with pytest.raises(SoftshapeError, match="Jacobian"):
        _ = shp.tip_jacobian
    with pytest.raises(SoftshapeError, match="within"):
        shp.frames([0.2])
    with pytest.raises(ValueError):
        shp.p[0, 0] = 1.0  # read-only
    assert "circle" not in repr(shp) and "Shape(" in repr(shp)


def _cbha_like():
    E = 1.1e9
    secs = [
        RodSection(
            length_m=ln,
            youngs_modulus_pa=E,
            shear_modulus_pa=E / 2.9,
            second_moment_m4=I,
            linear_density_kg_m=mu,
        )
        for ln, I, mu in ((0.17, 8e-10, 0.6), (0.13, 5e-10, 0.45))
    ]
    ch = [
        RodChamber(section=k, angle_rad=np.deg2rad(b), psi_m3=psi)
        for k, psi in ((0, 3.6e-5), (1, 2.4e-5))
        for b in (90, 210, 330)
    ]
    return RodSpec(
        sections=secs, chambers=ch, base_rotation=Rotation.from_rotvec([0.2, 0.1, 0.0]).as_matrix()
    )


def test_from_rod_solution_shares_the_data_and_the_interpolation():
    spec = _cbha_like()
    P = np.array([150e3, 30e3, 0.0, 0.0, 80e3, 10e3])
    loads = Loads(gravity=(0, 0, -9.81), tip_force=(0.1, 0.0, -1.962))
    sol = solve_statics(spec, P, loads, jacobian=True)
    shp = Shape.from_rod_solution(sol)
    assert shp.model == "rod" and shp.solution is sol
    assert np.shares_memory(shp.p, sol.p) and np.shares_memory(shp.m, sol.m)
    np.testing.assert_array_equal(shp.pressures_pa, P)
    assert (shp.success, shp.status, shp.nit, shp.nfev) == (
        sol.success,
        sol.status,
        sol.nit,
        sol.nfev,
    )
    assert shp.residual == sol.residual and shp.message == sol.message
    s = np.linspace(0, spec.length_m, 57)
    np.testing.assert_array_equal(shp.at(s), sol.at(s))
    np.testing.assert_array_equal(shp.frames(s), sol.frames(s))
    np.testing.assert_array_equal(shp.points(20), sol.points(20))
    np.testing.assert_array_equal(shp.tip_jacobian, sol.tip_jacobian)
    np.testing.assert_array_equal(shp.shape_jacobian(s), sol.shape_jacobian(s))
    np.testing.assert_array_equal(shp.internal_force(s), sol.internal_force(s))
    assert isinstance(shp.jacobians, StationJacobians)
    other = Shape.from_rod_solution(sol, pressures_pa=P * 0, model="rod-b")
    assert other.model == "rod-b" and not other.pressures_pa.any()
    with pytest.raises(SoftshapeError, match="RodSolution"):
        Shape.from_rod_solution(shp)


def test_rod_shape_interpolates_between_stations_to_solver_accuracy():
    """A default solve, read between its stations, matches a very fine solve."""
    spec = _cbha_like()
    P = np.array([150e3, 30e3, 0.0, 0.0, 80e3, 10e3])
    loads = Loads(gravity=(0, 0, -9.81), tip_force=(0.1, 0.0, -1.962))
    shp = Shape.from_rod_solution(solve_statics(spec, P, loads))
    fine = solve_statics(spec, P, loads, steps=3000, tol_m=1e-13)
    s = np.linspace(0, spec.length_m, 1001)
    L = spec.length_m
    assert np.abs(shp.at(s) - fine.at(s)).max() <= 1e-6 * L
    assert np.abs(shp.frames(s) - fine.frames(s)).max() <= 1e-6
    nmax = np.abs(fine.n).max()
    assert np.abs(shp.internal_force(s) - fine.internal_force(s)).max() <= 1e-12 * nmax
    mmax = np.abs(fine.m).max()
    assert np.abs(shp.internal_moment(s) - fine.internal_moment(s)).max() <= 1e-5 * mmax
    np.testing.assert_array_equal(shp.internal_force(), shp.n)
    np.testing.assert_array_equal(shp.internal_moment(), shp.m)


def test_shape_jacobian_is_the_derivative_of_at_between_stations():
    spec = _cbha_like()
    P = np.array([100e3, 30e3, 0.0, 0.0, 80e3, 10e3])
    loads = Loads(gravity=(0, 0, -9.81))
    kw = dict(steps=10, tol_m=1e-13)
    shp = Shape.from_rod_solution(solve_statics(spec, P, loads, jacobian=True, **kw))
    s = np.array([0.0123, 0.0951, 0.2222, 0.2999])  # between the stations of the grid
    J = shp.shape_jacobian(s)
    for j in (0, 4):
        e = np.zeros(6)
        e[j] = 10.0
        a = solve_statics(spec, P + e, loads, **kw).at(s)
        b = solve_statics(spec, P - e, loads, **kw).at(s)
        np.testing.assert_allclose(J[:, :, j], (a - b) / 20.0, atol=1e-6 * np.abs(J).max())
