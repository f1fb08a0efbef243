"""Pressure driver for a microcontroller speaking the softshape serial line protocol.

:class:`SerialDriver` opens a serial port with pyserial (the optional extra ``hardware``:
``pip install 'softshape[hardware]'``), performs the versioned handshake, then sends one
``SET`` per control cycle and waits for the matching ``ACK`` carrying the measured pressures.
The protocol is specified in ``docs/hardware.md`` and implemented (pure functions) in
:mod:`softshape.control.serial_protocol`.

Error behaviour
    - no acknowledgement by the deadline ``timeout_s``: :class:`DriverTimeout` (a late
      acknowledgement of that command arriving later is recognised and discarded);
    - garbage, bad checksum, acknowledgement of another command, wrong number of values:
      :class:`DriverProtocolError`;
    - ``FAULT`` from the device (which has vented): :class:`DriverFault`;
    - a pressure outside ``[0, max_pressure_pa]``: :class:`PressureRangeError`, and nothing is
      sent.

The driver is not thread-safe: one control loop owns it.
"""

from __future__ import annotations

import collections
import os
import select
import time
from typing import Any

import numpy as np

from softshape._validation import SoftshapeError, as_array, as_finite_float, optional_import
from softshape.control import serial_protocol as sp
from softshape.control.drivers import (
    Ack,
    DriverBase,
    DriverClosedError,
    DriverError,
    DriverFault,
    DriverProtocolError,
    DriverTimeout,
    check_pressures,
)

__all__ = ["SerialDriver"]

_HELLO_RETRY_S = 0.25
_MAX_HANDSHAKE_JUNK = 200


