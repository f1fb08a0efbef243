"""Scalar numba twins of :mod:`softshape._geometry` for use inside compiled kernels.

Same conventions: quaternions scalar first ``(w, x, y, z)``, frames are rotation matrices whose
columns are ``d1, d2, d3``. The products take and return scalars (tuples of 4 or 3 floats), so
each compiles once for float64 and inlines into its caller; the matrix kernels write into a
caller-provided ``(3, 3)`` array. They are compiled on first use (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np

from ._kernel_cache import njit

__all__ = [
    "matrix_from_quaternion",
    "matrix_from_quaternion_derivative",
    "pure_qmul",
    "qmul",
    "qmul_conj",
    "qmul_into",
    "qmul_pure",
    "quaternion_exp",
    "quaternion_from_matrix",
    "rotation_vector_of_change",
    "smallest_rotation",
]


@njit(cache=True)
def qmul(aw, ax, ay, az, bw, bx, by, bz):  # pragma: no cover - compiled
    """Hamilton product ``a b`` -> ``(w, x, y, z)``."""
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@njit(cache=True)
def qmul_conj(aw, ax, ay, az, bw, bx, by, bz):  # pragma: no cover - compiled
    """``a conj(b)`` -> ``(w, x, y, z)``; for unit ``b`` and a change ``a`` of ``b``,
    ``2 vec(a conj(b))`` is the world-frame rotation vector of the change."""
    return (
        aw * bw + ax * bx + ay * by + az * bz,
        -aw * bx + ax * bw - ay * bz + az * by,
        -aw * by + ax * bz + ay * bw - az * bx,
        -aw * bz - ax * by + ay * bx + az * bw,
    )


@njit(cache=True)
def qmul_pure(w, x, y, z, u0, u1, u2):  # pragma: no cover - compiled
    """``q (0, u)`` -> ``(w, x, y, z)`` (``q' = q (0, u) / 2`` for body-frame rates ``u``)."""
    return (
        -x * u0 - y * u1 - z * u2,
        w * u0 + y * u2 - z * u1,
        w * u1 + z * u0 - x * u2,
        w * u2 + x * u1 - y * u0,
    )


@njit(cache=True)
def pure_qmul(u0, u1, u2, w, x, y, z):  # pragma: no cover - compiled
    """``(0, u) q`` -> ``(w, x, y, z)`` (``dq = (0, dtheta) q / 2`` for a world rotation)."""
    return (
        -u0 * x - u1 * y - u2 * z,
        u0 * w + u1 * z - u2 * y,
        -u0 * z + u1 * w + u2 * x,
        u0 * y - u1 * x + u2 * w,
    )


@njit(cache=True)
def quaternion_exp(t0, t1, t2):  # pragma: no cover - compiled
    """Unit quaternion ``(w, x, y, z)`` of the rotation vector ``t`` [rad] (axis times angle)."""
    a = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if a < 1e-12:  # first order, normalised
        n = math.sqrt(1.0 + 0.25 * a * a)
        return 1.0 / n, 0.5 * t0 / n, 0.5 * t1 / n, 0.5 * t2 / n
    s = math.sin(0.5 * a) / a
    return math.cos(0.5 * a), s * t0, s * t1, s * t2


@njit(cache=True)
def qmul_into(a, b, out):  # pragma: no cover - compiled
    """``out = a b`` for arrays of 4 (``out`` must not alias ``a`` or ``b``)."""
    out[0], out[1], out[2], out[3] = qmul(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])


@njit(cache=True, error_model="numpy")
def matrix_from_quaternion(w, x, y, z, R):  # pragma: no cover - compiled
    """Rotation matrix of ``q / |q|`` into ``R`` (3, 3).

    Homogeneous form: a rotation for any non-zero ``q``, so Runge-Kutta stages whose
    quaternion is not of unit norm still give exact rotations.
    """
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    R[0, 0] = (w * w + x * x - y * y - z * z) * iq
    R[0, 1] = 2.0 * (x * y - w * z) * iq
    R[0, 2] = 2.0 * (x * z + w * y) * iq
    R[1, 0] = 2.0 * (x * y + w * z) * iq
    R[1, 1] = (w * w - x * x + y * y - z * z) * iq
    R[1, 2] = 2.0 * (y * z - w * x) * iq
    R[2, 0] = 2.0 * (x * z - w * y) * iq
    R[2, 1] = 2.0 * (y * z + w * x) * iq
    R[2, 2] = (w * w - x * x - y * y + z * z) * iq


