"""Compiled kernels of the contact statics (numba): the point-force compliance of a rod
equilibrium and the positions of a rod solution at query arc lengths.

The compliance integrates the variational equations of ``_compliance.py`` by Heun's rule for
the 9x9 fundamental matrix and one 9x3 forced solution only; the response to a force at
``s_j`` is the forced solution up to ``s_j`` carried on by the fundamental matrix beyond it
(the same discrete recursion as one column per force, at a cost independent of the number of
forces). The design and the measured speed are in ``docs/contact.md``.
"""

from __future__ import annotations

import numpy as np

from .._geometry_nb import matrix_from_quaternion, qmul_pure
from .._kernel_cache import njit
from .._sort_nb import searchsorted_left, sort_unique

__all__ = [
    "compliance_blocks_nb",
    "hermite_positions_nb",
    "new_candidates_nb",
    "station_fields_nb",
    "violation_nb",
]


@njit(cache=True)
def _coefficients(Rk, mk, nk, kinv, A, C, Sm):  # pragma: no cover - compiled
    """The 9x9 coefficient matrix of the variational equations at one station (fills ``A``;
    ``C``, ``Sm`` (3, 3) scratch)."""
    for a in range(9):
        for b in range(9):
            A[a, b] = 0.0
    # C = R diag(kinv) R^T
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += Rk[a, c] * kinv[c] * Rk[b, c]
            C[a, b] = acc
    # C [m]x
    Sm[0, 0], Sm[0, 1], Sm[0, 2] = 0.0, -mk[2], mk[1]
    Sm[1, 0], Sm[1, 1], Sm[1, 2] = mk[2], 0.0, -mk[0]
    Sm[2, 0], Sm[2, 1], Sm[2, 2] = -mk[1], mk[0], 0.0
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += C[a, c] * Sm[c, b]
            A[a, b] = acc
            A[a, 3 + b] = C[a, b]
    d0, d1, d2 = Rk[0, 2], Rk[1, 2], Rk[2, 2]
    nd = nk[0] * d0 + nk[1] * d1 + nk[2] * d2
    d3 = (d0, d1, d2)
    for a in range(3):
        for b in range(3):
            A[3 + a, b] = (nd if a == b else 0.0) - d3[a] * nk[b]
    # -[d3]x
    A[6, 1], A[6, 2] = d2, -d1
    A[7, 0], A[7, 2] = -d2, d0
    A[8, 0], A[8, 1] = d1, -d0


@njit(cache=True)
def _heun_rhs(A, Y, out):  # pragma: no cover - compiled
    """``out = A @ Y`` for the sparsity of the variational equations (9x9 times 9xC); the
    columns 6-8 (a base displacement, which nothing feeds back) have zero rate."""
    C = Y.shape[1]
    for c in range(C):
        if 6 <= c < 9:
            for a in range(9):
                out[a, c] = 0.0
            continue
        for a in range(3):
            acc = 0.0
            for b in range(6):
                acc += A[a, b] * Y[b, c]
            out[a, c] = acc
        for a in range(3, 9):
            out[a, c] = A[a, 0] * Y[0, c] + A[a, 1] * Y[1, c] + A[a, 2] * Y[2, c]


@njit(cache=True)
def _solve_small(A, B):  # pragma: no cover - compiled
    """``A^-1 B`` by Gaussian elimination with partial pivoting (A square, small); None-free:
    returns an array of NaN when ``A`` is singular."""
    n = A.shape[0]
    C = B.shape[1]
    a = A.copy()
    x = B.copy()
    for k in range(n):
        piv = k
        big = abs(a[k, k])
        for r in range(k + 1, n):
            if abs(a[r, k]) > big:
                big = abs(a[r, k])
                piv = r
        if not big > 0.0:
            x[:] = np.nan
            return x
        if piv != k:
            for c in range(n):
                a[k, c], a[piv, c] = a[piv, c], a[k, c]
            for c in range(C):
                x[k, c], x[piv, c] = x[piv, c], x[k, c]
        for r in range(k + 1, n):
            f = a[r, k] / a[k, k]
            if f != 0.0:
                for c in range(k, n):
                    a[r, c] -= f * a[k, c]
                for c in range(C):
                    x[r, c] -= f * x[k, c]
    for k in range(n - 1, -1, -1):
        for c in range(C):
            acc = x[k, c]
            for r in range(k + 1, n):
                acc -= a[k, r] * x[r, c]
            x[k, c] = acc / a[k, k]
    return x


