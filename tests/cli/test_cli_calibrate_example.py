"""``softshape calibrate --write-example`` and ``--per-section`` through the real entry point.

The README's two calibrate commands are read from README.md and run as written (in a
temporary folder): the synthetic example data set, made by the rod model of fea-2 with E and
Psi scaled by the factors of ``cmd_calibrate``, must be recovered to within ``TOL``.
"""

from __future__ import annotations

import contextlib
import re
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pytest

import softshape
from softshape import SoftshapeError
from softshape.calibration import load_experiments
from softshape.cli import cmd_calibrate
from softshape.cli.cmd_calibrate import parse_per_section
from softshape.cli.main import main

README = Path(__file__).resolve().parents[2] / "README.md"
# the example has 0.35 mm marker noise; its fitted factors have standard errors of about 0.5 %
TOL = 0.03


def _readme_command(prefix: str) -> list[str]:
    """The README's command starting with ``prefix``, its ``[optional]`` parts dropped."""
    cmds = [
        c for c in re.findall(r"`(softshape [^`]+)`", README.read_text()) if c.startswith(prefix)
    ]
    assert len(cmds) == 1, cmds
    return shlex.split(re.sub(r"\s*\[[^\]]*\]", "", cmds[0]))[1:]


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The README's example folder, written by its command in a fresh folder."""
    root = tmp_path_factory.mktemp("readme")
    argv = _readme_command("softshape calibrate --write-example")
    with contextlib.chdir(root):
        code = main(argv)
    return root, argv, code


def test_write_example_says_it_is_synthetic(example, capsys):
    root, argv, code = example
    assert code == 0
    assert argv[:2] == ["calibrate", "--write-example"]
    folder = root / argv[2]
    text = (folder / "experiments.csv").read_text()
    head = " ".join(line for line in text.splitlines() if line.startswith("#"))
    assert "SYNTHETIC" in head and "rod model of fea-2" in head
    assert f"E x{cmd_calibrate.EXAMPLE_E_FACTOR:g}" in head
    assert f"psi x{cmd_calibrate.EXAMPLE_PSI_FACTOR:g}" in head
    data = load_experiments(folder, softshape.load_robot("fea-2"))
    assert len(data) == cmd_calibrate.EXAMPLE_N_EXPERIMENTS
    assert {e.payload_kg for e in data} == {0.0, 0.02, 0.05, 0.1}
    # a second write into the same folder is refused, the data are kept
    code = main(["calibrate", "--write-example", str(folder), "--robot", "fea-2"])
    err = capsys.readouterr().err
    assert code == 2 and "already holds experiments.csv" in err and "not overwritten" in err
    assert (folder / "experiments.csv").read_text() == text


def test_readme_calibrate_recovers_the_stated_factors(example, monkeypatch, capsys):
    root, _, code = example
    assert code == 0
    monkeypatch.chdir(root)
    argv = _readme_command("softshape calibrate --robot")
    assert main(argv) == 0, capsys.readouterr()
    out = capsys.readouterr().out
    assert "factor" in out and "MISFIT" not in out
    path = root / argv[argv.index("--out") + 1]
    nominal = softshape.load_robot("fea-2")
    cal = softshape.load_robot(path)
    with open(path, "rb") as fh:
        table = tomllib.load(fh)["calibration"]["parameters"]
    assert set(table) == {"E", "psi_1", "psi_2"}  # the default --per-section psi
    e = np.array([s.youngs_modulus_pa for s in cal.sections])
    e0 = np.array([s.youngs_modulus_pa for s in nominal.sections])
    psi = np.array([c.psi_m3 for c in cal.chambers])
    psi0 = np.array([c.psi_m3 for c in nominal.chambers])
    np.testing.assert_allclose(e / e0, cmd_calibrate.EXAMPLE_E_FACTOR, rtol=TOL)
    np.testing.assert_allclose(psi / psi0, cmd_calibrate.EXAMPLE_PSI_FACTOR, rtol=TOL)
    assert table["E"]["identifiable"] and table["psi_2"]["identifiable"]


@pytest.mark.parametrize(
    ("option", "names"),
    [
        ("E,psi", {"E_1", "E_2", "psi_1", "psi_2"}),
        ("all", {"E_1", "E_2", "psi_1", "psi_2"}),
        ("none", {"E", "psi"}),
        ("psi", {"E", "psi_1", "psi_2"}),
    ],
)
def test_per_section_reaches_the_fit(example, tmp_path, capsys, option, names):
    root, argv, _ = example
    out = tmp_path / "cal.toml"
    data = root / argv[2]
    cmd = ["calibrate", "--robot", "fea-2", "--data", str(data), "--params", "E,psi"]
    code = main([*cmd, "--per-section", option, "--out", str(out)])
    assert code == 0, capsys.readouterr()
    with open(out, "rb") as fh:
        table = tomllib.load(fh)["calibration"]["parameters"]
    assert set(table) == names


def test_parse_per_section():
    assert parse_per_section("psi") == ("psi",)
    assert parse_per_section(" e, PSI ,psi") == ("E", "psi")
    assert parse_per_section("I,mu") == ("I", "mu")
    assert parse_per_section("all") is True
    assert parse_per_section("None") is False
    with pytest.raises(SoftshapeError, match=r"unknown parameter 'Young'"):
        parse_per_section("E,Young")


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("bogus", "--per-section = 'bogus': unknown parameter 'bogus'"),
        ("E,psi_chamber", "unknown parameter 'psi_chamber'"),
        (",", "--per-section = ',': empty"),
    ],
)
def test_per_section_errors_exit_2(tmp_path, capsys, value, expected):
    argv = ["calibrate", "--robot", "fea-2", "--data", str(tmp_path), "--out", "x.toml"]
    assert main([*argv, f"--per-section={value}"]) == 2
    err = capsys.readouterr().err
    assert expected in err and "expected comma-separated names among E, psi, I, mu" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--out", "x.toml"], "--data required"),
        (["--data", "runs"], "--out required"),
        ([], "--data and --out required"),
        (["--write-example", "ex", "--out", "x.toml"], "--out not used"),
    ],
)
def test_missing_or_conflicting_options_exit_2(tmp_path, monkeypatch, capsys, argv, expected):
    monkeypatch.chdir(tmp_path)
    assert main(["calibrate", "--robot", "fea-2", *argv]) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert not (tmp_path / "ex").exists()
