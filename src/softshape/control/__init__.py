"""Real-time shape control: pressure drivers (serial, simulated), the control loop, safety.

Nothing here opens hardware on import; pyserial is imported when a SerialDriver is created.
"""

from importlib import import_module

from .drivers import (
    Ack,
    DriverBase,
    DriverClosedError,
    DriverError,
    DriverFault,
    DriverProtocolError,
    DriverTimeout,
    NullDriver,
    PressureDriver,
    PressureRangeError,
)

# heavier parts load on first access (they import the models and the rod solver)
_LAZY = {
    "Controller": "softshape.control.controller",
    "RunSummary": "softshape.control.controller",
    "SimulatedRobot": "softshape.control.simulated",
    "ShapeSensor": "softshape.control.sensors",
    "SimulatedShapeSensor": "softshape.control.sensors",
    "MotiveCsvSensor": "softshape.control.sensors",
    "Trajectory": "softshape.control.trajectory",
    "SerialDriver": "softshape.control.serial_driver",
    "FakeDevice": "softshape.control.fake_device",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'softshape.control' has no attribute {name!r}")


__all__ = [
    *_LAZY,
    "Ack",
    "DriverBase",
    "DriverClosedError",
    "DriverError",
    "DriverFault",
    "DriverProtocolError",
    "DriverTimeout",
    "NullDriver",
    "PressureDriver",
    "PressureRangeError",
]
