"""Numba kernels of the PH quintic constructions: one G1 curve of prescribed arc length (free
angles given, planar best or energy-optimal), one C1 Hermite curve, their batch loops, and the
warning checks (near-cusp speed, loops) of a canonical member.

The kernels return integer status codes (``_OK`` or an ``_E_*`` code, turned into errors by
:mod:`softshape.curves._ph_build`) and fill an info vector (``_I_*`` layout, ``_F_*`` flags).
"""

from __future__ import annotations

import math

import numpy as np

from .._geometry_nb import qmul_into as _nb_qmul
from .._geometry_nb import quaternion_from_matrix as _nb_quat_from_matrix
from .._kernel_cache import njit
from .._sort_nb import searchsorted_left
from ._angle_kernels import (
    _nb_c1_coeffs,
    _nb_canonical,
    _nb_coeffs,
    _nb_hopf_cross,
    _nb_hopf_power,
    _nb_prep,
)
from ._angle_search_kernels import GRID, STARTS, _nb_minimise, _nb_planar_best
from ._ph_eval import _nb_arc_power, _nb_power5
from .quaternion import _nb_arc_bezier, _nb_control_points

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

_X32, _W32 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(32))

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
    p0, p1, p2, q0, q1, q2 = P[0], P[1], P[2], P[3], P[4], P[5]
    w0, w1, w2 = _nb_hopf_cross(P)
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
    a = np.empty(6)  # power coefficients of the arc-length quintic
    _nb_arc_power(arc, a, np.empty(5))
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
            j = searchsorted_left(ss, target)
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
    if not math.isfinite(L):
        return _E_NONFINITE
    if mode == 0 and not (math.isfinite(psi0) and math.isfinite(psi2)):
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
    elif mode == 2 or mode == 3:
        # mode 3: the same optimum from a warm start (psi0, psi2; nan: the anchor only)
        psi0, psi2, e, _ = _nb_minimise(
            np.int64(0), td, np.int64(GRID), np.int64(STARTS), Ac, P, psi0, psi2, mode == 3
        )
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
            np.bool_(True),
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
        phi0, phi2, _, _ = _nb_minimise(
            np.int64(1), td, np.int64(24), np.int64(STARTS), A, P, 0.0, 0.0, False
        )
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
