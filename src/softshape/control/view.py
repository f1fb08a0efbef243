"""Live 3D view and recording of control runs in the Rerun viewer (the optional ``view`` extra).

:class:`RunView` writes one fixed-size record per control cycle into a shared-memory ring
(a few microseconds, never waiting: a full ring drops the record); a logging process reads
the ring, solves the 3D shapes and does all the Rerun logging, so nothing of the view runs
in the loop's process but that store. :func:`record_log` turns an existing run log (CSV)
into a recording. Entities, units, the design and its measured cost are in
``docs/views.md``.
"""

from __future__ import annotations

import importlib.util
import math
import os
import socket
import subprocess
import sys
import threading
import time
import warnings
import weakref
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError, optional_import
from ._view_logger import (
    TIMELINE,
    LocalChannel,
    Sinks,
    finish,
    log_curve,
    logger_main,
    model_curves,
    open_recording,
    resampled,
    send_series,
    series_names,
    set_autogroup_nice,
    shape_width,
    sinks_of,
)
from ._view_ring import Ring
from .log import read_log

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..models.robot import Robot
    from .trajectory import Trajectory

__all__ = [
    "TIMELINE",
    "RunView",
    "ViewStats",
    "ViewWarning",
    "model_curves",
    "record_log",
    "rerun_available",
    "show_recording",
]

_SHAPE_SLOTS = 16  # 3D frames that may wait for the logger; more are dropped
_CHECK_EVERY = 256  # cycles between two looks at whether the logger is alive
_CLOSE_WAIT_S = 120.0  # most time the logger may take to log what is left and flush [s]
_LOGGER_OWN_SESSION = True  # False: in the loop's session (benchmarks/test_bench_view.py)


class ViewWarning(UserWarning):
    """The view's logger stopped; the run goes on without the view."""


def rerun_available() -> bool:
    """Whether the Rerun SDK (``rerun-sdk``) can be imported."""
    return importlib.util.find_spec("rerun") is not None


def _need_rerun() -> None:
    if not rerun_available():
        raise SoftshapeError(
            "the live view needs the Rerun SDK: pip install 'softshape[view]' (rerun-sdk)"
        )


def _rerun() -> Any:
    _need_rerun()
    return optional_import("rerun", extra="view", package="rerun-sdk", purpose="the live view")


@dataclass(frozen=True)
class ViewStats:
    """What a :class:`RunView` did.

    Attributes
    ----------
    frames : int
        Cycle records logged as time-series rows.
    dropped : int
        Cycle records dropped because the logger was behind or gone (the loop never waits).
    shapes : int
        3D frames logged (target, commanded, predicted and measured shapes).
    record_path : str or None
        The recording file, if one was written.
    cpu_s : float
        CPU time of the logger [s] (its process, or thread) from when it was ready, its start
        not counted; ``nan`` for :func:`record_log` and for a logger that did not report.
    error : str or None
        Why not everything reached its destination (a viewer that went away, a logger that
        ended early), or None.
    shapes_dropped : int
        3D frames dropped because the logger was behind or gone.
    """

    frames: int
    dropped: int
    shapes: int
    record_path: str | None
    cpu_s: float = math.nan
    error: str | None = None
    shapes_dropped: int = 0


class _SensorTap:
    """A shape sensor that passes every read through and keeps the last measurement."""

    def __init__(self, sensor: Any) -> None:
        self._sensor = sensor
        self.last: Any = None

    def read(self) -> Any:
        m = self._sensor.read()
        if m is not None:
            self.last = m
        return m

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "_sensor":  # copy/pickle probes: no recursion
            raise AttributeError(name)
        return getattr(self._sensor, name)


