"""Rods of the project built from ``shared/notes/robots.md`` (also imported by the other rod tests).

The specs are written out here from robots.md's tables, independently of the robot description
files, so that the tests hold the solver against the physics spec itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from softshape.mechanics import Loads, RodChamber, RodSection, RodSpec

FEA_E = 0.4e6
FEA_NU = 0.45
FEA_BASE = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).T  # d1, d2, d3
FEA_G = (0.0, -9.81, 0.0)
CBHA_G = (0.0, 0.0, -9.81)


def fea_spec(lengths_m: tuple[float, ...]) -> RodSpec:
    """fea-1 (one section) or fea-2 (two sections): one chamber per section at 90 deg."""
    secs = [
        RodSection(
            length_m=ln,
            youngs_modulus_pa=FEA_E,
            shear_modulus_pa=FEA_E / (2 * (1 + FEA_NU)),
            second_moment_m4=1.6e-8,
            linear_density_kg_m=0.23,
        )
        for ln in lengths_m
    ]
    chambers = [RodChamber(section=k, angle_rad=np.pi / 2, psi_m3=4.8e-6) for k in range(len(secs))]
    return RodSpec(sections=secs, chambers=chambers, base_rotation=FEA_BASE)


def fea1() -> RodSpec:
    return fea_spec((0.087,))


def fea2() -> RodSpec:
    return fea_spec((0.057, 0.063))


def cbha() -> RodSpec:
    """cbha: 170 + 130 mm, three bellows per section at 90, 210, 330 deg, d3 = +z."""
    E, nu = 1.1e9, 0.45
    secs = [
        RodSection(
            length_m=ln,
            youngs_modulus_pa=E,
            shear_modulus_pa=E / (2 * (1 + nu)),
            second_moment_m4=(I, I),
            linear_density_kg_m=mu,
        )
        for ln, I, mu in ((0.170, 8.0e-10, 0.60), (0.130, 5.0e-10, 0.45))
    ]
    chambers = [
        RodChamber(section=k, angle_rad=np.deg2rad(beta), psi_m3=psi)
        for k, psi in ((0, 3.6e-5), (1, 2.4e-5))
        for beta in (90.0, 210.0, 330.0)
    ]
    return RodSpec(sections=secs, chambers=chambers)


def cbha_payload_loads() -> Loads:
    return Loads(gravity=CBHA_G, tip_force=(0.0, 0.0, -0.2 * 9.81))


def unit_rod(*, length_m: float = 1.0, bending_stiffness: float = 1.0) -> RodSpec:
    """A weightless round rod of bending stiffness EI along +z (for the elastica checks)."""
    sec = RodSection(
        length_m=length_m,
        youngs_modulus_pa=bending_stiffness,
        shear_modulus_pa=bending_stiffness / 2.6,
        second_moment_m4=1.0,
        linear_density_kg_m=0.0,
    )
    return RodSpec(sections=[sec])


# -- the builders themselves --------------------------------------------------------------------
def test_builders_match_robots_md_tables():
    f2 = fea2()
    assert f2.length_m == pytest.approx(0.120)
    assert f2.n_chambers == 2
    c = cbha()
    assert c.length_m == pytest.approx(0.300)
    assert [ch.section for ch in c.chambers] == [0, 0, 0, 1, 1, 1]
    # the chamber at 90 deg bends away from itself: moment direction (1, 0, 0)
    np.testing.assert_allclose(c.chambers[0].moment_per_pa, [3.6e-5, 0.0, 0.0], atol=1e-20)
    np.testing.assert_allclose(FEA_BASE[:, 2], [1.0, 0.0, 0.0])
    assert np.linalg.det(FEA_BASE) == pytest.approx(1.0)


def test_builders_agree_with_the_robot_files_when_available():
    robots = pytest.importorskip("softshape.models.robot")
    if not hasattr(robots, "load_robot"):
        pytest.skip("softshape.robots.load_robot not available yet")
    for name, mine in (("fea-1", fea1()), ("fea-2", fea2()), ("cbha", cbha())):
        try:
            theirs = robots.load_robot(name).rod_spec()
        except Exception as exc:  # pragma: no cover - depends on the lead's files
            pytest.skip(f"load_robot({name!r}) not usable: {exc}")
        assert theirs.sections == mine.sections
        assert len(theirs.chambers) == len(mine.chambers)
        for a, b in zip(theirs.chambers, mine.chambers, strict=True):
            assert a.section == b.section
            assert a.angle_rad == pytest.approx(b.angle_rad, abs=1e-12)
            assert a.psi_m3 == pytest.approx(b.psi_m3)
        np.testing.assert_allclose(theirs.base_rotation, mine.base_rotation, atol=1e-12)
        np.testing.assert_allclose(theirs.base_position_m, mine.base_position_m, atol=1e-15)
