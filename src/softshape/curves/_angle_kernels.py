"""Numba kernels of the free angles of a G1 PH quintic of prescribed arc length: the canonical
frame, the family member of given angles, bending energies (fixed and adaptive Gauss rules),
the C1 Hermite family, and the global minimisation on the torus (grid + Newton polishing).

The numpy reference twins of these kernels live in the test support (``tests/_support``).
"""

from __future__ import annotations

import math

import numpy as np

from .._kernel_cache import njit
from .._sort_nb import sort_inplace
from .quaternion import _nb_aib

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
# finite-difference stencil of the polish (offsets in steps): +-x, +-y, (+1, +1), (-1, -1),
# then +-2x, +-2y for the fourth-order gradient
_STX = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 2.0, -2.0, 0.0, 0.0])
_STY = np.array([0.0, 0.0, 1.0, -1.0, 1.0, -1.0, 0.0, 0.0, 2.0, -2.0])
# Tolerances (dimensionless)
_ROLL_TOL = 1e-12  # |e1 x t| below which a tangent is "along the chord" for the roll choice
_AGREE = 1e-10  # 24- and 32-point energies must agree to this for the 32-point value to be used
_ADAPT_RTOL = 1e-14  # per-interval tolerance of the adaptive energy
_FD_H = 1e-4  # finite-difference step of the Newton polishing [rad]
_SHORT = 1e-5  # a step shorter than this [rad] that passed only after shrinking ends the polish
_SLACK_STEP = 1e-3  # Newton steps (positive-definite Hessian) shorter than this [rad] ...
_SLACK = 1e-13  # ... are accepted if the objective grows by less than this (relative)
_REFREEZE = 1e-3  # after an accepted step longer than this [rad] the quadrature is re-chosen
_XTOL = 1e-7  # a positive-definite Newton step shorter than this [rad] ends the polish
_FINE = 1e-2  # after a step shorter than this [rad] the polish's gradient is fourth order
#: Tie-break of the optimal angles: the polished objective is ``E (1 + TIE d)`` with ``d`` the
#: periodic squared distance ``sum(2 - 2 cos(psi - psi_anchor))`` to the best planar member
#: (docs/curves.md, "Choosing the free angles").
TIE = 1e-5
#: Coarse grid of the warm-started search's check.
WARM_GRID = 8
_ANCHOR_START = 2.0  # the full search polishes the anchor if its energy is within this factor
_WARM_MARGIN = 1e-12  # a coarse grid point lower than the warm result by more than this rejects it


# --------------------------------------------------------------------------------------------
# canonical frame and family members (numba)
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _nb_cross_e1(ex, ey, ez, t):  # pragma: no cover - compiled
    """``e1 x t`` and its norm."""
    cx = ey * t[2] - ez * t[1]
    cy = ez * t[0] - ex * t[2]
    cz = ex * t[1] - ey * t[0]
    return cx, cy, cz, math.sqrt(cx * cx + cy * cy + cz * cz)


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
        cx, cy, cz, nc = _nb_cross_e1(ex, ey, ez, t0)
        if not nc > _ROLL_TOL:
            rule = 1
            cx, cy, cz, nc = _nb_cross_e1(ex, ey, ez, t1)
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


@njit(cache=True, inline="always")
def _nb_hopf_cross(P):  # pragma: no cover - compiled
    """Power coefficients (w0, w1, w2) of ``alpha beta' - alpha' beta`` from the Hopf
    power coefficients P (alpha P[0:3], beta P[3:6])."""
    w0 = P[0] * P[4] - P[1] * P[3]
    w1 = 2.0 * (P[0] * P[5] - P[2] * P[3])
    w2 = P[1] * P[5] - P[2] * P[4]
    return w0, w1, w2


# --------------------------------------------------------------------------------------------
# energies (numba)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_energy_rule(P, a, b, X, W):  # pragma: no cover - compiled
    """int_a^b 4 |w|^2 / sigma^3 dt with the Gauss rule (X, W) on [0, 1] mapped to [a, b]."""
    p0, p1, p2, q0, q1, q2 = P[0], P[1], P[2], P[3], P[4], P[5]
    w0, w1, w2 = _nb_hopf_cross(P)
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


