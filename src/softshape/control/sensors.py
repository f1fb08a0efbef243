"""Shape sensors: where a controller gets the measured shape of the robot from.

A shape sensor follows the :class:`ShapeSensor` protocol: ``read()`` returns the newest
:class:`ShapeMeasurement` that became available since the last call, or ``None``; it is called
once per control cycle and must be cheap. A measurement holds the positions of markers at
known arc lengths along the robot (NaN for occluded markers) and the time it was captured;
:meth:`ShapeMeasurement.reconstruct` fits a PH spline of the robot's section lengths to the
visible markers (:func:`softshape.curves.fit_ph`), on demand, since a fit costs about a
millisecond (planar) to several (spatial) and does not belong in a control cycle.

- :class:`SimulatedShapeSensor`: motion capture of a
  :class:`~softshape.control.simulated.SimulatedRobot` (markers at given arc lengths, Gaussian
  noise, a frame rate, a latency, optional random occlusions);
- :class:`MotiveCsvSensor`: replays an OptiTrack Motive CSV export
  (:func:`softshape.io.motive.read_motive_csv`) in real time or frame by frame.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float
from ..curves import fit_ph
from ..io.motive import MotiveTake, motive_to_world, read_motive_csv, rotation_matrix
from .simulated import RealClock, make_clock

if TYPE_CHECKING:  # pragma: no cover
    from ..curves import FitResult, PHSpline
    from ..models.robot import Robot
    from .simulated import SimulatedRobot

__all__ = [
    "MOTION_CAPTURE_MEAN_ERROR_M",
    "MotiveCsvSensor",
    "ShapeMeasurement",
    "ShapeSensor",
    "SimulatedShapeSensor",
    "motive_rotation_for",
]

MOTION_CAPTURE_MEAN_ERROR_M = 0.348e-3
"""Mean 3D marker error of the paper's OptiTrack system (Table III) [m]."""

#: mean norm of a 3D standard normal vector, sqrt(8 / pi): mean 3D error = this * sigma
_MEAN_NORM_3D = math.sqrt(8.0 / math.pi)


@dataclass(frozen=True, eq=False)
class ShapeMeasurement:
    """One measured shape: marker positions at known arc lengths.

    Attributes
    ----------
    time_s : float
        Capture time on the controller's clock [s].
    points_m : ndarray, shape (M, 3)
        Marker positions, world frame [m]; NaN rows for occluded markers (read-only).
    arc_lengths_m : ndarray, shape (M,)
        Arc length of every marker along the robot, from the base [m] (read-only).
    frame : int
        Frame number of the source (sensor sample index or Motive frame).
    robot : Robot, optional
        The robot, for :meth:`reconstruct`.
    """

    time_s: float
    points_m: np.ndarray
    arc_lengths_m: np.ndarray
    frame: int = -1
    robot: Any = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        p = np.array(self.points_m, dtype=np.float64)
        s = np.array(self.arc_lengths_m, dtype=np.float64).reshape(-1)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != s.size:
            raise SoftshapeError(
                f"points_m [m] has shape {p.shape}, arc_lengths_m {s.shape}: expected (M, 3) "
                "and (M,)"
            )
        p.setflags(write=False)
        s.setflags(write=False)
        object.__setattr__(self, "points_m", p)
        object.__setattr__(self, "arc_lengths_m", s)
        object.__setattr__(self, "time_s", float(self.time_s))

    @property
    def visible(self) -> np.ndarray:
        """Whether each marker was seen, shape ``(M,)``."""
        return np.all(np.isfinite(self.points_m), axis=1)

    @property
    def n_visible(self) -> int:
        """Number of visible markers."""
        return int(np.count_nonzero(self.visible))

    def reconstruct(self) -> FitResult:
        """PH spline of the robot's section lengths fitted to the visible markers (cached).

        Uses :func:`softshape.curves.fit_ph` clamped at the robot's base pose, with the
        markers' arc lengths as the correspondence (planar for planar robots).

        Raises
        ------
        SoftshapeError
            No robot attached, or fewer than two visible markers.
        """
        if "fit" in self._cache:
            return self._cache["fit"]
        robot = self.robot
        if robot is None:
            raise SoftshapeError("ShapeMeasurement.reconstruct: no robot attached")
        vis = self.visible
        if np.count_nonzero(vis) < 2:
            raise SoftshapeError(
                f"ShapeMeasurement.reconstruct: {np.count_nonzero(vis)} visible marker(s) at "
                f"t = {self.time_s:g} s: expected at least 2"
            )

        fit = fit_ph(
            self.points_m[vis],
            robot.section_lengths_m,
            base_position=robot.base_position_m,
            base_tangent=robot.base_tangent,
            arc_lengths=np.clip(self.arc_lengths_m[vis], 0.0, robot.length_m),
            planar=True if robot.is_planar else None,
            normal=robot.bending_plane_normal,
        )
        self._cache["fit"] = fit
        return fit

    @property
    def shape(self) -> PHSpline:
        """The reconstructed shape (:meth:`reconstruct`'s curve)."""
        return self.reconstruct().curve