@njit(cache=True)
def compliance_blocks_nb(s, R, m, n, kinv, at, G, dm0):  # pragma: no cover - compiled
    """Full compliance blocks of point forces at grid stations (fills ``G`` (M, 3, M, 3)).

    ``s`` (N,) grid arc lengths [m] (non-decreasing; a repeated station is an empty
    interval), ``R`` (N, 3, 3), ``m``, ``n`` (N, 3) the equilibrium there (at a repeated
    station the proximal then the distal limit), ``kinv`` (N-1, 3) the inverse stiffness of each
    interval, ``at`` (M,) the grid index of each force (> 0). ``G[i, :, j, :]`` is the
    displacement of station ``at[i]`` per unit force vector at ``at[j]`` [m/N]; ``dm0[j]``
    (M, 3, 3) is filled with the change of the base moment per unit force vector at ``at[j]``
    [m].

    Returns False when the tip moment does not depend on the base moment (an unstable
    equilibrium without a unique linear response).
    """
    N = s.shape[0]
    M = at.shape[0]
    # columns 0-8: the fundamental matrix; 9-11: the response to a unit force distal to s
    Y = np.zeros((N, 9, 12))
    for a in range(9):
        Y[0, a, a] = 1.0
    A0 = np.empty((9, 9))
    A1 = np.empty((9, 9))
    k1 = np.empty((9, 12))
    k2 = np.empty((9, 12))
    Yt = np.empty((9, 12))
    Cs = np.empty((3, 3))
    Ss = np.empty((3, 3))
    have = -1  # the station whose coefficients A0 holds (with the kinv row ``kv``)
    kv = np.empty(3)
    for k in range(N - 1):
        h = s[k + 1] - s[k]
        if not h > 0.0:
            for a in range(9):  # element by element: a sliced assignment compiles slowly
                for c in range(12):
                    Y[k + 1, a, c] = Y[k, a, c]
            continue
        if not (have == k and kv[0] == kinv[k, 0] and kv[1] == kinv[k, 1] and kv[2] == kinv[k, 2]):
            _coefficients(R[k], m[k], n[k], kinv[k], A0, Cs, Ss)
        _coefficients(R[k + 1], m[k + 1], n[k + 1], kinv[k], A1, Cs, Ss)
        _heun_rhs(A0, Y[k], k1)
        for e in range(3):
            for a in range(3):
                k1[3 + a, 9 + e] -= _cross_row(R[k], a, e)
        for a in range(9):
            for c in range(12):
                Yt[a, c] = Y[k, a, c] + h * k1[a, c]
        _heun_rhs(A1, Yt, k2)
        for e in range(3):
            for a in range(3):
                k2[3 + a, 9 + e] -= _cross_row(R[k + 1], a, e)
        for a in range(9):
            for c in range(12):
                Y[k + 1, a, c] = Y[k, a, c] + 0.5 * h * (k1[a, c] + k2[a, c])
        # the next step starts where this one ended: its coefficients, when its stiffness holds
        A0, A1 = A1, A0
        have = k + 1
        for a in range(3):
            kv[a] = kinv[k, a]
    H = np.ascontiguousarray(Y[N - 1, 3:6, 3:6])
    # the response beyond each force: the fundamental matrix carries its forced state on;
    # X = Phi^-1 Z with Phi = [[Phi6, 0], [Pp, I]] (the displacement does not feed back)
    X = np.empty((M, 9, 3))
    tipm = np.empty((3, 3))
    for j in range(M):
        aj = at[j]
        x6 = _solve_small(
            np.ascontiguousarray(Y[aj, 0:6, 0:6]), np.ascontiguousarray(Y[aj, 0:6, 9:12])
        )
        for a in range(6):
            for c in range(3):
                X[j, a, c] = x6[a, c]
        for a in range(6, 9):
            for c in range(3):
                acc = Y[aj, a, 9 + c]
                for b in range(6):
                    acc -= Y[aj, a, b] * x6[b, c]
                X[j, a, c] = acc
        for a in range(3):
            for c in range(3):
                acc = 0.0
                for b in range(9):
                    acc += Y[N - 1, 3 + a, b] * X[j, b, c]
                tipm[a, c] = acc
        d = _solve_small(H, tipm)  # base moments that free the tip
        if not np.isfinite(d).all():
            return False
        for a in range(3):
            for c in range(3):
                dm0[j, a, c] = -d[a, c]
    for i in range(M):
        ai = at[i]
        for j in range(M):
            for a in range(3):
                for c in range(3):
                    acc = 0.0
                    for b in range(3):
                        acc += Y[ai, 6 + a, 3 + b] * dm0[j, b, c]
                    if ai <= at[j]:
                        acc += Y[ai, 6 + a, 9 + c]
                    else:
                        for b in range(9):
                            acc += Y[ai, 6 + a, b] * X[j, b, c]
                    G[i, a, j, c] = acc
    return True


