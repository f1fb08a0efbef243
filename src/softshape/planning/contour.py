"""Closed 2D object contours: the input layer of grasp planning.

A :class:`Contour` is an ordered, closed polygon in metres, counter-clockwise, ``y`` up, with
the first point not repeated at the end. It is built from a list of points
(:func:`contour_from_points`, in metres or millimetres) or read from a CSV file, a silhouette
image or a depth map (:mod:`softshape.planning.contour_readers`). It gives its length, area,
centroid, principal axis, uniform resampling in arc length, curvature, arcs of a given length
and points, tangents and outward normals at an arc length.

Arc length ``s`` is measured along the polygon (the polyline through the points, closed) from
the first point, counter-clockwise; every function taking ``s`` wraps it modulo the length.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from softshape._validation import SoftshapeError, as_array, as_finite_float, as_int
from softshape.mechanics.obstacles import Prism

__all__ = ["MAX_SIZE_M", "MIN_SIZE_M", "Contour", "ContourError", "contour_from_points"]

#: Smallest plausible object size (largest side of the bounding box) accepted by the
#: constructors [m]; smaller usually means a wrong scale (``mm_per_px``, ``units``).
MIN_SIZE_M = 1e-3
#: Largest plausible object size accepted by the constructors [m].
MAX_SIZE_M = 5.0

_PAIR_CHUNK = 1 << 20  # candidate segment pairs tested at once by the self-intersection test


class ContourError(SoftshapeError):
    """Bad contour input: unreadable file, no object, object cut by the border, bad scale..."""


# --------------------------------------------------------------------------------------------
# the Contour class
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, repr=False)
class Contour:
    """Closed, ordered 2D contour in metres.

    Parameters
    ----------
    points_m : array_like, shape (N, 2)
        Vertices [m], ``N >= 3``, ordered counter-clockwise (positive signed area), ``y`` up,
        the first point not repeated at the end. Stored as a read-only float64 array.
        The constructor only checks shape, finiteness, closure and orientation; use
        :func:`contour_from_points` to also remove duplicates, normalise the orientation and
        reject self-intersecting polygons.
    name : str
        Object name (e.g. ``"mango"``).
    source : str
        Where the contour came from (e.g. ``"builtin:mango"``, ``"image:photo.png"``).
    pixel_m : float, optional
        Side of the image pixel the outline was traced at [m], for contours from photographs
        (:func:`softshape.planning.photo.contour_from_photo`; the working image's pixel);
        ``None`` otherwise. A grasp plan on a photo of an object few pixels across says how
        accurate its stretch lengths are (:func:`softshape.planning.photo.resolution_note`).

    Notes
    -----
    Arc length ``s`` runs along the closed polyline from ``points_m[0]``, counter-clockwise.
    Positions (:meth:`point_at`, :meth:`arc`, :meth:`resample`) are exact on the polyline;
    tangents, normals and curvature come from the periodic cubic spline interpolating the
    vertices, parameterised by the polyline arc length (smooth, agreeing with the polyline at
    the vertices). For noisy contours (images) use
    :func:`softshape.planning.fairing.fair_contour` first.
    """

    points_m: np.ndarray
    name: str = "contour"
    source: str = "points"
    pixel_m: float | None = None

    def __post_init__(self) -> None:
        try:
            p = as_array(self.points_m, "points_m", shape=(None, 2), unit="m").copy()
        except SoftshapeError as exc:
            raise ContourError(str(exc)) from None
        if len(p) < 3:
            raise ContourError(f"points_m has {len(p)} point(s): a contour needs at least 3")
        if np.array_equal(p[0], p[-1]):
            raise ContourError(
                "points_m repeats its first point at the end: a Contour stores the closed "
                "polygon without the repeated point (contour_from_points drops it)"
            )
        if np.any(np.all(p == np.roll(p, -1, axis=0), axis=1)):
            k = int(np.flatnonzero(np.all(p == np.roll(p, -1, axis=0), axis=1))[0])
            raise ContourError(
                f"points_m repeats point {k} consecutively: every segment must have a "
                "non-zero length (contour_from_points drops duplicates)"
            )
        area = signed_area(p)
        if not area > 0:
            raise ContourError(
                f"points_m has signed area {area:.6g} m^2: expected a counter-clockwise "
                "polygon (positive area); contour_from_points normalises the orientation"
            )
        p.setflags(write=False)
        object.__setattr__(self, "points_m", p)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "source", str(self.source))
        if self.pixel_m is not None:
            px = as_contour_float(self.pixel_m, "pixel_m", unit="m", positive=True)
            object.__setattr__(self, "pixel_m", px)

    def __repr__(self) -> str:
        return (
            f"Contour(name={self.name!r}, n_points={self.n_points}, "
            f"length_m={self.length_m:.6g}, area_m2={self.area_m2:.6g}, source={self.source!r})"
        )

    # ---------------------------------------------------------------- basic geometry

    @property
    def n_points(self) -> int:
        """Number of vertices ``N``."""
        return int(self.points_m.shape[0])

    @cached_property
    def _closed(self) -> np.ndarray:
        """Vertices with the first one repeated at the end, shape (N+1, 2) [m]."""
        return np.vstack([self.points_m, self.points_m[:1]])

    @cached_property
    def segment_lengths_m(self) -> np.ndarray:
        """Length of segment ``i`` (from point ``i`` to ``i+1``, closing), shape (N,) [m]."""
        return np.linalg.norm(np.diff(self._closed, axis=0), axis=1)

    @cached_property
    def _s_closed(self) -> np.ndarray:
        s = np.concatenate([[0.0], np.cumsum(self.segment_lengths_m)])
        s.setflags(write=False)
        return s

    @property
    def s_m(self) -> np.ndarray:
        """Arc length of each vertex from ``points_m[0]``, shape (N,) [m]; ``s_m[0] = 0``."""
        return self._s_closed[:-1]

    @property
    def length_m(self) -> float:
        """Perimeter of the closed polygon [m]."""
        return float(self._s_closed[-1])

    def as_obstacle(self) -> Prism:
        """The object as a rigid obstacle: its outline extruded along z (world frame, SI).

        For the contact statics of the planar fingers (``robot.forward(P, obstacles=[...])``,
        ``docs/contact.md``).
        """
        return Prism(self.points_m)

    @cached_property
    def area_m2(self) -> float:
        """Enclosed area [m^2] (positive: the contour is counter-clockwise)."""
        return float(signed_area(self.points_m))

    @cached_property
    def centroid_m(self) -> np.ndarray:
        """Centroid of the enclosed area, shape (2,) [m]."""
        o = self.points_m[0]
        p = self.points_m - o  # shifted for accuracy
        q = np.roll(p, -1, axis=0)
        cr = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        a = 0.5 * cr.sum()
        c = ((p + q) * cr[:, None]).sum(axis=0) / (6.0 * a)
        out = c + o
        out.setflags(write=False)
        return out

    @cached_property
    def second_moment_m4(self) -> np.ndarray:
        """Central second moments of the enclosed area, shape (2, 2) [m^4].

        ``[[∫x² dA, ∫xy dA], [∫xy dA, ∫y² dA]]`` with ``x, y`` measured from the centroid.
        """
        p = self.points_m - self.centroid_m
        q = np.roll(p, -1, axis=0)
        x0, y0, x1, y1 = p[:, 0], p[:, 1], q[:, 0], q[:, 1]
        cr = x0 * y1 - x1 * y0
        ixx = (cr * (x0 * x0 + x0 * x1 + x1 * x1)).sum() / 12.0
        iyy = (cr * (y0 * y0 + y0 * y1 + y1 * y1)).sum() / 12.0
        ixy = (cr * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)).sum() / 24.0
        m = np.array([[ixx, ixy], [ixy, iyy]])
        m.setflags(write=False)
        return m

    @cached_property
    def principal_axis(self) -> np.ndarray:
        """Unit axis of largest variance of the enclosed area, shape (2,).

        The eigenvector of :attr:`second_moment_m4` with the largest eigenvalue. Sign rule:
        ``x > 0``, or ``y > 0`` when the axis is vertical (``|x| < 1e-12``). For an
        isotropic area (eigenvalues equal within a relative 1e-9, e.g. a circle or a square)
        the axis is undefined and ``(1, 0)`` is returned.
        """
        w, v = np.linalg.eigh(self.second_moment_m4)
        if w[1] - w[0] <= 1e-9 * abs(w[1]):
            e = np.array([1.0, 0.0])
        else:
            e = v[:, 1] / np.linalg.norm(v[:, 1])
            if e[0] < -1e-12 or (abs(e[0]) <= 1e-12 and e[1] < 0):
                e = -e
        e.setflags(write=False)
        return e

    @cached_property
    def bounds_m(self) -> np.ndarray:
        """Bounding box ``(x_min, y_min, x_max, y_max)`` of the vertices, shape (4,) [m]."""
        b = np.concatenate([self.points_m.min(axis=0), self.points_m.max(axis=0)])
        b.setflags(write=False)
        return b

    @property
    def size_m(self) -> float:
        """Largest side of the bounding box [m]."""
        b = self.bounds_m
        return float(max(b[2] - b[0], b[3] - b[1]))

    # ---------------------------------------------------------------- arc length queries

    def _wrap(self, s_m: Any, name: str = "s_m") -> np.ndarray:
        try:
            s = as_array(s_m, name, unit="m")
        except SoftshapeError as exc:
            raise ContourError(str(exc)) from None
        return np.mod(s, self.length_m)

    def point_at(self, s_m: Any) -> np.ndarray:
        """Point of the polygon at arc length ``s_m`` (wrapped), shape ``(..., 2)`` [m].

        Parameters
        ----------
        s_m : float or array_like, shape (...)
            Arc length from ``points_m[0]`` [m], any real value (taken modulo the length).
        """
        s = self._wrap(s_m)
        sc = self._s_closed
        i = np.clip(np.searchsorted(sc, s, side="right") - 1, 0, self.n_points - 1)
        seg = self.segment_lengths_m[i]
        t = np.where(seg > 0, (s - sc[i]) / np.where(seg > 0, seg, 1.0), 0.0)
        pc = self._closed
        return pc[i] + t[..., None] * (pc[i + 1] - pc[i])

    @cached_property
    def _spline(self) -> Any:
        return CubicSpline(self._s_closed, self._closed, bc_type="periodic", axis=0)

    def tangent_at(self, s_m: Any) -> np.ndarray:
        """Unit tangent (direction of increasing ``s``) at arc length ``s_m``, ``(..., 2)``.

        From the periodic cubic spline through the vertices (see the class notes).
        """
        s = self._wrap(s_m)
        d = self._spline(s, 1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def normal_at(self, s_m: Any) -> np.ndarray:
        """Unit outward normal at arc length ``s_m``, ``(..., 2)``: the tangent turned -90°."""
        t = self.tangent_at(s_m)
        return np.stack([t[..., 1], -t[..., 0]], axis=-1)

    def curvature(self) -> np.ndarray:
        """Signed curvature at each vertex, shape (N,) [1/m].

        ``κ = (x'y'' - y'x'') / |r'|³`` of the periodic cubic spline through the vertices,
        parameterised by arc length. Positive where the contour is convex (it turns
        counter-clockwise), negative in concave parts. Noisy for pixel contours: fair them
        first (:func:`softshape.planning.fairing.fair_contour`).
        """
        s = self.s_m
        d1 = self._spline(s, 1)
        d2 = self._spline(s, 2)
        num = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return num / np.linalg.norm(d1, axis=1) ** 3

    def closest_s(self, points_m: Any) -> np.ndarray:
        """Arc length of the polygon point closest to each query point, shape ``(...)`` [m].

        Parameters
        ----------
        points_m : array_like, shape (..., 2)
            Query points [m].
        """
        try:
            q = as_array(points_m, "points_m", trailing=(2,), unit="m")
        except SoftshapeError as exc:
            raise ContourError(str(exc)) from None
        shape = q.shape[:-1]
        q = q.reshape(-1, 2)
        a = self.points_m
        d = np.diff(self._closed, axis=0)
        seg2 = np.einsum("ij,ij->i", d, d)
        out = np.empty(len(q))
        step = max(1, 2_000_000 // max(1, self.n_points))
        for k in range(0, len(q), step):
            w = q[k : k + step, None, :] - a[None, :, :]
            t = np.clip(np.einsum("mij,ij->mi", w, d) / np.where(seg2 > 0, seg2, 1.0), 0, 1)
            r = w - t[..., None] * d[None]
            j = np.argmin(np.einsum("mij,mij->mi", r, r), axis=1)
            tj = t[np.arange(len(j)), j]
            out[k : k + step] = self._s_closed[j] + tj * self.segment_lengths_m[j]
        return np.mod(out, self.length_m).reshape(shape)

    def arc(
        self,
        start: int | float,
        length_m: float,
        *,
        direction: int = 1,
        n: int | None = None,
    ) -> np.ndarray:
        """Open arc of the contour of a given length, as ordered points [m].

        Parameters
        ----------
        start : int or float
            Where the arc starts: an ``int`` is a vertex index (negative counts from the end),
            a ``float`` an arc length from ``points_m[0]`` [m] (wrapped).
        length_m : float
            Arc length of the arc along the polygon [m], ``0 < length_m <= length_m`` of the
            contour.
        direction : {+1, -1}, optional
            ``+1`` runs counter-clockwise (increasing ``s``), ``-1`` clockwise.
        n : int, optional
            If given, return ``n >= 2`` points uniform in arc length (both ends included);
            otherwise return the start point, the contour's vertices strictly inside the
            arc, and the end point.

        Returns
        -------
        ndarray, shape (M, 2)
            The arc's points in order; its polyline length equals ``length_m`` (up to
            rounding) when ``n`` is not given.
        """
        s0 = self._start_s(start)
        L = self.length_m
        ln = as_contour_float(length_m, "length_m", unit="m", positive=True)
        if ln > L * (1 + 1e-12):
            raise ContourError(
                f"length_m = {ln:.6g} m: exceeds the contour length {L:.6g} m of {self.name!r}"
            )
        ln = min(ln, L)
        if direction not in (1, -1) or isinstance(direction, bool):
            raise ContourError(f"direction = {direction!r}: expected +1 or -1")
        if n is not None:
            n = _as_int(n, "n", minimum=2)
            return self.point_at(s0 + direction * np.linspace(0.0, ln, n))
        s = self.s_m
        ext_s = np.concatenate([s - L, s, s + L, s + 2 * L])
        ext_i = np.tile(np.arange(self.n_points), 4)
        tol = 1e-12 * L
        if direction == 1:
            sel = (ext_s > s0 + tol) & (ext_s < s0 + ln - tol)
            order = np.argsort(ext_s[sel], kind="stable")
        else:
            sel = (ext_s < s0 - tol) & (ext_s > s0 - ln + tol)
            order = np.argsort(-ext_s[sel], kind="stable")
        inner = self.points_m[ext_i[sel][order]]
        ends = self.point_at(np.array([s0, s0 + direction * ln]))
        return np.vstack([ends[:1], inner, ends[1:]])

    def _start_s(self, start: Any) -> float:
        if isinstance(start, bool):
            raise ContourError(f"start = {start!r}: expected a vertex index (int) or s [m]")
        if isinstance(start, int | np.integer):
            i = int(start)
            if not -self.n_points <= i < self.n_points:
                raise ContourError(
                    f"start = {i}: vertex index out of range for a contour of "
                    f"{self.n_points} points"
                )
            return float(self.s_m[i])
        return float(np.mod(as_contour_float(start, "start", unit="m"), self.length_m))

    # ---------------------------------------------------------------- new contours

    def resample(self, n: int | None = None, *, spacing_m: float | None = None) -> Contour:
        """Resample uniformly in arc length (periodic), keeping ``points_m[0]``.

        Give exactly one of ``n`` (number of points, ``>= 3``) or ``spacing_m`` (target
        spacing [m]; the point count is ``round(length / spacing)``, at least 3, so that the
        spacing divides the length exactly).

        Returns
        -------
        Contour
            Points at arc lengths ``s_k = k L / n`` of *this* polygon, ``k = 0..n-1``:
            uniform along this polygon. Their own chords are slightly shorter where the
            polygon turns (corners are cut), so the new contour's length is ``<= L``.
            Self-intersection is not re-checked (use a spacing well below the feature size).
        """
        if (n is None) == (spacing_m is None):
            raise ContourError("resample: give exactly one of n or spacing_m")
        if spacing_m is not None:
            h = as_contour_float(spacing_m, "spacing_m", unit="m", positive=True)
            n_f = self.length_m / h
            if n_f > 5e7:
                raise ContourError(
                    f"spacing_m = {h:.6g} m: gives {n_f:.3g} points for a contour of length "
                    f"{self.length_m:.6g} m (more than 5e7)"
                )
            n = max(3, round(n_f))
        n = _as_int(n, "n", minimum=3)
        pts = self.point_at(np.arange(n) * (self.length_m / n))
        return Contour(pts, name=self.name, source=self.source, pixel_m=self.pixel_m)


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------


def as_contour_float(value: Any, name: str, *, unit: str = "", positive: bool = False) -> float:
    try:
        return as_finite_float(value, name, unit=unit, positive=positive)
    except SoftshapeError as exc:
        raise ContourError(str(exc)) from None


def _as_int(value: Any, name: str, *, minimum: int) -> int:
    return as_int(value, name, minimum=minimum, error=ContourError)


def signed_area(p: np.ndarray) -> float:
    o = p[0]
    x = p[:, 0] - o[0]
    y = p[:, 1] - o[1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _mm(x_m: float) -> str:
    return f"{x_m * 1e3:.4g} mm"


def _find_self_intersection(p: np.ndarray) -> str | None:
    """Describe the first self-intersection of the closed polygon ``p`` (N, 2), or None."""
    hit = _first_self_intersection(p)
    return None if hit is None else hit[0]


def _first_self_intersection(p: np.ndarray) -> tuple[str, int, int] | None:
    """The first self-intersection of the closed polygon ``p`` (N, 2): its description and
    the two segments ``i < j`` that meet (segment ``k`` runs from point ``k`` to ``k + 1``),
    or None.

    Exact segment-pair test (orientation predicates with a 1e-12 relative tolerance, so that
    touching counts as intersecting) on candidate pairs found by sort-and-prune on ``x``
    and filtered by ``y`` overlap; adjacent segments are checked for doubling back.
    """
    n = len(p)
    a = p
    b = np.roll(p, -1, axis=0)
    scale = float(max(np.ptp(p[:, 0]), np.ptp(p[:, 1])))
    tol = 1e-12 * scale
    eps = 1e-12 * scale * scale
    u = b - a
    v = np.roll(u, -1, axis=0)
    cr = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    back = (np.abs(cr) <= eps) & (np.einsum("ij,ij->i", u, v) < 0)
    if back.any():
        i = int(np.flatnonzero(back)[0])
        k = (i + 1) % n
        msg = f"the contour doubles back on itself at point {k} ({_mm(p[k, 0])}, {_mm(p[k, 1])})"
        return (msg, i, k) if k > i else (msg, k, i)
    if n < 4:
        return None
    xmin = np.minimum(a[:, 0], b[:, 0]) - tol
    xmax = np.maximum(a[:, 0], b[:, 0]) + tol
    ymin = np.minimum(a[:, 1], b[:, 1]) - tol
    ymax = np.maximum(a[:, 1], b[:, 1]) + tol
    order = np.argsort(xmin, kind="stable")
    hi = np.searchsorted(xmin[order], xmax[order], side="right")
    counts = np.maximum(hi - np.arange(n) - 1, 0)
    cum = np.cumsum(counts)

    def orient(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> np.ndarray:
        d = (p1[:, 0] - p0[:, 0]) * (q[:, 1] - p0[:, 1]) - (p1[:, 1] - p0[:, 1]) * (
            q[:, 0] - p0[:, 0]
        )
        return np.where(np.abs(d) <= eps, 0.0, np.sign(d))

    def on_seg(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> np.ndarray:
        lo = np.minimum(p0, p1) - tol
        hi_ = np.maximum(p0, p1) + tol
        return np.all((q >= lo) & (q <= hi_), axis=1)

    k0 = 0
    while k0 < n:
        base = cum[k0 - 1] if k0 > 0 else 0
        k1 = int(np.searchsorted(cum, base + _PAIR_CHUNK, side="right"))
        k1 = min(max(k1, k0 + 1), n)
        c = counts[k0:k1]
        tot = int(c.sum())
        if tot:
            kk = np.repeat(np.arange(k0, k1), c)
            offs = np.arange(tot) - np.repeat(np.cumsum(c) - c, c)
            i = order[kk]
            j = order[kk + 1 + offs]
            keep = (ymin[i] <= ymax[j]) & (ymin[j] <= ymax[i])
            dd = (j - i) % n
            keep &= (dd != 1) & (dd != n - 1)
            i, j = i[keep], j[keep]
            if len(i):
                ai, bi, aj, bj = a[i], b[i], a[j], b[j]
                s1, s2 = orient(ai, bi, aj), orient(ai, bi, bj)
                s3, s4 = orient(aj, bj, ai), orient(aj, bj, bi)
                hit = (s1 * s2 < 0) & (s3 * s4 < 0)
                hit |= (s1 == 0) & on_seg(ai, bi, aj)
                hit |= (s2 == 0) & on_seg(ai, bi, bj)
                hit |= (s3 == 0) & on_seg(aj, bj, ai)
                hit |= (s4 == 0) & on_seg(aj, bj, bi)
                if hit.any():
                    h = np.flatnonzero(hit)
                    m = h[np.argmin(np.minimum(i[h], j[h]))]
                    ii, jj = sorted((int(i[m]), int(j[m])))
                    q = _segment_crossing(a[ii], b[ii], a[jj], b[jj])
                    msg = (
                        f"the contour intersects itself: segment {ii} (points {ii}-"
                        f"{(ii + 1) % n}) meets segment {jj} (points {jj}-{(jj + 1) % n}) "
                        f"near ({_mm(q[0])}, {_mm(q[1])})"
                    )
                    return msg, ii, jj
        k0 = k1
    return None


def _segment_crossing(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    r, s = b - a, d - c
    den = r[0] * s[1] - r[1] * s[0]
    if den == 0:
        return c.copy()
    t = ((c[0] - a[0]) * s[1] - (c[1] - a[1]) * s[0]) / den
    return a + min(max(t, 0.0), 1.0) * r


def remove_small_loops(p: np.ndarray, *, max_points: int) -> tuple[np.ndarray, int]:
    """The closed polygon ``p`` (N, 2) with its small self-intersection loops cut out.

    Where two segments cross, the shorter way round between them (the loop) is replaced by
    the crossing point, until the polygon is simple. Returns the polygon and the number of
    loops cut; raises :class:`ContourError` (the first crossing's description) when a loop
    spans more than ``max_points`` points (not a fold of the outline but a figure eight).
    """
    p = np.asarray(p, dtype=float)
    tol = 1e-12 * float(max(np.ptp(p[:, 0]), np.ptp(p[:, 1])))
    cut = 0
    while True:
        step = np.linalg.norm(p - np.roll(p, 1, axis=0), axis=1)
        p = p[step > tol]  # repeated points (as normalise_polygon drops them)
        hit = _first_self_intersection(p)
        if hit is None:
            return p, cut
        msg, i, j = hit
        n = len(p)
        if j - i in (1, n - 1):  # adjacent segments doubling back: drop the spike's tip
            p = np.delete(p, j if j - i == 1 else 0, axis=0)
            cut += 1
            continue
        inner = j - i  # points i + 1 .. j form one loop, the rest the other
        if min(inner, n - inner) > max_points or n - min(inner, n - inner) < 4:
            raise ContourError(msg)
        q = _segment_crossing(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n])
        if inner <= n - inner:
            p = np.concatenate([p[: i + 1], q[None], p[j + 1 :]])
        else:
            p = np.concatenate([q[None], p[i + 1 : j + 1]])
        cut += 1


def normalise_polygon(p: np.ndarray) -> np.ndarray:
    """Drop repeated points, check >= 3 distinct points and non-zero area, make CCW, check
    simplicity. ``p`` is a finite (N, 2) array [m]."""
    if len(p) == 0:
        raise ContourError("points: empty: a contour needs at least 3 distinct points")
    scale = float(max(np.ptp(p[:, 0]), np.ptp(p[:, 1])))
    if scale == 0:
        raise ContourError(
            f"points: all {len(p)} point(s) coincide at ({_mm(p[0, 0])}, {_mm(p[0, 1])}): "
            "a contour needs at least 3 distinct points"
        )
    tol = 1e-12 * scale
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    p = p[np.concatenate([[True], step > tol])]
    while len(p) > 1 and np.linalg.norm(p[-1] - p[0]) <= tol:  # closing repeat(s)
        p = p[:-1]
    if len(p) < 3:
        raise ContourError(f"points: only {len(p)} distinct point(s): a contour needs at least 3")
    spread = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    if spread[1] <= 1e-12 * spread[0]:
        raise ContourError(
            f"points: the {len(p)} points are collinear: a contour must enclose an area"
        )
    msg = _find_self_intersection(p)
    if msg is not None:
        raise ContourError(msg)
    area = signed_area(p)
    if area < 0:
        p = np.concatenate([p[:1], p[:0:-1]])
    return np.ascontiguousarray(p)


def check_size(size_m: float, what: str, hint: str) -> None:
    if size_m < MIN_SIZE_M:
        kind = "small"
    elif size_m > MAX_SIZE_M:
        kind = "large"
    else:
        return
    mm = size_m * 1e3
    size_txt = f"{mm:.0f}" if mm >= 1e4 else f"{mm:.4g}"
    raise ContourError(
        f"{what} is {size_txt} mm across{hint}: implausibly {kind} for an object "
        f"(expected {MIN_SIZE_M * 1e3:g} mm to {MAX_SIZE_M * 1e3:g} mm); check the scale"
    )


# --------------------------------------------------------------------------------------------
# constructor from points
# --------------------------------------------------------------------------------------------

_UNIT_FACTORS = {"m": 1.0, "mm": 1e-3}


def contour_from_points(
    points: Any,
    *,
    units: str = "m",
    name: str = "contour",
    source: str = "points",
    spacing_m: float | None = None,
) -> Contour:
    """Validated contour from an ordered list of points.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Ordered vertices of the closed polygon, either orientation; a repeated closing point
        and consecutive duplicates are dropped.
    units : {"m", "mm"}, optional
        Units of ``points``.
    name, source : str, optional
        Stored on the contour.
    spacing_m : float, optional
        If given, resample uniformly at this arc-length spacing [m] (see
        :meth:`Contour.resample`); by default the points are kept as given.

    Returns
    -------
    Contour
        Counter-clockwise, in metres.

    Raises
    ------
    ContourError
        Fewer than 3 distinct points, non-finite values, collinear points, a self-intersecting
        (or self-touching) polygon, a bad ``units``, or a size outside 1 mm to 5 m.
    """
    if units not in _UNIT_FACTORS:
        raise ContourError(f"units = {units!r}: expected 'm' or 'mm'")
    try:
        p = as_array(points, "points", shape=(None, 2), unit=units)
    except SoftshapeError as exc:
        raise ContourError(str(exc)) from None
    p = normalise_polygon(p * _UNIT_FACTORS[units])
    c = Contour(p, name=name, source=source)
    check_size(c.size_m, "the contour", f" (points given in units={units!r})")
    if spacing_m is not None:
        c = c.resample(spacing_m=spacing_m)
    return c
