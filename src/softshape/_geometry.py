"""Rotations, quaternions, frames and polylines: the one geometry home of softshape.

Conventions used everywhere in the package:

* arrays are float64 with batch axes leading: a vector is ``(..., 3)``, a rotation matrix or
  frame ``(..., 3, 3)``, a quaternion ``(..., 4)``;
* a frame is a rotation matrix whose **columns** are the material directors ``d1, d2, d3``
  in world coordinates (``d3`` is the tangent of a rod or curve);
* quaternions are scalar first, ``(w, x, y, z)``; functions that return one give the unit
  quaternion with ``w >= 0``;
* SO(3) exponential and logarithm use rotation vectors (axis times angle [rad]).

Rotations at numpy level go through :class:`scipy.spatial.transform.Rotation`; the numba
kernels use the scalar twins in :mod:`softshape._geometry_nb`. The functions here do not
validate their input beyond shapes: public entry points validate once.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

__all__ = [
    "matrix_from_quaternion",
    "polyline_arc_lengths",
    "quaternion_conjugate",
    "quaternion_from_matrix",
    "quaternion_multiply",
    "quaternion_tangents",
    "resample_at",
    "resample_uniform",
    "rotation_exp",
    "rotation_log",
    "skew",
    "smallest_rotations",
    "transport_frames",
]


@cache
def _rotation() -> Any:
    """``scipy.spatial.transform.Rotation``, imported on first use (a slow import)."""
    from scipy.spatial.transform import Rotation

    return Rotation


# ------------------------------------------------------------------------------------------
# quaternions
# ------------------------------------------------------------------------------------------
def quaternion_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p q`` of quaternions.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions ``(w, x, y, z)``; broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate ``(w, -x, -y, -z)`` of quaternions ``(..., 4)``."""
    q = np.array(q, dtype=np.float64)
    q[..., 1:] *= -1.0
    return q


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions (normalised first).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions ``(w, x, y, z)``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` with ``R v = q v q*``.
    """
    q = np.asarray(q, dtype=np.float64)
    batch = q.shape[:-1]
    R = _rotation().from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix()
    return R.reshape(*batch, 3, 3)


def quaternion_tangents(q: np.ndarray) -> np.ndarray:
    """Third columns of the rotation matrices of quaternions, the rod solver's way.

    Parameters
    ----------
    q : ndarray, shape (..., 4)
        Non-zero quaternions ``(w, x, y, z)`` (normalised by the formula, not first).

    Returns
    -------
    ndarray, shape (..., 3)
        ``R e3`` with the arithmetic of ``_geometry_nb.matrix_from_quaternion`` operation for
        operation, so the same floats as the solver's frames (unlike
        :func:`matrix_from_quaternion`, which normalises first).
    """
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    t = np.empty((*q.shape[:-1], 3))
    t[..., 0] = 2.0 * (x * z + w * y) * iq
    t[..., 1] = 2.0 * (y * z - w * x) * iq
    t[..., 2] = (w * w - x * x - y * y + z * z) * iq
    return t


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (``w >= 0``) of rotation matrices.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (a slightly non-orthogonal input gives the nearest rotation's
        quaternion).

    Returns
    -------
    ndarray, shape (..., 4)
        ``(w, x, y, z)`` with ``matrix_from_quaternion(q) == R``.
    """
    R = np.asarray(R, dtype=np.float64)
    batch = R.shape[:-2]
    q = _rotation().from_matrix(R.reshape(-1, 3, 3)).as_quat(scalar_first=True, canonical=True)
    return q.reshape(*batch, 4)


# ------------------------------------------------------------------------------------------
# SO(3)
# ------------------------------------------------------------------------------------------
def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices: ``skew(v) @ w == cross(v, w)``.

    Parameters
    ----------
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    v = np.asarray(v, dtype=np.float64)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return np.stack(
        [np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], -2
    )


def rotation_exp(rotvec: np.ndarray) -> np.ndarray:
    """SO(3) exponential: rotation matrices of rotation vectors (axis times angle [rad]).

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w = np.asarray(rotvec, dtype=np.float64)
    batch = w.shape[:-1]
    return _rotation().from_rotvec(w.reshape(-1, 3)).as_matrix().reshape(*batch, 3, 3)


def rotation_log(R: np.ndarray) -> np.ndarray:
    """SO(3) logarithm: rotation vectors (angle in [0, pi]) of rotation matrices.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    R = np.asarray(R, dtype=np.float64)
    batch = R.shape[:-2]
    return _rotation().from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(*batch, 3)


def smallest_rotations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotations taking unit vectors ``a`` to unit vectors ``b`` (Rodrigues).

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Unit vectors; broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R @ a == b``, turning about ``a x b``: the transport of an untwisted frame along a
        circular arc. For antiparallel pairs (undefined axis) a half turn about an axis
        perpendicular to ``a``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    if a.size == 3:  # one pair (the models' hot path): scalar arithmetic, no array overhead
        return _smallest_rotation_one(a.reshape(3), b.reshape(3)).reshape(*a.shape[:-1], 3, 3)
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    # R = c I + [v]x + v v^T / (1 + c) with v = a x b, c = a . b (unit vectors)
    vx, vy, vz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    c = ax * bx + ay * by + az * bz
    anti = c < -1.0 + 1e-12
    f = 1.0 / np.where(anti, 1.0, 1.0 + c)
    R = np.empty((*c.shape, 3, 3))
    R[..., 0, 0] = c + f * vx * vx
    R[..., 0, 1] = f * vx * vy - vz
    R[..., 0, 2] = f * vx * vz + vy
    R[..., 1, 0] = f * vx * vy + vz
    R[..., 1, 1] = c + f * vy * vy
    R[..., 1, 2] = f * vy * vz - vx
    R[..., 2, 0] = f * vx * vz - vy
    R[..., 2, 1] = f * vy * vz + vx
    R[..., 2, 2] = c + f * vz * vz
    if np.any(anti):
        aa = a[anti]
        helper = np.eye(3)[np.argmin(np.abs(aa), axis=-1)]
        axis = np.cross(aa, helper)
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        R[anti] = 2.0 * axis[:, :, None] * axis[:, None, :] - np.eye(3)
    return R


def _smallest_rotation_one(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    c = ax * bx + ay * by + az * bz
    if c < -1.0 + 1e-12:  # antiparallel: half turn about an axis perpendicular to a
        axis = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx, vy, vz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    f = 1.0 / (1.0 + c)
    return np.array(
        [
            [c + f * vx * vx, f * vx * vy - vz, f * vx * vz + vy],
            [f * vx * vy + vz, c + f * vy * vy, f * vy * vz - vx],
            [f * vx * vz - vy, f * vy * vz + vx, c + f * vz * vz],
        ]
    )


def transport_frames(frame: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """A frame carried to new tangents by the smallest rotation from its ``d3``.

    Parameters
    ----------
    frame : array_like, shape (..., 3, 3)
        Frames (columns ``d1 d2 d3``).
    tangents : array_like, shape (..., 3)
        Unit tangents; broadcast against ``frame[..., :, 2]``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``smallest_rotations(d3, t) @ frame``: exact along a circular arc, where the untwisted
        material frame turns about the binormal.
    """
    frame = np.asarray(frame, dtype=np.float64)
    return smallest_rotations(frame[..., :, 2], tangents) @ frame


# ------------------------------------------------------------------------------------------
# polylines
# ------------------------------------------------------------------------------------------
def polyline_arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length along polylines, starting at 0.

    Parameters
    ----------
    points : array_like, shape (..., N, d)

    Returns
    -------
    ndarray, shape (..., N)
    """
    p = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(p, axis=-2), axis=-1)
    c = np.zeros(p.shape[:-1])
    np.cumsum(seg, axis=-1, out=c[..., 1:])
    return c


def resample_at(points: np.ndarray, s: np.ndarray, *, arc_lengths: np.ndarray | None = None):
    """Points of a polyline at given arc lengths (linear interpolation, clamped at the ends).

    Parameters
    ----------
    points : array_like, shape (N, d)
        Ordered points, ``N >= 2``.
    s : array_like, shape (M,)
        Arc lengths along the polyline (same unit as the points).
    arc_lengths : array_like, shape (N,), optional
        The polyline's own arc lengths (default: its chord lengths,
        :func:`polyline_arc_lengths`); pass scaled ones to stretch the parameterisation.

    Returns
    -------
    ndarray, shape (M, d)
    """
    p = np.asarray(points, dtype=np.float64)
    c = polyline_arc_lengths(p) if arc_lengths is None else np.asarray(arc_lengths, float)
    s = np.asarray(s, dtype=np.float64)
    return np.stack([np.interp(s, c, p[:, j]) for j in range(p.shape[1])], axis=-1)


def resample_uniform(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` points uniform in arc length along a polyline (first and last points kept).

    Parameters
    ----------
    points : array_like, shape (N, d)
        Ordered points, ``N >= 2``; repeated points are allowed.
    n : int
        Number of output points, ``>= 2``.

    Returns
    -------
    ndarray, shape (n, d)
        The resampled points (a copy of the input if it already has ``n`` points uniformly
        spaced to 0.1 %); all NaN if the input has a non-finite value or zero length.
    """
    p = np.asarray(points, dtype=np.float64)
    if not np.all(np.isfinite(p)):
        return np.full((n, p.shape[1]), np.nan)
    c = polyline_arc_lengths(p)
    total = float(c[-1])
    if not total > 0.0:
        return np.full((n, p.shape[1]), np.nan)
    seg = np.diff(c)
    if p.shape[0] == n and np.all(np.abs(seg - total / (n - 1)) <= 1e-3 * total / (n - 1)):
        return p.copy()
    keep = np.concatenate([[True], seg > 0.0])  # repeated points: one knot each
    return resample_at(p[keep], np.linspace(0.0, total, n), arc_lengths=c[keep])