@njit(cache=True)
def _cross_row(Rk, a, e):  # pragma: no cover - compiled
    """Entry ``(a, e)`` of ``[d3]x`` with ``d3`` the third column of ``Rk``."""
    d0, d1, d2 = Rk[0, 2], Rk[1, 2], Rk[2, 2]
    if a == 0:
        return 0.0 if e == 0 else (-d2 if e == 1 else d1)
    if a == 1:
        return d2 if e == 0 else (0.0 if e == 1 else -d0)
    return -d1 if e == 0 else (d0 if e == 1 else 0.0)


@njit(cache=True)
def _interval(s_nodes, x):  # pragma: no cover - compiled
    """Index ``i`` of the non-degenerate interval ``[s_i, s_i+1]`` holding ``x`` (as
    ``_stations._interval_index``: searchsorted right, minus one, clipped)."""
    N = s_nodes.shape[0]
    lo, hi = 0, N
    while lo < hi:
        mid = (lo + hi) // 2
        if s_nodes[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return min(max(lo - 1, 0), N - 2)


@njit(cache=True)
def station_fields_nb(s_nodes, quat, u, m, n, d3, sq, R_out, m_out, n_out):  # pragma: no cover
    """Frames, internal moments and forces at ``sq`` (Q,) (fills ``R_out`` (Q, 3, 3),
    ``m_out``, ``n_out`` (Q, 3)): the interpolation of ``StationCurveMixin.frames``,
    ``internal_moment`` and ``internal_force`` (cubic Hermite quaternions with
    ``q' = q (0, u) / 2``, cubic Hermite moments with ``m' = n x d3``, linear forces)."""
    for q in range(sq.shape[0]):
        x = sq[q]
        i = _interval(s_nodes, x)
        h = s_nodes[i + 1] - s_nodes[i]
        t = (x - s_nodes[i]) / h
        t2 = t * t
        t3 = t2 * t
        h00 = 2 * t3 - 3 * t2 + 1
        h10 = t3 - 2 * t2 + t
        h01 = -2 * t3 + 3 * t2
        h11 = t3 - t2
        a0 = qmul_pure(quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3], u[i, 0], u[i, 1], u[i, 2])
        a1 = qmul_pure(
            quat[i + 1, 0],
            quat[i + 1, 1],
            quat[i + 1, 2],
            quat[i + 1, 3],
            u[i + 1, 0],
            u[i + 1, 1],
            u[i + 1, 2],
        )
        qq = np.empty(4)
        for c in range(4):
            qq[c] = (
                h00 * quat[i, c]
                + h10 * 0.5 * a0[c] * h
                + h01 * quat[i + 1, c]
                + h11 * 0.5 * a1[c] * h
            )
        matrix_from_quaternion(qq[0], qq[1], qq[2], qq[3], R_out[q])
        for c in range(3):
            # m' = n x d3 at both nodes
            c1, c2 = (c + 1) % 3, (c + 2) % 3
            dm0 = n[i, c1] * d3[i, c2] - n[i, c2] * d3[i, c1]
            dm1 = n[i + 1, c1] * d3[i + 1, c2] - n[i + 1, c2] * d3[i + 1, c1]
            m_out[q, c] = h00 * m[i, c] + h10 * dm0 * h + h01 * m[i + 1, c] + h11 * dm1 * h
            n_out[q, c] = (1 - t) * n[i, c] + t * n[i + 1, c]


