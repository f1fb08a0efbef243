"""Live 3D view and recording of control runs in the Rerun viewer (the optional ``view`` extra).

:class:`RunView` takes one small snapshot per control cycle on the loop's thread (a
non-blocking put into a bounded queue; a full queue drops the frame) and does all the logging
and the shape computations on its own thread. :func:`record_log` turns an existing run log
(CSV) into a recording. Entities, units and timelines are listed in ``docs/views.md``.
"""

from __future__ import annotations

import importlib.util
import math
import multiprocessing
import os
import queue
import socket
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError
from ..curves.ph_quintic import CurveWarning
from ..models.checks import InputWarning
from .log import read_log
from .sensors import ShapeMeasurement

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..models.robot import Robot
    from .trajectory import Trajectory

__all__ = ["TIMELINE", "RunView", "ViewStats", "record_log", "rerun_available", "show_recording"]

TIMELINE = "run_time"
"""The recording's timeline: run time [s] from the session's start (the log's ``time_s``)."""

_SHAPE_POINTS = 41  # points of each logged curve
_BATCH_EVERY_S = 0.05  # the logging thread's period [s, wall clock]
_BATCH_ROWS = 2048  # most time-series rows sent in one batch
_VIEWER_PORT = 9876  # the Rerun viewer's default gRPC port
_VIEWER_WAIT_S = 8.0  # how long a started viewer may take to listen [s]
_COLORS = {
    "target": (220, 40, 40),
    "commanded": (40, 90, 230),
    "predicted": (30, 160, 60),
    "markers": (250, 160, 0),
    "markers_fit": (250, 160, 0),
}


def rerun_available() -> bool:
    """Whether the Rerun SDK (``rerun-sdk``) can be imported."""
    return importlib.util.find_spec("rerun") is not None


def _rerun() -> Any:
    if not rerun_available():
        raise SoftshapeError(
            "the live view needs the Rerun SDK: pip install 'softshape[view]' (rerun-sdk)"
        )
    import rerun as rr

    return rr


@dataclass(frozen=True)
class ViewStats:
    """What a :class:`RunView` did.

    Attributes
    ----------
    frames : int
        Cycle snapshots received and logged as time-series rows.
    dropped : int
        Snapshots dropped because the logging thread was behind (the loop never waits).
    shapes : int
        3D frames logged (target, commanded, predicted and measured shapes).
    record_path : str or None
        The recording file, if one was written.
    cpu_s : float
        CPU time of the logging thread [s] (``nan`` for :func:`record_log`).
    error : str or None
        Why not everything reached its destination (a viewer that went away), or None.
    """

    frames: int
    dropped: int
    shapes: int
    record_path: str | None
    cpu_s: float = math.nan
    error: str | None = None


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


