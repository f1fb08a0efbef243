"""The logging side of :class:`softshape.control.view.RunView`: everything that calls the
Rerun SDK or solves a model for the view. It runs in the view's logging process (or, for
tests, a thread), reads the loop's records from shared-memory rings and writes the recording.
Entities and units are listed in ``docs/views.md``.
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import signal
import socket
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError, optional_import
from ..curves.ph_quintic import CurveWarning
from ..models.checks import InputWarning
from ._view_ring import Ring
from .sensors import ShapeMeasurement

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..models.robot import Robot
    from .trajectory import Trajectory

TIMELINE = "run_time"
"""The recording's timeline: run time [s] from the session's start (the log's ``time_s``)."""

SHAPE_POINTS = 41  # points of each logged curve
BATCH_EVERY_S = 0.2  # the logger's period [s, wall clock]: batches of 100 rows at 500 Hz
BATCH_ROWS = 2048  # most time-series rows sent in one batch
LOGGER_NICE = 19  # the logging process: the lowest priority of ordinary scheduling
_VIEWER_PORT = 9876  # the Rerun viewer's default gRPC port
_VIEWER_WAIT_S = 8.0  # how long a started viewer may take to listen [s]
_COLORS = {
    "target": (220, 40, 40),
    "commanded": (40, 90, 230),
    "predicted": (30, 160, 60),
    "markers": (250, 160, 0),
    "markers_fit": (250, 160, 0),
}
_VIEWER_HINT = (
    "save a recording (softshape run --record FILE.rrd, or view-log) and open it with "
    "`rerun FILE.rrd` where there is a display, or stream to a viewer running there "
    "(softshape run --view-url)"
)


@dataclass(frozen=True)
class Sinks:
    """Where a recording goes: a file, a viewer started here, a running viewer's address."""

    record: str | None = None
    spawn: bool = False
    url: str | None = None
    name: str = "softshape"


def check_display() -> None:
    """Raise a :class:`SoftshapeError` where the Rerun viewer cannot open a window."""
    if sys.platform.startswith("linux") and not any(
        os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")
    ):
        raise SoftshapeError(
            "the Rerun viewer cannot start: no display (DISPLAY and WAYLAND_DISPLAY are "
            f"not set): {_VIEWER_HINT}"
        )


def open_recording(rr: Any, sinks: Sinks) -> Any:
    """A recording stream writing to ``sinks`` (the viewer started first, if asked)."""
    rec = rr.RecordingStream("softshape")
    out: list[Any] = []
    if sinks.spawn:
        check_display()
        rec.spawn(port=_VIEWER_PORT, connect=False)
        if not _listening(_VIEWER_PORT, _VIEWER_WAIT_S):
            raise SoftshapeError(
                f"the Rerun viewer did not start (nothing listens on port {_VIEWER_PORT} after "
                f"{_VIEWER_WAIT_S:g} s): {_VIEWER_HINT}"
            )
        out.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{_VIEWER_PORT}/proxy"))
    if sinks.url is not None:
        out.append(rr.GrpcSink(sinks.url))
    if sinks.record is not None:
        out.append(rr.FileSink(str(sinks.record)))
    if not out:
        raise SoftshapeError("RunView: nothing to do: give record=, spawn=True or url=")
    rec.set_sinks(*out)
    rec.send_recording_name(sinks.name)
    return rec


def _listening(port: int, wait_s: float) -> bool:
    """Whether something accepts TCP connections on 127.0.0.1:port within ``wait_s``."""
    end = time.monotonic() + wait_s
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return True
        except OSError:
            if time.monotonic() > end:
                return False
            time.sleep(0.2)


def finish(rec: Any) -> str | None:
    """Flush and close a recording stream; a sink that failed (a viewer gone) is a message."""
    try:
        rec.flush()
    except Exception as exc:  # the SDK raises RuntimeError for an unreachable viewer
        return f"the view's data could not all be sent: {exc}"
    finally:
        rec.disconnect()
    return None


def series_names(robot: Robot) -> list[str]:
    """The chambers' names in the entity paths (``P1``... for unnamed chambers)."""
    return [c.name or f"P{i + 1}" for i, c in enumerate(robot.chambers)]


def send_series(rr: Any, rec: Any, names: list[str], rows: np.ndarray) -> None:
    """Send time-series rows ``(time_s, cmd..., meas..., latency_s, sme_m)`` as columns."""
    if rows.shape[0] == 0:
        return
    n = len(names)
    times = [rr.TimeColumn(TIMELINE, duration=rows[:, 0])]
    cols = {}
    for i, nm in enumerate(names):
        cols[f"pressure/command_kpa/{nm}"] = rows[:, 1 + i] / 1e3
        cols[f"pressure/measured_kpa/{nm}"] = rows[:, 1 + n + i] / 1e3
    cols["timing/latency_ms"] = rows[:, 1 + 2 * n] * 1e3
    cols["error/sme_mm"] = rows[:, 2 + 2 * n] * 1e3
    for path, v in cols.items():
        rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=v))


