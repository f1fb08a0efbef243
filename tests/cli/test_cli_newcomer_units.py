"""A newcomer's first commands: the rest pose round trip, and inputs in the wrong units."""

from __future__ import annotations

import json

import numpy as np
import pytest

from softshape.cli.main import main
from softshape.io.points_csv import read_points_csv, write_points_csv

REST_KPA = {"fea-1": "0", "fea-2": "0,0", "cbha": "0,0,0,0,0,0"}


def _forward_csv(tmp_path, capsys, robot, kpa, *extra):
    out = tmp_path / f"{robot}.csv"
    code = main(["forward", "--robot", robot, f"--pressure-kpa={kpa}", "--out", str(out), *extra])
    capsys.readouterr()
    assert code == 0
    return out


@pytest.mark.parametrize("robot", sorted(REST_KPA))
def test_rest_pose_round_trip_is_reached(tmp_path, capsys, robot):
    # forward at zero pressure under the robot's own weight, then back: pressures 0, exit 0
    csv = _forward_csv(tmp_path, capsys, robot, REST_KPA[robot])
    code = main(["inverse", "--robot", robot, "--target", str(csv), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0, data["message"]
    assert data["success"] and data["status"] == 0
    assert np.all(np.asarray(data["pressures_pa"]) == 0.0)
    assert data["sme_m"] < 1e-5
    assert data["warnings"] == []
    # and the human output says so too
    assert main(["inverse", "--robot", robot, "--target", str(csv)]) == 0
    assert "ok: target reached" in capsys.readouterr().out


@pytest.mark.parametrize(("robot", "kpa"), [("fea-1", "20"), ("fea-2", "20,20")])
def test_bending_the_other_way_stays_unreachable(tmp_path, capsys, robot, kpa):
    # the chambers bend one way only: the mirror image of a 20 kPa bend is beyond reach
    csv = _forward_csv(tmp_path, capsys, robot, kpa, "--no-gravity")
    pts = read_points_csv(csv)
    mirrored = tmp_path / "mirrored.csv"
    write_points_csv(mirrored, pts * np.array([1.0, -1.0, 1.0]))
    code = main(["inverse", "--robot", robot, "--target", str(mirrored), "--no-gravity", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1
    assert not data["success"] and data["status"] == 1
    assert "not reachable" in data["message"]
    assert np.all(np.asarray(data["pressures_pa"]) == 0.0)
    assert data["sme_m"] > 0.05 * {"fea-1": 0.087, "fea-2": 0.12}[robot]


def test_too_long_target_is_cut_with_a_warning(tmp_path, capsys):
    csv = _forward_csv(tmp_path, capsys, "fea-2", "20,20")
    pts = read_points_csv(csv)
    # continue the target straight for another robot length: twice too long
    d = pts[-1] - pts[-2]
    d /= np.linalg.norm(d)
    tail = pts[-1] + np.linspace(0.0, 0.12, 30)[1:, None] * d
    long = tmp_path / "long.csv"
    write_points_csv(long, np.vstack([pts, tail]))
    code = main(["inverse", "--robot", "fea-2", "--target", str(long), "--json"])
    cap = capsys.readouterr()
    data = json.loads(cap.out)
    assert code == 0 and data["success"]
    assert "2 times the robot's length" in cap.err and "only its first 120 mm" in cap.err
    assert len(data["warnings"]) == 1 and "only its first 120 mm are used" in data["warnings"][0]
    assert "Traceback" not in cap.err


def test_heavy_payload_is_warned_about(tmp_path, capsys):
    code = main(
        ["forward", "--robot", "fea-2", "--pressure-kpa=0,0", "--payload-kg", "100", "--json"]
    )
    cap = capsys.readouterr()
    data = json.loads(cap.out)
    assert code in (0, 1)  # the solve may or may not converge: the warning is the point
    assert "softshape forward: warning: loads:" in cap.err and "100 kg" in cap.err
    assert "far more than the robot can lift" in data["warnings"][0]
    # a payload the robot is built for (cbha, 200 g) gives no warning
    code = main(["forward", "--robot", "cbha", "--pressure-kpa=0", "--payload-kg", "0.2", "--json"])
    cap = capsys.readouterr()
    assert code == 0 and json.loads(cap.out)["warnings"] == [] and "warning" not in cap.err


def test_heavy_payload_is_warned_about_in_inverse(tmp_path, capsys):
    csv = _forward_csv(tmp_path, capsys, "fea-2", "0,0")
    main(["inverse", "--robot", "fea-2", "--target", str(csv), "--payload-kg", "100"])
    assert "softshape inverse: warning: loads:" in capsys.readouterr().err


def test_small_kpa_values_on_the_command_line_are_not_taken_for_pa(capsys):
    # --pressure-kpa speaks kPa: 0.5 kPa = 500 Pa must not trigger the kPa-given-as-Pa warning
    assert main(["forward", "--robot", "fea-1", "--pressure-kpa=0.5", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["warnings"] == [] and "warning" not in cap.err


@pytest.mark.parametrize("grid", ["p1=0:150:4", "p1=0:55kPa:3,p2=20"])
def test_sweep_grid_without_unit_is_refused(tmp_path, capsys, grid):
    out = tmp_path / "s.parquet"
    code = main(["sweep", "--robot", "fea-2", "--grid", grid, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert "has no unit" in err and "kPa" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("kpa", ["20,0", "0.2,0", "1,0", "5,0", "0,0.5"])
def test_one_chamber_off_round_trip_is_reached(tmp_path, capsys, kpa):
    # without gravity the section whose chamber is off is straight: reached, that chamber ~0
    csv = _forward_csv(tmp_path, capsys, "fea-2", kpa, "--no-gravity")
    code = main(["inverse", "--robot", "fea-2", "--target", str(csv), "--no-gravity", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0, data["message"]
    assert data["success"] and data["status"] == 0
    want = np.array([float(v) for v in kpa.split(",")]) * 1e3
    np.testing.assert_allclose(data["pressures_pa"], want, rtol=0, atol=1.0)
    assert data["sme_m"] < 2e-5  # the 50-point polyline's own sagitta is up to 1e-5 m
