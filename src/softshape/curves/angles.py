"""The free angles of a G1 PH quintic of prescribed arc length.

G1 Hermite data (end points ``p0, p1``, unit end tangents ``t0, t1``) and an arc length ``L``
leave a two-parameter family of spatial PH quintics, parametrised by the free angles
``(psi0, psi2)`` (``psi1 = 0``) in a canonical frame whose roll is fixed (``ph-method.md``,
steps 1-5). This module builds the family member for given angles and chooses the angles:

- planar data: the four planar members ``psi0, psi2 in {pi/2, 3 pi/2}``
  (:data:`PLANAR_CANDIDATES`), the lowest bending energy wins;
- spatial data: the global minimum of the bending energy ``E(psi0, psi2) = int kappa^2 ds`` on
  the torus, by a coarse grid (16 x 16, 16-point Gauss-Legendre energies) followed by
  finite-difference Newton polishing, with accurate energies, of the best grid minima.

Energies are ``int kappa^2 ds = int_0^1 4 |alpha beta' - alpha' beta|^2 / sigma^3 dt`` in the
Hopf form ``A = alpha + k beta`` (``kappa = 2 |alpha beta' - alpha' beta| / sigma^2``). The
integrand is a rational function whose poles (the complex roots of ``sigma``) come close to
``[0, 1]`` for near-cuspidal members, so the accurate energy accepts the 32-point rule only
when it agrees with the 24-point rule to 1e-10 and otherwise integrates adaptively.

The numba kernels (``_nb_*``) are the fast path; ``backend="numpy"`` runs a pure-numpy
implementation of the same algorithm (the reference path, tested to agree).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._validation import SoftshapeError, as_array, as_finite_float
from .quaternion import _nb_aib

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

#: Default coarse grid size per angle and number of grid minima polished.
GRID = 16
STARTS = 4


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


_X10, _W10 = _gauss(10)
_X16, _W16 = _gauss(16)
_X24, _W24 = _gauss(24)
_X32, _W32 = _gauss(32)

_TWO_PI = 2.0 * math.pi
# Tolerances (dimensionless)
_ROLL_TOL = 1e-12  # |e1 x t| below which a tangent is "along the chord" for the roll choice
_AGREE = 1e-10  # 24- and 32-point energies must agree to this for the 32-point value to be used
_ADAPT_RTOL = 1e-14  # per-interval tolerance of the adaptive energy
_FD_H = 1e-4  # finite-difference step of the Newton polishing [rad]
_SHORT = 1e-5  # Newton steps shorter than this [rad] ...
_SLACK = 1e-13  # ... are accepted if the objective grows by less than this (relative)
_REFREEZE = 1e-3  # after an accepted step longer than this [rad] the quadrature is re-chosen


# --------------------------------------------------------------------------------------------
# canonical frame and family members (numba)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_canonical(p0, t0, p1, t1, nref, R):  # pragma: no cover - compiled
    """Canonical frame rows (e1, e2, e3) into R; returns (D, rule).

    rule: 0 roll from t0, 1 from t1, 2 from a fixed axis, 3 from nref; -1 if D == 0,
    -2 if nref is parallel to the chord.
    """
    ex = p1[0] - p0[0]
    ey = p1[1] - p0[1]
    ez = p1[2] - p0[2]
    D = math.sqrt(ex * ex + ey * ey + ez * ez)
    if not D > 0.0:
        return D, -1
    ex /= D
    ey /= D
    ez /= D
    nn = math.sqrt(nref[0] * nref[0] + nref[1] * nref[1] + nref[2] * nref[2])
    rule = 0
    if nn > 0.0:
        k = nref[0] * ex + nref[1] * ey + nref[2] * ez
        cx = nref[0] - k * ex
        cy = nref[1] - k * ey
        cz = nref[2] - k * ez
        nc = math.sqrt(cx * cx + cy * cy + cz * cz)
        if not nc > 1e-9 * nn:
            return D, -2
        rule = 3
    else:
        cx = ey * t0[2] - ez * t0[1]
        cy = ez * t0[0] - ex * t0[2]
        cz = ex * t0[1] - ey * t0[0]
        nc = math.sqrt(cx * cx + cy * cy + cz * cz)
        if not nc > _ROLL_TOL:
            rule = 1
            cx = ey * t1[2] - ez * t1[1]
            cy = ez * t1[0] - ex * t1[2]
            cz = ex * t1[1] - ey * t1[0]
            nc = math.sqrt(cx * cx + cy * cy + cz * cz)
            if not nc > _ROLL_TOL:
                rule = 2
                ax = abs(ex)
                ay = abs(ey)
                az = abs(ez)
                if ax <= ay and ax <= az:
                    cx, cy, cz = 0.0, ez, -ey  # e1 x (1, 0, 0)
                elif ay <= az:
                    cx, cy, cz = -ez, 0.0, ex  # e1 x (0, 1, 0)
                else:
                    cx, cy, cz = ey, -ex, 0.0  # e1 x (0, 0, 1)
                nc = math.sqrt(cx * cx + cy * cy + cz * cz)
    cx /= nc
    cy /= nc
    cz /= nc
    R[0, 0] = ex
    R[0, 1] = ey
    R[0, 2] = ez
    R[2, 0] = cx
    R[2, 1] = cy
    R[2, 2] = cz
    R[1, 0] = cy * ez - cz * ey
    R[1, 1] = cz * ex - cx * ez
    R[1, 2] = cx * ey - cy * ex
    return D, rule


@njit(cache=True)
def _nb_half(tx, ty, tz):  # pragma: no cover - compiled
    """cos, sin of theta/2 and cos, sin of phi for the unit vector t (polar about x)."""
    r = math.sqrt(ty * ty + tz * tz)
    if tx >= 0.0:
        c = math.sqrt(0.5 * (1.0 + tx))
        s = r / (2.0 * c)
    else:
        s = math.sqrt(0.5 * (1.0 - tx))
        c = r / (2.0 * s)
    h = math.sqrt(c * c + s * s)
    c /= h
    s /= h
    if r > 0.0:
        cp = ty / r
        sp = tz / r
    else:
        cp = 1.0
        sp = 0.0
    return c, s, cp, sp


@njit(cache=True)
def _nb_prep(tc, tf, lam, td):  # pragma: no cover - compiled
    """Tangent data td (16,) of canonical tangents tc, tf and length ratio lam."""
    cc, sc, cpc, spc = _nb_half(tc[0], tc[1], tc[2])
    cf, sf, cpf, spf = _nb_half(tf[0], tf[1], tf[2])
    td[0] = cc
    td[1] = sc
    td[2] = cpc
    td[3] = spc
    td[4] = cf
    td[5] = sf
    td[6] = cpf
    td[7] = spf
    # tangents as represented by the end quaternions (equal to tc, tf to rounding)
    td[8] = cc * cc - sc * sc
    td[9] = 2.0 * cc * sc * cpc
    td[10] = 2.0 * cc * sc * spc
    td[11] = cf * cf - sf * sf
    td[12] = 2.0 * cf * sf * cpf
    td[13] = 2.0 * cf * sf * spf
    dx = td[8] - td[11]
    dy = td[9] - td[12]
    dz = td[10] - td[13]
    td[14] = 0.5 * (dx * dx + dy * dy + dz * dz)  # 1 - tc.tf without cancellation
    td[15] = lam


@njit(cache=True)
def _nb_coeffs(td, cs0, sn0, cs2, sn2, A):  # pragma: no cover - compiled
    """Canonical coefficients A (3, 4) of the member with cos/sin of psi0, psi2; returns rho.

    Returns -1.0 if the length equation has no positive root (not expected for lam > 1).
    """
    cc = td[0]
    sc = td[1]
    cpc = td[2]
    spc = td[3]
    cf = td[4]
    sf = td[5]
    cpf = td[6]
    spf = td[7]
    lam = td[15]
    cac = cpc * cs0 - spc * sn0  # cos(phi_c + psi0)
    sac = spc * cs0 + cpc * sn0
    caf = cpf * cs2 - spf * sn2  # cos(phi_f + psi2)
    saf = spf * cs2 + cpf * sn2
    cda = caf * cac + saf * sac  # cos(dphi + dpsi)
    cdp = cs2 * cs0 + sn2 * sn0  # cos(dpsi)
    lm1 = lam - 1.0
    lp1 = lam + 1.0
    c0 = 36.0 * lm1 * lp1
    c1 = (
        6.0 * lm1 * cc * cf * cda
        + 6.0 * lp1 * sc * sf * cdp
        - 18.0 * lm1
        - 18.0 * (sc * sc + sf * sf)
    )
    c2 = td[14]
    disc = c1 * c1 - 4.0 * c2 * c0
    if disc < 0.0:
        disc = 0.0
    den = -c1 + math.sqrt(disc)
    if not (den > 0.0 and c0 > 0.0):
        return -1.0
    rho = 2.0 * c0 / den
    mu = math.sqrt(rho)
    A[0, 0] = mu * cc * cac
    A[0, 1] = mu * cc * sac
    A[0, 2] = mu * sc * sn0
    A[0, 3] = mu * sc * cs0
    A[2, 0] = mu * cf * caf
    A[2, 1] = mu * cf * saf
    A[2, 2] = mu * sf * sn2
    A[2, 3] = mu * sf * cs2
    sx, sy, sz = _nb_aib(A[0], A[2])
    dx = 120.0 - 15.0 * rho * (td[8] + td[11]) + 5.0 * sx
    dy = -15.0 * rho * (td[9] + td[12]) + 5.0 * sy
    dz = -15.0 * rho * (td[10] + td[13]) + 5.0 * sz
    _nb_middle(A, dx, dy, dz)
    return rho


@njit(cache=True)
def _nb_middle(A, dx, dy, dz):  # pragma: no cover - compiled
    """A1 = -3/4 (A0 + A2) + 1/4 sqrt|d| n with n i n* = d/|d| (n = k where d/|d| = -e_x)."""
    nd = math.sqrt(dx * dx + dy * dy + dz * dz)
    vx = dx + nd
    nv = math.sqrt(vx * vx + dy * dy + dz * dz)
    for k in range(4):
        A[1, k] = -0.75 * (A[0, k] + A[2, k])
    if nd > 0.0:
        if nv > 1e-12 * nd:
            f = 0.25 * math.sqrt(nd) / nv
            A[1, 1] += f * vx
            A[1, 2] += f * dy
            A[1, 3] += f * dz
        else:
            A[1, 3] += 0.25 * math.sqrt(nd)


@njit(cache=True)
def _nb_hopf_power(A, P):  # pragma: no cover - compiled
    """Power-basis coefficients of alpha (P[0:3]) and beta (P[3:6]) for A = alpha + k beta."""
    al0 = complex(A[0, 0], A[0, 1])
    al1 = complex(A[1, 0], A[1, 1])
    al2 = complex(A[2, 0], A[2, 1])
    be0 = complex(A[0, 3], A[0, 2])
    be1 = complex(A[1, 3], A[1, 2])
    be2 = complex(A[2, 3], A[2, 2])
    P[0] = al0
    P[1] = 2.0 * (al1 - al0)
    P[2] = al0 - 2.0 * al1 + al2
    P[3] = be0
    P[4] = 2.0 * (be1 - be0)
    P[5] = be0 - 2.0 * be1 + be2


# --------------------------------------------------------------------------------------------
# energies (numba)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_energy_rule(P, a, b, X, W):  # pragma: no cover - compiled
    """int_a^b 4 |w|^2 / sigma^3 dt with the Gauss rule (X, W) on [0, 1] mapped to [a, b]."""
    p0 = P[0]
    p1 = P[1]
    p2 = P[2]
    q0 = P[3]
    q1 = P[4]
    q2 = P[5]
    w0 = p0 * q1 - p1 * q0
    w1 = 2.0 * (p0 * q2 - p2 * q0)
    w2 = p1 * q2 - p2 * q1
    h = b - a
    e = 0.0
    for k in range(X.shape[0]):
        t = a + h * X[k]
        al = p0 + t * (p1 + t * p2)
        be = q0 + t * (q1 + t * q2)
        w = w0 + t * (w1 + t * w2)
        s = al.real * al.real + al.imag * al.imag + be.real * be.real + be.imag * be.imag
        e += W[k] * (w.real * w.real + w.imag * w.imag) / (s * s * s)
    return 4.0 * e * h


@njit(cache=True)
def _nb_energy_adaptive(P, rtol, cutoff):  # pragma: no cover - compiled
    """Adaptive (bisection, 10-point Gauss) energy; stops early once it exceeds cutoff."""
    sa = np.empty(256)
    sb = np.empty(256)
    sv = np.empty(256)
    sa[0] = 0.0
    sb[0] = 1.0
    sv[0] = _nb_energy_rule(P, 0.0, 1.0, _X10, _W10)
    n = 1
    total = 0.0
    est = sv[0]
    while n > 0:
        n -= 1
        a = sa[n]
        b = sb[n]
        v = sv[n]
        m = 0.5 * (a + b)
        vl = _nb_energy_rule(P, a, m, _X10, _W10)
        vr = _nb_energy_rule(P, m, b, _X10, _W10)
        if abs(vl + vr - v) <= rtol * max(est, total) or b - a < 1e-12 or n >= 252:
            total += vl + vr
            if total > cutoff:
                return total
        else:
            if vl + vr > est:
                est = vl + vr
            sa[n] = a
            sb[n] = m
            sv[n] = vl
            n += 1
            sa[n] = m
            sb[n] = b
            sv[n] = vr
            n += 1
    return total


@njit(cache=True)
def _nb_energy_mesh(P, edges):  # pragma: no cover - compiled
    """Adaptive energy like _nb_energy_adaptive (no cutoff); writes the accepted intervals'
    edges (sorted) into edges (>= 257,) and returns their number + 1."""
    sa = np.empty(256)
    sb = np.empty(256)
    sv = np.empty(256)
    la = np.empty(256)
    sa[0] = 0.0
    sb[0] = 1.0
    sv[0] = _nb_energy_rule(P, 0.0, 1.0, _X10, _W10)
    n = 1
    nl = 0
    total = 0.0
    est = sv[0]
    while n > 0:
        n -= 1
        a = sa[n]
        b = sb[n]
        v = sv[n]
        m = 0.5 * (a + b)
        vl = _nb_energy_rule(P, a, m, _X10, _W10)
        vr = _nb_energy_rule(P, m, b, _X10, _W10)
        if (
            abs(vl + vr - v) <= _ADAPT_RTOL * max(est, total)
            or b - a < 1e-12
            or n >= 252
            or nl >= 126
        ):
            total += vl + vr
            la[nl] = a
            la[nl + 1] = m
            nl += 2
        else:
            if vl + vr > est:
                est = vl + vr
            sa[n] = a
            sb[n] = m
            sv[n] = vl
            n += 1
            sa[n] = m
            sb[n] = b
            sv[n] = vr
            n += 1
    # accepted intervals [la[k], next] tile [0, 1]: sort the left ends, close with 1
    srt = np.sort(la[:nl])
    for k in range(nl):
        edges[k] = srt[k]
    edges[nl] = 1.0
    return nl + 1


@njit(cache=True)
def _nb_energy_on_mesh(P, edges, ne):  # pragma: no cover - compiled
    """Energy with the 10-point rule on the intervals of a frozen mesh (ne edges); the
    32-point rule on [0, 1] if ne == 0."""
    if ne == 0:
        return _nb_energy_rule(P, 0.0, 1.0, _X32, _W32)
    e = 0.0
    for k in range(ne - 1):
        e += _nb_energy_rule(P, edges[k], edges[k + 1], _X10, _W10)
    return e


@njit(cache=True)
def _nb_energy_accurate(P, cutoff):  # pragma: no cover - compiled
    """Energy to ~1e-12 relative (32-point rule if it agrees with 24 points, else adaptive)."""
    e24 = _nb_energy_rule(P, 0.0, 1.0, _X24, _W24)
    e32 = _nb_energy_rule(P, 0.0, 1.0, _X32, _W32)
    if abs(e32 - e24) <= _AGREE * e32:
        return e32
    return _nb_energy_adaptive(P, _ADAPT_RTOL, cutoff)


@njit(cache=True)
def _nb_family_energy(td, psi0, psi2, accurate, cutoff, A, P):  # pragma: no cover - compiled
    """Canonical energy of the member (psi0, psi2): fast (16 points) or accurate."""
    rho = _nb_coeffs(td, math.cos(psi0), math.sin(psi0), math.cos(psi2), math.sin(psi2), A)
    if rho <= 0.0:
        return 1e300
    _nb_hopf_power(A, P)
    if accurate:
        return _nb_energy_accurate(P, cutoff)
    return _nb_energy_rule(P, 0.0, 1.0, _X16, _W16)


@njit(cache=True)
def _nb_energy_of_coefficients(A):  # pragma: no cover - compiled
    """Accurate int kappa^2 ds of the PH quintic with (world or canonical) coefficients A."""
    P = np.empty(6, np.complex128)
    _nb_hopf_power(A, P)
    return _nb_energy_accurate(P, 1e300)


# --------------------------------------------------------------------------------------------
# C1 Hermite family (numba): td layout  B0 (4), B2 (4), 120 dp - 15 (d0 + d1) (3)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_c1_coeffs(td, cs0, sn0, cs2, sn2, A):  # pragma: no cover - compiled
    """C1 Hermite coefficients A (3, 4) with phases given by cos/sin of phi0, phi2."""
    # A0 = B0 exp(i phi0): (w, x, y, z)(c, s, 0, 0) = (wc - xs, ws + xc, yc + zs, zc - ys)
    A[0, 0] = td[0] * cs0 - td[1] * sn0
    A[0, 1] = td[0] * sn0 + td[1] * cs0
    A[0, 2] = td[2] * cs0 + td[3] * sn0
    A[0, 3] = td[3] * cs0 - td[2] * sn0
    A[2, 0] = td[4] * cs2 - td[5] * sn2
    A[2, 1] = td[4] * sn2 + td[5] * cs2
    A[2, 2] = td[6] * cs2 + td[7] * sn2
    A[2, 3] = td[7] * cs2 - td[6] * sn2
    sx, sy, sz = _nb_aib(A[0], A[2])
    _nb_middle(A, td[8] + 5.0 * sx, td[9] + 5.0 * sy, td[10] + 5.0 * sz)


@njit(cache=True)
def _nb_bv(td, phi0, phi2, A):  # pragma: no cover - compiled
    """|A1 - (A0 + A2)/2|^2 of the C1 member with phases phi0, phi2."""
    _nb_c1_coeffs(td, math.cos(phi0), math.sin(phi0), math.cos(phi2), math.sin(phi2), A)
    s = 0.0
    for k in range(4):
        v = A[1, k] - 0.5 * (A[0, k] + A[2, k])
        s += v * v
    return s


# --------------------------------------------------------------------------------------------
# optimisation on the torus (numba)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_objective(kind, td, x, y, accurate, cutoff, A, P):  # pragma: no cover - compiled
    if kind == 0:
        return _nb_family_energy(td, x, y, accurate, cutoff, A, P)
    return _nb_bv(td, x, y, A)


@njit(cache=True)
def _nb_frozen(kind, td, x, y, edges, ne, A, P):  # pragma: no cover - compiled
    """The polishing objective: for the energy, a fixed quadrature (frozen mesh), so that the
    objective is a smooth function of the angles for the finite differences."""
    if kind == 0:
        rho = _nb_coeffs(td, math.cos(x), math.sin(x), math.cos(y), math.sin(y), A)
        if rho <= 0.0:
            return 1e300
        _nb_hopf_power(A, P)
        return _nb_energy_on_mesh(P, edges, ne)
    return _nb_bv(td, x, y, A)


@njit(cache=True)
def _nb_freeze(kind, td, x, y, edges, A, P):  # pragma: no cover - compiled
    """Choose the quadrature of the polish from the member at (x, y): the 32-point rule if it
    agrees with 24 points, else the adaptive mesh of this member. Returns the edge count."""
    if kind != 0:
        return 0
    rho = _nb_coeffs(td, math.cos(x), math.sin(x), math.cos(y), math.sin(y), A)
    if rho <= 0.0:
        return 0
    _nb_hopf_power(A, P)
    e24 = _nb_energy_rule(P, 0.0, 1.0, _X24, _W24)
    e32 = _nb_energy_rule(P, 0.0, 1.0, _X32, _W32)
    if abs(e32 - e24) <= _AGREE * e32:
        return 0
    return _nb_energy_mesh(P, edges)


@njit(cache=True)
def _nb_modified_newton(gx, gy, hxx, hyy, hxy):  # pragma: no cover - compiled
    """Newton step with the Hessian's eigenvalues replaced by their absolute values (floored at
    1e-8 of the largest): a descent direction that follows flat valleys."""
    tr = 0.5 * (hxx + hyy)
    dd = math.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
    l1 = tr + dd
    l2 = tr - dd
    ax = hxy
    ay = l1 - hxx
    bx = l1 - hyy
    by = hxy
    if ax * ax + ay * ay >= bx * bx + by * by:
        vx, vy = ax, ay
    else:
        vx, vy = bx, by
    nv = math.sqrt(vx * vx + vy * vy)
    if nv == 0.0:
        vx, vy = 1.0, 0.0
    else:
        vx /= nv
        vy /= nv
    lm = max(abs(l1), abs(l2))
    if not lm > 0.0:
        return -gx, -gy
    m1 = max(abs(l1), 1e-8 * lm)
    m2 = max(abs(l2), 1e-8 * lm)
    c1 = (vx * gx + vy * gy) / m1
    c2 = (-vy * gx + vx * gy) / m2
    return -(c1 * vx - c2 * vy), -(c1 * vy + c2 * vx)


@njit(cache=True)
def _nb_polish(kind, td, x, y, delta, A, P):  # pragma: no cover - compiled
    """Finite-difference Newton with a trust radius from (x, y); returns (x, y, f, nfev).

    The objective uses a quadrature frozen at the start point (smooth in the angles); f is the
    accurate objective at the result."""
    h = _FD_H
    edges = np.empty(260)
    ne = _nb_freeze(kind, td, x, y, edges, A, P)
    e = _nb_frozen(kind, td, x, y, edges, ne, A, P)
    nfev = 1
    for _ in range(60):
        exp_ = _nb_frozen(kind, td, x + h, y, edges, ne, A, P)
        exm = _nb_frozen(kind, td, x - h, y, edges, ne, A, P)
        eyp = _nb_frozen(kind, td, x, y + h, edges, ne, A, P)
        eym = _nb_frozen(kind, td, x, y - h, edges, ne, A, P)
        exy = _nb_frozen(kind, td, x + h, y + h, edges, ne, A, P)
        emm = _nb_frozen(kind, td, x - h, y - h, edges, ne, A, P)
        nfev += 6
        gx = (exp_ - exm) / (2.0 * h)
        gy = (eyp - eym) / (2.0 * h)
        hxx = (exp_ - 2.0 * e + exm) / (h * h)
        hyy = (eyp - 2.0 * e + eym) / (h * h)
        hxy = (exy + emm - exp_ - exm - eyp - eym + 2.0 * e) / (2.0 * h * h)
        det = hxx * hyy - hxy * hxy
        newton = hxx > 0.0 and det > 0.0
        if newton:
            sx = -(hyy * gx - hxy * gy) / det
            sy = -(hxx * gy - hxy * gx) / det
        else:
            sx, sy = _nb_modified_newton(gx, gy, hxx, hyy, hxy)
            if sx == 0.0 and sy == 0.0:
                break
        sn = math.sqrt(sx * sx + sy * sy)
        if sn > delta:
            sx *= delta / sn
            sy *= delta / sn
            sn = delta
        # a short Newton step changes the objective by less than its rounding noise: accept it
        # within that noise so that the minimiser is located to ~1e-10 rad, not ~1e-7
        slack = _SLACK * abs(e) if (newton and sn < _SHORT) else 0.0
        accepted = False
        shrunk = 0
        while sn >= 1e-11:
            et = _nb_frozen(kind, td, x + sx, y + sy, edges, ne, A, P)
            nfev += 1
            if et <= e + slack:
                accepted = True
                break
            sx *= 0.25
            sy *= 0.25
            sn *= 0.25
            shrunk += 1
        if accepted and not newton and et < 0.5 * e:
            # steep descent (a near-cusp start): extrapolate while the objective keeps falling
            for _ in range(8):
                if 2.0 * sn > delta:
                    break
                e2 = _nb_frozen(kind, td, x + 2.0 * sx, y + 2.0 * sy, edges, ne, A, P)
                nfev += 1
                if not e2 < et:
                    break
                sx *= 2.0
                sy *= 2.0
                sn *= 2.0
                et = e2
        if accepted:
            x += sx
            y += sy
            e = et
            if 2.0 * sn > delta:
                delta = min(2.0 * sn, 1.5)
            if sn > _REFREEZE:
                # far from where the quadrature was chosen: choose it again here
                ne = _nb_freeze(kind, td, x, y, edges, A, P)
                e = _nb_frozen(kind, td, x, y, edges, ne, A, P)
                nfev += 1
        # converged: a tiny step, or a short step that only passed after shrinking (the
        # quadratic model is then limited by the finite-difference error, ~1e-6 rad)
        if sn < 1e-9 or (shrunk >= 2 and sn < _SHORT):
            break
    e = _nb_objective(kind, td, x, y, True, 1e300, A, P)
    return x, y, e, nfev + 1


@njit(cache=True)
def _nb_minimise(kind, td, G, K, A, P):  # pragma: no cover - compiled
    """Global minimum on the torus: G x G grid, Newton polishing of the K best grid minima."""
    E = np.empty((G, G))
    step = _TWO_PI / G
    for i in range(G):
        for j in range(G):
            E[i, j] = _nb_objective(kind, td, i * step, j * step, False, 1e300, A, P)
    best_v = np.full(K, np.inf)
    best_i = np.zeros(K, np.int64)
    best_j = np.zeros(K, np.int64)
    for i in range(G):
        for j in range(G):
            v = E[i, j]
            if v >= best_v[K - 1]:
                continue
            ok = True
            for di in range(-1, 2):
                for dj in range(-1, 2):
                    if (di != 0 or dj != 0) and E[(i + di) % G, (j + dj) % G] < v:
                        ok = False
            if not ok:
                continue
            k = K - 1
            while k > 0 and best_v[k - 1] > v:
                best_v[k] = best_v[k - 1]
                best_i[k] = best_i[k - 1]
                best_j[k] = best_j[k - 1]
                k -= 1
            best_v[k] = v
            best_i[k] = i
            best_j[k] = j
    bx = 0.0
    by = 0.0
    be = np.inf
    nfev = G * G
    for k in range(K):
        if not best_v[k] < np.inf:
            break
        x, y, e, nf = _nb_polish(kind, td, best_i[k] * step, best_j[k] * step, step, A, P)
        nfev += nf
        if e < be:
            be = e
            bx = x
            by = y
    return bx % _TWO_PI, by % _TWO_PI, be, nfev


@njit(cache=True)
def _nb_planar_best(td, A, P):  # pragma: no cover - compiled
    """Index (0..3) and energy of the lowest-energy planar candidate (canonical units)."""
    best = 1e300
    ib = 0
    h = 0.5 * math.pi
    for k in range(4):
        p0 = h if k < 2 else 3.0 * h
        p2 = h if k % 2 == 0 else 3.0 * h
        e = _nb_family_energy(td, p0, p2, True, best, A, P)
        if e < best:
            best = e
            ib = k
    return ib, best


# --------------------------------------------------------------------------------------------
# pure-numpy reference path (vectorised over angles)
# --------------------------------------------------------------------------------------------


def _np_half(t: np.ndarray) -> tuple[float, float, float, float]:
    th = math.atan2(math.hypot(t[1], t[2]), t[0])
    ph = math.atan2(t[2], t[1])
    return math.cos(th / 2), math.sin(th / 2), math.cos(ph), math.sin(ph)


def _np_family_coefficients(
    tc: np.ndarray, tf: np.ndarray, lam: float, psi0: np.ndarray, psi2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Canonical coefficients (..., 3, 4) and rho (...) for angle arrays (numpy reference)."""
    from .quaternion import exp_i, i_product, multiply, unit_quaternion_to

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