class SerialDriver(DriverBase):
    """Pressure driver over a serial port (softshape line protocol, version 1).

    Parameters
    ----------
    port : str
        Serial port (``/dev/ttyACM0``, ``COM3``) or any pyserial URL (``socket://host:port``,
        ``rfc2217://...``).
    baudrate : int, optional
        Baud rate (default 115200; irrelevant for USB CDC devices and pseudo-terminals).
    timeout_s : float, optional
        Per-cycle acknowledgement deadline [s], from writing the command to receiving the
        whole ACK line (default 5 ms).
    n_channels : int, optional
        Expected number of channels; the handshake fails if the device reports another.
    max_pressure_pa : float or array_like, shape (n_channels,), optional
        Host-side upper bound per channel [Pa]; must not exceed the device's. Defaults to the
        device's bounds.
    handshake_timeout_s : float, optional
        Time allowed for the device to answer ``HELLO`` [s] (default 3 s; boards that reset
        when the port opens need about 2 s). ``HELLO`` is repeated every 0.25 s meanwhile.
    vent_timeout_s : float, optional
        Time allowed for the acknowledgement of ``VENT`` [s] (default: the larger of
        ``10 * timeout_s`` and 0.1 s).
    vent_on_close : bool, optional
        Vent in :meth:`close` (default ``True``).

    Raises
    ------
    ImportError
        pyserial is not installed.
    DriverError
        The port cannot be opened.
    DriverTimeout
        The device does not answer the handshake.
    DriverProtocolError
        The device speaks another protocol version, or its channels or bounds disagree with
        ``n_channels`` / ``max_pressure_pa``.

    Attributes
    ----------
    firmware_version : str
        From the handshake.
    device_watchdog_s : float or None
        The device's watchdog period [s], from the handshake.
    initial_pressures_pa : ndarray, shape (n_channels,)
        Pressures measured right after the handshake [Pa]: non-zero values are residual
        pressure in the chambers, which a controller should ramp down or vent first.
    n_commands, n_timeouts, n_stale_acks : int
        Counters: SET commands sent, deadlines missed, late acknowledgements discarded.
    last_rtt_s : float
        Round-trip time of the last acknowledged command [s].
    """

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 115200,
        timeout_s: float = 0.005,
        n_channels: int | None = None,
        max_pressure_pa: object = None,
        handshake_timeout_s: float = 3.0,
        vent_timeout_s: float | None = None,
        vent_on_close: bool = True,
    ) -> None:
        serial = optional_import(
            "serial", extra="hardware", package="pyserial", purpose="the serial pressure driver"
        )
        if not isinstance(port, str) or not port:
            raise SoftshapeError(f"port = {port!r}: expected a serial port name or URL")
        self.port = port
        self.timeout_s = as_finite_float(timeout_s, "timeout_s", unit="s", positive=True)
        self.handshake_timeout_s = as_finite_float(
            handshake_timeout_s, "handshake_timeout_s", unit="s", positive=True
        )
        self.vent_timeout_s = (
            max(10.0 * self.timeout_s, 0.1)
            if vent_timeout_s is None
            else as_finite_float(vent_timeout_s, "vent_timeout_s", unit="s", positive=True)
        )
        self.vent_on_close = bool(vent_on_close)
        self._serial_exc = serial.SerialException
        self._closed = True
        self._lines: collections.deque[bytes] = collections.deque()
        self._splitter = sp.LineSplitter()
        self._timed_out: collections.deque[int] = collections.deque(maxlen=16)
        self._seq = 0
        self._tolerate_ok = False
        self.n_commands = 0
        self.n_timeouts = 0
        self.n_stale_acks = 0
        self.last_rtt_s = float("nan")
        self.last_vent_ok: bool | None = None

        kwargs: dict[str, Any] = {"baudrate": int(baudrate), "timeout": 0, "write_timeout": 1.0}
        if os.name == "posix" and "://" not in port:
            kwargs["exclusive"] = True
        try:
            self._ser = serial.serial_for_url(port, **kwargs)
        except (serial.SerialException, OSError, ValueError) as exc:
            code = getattr(exc, "errno", None)
            reason = os.strerror(code) if isinstance(code, int) else str(exc)
            raise DriverError(
                f"cannot open serial port {port!r}: {reason} (is the device connected? "
                "`python -m serial.tools.list_ports` lists the ports)"
            ) from exc
        self._fd: int | None = None
        if os.name == "posix":
            try:
                self._fd = int(self._ser.fileno())
            except Exception:
                self._fd = None
        if self._fd is None:  # polling fallback for transports without a file descriptor
            self._ser.timeout = 0.0005
        self._closed = False
        try:
            self._handshake(n_channels, max_pressure_pa)
        except BaseException:
            self._closed = True
            self._close_port()
            raise

    # ---------------------------------------------------------------------------- properties

    @property
    def max_pressure_pa(self) -> np.ndarray:
        """Effective upper bound per channel, shape ``(n_channels,)`` [Pa] (read-only)."""
        return self._max

    @property
    def device_max_pressure_pa(self) -> np.ndarray:
        """The device's own bounds from the handshake, shape ``(n_channels,)`` [Pa]."""
        return self._device_max.copy()

    # ---------------------------------------------------------------------------- I/O

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) % sp.SEQ_MODULO
        return self._seq

    def _write(self, data: bytes) -> None:
        try:
            self._ser.write(data)
        except (self._serial_exc, OSError) as exc:
            raise DriverError(f"write to {self.port!r} failed: {exc}") from exc

    def _read_some(self, remaining_s: float) -> bytes:
        ser = self._ser
        try:
            if self._fd is not None:
                ready, _, _ = select.select([self._fd], [], [], max(remaining_s, 0.0))
                if not ready:
                    return b""
                return ser.read(max(ser.in_waiting, 1))
            return ser.read(max(ser.in_waiting, 1))
        except (self._serial_exc, OSError) as exc:
            raise DriverError(f"read from {self.port!r} failed: {exc}") from exc

    def _read_line(self, deadline: float) -> bytes | None:
        """Next complete line, or ``None`` once ``deadline`` (perf_counter) has passed."""
        while True:
            if self._lines:
                return self._lines.popleft()
            remaining = deadline - time.perf_counter()
            if remaining <= 0.0:
                return None
            data = self._read_some(remaining)
            if data:
                self._lines.extend(self._splitter.feed(data))

    def _transact(self, line: bytes, seq: int, timeout_s: float, what: str) -> sp.AckMessage:
        t0 = time.perf_counter()
        self._write(line)
        deadline = t0 + timeout_s
        while True:
            raw = self._read_line(deadline)
            if raw is None:
                self._timed_out.append(seq)
                self.n_timeouts += 1
                elapsed = time.perf_counter() - t0
                raise DriverTimeout(
                    f"no acknowledgement of {what} (seq {seq}) from {self.port!r} within "
                    f"{timeout_s * 1e3:.3g} ms (waited {elapsed * 1e3:.3g} ms)",
                    seq=seq,
                    timeout_s=timeout_s,
                    elapsed_s=elapsed,
                )
            msg = sp.parse_line(raw)
            if isinstance(msg, sp.FaultMessage):
                raise DriverFault(msg.code, msg.text)
            if isinstance(msg, sp.AckMessage):
                if msg.seq == seq:
                    if len(msg.measured_pa) != self._n_expected:
                        raise DriverProtocolError(
                            f"ACK has {len(msg.measured_pa)} measured pressures, the device "
                            f"has {self._n_expected} channels",
                            line=raw,
                        )
                    self.last_rtt_s = time.perf_counter() - t0
                    return msg
                if msg.seq in self._timed_out:
                    self._timed_out.remove(msg.seq)
                    self.n_stale_acks += 1
                    continue
                raise DriverProtocolError(
                    f"ACK for seq {msg.seq} while waiting for the ACK of {what} seq {seq}",
                    line=raw,
                )
            if isinstance(msg, sp.OkMessage) and self._tolerate_ok:
                continue  # answer to a repeated HELLO
            raise DriverProtocolError(
                f"unexpected {type(msg).__name__} while waiting for the ACK of {what} seq {seq}",
                line=raw,
            )

    # ---------------------------------------------------------------------------- handshake

    def _handshake(self, n_channels: int | None, max_pressure_pa: object) -> None:
        self._n_expected = 0
        try:
            self._ser.reset_input_buffer()
        except (self._serial_exc, OSError):
            pass
        hello = sp.encode_hello(sp.PROTOCOL_VERSION)
        t0 = time.perf_counter()
        deadline = t0 + self.handshake_timeout_s
        junk: list[bytes] = []
        ok: sp.OkMessage | None = None
        while ok is None:
            self._write(hello)
            retry = min(deadline, time.perf_counter() + _HELLO_RETRY_S)
            while True:
                raw = self._read_line(retry)
                if raw is None:
                    break
                try:
                    msg = sp.parse_line(raw)
                except DriverProtocolError:
                    if len(junk) < _MAX_HANDSHAKE_JUNK:
                        junk.append(raw)  # boot banners, stale bytes
                    continue
                if isinstance(msg, sp.OkMessage):
                    ok = msg
                    break
                if isinstance(msg, sp.FaultMessage):
                    if msg.code == "VERSION":
                        raise DriverProtocolError(
                            f"the device on {self.port!r} does not speak protocol version "
                            f"{sp.PROTOCOL_VERSION}: {msg.text}"
                        )
                    raise DriverFault(msg.code, msg.text)
                # anything else (a stale ACK from an earlier session): ignore
            if ok is None and time.perf_counter() >= deadline:
                seen = (
                    f"; it sent {len(junk)} unparseable line(s), the last {junk[-1]!r}"
                    if junk
                    else "; it sent nothing"
                )
                raise DriverTimeout(
                    f"no answer to HELLO from {self.port!r} within "
                    f"{self.handshake_timeout_s:g} s{seen} (is it a softshape-protocol "
                    "device, is the firmware running?)",
                    seq=None,
                    timeout_s=self.handshake_timeout_s,
                    elapsed_s=time.perf_counter() - t0,
                )
        if ok.protocol_version != sp.PROTOCOL_VERSION:
            raise DriverProtocolError(
                f"the device on {self.port!r} speaks protocol version {ok.protocol_version}, "
                f"this host speaks {sp.PROTOCOL_VERSION}"
            )
        if n_channels is not None and int(n_channels) != ok.n_channels:
            raise DriverProtocolError(
                f"n_channels = {n_channels}: the device on {self.port!r} has "
                f"{ok.n_channels} channels"
            )
        self._n = ok.n_channels
        self._n_expected = ok.n_channels
        device_max = np.asarray(ok.max_pressure_pa, dtype=np.float64)
        device_max.setflags(write=False)
        self._device_max = device_max
        if max_pressure_pa is None:
            mx = device_max.copy()
        else:
            mx = as_array(max_pressure_pa, "max_pressure_pa", unit="Pa")
            mx = np.full(self._n, float(mx)) if mx.ndim == 0 else mx.copy()
            if mx.shape != (self._n,):
                raise SoftshapeError(
                    f"max_pressure_pa [Pa] has shape {mx.shape}: expected a scalar or ({self._n},)"
                )
            for i in range(self._n):
                if not 0.0 < mx[i] <= device_max[i]:
                    raise DriverProtocolError(
                        f"max_pressure_pa[{i}] = {mx[i]:.6g} Pa: expected a positive bound "
                        f"not above the device's maximum {device_max[i]:.6g} Pa"
                    )
        mx.setflags(write=False)
        self._max = mx
        self._int_max = np.floor(mx)
        self.firmware_version = ok.firmware_version
        self.protocol_version = ok.protocol_version
        self.device_watchdog_s = ok.watchdog_s
        self.device_extra = dict(ok.extra)
        remaining = max(deadline - time.perf_counter(), 0.5)
        self._tolerate_ok = True
        try:
            self.initial_pressures_pa = self.read_pressures(timeout_s=remaining)
        finally:
            self._tolerate_ok = False
        self.initial_pressures_pa.setflags(write=False)

    # ---------------------------------------------------------------------------- driver API

    def _check_open(self) -> None:
        if self._closed:
            raise DriverClosedError(f"SerialDriver on {self.port!r} is closed")

    def set_pressures(self, pressures_pa: object) -> Ack:
        """Send one pressure command and wait for its acknowledgement.

        Parameters
        ----------
        pressures_pa : array_like, shape (n_channels,)
            Gauge pressures [Pa], each in ``[0, max_pressure_pa[i]]``; sent rounded to whole
            pascals.

        Returns
        -------
        Ack
            Sequence number, measured pressures [Pa] and round-trip time [s].

        Raises
        ------
        PressureRangeError
            A pressure outside its bounds (nothing is sent).
        DriverTimeout, DriverProtocolError, DriverFault, DriverClosedError
            See the module docstring.
        """
        self._check_open()
        p = check_pressures(pressures_pa, n_channels=self._n, max_pressure_pa=self._max)
        ints = np.minimum(np.rint(p), self._int_max)
        seq = self._next_seq()
        line = sp.encode_set(seq, ints)
        self.n_commands += 1
        msg = self._transact(line, seq, self.timeout_s, "SET")
        return Ack(seq=seq, measured_pa=np.asarray(msg.measured_pa, float), rtt_s=self.last_rtt_s)

    def read_pressures(self, *, timeout_s: float | None = None) -> np.ndarray:
        """Measured pressures without commanding anything, shape ``(n_channels,)`` [Pa].

        Parameters
        ----------
        timeout_s : float, optional
            Deadline [s] (default: the driver's ``timeout_s``).
        """
        self._check_open()
        t = self.timeout_s if timeout_s is None else float(timeout_s)
        seq = self._next_seq()
        msg = self._transact(sp.encode_read(seq), seq, t, "READ")
        return np.asarray(msg.measured_pa, dtype=np.float64)

    def vent(self) -> bool:
        """Vent every channel (best effort; never raises a :class:`DriverError`).

        Sends ``VENT`` and waits up to ``vent_timeout_s`` for its acknowledgement, sending it
        a second time if none came. A ``FAULT`` answer also counts as vented (a device vents
        before reporting a fault).

        Returns
        -------
        bool
            ``True`` if the device confirmed, ``False`` otherwise (closed, no answer, link
            error): then the chambers may still be pressurised.
        """
        if self._closed:
            return False
        for _attempt in range(2):
            seq = self._next_seq()
            try:
                self._write(sp.encode_vent(seq))
                deadline = time.perf_counter() + self.vent_timeout_s
                while True:
                    raw = self._read_line(deadline)
                    if raw is None:
                        break
                    try:
                        msg = sp.parse_line(raw)
                    except DriverProtocolError:
                        continue
                    if isinstance(msg, sp.FaultMessage) or (
                        isinstance(msg, sp.AckMessage) and msg.seq == seq
                    ):
                        self.last_vent_ok = True
                        return True
            except DriverError:
                break
        self.last_vent_ok = False
        return False

    def _close_port(self) -> None:
        try:
            self._ser.close()
        except Exception:
            pass

    def close(self) -> None:
        """Vent (if ``vent_on_close``) and close the port (idempotent)."""
        if self._closed:
            return
        try:
            if self.vent_on_close:
                self.vent()
        finally:
            self._closed = True
            self._close_port()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        n = getattr(self, "_n", "?")
        return f"SerialDriver({self.port!r}, n_channels={n}, {state})"
