"""The free angles of a G1 PH quintic of prescribed arc length.

G1 Hermite data (end points ``p0, p1``, unit end tangents ``t0, t1``) and an arc length ``L``
leave a two-parameter family of spatial PH quintics, parametrised by the free angles
``(psi0, psi2)`` (``psi1 = 0``) in a canonical frame whose roll is fixed (``docs/curves.md``,
"The canonical frame and the free angles"). This module builds the family member for given
angles and chooses the angles:

- planar data: the four planar members ``psi0, psi2 in {pi/2, 3 pi/2}``
  (:data:`PLANAR_CANDIDATES`), the lowest bending energy wins;
- spatial data: the global minimum of the bending energy ``E(psi0, psi2) = int kappa^2 ds`` on
  the torus, with a tie-break ``E (1 + TIE d)`` towards the best planar member (``d`` a periodic
  squared angle distance, ``docs/curves.md``), by a coarse grid (16 x 16, 16-point
  Gauss-Legendre energies) followed by finite-difference Newton polishing, with accurate
  energies, of the best grid minima and the planar member.

Energies are ``int kappa^2 ds = int_0^1 4 |alpha beta' - alpha' beta|^2 / sigma^3 dt`` in the
Hopf form ``A = alpha + k beta`` (``kappa = 2 |alpha beta' - alpha' beta| / sigma^2``). The
integrand is a rational function whose poles (the complex roots of ``sigma``) come close to
``[0, 1]`` for near-cuspidal members, so the accurate energy accepts the 32-point rule only
when it agrees with the 24-point rule to 1e-10 and otherwise integrates adaptively.

The numba kernels are in :mod:`softshape.curves._angle_kernels`; :func:`family_coefficients`
evaluates members in numpy, vectorised over the angles.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float
from ._angle_kernels import _nb_canonical, _nb_family_energy, _nb_prep
from ._angle_search_kernels import GRID, STARTS, _nb_minimise
from .quaternion import exp_i, i_product, multiply, unit_quaternion_to

__all__ = [
    "PLANAR_CANDIDATES",
    "canonical_frame",
    "family_coefficients",
    "family_energy",
    "optimal_angles",
    "planar_candidates",
]

#: The planar members of the family: ``(psi0, psi2)`` pairs [rad], in the order of the notes.
PLANAR_CANDIDATES = np.array(
    [
        [0.5 * np.pi, 0.5 * np.pi],
        [0.5 * np.pi, 1.5 * np.pi],
        [1.5 * np.pi, 0.5 * np.pi],
        [1.5 * np.pi, 1.5 * np.pi],
    ]
)
PLANAR_CANDIDATES.setflags(write=False)


# --------------------------------------------------------------------------------------------
# family members in numpy (vectorised over angles)
# --------------------------------------------------------------------------------------------


def _np_half(t: np.ndarray) -> tuple[float, float, float, float]:
    th = math.atan2(math.hypot(t[1], t[2]), t[0])
    ph = math.atan2(t[2], t[1])
    return math.cos(th / 2), math.sin(th / 2), math.cos(ph), math.sin(ph)


def _np_family_coefficients(
    tc: np.ndarray, tf: np.ndarray, lam: float, psi0: np.ndarray, psi2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Canonical coefficients (..., 3, 4) and rho (...) for angle arrays."""
    psi0 = np.asarray(psi0, dtype=np.float64)
    psi2 = np.asarray(psi2, dtype=np.float64)
    psi0, psi2 = np.broadcast_arrays(psi0, psi2)
    cc, sc, cpc, spc = _np_half(tc)
    cf, sf, cpf, spf = _np_half(tf)
    phc = math.atan2(spc, cpc)
    phf = math.atan2(spf, cpf)
    dpsi = psi2 - psi0
    c0 = 36.0 * (lam - 1.0) * (lam + 1.0)
    c1 = (
        6.0 * (lam - 1.0) * cc * cf * np.cos(phf - phc + dpsi)
        + 6.0 * (lam + 1.0) * sc * sf * np.cos(dpsi)
        - 18.0 * (lam - 1.0)
        - 18.0 * (sc * sc + sf * sf)
    )
    c2 = 0.5 * float(np.sum((tc - tf) ** 2))
    rho = 2.0 * c0 / (-c1 + np.sqrt(np.maximum(c1 * c1 - 4.0 * c2 * c0, 0.0)))
    mu = np.sqrt(rho)[..., None]
    ahc = np.array([cc * cpc, cc * spc, 0.0, sc])
    ahf = np.array([cf * cpf, cf * spf, 0.0, sf])
    A0 = mu * multiply(ahc, exp_i(psi0))
    A2 = mu * multiply(ahf, exp_i(psi2))
    tcr = np.array([cc * cc - sc * sc, 2 * cc * sc * cpc, 2 * cc * sc * spc])
    tfr = np.array([cf * cf - sf * sf, 2 * cf * sf * cpf, 2 * cf * sf * spf])
    d = (
        np.array([120.0, 0.0, 0.0])
        - 15.0 * rho[..., None] * (tcr + tfr)
        + 5.0 * (i_product(A0, A2) + i_product(A2, A0))
    )
    nd = np.linalg.norm(d, axis=-1, keepdims=True)
    n = unit_quaternion_to(np.where(nd > 0, d, 1.0))
    A1 = -0.75 * (A0 + A2) + 0.25 * np.sqrt(nd) * n
    return np.stack([A0, A1, A2], axis=-2), rho


