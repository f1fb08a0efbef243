"""Real-time shape control: pressure drivers (serial, simulated), the control loop, safety.

Nothing here opens hardware on import; pyserial is imported when a SerialDriver is created.
"""

from .._lazy import lazy_exports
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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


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