def model_curves(
    robot: Robot,
    loads: Loads | None,
    cmd_pa: np.ndarray,
    markers: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """The 3D curves of one instant, shape ``(_SHAPE_POINTS, 3)`` [m] each: ``commanded``
    (PH-EB shape of the command), ``predicted`` (rod model's) and, given the markers'
    ``(points_m, arc_lengths_m)``, ``markers_fit`` (the PH spline fitted to them). A failed
    solve or fit leaves its curve out."""
    s = np.linspace(0.0, robot.length_m, _SHAPE_POINTS)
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


# the helper process of RunView: the model solves (numba kernels hold the interpreter lock
# for milliseconds) run there, not in the process of the control loop
_HELPER: dict[str, Any] = {}


def _helper_pool(robot: Robot, loads: Loads | None) -> Any:
    """One helper process (started now, its imports done while the run is planned)."""
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
    pool = ProcessPoolExecutor(1, mp_context=ctx, initializer=_helper_init, initargs=(robot, loads))
    pool.submit(_helper_curves, np.zeros(robot.n_chambers), None)  # warm-up: imports, kernels
    return pool


def _helper_init(robot: Robot, loads: Loads | None) -> None:
    _HELPER["robot"], _HELPER["loads"] = robot, loads


def _helper_curves(
    cmd_pa: np.ndarray, markers: tuple[np.ndarray, np.ndarray] | None
) -> dict[str, np.ndarray]:
    return model_curves(_HELPER["robot"], _HELPER["loads"], cmd_pa, markers)


def _log_curve(rr: Any, rec: Any, name: str, points: np.ndarray | None) -> None:
    if points is None or not np.all(np.isfinite(points)):
        return
    rec.log(
        f"robot/{name}",
        rr.LineStrips3D([np.asarray(points)], colors=[_COLORS[name]], radii=0.002),
    )


def _log_markers(rr: Any, rec: Any, points: np.ndarray) -> None:
    vis = np.all(np.isfinite(points), axis=1)
    rec.log("robot/markers", rr.Points3D(points[vis], colors=[_COLORS["markers"]], radii=0.003))


def _open_recording(
    rr: Any, *, record: str | Path | None, spawn: bool, url: str | None, name: str
) -> Any:
    rec = rr.RecordingStream("softshape")
    sinks: list[Any] = []
    if spawn:
        hint = (
            "save a recording (softshape run --record FILE.rrd, or view-log) and open it with "
            "`rerun FILE.rrd` where there is a display, or stream to a viewer running there "
            "(softshape run --view-url)"
        )
        if sys.platform.startswith("linux") and not any(
            os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")
        ):
            raise SoftshapeError(
                f"the Rerun viewer cannot start: no display (DISPLAY and WAYLAND_DISPLAY are "
                f"not set): {hint}"
            )
        rec.spawn(port=_VIEWER_PORT, connect=False)
        if not _listening(_VIEWER_PORT, _VIEWER_WAIT_S):
            raise SoftshapeError(
                f"the Rerun viewer did not start (nothing listens on port {_VIEWER_PORT} after "
                f"{_VIEWER_WAIT_S:g} s): {hint}"
            )
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{_VIEWER_PORT}/proxy"))
    if url is not None:
        sinks.append(rr.GrpcSink(url))
    if record is not None:
        sinks.append(rr.FileSink(str(record)))
    if not sinks:
        raise SoftshapeError("RunView: nothing to do: give record=, spawn=True or url=")
    rec.set_sinks(*sinks)
    rec.send_recording_name(name)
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


def _finish(rec: Any) -> str | None:
    """Flush and close a recording stream; a sink that failed (a viewer gone) is a message."""
    try:
        rec.flush()
    except Exception as exc:  # the SDK raises RuntimeError for an unreachable viewer
        return f"the view's data could not all be sent: {exc}"
    finally:
        rec.disconnect()
    return None


def _series_names(robot: Robot) -> list[str]:
    return [c.name or f"P{i + 1}" for i, c in enumerate(robot.chambers)]


def _send_series(rr: Any, rec: Any, names: list[str], rows: np.ndarray) -> None:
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


class RunView:
    """Live view and recording of a control run, logged off the loop's thread.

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
        Snapshots that may wait for the logging thread; more are dropped (default 4096).
    helper_process : bool
        Solve the 3D shapes in a helper process (default), so that the model solves do not
        hold this process's interpreter while the loop wants it; ``False``: on the logging
        thread.

    Notes
    -----
    Use :meth:`tap` on the shape sensor (to see the measured markers), pass :meth:`on_cycle`
    as the ``on_cycle`` callback of :meth:`Controller.run`, after :meth:`attach`; then
    :meth:`close`.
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
        helper_process: bool = True,
    ) -> None:
        self._rr = rr = _rerun()
        if not (shape_hz > 0 and math.isfinite(shape_hz)):
            raise SoftshapeError(f"shape_hz = {shape_hz} Hz: expected a positive rate")
        self.robot = robot
        self.record_path = None if record is None else str(record)
        self._rec = _open_recording(
            rr, record=record, spawn=spawn, url=url, name=f"softshape run: {robot.name}"
        )
        self._names = _series_names(robot)
        self._loads = loads
        self._pool = _helper_pool(robot, loads) if helper_process else None
        self._shape_dt = 1.0 / float(shape_hz)
        self._queue: queue.Queue = queue.Queue(maxsize=int(queue_size))
        self._dropped = 0
        self._frames = 0
        self._n_shapes = 0
        self._cpu_s = math.nan
        self._ctl: Any = None
        self._tap: _SensorTap | None = None
        self._trajectory: Trajectory | None = None
        self._thread = threading.Thread(target=self._work, name="softshape-view", daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- loop side
    def tap(self, sensor: Any) -> Any:
        """The sensor to give the controller: ``sensor`` with its measurements seen here."""
        if sensor is None:
            return None
        self._tap = _SensorTap(sensor)
        return self._tap

    def attach(self, controller: Any, trajectory: Trajectory | None = None) -> None:
        """Follow ``controller`` (its trajectory gives the target shapes)."""
        self._ctl = controller
        self._trajectory = trajectory

    def on_cycle(self, cycle: int) -> None:
        """The ``on_cycle`` callback: one snapshot, never waiting (a full queue drops it)."""
        frame = self._ctl.live_frame()
        m = None if self._tap is None else self._tap.last
        try:
            self._queue.put_nowait((frame, m))
        except queue.Full:
            self._dropped += 1

    # ---------------------------------------------------------------- logging thread
    def _work(self) -> None:
        """The logging thread: every ``_BATCH_EVERY_S`` it takes what is queued, sends the
        time series and logs a 3D frame when one is due (a few wake-ups a second, so that
        the loop's thread rarely waits for the interpreter)."""
        rr, rec = self._rr, self._rec
        t_shape = -math.inf
        seen_meas: Any = None
        done = False
        while not done:
            if self._queue.qsize() < _BATCH_ROWS:
                time.sleep(_BATCH_EVERY_S)
            rows: list[tuple] = []
            while len(rows) < _BATCH_ROWS:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    done = True
                    break
                (t, traj, _phase, cmd, meas, lat, sme), m = item
                rows.append((t, *cmd, *meas, lat, sme))
                if t - t_shape >= self._shape_dt - 1e-12:
                    t_shape = t
                    self._log_shapes(t, traj, cmd, None if m is seen_meas else m)
                    seen_meas = m
            self._frames += len(rows)
            if rows:
                _send_series(rr, rec, self._names, np.array(rows, dtype=np.float64))
        self._cpu_s = time.thread_time()

    def _log_shapes(self, t: float, traj: float, cmd: np.ndarray, m: Any) -> None:
        rr, rec = self._rr, self._rec
        rec.set_time(TIMELINE, duration=t)
        if self._trajectory is not None and math.isfinite(traj):
            _log_curve(rr, rec, "target", _resampled(self._trajectory.points_at(traj)))
        markers = None if m is None else (np.asarray(m.points_m), np.asarray(m.arc_lengths_m))
        curves = None
        if self._pool is not None:
            try:
                curves = self._pool.submit(_helper_curves, np.asarray(cmd), markers).result()
            except Exception:  # a helper that died: solve here from now on
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
        if curves is None:
            curves = model_curves(self.robot, self._loads, np.asarray(cmd), markers)
        for name, pts in curves.items():
            _log_curve(rr, rec, name, pts)
        if markers is not None:
            _log_markers(rr, rec, markers[0])
        self._n_shapes += 1

    def close(self) -> ViewStats:
        """Log what is queued, close the recording; returns what was logged."""
        if self._thread.is_alive():
            self._queue.put(None)  # waits for room: the loop has ended
            self._thread.join()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        error = _finish(self._rec)
        return ViewStats(
            self._frames, self._dropped, self._n_shapes, self.record_path, self._cpu_s, error
        )


def _resampled(points: np.ndarray) -> np.ndarray:
    """A target polyline with at most ``_SHAPE_POINTS`` points (its own points if fewer)."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] <= _SHAPE_POINTS:
        return p
    idx = np.linspace(0, p.shape[0] - 1, _SHAPE_POINTS).round().astype(int)
    return p[idx]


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
    names = _series_names(robot)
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
    rec = _open_recording(
        rr, record=out, spawn=False, url=None, name=f"softshape run log: {Path(log_path).name}"
    )
    _send_series(rr, rec, names, rows)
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
            _log_curve(rr, rec, "target", _resampled(trajectory.points_at(float(traj))))
        for name, pts in model_curves(robot, loads, cmd[k]).items():
            _log_curve(rr, rec, name, pts)
        n += 1
    error = _finish(rec)
    return ViewStats(int(t.size), 0, n, str(out), error=error)


def show_recording(path: str | Path) -> None:
    """Open a recording in a Rerun viewer started here.

    Raises
    ------
    SoftshapeError
        The viewer did not start (no display), or could not be given the file.
    """
    rr = _rerun()
    rec = _open_recording(rr, record=None, spawn=True, url=None, name=f"softshape: {path}")
    rec.log_file_from_path(str(path))
    error = _finish(rec)
    if error is not None:
        raise SoftshapeError(error)
