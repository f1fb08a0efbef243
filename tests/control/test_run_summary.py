"""What a run reports: held targets are not a plain success, cycle counts add up, SME times.

Every run uses the simulated clock (deterministic, as fast as the machine allows).
"""

from __future__ import annotations

import numpy as np

from softshape import RunStatus
from softshape.control.controller import Controller, read_log
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import Trajectory
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))


def _straight(robot, n: int = 21) -> np.ndarray:
    # the docs' straight fea-2 along +x [m]
    return np.column_stack([np.linspace(0.0, robot.length_m, n), np.zeros(n), np.zeros(n)])


def test_a_run_that_held_on_an_invalid_keyframe_is_not_a_success(fea2, tmp_path):
    a = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(400)
    nan = np.full_like(a, np.nan)
    traj = Trajectory.from_points([0.0, 1.0, 2.0, 3.0], [a, a, nan, a])
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD)
    s = ctl.run(traj, duration_s=3.5, end="hold")
    assert s.held_cycles > 0 and s.stop_reason == "completed"
    assert s.status == RunStatus.TARGETS_HELD and not s.success
    # keyframe 3 is invalid, and so are the 4 blended nodes on each side of it
    assert s.message == (
        f"completed, but held the last safe command for {s.held_cycles} of "
        f"{s.n_control_cycles} control cycles: 1 of 4 keyframe(s) and 8 interpolated node(s) "
        "between keyframes of the plan are invalid targets (out of reach within the pressure "
        "bounds, non-finite or rejected by the inverse; the messages say which and why)"
    )
    d = s.to_dict()
    assert d["status_name"] == "TARGETS_HELD" and d["status"] == 5 and not d["success"]


def test_a_straight_finger_under_gravity_is_held_and_reported(fea2):
    # the docs' first trajectory: straight is out of reach when the finger sags
    loads = fea2.default_loads()
    sim = SimulatedRobot(fea2, loads=loads, clock="sim")
    s = Controller(fea2, sim, loads=loads).run(_straight(fea2), duration_s=0.2)
    assert s.status == RunStatus.TARGETS_HELD and not s.success
    assert s.held_cycles == s.n_control_cycles == 100
    assert "1 of 1 keyframe(s) of the plan are invalid" in s.message
    assert any("not reachable" in m for m in s.messages)
    # the same target without gravity is the rest shape: followed, a plain success
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    s = Controller(fea2, sim, loads=NO_LOAD).run(_straight(fea2), duration_s=0.2)
    assert s.status == RunStatus.COMPLETED and s.success and s.held_cycles == 0
    assert s.message == "completed"


def test_cycle_counts_add_up_by_phase(fea2, tmp_path):
    sim = SimulatedRobot(
        fea2, loads=NO_LOAD, clock="sim", residual_pa=[30e3, 0.0], time_constant_s=0.0
    )
    target = fea2.forward(np.array([40e3, 30e3]), loads=NO_LOAD).points(400)
    ctl = Controller(fea2, sim, loads=NO_LOAD, slew_pa_s=200e3)  # 400 Pa per cycle
    s = ctl.run(target, duration_s=0.4, log=tmp_path / "r.csv", end="ramp")
    assert s.success
    lg = read_log(tmp_path / "r.csv")
    phases = {p: int(np.sum(lg["phase"] == p)) for p in ("rampdown", "control", "rampend")}
    assert phases["rampdown"] == s.rampdown_cycles == 75  # 30 kPa at 400 Pa per cycle
    assert phases["control"] == s.n_control_cycles == 200  # 0.4 s at 500 Hz
    assert phases["rampend"] == s.rampend_cycles >= 100  # 40 kPa at 400 Pa per cycle
    assert s.n_cycles == s.rampdown_cycles + s.n_control_cycles + s.rampend_cycles
    assert s.n_cycles == len(lg["cycle"])
    d = s.to_dict()
    assert d["n_cycles"] == d["n_control_cycles"] + d["rampdown_cycles"] + d["rampend_cycles"]


def test_sme_over_time_starts_at_the_start_of_control(fea2):
    # the plant solved long before control starts (as a slow plan does in real time): its
    # shape is the start shape, reported at trajectory time 0, not at -1 s
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    sim.plant_solution()
    sim.clock.advance(1.0)
    ctl = Controller(fea2, sim, loads=NO_LOAD, sensor=SimulatedShapeSensor(sim))
    s = ctl.run(_straight(fea2), duration_s=0.3)
    assert s.success and s.sme_times_s.size >= 5
    assert s.sme_times_s[0] == 0.0 and np.all(np.diff(s.sme_times_s) >= 0.0)
    assert min(s.to_dict()["sme_over_time"]["time_s"]) == 0.0
