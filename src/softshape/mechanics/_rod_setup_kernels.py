"""Compiled set-up kernels of the rod solver (numba): per-solve section parameters and the
moments of the distal loads on the grid, so that a warm solve spends little Python time before
its integration (``docs/speed.md``).
"""

from __future__ import annotations

import numpy as np

from .._geometry_nb import qmul, quaternion_exp
from .._kernel_cache import njit

__all__ = ["distal_moments_nb", "section_params_nb", "segment_update_nb"]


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
