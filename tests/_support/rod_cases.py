"""Rods of the project written out from the physics spec's tables (for the rod tests).

Independent of the robot description files, so that the tests hold the solver against the
physics spec itself (``tests/mechanics/test_rod_cases.py`` checks both agree).
"""

from __future__ import annotations

import numpy as np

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