class _Link:
    """The loop's side of the logger: its process (or thread) and the message channel."""

    def __init__(
        self,
        robot: Robot,
        loads: Loads | None,
        series: Ring,
        shapes: Ring,
        sinks: Sinks,
        *,
        process: bool,
    ) -> None:
        self.series, self.shapes = series, shapes
        self._is_process = bool(process) and os.name == "posix"
        if self._is_process:
            # a fresh interpreter (not a fork: the loop's process may have threads, whose
            # held locks a fork would copy), started as a module so that the caller's own
            # script is not run again, in a session of its own (Ctrl-C is the loop's to
            # handle; the loop's process tells the logger when to stop), whose autogroup the
            # logger sets to niceness 19 (docs/views.md)
            mine, theirs = socket.socketpair()
            fds = (theirs.fileno(), series.fd, shapes.fd)
            env = dict(os.environ)
            env["PYTHONPATH"] = os.pathsep.join(
                [str(Path(__file__).resolve().parents[2]), env.get("PYTHONPATH", "")]
            ).rstrip(os.pathsep)
            self.worker: Any = subprocess.Popen(
                [sys.executable, "-m", "softshape.control._view_proc", *map(str, fds)],
                pass_fds=fds,
                env=env,
                stdin=subprocess.DEVNULL,
                **({"start_new_session": True} if _LOGGER_OWN_SESSION else {"process_group": 0}),
            )
            theirs.close()  # the logger's end lives in the logger: its death is an EOF here
            self.conn = Connection(mine.detach())
            self.conn.send(list(sys.path))
            self.conn.send((robot, loads, series.handle()[:2], shapes.handle()[:2], sinks))
        else:
            self.conn, child = LocalChannel.pair()
            self.worker = threading.Thread(
                target=logger_main,
                args=(child, robot, loads, series.handle(), shapes.handle(), sinks, False),
                name="softshape-view",
                daemon=True,
            )
            self.worker.start()
        self.ready = False
        self.result: tuple | None = None
        self.early: str | None = None  # the logger's message when it could not start

    def exit_note(self) -> str:
        code = self.worker.poll() if self._is_process else None
        return "" if code is None else f" (exit code {code})"

    def alive(self) -> bool:
        return self.worker.poll() is None if self._is_process else self.worker.is_alive()

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until the logger has opened the recording; its error as a SoftshapeError."""
        end = time.monotonic() + timeout_s
        while not self.ready:
            msg = self._poll(0.2)
            if msg is not None and msg[0] == "ready":
                self.ready = True
            elif msg is not None:
                self.early = msg[1] if msg[0] == "error" else str(msg[4])
                raise SoftshapeError(f"the view could not start: {self.early}")
            elif not self.alive():
                self.early = (
                    f"the view's logging process ended before it was ready{self.exit_note()}"
                )
                raise SoftshapeError(self.early)
            elif time.monotonic() > end:
                raise SoftshapeError(
                    f"the view's logging process was not ready after {timeout_s:g} s"
                )

    def _poll(self, timeout_s: float) -> tuple | None:
        try:
            return self.conn.recv() if self.conn.poll(timeout_s) else None
        except (EOFError, OSError):
            return None

    def send(self, msg: tuple) -> None:
        try:
            self.conn.send(msg)
        except (OSError, ValueError):  # a logger gone: noticed by the loop's side
            pass

    def close(self) -> tuple:
        """Tell the logger what was written, wait for it to log it and flush; returns
        ``(frames, shapes, cpu_s, error)``."""
        if self.result is not None:
            return self.result
        if self._is_process:  # the loop is done: the logger's autogroup back to niceness 0
            set_autogroup_nice(0, self.worker.pid)  # (at 19 it may get no processor to do so)
        self.send(("close", self.series.written, self.shapes.written))
        stats = None
        end = time.monotonic() + _CLOSE_WAIT_S
        while stats is None and time.monotonic() < end:
            msg = self._poll(0.2)
            if msg is not None and msg[0] == "stats":
                stats = msg
            elif msg is None and not self.alive():
                msg = self._poll(0.0)  # a last word sent just before it ended
                stats = msg if msg is not None and msg[0] == "stats" else None
                break
        if self._is_process:
            if self.alive() and stats is None:
                self.worker.terminate()  # its SIGTERM handler still flushes
            try:
                self.worker.wait(10.0)
            except subprocess.TimeoutExpired:
                self.worker.kill()
                self.worker.wait(5.0)
        else:
            self.worker.join(10.0)
        if stats is not None:
            self.result = (int(stats[1]), int(stats[2]), float(stats[3]), stats[4])
        else:
            why = self.early or (
                f"the view's logger ended early{self.exit_note()}: the recording holds what it "
                "logged until then"
            )
            self.result = (
                self.series.taken_by_reader(),
                self.shapes.taken_by_reader(),
                math.nan,
                why,
            )
        if self._is_process:
            self.conn.close()
        for fd in (self.series.fd, self.shapes.fd):
            os.close(fd)
        return self.result


def _close_link(link: _Link) -> None:
    link.close()


class RunView:
    """Live view and recording of a control run, logged outside the loop's process.

    Parameters
    ----------
    robot : Robot
        The controlled robot (its model gives the commanded and predicted shapes).
    record : str or Path, optional
        Write the recording to this ``.rrd`` file.
    spawn : bool
        Start a Rerun viewer and stream to it.
    url : str, optional
        Stream to a running viewer at this gRPC address (``rerun+http://host:9876/proxy``).
    loads : Loads, optional
        Loads of the model shapes (default: the robot's own weight).
    shape_hz : float
        3D frames per second of run time (default 10); the time series get every cycle.
    queue_size : int
        Cycle records that may wait for the logger; more are dropped (default 4096).
    process : bool
        Log in a process of its own (default), started now: its imports and the model's
        compiled kernels load while the run is planned. ``False``: a thread of this process
        (for tests; it competes with the loop for the interpreter lock).
    max_markers : int
        Most markers of a measurement shown in the 3D frames (default 64); a measurement
        with more is left out of them.
    ready_timeout_s : float
        Most time :meth:`attach` waits for the logger to be ready [s] (default 300: its first
        start may compile the model's kernels).

    Notes
    -----
    Use :meth:`tap` on the shape sensor (to see the measured markers), pass :meth:`on_cycle`
    as the ``on_cycle`` callback of :meth:`Controller.run`, after :meth:`attach`; then
    :meth:`close` (or use the view as a context manager; a view not closed is closed when
    the interpreter exits). A logger that dies does not stop the loop: a
    :class:`ViewWarning` once, and the records are counted as dropped.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        record: str | Path | None = None,
        spawn: bool = False,
        url: str | None = None,
        loads: Loads | None = None,
        shape_hz: float = 10.0,
        queue_size: int = 4096,
        process: bool = True,
        max_markers: int = 64,
        ready_timeout_s: float = 300.0,
    ) -> None:
        _need_rerun()  # not imported here: the logger's process does the logging
        if not (shape_hz > 0 and math.isfinite(shape_hz)):
            raise SoftshapeError(f"shape_hz = {shape_hz} Hz: expected a positive rate")
        if int(queue_size) < 1:
            raise SoftshapeError(f"queue_size = {queue_size}: expected at least 1 record")
        if int(max_markers) < 0:
            raise SoftshapeError(f"max_markers = {max_markers}: expected 0 or more markers")
        self.robot = robot
        self.record_path = None if record is None else str(record)
        sinks = sinks_of(record=record, spawn=spawn, url=url, name=f"softshape run: {robot.name}")
        n = robot.n_chambers
        self._n, self._max_markers = n, int(max_markers)
        self._series = Ring(int(queue_size), 3 + 2 * n)
        self._shapes = Ring(_SHAPE_SLOTS, shape_width(n, self._max_markers))
        self._shape_row = np.full(self._shapes.width, math.nan)
        self._shape_dt = 1.0 / float(shape_hz)
        self._t_shape = -math.inf
        self._ready_timeout_s = float(ready_timeout_s)
        self._link = _Link(robot, loads, self._series, self._shapes, sinks, process=process)
        self._finalizer = weakref.finalize(self, _close_link, self._link)
        self._ctl: Any = None
        self._tap: _SensorTap | None = None
        self._sent_m: Any = None
        self._cycles = 0
        self._lost = 0  # records not even offered: the logger was gone
        self._dead = False
        self._stats: ViewStats | None = None

    def __enter__(self) -> RunView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- loop side
    def tap(self, sensor: Any) -> Any:
        """The sensor to give the controller: ``sensor`` with its measurements seen here."""
        if sensor is None:
            return None
        self._tap = _SensorTap(sensor)
        return self._tap

    def attach(self, controller: Any, trajectory: Trajectory | None = None) -> None:
        """Follow ``controller`` (its trajectory gives the target shapes); waits for the
        logger to be ready.

        Raises
        ------
        SoftshapeError
            The logger could not open the recording (a viewer that did not start...).
        """
        self._link.wait_ready(self._ready_timeout_s)
        self._ctl = controller
        self._link.send(("trajectory", trajectory))

    def on_cycle(self, cycle: int) -> None:
        """The ``on_cycle`` callback: one record into the ring, never waiting (a full ring
        drops it)."""
        if self._dead:
            self._lost += 1
            return
        t, traj, _phase, cmd, meas, lat, sme = self._ctl.live_frame()
        self._series.push(t, *cmd.tolist(), *meas.tolist(), lat, sme)
        if t - self._t_shape >= self._shape_dt - 1e-12:
            self._t_shape = t
            self._push_shape(t, traj, cmd)
        self._cycles += 1
        if self._cycles % _CHECK_EVERY == 0 and not self._link.alive():
            self._dead = True
            warnings.warn(
                f"the view's logger ended{self._link.exit_note()}: the run goes on without "
                "the view",
                ViewWarning,
                stacklevel=2,
            )

    def _push_shape(self, t: float, traj: float, cmd: np.ndarray) -> None:
        row, n, mm = self._shape_row, self._n, self._max_markers
        row[0], row[1] = t, traj
        row[2 : 2 + n] = cmd
        m = None if self._tap is None else self._tap.last
        k = -1
        if m is not None and m is not self._sent_m:
            pts = np.asarray(m.points_m, dtype=np.float64)
            if pts.shape[0] <= mm:
                k = pts.shape[0]
                row[3 + n : 3 + n + 3 * k] = pts.ravel()
                row[3 + n + 3 * mm : 3 + n + 3 * mm + k] = m.arc_lengths_m
        row[2 + n] = k
        if self._shapes.push_array(row) and k >= 0:
            self._sent_m = m

    def close(self) -> ViewStats:
        """Let the logger log what is waiting, flush and close the recording; returns what
        was logged."""
        if self._stats is None:
            frames, shapes, cpu, error = self._link.close()
            self._finalizer.detach()
            # records the logger never took (it ended early) are dropped ones too
            self._stats = ViewStats(
                frames,
                self._series.dropped + self._lost + self._series.written - frames,
                shapes,
                self.record_path,
                cpu,
                error,
                self._shapes.dropped + self._shapes.written - shapes,
            )
        return self._stats


def record_log(
    log_path: str | Path,
    robot: Robot,
    out: str | Path,
    *,
    trajectory: Trajectory | None = None,
    loads: Loads | None = None,
    shape_hz: float = 10.0,
) -> ViewStats:
    """Turn a run log (the CSV of ``softshape run --log``) into a Rerun recording.

    Parameters
    ----------
    log_path : str or Path
        The log.
    robot : Robot
        The robot of the run (chamber names and the model shapes of the commands).
    out : str or Path
        The recording file (``.rrd``).
    trajectory : Trajectory, optional
        The run's targets (the log does not hold them); logged as the target shape.
    loads : Loads, optional
        Loads of the model shapes (default: the robot's own weight).
    shape_hz : float
        3D frames per second of run time (default 10).

    Returns
    -------
    ViewStats

    Raises
    ------
    SoftshapeError
        An unreadable log, or one whose chamber columns are not the robot's.
    """
    rr = _rerun()
    if not (shape_hz > 0 and math.isfinite(shape_hz)):
        raise SoftshapeError(f"shape_hz = {shape_hz} Hz: expected a positive rate")
    cols = read_log(log_path)
    names = series_names(robot)
    need = [f"{k}_{nm}_pa" for k in ("cmd", "meas") for nm in names]
    need += ["time_s", "traj_s", "latency_s", "sme_m", "sme_true_m"]
    missing = [c for c in need if c not in cols]
    if missing:
        raise SoftshapeError(
            f"log {log_path}: no column(s) {', '.join(missing)} (robot {robot.name} has "
            f"chambers {', '.join(names)}): a log of another robot?"
        )
    t = cols["time_s"]
    cmd = np.stack([cols[f"cmd_{nm}_pa"] for nm in names], axis=1)
    meas = np.stack([cols[f"meas_{nm}_pa"] for nm in names], axis=1)
    sme = np.where(np.isfinite(cols["sme_true_m"]), cols["sme_true_m"], cols["sme_m"])
    rows = np.column_stack([t, cmd, meas, cols["latency_s"], sme])
    rec = open_recording(
        rr, Sinks(record=str(out), name=f"softshape run log: {Path(log_path).name}")
    )
    send_series(rr, rec, names, rows)
    n = 0
    t_last = -math.inf
    dt = 1.0 / float(shape_hz)
    for k in range(t.size):
        if not t[k] - t_last >= dt - 1e-12:
            continue
        t_last = t[k]
        rec.set_time(TIMELINE, duration=float(t[k]))
        traj = cols["traj_s"][k]
        if trajectory is not None and math.isfinite(traj):
            log_curve(rr, rec, "target", resampled(trajectory.points_at(float(traj))))
        for name, pts in model_curves(robot, loads, cmd[k]).items():
            log_curve(rr, rec, name, pts)
        n += 1
    error = finish(rec)
    return ViewStats(int(t.size), 0, n, str(out), error=error)


def show_recording(path: str | Path) -> None:
    """Open a recording in a Rerun viewer started here.

    Raises
    ------
    SoftshapeError
        The viewer did not start (no display), or could not be given the file.
    """
    rr = _rerun()
    rec = open_recording(rr, Sinks(spawn=True, name=f"softshape: {path}"))
    rec.log_file_from_path(str(path))
    error = finish(rec)
    if error is not None:
        raise SoftshapeError(error)