# --------------------------------------------------------------------------------------------
# public helpers
# --------------------------------------------------------------------------------------------


def _pose(p0, t0, p1, t1, length, normal):
    p0 = as_array(p0, "p0", shape=(3,), unit="m")
    p1 = as_array(p1, "p1", shape=(3,), unit="m")
    t0 = as_array(t0, "t0", shape=(3,))
    t1 = as_array(t1, "t1", shape=(3,))
    for name, t in (("t0", t0), ("t1", t1)):
        if not np.linalg.norm(t) > 0:
            raise SoftshapeError(f"{name} = {t.tolist()}: expected a non-zero direction vector")
    t0 = t0 / np.linalg.norm(t0)
    t1 = t1 / np.linalg.norm(t1)
    L = as_finite_float(length, "length", unit="m", positive=True)
    nref = np.zeros(3) if normal is None else as_array(normal, "normal", shape=(3,))
    R = np.empty((3, 3))
    D, rule = _nb_canonical(p0, t0, p1, t1, nref, R)
    if rule == -1:
        raise SoftshapeError(f"p0 = p1 = {p0.tolist()} m: the end points must differ")
    if rule == -2:
        raise SoftshapeError(f"normal = {nref.tolist()}: must not be parallel to the chord p1 - p0")
    lam = L / D
    if not lam > 1.0:
        raise SoftshapeError(
            f"length = {L} m must exceed the chord |p1 - p0| = {D} m for the family of free "
            "angles (length == chord admits only the straight segment)"
        )
    return R, D, lam, R @ t0, R @ t1


def canonical_frame(
    p0: object, t0: object, p1: object, t1: object, *, normal: object = None
) -> tuple[np.ndarray, float]:
    """The canonical frame of G1 data (fixed roll, ``docs/curves.md``).

    Parameters
    ----------
    p0, p1 : array_like, shape (3,)
        End points [m].
    t0, t1 : array_like, shape (3,)
        End tangents (normalised here).
    normal : array_like, shape (3,), optional
        Roll reference: ``e3`` is the unit component of ``normal`` orthogonal to the chord.
        Default: ``e3 = unit(e1 x t0)`` (``t1`` if ``t0`` is along the chord, a fixed coordinate
        axis if both are).

    Returns
    -------
    R : ndarray, shape (3, 3)
        Rows ``e1, e2, e3``; canonical coordinates are ``R (x - p0) / D``.
    D : float
        Chord length ``|p1 - p0|`` [m].
    """
    p0 = as_array(p0, "p0", shape=(3,), unit="m")
    p1 = as_array(p1, "p1", shape=(3,), unit="m")
    t0 = as_array(t0, "t0", shape=(3,))
    t1 = as_array(t1, "t1", shape=(3,))
    n0, n1 = np.linalg.norm(t0), np.linalg.norm(t1)
    if not (n0 > 0 and n1 > 0):
        raise SoftshapeError("t0 and t1 must be non-zero direction vectors")
    nref = np.zeros(3) if normal is None else as_array(normal, "normal", shape=(3,))
    R = np.empty((3, 3))
    D, rule = _nb_canonical(p0, t0 / n0, p1, t1 / n1, nref, R)
    if rule == -1:
        raise SoftshapeError(f"p0 = p1 = {p0.tolist()} m: the end points must differ")
    if rule == -2:
        raise SoftshapeError(f"normal = {nref.tolist()}: must not be parallel to p1 - p0")
    return R, float(D)


