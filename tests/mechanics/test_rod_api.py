"""Loads, PointLoad, RodSection, RodChamber, RodSpec and solve_statics: inputs and results."""

from __future__ import annotations

import numpy as np
import pytest

import softshape.mechanics as mech
from _support.rod_cases import FEA_G, cbha, fea1, fea2
from softshape._validation import SoftshapeError
from softshape.mechanics import (
    Loads,
    PointLoad,
    RodChamber,
    RodSection,
    RodSolution,
    RodSpec,
    solve_statics,
)


def _section(**kw):
    args = dict(
        length_m=0.1,
        youngs_modulus_pa=1e6,
        shear_modulus_pa=3e5,
        second_moment_m4=1e-8,
        linear_density_kg_m=0.1,
    )
    args.update(kw)
    return RodSection(**args)


def test_public_names():
    for name in (
        "Loads",
        "PointLoad",
        "RodSection",
        "RodChamber",
        "RodSpec",
        "solve_statics",
        "RodSolution",
    ):
        assert hasattr(mech, name)


def test_loads_defaults_and_resolution():
    loads = Loads()
    assert loads.gravity is None and not loads.is_resolved
    np.testing.assert_array_equal(loads.tip_force, 0.0)
    r = loads.resolved((0, 0, -9.81))
    np.testing.assert_array_equal(r.gravity, [0, 0, -9.81])
    assert r.resolved((1, 2, 3)) is r  # an explicit gravity is kept
    none = Loads(gravity=(0, 0, 0))
    assert none.resolved((0, 0, -9.81)) is none
    assert Loads(gravity=(0, 0, 1), tip_force=(1, 2, 3)) == Loads(
        gravity=(0, 0, 1), tip_force=(1, 2, 3)
    )
    assert hash(Loads(point_loads=[PointLoad(0.1)])) == hash(Loads(point_loads=[PointLoad(0.1)]))
    assert Loads(point_loads=PointLoad(0.1, force=(1, 0, 0))).point_loads[0].force[0] == 1.0
    s = loads.scaled(2.0)
    assert s.gravity is None
    with pytest.raises(ValueError):
        loads.tip_force[0] = 1.0  # immutable


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(gravity=(0, 0)), "Loads.gravity"),
        (dict(tip_force=(0, np.nan, 0)), "Loads.tip_force"),
        (dict(tip_moment="x"), "Loads.tip_moment"),
        (dict(point_loads=[(0.1, (0, 0, 1))]), "PointLoad"),
        (dict(point_loads=3), "point_loads"),
    ],
)
def test_loads_validation(kwargs, match):
    with pytest.raises(SoftshapeError, match=match):
        Loads(**kwargs)


def test_point_load_validation():
    with pytest.raises(SoftshapeError, match=r"PointLoad\.s_m"):
        PointLoad(-0.1)
    with pytest.raises(SoftshapeError, match=r"PointLoad\.force"):
        PointLoad(0.1, force=(1, 2))
    pl = PointLoad(0.1, (1, 2, 3), moment=(0, 0, 1))
    assert pl.s_m == 0.1 and pl.force.tolist() == [1, 2, 3]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(length_m=0), "length_m"),
        (dict(youngs_modulus_pa=-1), "youngs_modulus_pa"),
        (dict(shear_modulus_pa=np.inf), "shear_modulus_pa"),
        (dict(second_moment_m4=(1e-8, -1)), "second_moment_m4"),
        (dict(second_moment_m4=(1e-8, 1e-8, 1e-8)), "second_moment_m4"),
        (dict(linear_density_kg_m=-0.1), "linear_density_kg_m"),
        (dict(pressure_stiffening="yes"), "pressure_stiffening"),
    ],
)
def test_section_validation(kwargs, match):
    with pytest.raises(SoftshapeError, match=match):
        _section(**kwargs)