def _np_energy_integrand(A: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4 |w|^2 / sigma^3 at parameters t (..., m) for coefficients A (..., 3, 4)."""
    al = A[..., 0] + 1j * A[..., 1]
    be = A[..., 3] + 1j * A[..., 2]
    p = [al[..., 0], 2 * (al[..., 1] - al[..., 0]), al[..., 0] - 2 * al[..., 1] + al[..., 2]]
    q = [be[..., 0], 2 * (be[..., 1] - be[..., 0]), be[..., 0] - 2 * be[..., 1] + be[..., 2]]
    w = [
        p[0] * q[1] - p[1] * q[0],
        2 * (p[0] * q[2] - p[2] * q[0]),
        p[1] * q[2] - p[2] * q[1],
    ]
    ex = (..., None)
    a_ = p[0][ex] + t * (p[1][ex] + t * p[2][ex])
    b_ = q[0][ex] + t * (q[1][ex] + t * q[2][ex])
    w_ = w[0][ex] + t * (w[1][ex] + t * w[2][ex])
    s = np.abs(a_) ** 2 + np.abs(b_) ** 2
    return 4.0 * np.abs(w_) ** 2 / s**3


def _np_energy_fast(A: np.ndarray) -> np.ndarray:
    return _np_energy_integrand(A, _X16) @ _W16


def _np_energy_accurate(A: np.ndarray) -> np.ndarray:
    """Accurate energies (...) of coefficient arrays (..., 3, 4) (numpy reference)."""
    A = np.asarray(A, dtype=np.float64)
    batch = A.shape[:-2]
    Af = A.reshape(-1, 3, 4)
    e24 = _np_energy_integrand(Af, _X24) @ _W24
    e32 = _np_energy_integrand(Af, _X32) @ _W32
    out = e32.copy()
    for k in np.flatnonzero(~(np.abs(e32 - e24) <= _AGREE * e32)):
        out[k] = _np_energy_adaptive(Af[k])
    return out.reshape(batch)


def _np_energy_adaptive(A: np.ndarray, *, return_edges: bool = False):
    """Level-by-level vectorised bisection with the 10-point rule (numpy reference); with
    ``return_edges`` also the edges of the accepted intervals."""

    def rule(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        t = a[:, None] + (b - a)[:, None] * _X10
        return (_np_energy_integrand(A, t) @ _W10) * (b - a)

    a = np.array([0.0])
    b = np.array([1.0])
    v = rule(a, b)
    total = 0.0
    est = float(v[0])
    left = [np.zeros(0)]
    for _ in range(60):
        if a.size == 0:
            break
        m = 0.5 * (a + b)
        vl = rule(a, m)
        vr = rule(m, b)
        ok = (np.abs(vl + vr - v) <= _ADAPT_RTOL * max(est, total)) | (b - a < 1e-12)
        total += float(np.sum((vl + vr)[ok]))
        left.append(np.concatenate([a[ok], m[ok]]))
        est = max(est, float(np.max(vl + vr)))
        keep = ~ok
        a = np.concatenate([a[keep], m[keep]])
        b = np.concatenate([m[keep], b[keep]])
        v = np.concatenate([vl[keep], vr[keep]])
    total += float(np.sum(v))
    if return_edges:
        left.append(a)
        return total, np.concatenate([np.sort(np.concatenate(left)), [1.0]])
    return total


def _np_minimise_energy(
    tc: np.ndarray, tf: np.ndarray, lam: float, G: int, K: int
) -> tuple[float, float, float]:
    """Same algorithm as ``_nb_minimise`` for the energy, in numpy (reference path)."""
    step = 2.0 * np.pi / G
    g = np.arange(G) * step
    A, _ = _np_family_coefficients(tc, tf, lam, g[:, None], g[None, :])
    E = _np_energy_fast(A)
    nb = np.stack([np.roll(np.roll(E, di, 0), dj, 1) for di in (-1, 0, 1) for dj in (-1, 0, 1)])
    is_min = np.all(E[None] <= nb, axis=0)
    idx = np.argwhere(is_min)
    vals = E[is_min]
    order = np.argsort(vals, kind="stable")[:K]

    def f_accurate(x: float, y: float) -> float:
        A1, _ = _np_family_coefficients(tc, tf, lam, np.array(x), np.array(y))
        return float(_np_energy_accurate(A1[None])[0])

    best = (np.inf, 0.0, 0.0)
    h = _FD_H
    for o in order:
        x, y = idx[o] * step
        delta = step
        # quadrature frozen where the polish starts, and again after long steps (_nb_polish)
        frozen: dict = {"edges": None}

        def freeze(x: float, y: float, frozen: dict = frozen) -> None:
            A0, _ = _np_family_coefficients(tc, tf, lam, np.array(x), np.array(y))
            e24 = float(_np_energy_integrand(A0, _X24) @ _W24)
            e32 = float(_np_energy_integrand(A0, _X32) @ _W32)
            frozen["edges"] = (
                None
                if abs(e32 - e24) <= _AGREE * e32
                else _np_energy_adaptive(A0, return_edges=True)[1]
            )

        def f(x: float, y: float, frozen: dict = frozen) -> float:
            A1, _ = _np_family_coefficients(tc, tf, lam, np.array(x), np.array(y))
            edges = frozen["edges"]
            if edges is None:
                return float(_np_energy_integrand(A1, _X32) @ _W32)
            a, b = edges[:-1], edges[1:]
            t = a[:, None] + (b - a)[:, None] * _X10
            return float(np.sum((_np_energy_integrand(A1, t) @ _W10) * (b - a)))

        freeze(x, y)
        e = f(x, y)
        for _ in range(60):
            exp_, exm, eyp, eym, exy, emm = (
                f(x + h, y),
                f(x - h, y),
                f(x, y + h),
                f(x, y - h),
                f(x + h, y + h),
                f(x - h, y - h),
            )
            gx, gy = (exp_ - exm) / (2 * h), (eyp - eym) / (2 * h)
            hxx, hyy = (exp_ - 2 * e + exm) / h**2, (eyp - 2 * e + eym) / h**2
            hxy = (exy + emm - exp_ - exm - eyp - eym + 2 * e) / (2 * h**2)
            det = hxx * hyy - hxy * hxy
            newton = hxx > 0 and det > 0
            if newton:
                sx, sy = -(hyy * gx - hxy * gy) / det, -(hxx * gy - hxy * gx) / det
            else:
                lam_, V = np.linalg.eigh(np.array([[hxx, hxy], [hxy, hyy]]))
                mm = np.maximum(np.abs(lam_), 1e-8 * np.max(np.abs(lam_)))
                if not np.max(np.abs(lam_)) > 0:
                    mm = np.ones(2)
                st = -V @ ((V.T @ np.array([gx, gy])) / mm)
                sx, sy = float(st[0]), float(st[1])
                if sx == 0 and sy == 0:
                    break
            sn = math.hypot(sx, sy)
            if sn > delta:
                sx, sy, sn = sx * delta / sn, sy * delta / sn, delta
            slack = _SLACK * abs(e) if (newton and sn < _SHORT) else 0.0
            accepted = False
            shrunk = 0
            while sn >= 1e-11:
                et = f(x + sx, y + sy)
                if et <= e + slack:
                    accepted = True
                    break
                sx, sy, sn = 0.25 * sx, 0.25 * sy, 0.25 * sn
                shrunk += 1
            if accepted and not newton and et < 0.5 * e:
                for _ in range(8):
                    if 2 * sn > delta:
                        break
                    e2 = f(x + 2 * sx, y + 2 * sy)
                    if not e2 < et:
                        break
                    sx, sy, sn, et = 2 * sx, 2 * sy, 2 * sn, e2
            if accepted:
                x, y, e = x + sx, y + sy, et
                if 2 * sn > delta:
                    delta = min(2 * sn, 1.5)
                if sn > _REFREEZE:
                    freeze(x, y)
                    e = f(x, y)
            if sn < 1e-9 or (shrunk >= 2 and sn < _SHORT):
                break
        e = f_accurate(x, y)
        if e < best[0]:
            best = (e, x, y)
    return best[1] % (2 * np.pi), best[2] % (2 * np.pi), best[0]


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
    """The canonical frame of G1 data (fixed roll, ``ph-method.md`` step 1).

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
    backend: str = "numba",
) -> np.ndarray:
    """Bending energy ``int kappa^2 ds`` [1/m] of family members (the landscape on the torus).

    Parameters
    ----------
    p0, t0, p1, t1, length, normal
        G1 data as in :meth:`PHQuintic.g1`.
    psi0, psi2 : array_like
        Free angles [rad], broadcast against each other.
    backend : {"numba", "numpy"}
        Compiled kernels or the pure-numpy reference path.

    Returns
    -------
    ndarray
        Energies with the broadcast shape of the angles.
    """
    _R, D, lam, tc, tf = _pose(p0, t0, p1, t1, length, normal)
    psi0, psi2 = np.broadcast_arrays(
        np.asarray(psi0, dtype=np.float64), np.asarray(psi2, dtype=np.float64)
    )
    if backend == "numpy":
        A, _ = _np_family_coefficients(tc, tf, lam, psi0, psi2)
        return _np_energy_accurate(A) / D
    if backend != "numba":
        raise SoftshapeError(f"backend = {backend!r}: expected 'numba' or 'numpy'")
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
    backend: str = "numba",
) -> tuple[float, float, float]:
    """Free angles of the global bending-energy minimum.

    Parameters
    ----------
    p0, t0, p1, t1, length, normal
        G1 data as in :meth:`PHQuintic.g1`.
    grid : int
        Coarse grid points per angle.
    starts : int
        Number of grid minima polished by Newton's method.
    backend : {"numba", "numpy"}
        Compiled kernels or the pure-numpy reference path.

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
    if backend == "numpy":
        x, y, e = _np_minimise_energy(tc, tf, lam, grid, starts)
        return float(x), float(y), float(e / D)
    if backend != "numba":
        raise SoftshapeError(f"backend = {backend!r}: expected 'numba' or 'numpy'")
    td = np.empty(16)
    _nb_prep(tc, tf, lam, td)
    x, y, e, _ = _nb_minimise(0, td, grid, starts, np.empty((3, 4)), np.empty(6, np.complex128))
    return float(x), float(y), float(e / D)
