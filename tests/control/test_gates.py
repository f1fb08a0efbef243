"""Plausibility gates of measured shapes, and the fixes around the Motive replay: recorded
exports that cannot be the robot stop the run vented with a hint, the plant truth keeps
being measured with a Motive sensor, a short take is reported, column types are chosen.

Every run uses the simulated clock (deterministic)."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

import softshape.cli.main as cli_main
import softshape.control.setup as setup_mod
from softshape._status import RunStatus
from softshape._validation import SoftshapeError
from softshape.control.clock import SimClock
from softshape.control.controller import Controller
from softshape.control.fake_device import FakeDevice
from softshape.control.gates import PlausibilityGate
from softshape.control.sensors import MotiveCsvSensor
from softshape.control.setup import make_driver, make_sensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import Trajectory
from softshape.mechanics.loads import Loads
from softshape.models.plausibility import PLAUSIBILITY_HINT, envelope_excess_m

DATA = Path(__file__).resolve().parents[1] / "data"
WING = DATA / "motive_real" / "pathviewr_wing_markers_excerpt.csv"
RIGID = DATA / "motive_real" / "pathviewr_rigid_bodies_excerpt.csv"
FINGER = DATA / "motive" / "finger_mm_v123.csv"
NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))


@pytest.fixture(autouse=True)
def _run_registered(monkeypatch):
    if "run" not in cli_main._COMMANDS:
        monkeypatch.setattr(cli_main, "_COMMANDS", (*cli_main._COMMANDS, "run"))


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    code = cli_main.main(["run", "--robot", "fea-2", "--sim-clock", "--quiet", "--json", *argv])
    return code, json.loads(capsys.readouterr().out)


def true_sme(sim: SimulatedRobot, target: np.ndarray) -> float:
    """Mean distance of the plant's centreline to ``target`` (N, 3) at N arc lengths."""
    s = np.linspace(0.0, sim.robot.length_m, target.shape[0])
    return float(np.mean(np.linalg.norm(sim.true_points(s) - target, axis=1)))


def straight(robot, s):
    b = np.asarray(robot.base_position_m)
    t = np.asarray(robot.base_tangent)
    return b + np.outer(s, t)


# ------------------------------------------------------------------------------ the checks


