"""Reproduce the SoRoSim reference statics (an independent Cosserat code), every shape, every
station, within 0.1 % of the rod length."""

from __future__ import annotations

import numpy as np
import pytest

from softshape.io.sorosim import SOROSIM_RODS, load_sorosim_statics, sorosim_data_dir
from softshape.mechanics import Loads, PointLoad, RodSection, RodSpec, solve_statics

# the rod lies along +x of the file's frame, base at the origin: d3 = x, d1 = y, d2 = z
BASE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _spec(rod) -> RodSpec:
    sec = RodSection.solid_circle(
        length_m=rod.length_m,
        radius_m=rod.radius_m,
        youngs_modulus_pa=rod.youngs_modulus_pa,
        poisson_ratio=rod.poisson_ratio,
        density_kg_m3=rod.density_kg_m3,
    )
    return RodSpec(sections=[sec], base_rotation=BASE)


def _loads(case, L) -> Loads:
    return Loads(
        gravity=case.gravity_m_s2,
        tip_force=case.tip_force_n,
        tip_moment=case.tip_moment_nm,
        point_loads=[PointLoad(0.5 * L, force=case.mid_force_n, moment=case.mid_moment_nm)],
    )


def test_solid_circle_section_properties():
    rod = SOROSIM_RODS["TPURod"]
    sec = _spec(rod).sections[0]
    r = rod.radius_m
    assert sec.second_moment_m4 == pytest.approx((np.pi * r**4 / 4,) * 2)
    assert sec.linear_density_kg_m == pytest.approx(rod.density_kg_m3 * np.pi * r * r)
    assert sec.shear_modulus_pa == pytest.approx(
        rod.youngs_modulus_pa / (2 * (1 + rod.poisson_ratio))
    )
    np.testing.assert_allclose(BASE[:, 2], [1, 0, 0])
    assert np.linalg.det(BASE) == pytest.approx(1.0)


@pytest.mark.parametrize("rod_name", ["TPURod", "SpringSteelRod"])
def test_every_sorosim_shape_within_0p1_percent_of_length(rod_name):
    rod = SOROSIM_RODS[rod_name]
    cases = load_sorosim_statics(sorosim_data_dir() / rod.file)
    assert len(cases) == 100
    spec = _spec(rod)
    L = rod.length_m
    for case in cases:
        # the file's station arc lengths are (seg - 1 + frac) / 2 * L
        assert case.s_m[0] == 0.0 and case.s_m[-1] == pytest.approx(L)
        sol = solve_statics(spec, [], _loads(case, L))
        assert sol.success, f"shape {case.index}: {sol.message}"
        err = np.linalg.norm(sol.at(case.s_m) - case.positions_m, axis=1).max() / L
        assert err <= 1e-3, f"{rod_name} shape {case.index}: station error {err:.2e} L"
