"""Calibration refuses data that no parameter set within the bounds explains (markers beyond
the robot's reach, or far from every model pose), with the hint, unless forced; the Motive
column types of the takes can be chosen."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import softshape
from softshape import SoftshapeError
from softshape._status import CalibrationStatus
from softshape.calibration import (
    CalibrationRefused,
    CalibrationWarning,
    Experiment,
    calibrate,
    load_experiments,
)
from softshape.cli.main import main
from softshape.models.plausibility import PLAUSIBILITY_HINT

RIGID = (
    Path(__file__).resolve().parents[1]
    / "data"
    / "motive_real"
    / "pathviewr_rigid_bodies_excerpt.csv"
)


@pytest.fixture(scope="module")
def shapes():
    """Four poses of fea-2 by the rod model, 6 markers each (no noise)."""
    robot = softshape.load_robot("fea-2")
    s = np.linspace(robot.length_m / 6, robot.length_m, 6)
    out = []
    for i, p in enumerate(([10e3, 5e3], [30e3, 0.0], [0.0, 30e3], [45e3, 40e3])):
        x = robot.forward(np.array(p), model="rod").at(s)
        out.append(Experiment(id=f"e{i}", pressures_pa=p, marker_s_m=s, marker_positions_m=x))
    return robot, out


def _moved(exps, f):
    return [
        Experiment(
            id=e.id,
            pressures_pa=e.pressures_pa,
            marker_s_m=e.marker_s_m,
            marker_positions_m=f(np.asarray(e.marker_positions_m)),
        )
        for e in exps
    ]


def test_markers_beyond_reach_are_refused_before_any_solve(shapes):
    robot, exps = shapes
    b = np.asarray(robot.base_position_m)
    mm_as_m = _moved(exps, lambda x: b + (x - b) * 1000.0)  # millimetres read as metres
    with pytest.raises(CalibrationRefused, match="beyond the robot's reach") as info:
        calibrate(robot, mm_as_m, params="E", holdout=0.0)
    assert PLAUSIBILITY_HINT in str(info.value) and "force" in str(info.value)


def test_shapes_no_parameter_explains_are_refused_after_the_fit(shapes):
    robot, exps = shapes
    b = np.asarray(robot.base_position_m)
    # mirrored through the base: within reach, but the chambers bend the other way
    mirrored = _moved(exps, lambda x: 2 * b - x)
    with pytest.raises(CalibrationRefused, match="no parameter set within the bounds") as info:
        calibrate(robot, mirrored, params="E", holdout=0.0, max_nfev=10)
    assert PLAUSIBILITY_HINT in str(info.value)
    with pytest.warns(CalibrationWarning, match="UNEXPLAINED"):
        forced = calibrate(robot, mirrored, params="E", holdout=0.0, max_nfev=10, force=True)
    assert forced.status == CalibrationStatus.UNEXPLAINED and not forced.success
    assert forced.message.startswith("UNEXPLAINED (forced)")
    assert forced.train_sme_m > 0.1 * robot.length_m
    # the same data unmoved are explained
    good = calibrate(robot, exps, params="E", holdout=0.0, max_nfev=10)
    assert good.status != CalibrationStatus.UNEXPLAINED and good.train_sme_m < 1e-4


def put(folder: Path, name: str, text: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")


def _rigid_folder(tmp_path: Path, types_line: str = "") -> Path:
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "take.csv").write_bytes(RIGID.read_bytes())
    put(
        tmp_path,
        "experiments.csv",
        "id,p1_kpa,p2_kpa,markers_file\na,10,0,take.csv\nb,0,20,take.csv\n",
    )
    put(
        tmp_path,
        "markers.toml",
        f"""
        [motive]
        {types_line}
        [[marker]]
        name = "device02"
        s_mm = 40
        [[marker]]
        name = "device03"
        s_mm = 80
        [[marker]]
        name = "device05"
        s_mm = 120
        """,
    )
    return tmp_path


def test_motive_column_types_of_the_takes(fea2, tmp_path):
    folder = _rigid_folder(tmp_path / "plain")
    with pytest.raises(SoftshapeError, match="types in the file"):
        load_experiments(folder, fea2)
    a, _ = load_experiments(folder, fea2, motive_types=("Rigid Body",))
    rows = [r.split(",") for r in RIGID.read_text().splitlines()[7:]]
    z02 = np.mean([float(r[8]) for r in rows])  # device02: rotation x y z w, position x y z
    assert len(rows) == 60 and a.marker_positions_m[0, 2] == pytest.approx(z02, abs=1e-9)
    typed = _rigid_folder(tmp_path / "typed", 'types = ["Rigid Body"]')
    assert load_experiments(typed, fea2)[1].n_visible == 3
    with pytest.raises(SoftshapeError, match="types"):
        load_experiments(_rigid_folder(tmp_path / "bad", "types = []"), fea2)


def test_cli_refuses_with_exit_2_and_writes_only_when_forced(tmp_path, capsys):
    folder = _rigid_folder(tmp_path / "data")
    out = tmp_path / "cal.toml"
    argv = ["calibrate", "--robot", "fea-2", "--data", str(folder), "--params", "E"]
    argv += ["--holdout", "0", "--out", str(out), "--motive-types", "Rigid Body"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "calibration refused" in err and PLAUSIBILITY_HINT in err and "Traceback" not in err
    assert not out.exists()
    code = main([*argv, "--force"])
    assert code == 1 and out.exists()
    got = capsys.readouterr()
    assert "UNEXPLAINED" in got.out and "warning: UNEXPLAINED (forced)" in got.err
