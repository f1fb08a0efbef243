"""The command line: entry points, robots listing and tables, errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from softshape.cli.main import main


def test_python_m_softshape_version():
    out = subprocess.run(
        [sys.executable, "-m", "softshape", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("softshape ")


def test_robots_list(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ("fea-1", "fea-2", "cbha"):
        assert name in out
    assert "lengths [mm]" in out and "max P [kPa]" in out


def test_robots_show_cbha_human_units(capsys):
    assert main(["robots", "show", "cbha"]) == 0
    out = capsys.readouterr().out
    assert "length [mm]" in out and "EIx / EIy [N m^2]" in out and "range [kPa]" in out
    assert "170.0" in out and "130.0" in out and "150.0" in out


def test_robots_show_json_is_si(capsys):
    assert main(["robots", "show", "fea-1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["length_m"] == 0.087
    assert data["chambers"][0]["max_pressure_pa"] == 55e3
    # the unloaded arc at full pressure: Psi P / ((E + P) I) * L, about 180 degrees (robots.md)
    kappa = 4.8e-6 * 55e3 / ((0.4e6 + 55e3) * 1.6e-8)
    assert abs(data["sections"][0]["kappa_max_1_m"] - kappa) < 1e-12 * kappa


def test_robots_show_unknown_is_a_clear_error(capsys):
    assert main(["robots", "show", "no-such-robot"]) == 2
    err = capsys.readouterr().err
    assert "no-such-robot" in err and "fea-1" in err


def test_robots_show_bad_file(tmp_path, capsys):
    bad = tmp_path / "r.toml"
    bad.write_text('name = "x"\n')
    assert main(["robots", "show", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "base" in err and "missing" in err


def test_demo_runs(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "fea-1" in out and "cbha" in out


def test_import_is_light():
    code = (
        "import sys, softshape; "
        "mods = ('numba', 'scipy', 'matplotlib', 'serial', 'pydantic'); "
        "heavy = [m for m in mods if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_a_command_loads_only_its_own_module():
    code = (
        "import sys; from softshape.cli.main import main; main(['robots', '--json']); "
        "mods = ('softshape.cli.cmd_grasp', 'softshape.cli.cmd_sweep', 'softshape.planning', "
        "'softshape.calibration.fit'); "
        "print('loaded:' + ','.join(m for m in mods if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "loaded:"


def test_unknown_command_lists_all_commands(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and "calibrate" in err and "grasp" in err


def test_dir_shows_public_names_only():
    import softshape

    names = dir(softshape)
    assert {"load_robot", "Robot", "PHQuintic", "InverseStatus", "models"} <= set(names)
    assert not {"Any", "annotations", "import_module"} & set(names)
