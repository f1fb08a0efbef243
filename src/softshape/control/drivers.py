"""Pressure drivers: the interface between a controller and the chambers' pressure regulators.

A *pressure driver* takes one vector of chamber pressures per control cycle (gauge pressure,
pascals, one entry per channel), hands it to the regulators and reports the pressures they
measure. Every driver satisfies the :class:`PressureDriver` protocol:

- ``set_pressures(pressures_pa)`` sends one command and returns an :class:`Ack` (the measured
  pressures and the round-trip time) or ``None`` for drivers that measure nothing;
- ``read_pressures()`` returns the measured pressures without commanding anything;
- ``vent()`` drops every chamber to atmospheric pressure (the safe state);
- ``close()`` vents and releases the hardware;
- ``n_channels`` and ``max_pressure_pa`` (shape ``(n_channels,)``) describe the channels.

A driver never sends a pressure outside ``[0, max_pressure_pa]``: such a command raises
:class:`PressureRangeError` (a :class:`~softshape._validation.SoftshapeError`, i.e. a
``ValueError``) before anything is sent. Limiting the command is the controller's job; the
driver's refusal is the last line of defence.

Failures of the hardware or of the link raise a :class:`DriverError`:

- :class:`DriverTimeout`: no acknowledgement before the deadline;
- :class:`DriverProtocolError`: the device answered something that is not a valid message
  (garbage, bad checksum, wrong sequence number, unsupported protocol version);
- :class:`DriverFault`: the device reported a fault (over-pressure, sensor, supply...);
- :class:`DriverClosedError`: the driver was used after :meth:`close`.

The in-memory :class:`NullDriver` is an ideal regulator bank (the measured pressure is the
commanded one) for tests and dry runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Self, runtime_checkable

import numpy as np

from softshape._validation import SoftshapeError, as_array, as_int, readonly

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
    "check_driver",
    "check_pressures",
]


# --------------------------------------------------------------------------------------------
# errors


class DriverError(RuntimeError):
    """Base class of the failures of a pressure driver (hardware or link)."""


class DriverClosedError(DriverError):
    """The driver was used after :meth:`PressureDriver.close`."""


class DriverTimeout(DriverError):
    """No acknowledgement arrived before the deadline.

    Attributes
    ----------
    seq : int or None
        Sequence number of the unanswered command.
    timeout_s : float
        The deadline [s].
    elapsed_s : float
        Time waited [s].
    """

    def __init__(self, message: str, *, seq: int | None, timeout_s: float, elapsed_s: float):
        super().__init__(message)
        self.seq = seq
        self.timeout_s = timeout_s
        self.elapsed_s = elapsed_s


class DriverProtocolError(DriverError):
    """The device sent something that is not a valid protocol message.

    Attributes
    ----------
    line : bytes or None
        The offending line as received (``None`` where no line is involved).
    reason : str
        What was wrong with it.
    """

    def __init__(self, reason: str, *, line: bytes | None = None):
        shown = "" if line is None else f" in line {_show_bytes(line)}"
        super().__init__(f"protocol error{shown}: {reason}")
        self.line = line
        self.reason = reason


class DriverFault(DriverError):
    """The device reported a fault (it has vented every channel).

    Attributes
    ----------
    code : str
        Fault code (for example ``"OVERPRESSURE"``).
    text : str
        The device's description.
    """

    def __init__(self, code: str, text: str):
        super().__init__(f"device fault {code}: {text}" if text else f"device fault {code}")
        self.code = code
        self.text = text


class PressureRangeError(SoftshapeError):
    """A commanded pressure is outside ``[0, max_pressure_pa]`` (nothing was sent)."""


def _show_bytes(line: bytes, limit: int = 80) -> str:
    text = repr(bytes(line[:limit]))
    return text + ("..." if len(line) > limit else "")


# --------------------------------------------------------------------------------------------
# protocol and result


@dataclass(frozen=True)
class Ack:
    """Acknowledgement of one pressure command.

    Attributes
    ----------
    seq : int
        Sequence number of the acknowledged command.
    measured_pa : ndarray, shape (n_channels,)
        Pressures measured by the regulators [Pa, gauge] (read-only).
    rtt_s : float
        Round-trip time from sending the command to receiving the acknowledgement [s].
    """

    seq: int
    measured_pa: np.ndarray
    rtt_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "measured_pa", readonly(self.measured_pa))


@runtime_checkable
class PressureDriver(Protocol):
    """What a controller needs from a pressure driver (see the module docstring)."""

    @property
    def n_channels(self) -> int:
        """Number of pressure channels (chambers)."""
        ...

    @property
    def max_pressure_pa(self) -> np.ndarray:
        """Upper bound of every channel, shape ``(n_channels,)`` [Pa, gauge]."""
        ...

    def set_pressures(self, pressures_pa: object) -> Ack | None:
        """Command one pressure vector, shape ``(n_channels,)`` [Pa, gauge]."""
        ...

    def read_pressures(self) -> np.ndarray:
        """Measured pressures, shape ``(n_channels,)`` [Pa, gauge]."""
        ...

    def vent(self) -> bool:
        """Vent every channel to atmosphere; ``True`` if the device confirmed it."""
        ...

    def close(self) -> None:
        """Vent and release the hardware (idempotent)."""
        ...


def check_pressures(
    pressures_pa: object,
    *,
    n_channels: int,
    max_pressure_pa: np.ndarray,
    name: str = "pressures_pa",
) -> np.ndarray:
    """Validate a pressure command, or raise naming the channel, value, unit and bound.

    Parameters
    ----------
    pressures_pa : array_like, shape (n_channels,)
        Commanded gauge pressures [Pa].
    n_channels : int
        Expected number of channels.
    max_pressure_pa : ndarray, shape (n_channels,)
        Upper bound per channel [Pa].
    name : str, optional
        Parameter name for the messages.

    Returns
    -------
    ndarray, shape (n_channels,)
        The command as float64.

    Raises
    ------
    SoftshapeError
        Wrong shape or non-finite values.
    PressureRangeError
        A value below 0 Pa or above its channel's bound.
    """
    p = as_array(pressures_pa, name, shape=(n_channels,), unit="Pa")
    bad_low = np.flatnonzero(p < 0.0)
    if bad_low.size:
        i = int(bad_low[0])
        raise PressureRangeError(
            f"{name}[{i}] = {p[i]:.6g} Pa: below 0 Pa (gauge pressures only); "
            "the command was not sent"
        )
    bad_high = np.flatnonzero(p > max_pressure_pa)
    if bad_high.size:
        i = int(bad_high[0])
        raise PressureRangeError(
            f"{name}[{i}] = {p[i]:.6g} Pa: above the channel's maximum "
            f"{max_pressure_pa[i]:.6g} Pa; the command was not sent"
        )
    return p


def check_driver(driver: object, *, n_channels: int, robot_name: str) -> None:
    """Check that ``driver`` is a :class:`PressureDriver` with one channel per chamber of the
    robot ``robot_name`` (``n_channels`` chambers); raise a :class:`SoftshapeError` if not."""
    for attr in ("set_pressures", "read_pressures", "vent", "n_channels", "max_pressure_pa"):
        if not hasattr(driver, attr):
            raise SoftshapeError(
                f"driver = {type(driver).__name__}: not a PressureDriver (no {attr!r})"
            )
    have = driver.n_channels  # type: ignore[attr-defined]
    if int(have) != n_channels:
        raise SoftshapeError(
            f"driver has {have} channel(s), robot {robot_name!r} has {n_channels} "
            "chamber(s): expected one channel per chamber"
        )


def _as_max_pressure(max_pressure_pa: object, n_channels: int) -> np.ndarray:
    m = as_array(max_pressure_pa, "max_pressure_pa", unit="Pa")
    if m.ndim == 0:
        m = np.full(n_channels, float(m))
    if m.shape != (n_channels,):
        raise SoftshapeError(
            f"max_pressure_pa [Pa] has shape {m.shape}: expected a scalar or ({n_channels},)"
        )
    if np.any(m <= 0.0):
        i = int(np.flatnonzero(m <= 0.0)[0])
        raise SoftshapeError(f"max_pressure_pa[{i}] = {m[i]:.6g} Pa: expected a positive bound")
    return readonly(m)


# --------------------------------------------------------------------------------------------
# in-memory drivers


class DriverBase:
    """What every softshape pressure driver shares: its channel count and bounds, its closed
    state, the context manager that closes it.

    A subclass sets ``_n`` (channels), ``_max`` (read-only upper bounds [Pa]) and ``_closed``,
    and defines ``close()``.
    """

    _n: int
    _max: np.ndarray
    _closed: bool

    @property
    def n_channels(self) -> int:
        """Number of channels."""
        return self._n

    @property
    def max_pressure_pa(self) -> np.ndarray:
        """Upper bound per channel, shape ``(n_channels,)`` [Pa] (read-only)."""
        return self._max

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise DriverClosedError(f"{type(self).__name__} is closed")

    def close(self) -> None:  # pragma: no cover - every driver defines its own
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class NullDriver(DriverBase):
    """An ideal in-memory regulator bank: the measured pressure is the last command.

    Parameters
    ----------
    n_channels : int
        Number of channels.
    max_pressure_pa : float or array_like, shape (n_channels,)
        Upper bound per channel [Pa].
    residual_pa : float or array_like, shape (n_channels,), optional
        Pressure already in the chambers when the driver is created [Pa] (default 0); it is
        what :meth:`read_pressures` reports until the first command or vent.

    Notes
    -----
    Commands outside ``[0, max_pressure_pa]`` raise :class:`PressureRangeError` exactly as
    with real hardware. After :meth:`close` every method but :meth:`close` raises
    :class:`DriverClosedError`.
    """

    def __init__(self, n_channels: int, *, max_pressure_pa: object, residual_pa: object = 0.0):
        self._n = as_int(n_channels, "n_channels", minimum=1)
        self._max = _as_max_pressure(max_pressure_pa, self._n)
        r = as_array(residual_pa, "residual_pa", unit="Pa")
        r = np.broadcast_to(r, (self._n,)).astype(np.float64) if r.ndim == 0 else r
        if r.shape != (self._n,) or np.any(r < 0):
            raise SoftshapeError(
                f"residual_pa [Pa] = {r}: expected non-negative value(s), scalar or ({self._n},)"
            )
        self._pressure = r.copy()
        self._seq = 0
        self._closed = False
        self.n_vents = 0

    def set_pressures(self, pressures_pa: object) -> Ack:
        """Apply one command; returns an :class:`Ack` with the (ideal) measured pressures."""
        self._check_open()
        p = check_pressures(pressures_pa, n_channels=self._n, max_pressure_pa=self._max)
        self._pressure = p.copy()
        self._seq = (self._seq + 1) % 65536
        return Ack(seq=self._seq, measured_pa=p, rtt_s=0.0)

    def read_pressures(self) -> np.ndarray:
        """Current pressures, shape ``(n_channels,)`` [Pa]."""
        self._check_open()
        return self._pressure.copy()

    def vent(self) -> bool:
        """Drop every channel to 0 Pa; always ``True`` while open."""
        if self._closed:
            return False
        self._pressure[:] = 0.0
        self.n_vents += 1
        return True

    def close(self) -> None:
        """Vent and close (idempotent)."""
        if self._closed:
            return
        self.vent()
        self._closed = True
