"""A newcomer's messages: option words, one-line warnings, negative values, minimums, headers,
the loads applied, held trajectories, help texts; all through the real entry point."""

from __future__ import annotations

import importlib.util
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from softshape import CurveWarning
from softshape.cli import _output, cmd_forward
from softshape.cli._output import cli_message, table
from softshape.cli.main import main
from softshape.io.points_csv import read_points_csv, write_points_csv

ROOT = Path(__file__).resolve().parents[2]
STRAIGHT_CSV = (
    "time_s,p1_x_mm,p1_y_mm,p1_z_mm,p2_x_mm,p2_y_mm,p2_z_mm,p3_x_mm,p3_y_mm,p3_z_mm\n"
    "0.0,0,0,0,60,0,0,120,0,0\n"
    "2.0,0,0,0,60,0,0,120,0,0\n"
)


def test_library_keywords_become_options():
    assert cli_message("x; method='optimal' may do better") == "x; --method optimal may do better"
    assert cli_message("pass overwrite=True to replace it") == "pass --overwrite to replace it"
    assert cli_message("or allow_short=True (then)") == "or --allow-short (then)"
    # every Python phrase translated is one the library really says
    src = "".join(p.read_text() for p in (ROOT / "src" / "softshape").rglob("*.py"))
    for python, option in _output._CLI_WORDING:
        assert python in src.replace(f'"{python}"', ""), python
        assert option.split()[0] in src  # and the option exists


