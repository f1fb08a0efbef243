"""Numba kernels of :func:`softshape.curves.fit_ph`: the section chain as a function of the fit
parameters, the residuals of the two least-squares stages, their Jacobian, foot points, and the
free-angle search of the initial guess.

Layout of the fit parameters ``x``, per section ``k``: planar ``(y0, y1, phi)`` (end point
``p + L g(y)`` in the plane, end tangent angle ``phi`` in it), spatial
``(y0, y1, y2, w1, w2, psi0, psi2)`` (end point ``p + L g(y)``, end tangent the exponential map
of ``(w1, w2)`` about the reference direction, free angles); ``g(y) = y / sqrt(1 + |y|^2)``.
"""

from __future__ import annotations

import math

import numpy as np

from .._kernel_cache import njit
from ._angle_kernels import _nb_canonical, _nb_coeffs, _nb_prep
from ._ph_eval import _nb_basis5, _nb_params_uniform, _nb_power5
from ._ph_kernels import _nb_g1
from .quaternion import _nb_arc_bezier, _nb_control_points

_FD = 1e-7  # relative forward-difference step of the pose parameters
_GMAX = 1.0 - 1e-9  # largest |g(y)|: keeps length / chord >= 1 + 1e-9
_PREFER = 0.25  # weight of the energy-optimal member's data misfit in the angle search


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
        for d in range(3):
            poses[0, 0, d] = pb[d]
            poses[0, 1, d] = tb[d]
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
        mode = np.int64(0)  # not a literal: one compiled _nb_g1 for every caller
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
            st = _nb_g1(
                p, t, p1, t1, L, mode, psi0, psi2, nref[k], A[k], cp[k], arc[k], info, checks
            )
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


@njit(cache=True, inline="always")
def _nb_power5_sections(cp):  # pragma: no cover - compiled
    """Power-basis coefficients (nsec, 6, 3) of every section's control points cp (nsec, 6, 3)."""
    C = np.empty((cp.shape[0], 6, 3))
    for k in range(cp.shape[0]):
        _nb_power5(cp[k], C[k])
    return C


@njit(cache=True)
def _nb_project(cp, q, tg):  # pragma: no cover - compiled
    """Closest points: Newton on (r(t) - q) . r'(t) = 0 over the global parameter tg (in/out);
    returns an array (N,) with 1 where the foot point is an end of the spline."""
    nsec = cp.shape[0]
    C = _nb_power5_sections(cp)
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
    C = _nb_power5_sections(cp)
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
    _nb_chain(
        x,
        planar,
        pb,
        tb,
        lens,
        E,
        refs,
        nref,
        cand,
        np.bool_(False),
        A,
        cp0,
        arc0,
        cout,
        poses,
        np.int64(0),
    )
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
        for a in range(2):
            for d in range(3):
                posesP[owner, a, d] = poses[owner, a, d]
        _nb_chain(
            xp,
            planar,
            pb,
            tb,
            lens,
            E,
            refs,
            nref,
            cand,
            np.bool_(False),
            A,
            cpP,
            arcP,
            cout,
            posesP,
            owner,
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