@njit(cache=True, fastmath={"reassoc", "contract"})
def _nb_energy_poly(P, X, W):  # pragma: no cover - compiled
    """int_0^1 4 |w|^2 / sigma^3 dt with the Gauss rule (X, W): the same integral as
    :func:`_nb_energy_rule` on [0, 1], with ``|w|^2`` and ``sigma`` expanded into real quartics
    (the sum may be reordered, so that the loop vectorises). Equal to the complex form to ~1e-15
    relative for smooth members; the expansion loses up to ~1e-11 relative for near-cuspidal
    ones, so the accurate and adaptive energies keep the complex form (the polish uses it for
    its frozen 32-point rule, chosen only where the member is smooth)."""
    a0, a1, a2, b0, b1, b2 = P[0], P[1], P[2], P[3], P[4], P[5]
    w0, w1, w2 = _nb_hopf_cross(P)
    s0 = a0.real * a0.real + a0.imag * a0.imag + b0.real * b0.real + b0.imag * b0.imag
    s1 = 2.0 * (a0.real * a1.real + a0.imag * a1.imag + b0.real * b1.real + b0.imag * b1.imag)
    s2 = (
        a1.real * a1.real
        + a1.imag * a1.imag
        + b1.real * b1.real
        + b1.imag * b1.imag
        + 2.0 * (a0.real * a2.real + a0.imag * a2.imag + b0.real * b2.real + b0.imag * b2.imag)
    )
    s3 = 2.0 * (a1.real * a2.real + a1.imag * a2.imag + b1.real * b2.real + b1.imag * b2.imag)
    s4 = a2.real * a2.real + a2.imag * a2.imag + b2.real * b2.real + b2.imag * b2.imag
    n0 = w0.real * w0.real + w0.imag * w0.imag
    n1 = 2.0 * (w0.real * w1.real + w0.imag * w1.imag)
    n2 = w1.real * w1.real + w1.imag * w1.imag + 2.0 * (w0.real * w2.real + w0.imag * w2.imag)
    n3 = 2.0 * (w1.real * w2.real + w1.imag * w2.imag)
    n4 = w2.real * w2.real + w2.imag * w2.imag
    e = 0.0
    for k in range(X.shape[0]):
        t = X[k]
        s = s0 + t * (s1 + t * (s2 + t * (s3 + t * s4)))
        n = n0 + t * (n1 + t * (n2 + t * (n3 + t * n4)))
        e += W[k] * n / (s * s * s)
    return 4.0 * e


@njit(cache=True)
def _nb_energy_adaptive(P, rtol, cutoff, edges):  # pragma: no cover - compiled
    """Adaptive energy (bisection, 10-point Gauss rule); returns (energy, edge count).

    With an empty ``edges`` it stops early once the energy exceeds cutoff and returns an edge
    count of 0. With edges (>= 257,) it accepts at most 63 intervals and writes their edges
    (sorted, closed with 1) into edges, for a frozen quadrature (:func:`_nb_energy_mesh`).
    """
    sa = np.empty(256)
    sb = np.empty(256)
    sv = np.empty(256)
    nl = 0
    if edges.shape[0] > 0:
        la = np.empty(256)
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
        accept = abs(vl + vr - v) <= rtol * max(est, total) or b - a < 1e-12 or n >= 252
        if edges.shape[0] > 0:
            accept = accept or nl >= 126
        if accept:
            total += vl + vr
            if edges.shape[0] > 0:
                la[nl] = a
                la[nl + 1] = m
                nl += 2
            elif total > cutoff:
                return total, 0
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
    if edges.shape[0] == 0:
        return total, 0
    # accepted intervals [la[k], next] tile [0, 1]: sort the left ends, close with 1
    for k in range(nl):
        edges[k] = la[k]
    sort_inplace(edges, nl)
    edges[nl] = 1.0
    return total, nl + 1


@njit(cache=True)
def _nb_energy_mesh(P, edges):  # pragma: no cover - compiled
    """The adaptive mesh of the energy: its edges into edges (>= 257,); returns their number."""
    return _nb_energy_adaptive(P, _ADAPT_RTOL, np.inf, edges)[1]


@njit(cache=True)
def _nb_energy_on_mesh(P, edges, ne):  # pragma: no cover - compiled
    """Energy with the 10-point rule on the intervals of a frozen mesh (ne edges); the
    32-point rule on [0, 1] (real-quartic form) if ne == 0."""
    if ne == 0:
        return _nb_energy_poly(P, _X32, _W32)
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
    return _nb_energy_adaptive(P, _ADAPT_RTOL, cutoff, np.empty(0))[0]