@runtime_checkable
class ShapeSensor(Protocol):
    """What a controller needs from a shape sensor.

    ``arc_lengths_m`` (shape ``(M,)``) are the arc lengths of the markers, fixed for the
    sensor's life; ``read()`` returns the newest measurement not yet returned, or ``None``.
    """

    @property
    def arc_lengths_m(self) -> np.ndarray:
        """Arc lengths of the markers [m], shape ``(M,)``."""
        ...

    def read(self) -> ShapeMeasurement | None:
        """The newest new measurement, or ``None``."""
        ...


def _as_arc_lengths(value: object, robot: Robot, name: str = "arc_lengths_m") -> np.ndarray:
    s = as_array(value, name, unit="m").reshape(-1)
    L = robot.length_m
    if s.size < 1:
        raise SoftshapeError(f"{name}: expected at least one marker")
    if np.any(s < 0) or np.any(s > L * (1 + 1e-9)):
        raise SoftshapeError(
            f"{name} [m] = {np.round(s, 6).tolist()}: expected arc lengths in [0, {L:g}] m "
            f"(the robot's length)"
        )
    s = np.clip(s, 0.0, L)
    s.setflags(write=False)
    return s


# ------------------------------------------------------------------------------------------
# simulated motion capture
# ------------------------------------------------------------------------------------------
class SimulatedShapeSensor:
    """Motion capture of a :class:`~softshape.control.simulated.SimulatedRobot`.

    Parameters
    ----------
    robot : SimulatedRobot
        The simulated robot whose plant is observed (its clock is the sensor's clock).
    arc_lengths_m : array_like, shape (M,), optional
        Arc lengths of the markers [m]; default ``n_markers`` markers uniform over
        ``(0, L]`` (the last at the tip).
    n_markers : int
        Number of markers when ``arc_lengths_m`` is not given (default 6).
    noise_m : float
        Mean 3D error of a marker [m] (default 0.348 mm, the paper's OptiTrack system): the
        noise is Gaussian, isotropic, with per-axis standard deviation
        ``noise_m / sqrt(8 / pi)``.
    rate_hz : float
        Frame rate [Hz] (default 120); ``math.inf`` for a frame at every read.
    latency_s : float
        Delay between capture and availability [s] (default 0); a frame is never available
        before the :meth:`read` after the one that captured it (the capture, a plant solve,
        and its use by the controller fall in different control cycles).
    occlusion_probability : float
        Probability that a marker is hidden in a frame (default 0).
    seed : int
        Seed of the noise and the occlusions.

    Notes
    -----
    Frames are captured on the first :meth:`read` at or after each frame time
    (``t_first + k / rate_hz``), so their times are quantised to the control cycle.
    """

    def __init__(
        self,
        robot: SimulatedRobot,
        *,
        arc_lengths_m: object = None,
        n_markers: int = 6,
        noise_m: float = MOTION_CAPTURE_MEAN_ERROR_M,
        rate_hz: float = 120.0,
        latency_s: float = 0.0,
        occlusion_probability: float = 0.0,
        seed: int = 1,
    ) -> None:
        if not hasattr(robot, "true_points") or not hasattr(robot, "clock"):
            raise SoftshapeError(
                f"robot = {type(robot).__name__}: expected a SimulatedRobot (with true_points "
                "and a clock)"
            )
        self.sim = robot
        self.robot = robot.robot
        L = self.robot.length_m
        if arc_lengths_m is None:
            n = int(n_markers)
            if n < 1:
                raise SoftshapeError(f"n_markers = {n_markers}: expected at least 1")
            arc_lengths_m = L * np.arange(1, n + 1) / n
        self._s = _as_arc_lengths(arc_lengths_m, self.robot)
        self.noise_m = as_finite_float(noise_m, "noise_m", unit="m", nonnegative=True)
        self._sigma = self.noise_m / _MEAN_NORM_3D
        r = float(rate_hz)
        if not r > 0 or math.isnan(r):
            raise SoftshapeError(f"rate_hz = {rate_hz}: expected a positive rate [Hz] (or inf)")
        self.rate_hz = r
        self._period = 0.0 if math.isinf(r) else 1.0 / r
        self.latency_s = as_finite_float(latency_s, "latency_s", unit="s", nonnegative=True)
        self.occlusion_probability = as_finite_float(
            occlusion_probability, "occlusion_probability", nonnegative=True
        )
        if self.occlusion_probability >= 1.0:
            raise SoftshapeError(
                f"occlusion_probability = {occlusion_probability}: expected a value in [0, 1)"
            )
        self._rng = np.random.default_rng(seed)
        self._next: float | None = None
        self._frame = 0
        self._queue: collections.deque[tuple[float, ShapeMeasurement]] = collections.deque()
        self.n_frames = 0

    @property
    def arc_lengths_m(self) -> np.ndarray:
        """Arc lengths of the markers [m] (read-only)."""
        return self._s

    @property
    def clock(self) -> Any:
        """The simulated robot's clock."""
        return self.sim.clock

    def capture(self) -> ShapeMeasurement:
        """A frame of the plant now (noise and occlusions applied), without queueing."""
        now = self.sim.clock.now()
        pts = np.array(self.sim.true_points(self._s))
        if self._sigma > 0:
            pts += self._rng.normal(0.0, self._sigma, pts.shape)
        if self.occlusion_probability > 0:
            hidden = self._rng.random(pts.shape[0]) < self.occlusion_probability
            pts[hidden] = np.nan
        # a plant solved elsewhere returns its latest shape: stamped with its own time
        stamp = float(getattr(self.sim, "shape_time_s", now))
        m = ShapeMeasurement(
            time_s=stamp, points_m=pts, arc_lengths_m=self._s, frame=self._frame, robot=self.robot
        )
        self._frame += 1
        self.n_frames += 1
        return m

    def read(self) -> ShapeMeasurement | None:
        """The newest frame available now (captured ``latency_s`` ago or earlier, by an
        earlier read), or ``None``; captures a frame when one is due."""
        now = self.sim.clock.now()
        out = None
        while self._queue and self._queue[0][0] <= now + 1e-12:
            out = self._queue.popleft()[1]
        if self._next is None:
            self._next = now
        if now >= self._next - 1e-12:
            self._queue.append((now + self.latency_s, self.capture()))
            if self._period > 0:
                self._next += self._period
                if self._next <= now:  # fell behind (slow reads): resynchronise
                    self._next = now + self._period
        return out


