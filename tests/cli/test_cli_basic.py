"""The command line: entry points, robots listing and tables, errors."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from softshape.cli._common import DefaultsHelpFormatter
from softshape.cli._output import fmt
from softshape.cli.main import build_parser, main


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


@pytest.mark.slow  # the whole demo, 12-17 s
def test_demo_runs_into_missing_folders(tmp_path, capsys):
    folder = tmp_path / "new" / "demo"
    assert main(["demo", "--out", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "fea-1" in out and "cbha" in out
    assert {p.name for p in folder.glob("*.png")} >= {"inverse-fea-1.png", "grasp-mango.png"}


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


@pytest.mark.parametrize(
    ("command", "defaults"),
    [
        ("forward", {"--model": "rod", "--points": "50", "--payload-kg": "0.0"}),
        ("inverse", {"--method": "ph-eb", "--payload-kg": "0.0"}),
        ("calibrate", {"--params": "E,psi", "--holdout": "0.2", "--seed": "0"}),
    ],
)
def test_help_names_the_defaults(command, defaults, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for opt, value in defaults.items():
        # the option's entry (after the usage line), up to the next option
        entry = text[text.rindex(f" {opt} ") :].split(" --")[1]
        assert f"(default {value})" in entry, (opt, entry)


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_option_with_a_default_shows_it():
    for name, p in _subparsers(build_parser()).items():
        assert p.formatter_class is DefaultsHelpFormatter, name
        for action in p._actions:
            d = action.default
            if d is None or d is argparse.SUPPRESS or isinstance(d, bool):
                continue  # flags and options without a default
            f = p.formatter_class(prog="softshape")
            f.add_argument(action)
            entry = " ".join(f.format_help().split())
            assert "default" in entry, (name, action.dest, entry)
            if "default" not in (action.help or "").lower():  # named by the formatter
                assert f"(default {d})" in entry, (name, action.dest, entry)


def test_default_output_folders_are_git_ignored():
    root = Path(__file__).resolve().parents[2]
    git = shutil.which("git")
    if git is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    for command in ("demo", "validate"):
        folder = build_parser((command,)).parse_args([command]).out
        res = subprocess.run(
            [git, "check-ignore", "-q", f"{folder}/figure.png"], cwd=root, check=False
        )
        assert res.returncode == 0, f"{command} --out default {folder!r} is not git-ignored"


def test_small_values_keep_their_digits_where_asked():
    assert fmt(3e-17) == "0"  # the round-off of a zero coordinate
    assert fmt(6.0109e-10, 3, flush_below=0.0) == "6.01e-10"  # a relative error is not 0
    assert fmt(0.0, 3, flush_below=0.0) == "0"
    assert fmt(-2.5e-12, 3, flush_below=0.0) == "-2.50e-12"
    assert fmt(12.3456) == "12.35"
