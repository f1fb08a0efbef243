"""The model commands end to end: forward, inverse, grasp, sweep, calibrate."""

from __future__ import annotations

import json

import numpy as np
import pytest

import softshape
from softshape.cli.main import main
from softshape.io.points_csv import read_points_csv


def test_forward_json_and_csv(tmp_path, capsys):
    out = tmp_path / "shape.csv"
    assert (
        main(
            [
                "forward",
                "--robot",
                "cbha",
                "--pressure-kpa",
                "150,0,0,0,0,0",
                "--payload-kg",
                "0.2",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    # robots.md: (0, -204.9, 189.6) mm with the 200 g payload
    np.testing.assert_allclose(
        np.array(data["tip_position_m"]) * 1e3, [0, -204.9, 189.6], atol=0.05
    )
    pts = read_points_csv(out)
    np.testing.assert_allclose(pts[-1], data["tip_position_m"], atol=1e-9)
    assert pts.shape == (50, 3)


def test_forward_human_table(capsys):
    assert main(["forward", "--robot", "fea-1", "--pressure-kpa", "30", "--no-gravity"]) == 0
    out = capsys.readouterr().out
    assert "x [mm]" in out and "46.29" in out and "-59.60" in out


def test_forward_bad_pressure(capsys):
    assert main(["forward", "--robot", "fea-1", "--pressure-kpa", "70"]) == 2
    assert "55" in capsys.readouterr().err


def test_inverse_round_trip_from_csv(tmp_path, capsys):
    tgt = tmp_path / "target.csv"
    assert (
        main(
            [
                "forward",
                "--robot",
                "fea-2",
                "--pressure-kpa",
                "20,45",
                "--points",
                "200",
                "--out",
                str(tgt),
            ]
        )
        == 0
    )
    capsys.readouterr()
    png = tmp_path / "inverse.png"
    assert (
        main(["inverse", "--robot", "fea-2", "--target", str(tgt), "--json", "--plot", str(png)])
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["success"]
    np.testing.assert_allclose(data["pressures_pa"], [20e3, 45e3], rtol=0.01)
    assert data["sme_m"] < 0.002 * 0.12
    assert png.stat().st_size > 10_000
    # m units in the column names are accepted too
    pts = read_points_csv(tgt)
    tgt_m = tmp_path / "target_m.csv"
    tgt_m.write_text("x_m,y_m,z_m\n" + "\n".join(",".join(f"{v:.12g}" for v in p) for p in pts))
    assert main(["inverse", "--robot", "fea-2", "--target", str(tgt_m)]) == 0
    assert "P [kPa]" in capsys.readouterr().out


def test_inverse_bad_csv(tmp_path, capsys):
    bad = tmp_path / "t.csv"
    bad.write_text("x,y,z\n0,0,0\n1,1,1\n")
    assert main(["inverse", "--robot", "fea-2", "--target", str(bad)]) == 2
    assert "x_mm" in capsys.readouterr().err


def test_grasp_json_and_plot(tmp_path, capsys):
    png = tmp_path / "grasp.png"
    code = main(["grasp", "--object", "ball", "--robot", "fea-1", "--json", "--plot", str(png)])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["success"]
    assert data["object"] == "ball" and data["robot"] == "fea-1" and len(data["fingers"]) == 2
    assert png.stat().st_size > 10_000


def test_sweep_and_report(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    out = tmp_path / "s.parquet"
    assert (
        main(
            [
                "sweep",
                "--robot",
                "fea-2",
                "--grid",
                "p1=0:55kPa:3,p2=0:55kPa:2",
                "--models",
                "rod,ph-eb",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    from softshape.sweeps import read_sweep

    data = read_sweep(out)
    assert data.pressures_pa.shape == (6, 2)
    assert main(["sweep-report", str(out)]) == 0
    assert out.with_suffix(".png").exists()


def test_calibrate_command(tmp_path, capsys):
    from softshape.calibration import write_experiments
    from softshape.calibration.experiments import Experiment

    true = softshape.load_robot("fea-2")
    rng = np.random.default_rng(1)
    s = np.linspace(0.015, 0.12, 6)
    exps = []
    for i in range(12):
        P = rng.uniform(0, 55e3, 2)
        pos = true.forward(P).at(s)
        exps.append(
            Experiment(
                id=f"e{i}",
                pressures_pa=P,
                marker_s_m=s,
                marker_positions_m=pos + rng.normal(0, 1e-5, pos.shape),
            )
        )
    folder = write_experiments(tmp_path / "runs", exps)
    out = tmp_path / "cal.toml"
    code = main(
        ["calibrate", "--robot", "fea-2", "--data", str(folder), "--params", "E", "--out", str(out)]
    )
    text = capsys.readouterr().out
    assert code == 0, text
    cal = softshape.load_robot(out)
    # the data came from the nominal robot: E is recovered
    np.testing.assert_allclose(cal.sections[0].youngs_modulus_pa, 0.4e6, rtol=0.01)
    assert cal.calibration is not None
