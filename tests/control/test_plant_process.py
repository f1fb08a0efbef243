"""The simulated plant solved in a worker process: the same equilibria as in-process, never
waited for in a cycle, stamped with the time of their pressures; refused on a simulated clock.
Real waits here are bounded polls (no timing is asserted)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import softshape.cli.main as cli_main
from softshape._validation import SoftshapeError
from softshape.control.clock import SimClock
from softshape.control.plant_process import ProcessPlantRobot
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))


def test_worker_equilibria_match_the_in_process_plant(fea2):
    s = np.linspace(0.0, fea2.length_m, 7)
    ref = SimulatedRobot(fea2, loads=NO_LOAD, stiffness_scale=1.2, time_constant_s=0.0, clock="sim")
    with ProcessPlantRobot(fea2, loads=NO_LOAD, stiffness_scale=1.2, time_constant_s=0.0) as sim:
        start = sim.true_points(s, fresh=False)  # the start shape, solved in-process
        np.testing.assert_allclose(start, ref.true_points(s), atol=1e-12)
        for p in ([30e3, 10e3], [0.0, 40e3]):
            sim.set_pressures(p)
            ref.set_pressures(p)
            t_cmd = sim.clock.now()
            first = sim.true_points(s)  # asks, does not wait: still the previous shape
            assert first.shape == (7, 3)
            t_end = time.monotonic() + 30.0
            while sim.plant_time_s < t_cmd and time.monotonic() < t_end:
                time.sleep(0.001)
                sim.true_points(s, fresh=False)
            got = sim.true_points(s, fresh=False)
            # the worker's centreline, sampled at 401 points, interpolated linearly
            np.testing.assert_allclose(got, ref.true_points(s), atol=2e-6)
        assert sim.n_requests == sim.n_replies == 2
        sen = SimulatedShapeSensor(sim, noise_m=0.0, rate_hz=np.inf)
        m = sen.capture()
        assert m.time_s == sim.plant_time_s  # stamped with the plant's time, not "now"
        with pytest.raises(SoftshapeError, match="another process"):
            sim.plant_solution()
    assert not sim._proc.is_alive()


def test_refused_on_a_simulated_clock(fea2, capsys, monkeypatch):
    with pytest.raises(SoftshapeError, match="real time"):
        ProcessPlantRobot(fea2, clock=SimClock())
    if "run" not in cli_main._COMMANDS:
        monkeypatch.setattr(cli_main, "_COMMANDS", (*cli_main._COMMANDS, "run"))
    argv = ["run", "--robot", "fea-2", "--quiet", "--sim-clock", "--sim-plant", "process"]
    assert cli_main.main(argv) == 2
    assert "--sim-plant process needs" in capsys.readouterr().err
