"""The reference firmware (``firmware/core``) built with the system C compiler into a device
program on a pseudo-terminal (``firmware/host/ssfw_pty.c``), behind the interface of
:class:`softshape.control.fake_device.FakeDevice`, so that the same end-to-end tests run
against both.

The program's simulated regulators follow the same first-order law as the fake's; their time
comes from the test's clock (the program asks for it on its standard input) when one is
given. The harness mirrors the program's events (lines received, commands, vents, faults,
setpoints) and synchronises with it before answering any inspection.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from softshape.control.fake_device import regulator_step

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
SOURCES = [FIRMWARE / "host" / "ssfw_pty.c", FIRMWARE / "core" / "ssfw.c"]
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]
THREAD_NAME = "softshape-fw-device"


def compiler() -> str | None:
    """The system C compiler (``$CC``, ``cc``, ``gcc`` or ``clang``), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def build(out_dir: Path, *, sources: list[Path] | None = None, name: str = "ssfw_pty") -> Path:
    """Compile the device program into ``out_dir``; raises CalledProcessError with the
    compiler's messages on failure."""
    cc = compiler()
    if cc is None:
        raise FileNotFoundError("no C compiler (cc, gcc or clang) on PATH")
    exe = Path(out_dir) / name
    cmd = [cc, *CFLAGS, "-o", str(exe), *map(str, sources or SOURCES), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


class FirmwareDevice:
    """The compiled firmware on a pseudo-terminal, with FakeDevice's constructor and
    inspection (``port``, ``commands``, ``received_lines``, ``fault``, ``n_vents``,
    ``n_hellos``, ``gains``, ``setpoints_pa``, ``pressures_pa()``).

    ``program`` is the built executable (:func:`build`); ``slew_pa_s`` is the firmware's own
    slew limit (default none, as the fake's) and ``margin_pa`` the margin of its overpressure
    check (default 5 % of the smallest channel maximum); ``mode="fault"`` makes channel 1's
    sensor read 110 % of its maximum after ``after`` SETs, which the check reports.
    """

    def __init__(
        self,
        n_channels: int = 3,
        *,
        program: Path,
        max_pressure_pa: object = 150e3,
        time_constant_s: float = 0.5e-3,
        accuracy: float = 0.02,
        residual_pa: object = 0.0,
        mode: str = "normal",
        after: int = 0,
        late_by_s: float = 0.1,
        watchdog_s: float | None = None,
        firmware_version: str = "fake-1.0",
        protocol_version: int = 1,
        seed: int = 0,
        clock: object = None,
        slew_pa_s: float = 0.0,
        margin_pa: float | None = None,
    ) -> None:
        self.n_channels = n = int(n_channels)
        m = np.asarray(max_pressure_pa, dtype=np.float64)
        self.max_pressure_pa = np.full(n, float(m)) if m.ndim == 0 else m
        rng = np.random.default_rng(seed)  # the fake's gain errors for the same seed
        self._gain = 1.0 + rng.uniform(-accuracy, accuracy, n)
        r = np.asarray(residual_pa, dtype=np.float64)
        r = np.full(n, float(r)) if r.ndim == 0 else r
        self.time_constant_s = float(time_constant_s)
        self._clock = clock
        self._args = [
            str(program),
            "--channels", str(n),
            "--max-pa", ",".join(f"{v:.17g}" for v in self.max_pressure_pa),
            "--tau-s", f"{time_constant_s:.17g}",
            "--gains", ",".join(f"{g:.17g}" for g in self._gain),
            "--fw", firmware_version,
            "--proto", str(protocol_version),
            "--mode", mode,
            "--after", str(after),
            "--late-s", f"{late_by_s:.17g}",
            "--seed", str(seed),
            "--slew-pa-s", str(int(slew_pa_s)),
        ]  # fmt: skip
        if np.any(r > 0):
            self._args += ["--residual-pa", ",".join(f"{v:.17g}" for v in r)]
        if watchdog_s is not None:
            self._args += ["--watchdog-ms", str(round(watchdog_s * 1e3))]
        if margin_pa is None:  # above the regulators' accuracy: a real overpressure only
            margin_pa = 0.05 * float(np.min(self.max_pressure_pa))
        self._args += ["--margin-pa", str(int(margin_pa))]
        if clock is not None:
            self._args.append("--sim-clock")
        self._lock = threading.Lock()
        self._commands: list[tuple[int, ...]] = []
        self._received: list[bytes] = []
        self._fault: tuple[str, str] | None = None
        self._vents = 0
        self._hellos = 0
        self._p = np.zeros(n)
        self._sp = np.zeros(n)
        self._t_state: float | None = None
        self.setpoint_log: list[tuple[float, np.ndarray]] = []
        self._sync_seen = -1
        self._sync_n = 0
        self._sync = threading.Condition(self._lock)
        self._proc: subprocess.Popen | None = None
        self._stdin: Any = None
        self._thread: threading.Thread | None = None
        self.port: str | None = None

    # ------------------------------------------------------------------ lifecycle
    def _now(self) -> float:
        return self._clock.now() if self._clock is not None else time.monotonic()  # type: ignore[attr-defined]

    def start(self) -> str:
        self._proc = subprocess.Popen(
            self._args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0
        )
        assert self._proc.stdout is not None
        self._stdin = self._proc.stdin
        while True:
            line = self._proc.stdout.readline()
            if not line:
                raise RuntimeError(f"the firmware program ended at start: {self._args}")
            if self._event(line.decode().rstrip("\n")):
                break
        self._thread = threading.Thread(target=self._read, name=THREAD_NAME, daemon=True)
        self._thread.start()
        return self.port  # type: ignore[return-value]

    def stop(self) -> None:
        proc = self._proc
        if proc is not None:
            try:
                proc.stdin.close()  # type: ignore[union-attr]
            except OSError:
                pass
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:  # pragma: no cover - defensive
                proc.kill()
                proc.wait()
        if self._thread is not None:  # it ends with the program's output
            self._thread.join(5.0)
            self._thread = None
        self._proc = None

    def __enter__(self) -> FirmwareDevice:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    # ------------------------------------------------------------------ events
    def _read(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        for raw in self._proc.stdout:
            self._event(raw.decode(errors="replace").rstrip("\n"))

    def _event(self, line: str) -> bool:
        kind, _, rest = line.partition(" ")
        if kind == "T?":
            try:
                self._stdin.write(f"T {self._now()!r}\n".encode())
            except (OSError, ValueError):  # the program is being stopped
                pass
            return False
        with self._lock:
            if kind == "PORT":
                self.port = rest
                return True
            if kind == "R":
                self._received.append(bytes.fromhex(rest))
            elif kind == "C":
                self._commands.append(tuple(int(v) for v in rest.split()))
            elif kind == "H":
                self._hellos += 1
            elif kind == "V":
                self._vents = int(rest)
            elif kind == "F":
                code, _, text = rest.partition(" ")
                self._fault = (code, text) if code else None
            elif kind == "S":
                vals = [float(v) for v in rest.split()]
                t, sp = vals[0], np.array(vals[1:])
                if self._t_state is None:
                    self._p = sp.copy()
                else:
                    self._p = regulator_step(
                        self._p, self._sp, t - self._t_state, self.time_constant_s
                    )
                self._t_state, self._sp = t, sp
                self.setpoint_log.append((t, sp))
            elif kind == "Y":
                self._sync_seen = int(rest)
                self._sync.notify_all()
        return False

    def sync(self, timeout_s: float = 10.0) -> None:
        """Wait until every event the program emitted so far has been handled (after
        :meth:`stop`, every event was)."""
        if self._proc is None:
            return
        with self._lock:
            self._sync_n += 1
            k = self._sync_n
        self._stdin.write(f"Y {k}\n".encode())
        with self._lock:
            if not self._sync.wait_for(lambda: self._sync_seen >= k, timeout_s):
                raise RuntimeError("the firmware program did not answer a synchronisation")

    # ------------------------------------------------------------------ inspection
    @property
    def commands(self) -> list[tuple[int, ...]]:
        self.sync()
        with self._lock:
            return list(self._commands)

    @property
    def received_lines(self) -> list[bytes]:
        self.sync()
        with self._lock:
            return list(self._received)

    @property
    def fault(self) -> tuple[str, str] | None:
        self.sync()
        with self._lock:
            return self._fault

    @property
    def n_vents(self) -> int:
        self.sync()
        with self._lock:
            return self._vents

    @property
    def n_hellos(self) -> int:
        self.sync()
        with self._lock:
            return self._hellos

    @property
    def gains(self) -> np.ndarray:
        return self._gain.copy()

    @property
    def setpoints_pa(self) -> np.ndarray:
        self.sync()
        with self._lock:
            return self._sp.copy()

    def pressures_pa(self) -> np.ndarray:
        self.sync()
        with self._lock:
            t0 = self._t_state if self._t_state is not None else self._now()
            return regulator_step(self._p, self._sp, self._now() - t0, self.time_constant_s)
