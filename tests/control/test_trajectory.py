"""Trajectories: CSV format, interpolation (closed forms), the demonstration trajectory."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softshape import load_robot
from softshape._validation import SoftshapeError
from softshape.control.controller import Controller
from softshape.control.drivers import NullDriver
from softshape.control.trajectory import (
    Trajectory,
    TrajectoryFileError,
    bezier_points,
    demo_pressures,
    demo_trajectory,
    resample_uniform,
)
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))


def arc(kappa: float, L: float, n: int = 200) -> np.ndarray:
    """Planar circular arc from the origin along +x, bending towards -y, length L."""
    s = np.linspace(0.0, L, n)
    if kappa == 0.0:
        return np.c_[s, 0 * s, 0 * s]
    return np.c_[np.sin(kappa * s) / kappa, -(1 - np.cos(kappa * s)) / kappa, 0 * s]


def polyline_length(p: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


# ------------------------------------------------------------------------------ geometry


def test_resample_uniform_spacing_and_ends():
    p = arc(15.0, 0.1, 37)
    q = resample_uniform(p, 51)
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    np.testing.assert_allclose(seg, seg.mean(), rtol=1e-3)
    np.testing.assert_allclose(q[0], p[0])
    np.testing.assert_allclose(q[-1], p[-1], atol=1e-15)
    assert np.all(np.isnan(resample_uniform(np.array([[0, 0, 0], [np.nan, 0, 0]]), 5)))


def test_bezier_points_of_a_straight_polygon_are_on_the_line():
    # control points equally spaced on a line: the quintic Bezier is the line, uniform
    cp = np.zeros((2, 6, 3))
    cp[0, :, 0] = np.linspace(0.0, 0.05, 6)
    cp[1, :, 0] = np.linspace(0.05, 0.12, 6)
    pts = bezier_points(cp, 11)
    assert pts.shape == (21, 3)
    np.testing.assert_allclose(pts[:, 1:], 0.0)
    np.testing.assert_allclose(pts[:11, 0], np.linspace(0, 0.05, 11), atol=1e-15)
    np.testing.assert_allclose(pts[10:, 0], np.linspace(0.05, 0.12, 11), atol=1e-15)


# ------------------------------------------------------------------------------ interpolation


def test_keyframes_are_returned_exactly_and_held_outside():
    a, b = arc(0.0, 0.12), arc(20.0, 0.12)
    tr = Trajectory.from_points([1.0, 3.0], [a, b])
    np.testing.assert_allclose(tr.points_at(1.0), tr.points_m[0])
    np.testing.assert_allclose(tr.points_at(3.0), tr.points_m[1])
    np.testing.assert_allclose(tr.points_at(-5.0), tr.points_m[0])
    np.testing.assert_allclose(tr.points_at(99.0), tr.points_m[1])


def test_linear_interpolation_is_pointwise():
    a, b = arc(5.0, 0.12), arc(25.0, 0.12)
    tr = Trajectory.from_points([0.0, 2.0], [a, b], interpolation="linear")
    np.testing.assert_allclose(
        tr.points_at(0.5), 0.75 * tr.points_m[0] + 0.25 * tr.points_m[1], atol=1e-15
    )


@pytest.mark.parametrize("f", [0.25, 0.5, 0.9])
def test_tangent_interpolation_of_two_arcs_is_the_arc_of_blended_curvature(f):
    # planar: the tangent angle kappa s is interpolated linearly, so the blend of two arcs
    # (here up to 150 degrees of bending) is the arc of curvature (1 - f) k0 + f k1
    k0, k1, L = 4.0, 22.0, 0.12
    tr = Trajectory.from_points([0.0, 1.0], [arc(k0, L, 2001), arc(k1, L, 2001)], n_points=301)
    got = tr.points_at(f)
    want = resample_uniform(arc((1 - f) * k0 + f * k1, L, 2001), 301)
    np.testing.assert_allclose(got, want, atol=1e-6 * L)
    # it keeps the (polyline) length of the keyframes, unlike the pointwise blend, which cuts
    # the corner
    l0, l1 = polyline_length(tr.points_m[0]), polyline_length(tr.points_m[1])
    assert polyline_length(got) == pytest.approx((1 - f) * l0 + f * l1, rel=1e-12)
    lin = Trajectory.from_points([0.0, 1.0], [arc(0.0, L), arc(26.0, L)], interpolation="linear")
    assert polyline_length(lin.points_at(0.5)) < 0.95 * L


def test_same_time_keyframes_make_a_jump():
    a, b, c = arc(0.0, 0.1), arc(10.0, 0.1), arc(20.0, 0.1)
    tr = Trajectory.from_points([0.0, 1.0, 1.0, 2.0], [a, b, c, c])
    np.testing.assert_allclose(tr.points_at(1.0), tr.points_m[2])
    assert np.linalg.norm(tr.points_at(1.0 - 1e-9) - tr.points_m[1]) < 1e-8


def test_non_finite_keyframes_are_kept_and_flagged():
    a = arc(0.0, 0.1)
    bad = a.copy()
    bad[5, 1] = np.nan
    tr = Trajectory.from_points([0.0, 1.0, 2.0], [a, bad, a])
    assert tr.valid.tolist() == [True, False, True]
    assert np.all(np.isnan(tr.points_at(0.5)))


def test_bad_times_are_refused():
    a = arc(0.0, 0.1)
    with pytest.raises(SoftshapeError, match="non-decreasing"):
        Trajectory.from_points([1.0, 0.0], [a, a])
    with pytest.raises(SoftshapeError, match="finite"):
        Trajectory.from_points([0.0, np.inf], [a, a])
    with pytest.raises(SoftshapeError, match="2 keyframe"):
        Trajectory.from_points([0.0], [a, a])


# ------------------------------------------------------------------------------ files


@pytest.mark.parametrize("unit", ["mm", "m"])
def test_points_csv_round_trip(tmp_path, unit):
    tr = Trajectory.from_points([0.0, 0.5, 2.0], [arc(0.0, 0.12), arc(8.0, 0.12), arc(16, 0.12)])
    path = tr.write_csv(tmp_path / "t.csv", unit=unit, n_points=tr.n_points)
    head = path.read_text().splitlines()[1].split(",")
    assert head[0] == "time_s" and head[1] == f"p1_x_{unit}" and len(head) == 1 + 3 * tr.n_points
    back = Trajectory.read_csv(path, n_points=tr.n_points)
    np.testing.assert_array_equal(back.times_s, tr.times_s)
    np.testing.assert_allclose(back.points_m, tr.points_m, atol=1e-9)


def test_control_points_csv_round_trip(tmp_path):
    robot = load_robot("fea-2")
    shapes = [robot.forward(p, loads=NO_LOAD, model="ph-eb") for p in ([0, 0], [20e3, 30e3])]
    cp = np.stack([s.control_points for s in shapes])
    tr = Trajectory.from_control_points([0.0, 1.5], cp)
    path = tr.write_csv(tmp_path / "c.csv", unit="mm")
    text = path.read_text()
    assert "s1_c0_x_mm" in text and "s2_c5_z_mm" in text
    back = Trajectory.read_csv(path)
    np.testing.assert_allclose(back.control_points_m, cp, atol=1e-12)
    # the keyframes are the Bezier curves of the control points: the PH-EB shapes
    for k, shp in enumerate(shapes):
        ref = shp.points(back.n_points)
        assert np.max(np.linalg.norm(back.points_m[k] - ref, axis=1)) < 1e-4


def test_control_points_must_join():
    cp = np.zeros((1, 2, 6, 3))
    cp[0, 0, :, 0] = np.linspace(0, 0.05, 6)
    cp[0, 1, :, 0] = np.linspace(0.06, 0.12, 6)  # 10 mm gap
    with pytest.raises(SoftshapeError, match="section 2 starts 10 mm"):
        Trajectory.from_control_points([0.0], cp)


def _write(tmp_path, text: str):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("p1_x_mm,p1_y_mm\n", r"trajectory file .*bad.csv, line 1: no 'time_s' column"),
        ("time_s,p1_x_mm,p1_y_mm,p1_z_mm,q_mm\n0,0,0,0,0\n", "column 5: unknown column 'q_mm'"),
        (
            "time_s,p1_x_mm,p1_y_mm,p1_z_mm,s1_c0_x_mm\n0,0,0,0,0\n",
            "mixes control-point and point",
        ),
        ("time_s,p1_x_mm,p1_y_mm,p1_z_mm,p2_x_mm,p2_y_mm\n", "missing column p2_z"),
        (
            "time_s,p1_x_mm,p1_y_mm,p1_z_mm,p2_x_mm,p2_y_mm,p2_z_mm\n0,0,0,0,1,0,0\n0.5,0,zero,0,1,0,0\n",
            "line 3, column 3 \\(p1_y_mm\\): 'zero' is not a number",
        ),
        (
            "time_s,p1_x_mm,p1_y_mm,p1_z_mm,p2_x_mm,p2_y_mm,p2_z_mm\n1,0,0,0,1,0,0\n0.5,0,0,0,1,0,0\n",
            "line 3: time_s = 0.5 s is before the previous keyframe",
        ),
        (
            "time_s,p1_x_mm,p1_y_mm,p1_z_mm,p2_x_mm,p2_y_mm,p2_z_mm\n0,0,0,0,1,0\n",
            "line 2: 6 cells, the header has 7",
        ),
        ("# only a comment\n", "trajectory file .*: empty file \\(expected a header row"),
    ],
)
def test_csv_errors_name_line_and_column(tmp_path, text, match):
    with pytest.raises(TrajectoryFileError, match=match):
        Trajectory.read_csv(_write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(TrajectoryFileError, match=r"trajectory file .*nope.csv: file not found"):
        Trajectory.read_csv(tmp_path / "nope.csv")


def test_comments_and_mixed_units(tmp_path):
    p = _write(
        tmp_path,
        "# a comment\n"
        "time_s,p1_x_m,p1_y_mm,p1_z_mm,p2_x_mm,p2_y_m,p2_z_mm\n"
        "0.0,0.0,0,0,120,0.0,0\n",
    )
    tr = Trajectory.read_csv(p, n_points=3)
    np.testing.assert_allclose(tr.points_m[0], [[0, 0, 0], [0.06, 0, 0], [0.12, 0, 0]])


# ------------------------------------------------------------------------------ demonstration


@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_demo_keyframes_are_rod_shapes_within_bounds(name):
    robot = load_robot(name)
    P = demo_pressures(robot)
    bounds = robot.pressure_bounds_pa
    assert np.all(P >= bounds[:, 0]) and np.all(P <= 0.6 * bounds[:, 1] + 1e-9)
    tr = demo_trajectory(robot, loads=NO_LOAD)
    assert tr.end_s == pytest.approx(10.0)
    assert np.all(tr.valid)
    # keyframe 1 (t = 1 s) is the rod shape under the first pose's pressures
    ref = robot.forward(P[1], loads=NO_LOAD, model="rod").points(tr.n_points)
    k = int(np.flatnonzero(tr.times_s == 1.0)[0])
    np.testing.assert_allclose(tr.points_m[k], ref, atol=2e-6 * robot.length_m)
    # poses differ from one another (the demonstration moves)
    tips = tr.points_m[:, -1]
    assert np.max(np.linalg.norm(tips - tips[0], axis=1)) > 0.1 * robot.length_m
    assert math.isclose(polyline_length(tr.points_at(1.5)), robot.length_m, rel_tol=1e-3)


@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_demo_is_reachable_under_gravity_without_holds(name):
    # the rest pose sits inside the bounds: under gravity the feed-forward of every node is
    # valid (at zero pressure the fea-2's distal section needs -0.7 Pa by the model: held)
    robot = load_robot(name)
    P = demo_pressures(robot)
    bounds = robot.pressure_bounds_pa
    assert np.all(P[0] > bounds[:, 0]) and np.all(P[0] < 0.05 * bounds[:, 1])
    ctl = Controller(robot, NullDriver(robot.n_chambers, max_pressure_pa=bounds[:, 1]))
    assert np.any(ctl.loads.gravity != 0.0)  # the default: the robot's own weight
    plan = ctl.plan(demo_trajectory(robot, loads=ctl.loads))
    assert plan.n_invalid == 0, plan.messages
    assert np.all(plan.valid)