def test_envelope_excess_is_the_distance_beyond_the_arc_length():
    p = np.array([[0.0, 0.0, 0.05], [0.0, 0.3, 0.4], [np.nan, np.nan, np.nan]])
    ex = envelope_excess_m(p, [0.1, 0.2, 0.1], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(ex[:2], [0.0, 0.3])
    assert math.isnan(ex[2])


def test_gate_accepts_the_robot_and_rejects_each_kind_of_implausible_shape(fea2):
    L = fea2.length_m
    s = np.linspace(L / 4, L, 4)
    ok = straight(fea2, s)
    gate = PlausibilityGate(fea2, max_rejections=3)
    assert gate.check(ok, s, time_s=0.0, predicted_m=ok).accepted
    # beyond the reach of the arc lengths (a unit error: metres read as millimetres)
    far = ok * 1000.0
    v = gate.check(far, s, time_s=0.01, predicted_m=ok)
    assert not v.accepted and v.check == "envelope"
    # within reach but far from the model's prediction (a wrong transform)
    mirrored = 2 * np.asarray(fea2.base_position_m) - ok
    v = gate.check(mirrored, s, time_s=0.02, predicted_m=ok)
    assert not v.accepted and v.check == "model" and v.model_distance_m > 0.5 * L
    assert gate.in_a_row == 2 and not gate.tripped
    # a jump faster than 20 robot lengths per second since the last accepted shape
    bent = ok.copy()
    bent[-1] = bent[-2] + 0.5 * (bent[-1] - bent[-2])
    v = gate.check(bent, s, time_s=0.0 + 1e-4, predicted_m=ok)
    assert not v.accepted and v.check == "speed"
    assert gate.tripped and gate.n_rejected == 3
    msg = gate.stop_message()
    assert "3 implausible measurements in a row" in msg and msg.endswith(PLAUSIBILITY_HINT)
    # the same jump, slowly: accepted, and it resets the count
    assert gate.check(bent, s, time_s=1.0, predicted_m=ok).accepted and gate.in_a_row == 0
    # nothing visible: nothing to judge
    hidden = np.full_like(ok, np.nan)
    assert gate.check(hidden, s, time_s=2.0).accepted and gate.n_rejected == 3


def test_gate_arguments_are_checked(fea2):
    with pytest.raises(SoftshapeError, match="max_rejections"):
        PlausibilityGate(fea2, max_rejections=0)
    with pytest.raises(SoftshapeError, match="max_model_distance_m"):
        PlausibilityGate(fea2, max_model_distance_m=-1.0)
    with pytest.raises(SoftshapeError, match="gate"):
        Controller(fea2, SimulatedRobot(fea2, clock=SimClock()), gate="on")


# ------------------------------------------------------------------------------ runs


def test_real_marker_take_stops_the_run_vented_with_the_hint(capsys):
    # a recorded bird-wing take replayed as the finger's markers: hundreds of mm away
    code, d = run_json(capsys, "--duration", "2", "--sensor", f"motive:{WING}")
    assert code == 1 and not d["success"] and d["vented"]
    assert d["status"] == int(RunStatus.IMPLAUSIBLE_MEASUREMENT)
    assert "10 implausible measurements in a row" in d["stop_reason"]
    assert d["stop_reason"].endswith(PLAUSIBILITY_HINT)
    assert d["measurements"] == 10  # stopped at the tenth, none used
    assert any("rejected as implausible" in m for m in d["messages"])


def test_rejections_leave_the_integral_and_the_gate_can_be_turned_off(fea2):
    def run(gate):
        sim = SimulatedRobot(fea2, loads=NO_LOAD, clock=SimClock())
        sen = MotiveCsvSensor(WING, fea2, mode="stepped")
        ctl = Controller(fea2, sim, loads=NO_LOAD, sensor=sen, gate=gate, ki=10.0)
        target = fea2.forward([30e3, 10e3], loads=NO_LOAD, model="rod").points(1001)
        return ctl, ctl.run(target, duration_s=0.05, end="vent")

    ctl, s = run(PlausibilityGate(fea2, max_rejections=1000))
    assert s.success and s.measurements == 25
    np.testing.assert_array_equal(ctl.integral_pa, 0.0)  # every measurement rejected
    assert any("25 measurement(s) rejected" in m for m in s.messages)
    ctl, s = run(False)
    assert s.success and np.any(ctl.integral_pa != 0.0)  # used: the integral moved


def test_motive_sensor_with_the_simulated_plant_keeps_measuring_the_truth(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock=SimClock())
    sen = MotiveCsvSensor(FINGER, fea2, markers=["M1", "M2", "M3", "M4"])
    # ki = 0: the take's markers (another motion) must not move the pressures
    ctl = Controller(fea2, sim, loads=NO_LOAD, sensor=sen, gate=False, ki=0.0)
    keys = [
        fea2.forward(P, loads=NO_LOAD, model="rod").points(1001) for P in ([0, 0], [30e3, 10e3])
    ]
    s = ctl.run(Trajectory.from_points([0.0, 0.5], keys), duration_s=1.0, end="hold")
    assert s.success and s.sme_source == "plant" and s.measurements == 12
    ok = np.isfinite(s.sme_history_m)
    h, t = s.sme_history_m[ok], s.sme_times_s[ok]
    moving = h[t < 0.5]  # while the target moves, every sample differs (not frozen)
    assert h.size >= 15 and moving.size >= 8 and np.unique(moving).size == moving.size
    assert h[-1] == pytest.approx(true_sme(sim, keys[1]), rel=0.05)  # the plant at the end
    # the take (12 frames, 0.1 s) is shorter than the run: said
    ended = [m for m in s.messages if "Motive take" in m and "ended" in m]
    assert len(ended) == 1 and "feed-forward" in ended[0], s.messages


def test_rigid_body_take_needs_the_column_type(capsys):
    code = cli_main.main(
        ["run", "--robot", "fea-2", "--sim-clock", "--quiet", "--sensor", f"motive:{RIGID}"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "--motive-types" in err and "Rigid Body" in err, err
    code, d = run_json(
        capsys, "--duration", "1", "--sensor", f"motive:{RIGID}", "--motive-types", "Rigid Body"
    )
    # read now; the three rigid bodies of the take are metres from the finger
    assert code == 1 and d["status"] == int(RunStatus.IMPLAUSIBLE_MEASUREMENT)
    assert " m from the base" in d["stop_reason"]


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--motive-types", " , "], "--motive-types"),
        (["--gate-mm", "0"], "--gate-mm"),
        (["--gate-rejections", "0"], "--gate-rejections"),
    ],
)
def test_gate_option_errors_exit_2(capsys, argv, match):
    code = cli_main.main(["run", "--robot", "fea-2", "--quiet", "--sim-clock", *argv])
    err = capsys.readouterr().err
    assert code == 2 and re.search(match, err) and "Traceback" not in err, err


# ------------------------------------------------------------------------------ item: vented


@pytest.mark.skipif(
    importlib.util.find_spec("serial") is None or not hasattr(os, "openpty"),
    reason="pyserial and pseudo-terminals needed",
)
@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("motive:no-such-take.csv", "No such file"),
        (f"motive:{Path(__file__)}", "not a Motive CSV export"),
        (f"motive:{RIGID}", "--motive-types"),
    ],
)
def test_a_sensor_that_cannot_open_leaves_the_device_vented(fea2, monkeypatch, spec, match):
    devices: list[FakeDevice] = []

    class Recorded(FakeDevice):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            devices.append(self)

    monkeypatch.setattr(setup_mod, "FakeDevice", Recorded)
    clock = SimClock()
    with pytest.raises(SoftshapeError, match=match), contextlib.ExitStack() as stack:
        drv = make_driver("fake", fea2, loads=NO_LOAD, clock=clock, stack=stack)
        drv.set_pressures([10e3, 0.0])
        make_sensor(spec, fea2, drv)
    (dev,) = devices
    assert dev.n_vents >= 1 and not dev.running
    assert dev.received_lines[-1].startswith(b"VENT ")


def test_motive_transform_options(capsys):
    # the take's base marker M1 sits at (120, 35, -80) mm in Motive's frame, the finger's base
    # at the world origin: the explicit transform equals the default one
    argv = ["--duration", "0.3", "--sensor", f"motive:{FINGER}", "--no-gravity"]
    argv += ["--markers", "M1,M2,M3,M4", "--marker-s-mm", "0,30,60,90"]
    _, default = run_json(capsys, *argv)
    code, given = run_json(
        capsys, *argv, "--motive-rotation", "identity", "--motive-translation-mm=-120,-35,80"
    )
    assert code == 0 and given["sme_sensor_m"] == default["sme_sensor_m"] is not None
    # a half turn about Y puts the markers behind the base: a different marker error
    _, turned = run_json(capsys, *argv, "--motive-rotation", "0,0,1,0")
    assert turned["sme_sensor_m"] != default["sme_sensor_m"]
    code = cli_main.main(["run", "--robot", "fea-2", "--quiet", "--motive-rotation", "1,2,3"])
    assert code == 2 and "--motive-rotation" in capsys.readouterr().err
