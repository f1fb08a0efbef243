"""Spatial PH quintics: G1 Hermite data of prescribed arc length, C1 Hermite data.

:class:`PHQuintic` is an immutable (possibly batched) PH quintic ``r(t), t in [0, 1]``, given by
its quaternion coefficients ``A0, A1, A2`` (hodograph ``r' = A i A*``) and its Bezier control
points. Constructors:

- :meth:`PHQuintic.g1` -- end points, end tangents and an arc length (the shape model of
  Mbakop et al. 2021, Section III.A; Farouki 2019), with the free angles chosen as the global
  bending-energy minimum, the best planar candidate, or given;
- :meth:`PHQuintic.c1` -- end points and end derivative vectors (Farouki, Giannelli, Manni,
  Sestini 2008), phases by the "BV" rule or given;
- :meth:`PHQuintic.from_coefficients` -- any quaternion coefficients.

Inputs with leading batch axes (``(..., 3)`` points, ``(...)`` lengths) give a batch object whose
methods return arrays with the batch axes leading. Units: positions and lengths in metres (or
any consistent length unit), curvature in 1/m, energies ``int kappa^2 ds`` in 1/m.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._geometry_nb import qmul_into as _nb_qmul
from .._geometry_nb import quaternion_from_matrix as _nb_quat_from_matrix
from .._validation import SoftshapeError, as_array, as_finite_float
from .angles import (
    GRID,
    STARTS,
    _nb_c1_coeffs,
    _nb_canonical,
    _nb_coeffs,
    _nb_energy_of_coefficients,
    _nb_hopf_power,
    _nb_minimise,
    _nb_planar_best,
    _nb_prep,
    _np_family_coefficients,
)
from .quaternion import (
    _nb_arc_bezier,
    _nb_control_points,
    hodograph_from_coefficients,
    i_product,
    multiply,
    polynomial_from_coefficients,
    quaternion_from_matrix,
    rotate,
)

__all__ = ["CurveWarning", "PHQuintic"]


class CurveWarning(UserWarning):
    """A curve was built but is nearly degenerate (vanishing speed) or loops."""


#: Length equal to the chord within this relative tolerance is "L == D" (straight segment).
STRAIGHT_RTOL = 1e-12
#: Tangents count as along the chord when ``1 - t . e1`` is below this (about 1.4e-6 rad).
STRAIGHT_ATOL = 1e-12
#: Canonical out-of-plane tangent component tolerated by ``angles="planar"``.
PLANAR_TOL = 1e-8
#: Warn when the parametric speed drops below this fraction of its mean (near cusp).
SPEED_WARN = 1e-2
#: Warn about a loop when two points of the curve whose arc-length separation is at least
#: ``LOOP_MIN_ARC`` of the length come closer than ``LOOP_RATIO`` times that separation.
LOOP_RATIO = 0.1
LOOP_MIN_ARC = 0.2

_MODES = {"fixed": 0, "planar": 1, "optimal": 2}

_X32, _W32 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(32))
_X10, _W10 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(10))
_X8, _W8 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(8))
_ZERO3 = np.zeros(3)
_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])

# status codes of the construction kernels
_OK = 0
_E_NONFINITE = 1
_E_SAME_POINTS = 2
_E_SHORT = 3
_E_STRAIGHT = 4
_E_NOT_PLANAR = 5
_E_ROOT = 6
_E_NORMAL = 7
_E_ZERO_TANGENT = 8
_E_LENGTH = 9

# info vector layout
_I_PSI0, _I_PSI2, _I_ENERGY, _I_SPEED, _I_LAM, _I_FLAGS, _I_D, _I_AUX = range(8)
_F_SLOW = 1
_F_LOOP = 2
_F_STRAIGHT = 4


# --------------------------------------------------------------------------------------------
# construction kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_world(p0, R, D, Ac, A, cp, arc):  # pragma: no cover - compiled
    """World coefficients A = sqrt(D) Q Ac (Q the quaternion of R^T), control points, arc."""
    Rt = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Rt[i, j] = R[j, i]
    Q = _nb_quat_from_matrix(Rt)
    sd = math.sqrt(D)
    tmp = np.empty(4)
    for k in range(3):
        _nb_qmul(Q, Ac[k], tmp)
        for m in range(4):
            A[k, m] = sd * tmp[m]
    _nb_control_points(p0, A, cp)
    _nb_arc_bezier(A, arc)


@njit(cache=True)
def _nb_checks(Ac, lam):  # pragma: no cover - compiled
    """Warning flags of a canonical member: slow (near-cusp) speed, loop."""
    P = np.empty(6, np.complex128)
    _nb_hopf_power(Ac, P)
    p0 = P[0]
    p1 = P[1]
    p2 = P[2]
    q0 = P[3]
    q1 = P[4]
    q2 = P[5]
    w0 = p0 * q1 - p1 * q0
    w1 = 2.0 * (p0 * q2 - p2 * q0)
    w2 = p1 * q2 - p2 * q1
    smin = p0.real**2 + p0.imag**2 + q0.real**2 + q0.imag**2
    turn = 0.0
    for k in range(_X32.shape[0]):
        t = _X32[k]
        al = p0 + t * (p1 + t * p2)
        be = q0 + t * (q1 + t * q2)
        w = w0 + t * (w1 + t * w2)
        s = al.real**2 + al.imag**2 + be.real**2 + be.imag**2
        if s < smin:
            smin = s
        turn += _W32[k] * math.sqrt(w.real**2 + w.imag**2) / s
    turn *= 2.0
    a2 = p0 + p1 + p2
    b2 = q0 + q1 + q2
    s1 = a2.real**2 + a2.imag**2 + b2.real**2 + b2.imag**2
    if s1 < smin:
        smin = s1
    flags = 0
    if smin < SPEED_WARN * lam:
        flags |= _F_SLOW
    if turn >= math.pi:
        if _nb_self_approach(Ac):
            flags |= _F_LOOP
    return flags, smin


@njit(cache=True)
def _nb_self_approach(Ac):  # pragma: no cover - compiled
    """True if two points with arc separation >= LOOP_MIN_ARC L are closer than LOOP_RATIO
    times their separation (65 samples equally spaced in t)."""
    n = 65
    cp = np.empty((6, 3))
    arc = np.empty(6)
    _nb_control_points(np.zeros(3), Ac, cp)
    _nb_arc_bezier(Ac, arc)
    C = np.empty((6, 3))
    _nb_power5(cp, C)
    a = np.empty(6)
    # power coefficients of the arc-length quintic
    a[0] = arc[0]
    a[1] = 5.0 * (arc[1] - arc[0])
    a[2] = 10.0 * (arc[2] - 2.0 * arc[1] + arc[0])
    a[3] = 10.0 * (arc[3] - 3.0 * arc[2] + 3.0 * arc[1] - arc[0])
    a[4] = 5.0 * (arc[4] - 4.0 * arc[3] + 6.0 * arc[2] - 4.0 * arc[1] + arc[0])
    a[5] = arc[5] - 5.0 * arc[4] + 10.0 * arc[3] - 10.0 * arc[2] + 5.0 * arc[1] - arc[0]
    pts = np.empty((n, 3))
    ss = np.empty(n)
    for i in range(n):
        t = i / (n - 1.0)
        for d in range(3):
            pts[i, d] = C[0, d] + t * (
                C[1, d] + t * (C[2, d] + t * (C[3, d] + t * (C[4, d] + t * C[5, d])))
            )
        ss[i] = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5]))))
    L = ss[n - 1]
    # |r(s_j) - r(s_i)| changes at most by the arc-length change, so after a distance d
    # above the threshold the next candidate j can be (d - thr) / (1 + LOOP_RATIO) further
    for i in range(n):
        target = ss[i] + LOOP_MIN_ARC * L
        while target <= L:
            j = np.searchsorted(ss, target)
            if j < i + 3:
                j = i + 3
            if j >= n:
                break
            da = ss[j] - ss[i]
            dx = pts[j, 0] - pts[i, 0]
            dy = pts[j, 1] - pts[i, 1]
            dz = pts[j, 2] - pts[i, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            thr = LOOP_RATIO * da
            if d < thr:
                return True
            target = ss[j] + max((d - thr) / (1.0 + LOOP_RATIO), 1e-300)
            if j + 1 < n and target < ss[j + 1]:
                target = ss[j + 1]
    return False


@njit(cache=True)
def _nb_power5(cp, C):  # pragma: no cover - compiled
    """Power-basis coefficients C (6, 3) of the quintic Bezier curve with control points cp."""
    for d in range(3):
        b0 = cp[0, d]
        b1 = cp[1, d]
        b2 = cp[2, d]
        b3 = cp[3, d]
        b4 = cp[4, d]
        b5 = cp[5, d]
        C[0, d] = b0
        C[1, d] = 5.0 * (b1 - b0)
        C[2, d] = 10.0 * (b2 - 2.0 * b1 + b0)
        C[3, d] = 10.0 * (b3 - 3.0 * b2 + 3.0 * b1 - b0)
        C[4, d] = 5.0 * (b4 - 4.0 * b3 + 6.0 * b2 - 4.0 * b1 + b0)
        C[5, d] = b5 - 5.0 * b4 + 10.0 * b3 - 10.0 * b2 + 5.0 * b1 - b0


@njit(cache=True)
def _nb_g1(p0, t0, p1, t1, L, mode, psi0, psi2, nref, A, cp, arc, info, checks):  # pragma: no cover
    """One G1 PH quintic of arc length L; returns a status code (0 = ok)."""
    for k in range(3):
        if not (
            math.isfinite(p0[k])
            and math.isfinite(p1[k])
            and math.isfinite(t0[k])
            and math.isfinite(t1[k])
            and math.isfinite(nref[k])
        ):
            return _E_NONFINITE
    if not (math.isfinite(L) and math.isfinite(psi0) and math.isfinite(psi2)):
        return _E_NONFINITE
    if not L > 0.0:
        return _E_LENGTH
    n0 = math.sqrt(t0[0] ** 2 + t0[1] ** 2 + t0[2] ** 2)
    n1 = math.sqrt(t1[0] ** 2 + t1[1] ** 2 + t1[2] ** 2)
    if not (n0 > 0.0 and n1 > 0.0):
        return _E_ZERO_TANGENT
    u0 = np.empty(3)
    u1 = np.empty(3)
    for k in range(3):
        u0[k] = t0[k] / n0
        u1[k] = t1[k] / n1
    R = np.empty((3, 3))
    D, rule = _nb_canonical(p0, u0, p1, u1, nref, R)
    if rule == -1:
        return _E_SAME_POINTS
    if rule == -2:
        return _E_NORMAL
    lam = L / D
    info[_I_LAM] = lam
    info[_I_D] = D
    info[_I_FLAGS] = 0.0
    info[_I_ENERGY] = np.nan
    info[_I_AUX] = rule
    tc = np.empty(3)
    tf = np.empty(3)
    for i in range(3):
        tc[i] = R[i, 0] * u0[0] + R[i, 1] * u0[1] + R[i, 2] * u0[2]
        tf[i] = R[i, 0] * u1[0] + R[i, 1] * u1[1] + R[i, 2] * u1[2]
    Ac = np.empty((3, 4))
    if lam <= 1.0 + STRAIGHT_RTOL:
        if lam < 1.0 - STRAIGHT_RTOL:
            return _E_SHORT
        if 1.0 - tc[0] > STRAIGHT_ATOL or 1.0 - tf[0] > STRAIGHT_ATOL:
            return _E_STRAIGHT
        # the straight segment with uniform speed, |A|^2 = L / D_canonical = 1
        for k in range(3):
            Ac[k, 0] = 1.0
            Ac[k, 1] = 0.0
            Ac[k, 2] = 0.0
            Ac[k, 3] = 0.0
        _nb_world(p0, R, D, Ac, A, cp, arc)
        info[_I_PSI0] = np.nan
        info[_I_PSI2] = np.nan
        info[_I_ENERGY] = 0.0
        info[_I_SPEED] = D
        info[_I_FLAGS] = _F_STRAIGHT
        return _OK
    td = np.empty(16)
    _nb_prep(tc, tf, lam, td)
    P = np.empty(6, np.complex128)
    if mode == 1:
        dev = max(abs(tc[2]), abs(tf[2]))
        if dev > PLANAR_TOL:
            info[_I_AUX] = dev
            return _E_NOT_PLANAR
        ib, e = _nb_planar_best(td, Ac, P)
        h = 0.5 * math.pi
        psi0 = h if ib < 2 else 3.0 * h
        psi2 = h if ib % 2 == 0 else 3.0 * h
        info[_I_ENERGY] = e / D
    elif mode == 2:
        psi0, psi2, e, _ = _nb_minimise(0, td, GRID, STARTS, Ac, P)
        info[_I_ENERGY] = e / D
    rho = _nb_coeffs(td, math.cos(psi0), math.sin(psi0), math.cos(psi2), math.sin(psi2), Ac)
    if not rho > 0.0:
        return _E_ROOT
    _nb_world(p0, R, D, Ac, A, cp, arc)
    info[_I_PSI0] = psi0
    info[_I_PSI2] = psi2
    info[_I_SPEED] = rho * D
    if checks:
        flags, _smin = _nb_checks(Ac, lam)
        info[_I_FLAGS] = flags
    return _OK


@njit(cache=True)
def _nb_g1_batch(p0, t0, p1, t1, L, mode, psi, nref, A, cp, arc, info, status):  # pragma: no cover
    for n in range(L.shape[0]):
        status[n] = _nb_g1(
            p0[n],
            t0[n],
            p1[n],
            t1[n],
            L[n],
            mode,
            psi[n, 0],
            psi[n, 1],
            nref[n],
            A[n],
            cp[n],
            arc[n],
            info[n],
            True,
        )


@njit(cache=True)
def _nb_c1(p0, d0, p1, d1, mode, phi0, phi2, A, cp, arc, info):  # pragma: no cover - compiled
    """One C1 Hermite PH quintic; returns a status code."""
    for k in range(3):
        if not (
            math.isfinite(p0[k])
            and math.isfinite(p1[k])
            and math.isfinite(d0[k])
            and math.isfinite(d1[k])
        ):
            return _E_NONFINITE
    if not (math.isfinite(phi0) and math.isfinite(phi2)):
        return _E_NONFINITE
    td = np.empty(16)
    for which in range(2):
        d = d0 if which == 0 else d1
        nd = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        if not nd > 0.0:
            return _E_ZERO_TANGENT
        vx = d[0] / nd + 1.0
        vy = d[1] / nd
        vz = d[2] / nd
        nv = math.sqrt(vx * vx + vy * vy + vz * vz)
        sq = math.sqrt(nd)
        o = 4 * which
        if nv > 1e-12:
            td[o] = 0.0
            td[o + 1] = sq * vx / nv
            td[o + 2] = sq * vy / nv
            td[o + 3] = sq * vz / nv
        else:
            td[o] = 0.0
            td[o + 1] = 0.0
            td[o + 2] = 0.0
            td[o + 3] = sq
    for k in range(3):
        td[8 + k] = 120.0 * (p1[k] - p0[k]) - 15.0 * (d0[k] + d1[k])
    P = np.empty(6, np.complex128)
    if mode == 1:
        phi0, phi2, _, _ = _nb_minimise(1, td, 24, STARTS, A, P)
    _nb_c1_coeffs(td, math.cos(phi0), math.sin(phi0), math.cos(phi2), math.sin(phi2), A)
    _nb_control_points(p0, A, cp)
    _nb_arc_bezier(A, arc)
    info[_I_PSI0] = phi0
    info[_I_PSI2] = phi2
    info[_I_FLAGS] = 0.0
    return _OK


@njit(cache=True)
def _nb_c1_batch(p0, d0, p1, d1, mode, phi, A, cp, arc, info, status):  # pragma: no cover
    for n in range(p0.shape[0]):
        status[n] = _nb_c1(
            p0[n], d0[n], p1[n], d1[n], mode, phi[n, 0], phi[n, 1], A[n], cp[n], arc[n], info[n]
        )


# --------------------------------------------------------------------------------------------
# evaluation kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_bern5_scalar(c, t):  # pragma: no cover - compiled
    """Degree-5 Bernstein polynomial with scalar coefficients c (6,) at t."""
    s = 1.0 - t
    b0 = s * s * s * s * s
    b1 = 5.0 * t * s * s * s * s
    b2 = 10.0 * t * t * s * s * s
    b3 = 10.0 * t * t * t * s * s
    b4 = 5.0 * t * t * t * t * s
    b5 = t * t * t * t * t
    return b0 * c[0] + b1 * c[1] + b2 * c[2] + b3 * c[3] + b4 * c[4] + b5 * c[5]


@njit(cache=True)
def _nb_speed_from_arc(c, t):  # pragma: no cover - compiled
    """ds/dt from the arc-length Bernstein coefficients c (6,)."""
    s = 1.0 - t
    b0 = s * s * s * s
    b1 = 4.0 * t * s * s * s
    b2 = 6.0 * t * t * s * s
    b3 = 4.0 * t * t * t * s
    b4 = t * t * t * t
    return 5.0 * (
        b0 * (c[1] - c[0])
        + b1 * (c[2] - c[1])
        + b2 * (c[3] - c[2])
        + b3 * (c[4] - c[3])
        + b4 * (c[5] - c[4])
    )


@njit(cache=True)
def _nb_bezier5(cp, t, out):  # pragma: no cover - compiled
    s = 1.0 - t
    b0 = s * s * s * s * s
    b1 = 5.0 * t * s * s * s * s
    b2 = 10.0 * t * t * s * s * s
    b3 = 10.0 * t * t * t * s * s
    b4 = 5.0 * t * t * t * t * s
    b5 = t * t * t * t * t
    for d in range(3):
        out[d] = (
            b0 * cp[0, d]
            + b1 * cp[1, d]
            + b2 * cp[2, d]
            + b3 * cp[3, d]
            + b4 * cp[4, d]
            + b5 * cp[5, d]
        )


@njit(cache=True)
def _nb_invert(arc, s, t, lo, hi):  # pragma: no cover - compiled
    """Safeguarded Newton for arc(t) = s on [lo, hi] starting at t."""
    L = arc[5]
    tol = 4e-16 * L
    for _ in range(100):
        f = _nb_bern5_scalar(arc, t) - s
        if abs(f) <= tol:
            break
        if f > 0.0:
            hi = t
        else:
            lo = t
        d = _nb_speed_from_arc(arc, t)
        tn = t - f / d if d > 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - t) <= 1e-16:
            t = tn
            break
        t = tn
    return t


@njit(cache=True)
def _nb_params_sorted(arc, s, out):  # pragma: no cover - compiled
    """Parameters of increasing arc lengths s (n,) into out (warm-started Newton)."""
    L = arc[5]
    t = 0.0
    for k in range(s.shape[0]):
        sk = s[k]
        if sk <= 0.0:
            out[k] = 0.0
            continue
        if sk >= L:
            out[k] = 1.0
            t = 1.0
            continue
        g = t + (sk - _nb_bern5_scalar(arc, t)) / max(_nb_speed_from_arc(arc, t), 1e-300)
        if not (t < g < 1.0):
            g = 0.5 * (t + 1.0)
        t = _nb_invert(arc, sk, g, t, 1.0)
        out[k] = t


@njit(cache=True)
def _nb_arc_power(arc, a, b):  # pragma: no cover - compiled
    """Power coefficients a (6,) of s(t) and b (5,) of s'(t) = sigma(t) from Bernstein arc."""
    a[0] = arc[0]
    a[1] = 5.0 * (arc[1] - arc[0])
    a[2] = 10.0 * (arc[2] - 2.0 * arc[1] + arc[0])
    a[3] = 10.0 * (arc[3] - 3.0 * arc[2] + 3.0 * arc[1] - arc[0])
    a[4] = 5.0 * (arc[4] - 4.0 * arc[3] + 6.0 * arc[2] - 4.0 * arc[1] + arc[0])
    a[5] = arc[5] - 5.0 * arc[4] + 10.0 * arc[3] - 10.0 * arc[2] + 5.0 * arc[1] - arc[0]
    for k in range(5):
        b[k] = (k + 1.0) * a[k + 1]