@njit(cache=True)
def _nb_family_energy(td, psi0, psi2, accurate, cutoff, A, P):  # pragma: no cover - compiled
    """Canonical energy of the member (psi0, psi2): fast (16 points) or accurate."""
    rho = _nb_coeffs(td, math.cos(psi0), math.sin(psi0), math.cos(psi2), math.sin(psi2), A)
    if rho <= 0.0:
        return 1e300
    _nb_hopf_power(A, P)
    if accurate:
        return _nb_energy_accurate(P, cutoff)
    return _nb_energy_poly(P, _X16, _W16)


@njit(cache=True)
def _nb_grid_energy(td, cs0, sn0, cs2, sn2, A, P):  # pragma: no cover - compiled
    """The fast (16-point) canonical energy of the member with cos/sin of psi0, psi2, as
    :func:`_nb_family_energy` (``accurate=False``) computes it: the grid's ranking."""
    rho = _nb_coeffs(td, cs0, sn0, cs2, sn2, A)
    if rho <= 0.0:
        return 1e300
    _nb_hopf_power(A, P)
    return _nb_energy_poly(P, _X16, _W16)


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


@njit(cache=True, inline="always")
def _nb_tie(x, y, ax, ay, tie):  # pragma: no cover - compiled
    """The tie-break factor ``1 + tie d``."""
    return 1.0 + tie * (4.0 - 2.0 * math.cos(x - ax) - 2.0 * math.cos(y - ay))


@njit(cache=True)
def _nb_frozen(kind, td, x, y, edges, ne, ax, ay, tie, A, P):  # pragma: no cover - compiled
    """The polishing objective: for the energy, a fixed quadrature (frozen mesh), so that the
    objective is a smooth function of the angles for the finite differences, times the
    tie-break factor ``1 + tie d`` (``d`` the periodic squared distance of (x, y) to the
    anchor (ax, ay))."""
    if kind == 0:
        rho = _nb_coeffs(td, math.cos(x), math.sin(x), math.cos(y), math.sin(y), A)
        if rho <= 0.0:
            return 1e300
        _nb_hopf_power(A, P)
        f = _nb_energy_on_mesh(P, edges, ne)
        if tie > 0.0:
            f *= _nb_tie(x, y, ax, ay, tie)
        return f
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
def _nb_polish(kind, td, x, y, delta, ax, ay, tie, A, P):  # pragma: no cover - compiled
    """Finite-difference Newton with a trust radius from (x, y) on the objective times the
    tie-break factor ``1 + tie d`` (anchor (ax, ay)); returns (x, y, f, F, nfev, convex), f the
    accurate objective at the result, F = f (1 + tie d), convex whether every iteration had a
    positive-definite Hessian.

    The objective uses a quadrature frozen at the start point (smooth in the angles). The
    Hessian is a second-order central difference, the gradient too until a step is shorter
    than ``_FINE``, then a fourth-order one; the polish ends when a Newton step of a
    positive-definite Hessian (with the fourth-order gradient) is shorter than ``_XTOL``."""
    h = _FD_H
    edges = np.empty(260)
    ne = _nb_freeze(kind, td, x, y, edges, A, P)
    e = _nb_frozen(kind, td, x, y, edges, ne, ax, ay, tie, A, P)
    nfev = 1
    convex = True
    fine = False
    fs = np.empty(10)
    for _ in range(60):
        # the stencil (one call site: the objective is compiled into the loop once)
        nst = 10 if fine else 6
        for k in range(nst):
            fs[k] = _nb_frozen(
                kind, td, x + _STX[k] * h, y + _STY[k] * h, edges, ne, ax, ay, tie, A, P
            )
        nfev += nst
        exp_ = fs[0]
        exm = fs[1]
        eyp = fs[2]
        eym = fs[3]
        exy = fs[4]
        emm = fs[5]
        if fine:
            gx = (8.0 * (exp_ - exm) - (fs[6] - fs[7])) / (12.0 * h)
            gy = (8.0 * (eyp - eym) - (fs[8] - fs[9])) / (12.0 * h)
        else:
            gx = (exp_ - exm) / (2.0 * h)
            gy = (eyp - eym) / (2.0 * h)
        hxx = (exp_ - 2.0 * e + exm) / (h * h)
        hyy = (eyp - 2.0 * e + eym) / (h * h)
        hxy = (exy + emm - exp_ - exm - eyp - eym + 2.0 * e) / (2.0 * h * h)
        det = hxx * hyy - hxy * hxy
        newton = hxx > 0.0 and det > 0.0
        convex = convex and newton
        if newton:
            sx = -(hyy * gx - hxy * gy) / det
            sy = -(hxx * gy - hxy * gx) / det
        else:
            sx, sy = _nb_modified_newton(gx, gy, hxx, hyy, hxy)
            if sx == 0.0 and sy == 0.0:
                break
        sn = math.sqrt(sx * sx + sy * sy)
        if newton and sn < _XTOL and fine:
            # converged: the minimiser is this step away (to the Hessian's accuracy)
            x += sx
            y += sy
            break
        # near the minimiser (a step below _FINE) the gradient is taken to fourth order
        fine = fine or sn < _FINE
        if sn > delta:
            sx *= delta / sn
            sy *= delta / sn
            sn = delta
        # a short Newton step may change the objective by less than its rounding noise (in a
        # flat valley): accept it within that noise
        slack = _SLACK * abs(e) if (newton and sn < _SLACK_STEP) else 0.0
        accepted = False
        shrunk = 0
        while sn >= 1e-11:
            et = _nb_frozen(kind, td, x + sx, y + sy, edges, ne, ax, ay, tie, A, P)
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
                e2 = _nb_frozen(kind, td, x + 2.0 * sx, y + 2.0 * sy, edges, ne, ax, ay, tie, A, P)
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
                e = _nb_frozen(kind, td, x, y, edges, ne, ax, ay, tie, A, P)
                nfev += 1
        # stuck: a tiny step, or a short step that only passed after shrinking (the quadratic
        # model is then limited by the finite-difference error)
        if sn < 1e-9 or (shrunk >= 2 and sn < _SHORT):
            break
    f = _nb_objective(kind, td, x, y, np.bool_(True), 1e300, A, P)
    F = f * _nb_tie(x, y, ax, ay, tie) if tie > 0.0 else f
    return x, y, f, F, nfev + 1, convex


