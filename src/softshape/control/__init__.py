"""Real-time shape control: pressure drivers (serial, simulated), the control loop, safety.

Nothing here opens hardware on import; pyserial is imported when a SerialDriver is created.
"""

from .drivers import (
    Ack,
    DriverClosedError,
    DriverError,
    DriverFault,
    DriverProtocolError,
    DriverTimeout,
    NullDriver,
    PressureDriver,
    PressureRangeError,
    RecordingDriver,
)

__all__ = [
    "Ack",
    "DriverClosedError",
    "DriverError",
    "DriverFault",
    "DriverProtocolError",
    "DriverTimeout",
    "NullDriver",
    "PressureDriver",
    "PressureRangeError",
    "RecordingDriver",
]
