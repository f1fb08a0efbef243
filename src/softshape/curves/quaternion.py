"""Quaternion helpers for Pythagorean-hodograph curves.

Conventions (those of :mod:`softshape._geometry`): a quaternion ``q = w + x i + y j + z k``
is stored scalar first as ``(w, x, y, z)``; ``ij = k``, ``jk = i``, ``ki = j``; ``q*`` is the
conjugate.
Every function takes float64 arrays with batch axes leading (``(..., 4)`` quaternions,
``(..., 3)`` vectors, ``(..., 3, 3)`` matrices) and broadcasts over them.

A spatial PH curve has the hodograph ``r'(t) = A(t) i A*(t)`` for a quaternion polynomial
``A(t)``; for a PH quintic ``A`` is quadratic, ``A(t) = A0 (1-t)^2 + 2 A1 (1-t) t + A2 t^2``, and
the parametric speed is ``|r'(t)| = |A(t)|^2``.

The public functions validate their input and delegate the rotation algebra to
:mod:`softshape._geometry`. The private ``_nb_*`` functions are the PH-specific numba kernels
used by the other modules of :mod:`softshape.curves` (compiled on first use, ``cache=True``);
the generic quaternion kernels are in :mod:`softshape._geometry_nb`.
"""

from __future__ import annotations

import numpy as np

from .. import _geometry
from .._kernel_cache import njit

__all__ = [
    "conjugate",
    "exp_i",
    "from_axis_angle",
    "from_hopf",
    "hodograph_from_coefficients",
    "i_product",
    "matrix_from_quaternion",
    "multiply",
    "norm2",
    "polynomial_from_coefficients",
    "quaternion_from_matrix",
    "rotate",
    "to_hopf",
    "unit_quaternion_to",
]


def _q(q: object) -> np.ndarray:
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise ValueError(f"quaternion array has shape {a.shape}: expected (..., 4)")
    return a


def _v(v: object) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"vector array has shape {a.shape}: expected (..., 3)")
    return a


def multiply(p: object, q: object) -> np.ndarray:
    """Quaternion product ``p q``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions, scalar first; broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    return _geometry.quaternion_multiply(_q(p), _q(q))


def conjugate(q: object) -> np.ndarray:
    """Conjugate ``q* = (w, -x, -y, -z)``, shape (..., 4)."""
    return _geometry.quaternion_conjugate(_q(q))


def norm2(q: object) -> np.ndarray:
    """Squared norm ``|q|^2``, shape (...)."""
    q = _q(q)
    return np.einsum("...i,...i->...", q, q)


def exp_i(angle: object) -> np.ndarray:
    """``exp(i angle) = (cos angle, sin angle, 0, 0)``, shape (..., 4) for angles (...) [rad]."""
    a = np.asarray(angle, dtype=np.float64)
    z = np.zeros_like(a)
    return np.stack([np.cos(a), np.sin(a), z, z], axis=-1)


def from_axis_angle(axis: object, angle: object) -> np.ndarray:
    """Unit quaternion of the rotation by ``angle`` [rad] about ``axis`` (normalised), (..., 4)."""
    axis = _v(axis)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("axis must be a non-zero vector")
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    return np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis / n], axis=-1)


def rotate(q: object, v: object) -> np.ndarray:
    """Vector part of ``q v q*`` for the pure quaternion ``v = (0, v)``.

    For a unit ``q`` this is the rotation of ``v``; for a general ``q`` the result is scaled by
    ``|q|^2`` (so ``rotate(A, (1, 0, 0))`` is the PH hodograph ``A i A*``).

    Parameters
    ----------
    q : array_like, shape (..., 4)
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    q = _q(q)
    v = _v(v)
    w = q[..., :1]
    u = q[..., 1:]
    # q v q* = (w^2 - |u|^2) v + 2 (u.v) u + 2 w (u x v)
    uv = np.sum(u * v, axis=-1, keepdims=True)
    uu = np.sum(u * u, axis=-1, keepdims=True)
    return (w * w - uu) * v + 2.0 * uv * u + 2.0 * w * np.cross(u, v)