def test_section_and_chamber_normalisation():
    s = _section(second_moment_m4=2e-8)
    assert s.second_moment_m4 == (2e-8, 2e-8)
    with pytest.raises(TypeError):
        RodSection(0.1, 1e6, 3e5, 1e-8, 0.1)  # keyword-only
    c = RodChamber(section=0, angle_rad=np.pi / 2, psi_m3=2e-6)
    np.testing.assert_allclose(c.moment_per_pa, [2e-6, 0, 0], atol=1e-20)
    with pytest.raises(SoftshapeError, match=r"RodChamber\.section"):
        RodChamber(section=-1, angle_rad=0, psi_m3=1e-6)
    with pytest.raises(SoftshapeError, match=r"RodChamber\.psi_m3"):
        RodChamber(section=0, angle_rad=0, psi_m3=-1e-6)


def test_spec_validation():
    with pytest.raises(SoftshapeError, match=r"RodSpec\.sections"):
        RodSpec(sections=[])
    with pytest.raises(SoftshapeError, match=r"chambers\[0\]\.section"):
        RodSpec(sections=[_section()], chambers=[RodChamber(section=1, angle_rad=0, psi_m3=0)])
    with pytest.raises(SoftshapeError, match="base_rotation"):
        RodSpec(sections=[_section()], base_rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(SoftshapeError, match="base_rotation"):
        RodSpec(sections=[_section()], base_rotation=np.eye(3) * 1.1)
    with pytest.raises(SoftshapeError, match="base_position_m"):
        RodSpec(sections=[_section()], base_position_m=(0, 0))
    spec = fea2()
    np.testing.assert_allclose(spec.section_breaks_m, [0, 0.057, 0.120])
    assert spec.n_sections == 2 and spec.n_chambers == 2


def test_solve_input_errors():
    spec = fea1()
    with pytest.raises(SoftshapeError, match=r"loads\.gravity is None"):
        solve_statics(spec, [1e3], Loads())
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        solve_statics(spec, [1e3, 2e3], Loads(gravity=FEA_G))
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        solve_statics(spec, [np.nan], Loads(gravity=FEA_G))
    with pytest.raises(SoftshapeError, match="E \\+ P"):
        solve_statics(spec, [-0.5e6], Loads(gravity=FEA_G))
    with pytest.raises(SoftshapeError, match="beyond the rod's length"):
        solve_statics(spec, [0.0], Loads(gravity=FEA_G, point_loads=[PointLoad(0.2)]))
    with pytest.raises(SoftshapeError, match="tol_m"):
        solve_statics(spec, [0.0], Loads(gravity=FEA_G), tol_m=0)
    with pytest.raises(SoftshapeError, match="backend"):
        solve_statics(spec, [0.0], Loads(gravity=FEA_G), backend="cuda")
    with pytest.raises(SoftshapeError, match="max_iter"):
        solve_statics(spec, [0.0], Loads(gravity=FEA_G), max_iter=-1)
    with pytest.raises(SoftshapeError, match="steps"):
        solve_statics(spec, [0.0], Loads(gravity=FEA_G), steps=0)
    # a solution of another rod is only a rough guess, never an error
    other = solve_statics(cbha(), np.zeros(6), Loads(gravity=(0, 0, -9.81)))
    sol = solve_statics(spec, [0.0], Loads(gravity=FEA_G), initial=other)
    ref = solve_statics(spec, [0.0], Loads(gravity=FEA_G))
    assert sol.success
    np.testing.assert_allclose(sol.p, ref.p, atol=1e-8)


def test_rod_without_chambers_takes_an_empty_pressure_vector():
    spec = RodSpec(sections=[_section()])
    sol = solve_statics(spec, [], Loads(gravity=(0, 0, -9.81)), jacobian=True)
    assert sol.success
    assert sol.tip_jacobian.shape == (6, 0)
    assert sol.shape_jacobian([0.05]).shape == (1, 3, 0)


def test_point_loads_at_the_ends_and_merged():
    spec = fea1()
    L = spec.length_m
    F = np.array([0.0, -0.3, 0.0])
    a = solve_statics(spec, [20e3], Loads(gravity=FEA_G, tip_force=F))
    b = solve_statics(spec, [20e3], Loads(gravity=FEA_G, point_loads=[PointLoad(L, force=F)]))
    np.testing.assert_allclose(a.p, b.p, atol=1e-15)
    c = solve_statics(
        spec,
        [20e3],
        Loads(gravity=FEA_G, tip_force=F, point_loads=[PointLoad(0.0, force=(5, 5, 5))]),
    )
    np.testing.assert_allclose(a.p, c.p, atol=1e-15)  # a load on the clamp does nothing
    d = solve_statics(
        spec,
        [20e3],
        Loads(
            gravity=FEA_G, point_loads=[PointLoad(0.04, force=F / 2), PointLoad(0.04, force=F / 2)]
        ),
    )
    e = solve_statics(spec, [20e3], Loads(gravity=FEA_G, point_loads=[PointLoad(0.04, force=F)]))
    np.testing.assert_allclose(d.p, e.p, atol=1e-15)


def test_solution_object():
    spec = cbha()
    sol = solve_statics(spec, [150e3, 0, 0, 0, 0, 0], Loads(gravity=(0, 0, -9.81)))
    assert isinstance(sol, RodSolution)
    N = len(sol.s_m)
    assert sol.p.shape == (N, 3) and sol.R.shape == (N, 3, 3) and sol.u.shape == (N, 3)
    assert sol.n.shape == (N, 3) and sol.m.shape == (N, 3)
    assert sol.s_m[0] == 0 and sol.s_m[-1] == pytest.approx(spec.length_m)
    assert np.all(np.diff(sol.s_m) >= 0)
    assert np.count_nonzero(np.diff(sol.s_m) == 0) == 1  # the section boundary, twice
    assert sol.status == 0 and sol.success and sol.nit >= 0 and sol.nfev >= 1
    assert sol.residual >= 0 and sol.error_estimate_m <= 1e-7
    np.testing.assert_array_equal(sol.tip_position, sol.p[-1])
    np.testing.assert_array_equal(sol.tip_rotation, sol.R[-1])
    np.testing.assert_array_equal(sol.base_moment, sol.m[0])
    assert sol.points(7).shape == (7, 3)
    assert sol.frames([0.1, 0.2]).shape == (2, 3, 3)
    assert sol.at(0.1).shape == (3,)
    with pytest.raises(SoftshapeError, match="jacobian=True"):
        sol.shape_jacobian([0.1])
    with pytest.raises(SoftshapeError, match="arc lengths within"):
        sol.at([0.5])
    with pytest.raises(SoftshapeError, match="n = "):
        sol.points(1)


def test_intrinsic_curvature_is_batched_and_matches_the_closed_form():
    spec = cbha()
    rng = np.random.default_rng(7)
    P = rng.uniform(0.0, 200e3, size=(2, 3, 6))
    u = mech.intrinsic_curvature(spec, P)
    assert u.shape == (2, 3, 2, 3)
    for idx in np.ndindex(2, 3):
        _, ustar = spec.section_stiffness(P[idx])
        np.testing.assert_allclose(u[idx], ustar, rtol=1e-14)
    np.testing.assert_allclose(spec.intrinsic_curvature(P), u, rtol=0)
    K, ustar = spec.section_stiffness(P)
    assert K.shape == ustar.shape == (2, 3, 2, 3)
    # one chamber of section 0 at 90 deg: u = Psi P / ((E + P) I) about d1 (stiffening on)
    one = np.zeros(6)
    one[0] = 150e3
    sec = spec.sections[0]
    kappa = 3.6e-5 * 150e3 / ((sec.youngs_modulus_pa + 150e3) * sec.second_moment_m4[0])
    np.testing.assert_allclose(
        mech.intrinsic_curvature(spec, one), [[kappa, 0.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-15
    )
    with pytest.raises(SoftshapeError, match=r"expected \(\.\.\., 6\)"):
        mech.intrinsic_curvature(spec, np.zeros((4, 5)))
    with pytest.raises(SoftshapeError, match="non-finite"):
        mech.intrinsic_curvature(spec, np.full((2, 6), np.nan))
    with pytest.raises(SoftshapeError, match="RodSpec"):
        mech.intrinsic_curvature("cbha", one)
    soft = fea1()
    bad = np.array([[0.0], [-0.5e6]])
    with pytest.raises(SoftshapeError, match=r"E \+ P.*batch index \(1,\)"):
        mech.intrinsic_curvature(soft, bad)
