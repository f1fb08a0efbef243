"""Inverse models: round trips on reachable targets, load compensation, unreachable targets.

Targets are rod-model shapes at seeded random pressures within the bounds (at least 100 per
robot), given as 400 points; the limits are the PH-EB issue's, for every target (not averages).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import softshape
from softshape.mechanics.loads import Loads
from softshape.models.checks import InputWarning
from softshape.models.pressures import BOUND_RTOL

NO_G = Loads(gravity=(0.0, 0.0, 0.0))
N_TARGETS = 100


def _loads(robot, case):
    if case == "free":
        return NO_G
    if robot.name == "cbha":
        return robot.loads(scenario="payload-200g")  # default gravity + 200 g at the tip
    return None  # default gravity


def _targets(robot, case, n=N_TARGETS, seed=2021):
    rng = np.random.default_rng(seed)
    lo, hi = robot.pressure_bounds_pa.T
    ld = _loads(robot, case)
    for _ in range(n):
        P = rng.uniform(lo, hi)
        yield P, robot.forward(P, loads=ld).points(400), ld


@pytest.fixture(autouse=True)
def _quiet_curve_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.curves.CurveWarning)
        yield


@pytest.mark.parametrize("name", ["fea-1", "fea-2", "cbha"])
@pytest.mark.parametrize("case", ["free", "loaded"])
def test_round_trip_ph_eb_and_optimal(name, case):
    r = softshape.load_robot(name)
    L = r.length_m
    sme_lim = 0.002 * L if case == "free" else 0.005 * L
    worst = {"ph-eb": [0.0, 0.0], "optimal": [0.0, 0.0]}
    for P, pts, ld in _targets(r, case):
        a = r.inverse(pts, loads=ld, method="ph-eb")
        assert a.success, a.message
        assert np.all(a.pressures_pa >= r.pressure_bounds_pa[:, 0])
        assert np.all(a.pressures_pa <= r.pressure_bounds_pa[:, 1])
        assert a.sme_m <= sme_lim, (P, a.sme_m / L)
        if case == "loaded":
            assert a.mte_m <= 0.005 * L, (P, a.mte_m / L)
        worst["ph-eb"] = np.maximum(worst["ph-eb"], [a.sme_m / L, a.mte_m / L])
        b = r.inverse(pts, loads=ld, method="optimal")
        assert b.success, b.message
        assert b.sme_m <= 0.0005 * L and b.mte_m <= 0.001 * L, (P, b.sme_m / L, b.mte_m / L)
        worst["optimal"] = np.maximum(worst["optimal"], [b.sme_m / L, b.mte_m / L])
    print(
        f"\n{name} {case}: worst SME, MTE [% L]:",
        {k: np.round(100 * np.asarray(v), 4).tolist() for k, v in worst.items()},
    )


@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_load_compensation_matters(name):
    """Solving loaded targets while ignoring the loads is measurably worse (paper's Table IV)."""
    r = softshape.load_robot(name)
    aware, ignored = [], []
    for _, pts, ld in _targets(r, "loaded", n=20, seed=5):
        a = r.inverse(pts, loads=ld)
        # pressures computed as if there were no loads, then applied to the loaded robot
        b = r.inverse(pts, loads=NO_G)
        shp = r.forward(b.pressures_pa, loads=ld)
        s = np.linspace(0, r.length_m, 400)
        ignored.append(np.mean(np.linalg.norm(shp.at(s) - pts, axis=1)))
        aware.append(a.sme_m)
    assert np.mean(ignored) > 3 * np.mean(aware)
    assert np.median(np.array(ignored) / np.array(aware)) > 3


def test_spline_target_is_used_as_the_fit():
    r = softshape.load_robot("fea-2")
    ph = r.forward([20e3, 45e3], loads=NO_G, model="ph-eb")
    res = r.inverse(ph.curve, loads=NO_G)
    assert res.target_fit is ph.curve
    np.testing.assert_allclose(res.pressures_pa, [20e3, 45e3], rtol=2e-3)
    res2 = r.inverse(ph, loads=NO_G)  # a Shape carrying a PH spline
    np.testing.assert_allclose(res2.pressures_pa, res.pressures_pa, rtol=1e-12)


def test_paper_coupling_needs_negative_p1_for_uniform_bending():
    """Eq. 41 as printed couples M1 + M2: a uniform bend needs P1 < 0, clipped to 0 here."""
    r = softshape.load_robot("fea-2")
    # uniform bend: both phalanges at the same curvature (same pressure, same stiffness)
    pts = r.forward([30e3, 30e3], loads=NO_G).points(400)
    own = r.inverse(pts, loads=NO_G, method="ph-eb")
    paper = r.inverse(pts, loads=NO_G, method="ph-eb-paper")
    np.testing.assert_allclose(own.pressures_pa, [30e3, 30e3], rtol=2e-3)
    assert paper.pressures_pa[0] == 0.0 and paper.saturated[0]
    assert not paper.success and paper.sme_m > 10 * own.sme_m


@pytest.mark.parametrize(
    ("name", "kpa"),
    [("fea-1", [80.0]), ("fea-2", [0.0, 90.0]), ("cbha", [300.0, 0, 0, 0, 0, 0])],
)
def test_unreachable_curvature_gives_bounded_answer(name, kpa):
    """A target bent beyond what the chambers can do: best bounded answer, success=False."""
    r = softshape.load_robot(name)
    spec = r.rod_spec()
    from softshape.mechanics.rod import solve_statics

    # the target is made by the rod model at pressures beyond the chambers' range
    tgt = solve_statics(spec, np.array(kpa) * 1e3, NO_G.resolved(r.gravity_m_s2))
    for method in ("ph-eb", "optimal"):
        res = r.inverse(tgt.points(400), loads=NO_G, method=method, tol_m=0.002 * r.length_m)
        assert not res.success and res.status in (1, 3), res.message
        assert np.all(np.isfinite(res.pressures_pa))
        assert np.all(res.pressures_pa >= 0)
        assert np.all(res.pressures_pa <= r.pressure_bounds_pa[:, 1])
        assert res.saturated.any()
        assert res.sme_m > 0.002 * r.length_m


def test_wrong_direction_for_one_sided_chamber():
    r = softshape.load_robot("fea-1")
    # mirror a reachable shape across the finger's axis: it bends the wrong way
    pts = r.forward([30e3], loads=NO_G).points(400) * np.array([1.0, -1.0, 1.0])
    res = r.inverse(pts, loads=NO_G)
    assert not res.success and res.status == 1
    assert res.pressures_pa[0] == 0.0


def test_target_length_rules():
    r = softshape.load_robot("fea-1")
    pts = r.forward([20e3], loads=NO_G).points(400)
    short = pts[:200]
    with pytest.raises(softshape.SoftshapeError, match="shorter than the robot"):
        r.inverse(short, loads=NO_G)
    res = r.inverse(short, loads=NO_G, allow_short=True)
    assert np.isfinite(res.sme_m)
    # a longer target is used up to the robot's length
    ext = np.vstack(
        [
            pts,
            pts[-1]
            + np.linspace(0, 0.05, 50)[1:, None]
            * (pts[-1] - pts[-2])
            / np.linalg.norm(pts[-1] - pts[-2]),
        ]
    )
    with pytest.warns(InputWarning, match=r"1\.57 times the robot's length .*first 87 mm"):
        res = r.inverse(ext, loads=NO_G)
    assert res.success and res.sme_m < 0.002 * r.length_m
    with pytest.raises(softshape.SoftshapeError, match="from the robot's base"):
        r.inverse(pts + np.array([0.0, 0.05, 0.0]), loads=NO_G)
    with pytest.raises(softshape.SoftshapeError, match="non-finite"):
        r.inverse(np.full((10, 3), np.nan), loads=NO_G)
    with pytest.raises(softshape.SoftshapeError, match="method"):
        r.inverse(pts, method="magic")


@pytest.mark.parametrize("name", ["fea-1", "fea-2", "cbha"])
@pytest.mark.parametrize("n_points", [20, 50, 400])
def test_rest_pose_under_gravity_is_reached(name, n_points):
    """The zero-pressure shape under the robot's own weight is reached at zero pressures.

    Without a tolerance on the bounds the PH-EB inverse asks a few Pa below zero for it (its
    own error, up to 7e-4 of the range for fea-1) and used to call the rest pose unreachable.
    """
    r = softshape.load_robot(name)
    pts = r.forward(np.zeros(r.n_chambers)).points(n_points)
    for evaluate in (True, False):
        res = r.inverse(pts, evaluate=evaluate)
        assert res.success and res.status == 0, res.message
        assert np.all(res.pressures_pa == 0.0)
    assert res.section_residuals_nm.max() < BOUND_RTOL * 4.8e-6 * 55e3  # moment of the tolerance


@pytest.mark.parametrize("name", ["fea-1", "fea-2"])
@pytest.mark.filterwarnings("ignore::softshape.models.checks.PressureUnitsWarning")  # 33 Pa
def test_slightly_beyond_the_bound_tolerance_is_unreachable(name):
    """A bend the other way by 5x the bound tolerance stays unreachable (no silent clipping)."""
    r = softshape.load_robot(name)
    span = r.pressure_bounds_pa[:, 1] - r.pressure_bounds_pa[:, 0]
    mirror = np.array([1.0, -1.0, 1.0])
    for factor, reached in ((0.3, True), (5.0, False)):
        pts = r.forward(factor * BOUND_RTOL * span, loads=NO_G).points(400) * mirror
        res = r.inverse(pts, loads=NO_G, evaluate=False)
        assert res.success is reached, (factor, res.message)
        assert np.all(res.pressures_pa == 0.0)


def test_target_in_millimetres_is_recognised():
    r = softshape.load_robot("fea-2")
    pts = r.forward([20e3, 20e3], loads=NO_G).points(50)
    with pytest.raises(softshape.SoftshapeError, match="looks like millimetres") as info:
        r.inverse(pts * 1e3, loads=NO_G)
    assert "metres (divide by 1000)" in str(info.value) and "120 mm" in str(info.value)
    # a base away from the origin: the mm target also starts far from it
    moved = dataclasses.replace(r, base_position_m=np.array([0.0, 0.0, 0.1]))
    pm = moved.forward([20e3, 20e3], loads=NO_G).points(50)
    with pytest.raises(softshape.SoftshapeError, match="looks like millimetres"):
        moved.inverse(pm * 1e3, loads=NO_G)
    # a target far away in metres that is no mm target keeps the base message
    with pytest.raises(softshape.SoftshapeError, match="from the robot's base"):
        r.inverse(pts + np.array([0.0, 50.0, 0.0]), loads=NO_G)


def test_target_cut_by_less_than_the_tolerance_is_silent():
    r = softshape.load_robot("fea-1")
    pts = r.forward([20e3], loads=NO_G).points(400)
    d = (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
    ext = np.vstack([pts, pts[-1] + 0.02 * r.length_m * d])  # 2 % too long
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        assert r.inverse(ext, loads=NO_G).success


#: fea-2 with one chamber off (kPa): without gravity that section is straight
ONE_CHAMBER_OFF_KPA = [(20, 0), (0.2, 0), (1, 0), (5, 0), (0, 0.5)]


@pytest.mark.parametrize("kpa", ONE_CHAMBER_OFF_KPA)
@pytest.mark.parametrize("gravity", [False, True])
def test_one_chamber_off_is_reached(kpa, gravity):
    """The fit of a straight section is a planar PH quintic barely longer than its chord, whose
    speed nearly vanishes somewhere (its tangent turns a full circle there); the section's mean
    curvature is still its net turning, about zero, so the chamber comes back off."""
    r = softshape.load_robot("fea-2")
    ld = None if gravity else NO_G
    P = np.array(kpa, dtype=float) * 1e3
    res = r.inverse(r.forward(P, loads=ld).points(400), loads=ld)
    assert res.success and res.status == 0, res.message
    np.testing.assert_allclose(res.pressures_pa, P, rtol=0, atol=10.0 if gravity else 1.0)
    assert res.sme_m < (2e-5 if gravity else 1e-6)
    if not gravity:
        off = int(np.flatnonzero(P == 0)[0])
        assert np.linalg.norm(res.section_curvatures[off]) < 1e-3  # 1/m (was 2 pi / 63 mm)
