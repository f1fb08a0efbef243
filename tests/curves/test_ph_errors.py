"""Bad input: errors naming the quantity; warnings for near-degenerate lengths and loops."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from softshape._validation import SoftshapeError
from softshape.curves import CurveWarning, PHQuintic, PHSpline, fit_ph, optimal_angles

GOOD = dict(p0=[0.0, 0, 0], t0=[1.0, 1, 0], p1=[1.0, 0, 0], t1=[1.0, -1, 0], length=1.3)


def g1(**kw):
    d = dict(GOOD)
    angles = kw.pop("angles", "optimal")
    normal = kw.pop("normal", None)
    d.update(kw)
    return PHQuintic.g1(
        d["p0"], d["t0"], d["p1"], d["t1"], d["length"], angles=angles, normal=normal
    )


@pytest.mark.parametrize("name", ["p0", "t0", "p1", "t1"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nonfinite_vectors(name, bad):
    v = list(GOOD[name])
    v[1] = bad
    with pytest.raises(SoftshapeError, match=name):
        g1(**{name: v})
    with pytest.raises(SoftshapeError, match=name):  # batch path
        g1(**{name: [v, v]})


@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0, 0.0])
def test_bad_length(bad):
    with pytest.raises(SoftshapeError, match="length"):
        g1(length=bad)


def test_non_numeric_and_shapes():
    with pytest.raises(SoftshapeError, match="length"):
        g1(length="long")
    with pytest.raises(SoftshapeError, match="p0"):
        g1(p0=[0, 0])
    with pytest.raises(SoftshapeError, match="t1"):
        g1(t1=[[1, 0]])
    with pytest.raises(SoftshapeError, match="batch shapes"):
        g1(p1=[[1, 0, 0], [2, 0, 0]], length=[1.5, 2.5, 3.5])


def test_zero_tangent():
    with pytest.raises(SoftshapeError, match="t0"):
        g1(t0=[0, 0, 0])
    with pytest.raises(SoftshapeError, match="t1"):
        g1(t1=[0, 0, 0])


def test_coincident_points_short_and_equal_length():
    with pytest.raises(SoftshapeError, match="end points must differ"):
        g1(p1=[0, 0, 0])
    with pytest.raises(SoftshapeError, match=r"length = 0\.5 m is shorter than the chord"):
        g1(length=0.5)
    with pytest.raises(SoftshapeError, match="straight segment"):
        g1(length=1.0)
    c = g1(t0=[1, 0, 0], t1=[2, 0, 0], length=1.0 + 1e-13)
    assert np.all(np.isnan(c.angles))
    np.testing.assert_allclose(c.control_points[:, 0], np.arange(6) / 5, atol=1e-15)


def test_batch_error_names_index():
    with pytest.raises(SoftshapeError, match=r"batch index \(1,\)"):
        PHQuintic.g1(
            np.zeros((3, 3)),
            [1, 0, 0],
            [[1, 0, 0], [1, 0, 0], [2, 0, 0]],
            [1, 0, 0],
            [1.5, 0.5, 3.0],
        )


def test_angles_argument():
    with pytest.raises(SoftshapeError, match="angles"):
        g1(angles="best")
    with pytest.raises(SoftshapeError, match="angles"):
        g1(angles=(1.0, 2.0, 3.0))
    with pytest.raises(SoftshapeError, match="angles"):
        g1(angles=(1.0, np.nan))
    with pytest.raises(SoftshapeError, match="not planar"):
        g1(t1=[1, -1, 0.3], angles="planar")
    with pytest.raises(SoftshapeError, match="normal"):
        g1(normal=[2, 0, 0])
    with pytest.raises(SoftshapeError, match="phases"):
        PHQuintic.c1([0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], phases="max")
    with pytest.raises(SoftshapeError, match="d1"):
        PHQuintic.c1([0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0])
    with pytest.raises(SoftshapeError, match="grid"):
        optimal_angles(GOOD["p0"], GOOD["t0"], GOOD["p1"], GOOD["t1"], 1.3, grid=2)


def test_evaluation_arguments():
    c = g1()
    with pytest.raises(SoftshapeError, match=r"t in \["):
        c.evaluate([0.5, 1.5])
    with pytest.raises(SoftshapeError, match="t "):
        c.tangent(np.ones((2, 2)))
    with pytest.raises(SoftshapeError, match=r"s in \["):
        c.parameter_at(2.0)
    with pytest.raises(SoftshapeError, match="n = 1"):
        c.points(1)
    with pytest.raises(SoftshapeError, match="s0"):
        c.mean_curvature(0.5, 0.2)
    with pytest.raises(SoftshapeError, match="normal0"):
        c.frames(0.5, normal0=c.tangent(0.0))
    with pytest.raises(TypeError):
        c[0]
    with pytest.raises(TypeError):
        len(c)


def test_near_degenerate_length_warns():
    with pytest.warns(CurveWarning, match="near-degenerate"):
        c = g1(length=1.0 + 1e-7)
    assert float(c.length) == pytest.approx(1.0 + 1e-7, rel=1e-12)
    with pytest.warns(CurveWarning, match=r"1 of 2 curves"):
        PHQuintic.g1([0, 0, 0], [1, 1, 0], [1, 0, 0], [1, -1, 0], [1.0 + 1e-7, 1.3])
    # no warning for a comfortable length
    with warnings.catch_warnings():
        warnings.simplefilter("error", CurveWarning)
        g1(length=1.2)


def test_loop_warns():
    with pytest.warns(CurveWarning, match="loop"):
        g1(length=4.0, angles="planar")
    with pytest.warns(CurveWarning, match="loop"):
        PHQuintic.g1([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0], 5.0)


def test_spline_and_fit_arguments():
    P = [[0, 0, 0], [0, 0, 1], [0, 0.5, 1.8]]
    T = [[0, 0, 1], [0, 0, 1], [0, 1, 1]]
    with pytest.raises(SoftshapeError, match="positions"):
        PHSpline.g1_chain(P[:2], T, [1.0, 1.0])
    with pytest.raises(SoftshapeError, match="section 1"):
        PHSpline.g1_chain(P, T, [1.0, 0.5])
    s = PHSpline.g1_chain(P, T, [1.0 + 1e-3, 1.0])
    with pytest.raises(SoftshapeError, match="consecutive"):
        PHSpline.from_quintics([s.sections[1], s.sections[0]])
    with pytest.raises(SoftshapeError, match="points"):
        fit_ph(np.zeros((5, 2)), [1.0], base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    with pytest.raises(SoftshapeError, match="lengths"):
        fit_ph(np.ones((5, 3)), [-1.0], base_position=[0, 0, 0], base_tangent=[0, 0, 1])
    with pytest.raises(SoftshapeError, match="base_tangent"):
        fit_ph(np.ones((5, 3)), [1.0], base_position=[0, 0, 0], base_tangent=[0, 0, 0])
    with pytest.raises(SoftshapeError, match="arc_lengths"):
        fit_ph(
            np.ones((5, 3)),
            [1.0],
            base_position=[0, 0, 0],
            base_tangent=[0, 0, 1],
            arc_lengths=[0, 0.1, 0.2, 0.3, 2.0],
        )
