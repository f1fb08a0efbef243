"""The controller: feed-forward plan, closed loop against a mismatched plant, holds.

Every run uses the simulated clock (deterministic, as fast as the machine allows). Errors are
measured independently of the controller: the simulated plant's true centreline against the
target, at 400 points uniform in arc length (the SME of the paper).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softshape import load_robot
from softshape._validation import SoftshapeError
from softshape.control.controller import (
    Controller,
    ControlStopped,
    FeedForwardPlan,
    read_log,
)
from softshape.control.drivers import NullDriver
from softshape.control.integral import DT_MEAS_MAX_S, IntegralAction, marker_error, measurement_dt
from softshape.control.plan import damped_pinv
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import Trajectory
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))


def true_sme(sim: SimulatedRobot, target: np.ndarray) -> float:
    """SME of the plant now against target points (N, 3) uniform in arc length, 400 points."""
    L = sim.robot.length_m
    s = np.linspace(0.0, L, 400)
    c = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(target, axis=0), axis=1))])
    tgt = np.column_stack([np.interp(s * c[-1] / L, c, target[:, j]) for j in range(3)])
    return float(np.mean(np.linalg.norm(sim.true_points(s) - tgt, axis=1)))


def rod_target(robot, P, loads=NO_LOAD) -> np.ndarray:
    return robot.forward(np.asarray(P, float), loads=loads, model="rod").points(1001)


# ------------------------------------------------------------------------------ feed-forward


@pytest.mark.parametrize(
    ("name", "P"),
    [("fea-2", [33e3, 20e3]), ("cbha", [60e3, 0.0, 20e3, 0.0, 50e3, 10e3])],
)
def test_feed_forward_inverts_the_model_exactly(name, P):
    # unloaded rod shapes are chains of circular arcs: the PH-EB inverse through the section
    # end poses must return the pressures that made them
    robot = load_robot(name)
    sim = SimulatedRobot(robot, loads=NO_LOAD, clock="sim")
    ctl = Controller(robot, sim, loads=NO_LOAD)
    plan = ctl.plan(rod_target(robot, P))
    assert isinstance(plan, FeedForwardPlan) and plan.n_nodes == 1 and plan.n_invalid == 0
    # the smallest pressures that give the shape: the same moments (three bellows at 120
    # degrees may trade a common mode), here exactly the generating pressures
    np.testing.assert_allclose(plan.pressures_pa[0], P, atol=2e-4 * 150e3)


@pytest.mark.parametrize(
    ("name", "P"),
    [("fea-2", [40e3, 15e3]), ("cbha", [0.0, 45e3, 22.5e3, 22.5e3, 0.0, 45e3])],
)
def test_target_fit_modes_agree(name, P):
    robot = load_robot(name)
    sim = SimulatedRobot(robot, loads=NO_LOAD, clock="sim")
    tgt = rod_target(robot, P)
    p_poses = Controller(robot, sim, loads=NO_LOAD).plan(tgt).pressures_pa[0]
    p_fit = Controller(robot, sim, loads=NO_LOAD, target_fit="fit").plan(tgt).pressures_pa[0]
    np.testing.assert_allclose(p_fit, p_poses, atol=1e-3 * 150e3)
    np.testing.assert_allclose(p_fit, P, atol=1e-3 * 150e3)


def test_plan_nodes_interpolate_the_trajectory(fea2):
    a = rod_target(fea2, [0.0, 0.0])
    b = rod_target(fea2, [40e3, 30e3])
    traj = Trajectory.from_points([0.0, 1.0], [a, b])
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD, ff_substeps=3)
    plan = ctl.plan(traj)
    np.testing.assert_allclose(plan.times_s, [0.0, 0.25, 0.5, 0.75, 1.0])
    assert plan.n_invalid == 0
    # each node's feed-forward is the inverse of the interpolated target (independent call)
    for t, p in zip(plan.times_s, plan.pressures_pa, strict=True):
        ref = Controller(fea2, sim, loads=NO_LOAD).plan(traj.points_at(t)).pressures_pa[0]
        np.testing.assert_allclose(p, ref, rtol=1e-9, atol=1e-6)
    # monotone between straight and bent (blended curvatures)
    assert np.all(np.diff(plan.pressures_pa, axis=0) > 0)


def test_bad_targets_make_invalid_nodes_with_reasons(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD, ff_substeps=0)
    good = rod_target(fea2, [20e3, 20e3])
    far = good + np.array([5.0, 0.0, 0.0])  # 5 m away from the base
    nan = good.copy()
    nan[40] = np.nan
    s = np.linspace(0, fea2.length_m, 200)
    curl = np.c_[np.sin(150 * s) / 150, -(1 - np.cos(150 * s)) / 150, 0 * s]  # 150 /m
    plan = ctl.plan(Trajectory.from_points([0, 1, 2, 3, 4], [good, far, nan, curl, good]))
    assert plan.valid.tolist() == [True, False, False, False, True]
    text = " ".join(plan.messages)
    assert "keyframe 2" in text and "from the robot's base" in text
    assert "keyframe 3" in text and "non-finite" in text
    assert "keyframe 4" in text and "not reachable" in text


def test_damped_pseudo_inverse():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(12, 3))
    span = np.array([1.0, 2.0, 0.5])
    np.testing.assert_allclose(damped_pinv(J, span, 0.0), np.linalg.pinv(J), atol=1e-12)
    # damping shrinks the gain along weak directions only
    J[:, 2] = 1e-6 * J[:, 0]
    G = damped_pinv(J, np.ones(3), 0.02)
    assert np.all(np.isfinite(G)) and np.abs(G).max() < 1e3


# ------------------------------------------------------------------------------ closed loop


def _run(robot, target, *, closed, mismatch=0.2, duration=2.0, seed=0, **sensor_kw):
    sim = SimulatedRobot(robot, loads=NO_LOAD, stiffness_scale=1 + mismatch, clock="sim", seed=seed)
    sensor = SimulatedShapeSensor(sim, seed=seed + 1, **sensor_kw) if closed else None
    ctl = Controller(robot, sim, loads=NO_LOAD, sensor=sensor)
    summary = ctl.run(target, duration_s=duration, end="hold")
    assert summary.stop_reason == "completed" and summary.success
    return sim, ctl, summary


@pytest.mark.parametrize(
    ("name", "P"),
    [("fea-2", [40e3, 25e3]), ("cbha", [75e3, 37.5e3, 0.0, 0.0, 60e3, 30e3])],
)
def test_closed_loop_beats_open_loop_with_a_stiffer_plant(name, P):
    robot = load_robot(name)
    target = rod_target(robot, P)  # reachable: the model's own shape
    L = robot.length_m
    sim_o, _, s_o = _run(robot, target, closed=False)
    sim_c, ctl, s_c = _run(robot, target, closed=True)
    sme_open, sme_closed = true_sme(sim_o, target), true_sme(sim_c, target)
    assert sme_open > 0.005 * L  # 20 % stiffer: open loop misses
    assert sme_closed <= 0.005 * L  # the integral action reaches the target
    assert sme_closed < 0.2 * sme_open
    # the controller's own SME (plant truth at 21 points) tells the same story
    assert s_c.sme_m <= 0.005 * L and s_o.sme_m > 0.005 * L
    assert s_c.measurements >= 200 and s_c.stop_reason == "completed"
    if name == "fea-2":  # one chamber per section: the stiffer plant needs more pressure
        assert np.all(ctl.integral_pa > 0)


def test_closed_loop_with_occlusions_and_latency(fea2):
    target = rod_target(fea2, [40e3, 25e3])
    sim, _, _ = _run(
        fea2, target, closed=True, occlusion_probability=0.3, latency_s=0.01, duration=3.0
    )
    assert true_sme(sim, target) <= 0.005 * fea2.length_m


def test_closed_loop_along_a_trajectory_and_log(fea2, tmp_path):
    keys = [rod_target(fea2, P) for P in ([0, 0], [30e3, 10e3], [10e3, 35e3])]
    traj = Trajectory.from_points([0.0, 1.0, 2.5], keys)
    sim = SimulatedRobot(fea2, loads=NO_LOAD, stiffness_scale=1.2, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD, sensor=SimulatedShapeSensor(sim))
    log = tmp_path / "run.csv"
    s = ctl.run(traj, duration_s=4.0, log=log, end="hold")
    assert s.stop_reason == "completed" and s.missed_deadlines == 0
    assert true_sme(sim, keys[-1]) <= 0.005 * fea2.length_m
    lg = read_log(log)
    assert len(lg["cycle"]) == s.n_cycles == 2000
    np.testing.assert_array_equal(lg["cycle"], np.arange(s.n_cycles))
    np.testing.assert_allclose(np.diff(lg["time_s"]), 1 / 500, atol=1e-6)
    assert {"cmd_P1_pa", "meas_P2_pa", "latency_s", "sme_m", "sme_true_m", "flags"} <= set(lg)
    assert np.sum(np.char.find(lg["flags"], "meas") >= 0) == s.measurements
    # SME history over time decreases at the end of each hold
    t, h = s.sme_times_s, s.sme_history_m
    assert h[np.searchsorted(t, 3.9)] < 0.005 * fea2.length_m


def test_hold_on_an_invalid_keyframe(fea2, tmp_path):
    a = rod_target(fea2, [20e3, 20e3])
    nan = np.full_like(a, np.nan)
    traj = Trajectory.from_points([0.0, 1.0, 2.0, 3.0], [a, a, nan, a])
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim", record=True)
    ctl = Controller(fea2, sim, loads=NO_LOAD)
    s = ctl.run(traj, duration_s=3.5, log=tmp_path / "h.csv", end="hold")
    assert s.stop_reason == "completed"
    lg = read_log(tmp_path / "h.csv")
    held = np.char.find(lg["flags"], "hold") >= 0
    # held from t = 1 s (leaving the last valid node towards the invalid keyframe) to 3 s
    tt = lg["traj_s"][held]
    assert tt.min() == pytest.approx(1.0, abs=0.21) and tt.max() == pytest.approx(3.0, abs=0.21)
    cmd = np.c_[lg["cmd_P1_pa"], lg["cmd_P2_pa"]]
    assert np.ptp(cmd[held], axis=0).max() == 0.0  # exactly the last safe command
    assert s.held_cycles == int(held.sum()) and any("holding" in m for m in s.messages)


def test_step_api_and_summary(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD, rate_hz=250.0)
    plan = ctl.start(rod_target(fea2, [30e3, 30e3]))
    assert plan.n_nodes == 1 and ctl.running
    for _ in range(100):
        sim.clock.advance(1 / 250)
        ctl.step()
    s = ctl.finish()
    assert s.stop_reason == "completed"
    assert s.n_cycles == 100 and s.rate_hz == pytest.approx(250.0)
    assert s.vented and sim.n_vents == 1 and not ctl.running
    d = s.to_dict()
    for key in (
        "rate_hz",
        "latency_p50_s",
        "latency_p99_s",
        "latency_max_s",
        "missed_deadlines",
        "sme_m",
        "saturations",
        "vented",
    ):
        assert key in d
    with pytest.raises(SoftshapeError, match="no session"):
        ctl.step()


def test_step_raises_when_the_run_ends(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD, slew_pa_s=1e6)
    ctl.start(rod_target(fea2, [30e3, 30e3]))
    ctl._duration = 0.1
    with pytest.raises(ControlStopped) as info:
        for _ in range(1000):
            sim.clock.advance(2e-3)
            ctl.step()
    assert info.value.reason == "completed" and sim.n_vents == 1


def test_constructor_checks(fea2, cbha):
    sim = SimulatedRobot(fea2, clock="sim")
    with pytest.raises(SoftshapeError, match="one channel per chamber"):
        Controller(cbha, sim)
    with pytest.raises(SoftshapeError, match="method"):
        Controller(fea2, sim, method="magic")
    with pytest.raises(SoftshapeError, match="watchdog_s"):
        Controller(fea2, sim, watchdog_s=1e-3)
    with pytest.raises(SoftshapeError, match="slew_pa_s"):
        Controller(fea2, sim, slew_pa_s=[1.0, -1.0])
    with pytest.raises(SoftshapeError, match="not a PressureDriver"):
        Controller(fea2, object())
    with pytest.raises(SoftshapeError, match="not a ShapeSensor"):
        Controller(fea2, sim, sensor=object())
    for bad in (-1, 2.0, True):
        with pytest.raises(SoftshapeError, match=r"ff_substeps = .*: expected an integer >= 0"):
            Controller(fea2, sim, ff_substeps=bad)
    with pytest.raises(SoftshapeError, match="the driver's maximum -1 Pa is below the chamber"):
        IntegralAction.of(fea2, [-1.0, 10e3], ki=1.0, damping=0.02)
    # driver bounds stricter than the robot's are honoured
    ctl = Controller(fea2, NullDriver(2, max_pressure_pa=30e3))
    np.testing.assert_array_equal(ctl.hi, [30e3, 30e3])
    assert math.isclose(ctl.period_s, 2e-3)


def test_anti_windup_recovers_at_once_after_saturation(fea2):
    # keyframe A needs 95 % of the maximum on the model: the 20 % stiffer plant would need
    # 114 %, so the command saturates for 2 s; then the target jumps to B (30 %), reachable.
    # Without anti-windup the integral would have grown all along A and would overshoot B.
    a = rod_target(fea2, [52e3, 52e3])
    b = rod_target(fea2, [16e3, 16e3])
    traj = Trajectory.from_points([0.0, 2.0, 2.0], [a, a, b])
    sim = SimulatedRobot(fea2, loads=NO_LOAD, stiffness_scale=1.2, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD, sensor=SimulatedShapeSensor(sim), ki=10.0)
    seen: dict[str, np.ndarray] = {}

    def on_cycle(k: int) -> None:
        if k == 990:  # t = 1.98 s, saturated on A
            seen["z"] = ctl.integral_pa

    s = ctl.run(traj, duration_s=2.6, end="hold", on_cycle=on_cycle)
    assert s.stop_reason == "completed" and s.saturations > 0
    ff_a = ctl.last_plan.pressures_pa[0]
    assert np.all(ff_a + seen["z"] <= ctl.hi + 1e-6)  # the integral stopped at the bound
    # 0.6 s after the jump (the slew from 55 kPa takes 0.07 s) B is reached
    assert true_sme(sim, b) <= 0.005 * fea2.length_m


def test_marker_error_ignores_occluded_markers_and_dt_is_bounded():
    tgt = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    meas = tgt + np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [np.nan, 0.0, 0.0]])
    err = marker_error(meas, tgt)
    np.testing.assert_array_equal(err.visible, [True, True, False])
    assert err.sme_m == pytest.approx(2.5)  # (0 + 5) / 2, the occluded marker left out
    none = marker_error(np.full((3, 3), np.nan), tgt)
    assert not none.any_visible and math.isnan(none.sme_m)
    assert measurement_dt(1.0, None) == 0.0
    assert measurement_dt(1.0, 0.99) == pytest.approx(0.01)
    assert measurement_dt(1.0, 1.5) == 0.0
    assert measurement_dt(10.0, 0.0) == DT_MEAS_MAX_S
