"""The near-straight limit of G1 PH quintics (length / chord -> 1): shapes, curvature and the
mean curvature (turning) stay continuous with the straight segment."""

from __future__ import annotations

import numpy as np
import pytest

from softshape.curves import PHQuintic, PHSpline

pytestmark = pytest.mark.filterwarnings("ignore::softshape.curves.CurveWarning")

N_CASES = 40


def _frame(rng):
    """A random chord direction e1 and a unit normal e3 orthogonal to it."""
    e1 = rng.normal(size=3)
    e1 /= np.linalg.norm(e1)
    e3 = np.cross(e1, rng.normal(size=3))
    return e1, e3 / np.linalg.norm(e3)


def _turned(e1, e3, angle):
    """e1 turned by angle [rad] about e3."""
    return np.cos(angle) * e1 + np.sin(angle) * np.cross(e3, e1)


def _excess(rng, lo=-12.0):
    """length / chord - 1, log-uniform in [10**lo, 1e-3]."""
    return 10.0 ** rng.uniform(lo, -3.0)


@pytest.mark.parametrize("seed", range(2))
def test_planar_mean_curvature_is_the_net_turning_near_the_chord(seed):
    # planar members with (nearly) aligned tangents and length barely above the chord have a
    # near-cusp where the tangent turns a full circle within a vanishing arc length; the
    # section's turning (what the PH-EB inverse uses) is still the net turning of its tangent
    rng = np.random.default_rng(seed)
    for case in range(N_CASES):
        e1, e3 = _frame(rng)
        D = rng.uniform(0.01, 0.2)
        p0 = rng.normal(size=3) * 0.1
        aligned = case % 2 == 0
        eps = _excess(rng, -12.0 if aligned else -11.0)
        d0, d1 = (0.0, 0.0) if aligned else rng.uniform(-1e-3, 1e-3, size=2)
        q = PHQuintic.g1(
            p0, _turned(e1, e3, d0), p0 + D * e1, _turned(e1, e3, d1), D * (1 + eps),
            angles="planar", normal=e3,
        )  # fmt: skip
        turning = np.asarray(q.mean_curvature()) * float(q.length)
        np.testing.assert_allclose(turning, (d1 - d0) * e3, rtol=0, atol=1e-9)
        # the shape converges to the chord
        pts = q.points(65)
        off = (pts - p0) - np.outer((pts - p0) @ e1, e1)
        assert np.max(np.linalg.norm(off, axis=1)) <= 2.0 * D * (np.sqrt(eps) + 1e-3)


def test_planar_mean_curvature_is_continuous_into_the_straight_segment():
    rng = np.random.default_rng(5)
    e1, e3 = _frame(rng)
    D = 0.063
    values = []
    for eps in [0.0, 1e-13, 1e-12, 2e-12, 1e-11, 1e-9, 2.2e-9, 1e-7, 1e-5, 1e-3]:
        q = PHQuintic.g1(np.zeros(3), e1, D * e1, e1, D * (1 + eps), angles="planar", normal=e3)
        values.append(np.linalg.norm(q.mean_curvature()))
    assert max(values) <= 1e-9 / D


@pytest.mark.parametrize("seed", range(2))
def test_optimal_curvature_vanishes_with_the_excess_length(seed):
    # spatial members exist without near-cusps: the energy-optimal one's curvature is small
    # and continuous, O(sqrt(length / chord - 1)) / chord
    rng = np.random.default_rng(100 + seed)
    t = np.linspace(0.0, 1.0, 257)
    for _ in range(N_CASES // 4):
        e1, _e3 = _frame(rng)
        D = rng.uniform(0.01, 0.2)
        eps = _excess(rng)
        q = PHQuintic.g1(np.zeros(3), e1, D * e1, e1, D * (1 + eps))
        kmax = float(np.max(np.linalg.norm(q.curvature(t), axis=-1)))
        assert kmax * D <= 300.0 * np.sqrt(eps)
        assert float(np.linalg.norm(q.mean_curvature())) * D <= 100.0 * np.sqrt(eps)


def test_a_genuine_loop_keeps_its_full_turn():
    # a long planar member between aligned tangents that loops once: its speed never nearly
    # vanishes, so its turning is the exact integral, one full turn
    q = PHQuintic.g1(
        np.zeros(3), [1, 0, 0], [1.0, 0, 0], [1, 0, 0], 4.0, angles=(np.pi / 2, 3 * np.pi / 2)
    )
    t = np.linspace(0, 1, 1001)
    assert float(np.min(q.speed(t))) > 0.5 * float(q.length)
    turning = np.asarray(q.mean_curvature()) * float(q.length)
    np.testing.assert_allclose(np.linalg.norm(turning), 2 * np.pi, rtol=1e-12)


def test_spline_frames_agree_on_a_near_cusp_section():
    # world, start-frame and material means of a planar near-cusp section: all its net turning
    e1 = np.array([1.0, 0.0, 0.0])
    e3 = np.array([0.0, 0.0, 1.0])
    D = 0.063
    q = PHQuintic.g1(np.zeros(3), e1, D * e1, _turned(e1, e3, 1e-5), D * (1 + 2.2e-9),
                     angles="planar", normal=e3)  # fmt: skip
    assert q._near_cusp()
    s = PHSpline.from_quintics([q])
    for frame in ("world", "start", "material"):
        W = s.section_mean_curvatures(frame=frame, normal0=e3)[0]
        np.testing.assert_allclose(np.linalg.norm(W) * D, 1e-5, rtol=1e-6, err_msg=frame)
