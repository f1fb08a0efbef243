"""Internal moments of dead loads along a known shape: closed forms on a straight cantilever."""

from __future__ import annotations

import numpy as np

from softshape.mechanics.loads import PointLoad
from softshape.models.load_moments import internal_moments, section_mean

L = 0.3
S = np.linspace(0.0, L, 2001)
P = np.column_stack([S, np.zeros_like(S), np.zeros_like(S)])  # straight along +x


def test_self_weight_closed_form():
    mu, g = 0.6, np.array([0.0, 0.0, -9.81])
    m = internal_moments(
        S,
        P,
        mu_kg_m=np.full_like(S, mu),
        gravity_m_s2=g,
        tip_force_n=np.zeros(3),
        tip_moment_nm=np.zeros(3),
    )
    # weight of the part beyond s acts at its middle: arm (L - s)/2 along +x, force mu g (L - s)
    expected = np.cross(np.column_stack([(L - S) / 2, 0 * S, 0 * S]), (mu * (L - S))[:, None] * g)
    np.testing.assert_allclose(m, expected, atol=1e-12)


def test_tip_and_point_loads():
    f = np.array([0.0, 0.0, -1.962])
    pl = PointLoad(0.1, force=(0.0, 1.0, 0.0), moment=(0.0, 0.0, 0.5))
    m = internal_moments(
        S,
        P,
        mu_kg_m=np.zeros_like(S),
        gravity_m_s2=np.zeros(3),
        tip_force_n=f,
        tip_moment_nm=np.array([0.1, 0.0, 0.0]),
        point_loads=(pl,),
    )
    arm = np.column_stack([L - S, 0 * S, 0 * S])
    expected = np.cross(arm, f) + np.array([0.1, 0.0, 0.0])
    before = S < 0.1
    expected[before] += np.array([0.0, 0.0, 0.5]) + np.cross(
        np.column_stack([0.1 - S[before], 0 * S[before], 0 * S[before]]), [0.0, 1.0, 0.0]
    )
    np.testing.assert_allclose(m, expected, atol=1e-12)


def test_section_mean_of_linear_function():
    v = np.column_stack([S, 2 * S, np.ones_like(S)])
    np.testing.assert_allclose(section_mean(S, v, 0.0, 0.15), [0.075, 0.15, 1.0], rtol=1e-12)
