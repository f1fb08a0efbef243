"""Compiled set-up kernels of the rod solver (numba): per-solve section parameters and the
moments of the distal loads on the grid, so that a warm solve spends little Python time before
its integration (``docs/speed.md``).
"""

from __future__ import annotations

import math

import numpy as np

from .._geometry_nb import matrix_from_quaternion, qmul, quaternion_exp
from .._kernel_cache import njit

__all__ = [
    "cold_guess_nb",
    "distal_moments_nb",
    "section_params_nb",
    "section_params_rows_nb",
    "segment_update_nb",
    "unloaded_nodes_nb",
]


@njit(cache=True)
def segment_update_nb(seg_q, seg_m, dz, alpha, q, m):  # pragma: no cover - compiled
    """A Newton update of the shooting unknowns into ``q`` (K, 4), ``m`` (K, 3).

    ``alpha dz`` holds the base moment change (3), then per further segment its frame's
    rotation vector (3, applied on the left) and moment change (3).
    """
    K = seg_q.shape[0]
    for k in range(K):
        for d in range(4):
            q[k, d] = seg_q[k, d]
        for d in range(3):
            m[k, d] = seg_m[k, d]
    for d in range(3):
        m[0, d] += alpha * dz[d]
    for k in range(1, K):
        o = 3 + 6 * (k - 1)
        tw, tx, ty, tz = quaternion_exp(alpha * dz[o], alpha * dz[o + 1], alpha * dz[o + 2])
        w, x, y, z = qmul(tw, tx, ty, tz, q[k, 0], q[k, 1], q[k, 2], q[k, 3])
        q[k, 0] = w
        q[k, 1] = x
        q[k, 2] = y
        q[k, 3] = z
        for d in range(3):
            m[k, d] += alpha * dz[o + 3 + d]


# inlined where called from a kernel: the solver calls it inside cold_guess_nb only, so that its
# body is compiled once, there
@njit(cache=True, error_model="numpy", inline="always")
def unloaded_nodes_nb(
    p0, q0, iv_a, iv_b, iv_steps, iv_sec, sec_ustar, node_s, node_y
):  # pragma: no cover - compiled
    """The nodes of the unloaded rod (``n = m = 0``) in closed form, in place.

    Without loads ``u = u*_k`` is constant on a section: a step ``h`` turns the frame by
    ``exp(h [u]x)`` (the quaternion ``q exp(h u / 2)``) and advances the centreline by
    ``R (h I + b [u]x + c [u]x^2) e3``, ``b = (1 - cos wh)/w^2``, ``c = (h - sin(wh)/w)/w^2``,
    ``w = |u|`` (series for ``wh < 1e-3``). The nodes are those of :func:`integrate_nb` on the
    same grid (an interval's first node repeats the previous one's last): fills ``node_s`` (N,)
    and ``node_y`` (N, 10) with ``(p, q, m = 0)``; ``p0`` (3,), ``q0`` (4,) the clamp.
    """
    R = np.empty((3, 3))
    p = np.empty(3)
    for r in range(3):
        p[r] = p0[r]
    qw, qx, qy, qz = q0[0], q0[1], q0[2], q0[3]
    node = 0
    for i in range(iv_a.shape[0]):
        a = iv_a[i]
        b = iv_b[i]
        nsteps = iv_steps[i]
        h = (b - a) / nsteps
        sec = iv_sec[i]
        ux, uy, uz = sec_ustar[sec, 0], sec_ustar[sec, 1], sec_ustar[sec, 2]
        w2 = ux * ux + uy * uy + uz * uz
        x2 = w2 * h * h
        if x2 < 1e-6:
            cb = h * h * (0.5 - x2 / 24.0 + x2 * x2 / 720.0)
            cc = h * h * h * (1.0 / 6.0 - x2 / 120.0 + x2 * x2 / 5040.0)
        else:
            w = math.sqrt(w2)
            cb = (1.0 - math.cos(w * h)) / w2
            cc = (h - math.sin(w * h) / w) / w2
        # the step's advance in the material frame: (h I + b [u]x + c [u]x^2) e3
        d0 = cb * uy + cc * ux * uz
        d1 = -cb * ux + cc * uy * uz
        d2 = h + cc * (uz * uz - w2)
        tw, tx, ty, tz = quaternion_exp(h * ux, h * uy, h * uz)
        for st in range(nsteps + 1):
            if st > 0:
                matrix_from_quaternion(qw, qx, qy, qz, R)
                for r in range(3):
                    p[r] += R[r, 0] * d0 + R[r, 1] * d1 + R[r, 2] * d2
                qw, qx, qy, qz = qmul(qw, qx, qy, qz, tw, tx, ty, tz)
                qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
                qw, qx, qy, qz = qw / qn, qx / qn, qy / qn, qz / qn
            node_s[node] = a if st == 0 else (b if st == nsteps else a + st * h)
            for r in range(3):
                node_y[node, r] = p[r]
                node_y[node, 7 + r] = 0.0
            node_y[node, 3] = qw
            node_y[node, 4] = qx
            node_y[node, 5] = qy
            node_y[node, 6] = qz
            node += 1


