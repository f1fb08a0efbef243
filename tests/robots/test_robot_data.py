"""Robots as data: file <-> dict <-> description both ways, the one resolution rule, the rod
spec built once, the sections' reach."""

from __future__ import annotations

import subprocess
import sys
import threading
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import softshape
from softshape import SoftshapeError
from softshape.robots import (
    RobotDescription,
    RobotFileError,
    builtin_robot_names,
    dumps_toml,
    load_robot_description,
    read_robot_text,
    robot_data,
    robot_from_dict,
    robot_to_dict,
    scaled_robot_data,
    write_robot_file,
)
from softshape.robots.robot import _cached_once

TUBE = (Path(__file__).resolve().parents[1] / "data" / "robots" / "tube.toml").read_text()


def _same(a: RobotDescription, b: RobotDescription) -> None:
    assert a.name == b.name and a.description == b.description
    assert a.sections == b.sections and a.chambers == b.chambers and a.scenarios == b.scenarios
    np.testing.assert_array_equal(a.base_rotation, b.base_rotation)
    np.testing.assert_array_equal(a.base_position_m, b.base_position_m)
    np.testing.assert_array_equal(a.gravity_m_s2, b.gravity_m_s2)
    assert a.half_thickness_m == b.half_thickness_m and a.calibration == b.calibration


# ---------------------------------------------------------------------------------------------
# file <-> dict <-> description
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fea-1", "fea-2", "cbha"])
def test_explicit_dict_and_file_round_trip(name, tmp_path):
    r = load_robot_description(name)
    d = robot_to_dict(r)
    assert "radius_m" not in str(d) and all("second_moment_m4" in s for s in d["section"])
    back = robot_from_dict(tomllib.loads(dumps_toml(d)), source="x")
    _same(back, replace(r, sections=back.sections))  # radius_m is dropped, values are not
    for s, t in zip(back.sections, r.sections, strict=True):
        assert replace(s, radius_m=t.radius_m) == t
    path = write_robot_file(r, tmp_path / "sub" / f"{name}.toml")
    _same(softshape.load_robot(path), r)


def test_robot_data_keeps_the_file_keys_and_writes_what_changed(tmp_path):
    src = tmp_path / "tube.toml"
    src.write_text(TUBE)
    r = load_robot_description(src)
    assert robot_data(r) == tomllib.loads(TUBE)  # unchanged: the file as it is
    d = scaled_robot_data(robot_data(r), r, {"E": 2.0})
    assert d["section"][0]["radius_m"] == 0.006 and "area_m2" in d["chamber"][0]
    assert d["section"][0]["youngs_modulus_pa"] == 2e6
    d = scaled_robot_data(robot_data(r), r, {"I": 1.1, "psi": 0.5})
    sec, ch = d["section"][0], d["chamber"][0]
    assert "radius_m" not in sec and "density_kg_m3" not in sec and "area_m2" not in ch
    back = robot_from_dict(d)
    s0, s1 = r.sections[0], back.sections[0]
    assert s1.second_moment_m4 == pytest.approx(np.multiply(s0.second_moment_m4, 1.1))
    assert s1.linear_density_kg_m == s0.linear_density_kg_m  # the mass is kept
    assert back.chambers[0].psi_m3 == pytest.approx(0.5 * r.chambers[0].psi_m3)
    # a robot whose file is gone is written with explicit values
    src.unlink()
    assert "second_moment_m4" in robot_data(r)["section"][0]


def test_template_that_does_not_fit_gives_explicit_values():
    r = load_robot_description("cbha")
    other = tomllib.loads(read_robot_text("fea-2").text)
    assert robot_to_dict(r, template=other) == robot_to_dict(r)
    assert robot_to_dict(r, template={"name": "broken"}) == robot_to_dict(r)


def test_dumps_toml_numpy_values_header_and_bad_values():
    text = dumps_toml(
        {"a": np.float64(1.5), "b": np.arange(3), "c": np.bool_(True), "t": (1, 2)},
        header="first\nsecond",
    )
    assert text.startswith("# first\n# second\n\n")
    assert tomllib.loads(text) == {"a": 1.5, "b": [0, 1, 2], "c": True, "t": [1, 2]}
    with pytest.raises(SoftshapeError, match="cannot write object"):
        dumps_toml({"x": object()})


