"""A fake pressure-regulator microcontroller on a pseudo-terminal, for tests and dry runs.

:class:`FakeDevice` opens a pseudo-terminal pair, runs the firmware side of the softshape
serial protocol (``docs/hardware.md``) on the master end in a background thread, and gives
the slave end's path (``/dev/pts/N``): a real serial port as far as pyserial is concerned, so
:class:`~softshape.control.serial_driver.SerialDriver` talks to it exactly as to hardware.

The regulators are simulated as first-order lags: between two events the chamber pressure
``p`` of a channel approaches its setpoint ``r`` as ``p(t) = r + (p(t0) - r) exp(-(t - t0) /
tau)`` (:func:`regulator_step`). Each channel has a fixed static gain error drawn uniformly
from ``[-accuracy, +accuracy]`` (so the steady state is ``command * (1 + e_i)``), measurements
get Gaussian noise of standard deviation ``noise_pa`` and are rounded to whole pascals.

Fault injection (``mode``, effective after ``after`` SET commands answered normally):

``"normal"``
    No injected fault.
``"silent"``
    Stops answering anything (still reads its input, the regulators keep their setpoints).
``"garbage"``
    Answers every command with a line of random bytes.
``"bad-checksum"``
    Answers with well-formed messages whose checksum is wrong.
``"wrong-seq"``
    Acknowledges SET commands with a wrong sequence number.
``"fault"``
    Reports ``FAULT OVERPRESSURE`` (and vents, and latches the fault as the protocol says).
``"late"``
    Answers the next SET ``late_by_s`` late, then answers normally again.

``residual_pa`` sets the chamber pressures (held by the regulators) at start, as after a host
crash without a device watchdog. ``watchdog_s`` enables the firmware watchdog of the
protocol: armed by a SET with a non-zero pressure, disarmed by VENT or an all-zero SET; when it
expires the device vents, latches ``FAULT WATCHDOG`` and sends it.

Only available where :func:`os.openpty` exists (Linux, macOS).
"""

from __future__ import annotations

import math
import os
import select
import threading
import time

import numpy as np

try:
    import tty  # POSIX only (pseudo-terminals)
except ImportError:  # pragma: no cover - Windows
    tty = None  # type: ignore[assignment]

from softshape._validation import SoftshapeError, as_array, as_finite_float, as_int
from softshape.control import serial_protocol as sp
from softshape.control.drivers import DriverProtocolError

__all__ = ["FAKE_MODES", "FakeDevice", "regulator_step"]

FAKE_MODES = ("normal", "silent", "garbage", "bad-checksum", "wrong-seq", "fault", "late")
"""Fault-injection modes of :class:`FakeDevice`."""


def regulator_step(
    pressure_pa: np.ndarray, setpoint_pa: np.ndarray, dt_s: float, time_constant_s: float
) -> np.ndarray:
    """Exact first-order lag over ``dt_s``: ``r + (p - r) exp(-dt / tau)``.

    Parameters
    ----------
    pressure_pa, setpoint_pa : ndarray, shape (..., n)
        Current pressure and setpoint [Pa].
    dt_s : float
        Elapsed time [s], non-negative.
    time_constant_s : float
        Time constant ``tau`` [s]; 0 means an instantaneous regulator.

    Returns
    -------
    ndarray, shape (..., n)
        Pressure after ``dt_s`` [Pa].
    """
    p = np.asarray(pressure_pa, dtype=np.float64)
    r = np.asarray(setpoint_pa, dtype=np.float64)
    if time_constant_s <= 0.0:
        return np.broadcast_to(r, np.broadcast(p, r).shape).copy()
    return r + (p - r) * math.exp(-max(dt_s, 0.0) / time_constant_s)


