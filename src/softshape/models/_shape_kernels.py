"""Compiled kernels of the closed-form shapes: circular-arc section end poses and the stations
of a PH-EB shape (the numpy formulas they implement are in :mod:`softshape.models.arcs` and
:func:`softshape.models.forward.curve_shape`'s docstring; the tests compare them)."""

from __future__ import annotations

import math

import numpy as np

from .._geometry_nb import smallest_rotation
from .._kernel_cache import njit

__all__ = ["arc_end_poses_nb", "curve_stations_nb"]


@njit(cache=True)
def arc_end_poses_nb(u, lengths, p0, R0, pos, rots):  # pragma: no cover - compiled
    """Section end poses of robots made of circular arcs, in place.

    ``u`` (m, n, 3) material curvatures [1/m], ``lengths`` (n,) [m], clamp ``p0`` (3,) and
    ``R0`` (3, 3); writes ``pos`` (m, n + 1, 3) and ``rots`` (m, n + 1, 3, 3). A section turns by
    ``exp(s [u]x) = I + a [u]x + b [u]x^2`` and advances by
    ``(s I + b [u]x + c [u]x^2) e3`` with ``a = sin(ws)/w``, ``b = (1 - cos ws)/w^2``,
    ``c = (s - sin(ws)/w)/w^2`` (series for ``ws < 1e-3``).
    """
    m, n = u.shape[0], u.shape[1]
    E = np.empty((3, 3))
    K = np.empty((3, 3))
    K2 = np.empty((3, 3))
    d = np.empty(3)
    for i in range(m):
        for r in range(3):
            pos[i, 0, r] = p0[r]
            for c in range(3):
                rots[i, 0, r, c] = R0[r, c]
        for k in range(n):
            ux, uy, uz = u[i, k, 0], u[i, k, 1], u[i, k, 2]
            s = lengths[k]
            w = math.sqrt(ux * ux + uy * uy + uz * uz)
            ws = w * s
            x2 = ws * ws
            if abs(ws) < 1e-3:
                ca = s * (1 - x2 / 6 + x2 * x2 / 120)
                cb = s * s * (0.5 - x2 / 24 + x2 * x2 / 720)
                cc = s**3 * (1 / 6 - x2 / 120 + x2 * x2 / 5040)
            else:
                sw = math.sin(ws)
                ca = sw / w
                cb = (1 - math.cos(ws)) / w**2
                cc = (s - sw / w) / w**2
            K[0, 0], K[0, 1], K[0, 2] = 0.0, -uz, uy
            K[1, 0], K[1, 1], K[1, 2] = uz, 0.0, -ux
            K[2, 0], K[2, 1], K[2, 2] = -uy, ux, 0.0
            for r in range(3):
                for c in range(3):
                    K2[r, c] = K[r, 0] * K[0, c] + K[r, 1] * K[1, c] + K[r, 2] * K[2, c]
                    E[r, c] = (1.0 if r == c else 0.0) + ca * K[r, c] + cb * K2[r, c]
            for r in range(3):
                d[r] = (s if r == 2 else 0.0) + cb * K[r, 2] + cc * K2[r, 2]
            for r in range(3):
                acc = pos[i, k, r]
                for c in range(3):
                    acc += rots[i, k, r, c] * d[c]
                pos[i, k + 1, r] = acc
                for c in range(3):
                    rots[i, k + 1, r, c] = (
                        rots[i, k, r, 0] * E[0, c]
                        + rots[i, k, r, 1] * E[1, c]
                        + rots[i, k, r, 2] * E[2, c]
                    )


@njit(cache=True)
def curve_stations_nb(cps, arcs, breaks, R0, B5, B4, B3, s, p, R, u):  # pragma: no cover
    """Stations of a PH spline's shape, in place.

    ``cps`` (n, 6, 3) control points [m], ``arcs`` (n, 6) arc-length coefficients [m],
    ``breaks`` (n + 1,) [m], base frame ``R0`` (3, 3), Bernstein matrices of degree 5, 4, 3 at
    the ``T`` station parameters (``B5`` (T, 6), ``B4`` (T, 5), ``B3`` (T, 4)). Writes, for
    station ``k T + j``: arc length ``s``, position ``p``, frame ``R`` (the frame at the
    section's start turned by the smallest rotation from its d3 to the local tangent; a section
    starts from the previous section's last frame) and material curvature
    ``u = R^T (r' x r'') / |r'|^3``.
    """
    n, T = cps.shape[0], B5.shape[0]
    frame = np.empty((3, 3))
    turn = np.empty((3, 3))
    start = np.empty(3)
    tan = np.empty(3)
    r1 = np.empty(3)
    r2 = np.empty(3)
    for r in range(3):
        for c in range(3):
            frame[r, c] = R0[r, c]
    for k in range(n):
        for r in range(3):
            start[r] = frame[r, 2]
        for j in range(T):
            q = k * T + j
            acc = breaks[k]
            for i in range(6):
                acc += B5[j, i] * arcs[k, i]
            s[q] = acc
            for d in range(3):
                r1[d] = 0.0
                r2[d] = 0.0
                acc = 0.0
                for i in range(6):
                    acc += B5[j, i] * cps[k, i, d]
                p[q, d] = acc
                for i in range(5):
                    r1[d] += B4[j, i] * (5.0 * (cps[k, i + 1, d] - cps[k, i, d]))
                for i in range(4):
                    d2 = 5.0 * (cps[k, i + 2, d] - cps[k, i + 1, d]) - 5.0 * (
                        cps[k, i + 1, d] - cps[k, i, d]
                    )
                    r2[d] += B3[j, i] * (4.0 * d2)
            sig = math.sqrt(r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2])
            for d in range(3):
                tan[d] = r1[d] / sig
            smallest_rotation(start, tan, turn)
            for r in range(3):
                for c in range(3):
                    R[q, r, c] = (
                        turn[r, 0] * frame[0, c]
                        + turn[r, 1] * frame[1, c]
                        + turn[r, 2] * frame[2, c]
                    )
            s3 = sig**3
            kx = (r1[1] * r2[2] - r1[2] * r2[1]) / s3
            ky = (r1[2] * r2[0] - r1[0] * r2[2]) / s3
            kz = (r1[0] * r2[1] - r1[1] * r2[0]) / s3
            for c in range(3):
                u[q, c] = R[q, 0, c] * kx + R[q, 1, c] * ky + R[q, 2, c] * kz
        last = k * T + T - 1
        for r in range(3):
            for c in range(3):
                frame[r, c] = R[last, r, c]