def i_product(a: object, b: object) -> np.ndarray:
    """Vector part of ``a i b*`` (a pure quaternion when ``a = b``), shape (..., 3).

    ``i_product(A, A)`` is the PH hodograph ``A i A*``; the symmetric combination
    ``i_product(a, b) + i_product(b, a)`` is the pure quaternion ``a i b* + b i a*`` of the
    control-point formulas.
    """
    a = _q(a)
    b = _q(b)
    p = multiply(multiply(a, np.array([0.0, 1.0, 0.0, 0.0])), conjugate(b))
    return p[..., 1:]


def matrix_from_quaternion(q: object) -> np.ndarray:
    """Rotation matrix ``R`` with ``R v = q v q*`` for a unit quaternion ``q`` (normalised).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = _q(q)
    n = np.sqrt(norm2(q))
    if np.any(n == 0):
        raise ValueError("zero quaternion has no rotation matrix")
    return _geometry.matrix_from_quaternion(q)


def quaternion_from_matrix(R: object) -> np.ndarray:
    """Unit quaternion (``w >= 0``) of a rotation matrix.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Proper rotation matrices.

    Returns
    -------
    ndarray, shape (..., 4)
        ``q`` with ``matrix_from_quaternion(q) == R``.
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"matrix array has shape {R.shape}: expected (..., 3, 3)")
    return _geometry.quaternion_from_matrix(R)


