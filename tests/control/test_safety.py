"""Safety of the control loop: bounds and slew limits whatever the target, watchdog, driver
failures, exceptions, signals, crash-proof log, residual pressure ramp-down.

Every run is timed by a simulated clock, so that no outcome depends on the machine's load;
the serial link (fake device on a pseudo-terminal) carries real bytes with generous
deadlines, and one test drives the wall-clock watchdog thread with a clock the test moves.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _support.drivers import RecordingDriver
from softshape import load_robot
from softshape.control.controller import Controller, read_log
from softshape.control.drivers import DriverTimeout, NullDriver
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimClock, SimulatedRobot
from softshape.control.trajectory import Trajectory
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))
SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture(autouse=True)
def _no_leaked_threads():
    yield
    alive = [
        t.name
        for t in threading.enumerate()
        if t.name in ("softshape-watchdog", "softshape-fake-device")
    ]
    assert not alive, f"threads left running: {alive}"


def check_limits(commands: np.ndarray, hi: np.ndarray, step: np.ndarray, start: np.ndarray):
    """Every command within [0, hi]; consecutive commands (vents excepted) within the slew."""
    ok = np.all(np.isfinite(commands), axis=1)
    cmds = commands[ok]
    assert np.all(cmds >= 0.0) and np.all(cmds <= hi)
    prev = np.clip(start, 0.0, hi)
    for row, good in zip(commands, ok, strict=True):
        if not good:  # a vent: the chambers drop to 0, nothing is commanded after it
            prev = np.zeros_like(prev)
            continue
        assert np.all(np.abs(row - prev) <= step * (1 + 1e-12) + 1e-9), (row, prev, step)
        prev = row


# ------------------------------------------------------------------------------ limits


def _bad_targets(robot, rng):
    L = robot.length_m
    s = np.linspace(0, L, 60)
    good = robot.forward(
        rng.uniform(0.1, 0.6) * robot.pressure_bounds_pa[:, 1], loads=NO_LOAD
    ).points(300)
    nan = good.copy()
    nan[rng.integers(0, 300)] = np.nan
    inf = good.copy()
    inf[-1, 0] = np.inf
    curl = np.c_[np.sin(200 * s) / 200, -(1 - np.cos(200 * s)) / 200, 0 * s]  # 200 /m
    if robot.base_tangent[2] > 0.5:  # cbha: along +z
        curl = curl[:, [1, 2, 0]]
    walk = np.cumsum(rng.normal(0, L / 20, (60, 3)), axis=0)
    walk -= walk[0]
    return {
        "good": good,
        "nan": nan,
        "inf": inf,
        "huge": good * 1e4,
        "far": good + 10.0,
        "curl": curl,
        "walk": walk,
        "backwards": -good,
        "short": good[:5],
        "point": np.zeros((2, 3)),
    }


@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_bounds_and_slew_hold_for_absurd_targets(name):
    robot = load_robot(name)
    rng = np.random.default_rng(42)
    targets = _bad_targets(robot, rng)
    keys = list(targets)
    for trial in range(4):
        order = rng.permutation(keys)[:5]
        traj = Trajectory.from_points(np.arange(5) * 0.3, [targets[k] for k in order])
        residual = rng.uniform(0, 1, robot.n_chambers) * robot.pressure_bounds_pa[:, 1]
        sim = SimulatedRobot(
            robot, loads=NO_LOAD, clock="sim", record=True, residual_pa=residual, seed=trial
        )
        slew = rng.uniform(50e3, 2e6)
        ctl = Controller(
            robot,
            sim,
            loads=NO_LOAD,
            sensor=SimulatedShapeSensor(sim, seed=trial) if trial % 2 else None,
            slew_pa_s=slew,
            ki=50.0,
            ff_substeps=1,
        )
        s = ctl.run(traj, duration_s=1.6)
        assert s.stop_reason == "completed" and s.vented
        check_limits(sim.commands_pa, ctl.hi, np.full(robot.n_chambers, slew / 500), residual)
        bad = {"nan", "inf", "huge", "far", "curl", "walk", "backwards", "short", "point"}
        if bad & set(order):
            assert s.held_cycles > 0 or ctl.last_plan.n_invalid > 0


@pytest.mark.slow  # 20 hypothesis runs of the loop, 9-34 s
@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    data=st.lists(
        st.lists(
            st.one_of(
                st.floats(min_value=-1e6, max_value=1e6),
                st.sampled_from([np.nan, np.inf, -np.inf, 0.0, 60.0, 120.0]),
            ),
            min_size=9,
            max_size=9,
        ),
        min_size=1,
        max_size=3,
    ),
    slew=st.floats(min_value=1e3, max_value=1e7),
    ki=st.floats(min_value=0.0, max_value=1e3),
)
def test_bounds_and_slew_hold_for_arbitrary_numbers(fea2, data, slew, ki):
    # targets of three arbitrary points (scaled to the robot) after the base
    frames = []
    for row in data:
        pts = np.vstack([fea2.base_position_m, np.asarray(row).reshape(3, 3) * 1e-3])
        frames.append(pts)
    traj = Trajectory.from_points(np.arange(len(frames)) * 0.05, frames)
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim", record=True, residual_pa=[30e3, 0])
    ctl = Controller(
        fea2, sim, loads=NO_LOAD, sensor=SimulatedShapeSensor(sim), slew_pa_s=slew, ki=ki
    )
    s = ctl.run(traj, duration_s=0.2)
    assert s.stop_reason == "completed" and s.vented
    check_limits(sim.commands_pa, ctl.hi, np.full(2, slew / 500), np.array([30e3, 0.0]))


def test_residual_pressure_is_ramped_down_first(fea2, tmp_path):
    sim = SimulatedRobot(
        fea2,
        loads=NO_LOAD,
        clock="sim",
        record=True,
        residual_pa=[40e3, 10e3],
        time_constant_s=0.0,
        accuracy=0.0,
    )
    target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(400)
    ctl = Controller(fea2, sim, loads=NO_LOAD, slew_pa_s=100e3)  # 200 Pa per cycle
    s = ctl.run(target, duration_s=0.5, log=tmp_path / "r.csv", end="hold")
    assert s.stop_reason == "completed"
    step = 100e3 / 500
    n = int(np.ceil(40e3 / step))
    assert s.rampdown_cycles == n
    c = sim.commands_pa
    np.testing.assert_allclose(c[:n, 0], np.maximum(40e3 - step * np.arange(1, n + 1), 0.0))
    np.testing.assert_allclose(c[:n, 1], np.maximum(10e3 - step * np.arange(1, n + 1), 0.0))
    assert np.all(c[n - 1] == 0.0)  # down to zero before control starts
    lg = read_log(tmp_path / "r.csv")
    assert np.all(lg["phase"][:n] == "rampdown") and lg["phase"][n] == "control"
    assert np.isnan(lg["traj_s"][:n]).all() and lg["traj_s"][n] == 0.0
    assert any("residual pressure" in m for m in s.messages)
    check_limits(c, ctl.hi, np.full(2, step), np.array([40e3, 10e3]))


# ------------------------------------------------------------------------------ watchdog


def test_watchdog_vents_a_stalled_loop(fea2):
    # the loop hangs 0.8 s in a callback (e.g. a blocking call), on the simulated clock: the
    # watchdog trips at heartbeat + 100 ms of simulated time, whatever the machine's load
    clock = SimClock()
    drv = RecordingDriver(2, max_pressure_pa=55e3, clock=clock)
    ctl = Controller(fea2, drv, loads=NO_LOAD, rate_hz=200.0, watchdog_s=0.1)
    target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)
    stall: dict[str, float] = {}

    def on_cycle(k: int) -> None:
        if k == 30:
            stall["t0"] = clock.now()
            clock.advance(0.8)
            stall["t1"] = clock.now()

    s = ctl.run(target, duration_s=5.0, on_cycle=on_cycle)
    assert s.stop_reason == "watchdog: control loop stalled for 100 ms (deadline 100 ms)"
    assert s.vented and not s.success
    kinds = [e[0] for e in drv.events]
    i_vent = kinds.index("vent")
    # the last heartbeat was cycle 30's command, at 30 periods
    assert stall["t0"] == pytest.approx(30 / 200.0, abs=1e-12)
    assert drv.events[i_vent][1] == pytest.approx(stall["t0"] + 0.1, abs=1e-12)
    assert stall["t1"] == pytest.approx(stall["t0"] + 0.8, abs=1e-12)
    assert kinds.count("set") == 31  # cycles 0..30, nothing commanded after the vent
    assert "set" not in kinds[i_vent:]


class _StallingDriver(RecordingDriver):
    """Moves the simulated clock by ``stall_s`` inside its ``stall_at``-th command."""

    def __init__(self, clock: SimClock, stall_at: int, stall_s: float) -> None:
        super().__init__(2, max_pressure_pa=55e3, clock=clock)
        self._clock, self.stall_at, self.stall_s, self.n_set = clock, stall_at, stall_s, 0

    def set_pressures(self, pressures_pa):  # type: ignore[override]
        self.n_set += 1
        ack = super().set_pressures(pressures_pa)
        if self.n_set == self.stall_at:
            self.t_stall = self._clock.now()
            self._clock.advance(self.stall_s)
        return ack


def test_watchdog_trips_inside_a_stalled_driver_call(fea2, tmp_path):
    # the watchdog fires on the loop's thread, while the loop holds the driver (re-entrant)
    clock = SimClock()
    drv = _StallingDriver(clock, stall_at=20, stall_s=0.8)
    ctl = Controller(fea2, drv, loads=NO_LOAD, rate_hz=500.0, watchdog_s=0.1)
    target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)
    s = ctl.run(target, duration_s=5.0, log=tmp_path / "w.csv")
    assert s.stop_reason == "watchdog: control loop stalled for 100 ms (deadline 100 ms)"
    kinds = [e[0] for e in drv.events]
    i_vent = kinds.index("vent")
    assert drv.events[i_vent][1] == pytest.approx(drv.t_stall + 0.1, abs=1e-12)
    assert kinds.count("set") == 20 and "set" not in kinds[i_vent:]
    assert s.n_cycles == 20 and s.vented and not s.success
    # the stalled cycle is logged as such: 800 ms latency on the controller's clock, its
    # deadline missed
    assert s.latency_max_s == pytest.approx(0.8, abs=1e-12)
    lg = read_log(tmp_path / "w.csv")
    assert "vent" in lg["flags"][-1] and "stop" in lg["flags"][-1] and "miss" in lg["flags"][-1]


class _ManualWallClock(SimClock):
    """A clock the test moves, that the controller treats as a wall clock (a watchdog
    thread polls it)."""

    simulated = False

    def add_timer(self, timer):  # pragma: no cover - never called for a wall clock
        raise AssertionError("a wall clock has no timers")


def test_watchdog_thread_vents_while_the_loop_hangs(fea2):
    # the wall-clock path: a thread polls the watchdog. The loop hangs in a callback until
    # the driver was vented (at most 10 s: a correctness bound, not a timing)
    clock = _ManualWallClock()
    drv = RecordingDriver(2, max_pressure_pa=55e3, clock=clock)
    ctl = Controller(fea2, drv, loads=NO_LOAD, rate_hz=200.0, watchdog_s=0.1)
    target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)
    seen: dict[str, object] = {}

    def on_cycle(k: int) -> None:
        if k == 30:
            clock.advance(0.8)
            t_end = time.monotonic() + 10.0
            while drv.n_vents == 0 and time.monotonic() < t_end:
                time.sleep(0.005)
            seen["vented_during_hang"] = drv.n_vents > 0

    s = ctl.run(target, duration_s=5.0, on_cycle=on_cycle)
    assert seen["vented_during_hang"] is True
    assert s.stop_reason == "watchdog: control loop stalled for 800 ms (deadline 100 ms)"
    kinds = [e[0] for e in drv.events]
    assert kinds.count("set") == 31 and "set" not in kinds[kinds.index("vent") :]


class _StopsAcknowledging(NullDriver):
    def __init__(self, after: int) -> None:
        super().__init__(2, max_pressure_pa=55e3)
        self.after = after
        self.n_set = 0

    def set_pressures(self, pressures_pa):  # type: ignore[override]
        self.n_set += 1
        if self.n_set > self.after:
            raise DriverTimeout("no ack", seq=self.n_set, timeout_s=0.005, elapsed_s=0.005)
        return super().set_pressures(pressures_pa)


def test_driver_that_stops_acknowledging_is_vented_after_the_deadline(fea2):
    drv = _StopsAcknowledging(after=50)
    ctl = Controller(fea2, drv, loads=NO_LOAD, watchdog_s=0.05, clock=SimClock())
    target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)
    s = ctl.run(target, duration_s=2.0)
    assert s.stop_reason.startswith("driver: no acknowledgement for")
    assert s.vented and drv.n_vents >= 1
    # tolerated for the deadline (50 ms at 500 Hz: 25 cycles), then vented
    assert 25 <= s.driver_timeouts <= 27


needs_serial = pytest.mark.skipif(
    importlib.util.find_spec("serial") is None or not hasattr(os, "openpty"),
    reason="pyserial (extra 'hardware') and pseudo-terminals needed",
)


@needs_serial
def test_silent_device_over_serial_is_vented(fea2):
    from softshape.control.fake_device import FakeDevice
    from softshape.control.serial_driver import SerialDriver

    # the controller runs on a simulated clock (shared with the device's regulators): the
    # unacknowledged commands are tolerated for 60 ms of simulated time (12 periods at 200 Hz),
    # the link's own deadline (50 ms of real time per command) only decides that an answer is
    # missing
    clock = SimClock()
    with FakeDevice(2, max_pressure_pa=55e3, mode="silent", after=40, clock=clock) as dev:
        with SerialDriver(dev.port, timeout_s=0.05, handshake_timeout_s=5.0) as drv:
            ctl = Controller(fea2, drv, loads=NO_LOAD, rate_hz=200.0, watchdog_s=0.06, clock=clock)
            target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)
            s = ctl.run(target, duration_s=5.0)
            assert s.stop_reason.startswith("driver: no acknowledgement for 65 ms")
            assert s.vented and s.driver_timeouts >= 13
            lines = dev.received_lines
            last_set = max(i for i, ln in enumerate(lines) if ln.startswith(b"SET"))
            assert any(ln.startswith(b"VENT") for ln in lines[last_set:])


@needs_serial
def test_device_fault_stops_at_once(fea2):
    from softshape.control.fake_device import FakeDevice
    from softshape.control.serial_driver import SerialDriver

    clock = SimClock()
    with FakeDevice(2, max_pressure_pa=55e3, mode="fault", after=20, clock=clock) as dev:
        with SerialDriver(dev.port, timeout_s=0.5, handshake_timeout_s=5.0) as drv:
            ctl = Controller(fea2, drv, loads=NO_LOAD, rate_hz=200.0, clock=clock)
            target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)
            s = ctl.run(target, duration_s=5.0)
            assert (
                s.stop_reason.startswith("driver: DriverFault") and "OVERPRESSURE" in s.stop_reason
            )
            assert s.vented and s.n_cycles == 21
            assert dev.fault is not None and np.all(dev.setpoints_pa == 0)


@needs_serial
def test_residual_pressure_of_a_serial_device_is_ramped_down(fea2):
    from softshape.control.fake_device import FakeDevice
    from softshape.control.serial_driver import SerialDriver

    clock = SimClock()
    with FakeDevice(
        2, max_pressure_pa=55e3, residual_pa=[30e3, 12e3], accuracy=0.0, clock=clock
    ) as dev:
        with SerialDriver(dev.port, timeout_s=0.5, handshake_timeout_s=5.0) as drv:
            ctl = Controller(fea2, drv, loads=NO_LOAD, rate_hz=200.0, slew_pa_s=600e3, clock=clock)
            s = ctl.run(np.array([[0.0, 0, 0], [0.12, 0, 0]]), duration_s=0.05)
            cmds = np.asarray(dev.commands, dtype=float)
    assert s.stop_reason == "completed" and s.vented
    n = s.rampdown_cycles
    assert n == 10  # 30 kPa at 3 kPa per cycle
    np.testing.assert_allclose(cmds[:n, 0], 30e3 - 3e3 * np.arange(1, n + 1), atol=1.0)
    assert np.all(np.diff(cmds[:n, 0]) < 0)


# ------------------------------------------------------------------------------ exceptions


def test_an_exception_vents_logs_and_propagates(fea2, tmp_path):
    sim = SimulatedRobot(fea2, loads=NO_LOAD, clock="sim")
    ctl = Controller(fea2, sim, loads=NO_LOAD)
    target = fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300)

    def boom(k: int) -> None:
        if k == 10:
            raise RuntimeError("bug in a callback")

    before = signal.getsignal(signal.SIGINT)  # default, or SIG_IGN when started in background
    with pytest.raises(RuntimeError, match="bug in a callback"):
        ctl.run(target, duration_s=1.0, log=tmp_path / "e.csv", on_cycle=boom)
    assert sim.n_vents == 1
    lg = read_log(tmp_path / "e.csv")
    assert "error" in lg["flags"][-1] and "vent" in lg["flags"][-1]
    assert len(lg["cycle"]) == 12  # 11 cycles and the error row
    assert signal.getsignal(signal.SIGINT) is before  # restored


class _BuggyDriver(NullDriver):
    def set_pressures(self, pressures_pa):  # type: ignore[override]
        if np.any(np.asarray(pressures_pa) > 1e3):
            raise ZeroDivisionError("firmware bug")
        return super().set_pressures(pressures_pa)


def test_a_driver_bug_vents_and_propagates(fea2):
    drv = _BuggyDriver(2, max_pressure_pa=55e3)
    ctl = Controller(fea2, drv, loads=NO_LOAD, clock=SimClock())
    with pytest.raises(ZeroDivisionError):
        ctl.run(fea2.forward(np.array([20e3, 20e3]), loads=NO_LOAD).points(300), duration_s=1)
    assert drv.n_vents == 1


# ------------------------------------------------------------------------------ processes

_SCRIPT = """
import json, os, signal, sys
import numpy as np
from softshape import load_robot
from softshape.control.controller import Controller
from softshape.control.simulated import SimulatedRobot
from softshape.mechanics.loads import Loads

