"""Fitting a PH spline of prescribed section lengths to an ordered point set.

:func:`fit_ph` finds the spline, clamped at the base (position and tangent), with one PH
quintic of prescribed arc length per section, that best fits ordered points (an object contour
arc, motion-capture markers, a desired shape given as points).

Parametrisation: per section, the end pose. The end point is ``p_{k+1} = p_k + l_k g(y)`` with
``g(y) = y / sqrt(1 + |y|^2)`` mapping ``R^3`` (``R^2`` in the plane) onto the open ball of
radius ``l_k``, the set of end points reachable with arc length ``l_k``; the end tangent is the
exponential map of two parameters about a reference direction (one angle in the plane).
Spatial fits also fit the two free angles of each section (the member of the PH family closest
to the data, not the energy-optimal one); planar fits use the lowest-energy planar candidate,
as the forward model of a planar robot does.

Two stages, both ``scipy.optimize.least_squares(method="lm")`` with analytic chain-rule
Jacobians (finite differences only of the control points with respect to the pose parameters):

1. correspondence by arc length: point ``j`` is matched to the curve point at arc length
   ``s_j`` (the data's cumulative chord length from the base scaled to the spline length, or
   given ``arc_lengths``), residual ``r(s_j) - q_j``;
2. (``refine``) orthogonal distance: each point is projected onto the spline (Newton), the
   residual is the component of ``r(t_j) - q_j`` normal to the curve (the full vector where the
   foot point is an end), so the fit minimises the sum of squared point-to-curve distances.

``rms_m`` and ``max_m`` are always point-to-curve (closest-point) distances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .._validation import SoftshapeError, as_array, as_unit_vector
from .angles import _nb_canonical, _nb_coeffs, _nb_minimise, _nb_prep
from .ph_quintic import _nb_g1, _nb_params_uniform, _nb_power5
from .ph_spline import PHSpline
from .quaternion import _nb_arc_bezier, _nb_control_points

__all__ = ["FitResult", "fit_ph"]

_FD = 1e-7  # relative forward-difference step of the pose parameters
_GMAX = 1.0 - 1e-9  # largest |g(y)|: keeps length / chord >= 1 + 1e-9
_ZMAX = 1.0 - 1e-6  # largest initial chord / length
_PREFER = 0.25  # weight of the energy-optimal member's data misfit in the angle search
_SEARCH_LAM = 1.05  # nearly straight sections (length / chord below this) start energy-optimal
_PLANAR_RTOL = 1e-9  # data within this fraction of their extent of a plane count as planar
_FOLD = 1e-2  # a section whose speed drops below this fraction of its mean has folded back
_STRAIGHT_RTOL = 1e-9  # data this close (of the length) to the base tangent line are straight


@dataclass(frozen=True)
class FitResult:
    """Result of :func:`fit_ph` (scipy-style).

    Attributes
    ----------
    curve : PHSpline
        The fitted spline.
    rms_m, max_m : float
        Root-mean-square and largest point-to-curve distance of the data [m].
    success : bool
        The least-squares solver converged.
    status : int
        Solver status of the last stage (``scipy.optimize.least_squares``), or -1 on failure.
    message : str
        Solver message.
    nit : int
        Jacobian evaluations (iterations), all stages.
    nfev : int
        Residual evaluations, all stages.
    residuals_m : ndarray, shape (N,)
        Point-to-curve distance of each data point [m].
    arc_lengths_m : ndarray, shape (N,)
        Arc length of each point's foot point on the curve [m].
    planar : bool
        Whether the fit was restricted to a plane.
    x : ndarray
        Final parameter vector.
    """

    curve: PHSpline
    rms_m: float
    max_m: float
    success: bool
    status: int
    message: str
    nit: int
    nfev: int
    residuals_m: np.ndarray = field(repr=False)
    arc_lengths_m: np.ndarray = field(repr=False)
    planar: bool = False
    x: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


# --------------------------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_chain(
    x, planar, pb, tb, lens, E, refs, nref, cand, checks, A, cp, arc, cand_out, poses, k0=0
):  # pragma: no cover - compiled
    """Build the chain of sections k0, k0 + 1, ... for parameters x; returns a status (0 = ok).

    poses (nsec + 1, 2, 3) receives the section end points and tangents; with k0 > 0 the
    start pose is read from poses[k0] and sections before k0 are left untouched."""
    nsec = lens.shape[0]
    if k0 == 0:
        p = pb.copy()
        t = tb.copy()
        poses[0, 0] = pb
        poses[0, 1] = tb
    else:
        p = poses[k0, 0].copy()
        t = poses[k0, 1].copy()
    p1 = np.empty(3)
    t1 = np.empty(3)
    info = np.empty(8)
    h = 0.5 * math.pi
    for k in range(k0, nsec):
        L = lens[k]
        psi0 = 0.0
        psi2 = 0.0
        mode = 0
        if planar:
            y0 = x[3 * k]
            y1 = x[3 * k + 1]
            f = 1.0 / math.sqrt(1.0 + y0 * y0 + y1 * y1)
            g = math.sqrt(y0 * y0 + y1 * y1) * f
            if g > _GMAX:
                f *= _GMAX / g
            ph = x[3 * k + 2]
            c = math.cos(ph)
            s = math.sin(ph)
            for d in range(3):
                p1[d] = p[d] + L * f * (y0 * E[0, d] + y1 * E[1, d])
                t1[d] = c * E[0, d] + s * E[1, d]
            if cand[k] < 0:
                mode = 1
            else:
                psi0 = h if cand[k] < 2 else 3.0 * h
                psi2 = h if cand[k] % 2 == 0 else 3.0 * h
            st = _nb_g1(p, t, p1, t1, L, mode, psi0, psi2, E[2], A[k], cp[k], arc[k], info, checks)
            if st != 0:
                return st
            cand_out[k] = (2 if info[0] > math.pi else 0) + (1 if info[1] > math.pi else 0)
        else:
            o = 7 * k
            y0 = x[o]
            y1 = x[o + 1]
            y2 = x[o + 2]
            yn = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
            f = 1.0 / math.sqrt(1.0 + yn * yn)
            if yn * f > _GMAX:
                f *= _GMAX / (yn * f)
            w1 = x[o + 3]
            w2 = x[o + 4]
            wn = math.sqrt(w1 * w1 + w2 * w2)
            if wn > 1e-300:
                cw = math.cos(wn)
                sw = math.sin(wn) / wn
            else:
                cw = 1.0
                sw = 1.0
            p1[0] = p[0] + L * f * y0
            p1[1] = p[1] + L * f * y1
            p1[2] = p[2] + L * f * y2
            for d in range(3):
                t1[d] = cw * refs[k, 0, d] + sw * (w1 * refs[k, 1, d] + w2 * refs[k, 2, d])
            psi0 = x[o + 5]
            psi2 = x[o + 6]
            st = _nb_g1(p, t, p1, t1, L, 0, psi0, psi2, nref[k], A[k], cp[k], arc[k], info, checks)
            if st != 0:
                return st
        for d in range(3):
            p[d] = p1[d]
            t[d] = t1[d]
            poses[k + 1, 0, d] = p1[d]
            poses[k + 1, 1, d] = t1[d]
    return 0


@njit(cache=True)
def _nb_angle_search(p, t, p1, t1, L, nref, q, s, G, extra):  # pragma: no cover - compiled
    """Free angles, among a G x G grid and the extra candidates (m, 2), whose member best
    matches points q at arc lengths s (the search runs in the canonical frame of the section)."""
    R = np.empty((3, 3))
    D, rule = _nb_canonical(p, t, p1, t1, nref, R)
    if rule < 0:
        return 0.0, 0.0
    M = q.shape[0]
    qc = np.empty((M, 3))
    sc = np.empty(M)
    for m in range(M):
        for i in range(3):
            qc[m, i] = (
                R[i, 0] * (q[m, 0] - p[0]) + R[i, 1] * (q[m, 1] - p[1]) + R[i, 2] * (q[m, 2] - p[2])
            ) / D
        sc[m] = s[m] / D
    tc = np.empty(3)
    tf = np.empty(3)
    for i in range(3):
        tc[i] = R[i, 0] * t[0] + R[i, 1] * t[1] + R[i, 2] * t[2]
        tf[i] = R[i, 0] * t1[0] + R[i, 1] * t1[1] + R[i, 2] * t1[2]
    td = np.empty(16)
    _nb_prep(tc, tf, L / D, td)
    A = np.empty((3, 4))
    cp = np.empty((6, 3))
    arc = np.empty(6)
    C = np.empty((6, 3))
    c = np.empty(3)
    c1 = np.empty(3)
    c2 = np.empty(3)
    tt = np.empty(M)
    z = np.zeros(3)
    best = np.inf
    bx = 0.0
    by = 0.0
    step = 2.0 * math.pi / G
    for ic in range(G * G + extra.shape[0]):
        if ic < G * G:
            x = (ic // G) * step
            y = (ic % G) * step
        else:
            x = extra[ic - G * G, 0]
            y = extra[ic - G * G, 1]
        if _nb_coeffs(td, math.cos(x), math.sin(x), math.cos(y), math.sin(y), A) <= 0.0:
            continue
        _nb_control_points(z, A, cp)
        _nb_arc_bezier(A, arc)
        _nb_params_uniform(arc, sc, tt)
        _nb_power5(cp, C)
        e = 0.0
        for m in range(M):
            _nb_eval012(C, tt[m], c, c1, c2)
            for d in range(3):
                e += (c[d] - qc[m, d]) ** 2
        if ic >= G * G:
            # the extra candidates (the energy-optimal member) are preferred unless a grid
            # member matches the data clearly better: smooth shapes are near energy-optimal,
            # and near the straight limit folded members match points almost as well
            e *= _PREFER
        if e < best:
            best = e
            bx = x
            by = y
    return bx, by


@njit(cache=True)
def _nb_basis5(t, B):  # pragma: no cover - compiled
    s = 1.0 - t
    B[0] = s * s * s * s * s
    B[1] = 5.0 * t * s * s * s * s
    B[2] = 10.0 * t * t * s * s * s
    B[3] = 10.0 * t * t * t * s * s
    B[4] = 5.0 * t * t * t * t * s
    B[5] = t * t * t * t * t


@njit(cache=True)
def _nb_eval012(C, t, c, c1, c2):  # pragma: no cover - compiled
    """Point, first and second derivative at t from power coefficients C (6, 3)."""
    for d in range(3):
        c[d] = C[0, d] + t * (C[1, d] + t * (C[2, d] + t * (C[3, d] + t * (C[4, d] + t * C[5, d]))))
        c1[d] = C[1, d] + t * (
            2.0 * C[2, d] + t * (3.0 * C[3, d] + t * (4.0 * C[4, d] + t * 5.0 * C[5, d]))
        )
        c2[d] = 2.0 * C[2, d] + t * (6.0 * C[3, d] + t * (12.0 * C[4, d] + t * 20.0 * C[5, d]))


@njit(cache=True)
def _nb_res1(cp, arc, starts, sloc, q, planar, E, tloc, r):  # pragma: no cover - compiled
    """Arc-length correspondence residuals (data sorted by arc length, section k owning rows
    starts[k]:starts[k+1]); writes the local parameters into tloc."""
    nsec = cp.shape[0]
    C = np.empty((6, 3))
    c = np.empty(3)
    c1 = np.empty(3)
    c2 = np.empty(3)
    for k in range(nsec):
        a = starts[k]
        b = starts[k + 1]
        if b <= a:
            continue
        _nb_params_uniform(arc[k], sloc[a:b], tloc[a:b])
        _nb_power5(cp[k], C)
        for j in range(a, b):
            _nb_eval012(C, tloc[j], c, c1, c2)
            if planar:
                dx = c[0] - q[j, 0]
                dy = c[1] - q[j, 1]
                dz = c[2] - q[j, 2]
                r[2 * j] = dx * E[0, 0] + dy * E[0, 1] + dz * E[0, 2]
                r[2 * j + 1] = dx * E[1, 0] + dy * E[1, 1] + dz * E[1, 2]
            else:
                for d in range(3):
                    r[3 * j + d] = c[d] - q[j, d]


@njit(cache=True)
def _nb_project(cp, q, tg):  # pragma: no cover - compiled
    """Closest points: Newton on (r(t) - q) . r'(t) = 0 over the global parameter tg (in/out);
    returns an array (N,) with 1 where the foot point is an end of the spline."""
    nsec = cp.shape[0]
    C = np.empty((nsec, 6, 3))
    for k in range(nsec):
        _nb_power5(cp[k], C[k])
    c = np.empty(3)
    c1 = np.empty(3)
    c2 = np.empty(3)
    end = np.zeros(q.shape[0], np.int64)
    for j in range(q.shape[0]):
        tt = min(max(tg[j], 0.0), float(nsec))
        k = min(int(tt), nsec - 1)
        u = tt - k
        at_end = False
        for _ in range(40):
            _nb_eval012(C[k], u, c, c1, c2)
            f = 0.0
            g1 = 0.0
            g2 = 0.0
            for d in range(3):
                dd = c[d] - q[j, d]
                f += dd * c1[d]
                g1 += c1[d] * c1[d]
                g2 += dd * c2[d]
            fp = g1 + g2
            if fp < 0.1 * g1:
                fp = g1
            du = -f / fp
            if du > 0.25:
                du = 0.25
            elif du < -0.25:
                du = -0.25
            u += du
            at_end = False
            if u < 0.0:
                if k > 0:
                    k -= 1
                    u += 1.0
                else:
                    u = 0.0
                    at_end = True
            elif u > 1.0:
                if k < nsec - 1:
                    k += 1
                    u -= 1.0
                else:
                    u = 1.0
                    at_end = True
            if abs(du) < 1e-14 or (at_end and abs(du) < 1e-3):
                break
        tg[j] = k + u
        if at_end or (k == 0 and u == 0.0) or (k == nsec - 1 and u == 1.0):
            end[j] = 1
    return end


@njit(cache=True)
def _nb_res2(cp, q, tg, end, planar, E, r, Pm, Aref):  # pragma: no cover - compiled
    """Orthogonal-distance residuals at foot points tg: r = Pm d with d = r(t) - q and Pm
    (N, 2, 3) the rows onto which d is projected (written here): the curve's normal plane
    (spatial: 2 rows; planar: the in-plane normal, 1 row), or the unit vector along d where
    the foot point is an end of the curve."""
    nsec = cp.shape[0]
    C = np.empty((nsec, 6, 3))
    for k in range(nsec):
        _nb_power5(cp[k], C[k])
    c = np.empty(3)
    c1 = np.empty(3)
    c2 = np.empty(3)
    dv = np.empty(3)
    T = np.empty(3)
    rp = 1 if planar else 2
    for j in range(q.shape[0]):
        k = min(int(tg[j]), nsec - 1)
        u = tg[j] - k
        _nb_eval012(C[k], u, c, c1, c2)
        nt = math.sqrt(c1[0] ** 2 + c1[1] ** 2 + c1[2] ** 2)
        for d in range(3):
            T[d] = c1[d] / nt
            dv[d] = c[d] - q[j, d]
            Pm[j, 0, d] = 0.0
            Pm[j, 1, d] = 0.0
        if end[j] != 0:
            if planar:  # in-plane part of d
                a = dv[0] * E[2, 0] + dv[1] * E[2, 1] + dv[2] * E[2, 2]
                for d in range(3):
                    dv[d] -= a * E[2, d]
            nd = math.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
            if nd > 0.0:
                for d in range(3):
                    Pm[j, 0, d] = dv[d] / nd
        elif planar:
            n = E[2]
            Pm[j, 0, 0] = n[1] * T[2] - n[2] * T[1]
            Pm[j, 0, 1] = n[2] * T[0] - n[0] * T[2]
            Pm[j, 0, 2] = n[0] * T[1] - n[1] * T[0]
        else:
            # n1 = the part of the point's fixed reference vector Aref[j] orthogonal to T (so
            # that the basis of the normal plane varies smoothly during the solve), n2 = T x n1;
            # the reference is set on first use from the axis least aligned with T
            k0 = Aref[j, 0] * T[0] + Aref[j, 1] * T[1] + Aref[j, 2] * T[2]
            n1x = Aref[j, 0] - k0 * T[0]
            n1y = Aref[j, 1] - k0 * T[1]
            n1z = Aref[j, 2] - k0 * T[2]
            nn = math.sqrt(n1x * n1x + n1y * n1y + n1z * n1z)
            if not nn > 0.3:
                ax = abs(T[0])
                ay = abs(T[1])
                az = abs(T[2])
                if ax <= ay and ax <= az:
                    n1x, n1y, n1z = 0.0, T[2], -T[1]
                elif ay <= az:
                    n1x, n1y, n1z = -T[2], 0.0, T[0]
                else:
                    n1x, n1y, n1z = T[1], -T[0], 0.0
                nn = math.sqrt(n1x * n1x + n1y * n1y + n1z * n1z)
                Aref[j, 0] = n1x / nn
                Aref[j, 1] = n1y / nn
                Aref[j, 2] = n1z / nn
            n1x /= nn
            n1y /= nn
            n1z /= nn
            Pm[j, 0, 0] = n1x
            Pm[j, 0, 1] = n1y
            Pm[j, 0, 2] = n1z
            Pm[j, 1, 0] = T[1] * n1z - T[2] * n1y
            Pm[j, 1, 1] = T[2] * n1x - T[0] * n1z
            Pm[j, 1, 2] = T[0] * n1y - T[1] * n1x
        for a in range(rp):
            r[rp * j + a] = Pm[j, a, 0] * dv[0] + Pm[j, a, 1] * dv[1] + Pm[j, a, 2] * dv[2]
        if end[j] != 0:
            nd = math.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
            r[rp * j] = nd
            for a in range(1, rp):
                r[rp * j + a] = 0.0


@njit(cache=True)
def _nb_jac(x, planar, pb, tb, lens, E, refs, nref, cand, sec, tloc, stage, end, T, J):
    """Jacobian of the stage-1 (stage=1, local params tloc, section sec) or stage-2 (stage=2,
    global params tloc, projection rows T (N, 2, 3) from _nb_res2) residuals."""
    nsec = lens.shape[0]
    npar = x.shape[0]
    per = 3 if planar else 7
    N = sec.shape[0]
    A = np.empty((nsec, 3, 4))
    cp0 = np.empty((nsec, 6, 3))
    arc0 = np.empty((nsec, 6))
    cpP = np.empty((nsec, 6, 3))
    arcP = np.empty((nsec, 6))
    cout = np.empty(nsec, np.int64)
    poses = np.empty((nsec + 1, 2, 3))
    _nb_chain(x, planar, pb, tb, lens, E, refs, nref, cand, False, A, cp0, arc0, cout, poses)
    # per point: section, local parameter, basis, hodograph / speed
    B = np.empty((N, 6))
    hs = np.empty((N, 3))
    ks = np.empty(N, np.int64)
    C = np.empty((6, 3))
    c = np.empty(3)
    c1 = np.empty(3)
    c2 = np.empty(3)
    for k in range(nsec):
        _nb_power5(cp0[k], C)
        for j in range(N):
            if stage == 1:
                kj = sec[j]
                u = tloc[j]
            else:
                kj = min(int(tloc[j]), nsec - 1)
                u = tloc[j] - kj
            if kj != k:
                continue
            ks[j] = kj
            _nb_basis5(u, B[j])
            _nb_eval012(C, u, c, c1, c2)
            s2 = c1[0] ** 2 + c1[1] ** 2 + c1[2] ** 2
            s = math.sqrt(s2)
            for d in range(3):
                hs[j, d] = c1[d] / s  # r'(t) / sigma(t) = unit tangent
    # finite differences of the control points and arc-length coefficients, all parameters:
    # Dm[k, m, c, i] with c = 0..2 the coordinates and c = 3 the arc length
    xp = x.copy()
    posesP = np.empty_like(poses)
    Dm = np.zeros((nsec, 6, 4, npar))
    for i in range(npar):
        owner = i // per
        # forward differences (the Jacobian only steers the solver; 1e-7 relative is ample)
        hi = _FD * max(1.0, abs(x[i]))
        xp[i] = x[i] + hi
        hi = xp[i] - x[i]
        inv = 1.0 / hi
        posesP[owner] = poses[owner]
        _nb_chain(
            xp, planar, pb, tb, lens, E, refs, nref, cand, False, A, cpP, arcP, cout, posesP, owner
        )
        xp[i] = x[i]
        for k in range(owner, nsec):
            for m in range(6):
                for d in range(3):
                    Dm[k, m, d, i] = (cpP[k, m, d] - cp0[k, m, d]) * inv
                Dm[k, m, 3, i] = (arcP[k, m] - arc0[k, m]) * inv
    V = np.empty((4, npar))
    rp = (1 if planar else 2) if stage == 2 else (2 if planar else 3)
    for j in range(N):
        k = ks[j]
        for c in range(4):
            for i in range(npar):
                V[c, i] = 0.0
        for m in range(6):
            b = B[j, m]
            for c in range(4):
                for i in range(npar):
                    V[c, i] += b * Dm[k, m, c, i]
        if stage == 2:
            for a in range(rp):
                for i in range(npar):
                    J[rp * j + a, i] = (
                        T[j, a, 0] * V[0, i] + T[j, a, 1] * V[1, i] + T[j, a, 2] * V[2, i]
                    )
            continue
        # d/dtheta r(t(s)) = dr/dtheta|_t + r'(t) dt/dtheta, dt/dtheta = -ds/dtheta / sigma
        for i in range(npar):
            v0 = V[0, i] - hs[j, 0] * V[3, i]
            v1 = V[1, i] - hs[j, 1] * V[3, i]
            v2 = V[2, i] - hs[j, 2] * V[3, i]
            if planar:
                J[2 * j, i] = v0 * E[0, 0] + v1 * E[0, 1] + v2 * E[0, 2]
                J[2 * j + 1, i] = v0 * E[1, 0] + v1 * E[1, 1] + v2 * E[1, 2]
            else:
                J[3 * j, i] = v0
                J[3 * j + 1, i] = v1
                J[3 * j + 2, i] = v2


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _min_speed_ratio(cp: np.ndarray, arc: np.ndarray) -> float:
    """Smallest ratio of parametric speed to its mean over the sections (65 samples each)."""
    t = np.linspace(0.0, 1.0, 65)
    out = np.inf
    for k in range(cp.shape[0]):
        h = 5.0 * np.diff(cp[k], axis=0)
        s = 1.0 - t
        B = np.stack([s**4, 4 * s**3 * t, 6 * s**2 * t**2, 4 * s * t**3, t**4], axis=1)
        sp = np.linalg.norm(B @ h, axis=1)
        out = min(out, float(np.min(sp)) / max(float(arc[k, 5]), 1e-300))
    return out


def _orthonormal(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.eye(3)[int(np.argmin(np.abs(r)))]
    u = a - (a @ r) * r
    u /= np.linalg.norm(u)
    return u, np.cross(r, u)


def _best_plane(q: np.ndarray, pb: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit normal (orthogonal to tb) of the plane through pb containing tb that best fits q,
    and the largest distance of the points from it."""
    u, v = _orthonormal(tb)
    d = q - pb
    M = np.stack([d @ u, d @ v], axis=1)
    _w, V = np.linalg.eigh(M.T @ M)
    n = V[0, 0] * u + V[1, 0] * v
    n /= np.linalg.norm(n)
    return n, float(np.max(np.abs(d @ n))) if len(d) else 0.0


