"""The simulated robot (regulators + rod plant), the clocks and the shape sensors."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from softshape._validation import SoftshapeError
from softshape.control.drivers import DriverClosedError, PressureDriver, PressureRangeError
from softshape.control.sensors import (
    MotiveCsvSensor,
    ShapeMeasurement,
    ShapeSensor,
    SimulatedShapeSensor,
    motive_rotation_for,
)
from softshape.control.simulated import RealClock, SimClock, SimulatedRobot, mismatched_robot
from softshape.io.motive import Y_UP_TO_Z_UP
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))
MOTIVE = Path(__file__).resolve().parents[1] / "data" / "motive"


# ------------------------------------------------------------------------------ clocks


def test_sim_clock_moves_only_when_told():
    c = SimClock(1.0)
    assert c.now() == 1.0
    c.sleep_until(0.5)  # the past: no change
    assert c.now() == 1.0
    c.sleep_until(1.25)
    assert c.now() == 1.25
    c.advance(0.25)
    assert c.now() == 1.5
    with pytest.raises(SoftshapeError, match="dt_s"):
        c.advance(-1.0)


def test_sim_clock_fires_timers_at_their_due_times():
    c = SimClock()
    fired: list[tuple[str, float]] = []

    class Every:
        def __init__(self, name, first, period):
            self.name, self.next, self.period = name, first, period

        def due(self):
            return self.next

        def fire(self, now):
            fired.append((self.name, now))
            self.next += self.period

    a, b = Every("a", 0.1, 0.1), Every("b", 0.25, 1.0)
    c.add_timer(a)
    c.add_timer(b)
    c.advance(0.35)  # one move: the clock stops at every due time, in order
    assert fired == [("a", 0.1), ("a", 0.2), ("b", 0.25), ("a", pytest.approx(0.3))]
    assert c.now() == pytest.approx(0.35)
    c.remove_timer(a)
    c.sleep_until(1.3)
    assert fired[-1] == ("b", 1.25) and len(fired) == 5


def test_real_clock_never_returns_before_the_deadline():
    c = RealClock()
    for delay in (0.0, 1e-4, 2e-3):
        deadline = c.now() + delay
        c.sleep_until(deadline)
        assert time.perf_counter() >= deadline


# ------------------------------------------------------------------------------ regulators


def test_is_a_pressure_driver(fea2):
    sim = SimulatedRobot(fea2, clock="sim")
    assert isinstance(sim, PressureDriver)
    assert sim.n_channels == 2
    np.testing.assert_array_equal(sim.max_pressure_pa, [55e3, 55e3])


def test_first_order_step_response(fea2):
    tau = 0.5e-3
    sim = SimulatedRobot(fea2, clock="sim", time_constant_s=tau, accuracy=0.02, seed=7)
    g = sim.gains
    assert np.all(np.abs(g - 1.0) <= 0.02) and not np.allclose(g, 1.0)
    cmd = np.array([40e3, 10e3])
    ack = sim.set_pressures(cmd)
    np.testing.assert_allclose(ack.measured_pa, 0.0)  # measured at the command time
    for dt in (0.2e-3, 0.5e-3, 2e-3):
        sim.clock.sleep_until(dt)
        want = g * cmd * (1.0 - math.exp(-dt / tau))
        np.testing.assert_allclose(sim.read_pressures(), want, rtol=1e-12)
    # same seed, same gains; another seed, other gains
    assert np.array_equal(SimulatedRobot(fea2, clock="sim", seed=7).gains, g)
    assert not np.array_equal(SimulatedRobot(fea2, clock="sim", seed=8).gains, g)


def test_out_of_range_commands_are_refused_and_not_applied(fea2):
    sim = SimulatedRobot(fea2, clock="sim", time_constant_s=0.0, accuracy=0.0)
    sim.set_pressures([10e3, 10e3])
    for bad in ([60e3, 0.0], [-1.0, 0.0], [np.nan, 0.0]):
        with pytest.raises((PressureRangeError, SoftshapeError)):
            sim.set_pressures(bad)
    np.testing.assert_allclose(sim.setpoints_pa, [10e3, 10e3])


def test_residual_vent_close(fea2):
    sim = SimulatedRobot(fea2, clock="sim", residual_pa=[20e3, 5e3], time_constant_s=1e-3)
    np.testing.assert_allclose(sim.read_pressures(), [20e3, 5e3])
    assert sim.vent()
    sim.clock.sleep_until(0.02)
    np.testing.assert_allclose(sim.read_pressures(), np.array([20e3, 5e3]) * np.exp(-20.0))
    sim.close()
    sim.close()  # idempotent
    assert sim.closed and sim.n_vents == 2
    with pytest.raises(DriverClosedError):
        sim.set_pressures([0.0, 0.0])
    assert sim.vent() is False


# ------------------------------------------------------------------------------ plant


def test_plant_is_the_rod_model_under_the_regulated_pressures(cbha):
    sim = SimulatedRobot(cbha, loads=NO_LOAD, clock="sim", time_constant_s=0.0, seed=3)
    cmd = np.array([60e3, 0, 20e3, 0, 50e3, 10e3])
    sim.set_pressures(cmd)
    s = np.linspace(0, cbha.length_m, 9)
    ref = cbha.forward(cmd * sim.gains, loads=NO_LOAD, model="rod").at(s)
    np.testing.assert_allclose(sim.true_points(s), ref, atol=1e-9)


def test_mismatched_robot_scales_e_and_psi(fea2):
    m = mismatched_robot(fea2, stiffness_scale=1.2, psi_scale=0.9)
    for a, b in zip(fea2.sections, m.sections, strict=True):
        assert b.youngs_modulus_pa == pytest.approx(1.2 * a.youngs_modulus_pa)
        assert b.second_moment_m4 == a.second_moment_m4
    for a, b in zip(fea2.chambers, m.chambers, strict=True):
        assert b.psi_m3 == pytest.approx(0.9 * a.psi_m3)
    assert mismatched_robot(fea2) is fea2


def test_stiffer_plant_equals_the_model_at_lower_pressure(fea2):
    # unloaded, one chamber per section: u* = Psi P / ((E + P) I). With E -> 1.2 E the plant
    # at P bends like the model at P / 1.2 (P' (E + P) = P (1.2 E + P') => P' = P / 1.2).
    sim = SimulatedRobot(
        fea2, loads=NO_LOAD, clock="sim", stiffness_scale=1.2, time_constant_s=0.0, accuracy=0.0
    )
    P = np.array([45e3, 30e3])
    sim.set_pressures(P)
    s = np.linspace(0, fea2.length_m, 13)
    ref = fea2.forward(P / 1.2, loads=NO_LOAD, model="rod").at(s)
    np.testing.assert_allclose(sim.true_points(s), ref, atol=1e-8)
    # and it bends less than the model at P
    model = fea2.forward(P, loads=NO_LOAD, model="rod").at(s)
    assert np.linalg.norm(model[-1] - sim.true_points(s)[-1]) > 5e-3


def test_shape_noise_statistics(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim", shape_noise_m=0.5e-3, seed=11)
    s = np.linspace(0, fea2.length_m, 51)
    true = sim.true_points(s)
    d = np.concatenate([sim.measured_shape(s) - true for _ in range(40)])
    assert abs(np.std(d) - 0.5e-3) < 0.03e-3
    assert abs(np.mean(d)) < 0.03e-3


def test_plant_is_solved_lazily_and_cached(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim", time_constant_s=0.5e-3)
    n0 = sim.n_solves
    for _ in range(10):
        sim.clock.advance(2e-3)
        sim.set_pressures([20e3, 20e3])
    assert sim.n_solves == n0  # commands alone do not solve
    sim.true_points([0.1])
    sim.true_points([0.05])
    assert sim.n_solves == n0 + 1
    assert sim.plant_time_s == pytest.approx(sim.clock.now())


# ------------------------------------------------------------------------------ simulated sensor


def test_simulated_sensor_rate_latency_and_noise(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim", time_constant_s=0.0, accuracy=0.0)
    sim.set_pressures([30e3, 30e3])
    sen = SimulatedShapeSensor(sim, rate_hz=100.0, latency_s=0.01, seed=5)
    assert isinstance(sen, ShapeSensor)
    np.testing.assert_allclose(sen.arc_lengths_m, fea2.length_m * np.arange(1, 7) / 6)
    got = []
    for k in range(200):  # 0.4 s at 500 Hz
        sim.clock.sleep_until(k * 2e-3)
        m = sen.read()
        if m is not None:
            got.append((sim.clock.now(), m))
    times = np.array([m.time_s for _, m in got])
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)  # 100 Hz
    delays = np.array([t - m.time_s for t, m in got])
    np.testing.assert_allclose(delays, 0.01, atol=1e-12)  # latency
    true = sim.true_points(sen.arc_lengths_m)
    err = np.concatenate([m.points_m - true for _, m in got])
    # mean 3D error of the noise: 0.348 mm (the paper's motion capture)
    assert np.mean(np.linalg.norm(err, axis=1)) == pytest.approx(0.348e-3, rel=0.1)


def test_simulated_sensor_frame_is_delivered_by_a_later_read(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    sen = SimulatedShapeSensor(sim, rate_hz=math.inf, noise_m=0.0)
    assert sen.read() is None  # captures, delivers nothing yet
    sim.clock.advance(1e-3)
    m = sen.read()
    assert m is not None and m.time_s == 0.0


def test_measurement_reconstruction_fits_the_markers(fea2):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim", time_constant_s=0.0, accuracy=0.0)
    sim.set_pressures([40e3, 25e3])
    sen = SimulatedShapeSensor(sim, n_markers=8, noise_m=0.0)
    m = sen.capture()
    fit = m.reconstruct()
    assert fit.rms_m < 1e-5
    s = np.linspace(0, fea2.length_m, 50)
    assert np.max(np.linalg.norm(m.shape.position_at(s) - sim.true_points(s), axis=1)) < 5e-5
    occluded = ShapeMeasurement(
        time_s=0.0, points_m=np.full((3, 3), np.nan), arc_lengths_m=[0.02, 0.04, 0.06], robot=fea2
    )
    assert occluded.n_visible == 0
    with pytest.raises(SoftshapeError, match="0 visible marker"):
        occluded.reconstruct()


def test_sensor_arguments_are_checked(fea2):
    sim = SimulatedRobot(fea2, clock="sim")
    with pytest.raises(SoftshapeError, match="arc lengths in"):
        SimulatedShapeSensor(sim, arc_lengths_m=[0.05, 0.5])
    with pytest.raises(SoftshapeError, match="SimulatedRobot"):
        SimulatedShapeSensor(object())  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ Motive sensor

# tests/data/motive (see its README): markers M1..M4 at s = 0, 30, 60, 90 mm on a planar arc
# in Motive's XY plane, base (120, 35, -80) mm, tangent +Y, bending towards +X, curvature
# 20 m^-1 k / 11 in frame k; M3 occluded in frames 5 and 6.
MOTIVE_TO_FEA2 = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # +Y -> +x


def expected_fea2(k: int) -> np.ndarray:
    kappa = 20.0 * k / 11
    s = np.array([0.0, 0.03, 0.06, 0.09])
    if kappa == 0:
        return np.c_[s, 0 * s, 0 * s]
    return np.c_[np.sin(kappa * s) / kappa, -(1 - np.cos(kappa * s)) / kappa, 0 * s]


@pytest.mark.parametrize(
    "name", ["finger_mm_v123.csv", "finger_m_v125.csv", "finger_cm_v124_timecode.csv"]
)
def test_motive_replay_stepped_in_the_robot_frame(fea2, name):
    sen = MotiveCsvSensor(
        MOTIVE / name,
        fea2,
        markers=["M1", "M2", "M3", "M4"],
        arc_lengths_m=[0.0, 0.03, 0.06, 0.09],
        rotation=MOTIVE_TO_FEA2,
        mode="stepped",
        clock="sim",
    )
    frames = []
    while (m := sen.read()) is not None:
        frames.append(m)
    assert len(frames) == 12 and sen.finished
    for k, m in enumerate(frames):
        want = expected_fea2(k)
        vis = m.visible
        assert vis.tolist() == ([True, True, False, True] if k in (5, 6) else [True] * 4)
        # six decimals in the file: 0.5 um in metres (the v1.25 file), less in mm or cm
        np.testing.assert_allclose(m.points_m[vis], want[vis], atol=5.1e-7)


def test_motive_reconstruction_recovers_the_arc(fea2):
    sen = MotiveCsvSensor(
        MOTIVE / "finger_mm_v123.csv",
        fea2,
        markers=["M1", "M2", "M3", "M4"],
        arc_lengths_m=[0.0, 0.03, 0.06, 0.09],
        rotation=MOTIVE_TO_FEA2,
        mode="stepped",
    )
    for _ in range(11):
        sen.read()
    m = sen.read()  # frame 11: kappa = 20 /m
    assert m is not None
    fit = m.reconstruct()
    assert fit.rms_m < 2e-5
    s = np.linspace(0.0, 0.09, 10)
    want = np.c_[np.sin(20 * s) / 20, -(1 - np.cos(20 * s)) / 20, 0 * s]
    assert np.max(np.linalg.norm(fit.curve.position_at(s) - want, axis=1)) < 1e-4


def test_motive_replay_real_time_follows_the_clock(fea2):
    clock = SimClock()
    sen = MotiveCsvSensor(
        MOTIVE / "finger_mm_v123.csv",
        fea2,
        markers=["M1", "M2", "M3", "M4"],
        arc_lengths_m=[0.0, 0.03, 0.06, 0.09],
        rotation=MOTIVE_TO_FEA2,
        clock=clock,
    )
    seen = []
    for k in range(100):  # 0.2 s at 500 Hz; the take lasts 12 / 120 s
        clock.sleep_until(k * 2e-3)
        m = sen.read()
        if m is not None:
            seen.append((m.frame, m.time_s))
    assert [f for f, _ in seen] == list(range(12))
    np.testing.assert_allclose([t for _, t in seen], np.arange(12) / 120.0, atol=1e-6)
    assert sen.finished


def test_motive_defaults(fea2, cbha):
    np.testing.assert_array_equal(motive_rotation_for(fea2), np.eye(3))  # gravity -y: Y up
    np.testing.assert_array_equal(motive_rotation_for(cbha), Y_UP_TO_Z_UP)  # gravity -z
    sen = MotiveCsvSensor(MOTIVE / "finger_mm_v123.csv", fea2, markers=["M1", "M2", "M3", "M4"])
    np.testing.assert_allclose(sen.arc_lengths_m, np.linspace(0, fea2.length_m, 4))
    # the marker at s = 0 is put on the base
    np.testing.assert_allclose(sen.positions(0)[0], fea2.base_position_m, atol=1e-12)
    with pytest.raises(SoftshapeError, match="one per marker"):
        MotiveCsvSensor(MOTIVE / "finger_mm_v123.csv", fea2, arc_lengths_m=[0.0, 0.1])
    with pytest.raises(SoftshapeError, match="mode"):
        MotiveCsvSensor(MOTIVE / "finger_mm_v123.csv", fea2, mode="fast")