@njit(cache=True)
def _nb_anchor(kind, td, A, P):  # pragma: no cover - compiled
    """The tie-break's anchor and weight: for the energy (kind 0) the planar member of the
    lowest fast (grid) energy, none for the C1 family. Returns (ax, ay, tie, its fast
    energy)."""
    if kind != 0:
        return 0.0, 0.0, 0.0, np.inf
    h = 0.5 * math.pi
    c1 = math.cos(h)
    s1 = math.sin(h)
    c3 = math.cos(3.0 * h)
    s3 = math.sin(3.0 * h)
    best = np.inf
    ib = 0
    for k in range(4):
        e = _nb_grid_energy(
            td,
            c1 if k < 2 else c3,
            s1 if k < 2 else s3,
            c1 if k % 2 == 0 else c3,
            s1 if k % 2 == 0 else s3,
            A,
            P,
        )
        if e < best:
            best = e
            ib = k
    return (h if ib < 2 else 3.0 * h), (h if ib % 2 == 0 else 3.0 * h), TIE, best


@njit(cache=True)
def _nb_minimise(kind, td, G, K, A, P, x0, y0, warm):  # pragma: no cover - compiled
    """Global minimum on the torus: G x G grid, Newton polishing of the K best grid minima.

    For the energy (kind 0) the polished objective carries the tie-break (``_nb_polish``), the
    tie-break's anchor is polished too (if its energy is within ``_ANCHOR_START`` of the
    grid's lowest), and the polished minima are compared by the tie-broken objective. Returns
    (x, y, objective, nfev).

    ``warm`` (kind 0): first the warm-started search. Newton polishing from the better (by the
    tie-broken objective) of (x0, y0) (skipped if not finite) and the anchor; if an iteration
    met a Hessian that is not positive definite (a saddle on the way, such as a planar member
    between two mirror minima), also from the result's mirror image through the start, the
    better kept. The result is returned when no point of a coarse ``WARM_GRID`` x
    ``WARM_GRID`` grid has a lower tie-broken fast energy, else the full search runs. (One
    loop over the starts of both phases: a single call site of the polish keeps the compile
    time down.)"""
    ax, ay, tie, ea = _nb_anchor(kind, td, A, P)
    nfev = 4 if kind == 0 else 0
    xs = np.empty(K + 1)
    ys = np.empty(K + 1)
    bx = 0.0
    by = 0.0
    be = np.inf
    bF = np.inf
    ns = 0
    phase = 1  # 0: warm polishes, 1: the full search's grid is next, 2: full polishes
    delta = 0.5 * _TWO_PI / WARM_GRID
    sx = ax
    sy = ay
    if warm and kind == 0:
        phase = 0
        if math.isfinite(x0) and math.isfinite(y0):
            e0 = _nb_grid_energy(td, math.cos(x0), math.sin(x0), math.cos(y0), math.sin(y0), A, P)
            nfev += 1
            if e0 * _nb_tie(x0, y0, ax, ay, tie) < ea:
                sx, sy = x0, y0
        xs[0] = sx
        ys[0] = sy
        ns = 1
    k = 0
    while True:
        if k == ns:
            if phase == 2:
                break
            if phase == 0:
                # the warm result stands unless a coarse grid point is lower
                Gw = WARM_GRID
                stw = _TWO_PI / Gw
                cw = np.empty(Gw)
                sw = np.empty(Gw)
                for i in range(Gw):
                    cw[i] = math.cos(i * stw)
                    sw[i] = math.sin(i * stw)
                ok = True
                for i in range(Gw):
                    for j in range(Gw):
                        v = _nb_grid_energy(td, cw[i], sw[i], cw[j], sw[j], A, P)
                        nfev += 1
                        if v * _nb_tie(i * stw, j * stw, ax, ay, tie) < bF * (1.0 - _WARM_MARGIN):
                            ok = False
                            break
                    if not ok:
                        break
                if ok:
                    return bx % _TWO_PI, by % _TWO_PI, be, nfev
                bx = 0.0
                by = 0.0
                be = np.inf
                bF = np.inf
            phase = 2
            ns = _nb_grid_starts(kind, td, G, K, ax, ay, tie, ea, xs, ys, A, P)
            nfev += G * G
            delta = _TWO_PI / G
            k = 0
            continue
        x, y, e, F, nf, convex = _nb_polish(kind, td, xs[k], ys[k], delta, ax, ay, tie, A, P)
        nfev += nf
        if F < bF:
            bF = F
            be = e
            bx = x
            by = y
        if phase == 0 and k == 0 and not convex:
            # a saddle on the way: also from the result's mirror image through the start
            xs[1] = 2.0 * sx - x
            ys[1] = 2.0 * sy - y
            ns = 2
        k += 1
    return bx % _TWO_PI, by % _TWO_PI, be, nfev


