"""Timed shape targets for the controller: keyframes, interpolation, CSV files, a demonstration.

A :class:`Trajectory` is a list of keyframes ``(time_s, target shape)``. Every keyframe's shape
is stored as ``M`` points from the base to the tip, uniform in arc length along the keyframe's
own polyline (``M = 101`` by default), so that the point of index ``i`` sits at the arc
length ``s_i = L i / (M - 1)`` of the robot (``L`` its length) in every keyframe. Before the
first (after the last) keyframe the target is the first (last) keyframe; between two keyframes
``X_k`` and ``X_{k+1}`` (fraction ``f = (t - t_k) / (t_{k+1} - t_k)``) the target points are
interpolated, by default (``interpolation="tangent"``) along the shape: the unit tangents of
the polyline segments of the same index are interpolated by spherical linear interpolation
(each rotates by the fraction ``f`` of the angle between them), the segment lengths and the
base point linearly, and the points are the cumulative sum from the base. The interpolated
shape keeps the keyframes' length; in a plane the tangent angle is interpolated linearly, so
a blend of two circular arcs is the circular arc of the blended curvature.
``interpolation="linear"`` interpolates every point linearly, ``(1 - f) X_k + f X_{k+1}``:
simple, but the chord of a curling finger cuts the corner (a straight-to-curled blend of the
fea-2 is 15 % shorter than the finger half-way), which makes the intermediate targets
unreachable. Two keyframes at the same time make a jump (the later one wins from that time
on).

Keyframes may be given as points (any number per keyframe, resampled here) or as the
control points of a PH spline (``n_sections`` x 6 points per keyframe, the paper's virtual
control points: each section is sampled as the quintic Bézier curve of its control points).
A keyframe with a non-finite value is kept and reported by :attr:`Trajectory.valid`; the
controller never commands it (it holds its last safe command, see
:mod:`softshape.control.controller`).

CSV format (one row per keyframe; ``#`` lines are comments; columns in any order):

- ``time_s``: the keyframe's time [s], non-decreasing from row to row;
- either **points** ``p<i>_<axis>_<unit>`` for ``i = 1 .. M`` (base to tip), ``axis`` in
  ``x, y, z`` and ``unit`` ``mm`` or ``m`` (for example ``p1_x_mm, p1_y_mm, p1_z_mm, p2_x_mm,
  ...``);
- or **control points** ``s<k>_c<j>_<axis>_<unit>`` for section ``k = 1 .. n`` (files count
  sections from 1) and control point ``j = 0 .. 5`` (Bézier numbering), for example
  ``s1_c0_x_mm, ..., s1_c5_z_mm, s2_c0_x_mm, ...``.

World frame of the robot (``docs/conventions.md``); every coordinate column carries its unit.
"""

from __future__ import annotations

import csv
import math
import re
from bisect import bisect_right
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._geometry import resample_uniform
from .._validation import SoftshapeError, as_finite_float, readonly
from ..io._csv import CsvTable, read_csv_table
from ..models.forward import resolve_loads

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..models.robot import Robot

__all__ = [
    "N_POINTS",
    "Trajectory",
    "TrajectoryFileError",
    "bezier_points",
    "demo_pressures",
    "demo_trajectory",
    "resample_uniform",
]

N_POINTS = 101
"""Points per keyframe (uniform in arc length along the keyframe's polyline)."""

_UNITS_M = {"mm": 1e-3, "m": 1.0}
_POINT_COL = re.compile(r"^p(\d+)_([xyz])_(mm|m)$")
_CTRL_COL = re.compile(r"^s(\d+)_c([0-5])_([xyz])_(mm|m)$")
_AXES = {"x": 0, "y": 1, "z": 2}


class TrajectoryFileError(SoftshapeError):
    """A trajectory CSV file is missing, unreadable or malformed (names file, line, column)."""