class FakeDevice:
    """A simulated softshape-protocol microcontroller on a pseudo-terminal.

    Parameters
    ----------
    n_channels : int, optional
        Number of pressure channels (default 3).
    max_pressure_pa : float or array_like, shape (n_channels,), optional
        Upper bound per channel advertised in the handshake [Pa] (default 150 kPa).
    time_constant_s : float, optional
        Regulator time constant [s] (default 0.5 ms, the paper's regulators).
    accuracy : float, optional
        Relative static accuracy of the regulators (default 0.02, i.e. 2 %).
    noise_pa : float, optional
        Standard deviation of the measurement noise [Pa] (default 0).
    residual_pa : float or array_like, shape (n_channels,), optional
        Chamber pressures held at start [Pa] (default 0).
    mode : str, optional
        Fault-injection mode, one of :data:`FAKE_MODES` (default ``"normal"``).
    after : int, optional
        Number of SET commands answered normally before ``mode`` takes effect (default 0).
    late_by_s : float, optional
        Delay of the late answer in mode ``"late"`` [s] (default 0.1).
    ack_delay_s : float, optional
        Extra latency added to every answer [s] (default 0).
    watchdog_s : float, optional
        Firmware watchdog period [s]; ``None`` (default) for none.
    firmware_version : str, optional
        Version token of the ``OK`` reply.
    protocol_version : int, optional
        Protocol version the fake speaks (default :data:`~serial_protocol.PROTOCOL_VERSION`).
    seed : int, optional
        Seed of the gain errors, the noise and the garbage.
    clock : clock, optional
        Time base of the regulators and of the firmware watchdog (an object with ``now()``
        [s], e.g. a :class:`~softshape.control.clock.SimClock` shared with the controller);
        default ``time.perf_counter``. The serial link itself always runs in real time.

    Examples
    --------
    >>> with FakeDevice(n_channels=2, accuracy=0.0) as dev:          # doctest: +SKIP
    ...     with SerialDriver(dev.port) as drv:
    ...         drv.set_pressures([10e3, 0.0])
    """

    def __init__(
        self,
        n_channels: int = 3,
        *,
        max_pressure_pa: object = 150e3,
        time_constant_s: float = 0.5e-3,
        accuracy: float = 0.02,
        noise_pa: float = 0.0,
        residual_pa: object = 0.0,
        mode: str = "normal",
        after: int = 0,
        late_by_s: float = 0.1,
        ack_delay_s: float = 0.0,
        watchdog_s: float | None = None,
        firmware_version: str = "fake-1.0",
        protocol_version: int = sp.PROTOCOL_VERSION,
        seed: int = 0,
        clock: object = None,
    ) -> None:
        self.n_channels = n_channels = as_int(
            n_channels, "n_channels", minimum=1, maximum=sp.MAX_CHANNELS
        )
        m = as_array(max_pressure_pa, "max_pressure_pa", unit="Pa")
        m = np.full(n_channels, float(m)) if m.ndim == 0 else m
        if m.shape != (n_channels,) or np.any(m <= 0):
            raise SoftshapeError(
                f"max_pressure_pa [Pa] = {max_pressure_pa!r}: expected positive value(s), "
                f"scalar or ({n_channels},)"
            )
        self.max_pressure_pa = m
        self.time_constant_s = as_finite_float(
            time_constant_s, "time_constant_s", unit="s", nonnegative=True
        )
        self.accuracy = as_finite_float(accuracy, "accuracy", nonnegative=True)
        if self.accuracy >= 1.0:
            raise SoftshapeError(f"accuracy = {accuracy}: expected a fraction in [0, 1)")
        self.noise_pa = as_finite_float(noise_pa, "noise_pa", unit="Pa", nonnegative=True)
        r = as_array(residual_pa, "residual_pa", unit="Pa")
        r = np.full(n_channels, float(r)) if r.ndim == 0 else r
        if r.shape != (n_channels,) or np.any(r < 0):
            raise SoftshapeError(
                f"residual_pa [Pa] = {residual_pa!r}: expected non-negative value(s), scalar "
                f"or ({n_channels},)"
            )
        if mode not in FAKE_MODES:
            raise SoftshapeError(f"mode = {mode!r}: expected one of {', '.join(FAKE_MODES)}")
        self.mode = mode
        self.after = as_int(after, "after", minimum=0)
        self.late_by_s = as_finite_float(late_by_s, "late_by_s", unit="s", nonnegative=True)
        self.ack_delay_s = as_finite_float(ack_delay_s, "ack_delay_s", unit="s", nonnegative=True)
        self.watchdog_s = (
            None
            if watchdog_s is None
            else as_finite_float(watchdog_s, "watchdog_s", unit="s", positive=True)
        )
        self.firmware_version = firmware_version
        self.protocol_version = int(protocol_version)
        self._now = time.perf_counter if clock is None else clock.now  # type: ignore[attr-defined]
        self._rng = np.random.default_rng(seed)
        self._gain = 1.0 + self._rng.uniform(-self.accuracy, self.accuracy, n_channels)

        # regulator state (guarded by _lock)
        self._lock = threading.Lock()
        self._pressure = r.astype(np.float64).copy()
        self._setpoint = r.astype(np.float64).copy()
        self._t_state = self._now()
        self._session = False
        self._fault: tuple[str, str] | None = None
        self._watchdog_armed = False
        self._last_command_t = self._t_state
        self._n_set = 0
        self._late_done = False
        self._commands: list[tuple[int, ...]] = []
        self._received: list[bytes] = []
        self.n_vents = 0
        self.n_hellos = 0

        self._master: int | None = None
        self._slave: int | None = None
        self._wake_r: int | None = None
        self._wake_w: int | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self.port: str | None = None

    # ---------------------------------------------------------------------------- lifecycle

    def start(self) -> str:
        """Open the pseudo-terminal, start the firmware thread; return the port path."""
        if self._thread is not None:
            raise RuntimeError("FakeDevice already started")
        if tty is None or not hasattr(os, "openpty"):
            raise RuntimeError("FakeDevice needs pseudo-terminals (os.openpty): Linux or macOS")
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._wake_r, self._wake_w = os.pipe()
        self.port = os.ttyname(slave)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="softshape-fake-device", daemon=True)
        self._thread.start()
        return self.port

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the firmware thread and close the pseudo-terminal (idempotent)."""
        if self._thread is not None:
            self._stop.set()
            if self._wake_w is not None:
                try:
                    os.write(self._wake_w, b"x")
                except OSError:
                    pass
            self._thread.join(timeout_s)
            if self._thread.is_alive():  # pragma: no cover - defensive
                raise RuntimeError("FakeDevice thread did not stop")
            self._thread = None
        for name in ("_master", "_slave", "_wake_r", "_wake_w"):
            fd = getattr(self, name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)

    @property
    def running(self) -> bool:
        """Whether the firmware thread is running."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def error(self) -> BaseException | None:
        """The exception that ended the firmware thread, if any."""
        return self._error

    def __enter__(self) -> FakeDevice:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---------------------------------------------------------------------------- inspection

    def pressures_pa(self) -> np.ndarray:
        """True chamber pressures now, shape ``(n_channels,)`` [Pa]."""
        with self._lock:
            self._advance(self._now())
            return self._pressure.copy()

    @property
    def setpoints_pa(self) -> np.ndarray:
        """Current regulator setpoints (gain error included), shape ``(n_channels,)`` [Pa]."""
        with self._lock:
            return self._setpoint.copy()

    @property
    def gains(self) -> np.ndarray:
        """Static gain of every regulator, ``1 + e_i`` with ``|e_i| <= accuracy``."""
        return self._gain.copy()

    @property
    def commands(self) -> list[tuple[int, ...]]:
        """Every SET command received, as integer pascals, oldest first."""
        with self._lock:
            return list(self._commands)

    @property
    def received_lines(self) -> list[bytes]:
        """Every line received, oldest first."""
        with self._lock:
            return list(self._received)

    @property
    def fault(self) -> tuple[str, str] | None:
        """The latched fault ``(code, text)``, or ``None``."""
        with self._lock:
            return self._fault

    # ---------------------------------------------------------------------------- firmware

    def _run(self) -> None:
        assert self._master is not None and self._wake_r is not None
        splitter = sp.LineSplitter()
        try:
            while not self._stop.is_set():
                r, _, _ = select.select([self._master, self._wake_r], [], [], 0.02)
                if self._wake_r in r:
                    break
                if self._master in r:
                    try:
                        data = os.read(self._master, 4096)
                    except BlockingIOError:
                        data = b""
                    except OSError:  # slave side gone
                        time.sleep(0.01)
                        continue
                    for line in splitter.feed(data):
                        self._handle(line)
                self._check_watchdog()
        except BaseException as exc:  # pragma: no cover - reported through .error
            self._error = exc

    def _advance(self, now: float) -> None:
        self._pressure = regulator_step(
            self._pressure, self._setpoint, now - self._t_state, self.time_constant_s
        )
        self._t_state = now

    def _measure(self) -> np.ndarray:
        self._advance(self._now())
        m = self._pressure.copy()
        if self.noise_pa > 0:
            m = m + self._rng.normal(0.0, self.noise_pa, self.n_channels)
        return np.rint(m)

    def _vent_locked(self) -> None:
        self._advance(self._now())
        self._setpoint[:] = 0.0
        self._watchdog_armed = False
        self.n_vents += 1

    def _latch(self, code: str, text: str) -> bytes:
        self._vent_locked()
        self._fault = (code, text)
        return sp.encode_fault(code, text)

    def _check_watchdog(self) -> None:
        if self.watchdog_s is None:
            return
        out = None
        with self._lock:
            now = self._now()
            if self._watchdog_armed and now - self._last_command_t > self.watchdog_s:
                out = self._latch(
                    "WATCHDOG", f"no command for {self.watchdog_s * 1e3:.0f} ms; vented"
                )
        if out is not None and self.mode != "silent":
            self._write(out)

    def _write(self, data: bytes) -> None:
        assert self._master is not None
        view = memoryview(data)
        deadline = time.perf_counter() + 0.5
        while view:
            try:
                n = os.write(self._master, view)
                view = view[n:]
            except BlockingIOError:
                if time.perf_counter() > deadline:
                    return  # host is not reading: drop the answer
                select.select([], [self._master], [], 0.01)
            except OSError:
                return

    def _injected(self) -> bool:
        return self.mode != "normal" and self._n_set > self.after

    def _handle(self, line: bytes) -> None:
        with self._lock:
            self._received.append(line)
            if self.mode == "silent" and self._n_set >= self.after:
                return  # a hung firmware: reads, but neither acts nor answers
            try:
                msg = sp.parse_line(line)
            except DriverProtocolError as exc:
                reply = self._latch(
                    "CHECKSUM" if "checksum" in exc.reason else "SYNTAX", exc.reason[:80]
                )
                delay = 0.0
            else:
                reply, delay = self._respond(msg)
        if reply is None:
            return
        delay += self.ack_delay_s
        if delay > 0:
            # answers are sent in order; the firmware is busy meanwhile (like a real one)
            self._stop.wait(delay)
        self._write(reply)

    def _respond(self, msg: sp.Message) -> tuple[bytes | None, float]:
        now = self._now()
        if isinstance(msg, sp.HelloMessage):
            self.n_hellos += 1
            if msg.protocol_version != self.protocol_version:
                return self._latch(
                    "VERSION", f"supported protocol version {self.protocol_version}"
                ), 0.0
            self._session = True
            self._fault = None
            return sp.encode_ok(
                self.firmware_version,
                n_channels=self.n_channels,
                max_pressure_pa=self.max_pressure_pa,
                watchdog_s=self.watchdog_s,
                protocol_version=self.protocol_version,
            ), 0.0
        if not self._session:
            return self._latch("STATE", "no HELLO yet"), 0.0
        if isinstance(msg, sp.VentMessage):
            self._last_command_t = now
            self._vent_locked()
            return sp.encode_ack(msg.seq, self._measure()), 0.0
        if isinstance(msg, sp.ReadMessage):
            self._last_command_t = now
            return sp.encode_ack(msg.seq, self._measure()), 0.0
        if isinstance(msg, sp.SetMessage):
            self._last_command_t = now
            self._commands.append(msg.pressures_pa)
            if self._fault is not None:
                return sp.encode_fault(*self._fault), 0.0
            if len(msg.pressures_pa) != self.n_channels:
                return self._latch(
                    "CHANNELS", f"{len(msg.pressures_pa)} pressures for {self.n_channels} channels"
                ), 0.0
            p = np.asarray(msg.pressures_pa, dtype=np.float64)
            over = np.flatnonzero(p > self.max_pressure_pa)
            if over.size:
                i = int(over[0])
                return self._latch(
                    "RANGE",
                    f"channel {i + 1} command {int(p[i])} Pa above max "
                    f"{self.max_pressure_pa[i]:.0f} Pa",
                ), 0.0
            self._n_set += 1
            if self.mode == "fault" and self._injected():
                i = 0
                return self._latch(
                    "OVERPRESSURE",
                    f"channel {i + 1} measured {self.max_pressure_pa[i] * 1.1:.0f} Pa above max "
                    f"{self.max_pressure_pa[i]:.0f} Pa",
                ), 0.0
            self._advance(now)
            self._setpoint = p * self._gain
            self._watchdog_armed = bool(np.any(p > 0))
            measured = self._measure()
            if self._injected():
                if self.mode == "garbage":
                    junk = self._rng.integers(0, 256, int(self._rng.integers(5, 40)))
                    return bytes(junk.astype(np.uint8)).replace(b"\n", b"?") + b"\n", 0.0
                if self.mode == "bad-checksum":
                    good = sp.encode_ack(msg.seq, measured)
                    cc = int(good[-3:-1], 16) ^ 0x5A
                    return good[:-3] + b"%02X\n" % cc, 0.0
                if self.mode == "wrong-seq":
                    return sp.encode_ack((msg.seq + 7) % sp.SEQ_MODULO, measured), 0.0
                if self.mode == "late" and not self._late_done:
                    self._late_done = True
                    return sp.encode_ack(msg.seq, measured), self.late_by_s
            return sp.encode_ack(msg.seq, measured), 0.0
        # OK / ACK / FAULT are device-to-host messages
        return self._latch("SYNTAX", f"unexpected {type(msg).__name__} from host"), 0.0