def test_write_robot_file_refuses_bad_data_and_folders(tmp_path):
    d = robot_to_dict(load_robot_description("fea-2"))
    d["section"][0]["length_m"] = -1.0
    with pytest.raises(RobotFileError, match="length_m"):
        write_robot_file(d, tmp_path / "bad.toml")
    assert not (tmp_path / "bad.toml").exists()
    with pytest.raises(SoftshapeError, match="is a directory"):
        write_robot_file(load_robot_description("fea-2"), tmp_path)


def test_one_resolution_rule_for_names_and_paths(tmp_path, monkeypatch):
    rt = read_robot_text("fea-2")
    assert rt.builtin and rt.name == "fea-2" and rt.source == "fea-2 (built-in)"
    assert load_robot_description("fea-2").source == rt.source
    f = tmp_path / "mine.toml"
    f.write_text(TUBE)
    rt = read_robot_text(f)
    assert not rt.builtin and rt.text == TUBE and rt.source == str(f)
    # a file named like a built-in robot in the working folder wins
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cbha").write_text(TUBE)
    assert read_robot_text("cbha").text == TUBE and not read_robot_text("cbha").builtin
    with pytest.raises(RobotFileError, match=", ".join(builtin_robot_names())):
        read_robot_text("no-such-robot")


# ---------------------------------------------------------------------------------------------
# the rod spec, once
# ---------------------------------------------------------------------------------------------
def test_rod_spec_is_built_once_per_robot_and_anew_for_copies():
    r = softshape.load_robot("fea-2")
    spec = r.rod_spec()
    assert r.rod_spec() is spec
    assert replace(r, name="x").rod_spec() is not spec
    stiff = r.scaled(E=2.0)
    assert stiff.rod_spec().sections[0].youngs_modulus_pa == 2 * spec.sections[0].youngs_modulus_pa


def test_cached_once_returns_the_first_stored_value_to_every_caller():
    """Two first accesses overlapping (the second starts while the first computes): both get
    the value stored first, not each its own (plain cached_property returns its own)."""

    class Box:
        calls = 0

        @_cached_once
        def value(self) -> object:
            Box.calls += 1
            if Box.calls == 1:
                Box.inner = self.value  # the overlapping access, computed and stored first
            return object()

    box = Box()
    outer = box.value
    assert Box.calls == 2 and outer is Box.inner and box.value is outer


def test_rod_spec_from_many_threads_is_one_object():
    for _ in range(5):
        r = softshape.load_robot("cbha")
        barrier = threading.Barrier(8)
        got = []

        def grab(r=r, barrier=barrier, got=got):
            barrier.wait()
            got.append(r.rod_spec())

        threads = [threading.Thread(target=grab) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(got) == 8 and all(s is got[0] for s in got)


# ---------------------------------------------------------------------------------------------
# reach
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fea-1", "fea-2", "cbha"])
def test_max_curvatures_are_the_one_chamber_closed_form(name):
    """|u*| of the strongest chamber at its maximum pressure: Psi P / ((E + P) I) for chambers
    bending about one material axis (every built-in robot)."""
    r = load_robot_description(name)
    for k, sec in enumerate(r.sections):
        want = 0.0
        for i in r.chambers_of_section(k):
            c = r.chambers[i]
            p = c.max_pressure_pa
            d = c.moment_direction
            ei = (sec.youngs_modulus_pa + p) * float(d[:2] ** 2 @ sec.second_moment_m4)
            want = max(want, c.psi_m3 * p / ei)
        assert r.max_curvatures_1_m[k] == pytest.approx(want, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# layering
# ---------------------------------------------------------------------------------------------
def test_robots_layer_does_not_import_the_models():
    code = (
        "import sys, softshape.robots as r; r.load_robot_description('cbha').rod_spec(); "
        "print(sorted(m for m in sys.modules if m.startswith('softshape.models')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_folder_named_like_a_builtin_robot_does_not_hide_it(tmp_path, monkeypatch):
    (tmp_path / "fea-1").mkdir()  # e.g. the data folder of runs with the robot
    monkeypatch.chdir(tmp_path)
    assert read_robot_text("fea-1").builtin
    assert softshape.load_robot("fea-1").name == "fea-1"
    with pytest.raises(RobotFileError, match="is a directory"):
        read_robot_text(tmp_path / "fea-1")  # an explicit path is taken as a path