def family_coefficients(
    p0: object,
    t0: object,
    p1: object,
    t1: object,
    length: object,
    psi0: object,
    psi2: object,
    *,
    normal: object = None,
) -> np.ndarray:
    """Canonical-frame coefficients ``A0, A1, A2`` of family members (numpy path).

    Parameters
    ----------
    p0, t0, p1, t1, length, normal
        G1 data as in :meth:`PHQuintic.g1` (``length > |p1 - p0|``).
    psi0, psi2 : array_like
        Free angles [rad], broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 3, 4)
        Coefficients in canonical units (chord ``(1, 0, 0)``); world coefficients are
        ``sqrt(D) Q A`` with ``Q`` the quaternion of ``R.T``.
    """
    _R, _D, lam, tc, tf = _pose(p0, t0, p1, t1, length, normal)
    A, _ = _np_family_coefficients(tc, tf, lam, psi0, psi2)
    return A


def family_energy(
    p0: object,
    t0: object,
    p1: object,
    t1: object,
    length: object,
    psi0: object,
    psi2: object,
    *,
    normal: object = None,
) -> np.ndarray:
    """Bending energy ``int kappa^2 ds`` [1/m] of family members (the landscape on the torus).

    Parameters
    ----------
    p0, t0, p1, t1, length, normal
        G1 data as in :meth:`PHQuintic.g1`.
    psi0, psi2 : array_like
        Free angles [rad], broadcast against each other.

    Returns
    -------
    ndarray
        Energies with the broadcast shape of the angles.
    """
    _R, D, lam, tc, tf = _pose(p0, t0, p1, t1, length, normal)
    psi0, psi2 = np.broadcast_arrays(
        np.asarray(psi0, dtype=np.float64), np.asarray(psi2, dtype=np.float64)
    )
    td = np.empty(16)
    _nb_prep(tc, tf, lam, td)
    A = np.empty((3, 4))
    P = np.empty(6, np.complex128)
    out = np.empty(psi0.shape)
    for idx in np.ndindex(psi0.shape):
        out[idx] = _nb_family_energy(td, float(psi0[idx]), float(psi2[idx]), True, 1e300, A, P)
    return out / D


def planar_candidates(
    p0: object, t0: object, p1: object, t1: object, length: object, *, normal: object = None
) -> tuple[np.ndarray, np.ndarray]:
    """The four planar candidates and their bending energies.

    Returns
    -------
    angles : ndarray, shape (4, 2)
        :data:`PLANAR_CANDIDATES` [rad].
    energies : ndarray, shape (4,)
        ``int kappa^2 ds`` [1/m] of each candidate (planar only if the data are planar).
    """
    e = family_energy(
        p0,
        t0,
        p1,
        t1,
        length,
        PLANAR_CANDIDATES[:, 0],
        PLANAR_CANDIDATES[:, 1],
        normal=normal,
    )
    return PLANAR_CANDIDATES.copy(), e


def optimal_angles(
    p0: object,
    t0: object,
    p1: object,
    t1: object,
    length: object,
    *,
    normal: object = None,
    grid: int = GRID,
    starts: int = STARTS,
) -> tuple[float, float, float]:
    """Free angles of the global bending-energy minimum (with the tie-break, ``docs/curves.md``).

    Parameters
    ----------
    p0, t0, p1, t1, length, normal
        G1 data as in :meth:`PHQuintic.g1`.
    grid : int
        Coarse grid points per angle.
    starts : int
        Number of grid minima polished by Newton's method.

    Returns
    -------
    psi0, psi2 : float
        Angles [rad] in ``[0, 2 pi)``.
    energy : float
        ``int kappa^2 ds`` [1/m] of the optimum.
    """
    _R, D, lam, tc, tf = _pose(p0, t0, p1, t1, length, normal)
    grid = int(grid)
    starts = int(starts)
    if grid < 4:
        raise SoftshapeError(f"grid = {grid}: expected at least 4 points per angle")
    if starts < 1:
        raise SoftshapeError(f"starts = {starts}: expected at least 1")
    td = np.empty(16)
    _nb_prep(tc, tf, lam, td)
    x, y, e, _ = _nb_minimise(
        0, td, grid, starts, np.empty((3, 4)), np.empty(6, np.complex128), np.nan, np.nan, False
    )
    return float(x), float(y), float(e / D)
