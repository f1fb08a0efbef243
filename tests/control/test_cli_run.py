"""``softshape run``: options, JSON summary, trajectory files, drivers and sensors, errors.

The command is registered in ``softshape.cli.main._COMMANDS`` by the project; these tests add
it there for the duration of a test, so they work before and after.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import softshape.cli.main as cli_main
from softshape import load_robot
from softshape.control.controller import read_log
from softshape.control.trajectory import Trajectory
from softshape.mechanics.loads import Loads

MOTIVE = Path(__file__).resolve().parents[1] / "data" / "motive"
KEYS = (
    "rate_hz",
    "latency_p50_s",
    "latency_p99_s",
    "latency_max_s",
    "missed_deadlines",
    "sme_m",
    "saturations",
    "vented",
)


@pytest.fixture(autouse=True)
def _run_registered(monkeypatch):
    if "run" not in cli_main._COMMANDS:
        monkeypatch.setattr(cli_main, "_COMMANDS", (*cli_main._COMMANDS, "run"))


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    code = cli_main.main(["run", *argv, "--json", "--quiet"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_demo_closed_loop_json(capsys, tmp_path):
    log = tmp_path / "run.csv"
    code, d = run_json(
        capsys,
        "--robot",
        "fea-2",
        "--sim-clock",
        "--mismatch",
        "0.2",
        "--no-gravity",
        "--duration",
        "3",
        "--log",
        str(log),
    )
    assert code == 0
    for k in KEYS:
        assert k in d
    assert d["rate_hz"] == pytest.approx(500.0)
    assert d["vented"] is True and d["missed_deadlines"] == 0
    assert d["sme_source"] == "plant" and d["measurements"] > 300
    assert d["sme_m"] is not None and d["sme_m"] < 0.005 * 0.12
    lg = read_log(log)
    assert len(lg["cycle"]) == d["n_cycles"]  # one row per cycle (the last one vented)
    assert "vent" in lg["flags"][-1]
    assert "cmd_P1_pa" in lg and "meas_P2_pa" in lg


def test_open_loop_misses_with_a_mismatch(capsys):
    code, d = run_json(
        capsys,
        "--robot",
        "fea-2",
        "--sim-clock",
        "--mismatch",
        "0.2",
        "--no-gravity",
        "--sensor",
        "none",
        "--duration",
        "1.9",  # the first pose (reached at 1 s, held to 2 s)
    )
    assert code == 0 and d["sme_m"] > 0.005 * 0.12 and d["measurements"] == 0


def test_targets_file_and_table_output(capsys, tmp_path):
    robot = load_robot("cbha")
    no = Loads(gravity=(0.0, 0.0, 0.0))
    keys = [
        robot.forward(np.asarray(P, float), loads=no).points(400)
        for P in ([0] * 6, [40e3, 0, 0, 0, 40e3, 0])
    ]
    path = Trajectory.from_points([0.0, 0.5], keys).write_csv(tmp_path / "traj.csv")
    code = cli_main.main(
        ["run", "--robot", "cbha", "--targets", str(path), "--sim-clock", "--no-gravity"]
    )
    out = capsys.readouterr().out
    assert code == 0
    for text in ("achieved rate", "latency p50 / p99 / max", "missed deadlines", "final SME"):
        assert text in out
    assert "10 s for a single target" not in out


def test_motive_sensor_replay(capsys):
    code, d = run_json(
        capsys,
        "--robot",
        "fea-2",
        "--sim-clock",
        "--no-gravity",
        "--duration",
        "0.5",
        "--sensor",
        f"motive:{MOTIVE / 'finger_mm_v123.csv'}",
        "--markers",
        "M1,M2,M3,M4",
        "--marker-s-mm",
        "0,30,60,90",
    )
    assert code == 0 and d["measurements"] == 12  # the 12 frames of the take, once


@pytest.mark.skipif(
    importlib.util.find_spec("serial") is None or not hasattr(os, "openpty"),
    reason="pyserial and pseudo-terminals needed",
)
def test_fake_device_driver(capsys, tmp_path):
    # real bytes cross the pseudo-terminal, the loop is timed by the simulated clock: the run
    # is the simulated driver's, command for command
    opts = ["--robot", "fea-2", "--sim-clock", "--duration", "1.2", "--sensor", "none"]
    opts += ["--no-gravity"]
    code, d = run_json(capsys, *opts, "--driver", "fake", "--log", str(tmp_path / "fake.csv"))
    assert code == 0 and d["stop_reason"] == "completed" and d["success"]
    assert d["vented"] and d["n_control_cycles"] == 600  # 1.2 s at 500 Hz
    assert d["sme_source"] == "none" and d["sme_m"] is None
    code_s, ds = run_json(capsys, *opts, "--driver", "sim", "--log", str(tmp_path / "sim.csv"))
    assert code_s == 0 and ds["stop_reason"] == "completed"
    assert d["n_cycles"] == ds["n_cycles"] > 600  # and the same ramp-down at the end
    fake, sim = read_log(tmp_path / "fake.csv"), read_log(tmp_path / "sim.csv")
    for col in ("cycle", "time_s", "cmd_P1_pa", "cmd_P2_pa"):
        np.testing.assert_array_equal(fake[col], sim[col])
    assert d["held_cycles"] == 0 and np.max(fake["cmd_P1_pa"]) > 10e3
    # each acknowledgement carries the chamber pressure the device's regulators reached one
    # period (4 time constants) after the previous command: within their 2 % accuracy where
    # that command was steady (rounded to pascals)
    cmd, meas = fake["cmd_P1_pa"], fake["meas_P1_pa"]
    k = np.flatnonzero((cmd[1:-2] == cmd[:-3]) & (cmd[1:-2] > 1e3)) + 2
    assert k.size >= 50
    assert np.all(np.abs(meas[k] - cmd[k - 1]) <= 0.02 * cmd[k - 1] + 1.0)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--driver", "usb"], "--driver = 'usb'"),
        (["--driver", "fake", "--sensor", "sim"], "--sensor sim needs --driver sim"),
        (["--sensor", "camera"], "--sensor = 'camera'"),
        (["--targets", "no-such-file.csv"], "trajectory file no-such-file.csv: file not found"),
        (["--rate", "0"], "--rate"),
        (["--mismatch", "-2"], "--mismatch"),
        (["--driver", "fake", "--mismatch", "0.2"], "apply to --driver sim only"),
        (["--driver", "serial:/dev/null", "--sim-clock"], "--sim-clock needs --driver sim"),
        (["--marker-s-mm", "a,b", "--sensor", "motive:x.csv"], "no such file|--marker-s-mm"),
        (["--sensor", "motive:no-such-take.csv"], "no-such-take.csv"),
        (
            ["--driver", "serial:/nonexistent/tty", "--sensor", "none"],
            "--driver = 'serial:/nonexistent/tty': cannot open serial port",
        ),
    ],
)
def test_errors_exit_2_with_a_message(capsys, argv, match):
    code = cli_main.main(["run", "--robot", "fea-2", "--quiet", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert re.search(match, err), err
    assert "Traceback" not in err


def test_serial_driver_without_pyserial_names_the_extra(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "serial", None)  # pyserial not installed
    code = cli_main.main(["run", "--robot", "fea-2", "--quiet", "--driver", "serial:/dev/ttyX"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "pip install 'softshape[hardware]'" in err, err


def test_demo_with_gravity_does_not_hold(capsys):
    # the default loads (the robot's own weight): every node of the demonstration is valid
    opts = ["--robot", "fea-2", "--sim-clock", "--duration", "1.5", "--sensor", "none"]
    code, d = run_json(capsys, *opts)
    assert code == 0 and d["stop_reason"] == "completed"
    assert d["plan"]["invalid_nodes"] == 0 and d["held_cycles"] == 0
    assert not any("holding" in m for m in d["messages"]), d["messages"]