# ------------------------------------------------------------------------------------------
# Motive replay
# ------------------------------------------------------------------------------------------
_UP_ROTATIONS = {
    (1, 1.0): np.eye(3),  # +Y up: Motive's own convention
    (2, 1.0): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),  # +Z up
    (1, -1.0): np.diag([1.0, -1.0, -1.0]),  # -Y up
    (2, -1.0): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # -Z up
    (0, 1.0): np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # +X up
    (0, -1.0): np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # -X up
}


def motive_rotation_for(robot: Robot) -> np.ndarray:
    """Default rotation from Motive's Y-up axes to ``robot``'s world frame.

    The world's up axis is ``-gravity``; when it is a coordinate axis (``±X``, ``±Y``,
    ``±Z``) the rotation maps Motive's ``+Y`` onto it (identity for a Y-up world,
    :data:`~softshape.io.motive.Y_UP_TO_Z_UP` for a Z-up one); otherwise (or without gravity)
    the identity. Give the rotation explicitly when the horizontal axes matter.
    """
    g = np.asarray(robot.gravity_m_s2, dtype=np.float64)
    n = float(np.linalg.norm(g))
    if n == 0.0:
        return np.eye(3)
    up = -g / n
    i = int(np.argmax(np.abs(up)))
    if abs(abs(up[i]) - 1.0) > 1e-9:
        return np.eye(3)
    return np.array(_UP_ROTATIONS[(i, float(np.sign(up[i])))])