# ------------------------------------------------------------------------------------------
# geometry helpers
# ------------------------------------------------------------------------------------------
def bezier_points(control_points_m: np.ndarray, n_per_section: int = 33) -> np.ndarray:
    """Points of a chain of quintic Bézier curves (one per section), base to tip.

    Parameters
    ----------
    control_points_m : ndarray, shape (n_sections, 6, 3)
        Control points of every section [m].
    n_per_section : int
        Samples per section (Bernstein evaluation, uniform in the curve parameter).

    Returns
    -------
    ndarray, shape (n_sections * (n_per_section - 1) + 1, 3)
    """
    cp = np.asarray(control_points_m, dtype=np.float64)
    t = np.linspace(0.0, 1.0, n_per_section)
    B = np.stack([math.comb(5, i) * t**i * (1 - t) ** (5 - i) for i in range(6)], axis=1)
    parts = [B @ cp[0]]
    for k in range(1, cp.shape[0]):
        parts.append((B @ cp[k])[1:])
    return np.concatenate(parts, axis=0)


# ------------------------------------------------------------------------------------------
# trajectory
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Trajectory:
    """Keyframes of target shapes, interpolated in time (module docstring).

    Build with :meth:`from_points`, :meth:`from_control_points`, :meth:`from_target`,
    :meth:`from_shapes`, :meth:`read_csv` or :func:`demo_trajectory`.

    Attributes
    ----------
    times_s : ndarray, shape (K,)
        Keyframe times [s], finite, non-decreasing.
    points_m : ndarray, shape (K, M, 3)
        Target points of every keyframe, base to tip, uniform in arc length [m] (world frame);
        rows of an invalid keyframe are NaN.
    control_points_m : ndarray, shape (K, n_sections, 6, 3), optional
        The control points the keyframes were built from, if any [m].
    source : str
        Where the trajectory came from.
    interpolation : {"tangent", "linear"}
        Interpolation between keyframes (module docstring).
    """

    times_s: np.ndarray
    points_m: np.ndarray
    control_points_m: np.ndarray | None = None
    source: str = ""
    interpolation: str = "tangent"
    _times_list: list = field(default_factory=list, repr=False, init=False)
    _seg: tuple = field(default=(), repr=False, init=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=np.float64).reshape(-1)
        p = np.asarray(self.points_m, dtype=np.float64)
        if t.size < 1:
            raise SoftshapeError("times_s: expected at least one keyframe")
        if not np.all(np.isfinite(t)):
            raise SoftshapeError(f"times_s [s] = {t.tolist()}: expected finite times")
        if np.any(np.diff(t) < 0):
            i = int(np.flatnonzero(np.diff(t) < 0)[0])
            raise SoftshapeError(
                f"times_s [s]: keyframe {i + 1} at {t[i + 1]:g} s comes before keyframe {i} at "
                f"{t[i]:g} s: expected non-decreasing times"
            )
        if p.ndim != 3 or p.shape[0] != t.size or p.shape[2] != 3 or p.shape[1] < 2:
            raise SoftshapeError(
                f"points_m [m] has shape {p.shape}: expected ({t.size}, M, 3) with M >= 2"
            )
        object.__setattr__(self, "times_s", readonly(t))
        object.__setattr__(self, "points_m", readonly(p))
        if self.control_points_m is not None:
            cp = np.asarray(self.control_points_m, dtype=np.float64)
            if cp.ndim != 4 or cp.shape[0] != t.size or cp.shape[2:] != (6, 3):
                raise SoftshapeError(
                    f"control_points_m [m] has shape {cp.shape}: expected ({t.size}, "
                    "n_sections, 6, 3)"
                )
            object.__setattr__(self, "control_points_m", readonly(cp))
        object.__setattr__(self, "_times_list", t.tolist())
        if self.interpolation not in ("tangent", "linear"):
            raise SoftshapeError(
                f"interpolation = {self.interpolation!r}: expected 'tangent' or 'linear'"
            )
        d = np.diff(self.points_m, axis=1)  # (K, M - 1, 3)
        h = np.linalg.norm(d, axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = d / h[..., None]
        object.__setattr__(self, "_seg", (u, h))

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def from_points(
        cls,
        times_s: object,
        points_m: object,
        *,
        n_points: int = N_POINTS,
        source: str = "",
        interpolation: str = "tangent",
    ) -> Trajectory:
        """Keyframes from ordered points (base to tip), resampled uniform in arc length.

        Parameters
        ----------
        times_s : array_like, shape (K,)
            Keyframe times [s].
        points_m : array_like, shape (K, N, 3) or sequence of (N_k, 3) arrays
            Target points of every keyframe [m]; a keyframe with a non-finite value is kept as
            an invalid keyframe.
        n_points : int
            Points stored per keyframe (default :data:`N_POINTS`).
        interpolation : {"tangent", "linear"}
            Interpolation between keyframes (module docstring).
        """
        t = np.atleast_1d(np.asarray(times_s, dtype=np.float64))
        frames = [np.asarray(f, dtype=np.float64) for f in points_m]  # type: ignore[union-attr]
        if len(frames) != t.size:
            raise SoftshapeError(
                f"points_m has {len(frames)} keyframe(s), times_s has {t.size}: expected the same"
            )
        for k, f in enumerate(frames):
            if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 2:
                raise SoftshapeError(
                    f"points_m[{k}] [m] has shape {f.shape}: expected (N, 3) with N >= 2"
                )
        n = int(n_points)
        if n < 2:
            raise SoftshapeError(f"n_points = {n_points}: expected at least 2")
        pts = np.stack([resample_uniform(f, n) for f in frames])
        return cls(t, pts, source=source, interpolation=interpolation)

    @classmethod
    def from_control_points(
        cls,
        times_s: object,
        control_points_m: object,
        *,
        n_points: int = N_POINTS,
        source: str = "",
    ) -> Trajectory:
        """Keyframes from PH-spline control points (each section a quintic Bézier curve).

        Parameters
        ----------
        times_s : array_like, shape (K,)
            Keyframe times [s].
        control_points_m : array_like, shape (K, n_sections, 6, 3)
            Control points [m]; section ``k + 1`` must start where section ``k`` ends
            (``c0`` of one equals ``c5`` of the previous, to 1e-6 of the keyframe's extent).
        """
        t = np.atleast_1d(np.asarray(times_s, dtype=np.float64))
        try:
            cp = np.asarray(control_points_m, dtype=np.float64)
        except (TypeError, ValueError):
            raise SoftshapeError("control_points_m: expected numbers") from None
        if cp.ndim != 4 or cp.shape[0] != t.size or cp.shape[2:] != (6, 3):
            raise SoftshapeError(
                f"control_points_m [m] has shape {cp.shape}: expected ({t.size}, n_sections, 6, 3)"
            )
        frames = []
        for k in range(t.size):
            c = cp[k]
            if np.all(np.isfinite(c)):
                ext = float(np.max(np.abs(c - c[0, 0]))) or 1.0
                for j in range(1, c.shape[0]):
                    gap = float(np.linalg.norm(c[j, 0] - c[j - 1, 5]))
                    if gap > 1e-6 * ext:
                        raise SoftshapeError(
                            f"control_points_m: keyframe {k + 1}, section {j + 1} starts "
                            f"{gap * 1e3:.4g} mm from the end of section {j}: expected c0 of a "
                            "section to equal c5 of the previous one"
                        )
                frames.append(bezier_points(c))
            else:
                frames.append(np.full((2, 3), np.nan))
        traj = cls.from_points(t, frames, n_points=n_points, source=source)
        return cls(traj.times_s, traj.points_m, control_points_m=cp, source=source)

    @classmethod
    def from_target(cls, target: object, *, time_s: float = 0.0, n_points: int = N_POINTS):
        """A single keyframe: points ``(N, 3)`` [m], a :class:`~softshape.curves.PHSpline`
        or a :class:`~softshape.models.shape.Shape`."""
        return cls.from_shapes([time_s], [target], n_points=n_points)

    @classmethod
    def from_shapes(
        cls, times_s: object, shapes: object, *, n_points: int = N_POINTS, source: str = ""
    ) -> Trajectory:
        """Keyframes from shapes: each a Shape, a PHSpline or points ``(N, 3)`` [m]."""
        frames = []
        for k, shp in enumerate(shapes):  # type: ignore[union-attr]
            if hasattr(shp, "points") and callable(shp.points):
                frames.append(np.asarray(shp.points(max(10 * n_points, 1001)), dtype=np.float64))
            else:
                try:
                    frames.append(np.asarray(shp, dtype=np.float64))
                except (TypeError, ValueError):
                    raise SoftshapeError(
                        f"shapes[{k}] = {type(shp).__name__}: expected a Shape, a PHSpline or "
                        "(N, 3) points [m]"
                    ) from None
        return cls.from_points(times_s, frames, n_points=n_points, source=source)

    # -- properties ---------------------------------------------------------------------------
    @property
    def n_keyframes(self) -> int:
        """Number of keyframes ``K``."""
        return int(self.times_s.size)

    @property
    def n_points(self) -> int:
        """Points per keyframe ``M``."""
        return int(self.points_m.shape[1])

    @property
    def end_s(self) -> float:
        """Time of the last keyframe [s]."""
        return float(self.times_s[-1])

    @property
    def valid(self) -> np.ndarray:
        """Whether every value of each keyframe is finite, shape ``(K,)``."""
        return np.all(np.isfinite(self.points_m), axis=(1, 2))

    # -- interpolation ------------------------------------------------------------------------
    def segment(self, time_s: float) -> tuple[int, int, float]:
        """Keyframes ``(k0, k1)`` around ``time_s`` and the fraction ``f`` in ``[0, 1]``."""
        t = float(time_s)
        times = self._times_list
        i = bisect_right(times, t) - 1
        if i < 0:
            return 0, 0, 0.0
        if i >= len(times) - 1:
            return len(times) - 1, len(times) - 1, 0.0
        t0, t1 = times[i], times[i + 1]
        return i, i + 1, (t - t0) / (t1 - t0)

    def points_at(self, time_s: float) -> np.ndarray:
        """Target points at ``time_s`` (keyframes interpolated, module docstring), ``(M, 3)``
        [m]; NaN next to an invalid keyframe."""
        k0, k1, f = self.segment(time_s)
        if k0 == k1 or f == 0.0:
            return np.array(self.points_m[k0])
        return self.blend(k0, k1, f)

    def blend(self, k0: int, k1: int, f: float) -> np.ndarray:
        """Interpolation between keyframes ``k0`` and ``k1`` at fraction ``f``, ``(M, 3)`` [m]."""
        X0, X1 = self.points_m[k0], self.points_m[k1]
        if self.interpolation == "linear":
            return (1.0 - f) * X0 + f * X1
        u, h = self._seg
        u0, u1 = u[k0], u[k1]
        c = np.clip(np.sum(u0 * u1, axis=1), -1.0, 1.0)
        if not np.all(np.isfinite(c)) or np.any(c < -1.0 + 1e-12):
            # NaN, or antiparallel tangents (no unique rotation between them)
            return (1.0 - f) * X0 + f * X1
        om = np.arccos(c)
        so = np.sin(om)
        small = so < 1e-9
        so_safe = np.where(small, 1.0, so)
        w0 = np.where(small, 1.0 - f, np.sin((1.0 - f) * om) / so_safe)
        w1 = np.where(small, f, np.sin(f * om) / so_safe)
        v = w0[:, None] * u0 + w1[:, None] * u1
        v /= np.linalg.norm(v, axis=1)[:, None]
        hl = (1.0 - f) * h[k0] + f * h[k1]
        out = np.empty_like(X0)
        out[0] = (1.0 - f) * X0[0] + f * X1[0]
        out[1:] = out[0] + np.cumsum(v * hl[:, None], axis=0)
        return out

    # -- files ------------------------------------------------------------------------------
    @classmethod
    def read_csv(cls, path: str | Path, *, n_points: int = N_POINTS) -> Trajectory:
        """Read a trajectory CSV file (format in the module docstring).

        Raises
        ------
        TrajectoryFileError
            Naming the file, the line and the column of the problem.
        """
        name = str(Path(path))
        label = f"trajectory file {name}"
        tab = read_csv_table(
            path,
            label=label,
            error=TrajectoryFileError,
            lower=False,
            expected_header="row: 'time_s' and point or control-point columns",
        )
        where = f"{label}, line {tab.header_line}"
        kind, cols = _csv_columns(where, tab.header)
        _check_csv_columns(where, kind, cols)
        times, arr = _csv_keyframes(tab)
        K = len(times)
        n = max(c[0] for c in cols.values())
        if kind == "points":
            pts = np.empty((K, n, 3))
            for j, (i, a, u) in cols.items():
                pts[:, i - 1, a] = arr[:, j] * u
            return cls.from_points(times, list(pts), n_points=n_points, source=name)
        cp = np.empty((K, n, 6, 3))
        for j, (k, cj, a, u) in cols.items():
            cp[:, k - 1, cj, a] = arr[:, j] * u
        try:
            return cls.from_control_points(times, cp, n_points=n_points, source=name)
        except SoftshapeError as exc:
            raise TrajectoryFileError(f"{label}: {exc}") from None

    def write_csv(
        self, path: str | Path, *, unit: str = "mm", kind: str | None = None, n_points: int = 21
    ) -> Path:
        """Write the trajectory as CSV (format in the module docstring).

        Parameters
        ----------
        path : str or Path
        unit : {"mm", "m"}
            Unit of the coordinate columns.
        kind : {"points", "control"}, optional
            Default: control points when the trajectory was built from them, else points.
        n_points : int
            Points per keyframe written with ``kind="points"`` (resampled from the stored
            ones, uniform in arc length).
        """
        if unit not in _UNITS_M:
            raise SoftshapeError(f"unit = {unit!r}: expected 'mm' or 'm'")
        if kind is None:
            kind = "control" if self.control_points_m is not None else "points"
        if kind not in ("points", "control"):
            raise SoftshapeError(f"kind = {kind!r}: expected 'points' or 'control'")
        scale = 1.0 / _UNITS_M[unit]
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            fh.write("# softshape trajectory: one row per keyframe, world frame\n")
            if kind == "control":
                if self.control_points_m is None:
                    raise SoftshapeError(
                        "kind = 'control': this trajectory was not built from control points"
                    )
                nsec = self.control_points_m.shape[1]
                head = ["time_s"] + [
                    f"s{k + 1}_c{j}_{a}_{unit}"
                    for k in range(nsec)
                    for j in range(6)
                    for a in "xyz"
                ]
                w.writerow(head)
                for t, c in zip(self.times_s, self.control_points_m, strict=True):
                    w.writerow([repr(float(t))] + [f"{v:.9g}" for v in (c * scale).ravel()])
            else:
                n = max(2, int(n_points))
                head = ["time_s"] + [f"p{i + 1}_{a}_{unit}" for i in range(n) for a in "xyz"]
                w.writerow(head)
                for t, pts in zip(self.times_s, self.points_m, strict=True):
                    q = resample_uniform(pts, n) if n != pts.shape[0] else pts
                    w.writerow([repr(float(t))] + [f"{v:.9g}" for v in (q * scale).ravel()])
        return p


# ------------------------------------------------------------------------------------------
# reading trajectory files
# ------------------------------------------------------------------------------------------
def _csv_columns(where: str, header: tuple[str, ...]) -> tuple[str, dict[int, tuple]]:
    """The kind of a trajectory file (``"points"`` or ``"control"``) and, per coordinate
    column index, ``(i, axis, unit_m)`` (points) or ``(k, j, axis, unit_m)`` (control)."""
    if "time_s" not in header:
        raise TrajectoryFileError(
            f"{where}: no 'time_s' column in the header {list(header[:6])}..."
        )
    kind: str | None = None
    cols: dict[int, tuple[Any, ...]] = {}
    for j, h in enumerate(header):
        if h == "time_s":
            continue
        mp, mc = _POINT_COL.match(h), _CTRL_COL.match(h)
        this = "points" if mp else "control" if mc else None
        if this is None:
            raise TrajectoryFileError(
                f"{where}, column {j + 1}: unknown column {h!r}; expected "
                "'time_s' and either point columns 'p<i>_<x|y|z>_<mm|m>' (i from 1) or "
                "control-point columns 's<k>_c<j>_<x|y|z>_<mm|m>' (section k from 1, j = 0..5)"
            )
        if kind is None:
            kind = this
        elif kind != this:
            raise TrajectoryFileError(
                f"{where}, column {j + 1}: {h!r} mixes control-point and point "
                "columns; a file holds one or the other"
            )
        if mp:
            cols[j] = (int(mp.group(1)), _AXES[mp.group(2)], _UNITS_M[mp.group(3)])
        else:
            assert mc is not None
            cols[j] = (
                int(mc.group(1)),
                int(mc.group(2)),
                _AXES[mc.group(3)],
                _UNITS_M[mc.group(4)],
            )
    if kind is None:
        raise TrajectoryFileError(
            f"{where}: only 'time_s': expected point or control-point columns"
        )
    return kind, cols


def _check_csv_columns(where: str, kind: str, cols: dict[int, tuple]) -> None:
    """Every coordinate once: x, y, z of points 1..M (M >= 2), or of control points c0..c5
    of sections 1..n."""
    keys = [c[:-1] for c in cols.values()]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise TrajectoryFileError(f"{where}: a coordinate appears twice ({dup})")
    n = max(c[0] for c in cols.values())
    if kind == "points":
        for i in range(1, n + 1):
            for a, an in enumerate("xyz"):
                if (i, a) not in keys:
                    raise TrajectoryFileError(
                        f"{where}: missing column p{i}_{an}_<mm|m> (points 1..{n} need x, y and z)"
                    )
        if n < 2:
            raise TrajectoryFileError(f"{where}: expected at least 2 points")
        return
    for k in range(1, n + 1):
        for cj in range(6):
            for a, an in enumerate("xyz"):
                if (k, cj, a) not in keys:
                    raise TrajectoryFileError(
                        f"{where}: missing column s{k}_c{cj}_{an}_<mm|m> (sections 1..{n} "
                        "need control points c0..c5, x, y, z)"
                    )


def _csv_keyframes(tab: CsvTable) -> tuple[list[float], np.ndarray]:
    """Keyframe times [s] (finite, non-decreasing) and the rows' numbers ``(K, n_columns)``;
    a cell that is no number names its line and column."""
    header, label = tab.header, tab.label
    tcol = header.index("time_s")
    times: list[float] = []
    data = []
    for lineno, row in zip(tab.lines, tab.rows, strict=True):
        where = f"{label}, line {lineno}"
        if len(row) != len(header):
            raise TrajectoryFileError(f"{where}: {len(row)} cells, the header has {len(header)}")
        vals = np.empty(len(header))
        for j, cell in enumerate(row):
            try:
                vals[j] = float(cell)
            except ValueError:
                raise TrajectoryFileError(
                    f"{where}, column {j + 1} ({header[j]}): {cell!r} is not a number"
                ) from None
        t = vals[tcol]
        if not math.isfinite(t):
            raise TrajectoryFileError(f"{where}: time_s = {row[tcol]!r}: expected a finite time")
        if times and t < times[-1]:
            raise TrajectoryFileError(
                f"{where}: time_s = {t:g} s is before the previous keyframe "
                f"({times[-1]:g} s): expected non-decreasing times"
            )
        times.append(t)
        data.append(vals)
    if not times:
        raise TrajectoryFileError(f"{label}: no keyframes after the header")
    return times, np.stack(data)


# ------------------------------------------------------------------------------------------
# demonstration
# ------------------------------------------------------------------------------------------
_DEMO_LEVELS = (0.5, 0.3, 0.6, 0.2)
# the rest pose: every chamber a little above its lower bound, not on it (docs/control.md,
# section 3: a shape on the bound is reachable by the feed-forward only up to the model's
# mismatch with the rod, and under gravity that falls below the bound)
_DEMO_REST = 0.02


def demo_pressures(robot: Robot, *, level: float = 1.0) -> np.ndarray:
    """Pressure keyframes of the built-in demonstration, shape ``(5, n_chambers)`` [Pa].

    A rest pose (every chamber at 2 % of its range above its lower bound), then four poses
    where each section drives one of its chambers (a different one from pose to pose, with half
    of that on the next chamber when a section has several) at 20-60 % of its maximum, times
    ``level``. At 60 % at most, a plant 20 % stiffer than the model is still within the bounds.
    """
    lv = as_finite_float(level, "level", positive=True)
    bounds = robot.pressure_bounds_pa
    rows = [bounds[:, 0] + _DEMO_REST * (bounds[:, 1] - bounds[:, 0])]
    for k, amp in enumerate(_DEMO_LEVELS):
        P = np.array(bounds[:, 0])
        for j in range(robot.n_sections):
            idx = robot.chambers_of_section(j)
            if not idx:
                continue
            a = _DEMO_LEVELS[(k + j) % len(_DEMO_LEVELS)] if len(idx) == 1 else amp
            main = idx[(k + j) % len(idx)]
            P[main] = bounds[main, 0] + a * lv * (bounds[main, 1] - bounds[main, 0])
            if len(idx) > 1:
                nxt = idx[(k + j + 1) % len(idx)]
                P[nxt] = bounds[nxt, 0] + 0.5 * a * lv * (bounds[nxt, 1] - bounds[nxt, 0])
        rows.append(np.clip(P, bounds[:, 0], bounds[:, 1]))
    return np.stack(rows)


def demo_trajectory(
    robot: Robot,
    *,
    loads: Loads | None = None,
    move_s: float = 1.0,
    hold_s: float = 1.0,
    level: float = 1.0,
    n_points: int = N_POINTS,
) -> Trajectory:
    """A demonstration trajectory through reachable shapes of ``robot``.

    The keyframes are the rod model's shapes under :func:`demo_pressures` and ``loads``
    (``None``: the robot's own weight): the rest pose first, then four poses, each reached in
    ``move_s`` and held for ``hold_s``, and back to the rest pose. Duration
    ``5 (move_s + hold_s)`` (10 s by default). Every keyframe is reachable by the nominal robot
    with every chamber inside its bounds, with or without gravity.

    Returns
    -------
    Trajectory
    """
    mv = as_finite_float(move_s, "move_s", unit="s", positive=True)
    hd = as_finite_float(hold_s, "hold_s", unit="s", nonnegative=True)
    P = demo_pressures(robot, level=level)
    P = np.vstack([P, P[:1]])

    ld = resolve_loads(robot, loads)
    times: list[float] = []
    shapes: list[np.ndarray] = []
    prev = None
    t = 0.0
    for k, p in enumerate(P):
        shp = robot.forward(p, loads=ld, model="rod", initial=prev)
        if not shp.success:  # pragma: no cover - the built-in robots converge
            raise SoftshapeError(f"demo keyframe {k}: rod solve failed: {shp.message}")
        prev = shp
        pts = shp.points(max(10 * n_points, 1001))
        if k > 0:
            t += mv
        times.append(t)
        shapes.append(pts)
        if k > 0 and hd > 0:
            t += hd
            times.append(t)
            shapes.append(pts)
    return Trajectory.from_points(
        times, shapes, n_points=n_points, source=f"demo trajectory of {robot.name}"
    )