@njit(cache=True)
def _nb_grid_starts(kind, td, G, K, ax, ay, tie, ea, xs, ys, A, P):  # pragma: no cover
    """The full search's starts into xs, ys (>= K + 1): the K lowest local minima of the
    G x G grid, then the anchor (kind 0; unless it is one of them, or its energy ea is more than
    ``_ANCHOR_START`` times the grid's lowest). Returns their number."""
    E = np.empty((G, G))
    step = _TWO_PI / G
    cs = np.empty(G)
    sn = np.empty(G)
    for i in range(G):
        cs[i] = math.cos(i * step)
        sn[i] = math.sin(i * step)
    for i in range(G):
        for j in range(G):
            if kind == 0:
                E[i, j] = _nb_grid_energy(td, cs[i], sn[i], cs[j], sn[j], A, P)
            else:
                E[i, j] = _nb_bv(td, i * step, j * step, A)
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
    anchor = tie > 0.0 and ea <= _ANCHOR_START * best_v[0]
    n = 0
    for k in range(K):
        if not best_v[k] < np.inf:
            break
        xs[n] = best_i[k] * step
        ys[n] = best_j[k] * step
        if abs(xs[n] - ax) < 1e-12 and abs(ys[n] - ay) < 1e-12:
            anchor = False
        n += 1
    if anchor:
        xs[n] = ax
        ys[n] = ay
        n += 1
    return n


@njit(cache=True)
def _nb_planar_best(td, A, P):  # pragma: no cover - compiled
    """Index (0..3) and energy of the lowest-energy planar candidate (canonical units)."""
    best = 1e300
    ib = 0
    h = 0.5 * math.pi
    for k in range(4):
        p0 = h if k < 2 else 3.0 * h
        p2 = h if k % 2 == 0 else 3.0 * h
        e = _nb_family_energy(td, p0, p2, np.bool_(True), best, A, P)
        if e < best:
            best = e
            ib = k
    return ib, best