@njit(cache=True)
def _nb_params_uniform(arc, s, out):  # pragma: no cover - compiled
    """Parameters of increasing arc lengths s (n,): inverse cubic-Hermite interpolation on 32
    knots, two branch-free Newton steps, then a safeguarded Newton where not converged."""
    n = s.shape[0]
    a = np.empty(6)
    b = np.empty(5)
    _nb_arc_power(arc, a, b)
    L = arc[5]
    K = 32
    tk = np.empty(K + 1)
    sk = np.empty(K + 1)
    gk = np.empty(K + 1)
    for j in range(K + 1):
        t = j / K
        tk[j] = t
        sk[j] = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5]))))
        sg = b[0] + t * (b[1] + t * (b[2] + t * (b[3] + t * b[4])))
        gk[j] = 1.0 / max(sg, 1e-12 * L)
    sk[0] = 0.0
    sk[K] = L
    j = 0
    k = 0
    while k < n:
        while j < K - 1 and s[k] > sk[j + 1]:
            j += 1
        k0 = k
        while k < n and (j == K - 1 or s[k] <= sk[j + 1]):
            k += 1
        ds = sk[j + 1] - sk[j]
        t0 = tk[j]
        dt = tk[j + 1] - tk[j]
        m0 = gk[j] * ds
        m1 = gk[j + 1] * ds
        inv = 1.0 / ds if ds > 0.0 else 0.0
        for m in range(k0, k):
            u = (s[m] - sk[j]) * inv
            u = min(max(u, 0.0), 1.0)
            u2 = u * u
            u3 = u2 * u
            h00 = 2.0 * u3 - 3.0 * u2 + 1.0
            h10 = u3 - 2.0 * u2 + u
            h01 = -2.0 * u3 + 3.0 * u2
            h11 = u3 - u2
            out[m] = h00 * t0 + h10 * m0 + h01 * (t0 + dt) + h11 * m1
    for _ in range(2):
        for m in range(n):
            t = min(max(out[m], 0.0), 1.0)
            f = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5])))) - s[m]
            sg = b[0] + t * (b[1] + t * (b[2] + t * (b[3] + t * b[4])))
            out[m] = min(max(t - f / max(sg, 1e-300), 0.0), 1.0)
    tol = 1e-15 * L
    for m in range(n):
        t = out[m]
        f = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5])))) - s[m]
        if not abs(f) <= tol:
            out[m] = _nb_invert(arc, s[m], 0.5, 0.0, 1.0)