@njit(cache=True, error_model="numpy")
def matrix_from_quaternion_derivative(w, x, y, z, a, b, c, d, R, dR):  # pragma: no cover
    """Derivative of :func:`matrix_from_quaternion` at ``q`` along ``(a, b, c, d)`` into ``dR``.

    ``R`` must hold ``matrix_from_quaternion(q)``.
    """
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    g = 2.0 * (w * a + x * b + y * c + z * d)
    dR[0, 0] = (2.0 * (w * a + x * b - y * c - z * d) - g * R[0, 0]) * iq
    dR[0, 1] = (2.0 * (b * y + x * c - a * z - w * d) - g * R[0, 1]) * iq
    dR[0, 2] = (2.0 * (b * z + x * d + a * y + w * c) - g * R[0, 2]) * iq
    dR[1, 0] = (2.0 * (b * y + x * c + a * z + w * d) - g * R[1, 0]) * iq
    dR[1, 1] = (2.0 * (w * a - x * b + y * c - z * d) - g * R[1, 1]) * iq
    dR[1, 2] = (2.0 * (c * z + y * d - a * x - w * b) - g * R[1, 2]) * iq
    dR[2, 0] = (2.0 * (b * z + x * d - a * y - w * c) - g * R[2, 0]) * iq
    dR[2, 1] = (2.0 * (c * z + y * d + a * x + w * b) - g * R[2, 1]) * iq
    dR[2, 2] = (2.0 * (w * a - x * b - y * c + z * d) - g * R[2, 2]) * iq


@njit(cache=True)
def quaternion_from_matrix(R):  # pragma: no cover - compiled
    """Unit quaternion (``w >= 0``) of the rotation matrix ``R`` (3, 3) (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = math.sqrt(1.0 + tr) * 2.0
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q *= -1.0
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q /= n
    return q


@njit(cache=True)
def rotation_vector_of_change(q, a, b, c, d):  # pragma: no cover - compiled
    """World rotation vector ``2 vec(dq conj(q))`` of a change ``dq = (a, b, c, d)`` of ``q``."""
    _, ox, oy, oz = qmul_conj(a, b, c, d, q[0], q[1], q[2], q[3])
    return 2.0 * ox, 2.0 * oy, 2.0 * oz


@njit(cache=True)
def smallest_rotation(a, b, R):  # pragma: no cover - compiled
    """``R @ a == b`` turning about ``a x b`` (``softshape._geometry.smallest_rotations``)."""
    c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if c < -1.0 + 1e-12:  # antiparallel: half turn about an axis perpendicular to a
        k = 0
        for d in range(1, 3):
            if abs(a[d]) < abs(a[k]):
                k = d
        e = np.zeros(3)
        e[k] = 1.0
        x0 = a[1] * e[2] - a[2] * e[1]
        x1 = a[2] * e[0] - a[0] * e[2]
        x2 = a[0] * e[1] - a[1] * e[0]
        nx = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        x = (x0 / nx, x1 / nx, x2 / nx)
        for i in range(3):
            for j in range(3):
                R[i, j] = 2.0 * x[i] * x[j] - (1.0 if i == j else 0.0)
        return
    vx = a[1] * b[2] - a[2] * b[1]
    vy = a[2] * b[0] - a[0] * b[2]
    vz = a[0] * b[1] - a[1] * b[0]
    f = 1.0 / (1.0 + c)
    R[0, 0] = c + f * vx * vx
    R[0, 1] = f * vx * vy - vz
    R[0, 2] = f * vx * vz + vy
    R[1, 0] = f * vx * vy + vz
    R[1, 1] = c + f * vy * vy
    R[1, 2] = f * vy * vz - vx
    R[2, 0] = f * vx * vz - vy
    R[2, 1] = f * vy * vz + vx
    R[2, 2] = c + f * vz * vz