@njit(cache=True, error_model="numpy")
def section_params_nb(
    P, ch_sec, ch_dir, sec_E, sec_stiff, sec_I3, sec_GJ3, sec_S, kinv, ustar, ch_a, ch_b
):
    """Inverse stiffness, intrinsic curvature and pressure-sensitivity terms of one pressure
    vector ``P`` (n_chambers,) [Pa] (fills ``kinv``, ``ustar`` (nsec, 3), ``ch_a``, ``ch_b``
    (nc, 3)).

    Returns the first section whose effective modulus ``E + P_k`` is not positive, or -1.
    """
    nsec = sec_E.shape[0]
    nc = P.shape[0]
    for k in range(nsec):
        Pk = 0.0
        M0 = 0.0
        M1 = 0.0
        M2 = 0.0
        for j in range(nc):
            if ch_sec[j] == k:
                Pk += P[j]
                M0 += P[j] * ch_dir[j, 0]
                M1 += P[j] * ch_dir[j, 1]
                M2 += P[j] * ch_dir[j, 2]
        Eeff = sec_E[k] + Pk * sec_stiff[k]
        if not Eeff > 0.0:
            return k
        for d in range(3):
            kinv[k, d] = 1.0 / (Eeff * sec_I3[k, d] + sec_GJ3[k, d])
        ustar[k, 0] = kinv[k, 0] * M0
        ustar[k, 1] = kinv[k, 1] * M1
        ustar[k, 2] = kinv[k, 2] * M2
    for j in range(nc):
        k = ch_sec[j]
        for d in range(3):
            ch_a[j, d] = kinv[k, d] * ch_dir[j, d]
            ch_b[j, d] = kinv[k, d] * sec_S[k, d]
    return -1


@njit(cache=True, error_model="numpy")
def section_params_rows_nb(
    P, ch_sec, ch_dir, sec_E, sec_stiff, sec_I3, sec_GJ3, sec_S, kinv, ustar, ch_a, ch_b
):  # pragma: no cover - compiled
    """:func:`section_params_nb` of every row of ``P`` (m, n_chambers) [Pa] into ``kinv``,
    ``ustar`` (m, nsec, 3), ``ch_a``, ``ch_b`` (m, nc, 3). Returns the first row with a section
    whose effective modulus is not positive, or -1."""
    for i in range(P.shape[0]):
        bad = section_params_nb(
            P[i],
            ch_sec,
            ch_dir,
            sec_E,
            sec_stiff,
            sec_I3,
            sec_GJ3,
            sec_S,
            kinv[i],
            ustar[i],
            ch_a[i],
            ch_b[i],
        )
        if bad >= 0:
            return i
    return -1


