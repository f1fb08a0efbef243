"""End-to-end tests of SerialDriver against a device on a pseudo-terminal, each against the
Python fake device and against the reference firmware compiled from C (``firmware/``), and of
the in-memory drivers.

The fake device's regulators and firmware watchdog run on a simulated clock the test moves,
so their behaviour does not depend on the machine's load; the link's deadlines are real and
generous (hundreds of ms) wherever a test is not about the deadline itself. The three tests
about real-time deadlines are marked ``slow``. Every fake device is stopped by its context
manager and an autouse fixture checks that no device thread outlives its test.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import threading
import time

import numpy as np
import pytest

from softshape._validation import SoftshapeError
from softshape.control import serial_protocol as sp
from softshape.control.drivers import (
    DriverClosedError,
    DriverFault,
    DriverProtocolError,
    DriverTimeout,
    PressureDriver,
    PressureRangeError,
)

pytest.importorskip("serial", reason="pyserial (extra 'hardware') not installed")
if not hasattr(os, "openpty"):  # pragma: no cover
    pytest.skip("pseudo-terminals needed", allow_module_level=True)

from _support.firmware import THREAD_NAME as FW_THREAD
from _support.firmware import FirmwareDevice
from softshape.control.clock import SimClock
from softshape.control.fake_device import FakeDevice, regulator_step
from softshape.control.serial_driver import SerialDriver

SLOW = 0.5  # [s] ack deadline where the test is not about deadlines


@pytest.fixture(autouse=True)
def _no_leaked_device_threads():
    yield
    names = ("softshape-fake-device", FW_THREAD)
    alive = [t for t in threading.enumerate() if t.name in names]
    assert not alive, f"fake device threads left running: {alive}"


@pytest.fixture(params=["python", "firmware"])
def Device(request):
    """The device under test: the Python fake, or the reference firmware compiled from C."""
    if request.param == "python":
        return FakeDevice
    return functools.partial(FirmwareDevice, program=request.getfixturevalue("firmware_program"))


def _wait_for(condition, timeout_s: float = 10.0) -> bool:
    """Wait (real time, bounded) until the device thread made ``condition()`` true."""
    t_end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.002)
    return True


def _drv(dev, **kw) -> SerialDriver:
    kw.setdefault("timeout_s", SLOW)
    kw.setdefault("handshake_timeout_s", 5.0)
    return SerialDriver(dev.port, **kw)


# ---------------------------------------------------------------------------------- handshake


def test_handshake_reports_device_description(Device):
    with Device(4, max_pressure_pa=[55e3, 55e3, 150e3, 82.5e3], firmware_version="3.1.4") as dev:
        with _drv(dev) as drv:
            assert isinstance(drv, PressureDriver)
            assert drv.n_channels == 4
            assert drv.firmware_version == "3.1.4"
            assert drv.protocol_version == sp.PROTOCOL_VERSION
            np.testing.assert_array_equal(drv.max_pressure_pa, [55e3, 55e3, 150e3, 82.5e3])
            assert drv.device_watchdog_s is None
        assert dev.n_hellos >= 1
        assert dev.received_lines[0] == sp.encode_hello()


def test_handshake_rejects_other_protocol_version(Device):
    with Device(2, protocol_version=2) as dev:
        with pytest.raises(DriverProtocolError, match="does not speak protocol version 1"):
            _drv(dev)


def test_handshake_rejects_channel_count_mismatch(Device):
    with Device(2) as dev:
        with pytest.raises(DriverProtocolError, match=r"n_channels = 3: the device .* has 2"):
            _drv(dev, n_channels=3)


def test_host_bound_above_device_bound_is_refused(Device):
    with Device(2, max_pressure_pa=100e3) as dev:
        with pytest.raises(DriverProtocolError, match=r"max_pressure_pa\[0\] = 120000 Pa"):
            _drv(dev, max_pressure_pa=120e3)


@pytest.mark.slow  # about a real-time deadline
def test_handshake_times_out_on_a_mute_device(Device):
    with Device(2, mode="silent") as dev:
        t0 = time.perf_counter()
        with pytest.raises(DriverTimeout, match="no answer to HELLO"):
            _drv(dev, handshake_timeout_s=0.3)
        elapsed = time.perf_counter() - t0
        assert 0.3 <= elapsed < 3.0
        assert dev.n_hellos == 0
        assert len(dev.received_lines) >= 1  # HELLO was sent (and repeated)


def test_residual_pressure_is_reported_at_start(Device):
    residual = np.array([20e3, 0.0, 5.5e3])
    with Device(3, accuracy=0.0, residual_pa=residual) as dev:
        with _drv(dev) as drv:
            np.testing.assert_allclose(drv.initial_pressures_pa, residual, atol=1.0)
            np.testing.assert_allclose(drv.read_pressures(), residual, atol=1.0)


# ---------------------------------------------------------------------------------- cycles


def test_few_hundred_cycles_follow_first_order_dynamics(Device):
    """Measured pressures are the exact first-order step response, on the device's clock.

    The device's regulators run on a simulated clock that moves 1 ms between cycles: cycle
    ``k`` is measured ``k`` ms after the step, ``P (1 - exp(-k ms / tau))``, rounded to pascals.
    """
    tau = 0.02
    target = np.array([60e3, 30e3, 0.0])
    n = 300
    clock = SimClock()
    with Device(3, accuracy=0.0, time_constant_s=tau, clock=clock) as dev, _drv(dev) as drv:
        meas = np.empty((n, 3))
        seqs = []
        for k in range(n):
            ack = drv.set_pressures(target)
            meas[k] = ack.measured_pa
            seqs.append(ack.seq)
            assert ack.rtt_s > 0.0
            clock.advance(0.001)
        assert dev.commands == [tuple(int(v) for v in target)] * n
    assert len(set(seqs)) == n
    t = 1e-3 * np.arange(n)
    expected = target[None, :] * (1.0 - np.exp(-t[:, None] / tau))
    np.testing.assert_allclose(meas, expected, atol=0.5 + 1e-6)
    assert meas[0, 0] == 0.0 and meas[-1, 0] > 0.999 * target[0]  # the lag is real


def test_steady_state_within_regulator_accuracy(Device):
    accuracy = 0.02
    cmd = np.array([100e3, 40e3, 10e3])
    clock = SimClock()
    with (
        Device(3, accuracy=accuracy, time_constant_s=0.5e-3, seed=7, clock=clock) as dev,
        _drv(dev) as drv,
    ):
        gains = dev.gains
        for _ in range(20):
            ack = drv.set_pressures(cmd)
            clock.advance(0.001)
        clock.advance(0.02)  # 40 time constants
        ack = drv.set_pressures(cmd)
    assert np.all(np.abs(gains - 1.0) <= accuracy)
    assert np.any(np.abs(gains - 1.0) > 1e-4)  # the error is really there
    np.testing.assert_allclose(ack.measured_pa, np.rint(cmd * gains), atol=1.0)
    assert np.all(np.abs(ack.measured_pa - cmd) <= accuracy * cmd + 1.0)


def test_regulator_step_closed_form():
    p0, r = np.array([0.0, 10.0]), np.array([100.0, 0.0])
    np.testing.assert_allclose(regulator_step(p0, r, 0.01, 0.01), r + (p0 - r) / math.e)
    np.testing.assert_allclose(regulator_step(p0, r, 0.0, 0.01), p0)
    np.testing.assert_allclose(regulator_step(p0, r, 1e-9, 0.0), r)
    # composition: two half steps make one step
    half = regulator_step(regulator_step(p0, r, 0.004, 0.01), r, 0.004, 0.01)
    np.testing.assert_allclose(half, regulator_step(p0, r, 0.008, 0.01), rtol=1e-12)


def test_read_pressures_does_not_command(Device):
    with Device(2, accuracy=0.0, time_constant_s=0.0) as dev, _drv(dev) as drv:
        drv.set_pressures([12e3, 3e3])
        np.testing.assert_allclose(drv.read_pressures(), [12e3, 3e3], atol=1.0)
        assert len(dev.commands) == 1


# ---------------------------------------------------------------------------------- failures


@pytest.mark.slow  # about a real-time deadline
def test_device_that_stops_answering_raises_timeout_at_the_deadline(Device):
    deadline = 0.02
    with Device(2, mode="silent", after=5) as dev:
        drv = _drv(dev, timeout_s=deadline, vent_timeout_s=0.05)
        try:
            for _ in range(5):
                drv.set_pressures([1e3, 1e3])
            t0 = time.perf_counter()
            with pytest.raises(DriverTimeout, match="within 20 ms") as info:
                drv.set_pressures([1e3, 1e3])
            wall = time.perf_counter() - t0
        finally:
            t_close = time.perf_counter()
            drv.close()
            close_s = time.perf_counter() - t_close
    assert info.value.timeout_s == deadline
    assert info.value.elapsed_s >= deadline
    assert wall < deadline + 0.5  # raised at the deadline, not much later
    assert drv.n_timeouts == 1
    assert drv.last_vent_ok is False  # the mute device never confirmed the vent
    assert close_s < 2.0  # close does not hang on a mute device


@pytest.mark.slow  # the order of real-time events: margins of 0.45 s and more
def test_late_ack_of_a_timed_out_command_is_discarded(Device):
    with Device(2, mode="late", after=3, late_by_s=0.5, time_constant_s=0.0) as dev:
        with _drv(dev) as drv:
            for _ in range(3):
                drv.set_pressures([1e3, 2e3])
            drv.timeout_s = 0.05
            with pytest.raises(DriverTimeout) as info:
                drv.set_pressures([3e3, 4e3])
            late_seq = info.value.seq
            # the next command succeeds: the late ACK is recognised and dropped (the device
            # sends it 0.5 s after the command, then answers the next one)
            drv.timeout_s = 10 * SLOW
            ack = drv.set_pressures([5e3, 6e3])
            assert ack.seq != late_seq
            assert drv.n_stale_acks == 1


@pytest.mark.parametrize(
    ("mode", "match"),
    [
        ("garbage", "protocol error"),
        ("bad-checksum", "bad checksum"),
        ("wrong-seq", "ACK for seq .* while waiting for the ACK of SET seq"),
    ],
)
def test_garbage_answers_raise_protocol_error(Device, mode, match):
    with Device(2, mode=mode, after=2, seed=3) as dev, _drv(dev) as drv:
        drv.set_pressures([1e3, 1e3])
        drv.set_pressures([1e3, 1e3])
        with pytest.raises(DriverProtocolError, match=match) as info:
            drv.set_pressures([1e3, 1e3])
        assert info.value.line is not None


def test_device_fault_raises_driver_fault_and_is_latched(Device):
    with Device(3, mode="fault", after=4, time_constant_s=0.0) as dev, _drv(dev) as drv:
        for _ in range(4):
            drv.set_pressures([50e3, 20e3, 10e3])
        with pytest.raises(DriverFault, match="OVERPRESSURE") as info:
            drv.set_pressures([50e3, 20e3, 10e3])
        assert info.value.code == "OVERPRESSURE"
        np.testing.assert_array_equal(dev.setpoints_pa, 0.0)  # the device vented
        with pytest.raises(DriverFault, match="OVERPRESSURE"):
            drv.set_pressures([1e3, 0.0, 0.0])  # latched until a new HELLO
        np.testing.assert_array_equal(dev.setpoints_pa, 0.0)


def test_device_watchdog_vents_and_reports(Device):
    clock = SimClock()
    with (
        Device(2, watchdog_s=0.05, time_constant_s=0.0, clock=clock) as dev,
        _drv(dev) as drv,
    ):
        assert drv.device_watchdog_s == pytest.approx(0.05)
        drv.set_pressures([10e3, 0.0])
        clock.advance(0.049)  # not yet
        time.sleep(0.1)  # (the device thread polls its watchdog every 20 ms)
        assert dev.fault is None and np.all(dev.setpoints_pa[:1] > 0)
        clock.advance(0.25)
        assert _wait_for(lambda: dev.fault is not None)
        np.testing.assert_array_equal(dev.setpoints_pa, 0.0)
        with pytest.raises(DriverFault, match="WATCHDOG"):
            drv.set_pressures([10e3, 0.0])


# ---------------------------------------------------------------------------------- safety


@pytest.mark.parametrize(
    ("cmd", "error", "match"),
    [
        ([-1.0, 0.0], PressureRangeError, r"pressures_pa\[0\] = -1 Pa: below 0 Pa"),
        ([0.0, 100e3 + 1], PressureRangeError, r"pressures_pa\[1\] = 100001 Pa: above .*100000"),
        ([np.nan, 0.0], SoftshapeError, "non-finite"),
        ([np.inf, 0.0], SoftshapeError, "non-finite"),
        ([1.0, 2.0, 3.0], SoftshapeError, r"shape \(3,\)"),
    ],
)
def test_out_of_range_pressures_are_refused_and_never_sent(Device, cmd, error, match):
    with Device(2, max_pressure_pa=100e3) as dev, _drv(dev) as drv:
        drv.set_pressures([0.0, 0.0])
        n_lines = len(dev.received_lines)
        with pytest.raises(error, match=match):
            drv.set_pressures(cmd)
        drv.read_pressures()  # answered after whatever was sent before it
        assert [ln.split(b" ")[0] for ln in dev.received_lines[n_lines:]] == [b"READ"]
        assert dev.commands == [(0, 0)]


def test_host_bound_stricter_than_device_is_enforced(Device):
    with (
        Device(2, max_pressure_pa=150e3) as dev,
        _drv(dev, max_pressure_pa=[50e3, 150e3]) as drv,
    ):
        np.testing.assert_array_equal(drv.max_pressure_pa, [50e3, 150e3])
        drv.set_pressures([50e3, 150e3])
        with pytest.raises(PressureRangeError, match="above the channel's maximum 50000 Pa"):
            drv.set_pressures([50e3 + 0.5, 0.0])
    assert dev.commands == [(50000, 150000)]


def test_rounding_never_exceeds_a_fractional_bound(Device):
    with Device(1, max_pressure_pa=1500.0) as dev, _drv(dev, max_pressure_pa=1000.5) as drv:
        drv.set_pressures([1000.5])
    assert dev.commands == [(1000,)]


def test_close_vents_and_is_idempotent(Device):
    clock = SimClock()
    with Device(2, accuracy=0.0, time_constant_s=0.001, clock=clock) as dev:
        drv = _drv(dev)
        drv.set_pressures([40e3, 10e3])
        drv.close()
        assert dev.n_vents == 1
        assert drv.last_vent_ok is True
        np.testing.assert_array_equal(dev.setpoints_pa, 0.0)
        clock.advance(0.05)  # 50 time constants
        np.testing.assert_allclose(dev.pressures_pa(), 0.0, atol=1.0)
        drv.close()
        assert dev.n_vents == 1
        assert drv.closed
        with pytest.raises(DriverClosedError):
            drv.set_pressures([0.0, 0.0])
        with pytest.raises(DriverClosedError):
            drv.read_pressures()
        assert drv.vent() is False


def test_context_manager_vents_on_exception(Device):
    with Device(2) as dev:
        with pytest.raises(RuntimeError, match="controller crashed"):
            with _drv(dev) as drv:
                drv.set_pressures([30e3, 30e3])
                raise RuntimeError("controller crashed")
        assert dev.n_vents == 1
        np.testing.assert_array_equal(dev.setpoints_pa, 0.0)


def test_vent_is_confirmed_in_a_latched_fault_state(Device):
    with Device(2, mode="fault", after=0) as dev, _drv(dev) as drv:
        with pytest.raises(DriverFault):
            drv.set_pressures([1e3, 1e3])
        assert drv.vent() is True
        assert dev.fault is not None and dev.fault[0] == "OVERPRESSURE"


def test_vent_counts_an_unsolicited_fault_as_vented(Device):
    clock = SimClock()
    with (
        Device(2, watchdog_s=0.05, time_constant_s=0.0, clock=clock) as dev,
        _drv(dev) as drv,
    ):
        drv.set_pressures([10e3, 0.0])
        clock.advance(0.3)  # the watchdog fires and its FAULT waits in the host's input
        assert _wait_for(lambda: dev.fault is not None)
        assert dev.fault[0] == "WATCHDOG"
        assert drv.vent() is True  # the FAULT (the device vented) counts as confirmation
        assert drv.last_vent_ok is True


def test_missing_pyserial_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "serial", None)
    with pytest.raises(ImportError, match=r"'hardware' extra .*softshape\[hardware\]"):
        SerialDriver("/dev/null")


def test_port_is_opened_exclusively(Device):
    from softshape.control.drivers import DriverError

    with Device(2) as dev, _drv(dev):
        with pytest.raises(DriverError, match="cannot open serial port"):
            _drv(dev)


def test_unopenable_port_raises_driver_error():
    from softshape.control.drivers import DriverError

    with pytest.raises(DriverError, match="cannot open serial port '/nonexistent/tty'"):
        SerialDriver("/nonexistent/tty")