mode, log = sys.argv[1], sys.argv[2]
robot = load_robot("fea-2")
no = Loads(gravity=(0.0, 0.0, 0.0))
sim = SimulatedRobot(robot, loads=no, record=True, clock="sim")
ctl = Controller(robot, sim, loads=no, rate_hz=200.0)
target = robot.forward(np.array([20e3, 20e3]), loads=no).points(300)

def on_cycle(k):
    if k == 150:  # a real signal, from the operating system, at a known cycle
        os.kill(os.getpid(), getattr(signal, mode))

s = ctl.run(target, log=log, on_cycle=on_cycle)  # one target: runs until stopped
c = sim.commands_pa
vent_rows = np.flatnonzero(np.isnan(c[:, 0]))
print(json.dumps({
    "stop_reason": s.stop_reason, "vented": s.vented, "n_vents": sim.n_vents,
    "after_vent": int(len(c) - 1 - vent_rows[0]) if vent_rows.size else -1,
    "true_pressure_after": sim.pressures_pa().tolist(),
}))
"""


def _spawn(tmp_path: Path, mode: str) -> tuple[subprocess.Popen, Path]:
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(_SCRIPT))
    log = tmp_path / "log.csv"
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, str(script), mode, str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    return proc, log


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signals_vent_before_exit(tmp_path, sig):
    proc, log = _spawn(tmp_path, sig.name)
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    res = json.loads(out.strip().splitlines()[-1])
    assert res["stop_reason"] == f"signal {sig.name}"
    assert res["vented"] and res["n_vents"] == 1 and res["after_vent"] == 0
    lg = read_log(log)
    assert "vent" in lg["flags"][-1] and "stop" in lg["flags"][-1]
    # the cycle after the signal vented and stopped: rows of cycles 0..150, then the stop row
    np.testing.assert_array_equal(lg["cycle"], [*range(151), 151])


def test_log_is_complete_up_to_a_crash(tmp_path):
    proc, log = _spawn(tmp_path, "SIGKILL")
    proc.communicate(timeout=120)
    assert proc.returncode == -signal.SIGKILL
    text = log.read_text()
    assert text.endswith("\n")  # no torn row
    lg = read_log(log)
    head = text.splitlines()[0].split(",")
    rows = [r.split(",") for r in text.splitlines()[1:]]
    assert all(len(r) == len(head) for r in rows)
    # every cycle up to the crash: rows 0..150 (the callback of cycle 150 runs after its row)
    np.testing.assert_array_equal(lg["cycle"], np.arange(151))
