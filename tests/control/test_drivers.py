"""The in-memory pressure drivers: ideal regulators, the driver contract, argument errors."""

import numpy as np
import pytest

from _support.drivers import RecordingDriver
from softshape._validation import SoftshapeError
from softshape.control.drivers import (
    Ack,
    DriverClosedError,
    NullDriver,
    PressureDriver,
    PressureRangeError,
    check_driver,
)
from softshape.control.fake_device import FakeDevice
from softshape.control.safety import set_realtime_priority


@pytest.mark.parametrize("cls", [NullDriver, RecordingDriver])
def test_in_memory_drivers_behave_like_ideal_hardware(cls):
    drv = cls(3, max_pressure_pa=[55e3, 55e3, 150e3], residual_pa=[1e3, 0.0, 0.0])
    assert isinstance(drv, PressureDriver)
    np.testing.assert_array_equal(drv.read_pressures(), [1e3, 0.0, 0.0])
    ack = drv.set_pressures([10e3, 20e3, 150e3])
    assert isinstance(ack, Ack)
    np.testing.assert_array_equal(ack.measured_pa, [10e3, 20e3, 150e3])
    with pytest.raises(ValueError):
        ack.measured_pa[0] = 1.0  # read-only
    with pytest.raises(PressureRangeError, match=r"pressures_pa\[1\] = 55001 Pa"):
        drv.set_pressures([0.0, 55001.0, 0.0])
    np.testing.assert_array_equal(drv.read_pressures(), [10e3, 20e3, 150e3])
    drv.close()
    assert drv.n_vents == 1
    with pytest.raises(DriverClosedError):
        drv.set_pressures([0.0, 0.0, 0.0])


def test_recording_driver_records_commands_and_events():
    drv = RecordingDriver(2, max_pressure_pa=100e3)
    drv.set_pressures([1.0, 2.0])
    drv.vent()
    drv.set_pressures([3.0, 4.0])
    with pytest.raises(PressureRangeError):
        drv.set_pressures([3.0, 400e3])
    drv.close()
    np.testing.assert_array_equal(drv.commands_pa, [[1.0, 2.0], [3.0, 4.0]])
    kinds = [e[0] for e in drv.events]
    assert kinds == ["set", "vent", "set", "vent", "close"]
    times = [e[1] for e in drv.events]
    assert times == sorted(times)
    assert drv.vented


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_channels": 0, "max_pressure_pa": 1.0}, "n_channels = 0"),
        ({"n_channels": 2, "max_pressure_pa": [1.0]}, "max_pressure_pa"),
        ({"n_channels": 2, "max_pressure_pa": -1.0}, r"max_pressure_pa\[0\] = -1 Pa"),
        ({"n_channels": 2, "max_pressure_pa": 1.0, "residual_pa": -1.0}, "residual_pa"),
    ],
)
def test_in_memory_driver_argument_errors(kwargs, match):
    with pytest.raises(SoftshapeError, match=match):
        NullDriver(**kwargs)


def test_check_driver_names_the_missing_method_and_the_channel_count():
    with pytest.raises(SoftshapeError, match=r"not a PressureDriver \(no 'set_pressures'\)"):
        check_driver(object(), n_channels=2, robot_name="r")
    with pytest.raises(SoftshapeError, match=r"driver has 3 channel\(s\), robot 'r' has 2 chamber"):
        check_driver(NullDriver(3, max_pressure_pa=1.0), n_channels=2, robot_name="r")
    check_driver(NullDriver(2, max_pressure_pa=1.0), n_channels=2, robot_name="r")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_channels": 0}, r"n_channels = 0: expected an integer in \[1, 24\]"),
        ({"n_channels": 2.0}, r"n_channels = 2.0: expected an integer"),
        ({"n_channels": 2, "after": -1}, r"after = -1: expected an integer >= 0"),
        ({"n_channels": 2, "after": 1.5}, r"after = 1.5: expected an integer >= 0"),
    ],
)
def test_fake_device_argument_errors(kwargs, match):
    with pytest.raises(SoftshapeError, match=match):
        FakeDevice(**kwargs)


@pytest.mark.parametrize("bad", [0, 100, 5.0, True])
def test_realtime_priority_must_be_an_integer_in_1_to_99(bad):
    with pytest.raises(
        SoftshapeError, match=r"realtime_priority = .*: expected an integer in \[1, 99\]"
    ):
        set_realtime_priority(bad)