def log_curve(rr: Any, rec: Any, name: str, points: np.ndarray | None) -> None:
    """Log a curve ``(N, 3)`` [m] as the line strip ``robot/<name>`` (non-finite: not)."""
    if points is None or not np.all(np.isfinite(points)):
        return
    rec.log(
        f"robot/{name}",
        rr.LineStrips3D([np.asarray(points)], colors=[_COLORS[name]], radii=0.002),
    )


def resampled(points: np.ndarray) -> np.ndarray:
    """A target polyline with at most ``SHAPE_POINTS`` points (its own points if fewer)."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] <= SHAPE_POINTS:
        return p
    idx = np.linspace(0, p.shape[0] - 1, SHAPE_POINTS).round().astype(int)
    return p[idx]


def model_curves(
    robot: Robot,
    loads: Loads | None,
    cmd_pa: np.ndarray,
    markers: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """The 3D curves of one instant, shape ``(SHAPE_POINTS, 3)`` [m] each: ``commanded``
    (PH-EB shape of the command), ``predicted`` (rod model's) and, given the markers'
    ``(points_m, arc_lengths_m)``, ``markers_fit`` (the PH spline fitted to them). A failed
    solve or fit leaves its curve out."""
    s = np.linspace(0.0, robot.length_m, SHAPE_POINTS)
    out: dict[str, np.ndarray] = {}
    # a near-straight robot's PH-EB curve warns of its near-degenerate quintics: not news
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        warnings.simplefilter("ignore", InputWarning)
        if np.all(np.isfinite(cmd_pa)):
            for name, model in (("commanded", "ph-eb"), ("predicted", "rod")):
                try:
                    out[name] = robot.forward(cmd_pa, loads=loads, model=model).at(s)
                except SoftshapeError:
                    pass
        if markers is not None:
            pts, arcs = markers
            m = ShapeMeasurement(0.0, pts, arcs, robot=robot)
            if m.n_visible >= 2:
                try:
                    out["markers_fit"] = m.shape.position_at(s)
                except SoftshapeError:
                    pass
    return out


def warm_up(robot: Robot, loads: Loads | None) -> None:
    """One 3D frame of the straight robot, markers and their fit included: the imports and
    compiled kernels of every solve load now, not during the run."""
    arcs = np.linspace(0.25, 1.0, 4) * robot.length_m
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        warnings.simplefilter("ignore", InputWarning)
        try:
            pts = robot.forward(np.zeros(robot.n_chambers), loads=loads, model="ph-eb").at(arcs)
        except SoftshapeError:
            pts = None
    model_curves(robot, loads, np.zeros(robot.n_chambers), None if pts is None else (pts, arcs))


def shape_width(n_chambers: int, max_markers: int) -> int:
    """Values of a 3D-frame record: ``t, traj, cmd(n), n_markers, points(3 M), arcs(M)``."""
    return 3 + n_chambers + 4 * max_markers


class LocalChannel:
    """One end of an in-process message channel with the methods of a
    ``multiprocessing.connection.Connection`` used here (the logging thread's)."""

    def __init__(self, inbox: queue.Queue, outbox: queue.Queue) -> None:
        self._in, self._out = inbox, outbox
        self._held: list[Any] = []

    @classmethod
    def pair(cls) -> tuple[LocalChannel, LocalChannel]:
        a, b = queue.Queue(), queue.Queue()
        return cls(a, b), cls(b, a)

    def send(self, msg: Any) -> None:
        self._out.put(msg)

    def poll(self, timeout: float = 0.0) -> bool:
        if not self._held:
            try:
                self._held.append(self._in.get(timeout=max(timeout, 1e-6)))
            except queue.Empty:
                return False
        return True

    def recv(self) -> Any:
        return self._held.pop(0) if self._held else self._in.get()


class Logger:
    """Takes the loop's records from the rings and logs them (time series in column batches,
    3D frames one by one)."""

    def __init__(
        self,
        rr: Any,
        rec: Any,
        robot: Robot,
        loads: Loads | None,
        series: Ring,
        shapes: Ring,
    ) -> None:
        self.rr, self.rec, self.robot, self.loads = rr, rec, robot, loads
        self.series, self.shapes = series, shapes
        self.names = series_names(robot)
        self.n = robot.n_chambers
        self.max_markers = (shapes.width - 3 - self.n) // 4
        self.trajectory: Trajectory | None = None
        self.frames = 0
        self.n_shapes = 0

    def drain(self) -> None:
        """Log every complete record waiting in the rings."""
        while True:
            rows = self.series.take(BATCH_ROWS)
            if rows.shape[0]:
                send_series(self.rr, self.rec, self.names, rows)
                self.frames += rows.shape[0]
            frames = self.shapes.take(1)
            for row in frames:
                self._log_shapes(row)
            if rows.shape[0] < BATCH_ROWS and not frames.shape[0]:
                return

    def _log_shapes(self, row: np.ndarray) -> None:
        rr, rec, n, mm = self.rr, self.rec, self.n, self.max_markers
        t, traj, cmd, k = float(row[0]), float(row[1]), row[2 : 2 + n], int(row[2 + n])
        rec.set_time(TIMELINE, duration=t)
        if self.trajectory is not None and math.isfinite(traj):
            log_curve(rr, rec, "target", resampled(self.trajectory.points_at(traj)))
        markers = None
        if k >= 0:
            pts = row[3 + n : 3 + n + 3 * mm].reshape(mm, 3)[:k]
            markers = (pts, row[3 + n + 3 * mm : 3 + n + 4 * mm][:k])
        for name, pts in model_curves(self.robot, self.loads, cmd, markers).items():
            log_curve(rr, rec, name, pts)
        if markers is not None:
            vis = np.all(np.isfinite(markers[0]), axis=1)
            rec.log(
                "robot/markers",
                rr.Points3D(markers[0][vis], colors=[_COLORS["markers"]], radii=0.003),
            )
        self.n_shapes += 1


def lower_threads_priority(nice: int = LOGGER_NICE) -> None:
    """Set the niceness of this process to ``nice``, of every thread of it (Linux:
    niceness is per thread, a new thread inherits its creator's; ``os.nice`` alone
    leaves the threads that the Rerun SDK and the numerical libraries have started)."""
    with contextlib.suppress(OSError, AttributeError):
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    for task in Path("/proc/self/task").glob("*"):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            os.setpriority(os.PRIO_PROCESS, int(task.name), nice)


def set_autogroup_nice(nice: int = LOGGER_NICE, pid: int | None = None) -> bool:
    """Set the niceness of the autogroup of this process (or of process ``pid``, of the
    same user) to ``nice`` (0 to 19: allowed without privileges, both ways), if the
    process leads a session of its own; whether it was set.

    Linux, where autogroups are on (as by default): the scheduler shares a core between
    the sessions' autogroups first, by their own niceness, then between the threads of one
    by theirs (docs/views.md). The kernel takes one such change per 0.1 s from all
    unprivileged processes together: a refused one is tried again, five times at most.
    """
    target = os.getpid() if pid is None else int(pid)
    try:
        if os.name != "posix" or os.getsid(target) != target:
            return False
    except OSError:  # no such process (any more)
        return False
    for _ in range(5):
        try:
            with open(f"/proc/{target}/autogroup", "w") as f:
                f.write(str(int(nice)))
            return True
        except BlockingIOError:  # EAGAIN: another change within 0.1 s
            time.sleep(0.11)
        except OSError:  # no autogroups (or no /proc)
            return False
    return False


def _stop_on_term(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def logger_main(
    conn: Any,
    robot: Robot,
    loads: Loads | None,
    series_handle: tuple,
    shapes_handle: tuple,
    sinks: Sinks,
    in_process: bool = True,
) -> None:
    """The logging process (or thread): open the recording, say ``ready`` (or ``error``),
    log what the rings bring until told to close (or the loop's process is gone), flush.

    Messages in: ``("trajectory", traj)``, ``("close", n_series, n_shapes)`` (the records
    written). Out: ``("ready", None)`` or ``("error", message)``, then
    ``("stats", frames, shapes, cpu_s, error)``.
    """
    if in_process:
        # Ctrl-C reaches the whole process group: the loop's process decides when to stop,
        # and tells this one; a terminate still flushes what was logged
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, _stop_on_term)
    cpu = time.process_time if in_process else time.thread_time
    try:
        rr = optional_import("rerun", extra="view", package="rerun-sdk", purpose="the live view")
        rec = open_recording(rr, sinks)
    except Exception as exc:
        conn.send(("error", str(exc)))
        return
    try:
        log = Logger(rr, rec, robot, loads, Ring(*series_handle), Ring(*shapes_handle))
    except Exception as exc:  # pragma: no cover - a bug: say it, do not hang the loop's side
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        finish(rec)
        return
    error = None
    cpu0 = cpu()
    try:
        if in_process:  # imports and compiled kernels now, while the run is planned
            warm_up(robot, loads)
            # then below the loop: where both want a core, the scheduler gives it to the
            # loop first (the logger catches up from the rings); all its threads, and its
            # session's autogroup (docs/views.md)
            lower_threads_priority()
            set_autogroup_nice(LOGGER_NICE)
        conn.send(("ready", None))
        cpu0 = cpu()
        started = False  # records wait in the rings until the trajectory is here
        total = None
        while total is None or (log.series.taken, log.shapes.taken) < total:
            try:
                if conn.poll(BATCH_EVERY_S):
                    msg = conn.recv()
                    if msg[0] == "trajectory":
                        log.trajectory, started = msg[1], True
                    elif msg[0] == "close":
                        total = (int(msg[1]), int(msg[2]))
                        if in_process:  # the loop is done: what is left, at once
                            set_autogroup_nice(0)
            except (EOFError, OSError):  # the loop's process is gone: log what is there
                total = (-1, -1)
                if in_process:
                    set_autogroup_nice(0)
            if started or total is not None:
                log.drain()
            if total == (-1, -1):
                break
    except (Exception, SystemExit) as exc:  # a terminate, or a bug: flush what was logged
        error = f"the logging stopped early: {type(exc).__name__}: {exc}"
        if in_process:
            set_autogroup_nice(0)
    finally:
        err = finish(rec)
        try:
            conn.send(("stats", log.frames, log.n_shapes, cpu() - cpu0, error or err))
        except (OSError, ValueError):
            pass


def _path(p: str | Path | None) -> str | None:
    return None if p is None else str(p)


def sinks_of(*, record: str | Path | None, spawn: bool, url: str | None, name: str) -> Sinks:
    """The :class:`Sinks` of a view's options (nothing opened yet)."""
    if not (record is not None or spawn or url is not None):
        raise SoftshapeError("RunView: nothing to do: give record=, spawn=True or url=")
    if spawn:
        check_display()
    return Sinks(record=_path(record), spawn=bool(spawn), url=url, name=name)
