"""Numba kernels of the free angles of a G1 PH quintic of prescribed arc length: the canonical
frame, the family member of given angles, bending energies (fixed and adaptive Gauss rules)
and the C1 Hermite family. The minimisation on the torus is in
:mod:`softshape.curves._angle_search_kernels`.

The numpy reference twins of these kernels live in the test support (``tests/_support``).
"""

from __future__ import annotations

import math

import numpy as np

from .._kernel_cache import njit
from .._sort_nb import sort_inplace
from .quaternion import _nb_aib


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


_X10, _W10 = _gauss(10)
_X16, _W16 = _gauss(16)
_X24, _W24 = _gauss(24)
_X32, _W32 = _gauss(32)

# Tolerances (dimensionless)
_ROLL_TOL = 1e-12  # |e1 x t| below which a tangent is "along the chord" for the roll choice
_AGREE = 1e-10  # 24- and 32-point energies must agree to this for the 32-point value to be used
_ADAPT_RTOL = 1e-14  # per-interval tolerance of the adaptive energy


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