@njit(cache=True)
def _nb_points(cp, arc, n, out):  # pragma: no cover - compiled
    """n points uniformly spaced in arc length into out (n, 3)."""
    L = arc[5]
    s = np.empty(n)
    for k in range(n):
        s[k] = L * k / (n - 1.0)
    s[n - 1] = L
    tt = np.empty(n)
    _nb_params_uniform(arc, s, tt)
    C = np.empty((6, 3))
    _nb_power5(cp, C)
    for k in range(n):
        t = tt[k]
        for d in range(3):
            out[k, d] = C[0, d] + t * (
                C[1, d] + t * (C[2, d] + t * (C[3, d] + t * (C[4, d] + t * C[5, d])))
            )
    for d in range(3):
        out[0, d] = cp[0, d]
        out[n - 1, d] = cp[5, d]


@njit(cache=True)
def _nb_points_batch(cp, arc, n, out):  # pragma: no cover - compiled
    for b in range(cp.shape[0]):
        _nb_points(cp[b], arc[b], n, out[b])


@njit(cache=True)
def _nb_energy_batch(A, out):  # pragma: no cover - compiled
    for b in range(A.shape[0]):
        out[b] = _nb_energy_of_coefficients(A[b])


@njit(cache=True)
def _nb_darboux_rule(H, a, b, out):  # pragma: no cover - compiled
    """int_a^b (r' x r'') / |r'|^2 dt into out (3,), 10-point rule; returns int |.| dt.

    H (5, 3): power coefficients of r'."""
    h = b - a
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    sabs = 0.0
    for k in range(_X10.shape[0]):
        t = a + h * _X10[k]
        r10 = H[0, 0] + t * (H[1, 0] + t * (H[2, 0] + t * (H[3, 0] + t * H[4, 0])))
        r11 = H[0, 1] + t * (H[1, 1] + t * (H[2, 1] + t * (H[3, 1] + t * H[4, 1])))
        r12 = H[0, 2] + t * (H[1, 2] + t * (H[2, 2] + t * (H[3, 2] + t * H[4, 2])))
        r20 = H[1, 0] + t * (2.0 * H[2, 0] + t * (3.0 * H[3, 0] + t * 4.0 * H[4, 0]))
        r21 = H[1, 1] + t * (2.0 * H[2, 1] + t * (3.0 * H[3, 1] + t * 4.0 * H[4, 1]))
        r22 = H[1, 2] + t * (2.0 * H[2, 2] + t * (3.0 * H[3, 2] + t * 4.0 * H[4, 2]))
        f = _W10[k] * h / (r10 * r10 + r11 * r11 + r12 * r12)
        cx = r11 * r22 - r12 * r21
        cy = r12 * r20 - r10 * r22
        cz = r10 * r21 - r11 * r20
        out[0] += f * cx
        out[1] += f * cy
        out[2] += f * cz
        sabs += f * math.sqrt(cx * cx + cy * cy + cz * cz)
    return sabs