@njit(cache=True)
def hermite_positions_nb(s_nodes, p, R, u, sq, out):  # pragma: no cover - compiled
    """Quintic Hermite positions at ``sq`` (Q,) from node positions ``p`` (N, 3), tangents
    ``d3`` and second derivatives ``p'' = u2 d1 - u1 d2`` (of the frames ``R`` (N, 3, 3) and
    curvatures ``u`` (N, 3)) (fills ``out`` (Q, 3)); the interpolation of
    ``StationCurveMixin.at``."""
    for q in range(sq.shape[0]):
        x = sq[q]
        i = _interval(s_nodes, x)
        h = s_nodes[i + 1] - s_nodes[i]
        t = (x - s_nodes[i]) / h
        t2 = t * t
        t3 = t2 * t
        t4 = t3 * t
        t5 = t4 * t
        H0 = 1 - 10 * t3 + 15 * t4 - 6 * t5
        H1 = t - 6 * t3 + 8 * t4 - 3 * t5
        H2 = 0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5
        H3 = 10 * t3 - 15 * t4 + 6 * t5
        H4 = -4 * t3 + 7 * t4 - 3 * t5
        H5 = 0.5 * t3 - t4 + 0.5 * t5
        for a in range(3):
            e0 = u[i, 1] * R[i, a, 0] - u[i, 0] * R[i, a, 1]
            e1 = u[i + 1, 1] * R[i + 1, a, 0] - u[i + 1, 0] * R[i + 1, a, 1]
            out[q, a] = (
                H0 * p[i, a]
                + H1 * R[i, a, 2] * h
                + H2 * e0 * h * h
                + H3 * p[i + 1, a]
                + H4 * R[i + 1, a, 2] * h
                + H5 * e1 * h * h
            )


@njit(cache=True)
def violation_nb(g, n_now, pts, pen, lam, mode, anchor, normals, cdiag):  # pragma: no cover
    """Largest violation of the contact conditions [m], the merit (with the turn of the loaded
    force directions scaled by their compliance ``cdiag`` (M,), when it has M entries) and that
    turn [rad], of candidates with gaps ``g`` (M,) [m], current normals ``n_now`` (M, 3) and
    positions ``pts`` (M, 3) [m]; ``pen`` the largest penetration of the check stations [m];
    ``mode`` (M,) 0 free, 1 stick (held in the tangent plane of its normal ``normals[i]`` at
    ``anchor`` (M, 3), unilateral along it), 2 slip; ``normals`` (M, 3) the force directions
    used."""
    M = g.shape[0]
    viol = pen
    angle = 0.0
    scaled = 0.0
    use = cdiag.shape[0] == M
    for i in range(M):
        if mode[i] == 1:
            dx = pts[i, 0] - anchor[i, 0]
            dy = pts[i, 1] - anchor[i, 1]
            dz = pts[i, 2] - anchor[i, 2]
            dn = dx * normals[i, 0] + dy * normals[i, 1] + dz * normals[i, 2]
            dx -= dn * normals[i, 0]
            dy -= dn * normals[i, 1]
            dz -= dn * normals[i, 2]
            viol = max(viol, np.sqrt(dx * dx + dy * dy + dz * dz), -g[i])
            if lam[i] > 0.0:
                viol = max(viol, abs(g[i]))
            continue
        viol = max(viol, -g[i])
        if lam[i] > 0.0:
            viol = max(viol, abs(g[i]))
            dx = n_now[i, 0] - normals[i, 0]
            dy = n_now[i, 1] - normals[i, 1]
            dz = n_now[i, 2] - normals[i, 2]
            turn = np.sqrt(dx * dx + dy * dy + dz * dz)
            angle = max(angle, turn)
            if use:
                scaled = max(scaled, turn * lam[i] * cdiag[i])
    return viol, max(viol, scaled), angle