def unit_quaternion_to(d: object) -> np.ndarray:
    """A unit quaternion ``n`` with ``n i n* = d / |d|``.

    Uses ``n = (0, dhat + e_x) / |dhat + e_x|`` (the middle-coefficient formula of the PH
    Hermite interpolants) and ``n = k`` where ``dhat = -e_x``.

    Parameters
    ----------
    d : array_like, shape (..., 3)
        Non-zero vectors.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    d = _v(d)
    nd = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(nd == 0):
        raise ValueError("d must be non-zero")
    v = d / nd + np.array([1.0, 0.0, 0.0])
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    bad = nv[..., 0] <= 1e-12
    n = np.concatenate([np.zeros_like(nv), v / np.where(nv > 1e-12, nv, 1.0)], axis=-1)
    n[bad] = np.array([0.0, 0.0, 0.0, 1.0])
    return n


def polynomial_from_coefficients(coefficients: object, t: object) -> np.ndarray:
    """Quadratic quaternion polynomial ``A(t)`` in Bernstein form.

    Parameters
    ----------
    coefficients : array_like, shape (..., 3, 4)
        ``A0, A1, A2``.
    t : float or array_like, shape (n,)
        Parameter values.

    Returns
    -------
    ndarray, shape (..., 4) for scalar ``t``, else (..., n, 4)
    """
    c = np.asarray(coefficients, dtype=np.float64)
    if c.shape[-2:] != (3, 4):
        raise ValueError(f"coefficients have shape {c.shape}: expected (..., 3, 4)")
    t = np.asarray(t, dtype=np.float64)
    s = 1.0 - t
    B = np.stack([s * s, 2.0 * s * t, t * t], axis=-1)  # t.shape + (3,)
    if t.ndim == 0:
        return np.einsum("k,...kq->...q", B, c)
    return np.einsum("nk,...kq->...nq", B.reshape(-1, 3), c)


def hodograph_from_coefficients(coefficients: object, t: object) -> np.ndarray:
    """PH hodograph ``r'(t) = A(t) i A*(t)``.

    Parameters
    ----------
    coefficients : array_like, shape (..., 3, 4)
    t : float or array_like, shape (n,)

    Returns
    -------
    ndarray, shape (..., 3) for scalar ``t``, else (..., n, 3)
    """
    A = polynomial_from_coefficients(coefficients, t)
    return rotate(A, np.array([1.0, 0.0, 0.0]))


def to_hopf(q: object) -> tuple[np.ndarray, np.ndarray]:
    """Hopf-map form ``q = alpha + k beta``: ``alpha = w + i x``, ``beta = z + i y``.

    Then ``q i q* = (|alpha|^2 - |beta|^2, Re, Im of 2 alpha conj(beta))``.

    Returns
    -------
    alpha, beta : complex ndarray, shape (...)
    """
    q = _q(q)
    return q[..., 0] + 1j * q[..., 1], q[..., 3] + 1j * q[..., 2]


def from_hopf(alpha: object, beta: object) -> np.ndarray:
    """Inverse of :func:`to_hopf`: ``(Re alpha, Im alpha, Im beta, Re beta)``, shape (..., 4)."""
    a = np.asarray(alpha, dtype=np.complex128)
    b = np.asarray(beta, dtype=np.complex128)
    a, b = np.broadcast_arrays(a, b)
    return np.stack([a.real, a.imag, b.imag, b.real], axis=-1)


# --------------------------------------------------------------------------------------------
# numba kernels (scalar helpers for the other modules)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_aib(a, b):  # pragma: no cover - compiled
    """Vector part of a i b* + b i a* for quaternions a, b (arrays of 4)."""
    a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
    b0, b1, b2, b3 = b[0], b[1], b[2], b[3]
    return (
        2.0 * (a0 * b0 + a1 * b1 - a2 * b2 - a3 * b3),
        2.0 * (a0 * b3 + a3 * b0 + a1 * b2 + a2 * b1),
        2.0 * (a1 * b3 + a3 * b1 - a0 * b2 - a2 * b0),
    )


@njit(cache=True)
def _nb_control_points(p0, A, cp):  # pragma: no cover - compiled
    """Control points (Eq. 36) from start point p0 (3,) and coefficients A (3, 4) into cp (6, 3)."""
    a0 = A[0]
    a1 = A[1]
    a2 = A[2]
    x00, y00, z00 = _nb_aib(a0, a0)
    x01, y01, z01 = _nb_aib(a0, a1)
    x02, y02, z02 = _nb_aib(a0, a2)
    x11, y11, z11 = _nb_aib(a1, a1)
    x12, y12, z12 = _nb_aib(a1, a2)
    x22, y22, z22 = _nb_aib(a2, a2)
    cp[0, 0] = p0[0]
    cp[0, 1] = p0[1]
    cp[0, 2] = p0[2]
    # (a i a* = half of the symmetric product)
    cp[1, 0] = cp[0, 0] + 0.1 * x00
    cp[1, 1] = cp[0, 1] + 0.1 * y00
    cp[1, 2] = cp[0, 2] + 0.1 * z00
    cp[2, 0] = cp[1, 0] + 0.1 * x01
    cp[2, 1] = cp[1, 1] + 0.1 * y01
    cp[2, 2] = cp[1, 2] + 0.1 * z01
    cp[3, 0] = cp[2, 0] + (x02 + 2.0 * x11) / 30.0
    cp[3, 1] = cp[2, 1] + (y02 + 2.0 * y11) / 30.0
    cp[3, 2] = cp[2, 2] + (z02 + 2.0 * z11) / 30.0
    cp[4, 0] = cp[3, 0] + 0.1 * x12
    cp[4, 1] = cp[3, 1] + 0.1 * y12
    cp[4, 2] = cp[3, 2] + 0.1 * z12
    cp[5, 0] = cp[4, 0] + 0.1 * x22
    cp[5, 1] = cp[4, 1] + 0.1 * y22
    cp[5, 2] = cp[4, 2] + 0.1 * z22


@njit(cache=True)
def _nb_arc_bezier(A, sb):  # pragma: no cover - compiled
    """Bernstein coefficients (6,) of the arc-length function s(t) from coefficients A (3, 4)."""
    a0 = A[0]
    a1 = A[1]
    a2 = A[2]
    s0 = a0[0] * a0[0] + a0[1] * a0[1] + a0[2] * a0[2] + a0[3] * a0[3]
    s1 = a0[0] * a1[0] + a0[1] * a1[1] + a0[2] * a1[2] + a0[3] * a1[3]
    s2 = (
        2.0 * (a0[0] * a2[0] + a0[1] * a2[1] + a0[2] * a2[2] + a0[3] * a2[3])
        + 4.0 * (a1[0] * a1[0] + a1[1] * a1[1] + a1[2] * a1[2] + a1[3] * a1[3])
    ) / 6.0
    s3 = a1[0] * a2[0] + a1[1] * a2[1] + a1[2] * a2[2] + a1[3] * a2[3]
    s4 = a2[0] * a2[0] + a2[1] * a2[1] + a2[2] * a2[2] + a2[3] * a2[3]
    sb[0] = 0.0
    sb[1] = s0 / 5.0
    sb[2] = sb[1] + s1 / 5.0
    sb[3] = sb[2] + s2 / 5.0
    sb[4] = sb[3] + s3 / 5.0
    sb[5] = sb[4] + s4 / 5.0
