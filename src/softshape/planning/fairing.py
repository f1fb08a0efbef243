"""Smooth closed curves from noisy contours, and the convex envelope a finger can follow.

* :func:`estimate_noise_m`: the contour's edge noise (the RMS distance of its vertices from a
  lightly smoothed copy), which sets the smoothing of :func:`fair_contour`.
* :func:`fair_contour`: a periodic smoothing spline through the vertices whose smoothing
  follows that noise, sampled densely and uniformly in its own arc length: lengths measured
  along it are the smooth outline's lengths, not the pixel staircase's.
* :func:`convex_envelope`: the contour with its concave stretches bridged by straight chords
  (the boundary of its convex hull), with the bridges it made; a one-sided finger can follow
  the envelope, never a dent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import splev, splprep
from scipy.spatial import ConvexHull

from softshape._validation import as_finite_float

from .contour import Contour, ContourError

__all__ = ["Bridge", "convex_envelope", "estimate_noise_m", "fair_contour"]

#: Dense sampling of a faired curve: at most this spacing [m] ...
_MAX_SPACING_M = 2e-4
#: ... and at least this many points.
_MIN_POINTS = 600


def _periodic_spline(contour: Contour, **kw: object) -> tuple:
    """FITPACK periodic cubic spline through the contour (parameter: its chord length)."""
    p = np.asarray(contour.points_m)
    pts = np.vstack([p, p[:1]])
    u = np.concatenate([[0.0], np.cumsum(contour.segment_lengths_m)]) / contour.length_m
    try:
        tck, _ = splprep([pts[:, 0], pts[:, 1]], u=u, per=1, k=3, quiet=2, **kw)
    except (ValueError, TypeError) as exc:  # pragma: no cover - FITPACK refuses degenerate input
        raise ContourError(f"cannot fit a smooth closed curve to {contour.name!r}: {exc}") from None
    return tck


def estimate_noise_m(contour: Contour, *, knot_every: int = 12) -> float:
    """Edge noise of a contour [m]: RMS distance of its vertices from a coarse smooth fit.

    The fit is the least-squares periodic cubic spline with a knot every ``knot_every``
    vertices: it follows an outline that bends over many vertices (a roundish object traced
    at one vertex per pixel: on an exact ellipse 80 px across, 0.005 px) and not the scatter
    of the tracing, which is correlated over several pixels (edge fit, JPEG blocks,
    texture), so the residual is the scatter. The default of 12 takes in scatter of up to
    about 12 px wavelength; the faired curve keeps shapes of a few pixels' detail but not
    all ripples of that wavelength, so its pointwise curvature is noisy, which the planner
    averages over 5 mm of finger.
    """
    n = contour.n_points
    m = max(8, round(n / knot_every))
    if n < 4 * 8:
        return 0.0
    # FITPACK takes the whole knot vector: its k + 1 first and last entries are placeholders
    # (set from the periodicity), the interior knots in between
    knots = np.concatenate([np.zeros(4), np.linspace(0.0, 1.0, m + 1)[1:-1], np.ones(4)])
    tck = _periodic_spline(contour, task=-1, t=knots)
    u = np.concatenate([[0.0], np.cumsum(contour.segment_lengths_m)[:-1]]) / contour.length_m
    x, y = splev(u, tck)
    r = np.asarray(contour.points_m) - np.column_stack([x, y])
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))


def fair_contour(
    contour: Contour,
    *,
    noise_m: float | None = None,
    spacing_m: float | None = None,
) -> Contour:
    """Periodic smoothing spline of a contour, sampled uniformly in its own arc length.

    Parameters
    ----------
    contour : Contour
        Closed contour (e.g. traced from an image).
    noise_m : float, optional
        Expected RMS distance of the vertices from the true outline [m]. The spline's
        smoothing condition is ``sum |p_i - c(u_i)|^2 <= n noise_m^2`` (cubic, periodic).
        Default: :func:`estimate_noise_m`, or ``0`` (interpolate the vertices) when even a
        fit with a knot every 4 vertices leaves under 1 % of the vertex spacing (an exact
        outline).
    spacing_m : float, optional
        Arc-length spacing of the result [m]; default ``min(0.2 mm, length / 600)``.

    Returns
    -------
    Contour
        Counter-clockwise, its vertices on the spline and uniform in the spline's arc length
        (measured on a 16x finer sampling), so that the polyline's length between any two
        vertices is the spline's within ``(h kappa)^2 / 24`` (relative; ``h`` the spacing,
        ``kappa`` the curvature).
    """
    p = np.asarray(contour.points_m)
    n = len(p)
    if noise_m is None:
        spacing = float(np.median(contour.segment_lengths_m))
        if estimate_noise_m(contour, knot_every=4) < 0.01 * spacing:
            noise_m = 0.0  # an exact outline (an analytic or drawn one): interpolate it
        else:
            noise_m = estimate_noise_m(contour)
    noise = as_finite_float(noise_m, "noise_m", unit="m", nonnegative=True)
    L = contour.length_m
    h = (
        _MAX_SPACING_M
        if spacing_m is None
        else as_finite_float(spacing_m, "spacing_m", unit="m", positive=True)
    )
    h = min(h, L / _MIN_POINTS)
    tck = _periodic_spline(contour, s=n * noise * noise)
    m_out = max(_MIN_POINTS, math.ceil(L / h))
    m_fine = 16 * m_out
    t = np.linspace(0.0, 1.0, m_fine + 1)
    x, y = splev(t, tck)
    fine = np.column_stack([x, y])
    seg = np.linalg.norm(np.diff(fine, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s[-1])
    m_out = max(_MIN_POINTS, math.ceil(length / h))
    s_out = np.arange(m_out) * (length / m_out)
    t_out = np.interp(s_out, s, t)
    x, y = splev(t_out, tck)
    out = np.column_stack([x, y])
    if _signed_area(out) < 0:  # pragma: no cover - the input is counter-clockwise
        out = out[::-1]
    return Contour(out, name=contour.name, source=contour.source, pixel_m=contour.pixel_m)


def _signed_area(p: np.ndarray) -> float:
    q = p - p[0]
    return 0.5 * float(
        np.dot(q[:, 0], np.roll(q[:, 1], -1)) - np.dot(np.roll(q[:, 0], -1), q[:, 1])
    )


@dataclass(frozen=True, eq=False)
class Bridge:
    """A concave stretch of a contour bridged by a straight chord.

    Attributes
    ----------
    s_start_m, s_end_m : float
        Arc lengths on the original contour where the bridge starts and ends [m]
        (counter-clockwise; ``s_end_m`` may exceed the contour's length when it wraps).
    stretch_m : float
        Length of the contour stretch the bridge replaces [m].
    chord_m : float
        Length of the bridge [m].
    depth_m : float
        Largest distance of the stretch from the chord [m].
    ends_m : ndarray, shape (2, 2)
        The chord's two ends [m].
    """

    s_start_m: float
    s_end_m: float
    stretch_m: float
    chord_m: float
    depth_m: float
    ends_m: np.ndarray


def _hull_indices(p: np.ndarray) -> np.ndarray:
    """Indices of the convex hull's vertices of points ``p`` (N, 2), counter-clockwise
    (Qhull; collinear points dropped)."""
    return np.asarray(ConvexHull(p).vertices, dtype=int)


def convex_envelope(
    contour: Contour, *, min_depth_m: float = 1e-4
) -> tuple[Contour, tuple[Bridge, ...]]:
    """The contour with every concave stretch bridged by a chord (its convex hull's boundary).

    Parameters
    ----------
    contour : Contour
        A densely sampled contour (e.g. from :func:`fair_contour`).
    min_depth_m : float, optional
        Stretches that lie less than this from their chord everywhere are ripples, kept as
        they are (a chord would put a corner in the curve) [m].

    Returns
    -------
    envelope : Contour
        Counter-clockwise; the contour's vertices on the hull, and points along each bridge
        at the contour's median spacing.
    bridges : tuple of Bridge
        The reported bridges, in order of ``s_start_m``.
    """
    p = np.asarray(contour.points_m)
    n = len(p)
    hull = _hull_indices(p)
    if len(hull) < 3:  # pragma: no cover - a Contour encloses an area
        return contour, ()
    # the hull's vertices are in the contour's cyclic order: start at the lowest index
    k = int(np.argmin(hull))
    hull = np.roll(hull, -k)
    s = np.asarray(contour.s_m)
    L = contour.length_m
    h = float(np.median(contour.segment_lengths_m))
    pieces = []
    bridges = []
    for a, b in zip(hull, np.roll(hull, -1), strict=True):
        gap = (b - a) % n
        if gap <= 1:
            pieces.append(p[a : a + 1])
            continue
        pa, pb = p[a], p[b]
        chord = float(np.linalg.norm(pb - pa))
        idx = (a + np.arange(1, gap)) % n
        d = pb - pa
        nrm = np.array([d[1], -d[0]]) / chord  # outward for a CCW hull edge
        depth = float(np.max(-(p[idx] - pa) @ nrm))
        if depth < min_depth_m:  # a ripple, not a dent: keep the curve (no corner)
            pieces.append(p[np.concatenate([[a], idx])])
            continue
        m = max(1, math.ceil(chord / h))
        f = np.arange(m)[:, None] / m
        pieces.append(pa + f * (pb - pa))
        s0 = float(s[a])
        s1 = s0 + float((s[b] - s[a]) % L)
        bridges.append(Bridge(s0, s1, s1 - s0, chord, depth, np.array([pa, pb])))
    env = np.vstack(pieces)
    keep = np.concatenate([[True], np.any(np.diff(env, axis=0) != 0, axis=1)])
    env = env[keep]
    return (
        Contour(env, name=contour.name, source=contour.source, pixel_m=contour.pixel_m),
        tuple(bridges),
    )