@njit(cache=True)
def _nb_darboux(H, a, b, out):  # pragma: no cover - compiled
    """Adaptive int_a^b (r' x r'')/|r'|^2 dt (the turning vector) into out (3,), to ~1e-14 of
    the absolute turning int |kappa| ds (or to rounding where the integrand peaks)."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if not b > a:
        return
    sa = np.empty(256)
    sb = np.empty(256)
    sv = np.empty((256, 3))
    v = np.empty(3)
    vl = np.empty(3)
    vr = np.empty(3)
    est = _nb_darboux_rule(H, a, b, v)
    sa[0] = a
    sb[0] = b
    sv[0] = v
    n = 1
    while n > 0:
        n -= 1
        x0 = sa[n]
        x1 = sb[n]
        m = 0.5 * (x0 + x1)
        al = _nb_darboux_rule(H, x0, m, vl)
        ar = _nb_darboux_rule(H, m, x1, vr)
        err = 0.0
        for d in range(3):
            err = max(err, abs(vl[d] + vr[d] - sv[n, d]))
        if al + ar > est:
            est = al + ar
        if err <= 1e-14 * est or err <= 1e-14 * (al + ar) or x1 - x0 < 1e-12 or n >= 252:
            for d in range(3):
                out[d] += vl[d] + vr[d]
        else:
            sa[n] = x0
            sb[n] = m
            sv[n] = vl
            n += 1
            sa[n] = m
            sb[n] = x1
            sv[n] = vr
            n += 1


# --------------------------------------------------------------------------------------------
# numpy helpers
# --------------------------------------------------------------------------------------------


def _bernstein(n: int, t: np.ndarray) -> np.ndarray:
    """Bernstein basis of degree n at t (m,): (m, n + 1)."""
    s = 1.0 - t
    k = np.arange(n + 1)
    binom = np.array([math.comb(n, i) for i in range(n + 1)], dtype=np.float64)
    return binom * t[:, None] ** k * s[:, None] ** (n - k)


def _bezier(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Bezier curve with control points (..., m+1, 3) at t (n,): (..., n, 3)."""
    B = _bernstein(ctrl.shape[-2] - 1, t)
    return np.einsum("nk,...kd->...nd", B, ctrl)


#: Bernstein (degree 4) to power basis
_BERNSTEIN4_TO_POWER = np.array(
    [
        [1, 0, 0, 0, 0],
        [-4, 4, 0, 0, 0],
        [6, -12, 6, 0, 0],
        [-4, 12, -12, 4, 0],
        [1, -4, 6, -4, 1],
    ],
    dtype=np.float64,
)


def _power_hodograph(cp: np.ndarray) -> np.ndarray:
    """Power-basis coefficients (5, 3) of r'(t) from control points (6, 3)."""
    return _BERNSTEIN4_TO_POWER @ (5.0 * (cp[1:] - cp[:-1]))


def _warn_flags(flags: np.ndarray, info: np.ndarray, what: str = "curve") -> None:
    flags = np.asarray(flags).astype(np.int64)
    nslow = int(np.count_nonzero(flags & _F_SLOW))
    nloop = int(np.count_nonzero(flags & _F_LOOP))
    if nslow:
        lam = info[..., _I_LAM][(flags & _F_SLOW) != 0]
        where = "" if flags.ndim == 0 else f" ({nslow} of {flags.size} curves)"
        warnings.warn(
            f"near-degenerate {what}{where}: length / chord = {float(np.min(lam)):.12g} gives a "
            f"parametric speed below {SPEED_WARN:g} of its mean (end speeds vanish as the "
            "length approaches the chord, or a near cusp); curvature spikes there",
            CurveWarning,
            stacklevel=3,
        )
    if nloop:
        lam = info[..., _I_LAM][(flags & _F_LOOP) != 0]
        where = "" if flags.ndim == 0 else f" ({nloop} of {flags.size} curves)"
        warnings.warn(
            f"looping {what}{where}: length / chord = {float(np.max(lam)):.6g} makes the curve "
            "loop or nearly touch itself",
            CurveWarning,
            stacklevel=3,
        )


def _vec(value: object, name: str) -> np.ndarray:
    return as_array(value, name, trailing=(3,), unit="m" if name.startswith("p") else "")


def _g1_error(status: int, info: np.ndarray, args: dict, index: tuple | None) -> SoftshapeError:
    at = "" if not index else f" (batch index {index})"
    p0, t0, p1, t1, L = (args[k] for k in ("p0", "t0", "p1", "t1", "length"))
    if status == _E_NONFINITE:
        units = {"p0": " m", "p1": " m", "length": " m", "angles": " rad"}
        for k, v in args.items():
            if v is not None and not np.all(np.isfinite(v)):
                return SoftshapeError(
                    f"{k}{at} = {np.asarray(v).tolist()}{units.get(k, '')}: expected finite "
                    "numbers (no NaN or inf)"
                )
        return SoftshapeError(f"non-finite input{at}")
    if status == _E_LENGTH:
        return SoftshapeError(f"length{at} = {float(L)} m: expected a positive arc length")
    if status == _E_ZERO_TANGENT:
        name = "t0" if not np.linalg.norm(t0) > 0 else "t1"
        v = t0 if name == "t0" else t1
        return SoftshapeError(f"{name}{at} = {np.asarray(v).tolist()}: expected a non-zero vector")
    if status == _E_SAME_POINTS:
        return SoftshapeError(
            f"p0 = p1 = {np.asarray(p0).tolist()} m{at}: the end points must differ"
        )
    if status == _E_NORMAL:
        return SoftshapeError(
            f"normal{at} = {np.asarray(args['normal']).tolist()}: must not be parallel to the "
            "chord p1 - p0"
        )
    D = float(np.linalg.norm(np.asarray(p1) - np.asarray(p0)))
    if status == _E_SHORT:
        return SoftshapeError(
            f"length{at} = {float(L)} m is shorter than the chord |p1 - p0| = {D} m: no curve "
            "of that arc length joins the end points"
        )
    if status == _E_STRAIGHT:
        return SoftshapeError(
            f"length{at} = {float(L)} m equals the chord |p1 - p0| = {D} m: only the straight "
            "segment is feasible, but t0 and t1 are not both along p1 - p0"
        )
    if status == _E_NOT_PLANAR:
        return SoftshapeError(
            f"angles='planar'{at}: the data are not planar (out-of-plane tangent component "
            f"{float(info[_I_AUX]):.3g} in the canonical frame, tolerance {PLANAR_TOL:g}); use "
            "angles='optimal' or a pair (psi0, psi2)"
        )
    return SoftshapeError(f"no root of the length equation{at} (status {status})")


def _parse_angles(angles: object, batch: tuple[int, ...]) -> tuple[int, np.ndarray]:
    if isinstance(angles, str):
        if angles not in ("optimal", "planar"):
            raise SoftshapeError(
                f"angles = {angles!r}: expected 'optimal', 'planar' or a pair (psi0, psi2) [rad]"
            )
        return _MODES[angles], np.zeros((*batch, 2))
    a = as_array(angles, "angles", trailing=(2,), unit="rad")
    try:
        a = np.broadcast_to(a, (*batch, 2))
    except ValueError:
        raise SoftshapeError(
            f"angles has shape {a.shape}: expected (2,) or broadcastable to {(*batch, 2)}"
        ) from None
    return 0, a