@njit(cache=True, error_model="numpy")
def distal_moments_nb(
    s_nodes,
    p_nodes,
    breaks,
    sec_mu,
    gravity,
    has_weight,
    pt_s,
    pt_p,
    pt_force,
    iv_b,
    iv_jump,
    m_tip,
    moment_sum,
    idx,
    eps_s,
    out,
):
    """Moments ``m(s_j)`` at nodes ``idx`` from the balance of the distal loads on a shape.

    ``m(s) = M_tip + sum_{s_i > s} M_i + sum_{s_i > s} (p_i - p(s)) x F_i
    + int_s^L (p - p(s)) x mu g``: ``pt_p`` are the positions of the point forces ``pt_force``
    at ``pt_s``; the weight is integrated with the trapezoid rule on the nodes (the section of a
    node interval from its midpoint and ``breaks``). At node 0 every load counts
    (``moment_sum``). Fills ``out`` (len(idx), 3).
    """
    N = s_nodes.shape[0]
    nsec = sec_mu.shape[0]
    W = np.zeros(N)  # suffix sums over node intervals: weight / g and its first moment
    WP = np.zeros((N, 3))
    if has_weight:
        k = nsec - 1
        for j in range(N - 2, -1, -1):
            mid = 0.5 * (s_nodes[j] + s_nodes[j + 1])
            while k > 0 and breaks[k] > mid:
                k -= 1
            w = sec_mu[k] * (s_nodes[j + 1] - s_nodes[j])
            W[j] = W[j + 1] + w
            for d in range(3):
                WP[j, d] = WP[j + 1, d] + w * 0.5 * (p_nodes[j, d] + p_nodes[j + 1, d])
    g0, g1, g2 = gravity[0], gravity[1], gravity[2]
    for r in range(idx.shape[0]):
        j = idx[r]
        sj = s_nodes[j]
        pj0, pj1, pj2 = p_nodes[j, 0], p_nodes[j, 1], p_nodes[j, 2]
        if j > 0:
            M0, M1, M2 = m_tip[0], m_tip[1], m_tip[2]
            for i in range(iv_b.shape[0]):
                if iv_b[i] > sj:
                    M0 += iv_jump[i, 0]
                    M1 += iv_jump[i, 1]
                    M2 += iv_jump[i, 2]
        else:
            M0, M1, M2 = moment_sum[0], moment_sum[1], moment_sum[2]
        for i in range(pt_s.shape[0]):
            if pt_s[i] > sj + eps_s:
                r0 = pt_p[i, 0] - pj0
                r1 = pt_p[i, 1] - pj1
                r2 = pt_p[i, 2] - pj2
                F0, F1, F2 = pt_force[i, 0], pt_force[i, 1], pt_force[i, 2]
                M0 += r1 * F2 - r2 * F1
                M1 += r2 * F0 - r0 * F2
                M2 += r0 * F1 - r1 * F0
        if has_weight:
            c0 = WP[j, 0] - W[j] * pj0
            c1 = WP[j, 1] - W[j] * pj1
            c2 = WP[j, 2] - W[j] * pj2
            M0 += c1 * g2 - c2 * g1
            M1 += c2 * g0 - c0 * g2
            M2 += c0 * g1 - c1 * g0
        out[r, 0] = M0
        out[r, 1] = M1
        out[r, 2] = M2


@njit(cache=True, error_model="numpy")
def cold_guess_nb(
    sec_ustar,
    gravity,
    seg_node,
    node_s,
    node_y,
    seg_q,
    seg_m,
    p0,
    q0,
    iv_a,
    iv_b,
    iv_steps,
    iv_sec,
    breaks,
    sec_mu,
    has_weight,
    pt_s,
    pt_node,
    pt_force,
    iv_jump,
    m_tip,
    moment_sum,
    eps_s,
):  # pragma: no cover - compiled
    """The solver's start without a previous solution, in one call: the unloaded rod's nodes
    (:func:`unloaded_nodes_nb` into ``node_s``, ``node_y``), its frames at the segment starts
    ``seg_node`` (into ``seg_q`` (K, 4)) and the moments balancing the distal loads on it there
    (:func:`distal_moments_nb` into ``seg_m`` (K, 3), the point forces at the nodes
    ``pt_node``). The per-solve arguments come first, those of the grid after them."""
    unloaded_nodes_nb(p0, q0, iv_a, iv_b, iv_steps, iv_sec, sec_ustar, node_s, node_y)
    pt_p = np.empty((pt_node.shape[0], 3))
    for i in range(pt_node.shape[0]):
        for d in range(3):
            pt_p[i, d] = node_y[pt_node[i], d]
    distal_moments_nb(
        node_s,
        node_y,
        breaks,
        sec_mu,
        gravity,
        has_weight,
        pt_s,
        pt_p,
        pt_force,
        iv_b,
        iv_jump,
        m_tip,
        moment_sum,
        seg_node,
        eps_s,
        seg_m,
    )
    for k in range(seg_node.shape[0]):
        for d in range(4):
            seg_q[k, d] = node_y[seg_node[k], 3 + d]
