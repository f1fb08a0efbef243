"""Robot.scaled: parameter factors, one home for plant mismatch and calibration."""

from __future__ import annotations

import numpy as np
import pytest

from softshape import SoftshapeError, load_robot


def test_scaled_multiplies_each_parameter_and_keeps_the_rest():
    r = load_robot("cbha")
    s = r.scaled(E=1.2, psi=[1.0, 0.5, 1.0, 1.0, 1.0, 2.0], I=0.9, mu=1.1)
    for a, b in zip(r.sections, s.sections, strict=True):
        assert b.youngs_modulus_pa == pytest.approx(1.2 * a.youngs_modulus_pa)
        assert b.shear_modulus_pa == pytest.approx(1.2 * a.shear_modulus_pa)
        np.testing.assert_allclose(b.second_moment_m4, 0.9 * np.asarray(a.second_moment_m4))
        assert b.linear_density_kg_m == pytest.approx(1.1 * a.linear_density_kg_m)
        assert b.length_m == a.length_m and b.poisson_ratio == a.poisson_ratio
    np.testing.assert_allclose(
        [c.psi_m3 for c in s.chambers],
        np.array([c.psi_m3 for c in r.chambers]) * [1.0, 0.5, 1.0, 1.0, 1.0, 2.0],
    )
    assert s.name == r.name and type(s) is type(r)
    assert r.scaled() is r
    assert r.scaled(E=2.0, name="stiff").name == "stiff"


def test_scaled_psi_and_inverse_I_give_the_same_unloaded_shape():
    # without loads the bending moment is Psi P and the stiffness (E + P) I: curvature goes
    # with Psi / I, so doubling Psi or halving I bends the rod alike, and more than before
    r = load_robot("fea-2")
    P, no = [30e3, 20e3], r.loads(gravity=False)
    a = r.scaled(psi=2.0).forward(P, loads=no)
    b = r.scaled(I=0.5).forward(P, loads=no)
    c = r.forward(P, loads=no)
    np.testing.assert_allclose(a.points(50), b.points(50), atol=1e-9)
    assert np.max(np.abs(a.points(50) - c.points(50))) > 1e-3


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"E": 0.0}, "E = 0.0"), ({"psi": [1.0, 2.0, 3.0]}, "psi"), ({"I": -1}, "I = -1")],
)
def test_scaled_rejects_bad_factors(kw, match):
    with pytest.raises(SoftshapeError, match=match):
        load_robot("fea-2").scaled(**kw)