# --------------------------------------------------------------------------------------------
# the class
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, repr=False, slots=True)
class PHQuintic:
    """A spatial PH quintic (or a batch of them), immutable.

    Do not call the constructor directly; use :meth:`g1`, :meth:`c1` or
    :meth:`from_coefficients`.

    Attributes
    ----------
    coefficients : ndarray, shape (..., 3, 4)
        Quaternion coefficients ``A0, A1, A2`` (scalar first) of
        ``A(t) = A0 (1-t)^2 + 2 A1 (1-t) t + A2 t^2``; ``r'(t) = A(t) i A*(t)`` in the world frame.
    control_points : ndarray, shape (..., 6, 3)
        Bezier control points ``p0 .. p5`` [m].
    angles : ndarray, shape (..., 2)
        Free angles ``(psi0, psi2)`` [rad] of a G1 curve in its canonical frame (``nan`` for the
        straight segment), or the phases ``(phi0, phi2)`` of a C1 curve.
    kind : str
        ``"g1"``, ``"c1"`` or ``"coefficients"``.
    """

    coefficients: np.ndarray
    control_points: np.ndarray
    angles: np.ndarray
    kind: str
    _arc: np.ndarray

    def __post_init__(self) -> None:
        for a in (self.coefficients, self.control_points, self.angles, self._arc):
            a.flags.writeable = False

    # ---------------------------------------------------------------- constructors

    @classmethod
    def g1(
        cls,
        p0: object,
        t0: object,
        p1: object,
        t1: object,
        length: object,
        *,
        angles: object = "optimal",
        normal: object = None,
    ) -> PHQuintic:
        """PH quintic with G1 Hermite data and prescribed arc length.

        Parameters
        ----------
        p0, p1 : array_like, shape (..., 3)
            End points [m].
        t0, t1 : array_like, shape (..., 3)
            End tangent directions (normalised here).
        length : float or array_like, shape (...)
            Arc length [m], at least ``|p1 - p0|``. Equal to the chord (relative tolerance
            1e-12) only the straight segment is feasible (then ``t0 = t1 = (p1 - p0)/|p1 - p0|``
            is required and the curve has uniform speed).
        angles : {"optimal", "planar"} or array_like, shape (2,) or (..., 2)
            ``"optimal"``: the global minimum of the bending energy ``int kappa^2 ds`` over the
            free angles; ``"planar"``: the lowest-energy of the four planar members (error if the
            data are not planar); or the free angles ``(psi0, psi2)`` [rad] themselves.
        normal : array_like, shape (..., 3), optional
            Roll reference of the canonical frame: ``e3`` is the unit component of ``normal``
            orthogonal to the chord (for planar data, pass their plane normal to fix the plane
            even for straight data). Default: ``e3 = unit(e1 x t0)`` (``t1`` if ``t0`` is along
            the chord, else a fixed coordinate axis). Matters only for given angles, and for
            ``"planar"`` when the data define no plane.

        Returns
        -------
        PHQuintic
            A single curve, or a batch with the broadcast batch shape of the inputs.

        Raises
        ------
        SoftshapeError
            Non-finite input, zero tangent, coincident end points, ``length < |p1 - p0|``,
            ``length == |p1 - p0|`` with tangents off the chord, non-planar data with
            ``angles="planar"``.

        Warns
        -----
        CurveWarning
            The parametric speed falls below 1e-2 of its mean (length barely above the chord
            with misaligned tangents, or a near cusp), or the curve loops.
        """
        # lean single-curve path
        if isinstance(angles, str):
            mode = _MODES.get(angles, -1)
            psi0 = psi2 = 0.0
        else:
            mode = -2
        p0a = np.asarray(p0, dtype=np.float64)
        t0a = np.asarray(t0, dtype=np.float64)
        p1a = np.asarray(p1, dtype=np.float64)
        t1a = np.asarray(t1, dtype=np.float64)
        single = (
            p0a.shape == (3,)
            and t0a.shape == (3,)
            and p1a.shape == (3,)
            and t1a.shape == (3,)
            and np.ndim(length) == 0
            and (normal is None or np.shape(normal) == (3,))
        )
        if single and mode == -2:
            a = np.asarray(angles, dtype=np.float64)
            if a.shape == (2,):
                mode = 0
                psi0 = float(a[0])
                psi2 = float(a[1])
        if single and mode >= 0:
            try:
                L = float(length)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise SoftshapeError(f"length = {length!r}: expected a number [m]") from None
            nref = _ZERO3 if normal is None else np.asarray(normal, dtype=np.float64)
            A = np.empty((3, 4))
            cp = np.empty((6, 3))
            arc = np.empty(6)
            info = np.empty(8)
            st = _nb_g1(p0a, t0a, p1a, t1a, L, mode, psi0, psi2, nref, A, cp, arc, info, True)
            if st:
                args = {
                    "p0": p0a,
                    "t0": t0a,
                    "p1": p1a,
                    "t1": t1a,
                    "length": L,
                    "angles": None if mode else np.array([psi0, psi2]),
                    "normal": None if normal is None else nref,
                }
                raise _g1_error(st, info, args, None)
            fl = int(info[_I_FLAGS])
            if fl & (_F_SLOW | _F_LOOP):
                _warn_flags(np.array(fl), info)
            return cls(A, cp, info[:2].copy(), "g1", arc)
        return cls._g1_batch(p0, t0, p1, t1, length, angles, normal)

    @classmethod
    def _g1_batch(cls, p0, t0, p1, t1, length, angles, normal) -> PHQuintic:
        p0 = _vec(p0, "p0")
        t0 = _vec(t0, "t0")
        p1 = _vec(p1, "p1")
        t1 = _vec(t1, "t1")
        L = as_array(length, "length", unit="m")
        nref = np.zeros(3) if normal is None else as_array(normal, "normal", trailing=(3,))
        try:
            batch = np.broadcast_shapes(
                p0.shape[:-1],
                t0.shape[:-1],
                p1.shape[:-1],
                t1.shape[:-1],
                L.shape,
                nref.shape[:-1],
            )
        except ValueError:
            raise SoftshapeError(
                f"p0 {p0.shape}, t0 {t0.shape}, p1 {p1.shape}, t1 {t1.shape}, length {L.shape}: "
                "batch shapes do not broadcast"
            ) from None
        mode, psi = _parse_angles(angles, batch)
        n = int(np.prod(batch, dtype=np.int64))
        flat = lambda a, tr: np.ascontiguousarray(  # noqa: E731
            np.broadcast_to(a, batch + tr).reshape((n, *tr))
        )
        P0, T0, P1, T1 = (flat(a, (3,)) for a in (p0, t0, p1, t1))
        Lf = flat(L, ())
        Nf = flat(nref, (3,))
        Pf = flat(psi, (2,))
        A = np.empty((n, 3, 4))
        cp = np.empty((n, 6, 3))
        arc = np.empty((n, 6))
        info = np.empty((n, 8))
        status = np.zeros(n, np.int64)
        if n:
            _nb_g1_batch(P0, T0, P1, T1, Lf, mode, Pf, Nf, A, cp, arc, info, status)
        bad = np.flatnonzero(status)
        if bad.size:
            k = int(bad[0])
            idx = np.unravel_index(k, batch) if batch else ()
            args = {
                "p0": P0[k],
                "t0": T0[k],
                "p1": P1[k],
                "t1": T1[k],
                "length": Lf[k],
                "angles": Pf[k],
                "normal": Nf[k] if normal is not None else None,
            }
            raise _g1_error(int(status[k]), info[k], args, tuple(int(i) for i in idx))
        flags = info[:, _I_FLAGS].astype(np.int64)
        if np.any(flags & (_F_SLOW | _F_LOOP)):
            _warn_flags(flags.reshape(batch), info.reshape((*batch, 8)))
        return cls(
            A.reshape((*batch, 3, 4)),
            cp.reshape((*batch, 6, 3)),
            info[:, :2].reshape((*batch, 2)).copy(),
            "g1",
            arc.reshape((*batch, 6)),
        )

    @classmethod
    def c1(
        cls,
        p0: object,
        d0: object,
        p1: object,
        d1: object,
        *,
        phases: object = "bv",
    ) -> PHQuintic:
        """C1 Hermite PH quintic (Farouki, Giannelli, Manni, Sestini 2008).

        ``A0 = sqrt|d0| n0 exp(i phi0)``, ``A2 = sqrt|d1| n1 exp(i phi2)`` with
        ``n = (0, dhat + e_x)/|dhat + e_x|`` (``k`` where ``dhat = -e_x``), and
        ``A1 = -3/4 (A0 + A2) + 1/4 sqrt|d| n_d`` with
        ``d = 120 (p1 - p0) - 15 (d0 + d1) + 5 (A0 i A2* + A2 i A0*)``.

        Parameters
        ----------
        p0, p1 : array_like, shape (..., 3)
            End points [m].
        d0, d1 : array_like, shape (..., 3)
            End derivative vectors ``r'(0), r'(1)`` [m] (not unit tangents).
        phases : "bv" or array_like, shape (2,) or (..., 2)
            ``"bv"``: the phases minimising ``|A1 - (A0 + A2)/2|^2`` (the choice of the published
            table); or ``(phi0, phi2)`` [rad].

        Returns
        -------
        PHQuintic
            ``angles`` holds the phases. The arc length depends on ``phi2 - phi0`` only.
        """
        p0 = _vec(p0, "p0")
        d0 = as_array(d0, "d0", trailing=(3,), unit="m")
        p1 = _vec(p1, "p1")
        d1 = as_array(d1, "d1", trailing=(3,), unit="m")
        try:
            batch = np.broadcast_shapes(p0.shape[:-1], d0.shape[:-1], p1.shape[:-1], d1.shape[:-1])
        except ValueError:
            raise SoftshapeError(
                f"p0 {p0.shape}, d0 {d0.shape}, p1 {p1.shape}, d1 {d1.shape}: batch shapes do "
                "not broadcast"
            ) from None
        if isinstance(phases, str):
            if phases != "bv":
                raise SoftshapeError(f"phases = {phases!r}: expected 'bv' or (phi0, phi2) [rad]")
            mode, phi = 1, np.zeros((*batch, 2))
        else:
            mode = 0
            phi = as_array(phases, "phases", trailing=(2,), unit="rad")
            try:
                phi = np.broadcast_to(phi, (*batch, 2))
            except ValueError:
                raise SoftshapeError(
                    f"phases has shape {phi.shape}: expected (2,) or (..., 2) matching {batch}"
                ) from None
        n = int(np.prod(batch, dtype=np.int64))
        flat = lambda a, tr: np.ascontiguousarray(  # noqa: E731
            np.broadcast_to(a, batch + tr).reshape((n, *tr))
        )
        P0, D0, P1, D1 = (flat(a, (3,)) for a in (p0, d0, p1, d1))
        F = flat(phi, (2,))
        A = np.empty((n, 3, 4))
        cp = np.empty((n, 6, 3))
        arc = np.empty((n, 6))
        info = np.empty((n, 8))
        status = np.zeros(n, np.int64)
        if n:
            _nb_c1_batch(P0, D0, P1, D1, mode, F, A, cp, arc, info, status)
        bad = np.flatnonzero(status)
        if bad.size:
            k = int(bad[0])
            name = "d0" if not np.linalg.norm(D0[k]) > 0 else "d1"
            v = D0[k] if name == "d0" else D1[k]
            raise SoftshapeError(f"{name} = {v.tolist()} m: expected a non-zero derivative vector")
        return cls(
            A.reshape((*batch, 3, 4)),
            cp.reshape((*batch, 6, 3)),
            info[:, :2].reshape((*batch, 2)).copy(),
            "c1",
            arc.reshape((*batch, 6)),
        )

    @classmethod
    def from_coefficients(
        cls, p0: object, coefficients: object, *, angles: object = None
    ) -> PHQuintic:
        """PH quintic from its start point and quaternion coefficients.

        Parameters
        ----------
        p0 : array_like, shape (..., 3)
            Start point [m].
        coefficients : array_like, shape (..., 3, 4)
            ``A0, A1, A2``, scalar first [sqrt(m)].
        angles : array_like, shape (..., 2), optional
            Stored as :attr:`angles` (default ``nan``).
        """
        p0 = _vec(p0, "p0")
        A = as_array(coefficients, "coefficients", trailing=(3, 4))
        try:
            batch = np.broadcast_shapes(p0.shape[:-1], A.shape[:-2])
        except ValueError:
            raise SoftshapeError(
                f"p0 {p0.shape} and coefficients {A.shape}: batch shapes do not broadcast"
            ) from None
        A = np.ascontiguousarray(np.broadcast_to(A, (*batch, 3, 4)))
        p0 = np.broadcast_to(p0, (*batch, 3))
        a0, a1, a2 = A[..., 0, :], A[..., 1, :], A[..., 2, :]
        d1 = i_product(a0, a0) / 5
        d2 = (i_product(a0, a1) + i_product(a1, a0)) / 10
        d3 = (i_product(a0, a2) + 4 * i_product(a1, a1) + i_product(a2, a0)) / 30
        d4 = (i_product(a1, a2) + i_product(a2, a1)) / 10
        d5 = i_product(a2, a2) / 5
        cp = p0[..., None, :] + np.cumsum(
            np.stack([np.zeros_like(d1), d1, d2, d3, d4, d5], axis=-2), axis=-2
        )
        s = [
            np.sum(a0 * a0, -1),
            np.sum(a0 * a1, -1),
            (2 * np.sum(a0 * a2, -1) + 4 * np.sum(a1 * a1, -1)) / 6,
            np.sum(a1 * a2, -1),
            np.sum(a2 * a2, -1),
        ]
        arc = np.cumsum(np.stack([np.zeros_like(s[0]), *s], axis=-1) / 5.0, axis=-1)
        if angles is None:
            ang = np.full((*batch, 2), np.nan)
        else:
            ang = np.broadcast_to(as_array(angles, "angles", trailing=(2,)), (*batch, 2)).copy()
        return cls(A, np.ascontiguousarray(cp), ang, "coefficients", np.ascontiguousarray(arc))

    # ---------------------------------------------------------------- basic properties

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape (``()`` for a single curve)."""
        return self._arc.shape[:-1]

    @property
    def ndim(self) -> int:
        """Number of batch axes."""
        return self._arc.ndim - 1

    @property
    def size(self) -> int:
        """Number of curves."""
        return int(np.prod(self.shape, dtype=np.int64))

    def __len__(self) -> int:
        if self.ndim == 0:
            raise TypeError("a single PHQuintic has no len(); it is not a batch")
        return self.shape[0]

    def __getitem__(self, index: object) -> PHQuintic:
        if self.ndim == 0:
            raise TypeError("a single PHQuintic is not subscriptable")
        idx = index if isinstance(index, tuple) else (index,)
        if any(i is Ellipsis for i in idx) or len(idx) > self.ndim:
            raise IndexError(f"index {index!r} does not address the batch axes {self.shape}")
        return PHQuintic(
            self.coefficients[idx],
            self.control_points[idx],
            self.angles[idx],
            self.kind,
            self._arc[idx],
        )

    def __iter__(self):
        for k in range(len(self)):
            yield self[k]

    def __repr__(self) -> str:
        if self.ndim == 0:
            return (
                f"PHQuintic(kind={self.kind!r}, length={float(self.length):.6g}, "
                f"start={self.control_points[0].tolist()}, end={self.control_points[5].tolist()})"
            )
        return f"PHQuintic(kind={self.kind!r}, batch shape={self.shape})"

    @property
    def length(self) -> np.ndarray:
        """Exact arc length [m] from the coefficients, shape (...) (a 0-d value if single)."""
        return self._arc[..., 5][()]

    @property
    def arc_coefficients(self) -> np.ndarray:
        """Bernstein coefficients (..., 6) of the arc-length function ``s(t)`` [m]."""
        return self._arc

    @property
    def start(self) -> np.ndarray:
        """Start point (..., 3) [m]."""
        return self.control_points[..., 0, :]

    @property
    def end(self) -> np.ndarray:
        """End point (..., 3) [m]."""
        return self.control_points[..., 5, :]

    # ---------------------------------------------------------------- evaluation

    @staticmethod
    def _t(t: object, name: str = "t") -> tuple[np.ndarray, bool]:
        ta = np.asarray(t, dtype=np.float64)
        scalar = ta.ndim == 0
        ta = ta.reshape(-1) if scalar else ta
        if ta.ndim != 1:
            raise SoftshapeError(f"{name} has shape {ta.shape}: expected a scalar or (n,)")
        if not np.all(np.isfinite(ta)):
            raise SoftshapeError(f"{name} = {ta.tolist()[:6]}: contains non-finite values")
        if ta.size and (ta.min() < -1e-12 or ta.max() > 1 + 1e-12):
            raise SoftshapeError(
                f"{name} in [{ta.min()}, {ta.max()}]: the curve parameter must lie in [0, 1]"
            )
        return np.clip(ta, 0.0, 1.0), scalar

    @staticmethod
    def _out(a: np.ndarray, scalar: bool, trailing: int) -> np.ndarray:
        """Drop the parameter axis (at -1 - trailing) for scalar input."""
        if not scalar:
            return a
        return np.take(a, 0, axis=a.ndim - 1 - trailing)

    def evaluate(self, t: object) -> np.ndarray:
        """Points ``r(t)`` [m].

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Parameters in ``[0, 1]`` (the same for every curve of a batch).

        Returns
        -------
        ndarray, shape (..., 3) for scalar ``t``, else (..., n, 3)
        """
        ta, sc = self._t(t)
        return self._out(_bezier(self.control_points, ta), sc, 1)

    __call__ = evaluate

    def hodograph(self, t: object) -> np.ndarray:
        """First derivative ``r'(t) = A(t) i A*(t)`` [m], shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        return self._out(hodograph_from_coefficients(self.coefficients, ta), sc, 1)

    def second_derivative(self, t: object) -> np.ndarray:
        """``r''(t)`` [m], shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        d2 = 20.0 * np.diff(self.control_points, n=2, axis=-2)
        return self._out(_bezier(d2, ta), sc, 1)

    def third_derivative(self, t: object) -> np.ndarray:
        """``r'''(t)`` [m], shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        d3 = 60.0 * np.diff(self.control_points, n=3, axis=-2)
        return self._out(_bezier(d3, ta), sc, 1)

    def speed(self, t: object) -> np.ndarray:
        """Parametric speed ``sigma(t) = |r'(t)| = |A(t)|^2`` [m], shape (..., [n])."""
        ta, sc = self._t(t)
        A = polynomial_from_coefficients(self.coefficients, ta)
        return self._out(np.einsum("...q,...q->...", A, A), sc, 0)

    def arc_length(self, t: object) -> np.ndarray:
        """Arc length ``s(t)`` [m] from ``r(0)``, shape (..., [n])."""
        ta, sc = self._t(t)
        return self._out(np.einsum("nk,...k->...n", _bernstein(5, ta), self._arc), sc, 0)

    def tangent(self, t: object) -> np.ndarray:
        """Unit tangent ``r'/|r'|``, shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        A = polynomial_from_coefficients(self.coefficients, ta)
        h = rotate(A, _EX)
        return self._out(h / np.einsum("...q,...q->...", A, A)[..., None], sc, 1)

    def curvature(self, t: object) -> np.ndarray:
        """Curvature vector ``kappa b = (r' x r'') / |r'|^3`` [1/m], shape (..., [n,] 3).

        This is ``t x dt/ds``, the bending part of the Darboux vector (the bending strain of a
        Kirchhoff rod); its norm is the curvature ``kappa`` and ``kappa n = kappa b x t``.
        """
        ta, sc = self._t(t)
        r1 = hodograph_from_coefficients(self.coefficients, ta)
        r2 = _bezier(20.0 * np.diff(self.control_points, n=2, axis=-2), ta)
        s = np.linalg.norm(r1, axis=-1)
        return self._out(np.cross(r1, r2) / (s**3)[..., None], sc, 1)

    def torsion(self, t: object) -> np.ndarray:
        """Torsion ``(r' x r'') . r''' / |r' x r''|^2`` [1/m], shape (..., [n]).

        ``nan`` where ``r' x r''`` vanishes to rounding (inflections, straight pieces).
        """
        ta, sc = self._t(t)
        r1 = hodograph_from_coefficients(self.coefficients, ta)
        r2 = _bezier(20.0 * np.diff(self.control_points, n=2, axis=-2), ta)
        r3 = _bezier(60.0 * np.diff(self.control_points, n=3, axis=-2), ta)
        c = np.cross(r1, r2)
        cc = np.einsum("...d,...d->...", c, c)
        ref = np.linalg.norm(r1, axis=-1) * np.linalg.norm(r2, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.einsum("...d,...d->...", c, r3) / cc
        tau = np.where(np.sqrt(cc) > 1e-10 * ref, tau, np.nan)
        return self._out(tau, sc, 0)

    def frames(self, t: object, *, normal0: object = None) -> np.ndarray:
        """Rotation-minimising frames (exact: the Euler-Rodrigues frame of the PH curve rotated
        about the tangent by the integrated twist).

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Parameters in ``[0, 1]``.
        normal0 : array_like, shape (3,) or (..., 3), optional
            First normal at ``t = 0`` (its component orthogonal to the start tangent is used).
            Default: the coordinate axis least aligned with the start tangent, orthogonalised.

        Returns
        -------
        ndarray, shape (..., [n,] 3, 3)
            Rotation matrices whose columns are ``(tangent, d1, d2)``: ``d1, d2`` are the
            rotation-minimising normals (``d1' . d2 = 0``), ``d2 = tangent x d1``.
        """
        ta, sc = self._t(t)
        A = self.coefficients
        batch = self.shape
        t0 = self.tangent(0.0)
        if normal0 is None:
            ax = np.argmin(np.abs(t0), axis=-1)
            n0 = np.eye(3)[ax]
        else:
            n0 = np.broadcast_to(as_array(normal0, "normal0", trailing=(3,)), (*batch, 3))
        n0 = n0 - np.sum(n0 * t0, axis=-1, keepdims=True) * t0
        nn = np.linalg.norm(n0, axis=-1, keepdims=True)
        if np.any(nn <= 1e-12):
            raise SoftshapeError("normal0 is parallel to the start tangent")
        n0 = n0 / nn
        A0 = A[..., 0, :]
        s0 = np.sum(A0 * A0, axis=-1, keepdims=True)
        e2 = rotate(A0, _EY) / s0
        e3 = rotate(A0, _EZ) / s0
        theta0 = np.arctan2(np.sum(n0 * e3, -1), np.sum(n0 * e2, -1))
        theta = theta0[..., None] + self._twist(ta)
        At = polynomial_from_coefficients(A, ta)  # (..., n, 4)
        st = np.einsum("...q,...q->...", At, At)[..., None]
        E1 = rotate(At, _EX) / st
        E2 = rotate(At, _EY) / st
        E3 = rotate(At, _EZ) / st
        c = np.cos(theta)[..., None]
        s = np.sin(theta)[..., None]
        d1 = c * E2 + s * E3
        d2 = -s * E2 + c * E3
        F = np.stack([E1, d1, d2], axis=-1)
        return self._out(F, sc, 2)

    def _twist(self, ta: np.ndarray) -> np.ndarray:
        """theta(t) = -int_0^t 2 (u v' - u' v - p q' + p' q) / sigma, shape (..., n)."""
        A = self.coefficients
        npan = 32
        edges = np.linspace(0.0, 1.0, npan + 1)

        def g(tt: np.ndarray) -> np.ndarray:
            # tt (..., m) broadcast against batch
            Aq = polynomial_from_coefficients(A, tt.reshape(-1))  # (..., m, 4)
            d = (
                2.0 * (A[..., 1, :] - A[..., 0, :])[..., None, :] * (1.0 - tt.reshape(-1))[:, None]
                + 2.0 * (A[..., 2, :] - A[..., 1, :])[..., None, :] * tt.reshape(-1)[:, None]
            )
            u, v, p, q = np.moveaxis(Aq, -1, 0)
            du, dv, dp, dq = np.moveaxis(d, -1, 0)
            num = u * dv - du * v - p * dq + dp * q
            return -2.0 * num / (u * u + v * v + p * p + q * q)

        # cumulative integral at panel edges
        nodes = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * _X8).reshape(-1)
        vals = g(nodes).reshape((*self.shape, npan, 8))
        panel = vals @ _W8 / npan
        cum = np.concatenate([np.zeros((*self.shape, 1)), np.cumsum(panel, axis=-1)], axis=-1)
        k = np.minimum((ta * npan).astype(np.int64), npan - 1)
        a = edges[k]
        h = ta - a
        sub = (a[:, None] + h[:, None] * _X8).reshape(-1)
        sv = g(sub).reshape((*self.shape, ta.size, 8))
        part = (sv @ _W8) * h
        return cum[..., k] + part

    def parameter_at(self, s: object) -> np.ndarray:
        """Parameters ``t`` with ``s(t) = s`` (safeguarded Newton on the quintic ``s(t)``).

        Parameters
        ----------
        s : float or array_like, shape (n,)
            Arc lengths [m] in ``[0, length]`` (for a batch: the same values for every curve,
            each within every curve's length).

        Returns
        -------
        ndarray, shape (..., [n])
        """
        sa = np.asarray(s, dtype=np.float64)
        sc = sa.ndim == 0
        sa = sa.reshape(-1) if sc else sa
        if sa.ndim != 1:
            raise SoftshapeError(f"s has shape {sa.shape}: expected a scalar or (n,)")
        if not np.all(np.isfinite(sa)):
            raise SoftshapeError("s contains non-finite values")
        L = self._arc[..., 5]
        if sa.size and (sa.min() < -1e-12 * np.max(L) or np.any(sa.max() > L * (1 + 1e-12))):
            raise SoftshapeError(
                f"s in [{sa.min()}, {sa.max()}] m: arc lengths must lie in [0, length] with "
                f"length = {np.min(L):.12g} m"
            )
        out = _np_parameter_at(self._arc, sa)
        return self._out(out, sc, 0)

    def position_at(self, s: object) -> np.ndarray:
        """Points at arc lengths ``s`` [m] from the start, shape (..., [n,] 3)."""
        t = np.asarray(self.parameter_at(s))
        B = _bernstein(5, t.reshape(-1)).reshape((*t.shape, 6))
        if t.ndim == self.ndim:  # scalar s
            return np.einsum("...k,...kd->...d", B, self.control_points)
        return np.einsum("...nk,...kd->...nd", B, self.control_points)

    def points(self, n: int) -> np.ndarray:
        """``n`` points uniformly spaced in arc length, from start to end, (..., n, 3) [m]."""
        n = int(n)
        if n < 2:
            raise SoftshapeError(f"n = {n}: expected at least 2 points")
        if self.ndim == 0:
            out = np.empty((n, 3))
            _nb_points(self.control_points, self._arc, n, out)
            return out
        cp = np.ascontiguousarray(self.control_points.reshape(-1, 6, 3))
        arc = np.ascontiguousarray(self._arc.reshape(-1, 6))
        out = np.empty((cp.shape[0], n, 3))
        _nb_points_batch(cp, arc, n, out)
        return out.reshape((*self.shape, n, 3))

    def bending_energy(self) -> np.ndarray:
        """``int kappa^2 ds`` [1/m] (multiply by ``EI / 2`` for the elastic energy), (...)."""
        A = np.ascontiguousarray(self.coefficients.reshape(-1, 3, 4))
        out = np.empty(A.shape[0])
        _nb_energy_batch(A, out)
        return out.reshape(self.shape)[()]

    def mean_curvature(self, s0: object = 0.0, s1: object = None) -> np.ndarray:
        """Mean curvature vector over an arc-length interval (corrected Eq. 40).

        ``kappa_eq = 1/(s1 - s0) int_{s0}^{s1} kappa b ds
        = 1/(s1 - s0) int_{t(s0)}^{t(s1)} (r' x r'') / |r'|^2 dt`` in the world frame [1/m].
        For a planar curve it is the turning angle over ``s1 - s0`` times the plane normal.

        Parameters
        ----------
        s0, s1 : float
            Arc lengths [m], ``0 <= s0 < s1 <= length`` (default: the whole curve).

        Returns
        -------
        ndarray, shape (..., 3)
        """
        L = self._arc[..., 5]
        Lmin = float(np.min(L))
        a = as_finite_float(s0, "s0", unit="m")
        b = None if s1 is None else as_finite_float(s1, "s1", unit="m")
        if b is None and not 0.0 <= a < Lmin:
            raise SoftshapeError(f"s0 = {a} m: expected 0 <= s0 < length = {Lmin:.12g} m")
        if b is not None and not (0.0 <= a < b <= Lmin * (1 + 1e-12)):
            raise SoftshapeError(
                f"s0 = {a} m, s1 = {b} m: expected 0 <= s0 < s1 <= length = {Lmin:.12g} m"
            )
        return self._integral_darboux(a, b, mean=True)

    def _integral_darboux(self, a: float, b: float | None, *, mean: bool) -> np.ndarray:
        cpf = self.control_points.reshape(-1, 6, 3)
        arcf = self._arc.reshape(-1, 6)
        out = np.empty((cpf.shape[0], 3))
        v = np.empty(3)
        for k in range(cpf.shape[0]):
            bk = arcf[k, 5] if b is None else min(b, arcf[k, 5])
            ta = 0.0 if a <= 0 else _np_parameter_at(arcf[k], np.array([a]))[0]
            tb = 1.0 if bk >= arcf[k, 5] else _np_parameter_at(arcf[k], np.array([bk]))[0]
            H = _power_hodograph(cpf[k])
            _nb_darboux(H, ta, tb, v)
            out[k] = v / (bk - a) if mean else v
        return out.reshape((*self.shape, 3))


def _np_parameter_at(arc: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Vectorised safeguarded Newton: t (..., n) with s(t) = s for arc (..., 6) and s
    broadcastable to (..., n)."""
    L = arc[..., 5:6]
    shape = np.broadcast_shapes((*arc.shape[:-1], 1), np.shape(s))
    s = np.minimum(np.broadcast_to(np.clip(s, 0.0, None), shape), L)
    t = s / L
    lo = np.zeros_like(t)
    hi = np.ones_like(t)
    d5 = 5.0 * np.diff(arc, axis=-1)  # Bernstein coefficients of s'(t), degree 4
    for _ in range(100):
        f = (
            np.einsum("...nk,...k->...n", _bernstein(5, t.reshape(-1)).reshape((*t.shape, 6)), arc)
            - s
        )
        done = np.abs(f) <= 4e-16 * L
        if np.all(done):
            break
        hi = np.where(f > 0, t, hi)
        lo = np.where(f <= 0, t, lo)
        d = np.einsum("...nk,...k->...n", _bernstein(4, t.reshape(-1)).reshape((*t.shape, 5)), d5)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = t - f / d
        tn = np.where((tn > lo) & (tn < hi), tn, 0.5 * (lo + hi))
        tn = np.where(done, t, tn)
        if np.all(np.abs(tn - t) <= 1e-16):
            t = tn
            break
        t = tn
    return t


# --------------------------------------------------------------------------------------------
# pure-numpy reference construction (tests)
# --------------------------------------------------------------------------------------------


def _np_g1_reference(p0, t0, p1, t1, length, psi0, psi2, normal=None) -> tuple[np.ndarray, ...]:
    """World coefficients and control points of a fixed-angle G1 curve, in plain numpy."""
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    t0 = np.asarray(t0, float) / np.linalg.norm(t0)
    t1 = np.asarray(t1, float) / np.linalg.norm(t1)
    D = float(np.linalg.norm(p1 - p0))
    e1 = (p1 - p0) / D
    if normal is not None:
        nv = np.asarray(normal, float)
        c = nv - (nv @ e1) * e1
    else:
        c = np.cross(e1, t0)
        if np.linalg.norm(c) <= 1e-12:
            c = np.cross(e1, t1)
            if np.linalg.norm(c) <= 1e-12:
                c = np.cross(e1, np.eye(3)[int(np.argmin(np.abs(e1)))])
    e3 = c / np.linalg.norm(c)
    e2 = np.cross(e3, e1)
    R = np.stack([e1, e2, e3])
    Ac, _ = _np_family_coefficients(
        R @ t0, R @ t1, float(length) / D, np.array(psi0), np.array(psi2)
    )
    Q = quaternion_from_matrix(R.T)
    A = np.sqrt(D) * multiply(Q, Ac)
    a0, a1, a2 = A
    steps = [
        i_product(a0, a0) / 5,
        (i_product(a0, a1) + i_product(a1, a0)) / 10,
        (i_product(a0, a2) + 4 * i_product(a1, a1) + i_product(a2, a0)) / 30,
        (i_product(a1, a2) + i_product(a2, a1)) / 10,
        i_product(a2, a2) / 5,
    ]
    cp = p0 + np.cumsum(np.vstack([np.zeros(3), *steps]), axis=0)
    return A, cp