@njit(cache=True)
def new_candidates_nb(dense, coarse, taken, tol, margin, out):  # pragma: no cover - compiled
    """New candidate check stations ``(j, k)`` (fills the rows of ``out`` (n, 2); returns
    their number): per obstacle ``k`` the deepest station not ``taken`` (n_obs, n_check) of
    each stretch penetrating by more than ``tol`` [m] in ``dense`` (n_obs, n_check) [m], then
    the ``coarse`` (C,) stations within ``margin`` [m] of the surface, each once."""
    n_obs, n_check = dense.shape
    added = np.zeros((n_obs, n_check), dtype=np.bool_)
    c = 0
    for k in range(n_obs):
        j = 0
        while j < n_check:
            if not dense[k, j] < -tol:
                j += 1
                continue
            best, deep = -1, 0.0
            while j < n_check and dense[k, j] < -tol:
                if not taken[k, j] and (best < 0 or dense[k, j] < deep):
                    best, deep = j, dense[k, j]
                j += 1
            if best >= 0:
                out[c, 0], out[c, 1] = best, k
                added[k, best] = True
                c += 1
    for k in range(n_obs):
        for j in coarse:
            if abs(dense[k, j]) < margin and not taken[k, j] and not added[k, j]:
                out[c, 0], out[c, 1] = j, k
                added[k, j] = True
                c += 1
    return c


@njit(cache=True)
def _put_station(R, m, n, R_out, m_out, n_out):  # pragma: no cover - compiled
    """Copy one station's frame (3, 3), moment and force (3,) into the outputs (element by
    element: a sliced assignment compiles a shape check with its message)."""
    for a in range(3):
        m_out[a], n_out[a] = m[a], n[a]
        for b in range(3):
            R_out[a, b] = R[a, b]


@njit(cache=True)
def merged_stations_nb(
    s_n, quat, u, R, m, n, d3, s_q, tol, kinv_sec, breaks, s, Rg, mg, ng, kinv, at
):  # pragma: no cover - compiled
    """The stations of a solution (``s_n`` (N,), ``quat`` (N, 4), ``u``, ``R``, ``m``, ``n``,
    ``d3``) with the query arc lengths ``s_q`` (M,) that are not stations (within ``tol``
    [m]) inserted before the first station at or beyond them, their fields interpolated as
    :func:`station_fields_nb`. Fills the first ``T`` rows of the merged ``s`` (N + M,),
    ``Rg`` (N + M, 3, 3), ``mg``, ``ng`` (N + M, 3), the inverse stiffness ``kinv``
    (N + M - 1, 3) of each interval (``kinv_sec`` (n_sections, 3) of the section holding its
    midpoint, ``breaks`` (n_sections + 1,)) and the merged index of each query ``at`` (M,);
    returns ``T`` (the outputs are filled in place: arrays returned by a kernel cost more)."""
    N = s_n.shape[0]
    M = s_q.shape[0]
    new = np.empty(M)
    c = 0
    for j in range(M):
        x = s_q[j]
        lo = searchsorted_left(s_n, x)
        if lo < N and abs(s_n[lo] - x) <= tol:
            continue
        new[c] = x
        c += 1
    c = sort_unique(new, c)  # sorted, each once (np.unique compiles slowly)
    new = new[:c]
    Ri, mi, ni = np.empty((c, 3, 3)), np.empty((c, 3)), np.empty((c, 3))
    if c:
        station_fields_nb(s_n, quat, u, m, n, d3, new, Ri, mi, ni)
    T = N + c
    i = k = 0
    for t in range(T):
        if k < c and (i >= N or new[k] <= s_n[i]):
            s[t] = new[k]
            _put_station(Ri[k], mi[k], ni[k], Rg[t], mg[t], ng[t])
            k += 1
        else:
            s[t] = s_n[i]
            _put_station(R[i], m[i], n[i], Rg[t], mg[t], ng[t])
            i += 1
    for j in range(M):
        at[j] = searchsorted_left(s[:T], s_q[j])
    ns = kinv_sec.shape[0]
    for t in range(T - 1):
        sec = 0
        if ns > 1:
            lo = searchsorted_left(breaks, 0.5 * (s[t] + s[t + 1]))
            sec = min(max(lo - 1, 0), ns - 1)  # minus one, clipped
        for a in range(3):
            kinv[t, a] = kinv_sec[sec, a]
    return T
