"""Robot description files: built-ins match robots.md; malformed files give clear errors."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import softshape
from softshape import load_robot
from softshape.robots import RobotFileError, builtin_robot_names, robot_from_dict

GOOD = """
name = "tpu-rod"
description = "free text"

[base]
position_m = [0.0, 0.0, 0.0]
d1 = [0.0, 0.0, -1.0]
d3 = [1.0, 0.0, 0.0]
gravity_m_s2 = [0.0, -9.81, 0.0]

[[section]]
length_m = 0.4
youngs_modulus_pa = 70e6
poisson_ratio = 0.4
radius_m = 0.005
density_kg_m3 = 1200
pressure_stiffening = true

[[chamber]]
section = 1
angle_deg = 90
psi_m3 = 4.8e-6
max_pressure_pa = 55e3
"""


def write(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_builtin_names():
    assert builtin_robot_names() == ("fea-1", "fea-2", "cbha")


def test_fea1_matches_robots_md():
    r = load_robot("fea-1")
    assert r.n_sections == 1 and r.n_chambers == 1
    s = r.sections[0]
    assert s.length_m == 0.087
    assert s.youngs_modulus_pa == 0.4e6
    assert s.poisson_ratio == 0.45
    assert s.second_moment_m4 == (1.6e-8, 1.6e-8)
    assert s.linear_density_kg_m == 0.23
    c = r.chambers[0]
    assert c.psi_m3 == 4.8e-6 and math.isclose(c.angle_deg, 90.0)
    np.testing.assert_array_equal(r.pressure_bounds_pa, [[0.0, 55e3]])
    np.testing.assert_allclose(r.base_rotation[:, 0], [0, 0, -1])
    np.testing.assert_allclose(r.base_rotation[:, 1], [0, 1, 0])
    np.testing.assert_allclose(r.base_rotation[:, 2], [1, 0, 0])
    np.testing.assert_array_equal(r.gravity_m_s2, [0, -9.81, 0])
    assert r.is_planar
    np.testing.assert_allclose(r.bending_plane_normal, [0, 0, -1], atol=1e-15)


def test_fea2_matches_robots_md():
    r = load_robot("fea-2")
    np.testing.assert_allclose(r.section_lengths_m, [0.057, 0.063])
    assert [c.section for c in r.chambers] == [0, 1]
    assert math.isclose(r.length_m, 0.120)
    np.testing.assert_array_equal(r.pressure_bounds_pa, [[0, 55e3], [0, 55e3]])


def test_cbha_matches_robots_md():
    r = load_robot("cbha")
    np.testing.assert_allclose(r.section_lengths_m, [0.170, 0.130])
    assert [s.second_moment_m4 for s in r.sections] == [(8.0e-10, 8.0e-10), (5.0e-10, 5.0e-10)]
    assert [s.linear_density_kg_m for s in r.sections] == [0.60, 0.45]
    assert all(s.youngs_modulus_pa == 1.1e9 for s in r.sections)
    np.testing.assert_allclose([c.angle_deg for c in r.chambers], [90, 210, 330] * 2)
    assert [c.psi_m3 for c in r.chambers] == [3.6e-5] * 3 + [2.4e-5] * 3
    assert r.pressure_bounds_pa.shape == (6, 2)
    np.testing.assert_array_equal(r.pressure_bounds_pa[:, 1], 150e3)
    np.testing.assert_array_equal(r.base_rotation, np.eye(3))
    assert not r.is_planar
    loads = r.loads(scenario="payload-200g")
    np.testing.assert_allclose(loads.tip_force, [0, 0, -1.962], rtol=1e-12)


def test_robot_is_immutable():
    r = load_robot("cbha")
    with pytest.raises(AttributeError):
        r.name = "x"  # type: ignore[misc]
    with pytest.raises(ValueError):
        r.base_position_m[0] = 1.0


def test_chamber_moment_direction():
    # beta = 90 deg: moment about +d1, which turns d3 towards -d2 (bends away from the chamber)
    r = load_robot("fea-1")
    np.testing.assert_array_equal(r.chambers[0].moment_direction, [1.0, 0.0, 0.0])


def test_good_file_loads_with_radius_and_density(tmp_path):
    r = load_robot(write(tmp_path, GOOD))
    s = r.sections[0]
    assert math.isclose(s.second_moment_m4[0], math.pi * 0.005**4 / 4, rel_tol=1e-15)
    assert math.isclose(s.linear_density_kg_m, 1200 * math.pi * 0.005**2, rel_tol=1e-15)
    assert math.isclose(s.shear_modulus_pa, 70e6 / 2.8, rel_tol=1e-15)
    assert softshape.load_robot(write(tmp_path, GOOD)).name == "tpu-rod"


def test_psi_from_chamber_geometry(tmp_path):
    text = GOOD.replace("psi_m3 = 4.8e-6", "area_m2 = 2e-4\ncentroid_distance_m = 0.01")
    r = load_robot(write(tmp_path, text))
    assert math.isclose(r.chambers[0].psi_m3, 2e-6, rel_tol=1e-15)


# each case: (description, edit of GOOD, words the message must contain)
BAD = [
    (
        "missing key",
        lambda t: t.replace("length_m = 0.4\n", ""),
        ["section[1].length_m", "missing"],
    ),
    (
        "unknown key",
        lambda t: t.replace("poisson_ratio = 0.4", "poisson_ratio = 0.4\nlenght_m = 1"),
        ["section[1].lenght_m", "unknown key"],
    ),
    ("unknown top key", lambda t: "colour = 'red'\n" + t, ["colour", "unknown key"]),
    (
        "negative length",
        lambda t: t.replace("length_m = 0.4", "length_m = -0.4"),
        ["section[1].length_m", "-0.4", "m", "positive"],
    ),
    (
        "zero modulus",
        lambda t: t.replace("youngs_modulus_pa = 70e6", "youngs_modulus_pa = 0"),
        ["youngs_modulus_pa", "Pa", "positive"],
    ),
    (
        "poisson too large",
        lambda t: t.replace("poisson_ratio = 0.4", "poisson_ratio = 0.7"),
        ["poisson_ratio", "0.7", "(-1, 0.5]"],
    ),
    (
        "poisson -1",
        lambda t: t.replace("poisson_ratio = 0.4", "poisson_ratio = -1.0"),
        ["poisson_ratio", "(-1, 0.5]"],
    ),
    (
        "d1 not perpendicular",
        lambda t: t.replace("d1 = [0.0, 0.0, -1.0]", "d1 = [0.6, 0.0, -0.8]"),
        ["base", "perpendicular", "tolerance"],
    ),
    (
        "d1 not unit",
        lambda t: t.replace("d1 = [0.0, 0.0, -1.0]", "d1 = [0.0, 0.0, -2.0]"),
        ["base", "d1", "unit", "tolerance"],
    ),
    (
        "radius and second moment",
        lambda t: t.replace(
            "radius_m = 0.005", "radius_m = 0.005\nsecond_moment_m4 = [1e-8, 1e-8]"
        ),
        ["section[1]", "radius_m", "second_moment_m4"],
    ),
    (
        "chamber in missing section",
        lambda t: t.replace("section = 1", "section = 3"),
        ["chamber[1].section = 3", "1 section"],
    ),
    (
        "non-finite",
        lambda t: t.replace("youngs_modulus_pa = 70e6", "youngs_modulus_pa = nan"),
        ["youngs_modulus_pa", "finite"],
    ),
    (
        "infinite gravity",
        lambda t: t.replace("gravity_m_s2 = [0.0, -9.81, 0.0]", "gravity_m_s2 = [0.0, -inf, 0.0]"),
        ["gravity_m_s2", "finite"],
    ),
    (
        "negative pressure bound",
        lambda t: t.replace(
            "max_pressure_pa = 55e3", "max_pressure_pa = 55e3\nmin_pressure_pa = -1e3"
        ),
        ["chamber[1].min_pressure_pa", "-1000", "Pa", "non-negative"],
    ),
    (
        "max below min",
        lambda t: t.replace("max_pressure_pa = 55e3", "max_pressure_pa = 0"),
        ["max_pressure_pa", "min_pressure_pa"],
    ),
    ("no section", lambda t: t.split("[[section]]")[0], ["section", "missing"]),
    (
        "wrong vector length",
        lambda t: t.replace("position_m = [0.0, 0.0, 0.0]", "position_m = [0.0, 0.0]"),
        ["base.position_m"],
    ),
    ("psi missing", lambda t: t.replace("psi_m3 = 4.8e-6\n", ""), ["chamber[1]", "psi_m3"]),
    (
        "string for number",
        lambda t: t.replace("length_m = 0.4", 'length_m = "long"'),
        ["section[1].length_m", "long"],
    ),
    (
        "fractional section index",
        lambda t: t.replace("section = 1", "section = 1.5"),
        ["chamber[1].section"],
    ),
]


@pytest.mark.parametrize(("what", "edit", "words"), BAD, ids=[b[0] for b in BAD])
def test_malformed_files(tmp_path, what, edit, words):
    path = write(tmp_path, edit(GOOD), name="bad-robot.toml")
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    for w in words:
        assert w in msg, f"{what}: {w!r} not in message:\n{msg}"


def test_toml_syntax_error_names_file(tmp_path):
    path = write(tmp_path, "name = \n")
    with pytest.raises(RobotFileError, match="not valid TOML") as info:
        load_robot(path)
    assert str(path) in str(info.value)


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(RobotFileError, match="fea-1, fea-2, cbha"):
        load_robot("no-such-robot")
    with pytest.raises(RobotFileError, match="directory"):
        load_robot(tmp_path)


def test_robot_from_dict_round_trip_of_builtin():
    from importlib import resources

    raw = resources.files("softshape.robots").joinpath("data/cbha.toml").read_text()
    r = robot_from_dict(tomllib.loads(raw), source="x")
    b = load_robot("cbha")
    assert r.sections == b.sections and r.chambers == b.chambers
    np.testing.assert_array_equal(r.base_rotation, b.base_rotation)
    assert r.source == "x"


def test_check_pressures():
    r = load_robot("fea-2")
    np.testing.assert_array_equal(r.check_pressures([1e3, 2e3]), [1e3, 2e3])
    with pytest.raises(
        softshape.SoftshapeError, match=r"pressures_pa\[1\] = 60000 Pa .*P2.*\[0, 55\] kPa"
    ):
        r.check_pressures([0.0, 60e3])
    with pytest.raises(softshape.SoftshapeError, match="2 chamber"):
        r.check_pressures([0.0])
    with pytest.raises(softshape.SoftshapeError, match="non-finite"):
        r.check_pressures([np.nan, 0.0])