def _chord_arc_lengths(q: np.ndarray, pb: np.ndarray, Ltot: float) -> np.ndarray:
    """Cumulative chord length from the base, scaled to Ltot.

    Chords are taken on a decimated polyline (about 32 segments; every point if there are
    fewer) so that noise on dense data does not inflate them; points between the decimated
    ones get arc lengths interpolated in their index.
    """
    N = q.shape[0]
    stride = max(1, N // 32)
    idx = np.unique(np.concatenate([np.arange(0, N, stride), [N - 1]]))
    poly = np.vstack([pb, q[idx]])
    c = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    if not c[-1] > 0:
        raise SoftshapeError("points: all data coincide with the base position")
    # index of the base is -1 (one step before the first point)
    s_idx = np.interp(np.arange(N), idx, c[1:])
    return s_idx * (Ltot / c[-1])


def _interp_polyline(sd: np.ndarray, pts: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(s, sd, pts[:, d]) for d in range(3)], axis=-1)


def fit_ph(
    points: object,
    lengths: object,
    *,
    base_position: object,
    base_tangent: object,
    planar: bool | None = None,
    normal: object = None,
    arc_lengths: object = None,
    refine: bool | None = None,
    initial: PHSpline | None = None,
    max_nfev: int = 200,
    ftol: float = 1e-8,
    xtol: float = 1e-12,
) -> FitResult:
    """Fit a PH spline of prescribed section lengths, clamped at the base, to ordered points.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Ordered data points from the base towards the tip [m].
    lengths : array_like, shape (n,)
        Arc length of each section [m].
    base_position : array_like, shape (3,)
        Start point of the spline [m] (clamped).
    base_tangent : array_like, shape (3,)
        Start tangent (clamped, normalised here).
    planar : bool, optional
        Restrict the spline to a plane through the base containing the base tangent (the plane
        ``normal`` or the best-fitting such plane). Default: planar if the data lie in such a
        plane to 1e-9 of their extent.
    normal : array_like, shape (3,), optional
        Plane normal for planar fits (its component orthogonal to ``base_tangent``).
    arc_lengths : array_like, shape (N,), optional
        Arc length along the spline of each point (e.g. marker positions) [m]. Default: the
        cumulative chord length of base + points, scaled to the total length (the data are
        assumed to run from the base to the tip).
    refine : bool, optional
        Run the orthogonal-distance stage after the arc-length stage. Default: ``True`` without
        ``arc_lengths`` (the correspondence is only approximate), ``False`` with them.
    initial : PHSpline, optional
        Initial guess (e.g. the previous fit when tracking a moving robot): its section end
        poses and free angles. Default: poses from the data polyline, angles from a search.
    max_nfev : int
        Residual evaluations allowed per stage.
    ftol, xtol : float
        Tolerances of the solver (``scipy.optimize.least_squares``): relative reduction of the
        sum of squares (the default 1e-8 gives the optimal sum of squares to about 1e-7;
        zero-residual fits converge quadratically to rounding) and relative step (also used as
        ``gtol``).

    Returns
    -------
    FitResult
        ``curve`` (a :class:`PHSpline`), ``rms_m``, ``max_m`` (point-to-curve distances),
        ``success``, ``message``, ``nit``, ``nfev``, ...
    """
    from scipy.optimize import least_squares  # lazy: keeps `import softshape.curves` light

    q = as_array(points, "points", shape=(None, 3), unit="m")
    lens = as_array(lengths, "lengths", shape=(None,), unit="m")
    pb = as_array(base_position, "base_position", shape=(3,), unit="m")
    tb = as_unit_vector(as_array(base_tangent, "base_tangent", shape=(3,)), "base_tangent")
    nsec = lens.shape[0]
    N = q.shape[0]
    if nsec < 1:
        raise SoftshapeError("lengths: expected at least one section")
    if np.any(lens <= 0):
        raise SoftshapeError(f"lengths = {lens.tolist()} m: expected positive section lengths")
    if N < 2:
        raise SoftshapeError(f"points has {N} rows: expected at least 2 data points")
    Ltot = float(np.sum(lens))
    breaks = np.concatenate([[0.0], np.cumsum(lens)])
    # data arc lengths
    if arc_lengths is None:
        sd = _chord_arc_lengths(q, pb, Ltot)
    else:
        sd = as_array(arc_lengths, "arc_lengths", shape=(N,), unit="m")
        if np.any(sd < 0) or np.any(sd > Ltot * (1 + 1e-12)):
            raise SoftshapeError(
                f"arc_lengths in [{sd.min()}, {sd.max()}] m: expected values in [0, {Ltot}] m"
            )
        sd = np.clip(sd, 0.0, Ltot)
    if refine is None:
        refine = arc_lengths is None
    # exactly straight data (a robot at rest): the straight spline, which the family of curved
    # members only approaches as length / chord -> 1
    off = (q - pb) - np.outer((q - pb) @ tb, tb)
    if float(np.max(np.linalg.norm(off, axis=1))) <= _STRAIGHT_RTOL * Ltot and np.all(
        (q - pb) @ tb >= -_STRAIGHT_RTOL * Ltot
    ):
        P = pb + np.outer(breaks, tb)
        curve = PHSpline.g1_chain(P, np.tile(tb, (nsec + 1, 1)), lens)
        along = np.clip((q - pb) @ tb, 0.0, Ltot)
        dist = np.linalg.norm(q - (pb + np.outer(along, tb)), axis=1)
        return FitResult(
            curve=curve,
            rms_m=float(np.sqrt(np.mean(dist**2))),
            max_m=float(np.max(dist)),
            success=True,
            status=0,
            message="the data are straight along base_tangent: the straight spline",
            nit=0,
            nfev=0,
            residuals_m=dist,
            arc_lengths_m=along,
            planar=True,
            x=np.zeros(0),
        )
    # plane
    extent = max(float(np.max(np.linalg.norm(q - pb, axis=1))), 1e-300)
    if normal is not None:
        nv = as_array(normal, "normal", shape=(3,))
        nv = nv - (nv @ tb) * tb
        if not np.linalg.norm(nv) > 1e-9 * max(np.linalg.norm(normal), 1e-300):
            raise SoftshapeError(f"normal = {list(normal)}: must not be parallel to base_tangent")
        nplane = nv / np.linalg.norm(nv)
        dev = float(np.max(np.abs((q - pb) @ nplane)))
    else:
        nplane, dev = _best_plane(q, pb, tb)
    if planar is None:
        planar = dev <= _PLANAR_RTOL * extent
    planar = bool(planar)
    E = np.stack([tb, np.cross(nplane, tb), nplane])  # rows e_a, e_b, n
    # initial poses from the polyline (base prepended) at the breaks
    spoly = np.concatenate([[0.0], sd])
    ppoly = np.vstack([pb, q])
    order = np.argsort(spoly, kind="stable")
    spoly, ppoly = spoly[order], ppoly[order]
    keep = np.concatenate([[True], np.diff(spoly) > 0])
    spoly, ppoly = spoly[keep], ppoly[keep]
    if planar:
        ppoly = pb + ((ppoly - pb) @ E[:2].T) @ E[:2]
    P0 = _interp_polyline(spoly, ppoly, breaks)
    P0[0] = pb
    w = 0.1 * float(np.min(lens))
    T0 = np.empty((nsec + 1, 3))
    T0[0] = tb
    for k in range(1, nsec + 1):
        a = _interp_polyline(spoly, ppoly, np.array([max(breaks[k] - w, 0.0)]))[0]
        b = _interp_polyline(spoly, ppoly, np.array([min(breaks[k] + w, Ltot)]))[0]
        d = b - a
        T0[k] = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else T0[k - 1]
    ang0 = None
    if initial is not None:
        if not isinstance(initial, PHSpline) or initial.ndim != 0:
            raise SoftshapeError("initial: expected a single PHSpline")
        if initial.n_sections != nsec:
            raise SoftshapeError(
                f"initial has {initial.n_sections} sections: expected {nsec} (lengths)"
            )
        P0 = np.asarray(initial.evaluate(np.arange(nsec + 1.0)))
        T0 = np.asarray(initial.tangent(np.arange(nsec + 1.0)))
        P0[0] = pb
        T0[0] = tb
        ang0 = np.asarray(initial.angles)
    # parameters
    per = 3 if planar else 7
    x0 = np.zeros(per * nsec)
    refs = np.zeros((nsec, 3, 3))
    nref = np.zeros((nsec, 3))
    pprev = pb.copy()
    tprev = tb.copy()
    for k in range(nsec):
        z = (P0[k + 1] - pprev) / lens[k]
        if planar:
            z = E[:2] @ z
        zn = np.linalg.norm(z)
        if zn >= _ZMAX:  # the chord must stay shorter than the section
            z *= _ZMAX / zn
            zn = _ZMAX
        y = z / math.sqrt(1.0 - zn * zn)
        pnext = pprev + lens[k] * (y / math.sqrt(1 + y @ y)) @ (E[:2] if planar else np.eye(3))
        t1 = T0[k + 1]
        if planar:
            x0[3 * k : 3 * k + 2] = y
            x0[3 * k + 2] = math.atan2(t1 @ E[1], t1 @ E[0])
        else:
            u, v = _orthonormal(t1)
            refs[k] = np.stack([t1, u, v])
            x0[7 * k : 7 * k + 3] = y
            R = np.empty((3, 3))
            _nb_canonical(pprev, tprev, pnext, t1, np.zeros(3), R)
            nref[k] = R[2]
            if ang0 is not None and np.all(np.isfinite(ang0[k])):
                # the initial spline's angles, in the default canonical frame = this one
                x0[7 * k + 5 : 7 * k + 7] = ang0[k]
                pprev, tprev = pnext, t1
                continue
            # free angles: the member closest to this section's data among a coarse grid and
            # the energy-optimal member (which arcs and rod shapes are close to); nearly
            # straight sections start from the energy-optimal member (the others are folded)
            D = float(np.linalg.norm(pnext - pprev))
            td = np.empty(16)
            _nb_prep(R @ tprev, R @ t1, lens[k] / D, td)
            po0, po2, _, _ = _nb_minimise(
                0, td, 16, 4, np.empty((3, 4)), np.empty(6, np.complex128)
            )
            m = np.flatnonzero((sd >= breaks[k]) & (sd <= breaks[k + 1]))
            if m.size and lens[k] / D > _SEARCH_LAM:
                m = m[np.unique(np.linspace(0, m.size - 1, min(m.size, 12)).astype(np.int64))]
                psi0, psi2 = _nb_angle_search(
                    pprev,
                    tprev,
                    pnext,
                    t1,
                    float(lens[k]),
                    nref[k],
                    np.ascontiguousarray(q[m]),
                    np.clip(sd[m] - breaks[k], 0.0, lens[k]),
                    8,
                    np.array([[po0, po2]]),
                )
            else:
                psi0, psi2 = po0, po2
            x0[7 * k + 5] = psi0
            x0[7 * k + 6] = psi2
        pprev, tprev = pnext, t1
    # work on the data sorted by arc length: each section's points are then contiguous
    perm = np.argsort(sd, kind="stable")
    qs = np.ascontiguousarray(q[perm])
    ss = sd[perm]
    sec = np.minimum(np.searchsorted(breaks, ss, side="right") - 1, nsec - 1).astype(np.int64)
    starts = np.searchsorted(sec, np.arange(nsec + 1)).astype(np.int64)
    sloc = np.clip(ss - breaks[sec], 0.0, lens[sec])
    tloc = np.clip(sloc / lens[sec], 0.0, 1.0)
    mres = (2 if planar else 3) * N
    if mres < x0.size:
        raise SoftshapeError(
            f"points has {N} rows: too few for {x0.size} fit parameters ({nsec} sections)"
        )
    state = {"nfev": 0, "njev": 0}
    A = np.empty((nsec, 3, 4))
    cp = np.empty((nsec, 6, 3))
    arc = np.empty((nsec, 6))
    cout = np.empty(nsec, np.int64)
    poses = np.empty((nsec + 1, 2, 3))
    big = 10.0 * Ltot
    free = np.full(nsec, -1, np.int64)
    cand = np.full(nsec, -1, np.int64)

    def build(x: np.ndarray, c_in: np.ndarray) -> int:
        return _nb_chain(
            x, planar, pb, tb, lens, E, refs, nref, c_in, False, A, cp, arc, cout, poses
        )

    def choose(x: np.ndarray) -> bool:
        """Planar: the lowest-energy candidates at x; True if they changed."""
        if not planar or build(x, free):
            return False
        changed = bool(np.any(cout != cand))
        cand[:] = cout
        return changed

    choose(x0)

    # ---- stage 1: arc-length correspondence (on at most ~100 points when it only
    # initialises the refinement)
    stride = max(1, math.ceil(N / 100)) if refine else 1
    sub = np.unique(np.concatenate([np.arange(0, N, stride), [N - 1]]))
    q1 = np.ascontiguousarray(qs[sub])
    sec1 = sec[sub]
    sloc1 = np.ascontiguousarray(sloc[sub])
    tloc1 = np.ascontiguousarray(tloc[sub])
    starts1 = np.searchsorted(sec1, np.arange(nsec + 1)).astype(np.int64)
    mres1 = (2 if planar else 3) * sub.size
    if mres1 < x0.size:
        q1, sec1, sloc1, tloc1, starts1, mres1 = qs, sec, sloc, tloc, starts, mres
    tol1 = 1e-6 if refine else ftol

    last1 = {"x": None}

    def fun1(x: np.ndarray) -> np.ndarray:
        state["nfev"] += 1
        r = np.empty(mres1)
        last1["x"] = None
        if build(x, cand):
            r[:] = big
            return r
        _nb_res1(cp, arc, starts1, sloc1, q1, planar, E, tloc1, r)
        last1["x"] = x.copy()
        return r

    Tdummy = np.zeros((q1.shape[0], 2, 3))
    enddummy = np.zeros(q1.shape[0], np.int64)

    def jac1(x: np.ndarray) -> np.ndarray:
        state["njev"] += 1
        J = np.empty((mres1, x.size), order="F")
        if last1["x"] is None or not np.array_equal(x, last1["x"]):
            if build(x, cand):
                J[:] = 0.0
                return J
            _nb_res1(cp, arc, starts1, sloc1, q1, planar, E, tloc1, np.empty(mres1))
        _nb_jac(x, planar, pb, tb, lens, E, refs, nref, cand, sec1, tloc1, 1, enddummy, Tdummy, J)
        return J

    def solve(fun, jac, x, tl):
        try:
            res = least_squares(
                fun, x, jac=jac, method="lm", ftol=tl, xtol=xtol, gtol=xtol, max_nfev=max_nfev
            )
        except (ValueError, np.linalg.LinAlgError) as e:  # pragma: no cover - defensive
            return x, -1, f"least_squares failed: {e}", False, np.inf
        return res.x, int(res.status), str(res.message), bool(res.success), float(res.cost)

    x = x0
    for _ in range(4):
        x, status, message, success, _cost = solve(fun1, jac1, x, tol1)
        if not choose(x):
            break
    build(x, cand)
    # foot points: start from the correspondences
    _nb_res1(cp, arc, starts, sloc, qs, planar, E, tloc, np.empty(mres))
    tg = sec + tloc
    end = _nb_project(cp, qs, tg)
    # ---- stage 2: orthogonal distance
    if refine:
        Pm = np.empty((N, 2, 3))
        Aref = np.zeros((N, 3))
        m2 = (1 if planar else 2) * N

        last = {"x": None}

        def fun2(x: np.ndarray) -> np.ndarray:
            state["nfev"] += 1
            r = np.empty(m2)
            last["x"] = None
            if build(x, cand):
                r[:] = big
                return r
            end[:] = _nb_project(cp, qs, tg)
            _nb_res2(cp, qs, tg, end, planar, E, r, Pm, Aref)
            last["x"] = x.copy()
            return r

        def jac2(x: np.ndarray) -> np.ndarray:
            state["njev"] += 1
            J = np.empty((m2, x.size), order="F")
            if last["x"] is None or not np.array_equal(x, last["x"]):
                if build(x, cand):
                    J[:] = 0.0
                    return J
                end[:] = _nb_project(cp, qs, tg)
                _nb_res2(cp, qs, tg, end, planar, E, np.empty(m2), Pm, Aref)
            _nb_jac(x, planar, pb, tb, lens, E, refs, nref, cand, sec, tg, 2, end, Pm, J)
            return J

        x1 = x.copy()
        cand1 = cand.copy()
        build(x1, cand1)
        slow1 = _min_speed_ratio(cp, arc)
        cost1 = 0.5 * float(np.sum(fun2(x) ** 2))
        ok1 = success
        for _ in range(4):
            x2, status, message, success, cost2 = solve(fun2, jac2, x, ftol)
            if cost2 <= cost1:
                x = x2
            success = success and ok1
            if not choose(x):
                break
        build(x, cand)
        # distances alone cannot see a section folding back on itself (cusps, near-zero
        # speed); keep the arc-length fit if the refinement produced one
        if _min_speed_ratio(cp, arc) < min(_FOLD, slow1):
            # back to the arc-length correspondence, now on all points to full tolerance
            x = x1
            cand[:] = cand1
            q1, sec1, sloc1, tloc1, starts1, mres1 = qs, sec, sloc, tloc, starts, mres
            Tdummy = np.zeros((N, 2, 3))
            enddummy = np.zeros(N, np.int64)
            x, status, message, success, _cost = solve(fun1, jac1, x, ftol)
            build(x, cand)
            message = (
                "refinement rejected (it folded a section back on itself); arc-length fit: "
                + message
            )
        tg = sec + tloc
        _nb_res1(cp, arc, starts, sloc, qs, planar, E, tloc, np.empty(mres))
        tg = sec + tloc
        end = _nb_project(cp, qs, tg)
    # final curve through the public constructors (same kernels, same candidates)
    poses_p = poses[:, 0].copy()
    poses_t = poses[:, 1].copy()
    if planar:
        curve = PHSpline.g1_chain(poses_p, poses_t, lens, angles="planar", normal=nplane)
    else:
        # express the fitted angles in the default canonical frames (roll from the section
        # tangents): rolling e3 by gamma about e1 shifts both angles by -gamma
        angles = x.reshape(nsec, 7)[:, 5:7].copy()
        for k in range(nsec):
            Rd = np.empty((3, 3))
            Rf = np.empty((3, 3))
            _nb_canonical(poses_p[k], poses_t[k], poses_p[k + 1], poses_t[k + 1], np.zeros(3), Rd)
            _nb_canonical(poses_p[k], poses_t[k], poses_p[k + 1], poses_t[k + 1], nref[k], Rf)
            gamma = math.atan2(float(np.cross(Rd[2], Rf[2]) @ Rd[0]), float(Rd[2] @ Rf[2]))
            angles[k] -= gamma
        angles = np.mod(angles, 2.0 * np.pi)
        curve = PHSpline.g1_chain(poses_p, poses_t, lens, angles=angles)
        if not np.allclose(curve.control_points, cp, rtol=0, atol=1e-9 * Ltot):
            # (not expected) keep the fit frames
            angles = np.mod(x.reshape(nsec, 7)[:, 5:7], 2.0 * np.pi)
            curve = PHSpline.g1_chain(poses_p, poses_t, lens, angles=angles, normal=nref)
    cpc = np.ascontiguousarray(curve.control_points)
    _nb_project(cpc, qs, tg)
    tgc = np.clip(tg, 0, nsec)
    dist_s = np.linalg.norm(curve.evaluate(tgc) - qs, axis=1)
    sfoot_s = curve.arc_length(tgc)
    dist = np.empty(N)
    sfoot = np.empty(N)
    dist[perm] = dist_s
    sfoot[perm] = sfoot_s
    return FitResult(
        curve=curve,
        rms_m=float(np.sqrt(np.mean(dist**2))),
        max_m=float(np.max(dist)),
        success=success,
        status=status,
        message=message,
        nit=state["njev"],
        nfev=state["nfev"],
        residuals_m=dist,
        arc_lengths_m=sfoot,
        planar=planar,
        x=x,
    )