def test_short_target_error_names_the_option(tmp_path, capsys):
    full = tmp_path / "full.csv"
    assert main(["forward", "--robot", "fea-2", "--pressure-kpa", "20,20", "--out", str(full)]) == 0
    half = tmp_path / "half.csv"
    pts = read_points_csv(full)
    write_points_csv(half, pts[: len(pts) // 2])
    capsys.readouterr()
    assert main(["inverse", "--robot", "fea-2", "--target", str(half)]) == 2
    err = capsys.readouterr().err
    assert "give a longer target or --allow-short" in err
    assert "allow_short" not in err


def test_sweep_overwrite_advice_names_the_option(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    out = tmp_path / "s.parquet"
    base = ["sweep", "--robot", "fea-1", "--out", str(out), "--no-progress", "--grid"]
    assert main([*base, "p1=0:10kPa:2"]) == 0
    capsys.readouterr()
    assert main([*base, "p1=0:20kPa:2"]) == 2  # another sweep into the same file
    err = capsys.readouterr().err
    assert "pass --overwrite to replace it" in err and "overwrite=True" not in err
    assert main([*base, "p1=0:20kPa:2", "--overwrite"]) == 0


def test_warnings_print_as_one_line_without_source(tmp_path, capsys, monkeypatch):
    real = cmd_forward.write_points_csv

    def warn_then_write(*a, **k):
        warnings.warn("end tangent nearly reversed", CurveWarning, stacklevel=1)
        return real(*a, **k)

    monkeypatch.setattr(cmd_forward, "write_points_csv", warn_then_write)
    out = tmp_path / "w.csv"
    assert main(["forward", "--robot", "fea-1", "--pressure-kpa", "10", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err == "softshape forward: warning: end tangent nearly reversed\n"


def test_negative_pressures_parse_without_equals(capsys):
    # argparse alone reads "-10,20" as an unknown option; now it is the option's value
    assert main(["forward", "--robot", "fea-2", "--pressure-kpa", "-10,20"]) == 2
    err = capsys.readouterr().err
    assert "expected one argument" not in err
    assert "-10.000 kPa" in err and "outside its range [0, 55] kPa" in err
    # an option after it is still an option
    assert main(["forward", "--robot", "fea-2", "--pressure-kpa", "10,20", "--points", "3"]) == 0


@pytest.mark.parametrize(
    "argv",
    [
        ["forward", "--robot", "fea-2", "--pressure-kpa", "10,20", "--points", "1"],
        ["sweep", "--robot", "fea-1", "--grid", "p1=0:10kPa:2", "--points", "1"],
    ],
)
def test_points_below_the_minimum_are_refused(argv, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(tmp_path / "never")])
    assert exc.value.code == 2
    assert "argument --points: 1 is below the minimum, 2" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_every_table_column_has_a_header(capsys):
    with pytest.raises(ValueError, match=r"column\(s\) \[3\] have no header"):
        table("t", ["", "value", ""], [["a", "1", "ok"]])
    assert main(["grasp", "--object", "ball", "--robot", "fea-2"]) == 0
    header = next(ln for ln in capsys.readouterr().out.splitlines() if "finger" in ln)
    assert re.search(r"\bstatus\b", header)


def test_forward_and_inverse_say_which_loads_were_applied(tmp_path, capsys):
    out = tmp_path / "f.csv"
    argv = ["forward", "--robot", "fea-2", "--pressure-kpa", "10,20", "--out", str(out)]
    assert main([*argv, "--payload-kg", "0.02"]) == 0
    text = capsys.readouterr().out
    assert (
        "loads: gravity (0, -9.81, 0) m/s^2 (self weight), tip force (0, -0.1962, 0) N "
        "(payload 0.02 kg)" in text
    )
    assert main([*argv, "--no-gravity"]) == 0
    assert "loads: none" in capsys.readouterr().out
    assert main([*argv, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(d["loads"]["gravity_m_s2"], [0.0, -9.81, 0.0])
    assert d["loads"]["tip_force_n"] == [0.0, 0.0, 0.0] and d["loads"]["payload_kg"] == 0.0
    assert main(["inverse", "--robot", "fea-2", "--target", str(out)]) == 0
    assert "loads: gravity (0, -9.81, 0) m/s^2 (self weight)\n" in capsys.readouterr().out


def test_model_and_method_have_help(capsys):
    for argv, words in (
        (["forward", "--help"], ("rod: the Kirchhoff rod statics", "ph-eb: the paper's PH-EB")),
        (["inverse", "--help"], ("ph-eb: the PH-EB inverse", "optimal: least squares")),
    ):
        with pytest.raises(SystemExit):
            main(argv)
        text = " ".join(capsys.readouterr().out.split())
        for w in words:
            assert w in text, (argv, w)


def test_a_run_that_held_every_keyframe_exits_1(tmp_path, capsys):
    traj = tmp_path / "straight.csv"
    traj.write_text(STRAIGHT_CSV)
    argv = ["run", "--robot", "fea-2", "--targets", str(traj), "--sim-clock", "--quiet"]
    argv += ["--sensor", "none", "--duration", "0.2"]
    assert main([*argv, "--json"]) == 1  # under gravity a straight fea-2 is out of reach
    d = json.loads(capsys.readouterr().out)
    assert d["status_name"] == "TARGETS_HELD" and not d["success"]
    assert d["held_cycles"] == d["n_control_cycles"] == 100
    assert main(argv) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "TARGETS_HELD: completed, but held the last safe command for 100 of 100" in out
    assert (
        f"cycles = control + start ramp-down + end ramp │ {d['n_cycles']} = 100 + 0 + "
        f"{d['rampend_cycles']}" in out
    )
    assert main([*argv, "--no-gravity", "--json"]) == 0  # the rest shape without gravity
    d = json.loads(capsys.readouterr().out)
    assert d["status_name"] == "COMPLETED" and d["success"] and d["held_cycles"] == 0


def test_default_sweep_output_is_git_ignored():
    lines = (ROOT / ".gitignore").read_text().splitlines()
    for pattern in ("sweep.parquet", "sweep.parquet.parts/", "sweep.parquet.lock", "sweep.png"):
        assert pattern in lines


def test_missing_take_and_port_are_named_without_raw_errno(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(
        [
            "run",
            "--robot",
            "fea-2",
            "--driver",
            "sim",
            "--sensor",
            "motive:gone.csv",
            "--duration",
            "1",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert f"cannot read the Motive take {str(tmp_path / 'gone.csv')!r}" in err
    assert "No such file or directory" in err and "[Errno" not in err
    if importlib.util.find_spec("serial") is not None:
        code = main(
            ["run", "--robot", "fea-2", "--driver", "serial:/dev/no-such-port", "--duration", "1"]
        )
        err = capsys.readouterr().err
        assert code == 2
        assert "cannot open serial port '/dev/no-such-port'" in err
        assert "[Errno" not in err and "list_ports" in err
