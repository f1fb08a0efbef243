"""Reading calibration data folders: experiments.csv, markers.csv, Motive takes + markers.toml."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from softshape import SoftshapeError
from softshape.calibration import (
    CalibrationWarning,
    Experiment,
    ExperimentSet,
    load_experiments,
    write_experiments,
)
from softshape.io.motive import Y_UP_TO_Z_UP


def put(folder, name, text):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")


def test_plain_layout_units_and_occlusion(fea2, tmp_path):
    put(
        tmp_path,
        "experiments.csv",
        """
        id, p1_kpa, p2_pa, payload_kg, notes
        # a comment line
        a, 10, 20000, , rest
        b, 55, 0, 0.05, loaded
        """,
    )
    put(
        tmp_path,
        "markers.csv",
        """
        id,marker,s_mm,x_mm,y_m,z_mm
        a,M1,30,29.5,-0.002,0.1
        a,M2,60,58,,0
        b,tip,120,10,-0.09,-0.5
        b,mid,57,40,-0.03,0
        """,
    )
    data = load_experiments(tmp_path, fea2)
    assert isinstance(data, ExperimentSet) and len(data) == 2 and data.rejected == ()
    a, b = data
    np.testing.assert_allclose(a.pressures_pa, [10e3, 20e3])
    assert a.payload_kg == 0.0 and b.payload_kg == 0.05
    np.testing.assert_allclose(a.marker_s_m, [0.03, 0.06])
    np.testing.assert_allclose(a.marker_positions_m[0], [0.0295, -0.002, 0.0001])
    assert np.all(np.isnan(a.marker_positions_m[1]))  # a blank cell: occluded
    assert a.n_visible == 1 and data.n_occluded == 1 and data.n_markers == 4
    assert b.marker_names == ("tip", "mid")  # file order kept
    np.testing.assert_allclose(b.marker_s_m, [0.12, 0.057])
    assert "experiments.csv, line 3" in a.source
    assert data.folder == str(tmp_path)


def test_write_then_load_round_trip(fea2, tmp_path):
    rng = np.random.default_rng(0)
    exps = []
    for i in range(3):
        x = rng.normal(0, 0.05, (4, 3))
        x[i] = np.nan
        exps.append(
            Experiment(
                id=f"r{i}",
                pressures_pa=rng.uniform(0, 55e3, 2),
                payload_kg=0.01 * i,
                marker_s_m=[0.02, 0.05, 0.09, 0.12],
                marker_positions_m=x,
            )
        )
    for unit in ("mm", "m"):
        back = load_experiments(write_experiments(tmp_path / unit, exps, unit=unit), fea2)
        for e, f in zip(exps, back, strict=True):
            assert f.id == e.id and f.payload_kg == pytest.approx(e.payload_kg, abs=1e-15)
            np.testing.assert_allclose(f.pressures_pa, e.pressures_pa, rtol=1e-14)
            np.testing.assert_allclose(f.marker_s_m, e.marker_s_m, rtol=1e-14)
            np.testing.assert_allclose(
                f.marker_positions_m, e.marker_positions_m, rtol=1e-14, atol=1e-17
            )
            assert np.array_equal(np.isnan(f.marker_positions_m), np.isnan(e.marker_positions_m))


@pytest.mark.parametrize(
    ("exp_csv", "markers_csv", "pattern"),
    [
        (
            "id,p1_kpa\na,1\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\n",
            r"2 chamber\(s\).*missing \['p2'\]",
        ),
        (
            "id,p1_kpa,p2_kpa,colour\na,1,1,red\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\n",
            "unknown column 'colour'",
        ),
        (
            "id,p1_kpa,p2_kpa\na,1,x\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\n",
            r"experiments.csv, line 2 \(experiment 'a'\): column 'p2_kpa' = 'x'.*kPa",
        ),
        ("id,p1_kpa,p2_kpa\na,1,1\na,2,2\n", "", r"line 3: experiment id 'a' appears more"),
        (
            "id,p1_kpa,p2_kpa\na,1,1\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\nb,M1,1,2,3,4\n",
            r"markers.csv, line 2: experiment id 'b' is not in experiments.csv",
        ),
        (
            "id,p1_kpa,p2_kpa\na,1,1\n",
            "id,marker,s_mm,x_in,y_mm,z_mm\na,M1,1,2,3,4\n",
            "x_mm or x_m",
        ),
        (
            "id,p1_kpa,p2_kpa\na,1,1\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\na,M1,,2,3,4\n",
            "no arc length",
        ),
        (
            "id,p1_kpa,p2_kpa\na,1,1\nb,1,1\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\na,M1,1,2,3,4\n",
            r"experiment 'b' has no markers",
        ),
        ("id,p1_kpa,p2_kpa,payload_kg\na,1,1,-0.1\n", "", "payload_kg = -0.1 kg"),
        (
            "id,p1_kpa,p2_kpa\na,1,1\n",
            "id,marker,s_mm,x_mm,y_mm,z_mm\na,M1,1,2,3,4\na,M1,2,2,3,4\n",
            "marker 'M1' of experiment 'a' given twice",
        ),
    ],
)
def test_bad_files_name_file_line_and_column(fea2, tmp_path, exp_csv, markers_csv, pattern):
    put(tmp_path, "experiments.csv", exp_csv)
    if markers_csv:
        put(tmp_path, "markers.csv", markers_csv)
    with pytest.raises(SoftshapeError, match=pattern):
        load_experiments(tmp_path, fea2)


def test_missing_folder_and_file(fea2, tmp_path):
    with pytest.raises(SoftshapeError, match="no such directory"):
        load_experiments(tmp_path / "nope", fea2)
    with pytest.raises(SoftshapeError, match=r"missing experiments\.csv"):
        load_experiments(tmp_path, fea2)


def test_out_of_range_pressure_names_the_experiment(fea2, tmp_path):
    put(
        tmp_path,
        "experiments.csv",
        """
        id,p1_kpa,p2_kpa
        ok,10,10
        hot,10,60
        """,
    )
    put(
        tmp_path,
        "markers.csv",
        """
        id,marker,s_mm,x_mm,y_mm,z_mm
        ok,M1,60,50,-10,0
        hot,M1,60,50,-10,0
        """,
    )
    with pytest.raises(
        SoftshapeError, match=r"experiment 'hot' \(.*line 3\).*60\.000 kPa.*chamber P2.*\[0, 55\]"
    ):
        load_experiments(tmp_path, fea2)
    with pytest.warns(CalibrationWarning, match="'hot'.*skipped"):
        data = load_experiments(tmp_path, fea2, skip_invalid=True)
    assert [e.id for e in data] == ["ok"]
    assert len(data.rejected) == 1 and "hot" in data.rejected[0]


def _write_motive(path, names, frames_mm, *, occluded=()):
    """A minimal Motive 1.23 CSV export (markers only, millimetres)."""
    meta = (
        "Format Version,1.23,Take Name,t,Capture Frame Rate,100.000000,Export Frame Rate,"
        f"100.000000,Total Exported Frames,{len(frames_mm)},Rotation Type,Quaternion,"
        "Length Units,Millimeters,Coordinate Space,Global"
    )
    lines = [meta, ""]
    lines.append(",Type," + ",".join(["Marker"] * 3 * len(names)))
    lines.append(",Name," + ",".join(n for n in names for _ in range(3)))
    lines.append(",ID," + ",".join(f"ID{j}" for j in range(len(names)) for _ in range(3)))
    lines.append(",," + ",".join(["Position"] * 3 * len(names)))
    lines.append("Frame,Time (Seconds)," + ",".join(["X", "Y", "Z"] * len(names)))
    for k, pts in enumerate(frames_mm):
        cells = []
        for j, p in enumerate(pts):
            cells += ["", "", ""] if (k, j) in occluded else [f"{v:.6f}" for v in p]
        lines.append(f"{k},{k / 100:.6f}," + ",".join(cells))
    path.write_text("\r\n".join(lines) + "\r\n", encoding="utf-8")


def test_motive_takes_with_markers_toml(fea2, tmp_path):
    """World positions -> Motive frame (Y up, shifted) -> file -> back to the world."""
    rng = np.random.default_rng(1)
    t_m = np.array([0.10, -0.02, 0.30])  # Motive origin in the world [m]
    R = Y_UP_TO_Z_UP  # Motive axes -> world
    world = {"a": rng.uniform(-0.1, 0.1, (3, 3)), "b": rng.uniform(-0.1, 0.1, (3, 3))}
    names = ["Finger:M1", "Finger:M2", "Finger:M3"]
    for eid, w in world.items():
        motive_m = (w - t_m) @ R  # inverse of p_w = R p_m + t
        frames = [motive_m * 1e3 + rng.normal(0, 0.01, (3, 3)) for _ in range(5)]
        occl = {(1, 2), (3, 2)} if eid == "a" else {(k, 1) for k in range(5)}
        _write_motive(tmp_path / f"take_{eid}.csv", names, frames, occluded=occl)
        # expected: the mean over the frames where each marker was seen
        vis = [[k for k in range(5) if (k, j) not in occl] for j in range(3)]
        exp = np.array(
            [
                np.mean([frames[k][j] for k in vis[j]], axis=0) * 1e-3 if vis[j] else [np.nan] * 3
                for j in range(3)
            ]
        )
        world[eid] = exp @ R.T + t_m
    put(
        tmp_path,
        "experiments.csv",
        """
        id,p1_kpa,p2_kpa,markers_file
        a,10,0,take_a.csv
        b,0,20,take_b.csv
        """,
    )
    put(
        tmp_path,
        "markers.toml",
        """
        [motive]
        rotation = "y-up-to-z-up"
        translation_mm = [100.0, -20.0, 300.0]
        frames = "mean"

        [[marker]]
        name = "M1"
        s_mm = 20
        [[marker]]
        name = "Finger:M2"
        s_m = 0.06
        [[marker]]
        name = "M3"
        s_mm = 120
        """,
    )
    data = load_experiments(tmp_path, fea2)
    a, b = data
    np.testing.assert_allclose(a.marker_s_m, [0.02, 0.06, 0.12])
    np.testing.assert_allclose(a.marker_positions_m, world["a"], atol=1e-12)
    np.testing.assert_allclose(b.marker_positions_m, world["b"], atol=1e-12)
    assert b.n_visible == 2 and np.all(np.isnan(b.marker_positions_m[1]))
    assert a.marker_names == ("M1", "Finger:M2", "M3")
    assert "take_b.csv" in b.source


def test_motive_setup_errors(fea2, tmp_path):
    put(tmp_path, "experiments.csv", "id,p1_kpa,p2_kpa,markers_file\na,1,1,take.csv\n")
    with pytest.raises(SoftshapeError, match=r"markers\.toml is missing"):
        load_experiments(tmp_path, fea2)
    put(
        tmp_path,
        "markers.toml",
        '[motive]\nrotation = "sideways"\n[[marker]]\nname="M1"\ns_mm = 1\n',
    )
    with pytest.raises(SoftshapeError, match="rotation = 'sideways'"):
        load_experiments(tmp_path, fea2)
    put(
        tmp_path,
        "markers.toml",
        "[motive]\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n"
        '[[marker]]\nname="M1"\ns_mm = 1\n',
    )
    with pytest.raises(SoftshapeError, match="reflection"):
        load_experiments(tmp_path, fea2)
    put(tmp_path, "markers.toml", '[[marker]]\nname="M1"\n')
    with pytest.raises(SoftshapeError, match="exactly one of s_mm, s_m"):
        load_experiments(tmp_path, fea2)
    put(tmp_path, "markers.toml", '[[marker]]\nname="M1"\ns_mm = 1\n')
    with pytest.raises(SoftshapeError, match=r"markers_file 'take\.csv'.*no such file"):
        load_experiments(tmp_path, fea2)