class MotiveCsvSensor:
    """Replays the markers of an OptiTrack Motive CSV take as a shape sensor.

    Parameters
    ----------
    take : str, Path or MotiveTake
        A Motive CSV export (read with :func:`softshape.io.motive.read_motive_csv`) or a take.
    robot : Robot
        The robot (its length, section lengths and base pose for the reconstruction).
    markers : sequence of str, optional
        Markers of the robot, base to tip (names as in the file, or their part after ``:``);
        default every marker of the take, in file order.
    arc_lengths_m : array_like, shape (M,), optional
        Arc length of every marker along the robot [m] (the marker-to-arc-length mapping);
        default uniform from the base (0) to the tip (``L``).
    rotation : array_like, shape (3, 3) or (4,), optional
        Rotation from Motive's axes to the robot's world frame (matrix or scalar-first
        quaternion); default :func:`motive_rotation_for` the robot.
    translation_m : array_like, shape (3,), optional
        Motive's origin in world coordinates [m]. Default: if a marker sits at arc length 0,
        the translation that puts it (in the first frame where it is visible) on the robot's
        base; otherwise zero.
    mode : {"realtime", "stepped"}
        ``"realtime"``: frames follow the clock from the first :meth:`read` (zero-order hold;
        a new measurement when a new frame is due); ``"stepped"``: every :meth:`read` returns
        the next frame.
    clock : clock, optional
        Time base (default: bound by the controller to its own, else :class:`RealClock`).
    loop : bool
        Start again at the first frame after the last one (default: stop, ``read`` then
        returns ``None``, ``finished`` becomes true and ``finish_reason`` says why).
    types : sequence of str
        Motive column types whose positions are read (default ``("Marker",)``; e.g.
        ``("Rigid Body Marker",)`` for a take of rigid bodies only), see
        :func:`~softshape.io.motive.read_motive_csv`.

    Notes
    -----
    Occluded markers (blank cells in the export) are NaN in the measurement and skipped by
    the controller and by :meth:`ShapeMeasurement.reconstruct`.
    """

    def __init__(
        self,
        take: object,
        robot: Robot,
        *,
        markers: Any = None,
        arc_lengths_m: object = None,
        rotation: object = None,
        translation_m: object = None,
        mode: str = "realtime",
        clock: object = None,
        loop: bool = False,
        types: Any = ("Marker",),
    ) -> None:

        if isinstance(take, MotiveTake):
            tk = take.select(markers) if markers is not None else take
        elif isinstance(take, str | Path):
            tk = read_motive_csv(take, markers=markers, types=types)
        else:
            raise SoftshapeError(
                f"take = {type(take).__name__}: expected a Motive CSV path or a MotiveTake"
            )
        if tk.n_frames < 1 or tk.n_markers < 1:
            raise SoftshapeError(f"take {tk.source!r}: no frames or no markers")
        self.take = tk
        self.robot = robot
        L = robot.length_m
        M = tk.n_markers
        if arc_lengths_m is None:
            arc_lengths_m = np.linspace(0.0, L, M) if M > 1 else np.array([L])
        s = _as_arc_lengths(arc_lengths_m, robot)
        if s.size != M:
            raise SoftshapeError(
                f"arc_lengths_m has {s.size} value(s) for {M} marker(s) "
                f"({', '.join(tk.marker_names)}): expected one per marker"
            )
        self._s = s
        R = motive_rotation_for(robot) if rotation is None else rotation_matrix(rotation)
        self.rotation = R
        world = motive_to_world(tk.positions_m, rotation=R)
        if translation_m is None:
            t = np.zeros(3)
            base = np.flatnonzero(s <= 1e-9 * L)
            if base.size:
                vis = np.all(np.isfinite(world[:, base[0], :]), axis=1)
                if np.any(vis):
                    first = int(np.flatnonzero(vis)[0])
                    t = np.asarray(robot.base_position_m) - world[first, base[0]]
        else:
            t = as_array(translation_m, "translation_m", shape=(3,), unit="m")
        self.translation_m = np.array(t)
        self._positions = world + self.translation_m
        if mode not in ("realtime", "stepped"):
            raise SoftshapeError(f"mode = {mode!r}: expected 'realtime' or 'stepped'")
        self.mode = mode
        self._clock = None if clock is None else make_clock(clock)
        self.loop = bool(loop)
        self._t_start: float | None = None
        self._last_index = -1
        self._next_index = 0
        self.finished = False
        self.finish_reason: str | None = None

    @property
    def arc_lengths_m(self) -> np.ndarray:
        """Arc lengths of the markers [m] (read-only)."""
        return self._s

    @property
    def clock(self) -> Any:
        """The time base (``None`` until bound or first read)."""
        return self._clock

    def bind_clock(self, clock: Any) -> None:
        """Use ``clock`` unless a clock was given explicitly (called by the controller)."""
        if self._clock is None:
            self._clock = clock

    def positions(self, index: int) -> np.ndarray:
        """World positions of the markers in frame ``index``, shape ``(M, 3)`` [m]."""
        return np.array(self._positions[index])

    def _measurement(self, index: int, time_s: float) -> ShapeMeasurement:
        return ShapeMeasurement(
            time_s=time_s,
            points_m=self._positions[index],
            arc_lengths_m=self._s,
            frame=int(self.take.frames[index]),
            robot=self.robot,
        )

    def _finish(self) -> None:
        if not self.finished:
            self.finished = True
            tk = self.take
            self.finish_reason = (
                f"the Motive take {tk.source!r} ended ({tk.n_frames} frames, "
                f"{tk.n_frames / tk.frame_rate_hz:.3g} s at {tk.frame_rate_hz:g} Hz)"
            )

    def read(self) -> ShapeMeasurement | None:
        """The next frame due (see ``mode``), or ``None``."""
        if self._clock is None:
            self._clock = RealClock()
        now = self._clock.now()
        F = self.take.n_frames
        if self.mode == "stepped":
            if self._next_index >= F:
                if not self.loop:
                    self._finish()
                    return None
                self._next_index = 0
            i = self._next_index
            self._next_index += 1
            return self._measurement(i, now)
        times = self.take.times_s
        if self._t_start is None:
            self._t_start = now
        elapsed = now - self._t_start
        dt = 1.0 / self.take.frame_rate_hz if self.take.frame_rate_hz > 0 else 0.0
        period = float(times[-1] - times[0]) + dt  # one pass of the take [s]
        n_pass = 0
        if elapsed >= period:
            if not self.loop or period <= 0:
                self._finish()
                return None
            n_pass = math.floor(elapsed / period)
            elapsed -= n_pass * period
        i = self.take.frame_index_at(float(times[0]) + elapsed)
        key = n_pass * F + i
        if key == self._last_index:
            return None
        self._last_index = key
        # capture time of frame i on the clock
        return self._measurement(i, now - elapsed + float(times[i] - times[0]))
