"""Compiled kernels of the rod solver (numba) and their pure-numpy reference twins.

The state integrated from the clamped base is ``y = (p, q, m)`` (10 numbers): the centreline
position ``p`` [m], the unit quaternion ``q`` (scalar first) of the material frame
``R = [d1 d2 d3]`` and the internal moment ``m`` [N m] in the world frame. The internal force
``n`` is explicit (dead loads): within an interval ``[a, b]`` of constant section and without
point loads, ``n(s) = n(b^-) + f (b - s)`` with ``f = mu g``.

Equations (Rucker & Webster / Till et al. notation)::

    p' = R e3,   q' = q (0, u) / 2,   m' = -(R e3) x n,   u = u*_k + K_k^-1 R^T m

``R(q)`` is evaluated in homogeneous form (the rotation of ``q / |q|``), so intermediate
Runge-Kutta stages stay exact rotations (a planar rod stays planar to rounding).

Multiple shooting: the rod is cut at nodes ``seg_node`` into segments; segment ``k`` starts
from its own frame ``seg_q[k]`` and moment ``seg_m[k]`` (unknowns), the position runs on.

Tangent (forward-sensitivity) columns ``dy[:, c]`` are integrated with the same Runge-Kutta
stages, which makes them the exact derivative of the discrete map. Per segment the first
``nloc`` columns are the local unknowns (``nloc = 3``: ``m`` at the segment start; ``nloc = 6``:
a world-frame rotation of the start frame, then ``m``); column ``nloc + j`` is the derivative
with respect to the pressure of chamber ``j``, whose explicit effect is
``du/dP_j = a_j - b_j * u`` on its own section (``a_j = K^-1 Psi_j (sin beta_j, -cos beta_j,
0)``, ``b_j = K^-1 diag(Ix, Iy, 0)`` with pressure stiffening, else 0).

Every step is classical RK4 followed by the renormalisation of ``q`` (and the matching
projection of the quaternion tangents).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "assemble_nb",
    "assemble_np",
    "integrate_nb",
    "integrate_np",
    "postprocess_nb",
    "postprocess_np",
    "shoot_eval_nb",
    "shoot_eval_np",
    "station_jacobians_nb",
    "station_jacobians_np",
    "unstable_node_nb",
    "unstable_node_np",
]


# ----------------------------------------------------------------------------------------------
# numba kernels
# ----------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _rot(q, R):
    """Rotation matrix of ``q / |q|`` (homogeneous form: a rotation for any non-zero q)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    R[0, 0] = (w * w + x * x - y * y - z * z) * iq
    R[0, 1] = 2.0 * (x * y - w * z) * iq
    R[0, 2] = 2.0 * (x * z + w * y) * iq
    R[1, 0] = 2.0 * (x * y + w * z) * iq
    R[1, 1] = (w * w - x * x + y * y - z * z) * iq
    R[1, 2] = 2.0 * (y * z - w * x) * iq
    R[2, 0] = 2.0 * (x * z - w * y) * iq
    R[2, 1] = 2.0 * (y * z + w * x) * iq
    R[2, 2] = (w * w - x * x - y * y + z * z) * iq


@njit(cache=True, error_model="numpy")
def _drot(q, R, a, b, c, d, dR):
    """Derivative of :func:`_rot` along ``(a, b, c, d)``; ``R`` = ``_rot(q)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    g = 2.0 * (w * a + x * b + y * c + z * d)
    dR[0, 0] = (2.0 * (w * a + x * b - y * c - z * d) - g * R[0, 0]) * iq
    dR[0, 1] = (2.0 * (b * y + x * c - a * z - w * d) - g * R[0, 1]) * iq
    dR[0, 2] = (2.0 * (b * z + x * d + a * y + w * c) - g * R[0, 2]) * iq
    dR[1, 0] = (2.0 * (b * y + x * c + a * z + w * d) - g * R[1, 0]) * iq
    dR[1, 1] = (2.0 * (w * a - x * b + y * c - z * d) - g * R[1, 1]) * iq
    dR[1, 2] = (2.0 * (c * z + y * d - a * x - w * b) - g * R[1, 2]) * iq
    dR[2, 0] = (2.0 * (b * z + x * d - a * y - w * c) - g * R[2, 0]) * iq
    dR[2, 1] = (2.0 * (c * z + y * d + a * x + w * b) - g * R[2, 1]) * iq
    dR[2, 2] = (2.0 * (w * a - x * b - y * c + z * d) - g * R[2, 2]) * iq


@njit(cache=True, error_model="numpy")
def _rhs(y, dy, nloc, ncol, n0, n1, n2, ustar, kinv, sec, ch_sec, ch_a, ch_b, f, df, R, dR):
    _rot(y[3:7], R)
    w, x, yy, z = y[3], y[4], y[5], y[6]
    m0, m1, m2 = y[7], y[8], y[9]
    v0 = R[0, 0] * m0 + R[1, 0] * m1 + R[2, 0] * m2
    v1 = R[0, 1] * m0 + R[1, 1] * m1 + R[2, 1] * m2
    v2 = R[0, 2] * m0 + R[1, 2] * m1 + R[2, 2] * m2
    u0 = ustar[0] + kinv[0] * v0
    u1 = ustar[1] + kinv[1] * v1
    u2 = ustar[2] + kinv[2] * v2
    t0, t1, t2 = R[0, 2], R[1, 2], R[2, 2]
    f[0] = t0
    f[1] = t1
    f[2] = t2
    f[3] = 0.5 * (-x * u0 - yy * u1 - z * u2)
    f[4] = 0.5 * (w * u0 + yy * u2 - z * u1)
    f[5] = 0.5 * (w * u1 + z * u0 - x * u2)
    f[6] = 0.5 * (w * u2 + x * u1 - yy * u0)
    # m' = -t x n = n x t
    f[7] = n1 * t2 - n2 * t1
    f[8] = n2 * t0 - n0 * t2
    f[9] = n0 * t1 - n1 * t0
    for c in range(ncol):
        a = dy[3, c]
        b = dy[4, c]
        cc = dy[5, c]
        d = dy[6, c]
        _drot(y[3:7], R, a, b, cc, d, dR)
        e0 = dy[7, c]
        e1 = dy[8, c]
        e2 = dy[9, c]
        dv0 = (
            dR[0, 0] * m0
            + dR[1, 0] * m1
            + dR[2, 0] * m2
            + R[0, 0] * e0
            + R[1, 0] * e1
            + R[2, 0] * e2
        )
        dv1 = (
            dR[0, 1] * m0
            + dR[1, 1] * m1
            + dR[2, 1] * m2
            + R[0, 1] * e0
            + R[1, 1] * e1
            + R[2, 1] * e2
        )
        dv2 = (
            dR[0, 2] * m0
            + dR[1, 2] * m1
            + dR[2, 2] * m2
            + R[0, 2] * e0
            + R[1, 2] * e1
            + R[2, 2] * e2
        )
        du0 = kinv[0] * dv0
        du1 = kinv[1] * dv1
        du2 = kinv[2] * dv2
        if c >= nloc:
            j = c - nloc
            if ch_sec[j] == sec:
                du0 += ch_a[j, 0] - ch_b[j, 0] * u0
                du1 += ch_a[j, 1] - ch_b[j, 1] * u1
                du2 += ch_a[j, 2] - ch_b[j, 2] * u2
        dt0, dt1, dt2 = dR[0, 2], dR[1, 2], dR[2, 2]
        df[0, c] = dt0
        df[1, c] = dt1
        df[2, c] = dt2
        df[3, c] = 0.5 * (-b * u0 - cc * u1 - d * u2 - x * du0 - yy * du1 - z * du2)
        df[4, c] = 0.5 * (a * u0 + cc * u2 - d * u1 + w * du0 + yy * du2 - z * du1)
        df[5, c] = 0.5 * (a * u1 + d * u0 - b * u2 + w * du1 + z * du0 - x * du2)
        df[6, c] = 0.5 * (a * u2 + b * u1 - cc * u0 + w * du2 + x * du1 - yy * du0)
        df[7, c] = n1 * dt2 - n2 * dt1
        df[8, c] = n2 * dt0 - n0 * dt2
        df[9, c] = n0 * dt1 - n1 * dt0


@njit(cache=True, error_model="numpy")
def _seed(dy, q, nloc, ncol):
    """Tangent seeds at a segment start: columns 0-2 rotate the frame (world rotation vector)
    when ``nloc == 6``; the last three local columns perturb ``m``; pressure columns zero."""
    for r in range(10):
        for c in range(ncol):
            dy[r, c] = 0.0
    if nloc == 6 and ncol >= 6:
        w, x, y, z = q[0], q[1], q[2], q[3]
        # 0.5 * (0, e_i) (x) q
        dy[3, 0] = -0.5 * x
        dy[4, 0] = 0.5 * w
        dy[5, 0] = -0.5 * z
        dy[6, 0] = 0.5 * y
        dy[3, 1] = -0.5 * y
        dy[4, 1] = 0.5 * z
        dy[5, 1] = 0.5 * w
        dy[6, 1] = -0.5 * x
        dy[3, 2] = -0.5 * z
        dy[4, 2] = -0.5 * y
        dy[5, 2] = 0.5 * x
        dy[6, 2] = 0.5 * w
    if ncol >= nloc:
        for i in range(3):
            dy[7 + i, nloc - 3 + i] = 1.0


@njit(cache=True, error_model="numpy")
def integrate_nb(
    p0,
    seg_node,
    seg_q,
    seg_m,
    nloc,
    ncol,
    iv_a,
    iv_b,
    iv_steps,
    iv_sec,
    iv_nb,
    iv_f,
    iv_jump,
    sec_ustar,
    sec_kinv,
    ch_sec,
    ch_a,
    ch_b,
    node_s,
    node_y,
    node_dy,
    end_y,
    end_dy,
):
    """Integrate state and tangents from the base to the tip (multiple shooting).

    Segment ``k`` starts at node ``seg_node[k]`` (``seg_node[0] = 0``; the others are nodes
    inside an interval) from the frame ``seg_q[k]`` and moment ``seg_m[k]``; its tangents are
    re-seeded there (see :func:`_seed`), the position runs on. ``end_y[k]``, ``end_dy[k]`` get
    the state and tangents reached at the end of segment ``k`` (left limits at the tip for the
    last one). Every node is stored in ``node_s``, ``node_y``, ``node_dy``.
    """
    nst = 10
    K = seg_node.shape[0]
    y = np.zeros(nst)
    dy = np.zeros((nst, ncol))
    y[0:3] = p0
    y[3:7] = seg_q[0]
    y[7:10] = seg_m[0]
    _seed(dy, seg_q[0], nloc, ncol)
    k1 = np.empty(nst)
    k2 = np.empty(nst)
    k3 = np.empty(nst)
    k4 = np.empty(nst)
    yt = np.empty(nst)
    dk1 = np.empty((nst, ncol))
    dk2 = np.empty((nst, ncol))
    dk3 = np.empty((nst, ncol))
    dk4 = np.empty((nst, ncol))
    dyt = np.empty((nst, ncol))
    R = np.empty((3, 3))
    dR = np.empty((3, 3))
    node = 0
    kseg = 0
    next_start = seg_node[1] if K > 1 else -1
    n_iv = iv_a.shape[0]
    for i in range(n_iv):
        a = iv_a[i]
        b = iv_b[i]
        nsteps = iv_steps[i]
        sec = iv_sec[i]
        h = (b - a) / nsteps
        ust = sec_ustar[sec]
        kin = sec_kinv[sec]
        nb0, nb1, nb2 = iv_nb[i, 0], iv_nb[i, 1], iv_nb[i, 2]
        f0, f1, f2 = iv_f[i, 0], iv_f[i, 1], iv_f[i, 2]
        node_s[node] = a
        for r in range(nst):
            node_y[node, r] = y[r]
            for c in range(ncol):
                node_dy[node, r, c] = dy[r, c]
        node += 1
        for st in range(nsteps):
            s = a + st * h
            lv = b - s
            _rhs(
                y,
                dy,
                nloc,
                ncol,
                nb0 + f0 * lv,
                nb1 + f1 * lv,
                nb2 + f2 * lv,
                ust,
                kin,
                sec,
                ch_sec,
                ch_a,
                ch_b,
                k1,
                dk1,
                R,
                dR,
            )
            for r in range(nst):
                yt[r] = y[r] + 0.5 * h * k1[r]
                for c in range(ncol):
                    dyt[r, c] = dy[r, c] + 0.5 * h * dk1[r, c]
            lv = b - (s + 0.5 * h)
            _rhs(
                yt,
                dyt,
                nloc,
                ncol,
                nb0 + f0 * lv,
                nb1 + f1 * lv,
                nb2 + f2 * lv,
                ust,
                kin,
                sec,
                ch_sec,
                ch_a,
                ch_b,
                k2,
                dk2,
                R,
                dR,
            )
            for r in range(nst):
                yt[r] = y[r] + 0.5 * h * k2[r]
                for c in range(ncol):
                    dyt[r, c] = dy[r, c] + 0.5 * h * dk2[r, c]
            _rhs(
                yt,
                dyt,
                nloc,
                ncol,
                nb0 + f0 * lv,
                nb1 + f1 * lv,
                nb2 + f2 * lv,
                ust,
                kin,
                sec,
                ch_sec,
                ch_a,
                ch_b,
                k3,
                dk3,
                R,
                dR,
            )
            for r in range(nst):
                yt[r] = y[r] + h * k3[r]
                for c in range(ncol):
                    dyt[r, c] = dy[r, c] + h * dk3[r, c]
            lv = b - (s + h) if st < nsteps - 1 else 0.0
            _rhs(
                yt,
                dyt,
                nloc,
                ncol,
                nb0 + f0 * lv,
                nb1 + f1 * lv,
                nb2 + f2 * lv,
                ust,
                kin,
                sec,
                ch_sec,
                ch_a,
                ch_b,
                k4,
                dk4,
                R,
                dR,
            )
            h6 = h / 6.0
            for r in range(nst):
                y[r] += h6 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r])
                for c in range(ncol):
                    dy[r, c] += h6 * (dk1[r, c] + 2.0 * dk2[r, c] + 2.0 * dk3[r, c] + dk4[r, c])
            # renormalise the quaternion, project its tangents
            qn = np.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5] + y[6] * y[6])
            for r in range(3, 7):
                y[r] /= qn
            for c in range(ncol):
                dot = y[3] * dy[3, c] + y[4] * dy[4, c] + y[5] * dy[5, c] + y[6] * dy[6, c]
                for r in range(3, 7):
                    dy[r, c] = (dy[r, c] - y[r] * dot) / qn
            if node == next_start:
                for r in range(nst):
                    end_y[kseg, r] = y[r]
                    for c in range(ncol):
                        end_dy[kseg, r, c] = dy[r, c]
                kseg += 1
                for r in range(4):
                    y[3 + r] = seg_q[kseg, r]
                for r in range(3):
                    y[7 + r] = seg_m[kseg, r]
                _seed(dy, seg_q[kseg], nloc, ncol)
                next_start = seg_node[kseg + 1] if kseg + 1 < K else -1
            node_s[node] = b if st == nsteps - 1 else a + (st + 1) * h
            for r in range(nst):
                node_y[node, r] = y[r]
                for c in range(ncol):
                    node_dy[node, r, c] = dy[r, c]
            node += 1
        if i < n_iv - 1:
            # concentrated moment at b: m(b+) = m(b-) - M
            y[7] -= iv_jump[i, 0]
            y[8] -= iv_jump[i, 1]
            y[9] -= iv_jump[i, 2]
    for r in range(nst):
        end_y[K - 1, r] = y[r]
        for c in range(ncol):
            end_dy[K - 1, r, c] = dy[r, c]


@njit(cache=True, error_model="numpy")
def _qvec_mul_conj(a0, a1, a2, a3, q):
    """Vector part and scalar of ``a (x) conj(q)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    cw = a0 * w + a1 * x + a2 * y + a3 * z
    cx = -a0 * x + a1 * w - a2 * z + a3 * y
    cy = -a0 * y + a1 * z + a2 * w - a3 * x
    cz = -a0 * z - a1 * y + a2 * x + a3 * w
    return cw, cx, cy, cz


@njit(cache=True, error_model="numpy")
def assemble_nb(seg_q, seg_m, nloc, ncol, m_tip, end_y, end_dy, F, Jz, Jp):
    """Residual ``F`` (nz,), its Jacobian ``Jz`` (nz, nz) in the unknowns and ``Jp`` (nz, nc)
    in the pressures, from the segment ends.

    Unknowns: ``m(0)`` (3), then per further segment its frame rotation (3) and moment (3).
    Residuals: per segment boundary the frame mismatch ``2 vec(q_end conj(q_next))`` and the
    moment mismatch ``m_end - m_next``; last the tip condition ``m(L) - M_tip``.
    """
    K = seg_q.shape[0]
    nz = F.shape[0]
    npc = ncol - nloc
    for r in range(nz):
        F[r] = 0.0
        for c in range(nz):
            Jz[r, c] = 0.0
        for c in range(npc):
            Jp[r, c] = 0.0
    row = 0
    for k in range(K):
        if k == 0:
            z0 = 0
            l0 = nloc - 3
            nl = 3
        else:
            z0 = 3 + 6 * (k - 1)
            l0 = 0
            nl = 6
        if k < K - 1:
            qn = seg_q[k + 1]
            cw, cx, cy, cz = _qvec_mul_conj(end_y[k, 3], end_y[k, 4], end_y[k, 5], end_y[k, 6], qn)
            sg = 1.0
            if cw < 0.0:
                sg = -1.0
                cw, cx, cy, cz = -cw, -cx, -cy, -cz
            F[row] = 2.0 * cx
            F[row + 1] = 2.0 * cy
            F[row + 2] = 2.0 * cz
            for j in range(nl):
                c = l0 + j
                _, dx, dyy, dz = _qvec_mul_conj(
                    end_dy[k, 3, c], end_dy[k, 4, c], end_dy[k, 5, c], end_dy[k, 6, c], qn
                )
                Jz[row, z0 + j] = 2.0 * sg * dx
                Jz[row + 1, z0 + j] = 2.0 * sg * dyy
                Jz[row + 2, z0 + j] = 2.0 * sg * dz
            for j in range(npc):
                c = nloc + j
                _, dx, dyy, dz = _qvec_mul_conj(
                    end_dy[k, 3, c], end_dy[k, 4, c], end_dy[k, 5, c], end_dy[k, 6, c], qn
                )
                Jp[row, j] = 2.0 * sg * dx
                Jp[row + 1, j] = 2.0 * sg * dyy
                Jp[row + 2, j] = 2.0 * sg * dz
            zt = 3 + 6 * k  # frame unknowns of segment k + 1
            # d/dtheta of 2 vec(c (x) conj(exp(theta))) = -(cw I + [cv]x)
            Jz[row, zt] = -cw
            Jz[row, zt + 1] = cz
            Jz[row, zt + 2] = -cy
            Jz[row + 1, zt] = -cz
            Jz[row + 1, zt + 1] = -cw
            Jz[row + 1, zt + 2] = cx
            Jz[row + 2, zt] = cy
            Jz[row + 2, zt + 1] = -cx
            Jz[row + 2, zt + 2] = -cw
            for i in range(3):
                F[row + 3 + i] = end_y[k, 7 + i] - seg_m[k + 1, i]
                for j in range(nl):
                    Jz[row + 3 + i, z0 + j] = end_dy[k, 7 + i, l0 + j]
                for j in range(npc):
                    Jp[row + 3 + i, j] = end_dy[k, 7 + i, nloc + j]
                Jz[row + 3 + i, zt + 3 + i] = -1.0
            row += 6
        else:
            for i in range(3):
                F[row + i] = end_y[k, 7 + i] - m_tip[i]
                for j in range(nl):
                    Jz[row + i, z0 + j] = end_dy[k, 7 + i, l0 + j]
                for j in range(npc):
                    Jp[row + i, j] = end_dy[k, 7 + i, nloc + j]


@njit(cache=True, error_model="numpy")
def _omega(q, a, b, c, d):
    """World rotation vector ``2 vec(dq (x) conj(q))`` of a quaternion change ``dq``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (
        2.0 * (-a * x + b * w - c * z + d * y),
        2.0 * (-a * y + c * w - d * x + b * z),
        2.0 * (-a * z + d * w - b * y + c * x),
    )


@njit(cache=True, error_model="numpy")
def step_measures_nb(step, nloc, length, end_y, end_dy):
    """Predicted position change [m] and largest rotation [rad] of a Newton step.

    ``pred = sum_k |dp_k| + L (|dtheta_tip| + sum_k |dtheta_k|)`` where ``dp_k`` is the change
    of the chord of segment ``k`` and ``dtheta_k`` the frame changes at the segment starts.
    """
    K = end_y.shape[0]
    pred = 0.0
    rotmax = 0.0
    rotsum = 0.0
    for k in range(K):
        if k == 0:
            z0 = 0
            l0 = nloc - 3
            nl = 3
        else:
            z0 = 3 + 6 * (k - 1)
            l0 = 0
            nl = 6
            th = np.sqrt(step[z0] ** 2 + step[z0 + 1] ** 2 + step[z0 + 2] ** 2)
            rotsum += th
            rotmax = max(rotmax, th)
        d0 = 0.0
        d1 = 0.0
        d2 = 0.0
        qa = 0.0
        qb = 0.0
        qc = 0.0
        qd = 0.0
        for j in range(nl):
            sj = step[z0 + j]
            c = l0 + j
            d0 += end_dy[k, 0, c] * sj
            d1 += end_dy[k, 1, c] * sj
            d2 += end_dy[k, 2, c] * sj
            qa += end_dy[k, 3, c] * sj
            qb += end_dy[k, 4, c] * sj
            qc += end_dy[k, 5, c] * sj
            qd += end_dy[k, 6, c] * sj
        pred += np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        o0, o1, o2 = _omega(end_y[k, 3:7], qa, qb, qc, qd)
        om = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        rotmax = max(rotmax, om)
        if k == K - 1:
            rotsum += om
    return pred + length * rotsum, rotmax


@njit(cache=True, error_model="numpy")
def shoot_eval_nb(
    p0,
    seg_node,
    seg_q,
    seg_m,
    nloc,
    ncol,
    iv_a,
    iv_b,
    iv_steps,
    iv_sec,
    iv_nb,
    iv_f,
    iv_jump,
    sec_ustar,
    sec_kinv,
    ch_sec,
    ch_a,
    ch_b,
    m_tip,
    length,
    node_s,
    node_y,
    node_dy,
    end_y,
    end_dy,
    F,
    Jz,
    Jp,
    step,
):
    """One (multiple-)shooting evaluation and its Newton step.

    Returns
    -------
    out : (6,) ``[|F|, predicted error of the step [m], ok, largest rotation of the step,
        |tip residual|, 0]``; ``ok = 0`` for non-finite values or a singular Jacobian.
    """
    integrate_nb(
        p0,
        seg_node,
        seg_q,
        seg_m,
        nloc,
        ncol,
        iv_a,
        iv_b,
        iv_steps,
        iv_sec,
        iv_nb,
        iv_f,
        iv_jump,
        sec_ustar,
        sec_kinv,
        ch_sec,
        ch_a,
        ch_b,
        node_s,
        node_y,
        node_dy,
        end_y,
        end_dy,
    )
    assemble_nb(seg_q, seg_m, nloc, ncol, m_tip, end_y, end_dy, F, Jz, Jp)
    out = np.zeros(6)
    nz = F.shape[0]
    fn = 0.0
    for r in range(nz):
        fn += F[r] * F[r]
    out[0] = np.sqrt(fn)
    tr = 0.0
    for r in range(nz - 3, nz):
        tr += F[r] * F[r]
    out[4] = np.sqrt(tr)
    if not np.isfinite(out[0]):
        return out
    for r in range(nz):
        for c in range(nz):
            if not np.isfinite(Jz[r, c]):
                return out
    # Gaussian elimination with partial pivoting (small dense system)
    A = Jz.copy()
    bvec = -F.copy()
    scale = 0.0
    for r in range(nz):
        for c in range(nz):
            scale = max(scale, abs(A[r, c]))
    for col in range(nz):
        piv = col
        best = abs(A[col, col])
        for r in range(col + 1, nz):
            if abs(A[r, col]) > best:
                best = abs(A[r, col])
                piv = r
        if not best > 1e-14 * scale:
            return out
        if piv != col:
            for c in range(nz):
                tmp = A[col, c]
                A[col, c] = A[piv, c]
                A[piv, c] = tmp
            tmp = bvec[col]
            bvec[col] = bvec[piv]
            bvec[piv] = tmp
        for r in range(col + 1, nz):
            fct = A[r, col] / A[col, col]
            if fct != 0.0:
                for c in range(col, nz):
                    A[r, c] -= fct * A[col, c]
                bvec[r] -= fct * bvec[col]
    for r in range(nz - 1, -1, -1):
        acc = bvec[r]
        for c in range(r + 1, nz):
            acc -= A[r, c] * step[c]
        step[r] = acc / A[r, r]
    pred, rotmax = step_measures_nb(step, nloc, length, end_y, end_dy)
    out[1] = pred
    out[3] = rotmax
    out[2] = 1.0 if np.isfinite(pred) else 0.0
    return out


@njit(cache=True, error_model="numpy")
def postprocess_nb(
    node_s, node_y, node_iv, iv_b, iv_nb, iv_f, iv_sec, sec_ustar, sec_kinv, R_out, n_out, u_out
):
    """Frames, internal forces and curvatures at the nodes (fills the three outputs)."""
    R = np.empty((3, 3))
    for k in range(node_s.shape[0]):
        i = node_iv[k]
        sec = iv_sec[i]
        _rot(node_y[k, 3:7], R)
        lv = iv_b[i] - node_s[k]
        for r in range(3):
            n_out[k, r] = iv_nb[i, r] + iv_f[i, r] * lv
            for c in range(3):
                R_out[k, r, c] = R[r, c]
        for c in range(3):
            v = R[0, c] * node_y[k, 7] + R[1, c] * node_y[k, 8] + R[2, c] * node_y[k, 9]
            u_out[k, c] = sec_ustar[sec, c] + sec_kinv[sec, c] * v


@njit(cache=True, error_model="numpy")
def _focal_test(A):
    """True if the 3x3 matrix ``A`` has ``det <= 0`` or a negative real eigenvalue."""
    a00, a01, a02 = A[0, 0], A[0, 1], A[0, 2]
    a10, a11, a12 = A[1, 0], A[1, 1], A[1, 2]
    a20, a21, a22 = A[2, 0], A[2, 1], A[2, 2]
    det = (
        a00 * (a11 * a22 - a12 * a21)
        - a01 * (a10 * a22 - a12 * a20)
        + a02 * (a10 * a21 - a11 * a20)
    )
    if not det > 0.0:
        return True
    tr = a00 + a11 + a22
    c2 = (a00 * a11 - a01 * a10) + (a00 * a22 - a02 * a20) + (a11 * a22 - a12 * a21)
    # characteristic polynomial l^3 - tr l^2 + c2 l - det: with det > 0 a negative real root
    # means two, i.e. the local maximum (smaller critical point) is negative with value >= 0
    disc = tr * tr - 3.0 * c2
    if disc >= 0.0:
        lc = (tr - np.sqrt(disc)) / 3.0
        if lc < 0.0 and ((lc - tr) * lc + c2) * lc - det >= 0.0:
            return True
    return False


@njit(cache=True, error_model="numpy")
def unstable_node_nb(node_dy, seg_node, nloc, end_y, end_dy):
    """First node where ``A(s) = dm(s)/dm(0)`` (along the whole rod) shows a focal point, or -1.

    ``A(0) = I``; an eigenvalue of ``A`` reaching zero (a focal point of the clamped-free
    problem with dead loads) makes the equilibrium unstable. Flagged when ``det A <= 0`` or
    ``A`` has a negative real eigenvalue (a double crossing, as in symmetric buckling, keeps
    ``det A > 0``). With several segments the segment maps are chained.
    """
    K = seg_node.shape[0]
    N = node_dy.shape[0]
    T = np.zeros((6, 3))  # (dtheta, dm) at the current segment start per unit dm(0)
    for i in range(3):
        T[3 + i, i] = 1.0
    A = np.empty((3, 3))
    Phi = np.zeros((6, 6))
    off = 6 - nloc  # local column of perturbation j is j - off
    kseg = 0
    for n in range(1, N):
        if kseg + 1 < K and n == seg_node[kseg + 1]:
            for j in range(off, 6):
                lc = j - off
                o0, o1, o2 = _omega(
                    end_y[kseg, 3:7],
                    end_dy[kseg, 3, lc],
                    end_dy[kseg, 4, lc],
                    end_dy[kseg, 5, lc],
                    end_dy[kseg, 6, lc],
                )
                Phi[0, j] = o0
                Phi[1, j] = o1
                Phi[2, j] = o2
                for r in range(3):
                    Phi[3 + r, j] = end_dy[kseg, 7 + r, lc]
            T = Phi @ T
            kseg += 1
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for j in range(off, 6):
                    acc += node_dy[n, 7 + r, j - off] * T[j, c]
                A[r, c] = acc
        if _focal_test(A):
            return n
    return -1


@njit(cache=True, error_model="numpy")
def station_jacobians_nb(
    node_y,
    node_dy,
    seg_node,
    nloc,
    D,
    end_dy,
    Rn,
    un,
    node_sec,
    kinv,
    ch_sec,
    ch_a,
    ch_b,
    dpos,
    dtan,
    dpp,
    rot,
):
    """Total pressure derivatives at the nodes (fills ``dpos, dtan, dpp, rot``, (N, 3, nc)).

    ``D[k]`` (nloc, nc) are the derivatives of segment ``k``'s unknowns with respect to the
    pressures (implicit function theorem); the node tangents combine them with the direct
    pressure columns; positions add the chord changes of the previous segments.
    """
    N = node_y.shape[0]
    K = seg_node.shape[0]
    nc = D.shape[2]
    T = np.empty((10, nc))
    off = np.zeros((3, nc))
    dR = np.empty((3, 3))
    R = np.empty((3, 3))
    kseg = 0
    for n in range(N):
        if kseg + 1 < K and n == seg_node[kseg + 1]:
            for r in range(3):
                for c in range(nc):
                    acc = end_dy[kseg, r, nloc + c]
                    for j in range(nloc):
                        acc += end_dy[kseg, r, j] * D[kseg, j, c]
                    off[r, c] += acc
            kseg += 1
        for r in range(10):
            for c in range(nc):
                acc = node_dy[n, r, nloc + c]
                for j in range(nloc):
                    acc += node_dy[n, r, j] * D[kseg, j, c]
                T[r, c] = acc
        for r in range(3):
            for c in range(nc):
                T[r, c] += off[r, c]
        q = node_y[n, 3:7]
        for r in range(3):
            for cc in range(3):
                R[r, cc] = Rn[n, r, cc]
        sec = node_sec[n]
        m0, m1, m2 = node_y[n, 7], node_y[n, 8], node_y[n, 9]
        u0, u1, u2 = un[n, 0], un[n, 1], un[n, 2]
        for c in range(nc):
            a, b, cq, d = T[3, c], T[4, c], T[5, c], T[6, c]
            _drot(q, R, a, b, cq, d, dR)
            e0, e1, e2 = T[7, c], T[8, c], T[9, c]
            dv0 = (
                dR[0, 0] * m0
                + dR[1, 0] * m1
                + dR[2, 0] * m2
                + R[0, 0] * e0
                + R[1, 0] * e1
                + R[2, 0] * e2
            )
            dv1 = (
                dR[0, 1] * m0
                + dR[1, 1] * m1
                + dR[2, 1] * m2
                + R[0, 1] * e0
                + R[1, 1] * e1
                + R[2, 1] * e2
            )
            du0 = kinv[sec, 0] * dv0
            du1 = kinv[sec, 1] * dv1
            if ch_sec[c] == sec:
                du0 += ch_a[c, 0] - ch_b[c, 0] * u0
                du1 += ch_a[c, 1] - ch_b[c, 1] * u1
            for r in range(3):
                dpos[n, r, c] = T[r, c]
                dtan[n, r, c] = dR[r, 2]
                dpp[n, r, c] = du1 * R[r, 0] + u1 * dR[r, 0] - du0 * R[r, 1] - u0 * dR[r, 1]
            o0, o1, o2 = _omega(q, a, b, cq, d)
            rot[n, 0, c] = o0
            rot[n, 1, c] = o1
            rot[n, 2, c] = o2
        _ = u2


# ----------------------------------------------------------------------------------------------
# pure-numpy reference twins (same discrete scheme, vectorised over tangent columns)
# ----------------------------------------------------------------------------------------------
def _rot_np(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of ``q / |q|``, q (4, ...) -> (..., 3, 3)."""
    w, x, y, z = q
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    Q = np.stack(
        [
            np.stack(
                [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1
            ),
            np.stack(
                [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], axis=-1
            ),
            np.stack(
                [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], axis=-1
            ),
        ],
        axis=-2,
    )
    return Q * np.asarray(iq)[..., None, None]


def _drot_np(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Derivative of :func:`_rot_np` (q (4,)) along ``dq`` (4, ncol) -> (ncol, 3, 3)."""
    w, x, y, z = q
    a, b, c, d = dq
    iq = 1.0 / (w * w + x * x + y * y + z * z)
    R = _rot_np(q)
    g = 2.0 * (w * a + x * b + y * c + z * d)
    dQ = 2.0 * np.stack(
        [
            np.stack(
                [
                    w * a + x * b - y * c - z * d,
                    b * y + x * c - a * z - w * d,
                    b * z + x * d + a * y + w * c,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    b * y + x * c + a * z + w * d,
                    w * a - x * b + y * c - z * d,
                    c * z + y * d - a * x - w * b,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    b * z + x * d - a * y - w * c,
                    c * z + y * d + a * x + w * b,
                    w * a - x * b - y * c + z * d,
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )
    return (dQ - g[:, None, None] * R[None]) * iq


def _qmul_pure_np(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``q (x) (0, u)`` for q (4, ...) and u (3, ...)."""
    w, x, y, z = q
    return np.stack(
        [
            -x * u[0] - y * u[1] - z * u[2],
            w * u[0] + y * u[2] - z * u[1],
            w * u[1] + z * u[0] - x * u[2],
            w * u[2] + x * u[1] - y * u[0],
        ]
    )


def _rhs_np(y, dy, nloc, ncol, nvec, ustar, kinv, sec, ch_sec, ch_a, ch_b):
    q = y[3:7]
    m = y[7:10]
    R = _rot_np(q)
    u = ustar + kinv * (R.T @ m)
    t = R[:, 2]
    f = np.concatenate([t, 0.5 * _qmul_pure_np(q, u), np.cross(nvec, t)])
    if ncol == 0:
        return f, np.zeros((10, 0))
    dR = _drot_np(q, dy[3:7])  # (ncol, 3, 3)
    dv = np.einsum("cji,j->ic", dR, m) + R.T @ dy[7:10]  # (3, ncol)
    du = kinv[:, None] * dv
    for c in range(nloc, ncol):
        j = c - nloc
        if ch_sec[j] == sec:
            du[:, c] += ch_a[j] - ch_b[j] * u
    dt = dR[:, :, 2].T  # (3, ncol)
    dq_dot = 0.5 * (
        _qmul_pure_np(dy[3:7], np.broadcast_to(u[:, None], (3, ncol)))
        + _qmul_pure_np(np.broadcast_to(q[:, None], (4, ncol)), du)
    )
    dm_dot = np.cross(nvec[None, :], dt.T).T
    return f, np.concatenate([dt, dq_dot, dm_dot], axis=0)


def _seed_np(q: np.ndarray, nloc: int, ncol: int) -> np.ndarray:
    dy = np.zeros((10, ncol))
    if ncol == 0:
        return dy
    if nloc == 6:
        w, x, y, z = q
        dy[3:7, 0] = 0.5 * np.array([-x, w, -z, y])
        dy[3:7, 1] = 0.5 * np.array([-y, z, w, -x])
        dy[3:7, 2] = 0.5 * np.array([-z, -y, x, w])
    dy[7:10, nloc - 3 : nloc] = np.eye(3)
    return dy


def integrate_np(
    p0,
    seg_node,
    seg_q,
    seg_m,
    nloc,
    ncol,
    iv_a,
    iv_b,
    iv_steps,
    iv_sec,
    iv_nb,
    iv_f,
    iv_jump,
    sec_ustar,
    sec_kinv,
    ch_sec,
    ch_a,
    ch_b,
    node_s,
    node_y,
    node_dy,
    end_y,
    end_dy,
):
    """Pure-numpy twin of :func:`integrate_nb` (same arguments and outputs)."""
    K = len(seg_node)
    y = np.concatenate([p0, seg_q[0], seg_m[0]]).astype(float)
    dy = _seed_np(seg_q[0], nloc, ncol)
    kseg = 0
    starts = {int(seg_node[k]): k for k in range(1, K)}
    node = 0
    n_iv = len(iv_a)
    for i in range(n_iv):
        a, b, nsteps, sec = iv_a[i], iv_b[i], int(iv_steps[i]), int(iv_sec[i])
        h = (b - a) / nsteps
        tail = (ust := sec_ustar[sec], sec_kinv[sec], sec, ch_sec, ch_a, ch_b)
        del ust

        def nvec(s, i=i, b=b):
            return iv_nb[i] + iv_f[i] * (b - s)

        node_s[node] = a
        node_y[node] = y
        node_dy[node] = dy
        node += 1
        for st in range(nsteps):
            s = a + st * h
            k1, d1 = _rhs_np(y, dy, nloc, ncol, nvec(s), *tail)
            k2, d2 = _rhs_np(
                y + 0.5 * h * k1, dy + 0.5 * h * d1, nloc, ncol, nvec(s + 0.5 * h), *tail
            )
            k3, d3 = _rhs_np(
                y + 0.5 * h * k2, dy + 0.5 * h * d2, nloc, ncol, nvec(s + 0.5 * h), *tail
            )
            s_end = b if st == nsteps - 1 else s + h
            k4, d4 = _rhs_np(y + h * k3, dy + h * d3, nloc, ncol, nvec(s_end), *tail)
            y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            dy = dy + h / 6.0 * (d1 + 2 * d2 + 2 * d3 + d4)
            qn = np.linalg.norm(y[3:7])
            y[3:7] /= qn
            dot = y[3:7] @ dy[3:7]
            dy[3:7] = (dy[3:7] - np.outer(y[3:7], dot)) / qn
            if node in starts:
                end_y[kseg] = y
                end_dy[kseg] = dy
                kseg = starts[node]
                y[3:7] = seg_q[kseg]
                y[7:10] = seg_m[kseg]
                dy = _seed_np(seg_q[kseg], nloc, ncol)
            node_s[node] = s_end
            node_y[node] = y
            node_dy[node] = dy
            node += 1
        if i < n_iv - 1:
            y[7:10] -= iv_jump[i]
    end_y[K - 1] = y
    end_dy[K - 1] = dy


def _qmul_conj_np(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``a (x) conj(q)`` for a (4, ...) and q (4,)."""
    return _qmul_np(a, np.array([q[0], -q[1], -q[2], -q[3]]).reshape(4, *([1] * (a.ndim - 1))))


def assemble_np(seg_q, seg_m, nloc, ncol, m_tip, end_y, end_dy, F, Jz, Jp):
    """Pure-numpy twin of :func:`assemble_nb`."""
    K = len(seg_q)
    F[:] = 0.0
    Jz[:] = 0.0
    Jp[:] = 0.0
    row = 0
    for k in range(K):
        z0, lsl = (0, slice(nloc - 3, nloc)) if k == 0 else (3 + 6 * (k - 1), slice(0, 6))
        nl = 3 if k == 0 else 6
        if k < K - 1:
            qn = seg_q[k + 1]
            c = _qmul_conj_np(end_y[k, 3:7], qn)
            sg = 1.0
            if c[0] < 0:
                sg, c = -1.0, -c
            F[row : row + 3] = 2 * c[1:]
            Jz[row : row + 3, z0 : z0 + nl] = 2 * sg * _qmul_conj_np(end_dy[k, 3:7, lsl], qn)[1:]
            Jp[row : row + 3] = 2 * sg * _qmul_conj_np(end_dy[k, 3:7, nloc:], qn)[1:]
            zt = 3 + 6 * k
            cx, cy, cz = c[1:]
            Jz[row : row + 3, zt : zt + 3] = -(
                c[0] * np.eye(3) + np.array([[0, -cz, cy], [cz, 0, -cx], [-cy, cx, 0]])
            )
            F[row + 3 : row + 6] = end_y[k, 7:10] - seg_m[k + 1]
            Jz[row + 3 : row + 6, z0 : z0 + nl] = end_dy[k, 7:10, lsl]
            Jp[row + 3 : row + 6] = end_dy[k, 7:10, nloc:]
            Jz[row + 3 : row + 6, zt + 3 : zt + 6] = -np.eye(3)
            row += 6
        else:
            F[row : row + 3] = end_y[k, 7:10] - m_tip
            Jz[row : row + 3, z0 : z0 + nl] = end_dy[k, 7:10, lsl]
            Jp[row : row + 3] = end_dy[k, 7:10, nloc:]


def step_measures_np(step, nloc, length, end_y, end_dy):
    """Pure-numpy twin of :func:`step_measures_nb`."""
    K = len(end_y)
    pred = 0.0
    rots = []
    rotsum = 0.0
    for k in range(K):
        if k == 0:
            z, lsl = step[0:3], slice(nloc - 3, nloc)
        else:
            z, lsl = step[3 + 6 * (k - 1) : 3 + 6 * k], slice(0, 6)
            th = np.linalg.norm(z[0:3])
            rots.append(th)
            rotsum += th
        pred += np.linalg.norm(end_dy[k, 0:3, lsl] @ z)
        dq = end_dy[k, 3:7, lsl] @ z
        om = np.linalg.norm(2.0 * _qmul_conj_np(dq, end_y[k, 3:7])[1:])
        rots.append(om)
        if k == K - 1:
            rotsum += om
    return pred + length * rotsum, max(rots)


def shoot_eval_np(
    p0,
    seg_node,
    seg_q,
    seg_m,
    nloc,
    ncol,
    iv_a,
    iv_b,
    iv_steps,
    iv_sec,
    iv_nb,
    iv_f,
    iv_jump,
    sec_ustar,
    sec_kinv,
    ch_sec,
    ch_a,
    ch_b,
    m_tip,
    length,
    node_s,
    node_y,
    node_dy,
    end_y,
    end_dy,
    F,
    Jz,
    Jp,
    step,
):
    """Pure-numpy twin of :func:`shoot_eval_nb`."""
    integrate_np(
        p0,
        seg_node,
        seg_q,
        seg_m,
        nloc,
        ncol,
        iv_a,
        iv_b,
        iv_steps,
        iv_sec,
        iv_nb,
        iv_f,
        iv_jump,
        sec_ustar,
        sec_kinv,
        ch_sec,
        ch_a,
        ch_b,
        node_s,
        node_y,
        node_dy,
        end_y,
        end_dy,
    )
    assemble_np(seg_q, seg_m, nloc, ncol, m_tip, end_y, end_dy, F, Jz, Jp)
    out = np.zeros(6)
    out[0] = np.linalg.norm(F)
    out[4] = np.linalg.norm(F[-3:])
    if not np.isfinite(out[0]) or not np.all(np.isfinite(Jz)):
        return out
    try:
        step[:] = np.linalg.solve(Jz, -F)
    except np.linalg.LinAlgError:
        return out
    if np.linalg.cond(Jz) > 1e14:
        return out
    pred, rotmax = step_measures_np(step, nloc, length, end_y, end_dy)
    out[1] = pred
    out[3] = rotmax
    out[2] = 1.0 if np.isfinite(pred) else 0.0
    return out


def _qmul_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (4, ...) x (4, ...), scalar first."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def postprocess_np(
    node_s, node_y, node_iv, iv_b, iv_nb, iv_f, iv_sec, sec_ustar, sec_kinv, R_out, n_out, u_out
):
    """Pure-numpy twin of :func:`postprocess_nb`."""
    R = _rot_np(node_y[:, 3:7].T)
    R_out[:] = R
    n_out[:] = iv_nb[node_iv] + iv_f[node_iv] * (iv_b[node_iv] - node_s)[:, None]
    sec = iv_sec[node_iv]
    v = np.einsum("kji,kj->ki", R, node_y[:, 7:10])
    u_out[:] = sec_ustar[sec] + sec_kinv[sec] * v


def _focal_np(A: np.ndarray) -> np.ndarray:
    det = np.linalg.det(A)
    tr = np.trace(A, axis1=-2, axis2=-1)
    c2 = 0.5 * (tr**2 - np.trace(A @ A, axis1=-2, axis2=-1))
    disc = tr * tr - 3.0 * c2
    lc = (tr - np.sqrt(np.maximum(disc, 0.0))) / 3.0
    two_neg = (disc >= 0) & (lc < 0) & (((lc - tr) * lc + c2) * lc - det >= 0)
    return ~(det > 0) | two_neg


def unstable_node_np(node_dy, seg_node, nloc, end_y, end_dy):
    """Pure-numpy twin of :func:`unstable_node_nb`."""
    K = len(seg_node)
    N = node_dy.shape[0]
    off = 6 - nloc
    T = np.zeros((6, 3))
    T[3:6] = np.eye(3)
    bounds = [*(int(b) for b in seg_node[1:]), N]
    start = 1
    for k in range(K):
        if k > 0:
            dq = end_dy[k - 1, 3:7, :nloc]
            om = 2.0 * _qmul_conj_np(dq, end_y[k - 1, 3:7])[1:]
            Phi = np.zeros((6, 6))
            Phi[:, off:] = np.concatenate([om, end_dy[k - 1, 7:10, :nloc]], axis=0)
            T = Phi @ T
        stop = bounds[k]
        A = node_dy[start:stop, 7:10, :nloc] @ T[off:]
        bad = _focal_np(A)
        if np.any(bad):
            return start + int(np.argmax(bad))
        start = stop
    return -1


def _drot_batch_np(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Derivative of R(q) for unit q (N, 4) along dq (N, 4, k) with q . dq = 0 -> (N, 3, 3, k)."""
    w, x, y, z = (q[:, i, None] for i in range(4))
    a, b, c, d = (dq[:, i, :] for i in range(4))
    rows = [
        [
            -4 * (y * c + z * d),
            2 * (b * y + x * c - a * z - w * d),
            2 * (b * z + x * d + a * y + w * c),
        ],
        [
            2 * (b * y + x * c + a * z + w * d),
            -4 * (x * b + z * d),
            2 * (c * z + y * d - a * x - w * b),
        ],
        [
            2 * (b * z + x * d - a * y - w * c),
            2 * (c * z + y * d + a * x + w * b),
            -4 * (x * b + y * c),
        ],
    ]
    return np.stack([np.stack(r, axis=1) for r in rows], axis=1)


def station_jacobians_np(
    node_y,
    node_dy,
    seg_node,
    nloc,
    D,
    end_dy,
    Rn,
    un,
    node_sec,
    kinv,
    ch_sec,
    ch_a,
    ch_b,
    dpos,
    dtan,
    dpp,
    rot,
):
    """Pure-numpy twin of :func:`station_jacobians_nb`."""
    N = node_y.shape[0]
    seg_of = np.searchsorted(seg_node, np.arange(N), side="right") - 1
    T = np.einsum("nrl,nlc->nrc", node_dy[:, :, :nloc], D[seg_of]) + node_dy[:, :, nloc:]
    if len(seg_node) > 1:
        ends = np.einsum("krl,klc->krc", end_dy[:, 0:3, :nloc], D) + end_dy[:, 0:3, nloc:]
        offs = np.concatenate([np.zeros((1, *ends.shape[1:])), np.cumsum(ends[:-1], axis=0)])
        T[:, 0:3, :] += offs[seg_of]
    q = node_y[:, 3:7]
    m = node_y[:, 7:10]
    dR = _drot_batch_np(q, T[:, 3:7, :])
    dpos[:] = T[:, 0:3, :]
    dtan[:] = dR[:, :, 2, :]
    dv = np.einsum("kjic,kj->kic", dR, m) + np.einsum("kji,kjc->kic", Rn, T[:, 7:10, :])
    du = kinv[node_sec][:, :, None] * dv
    on_sec = (ch_sec[None, :] == node_sec[:, None]).astype(float)
    du += (ch_a.T[None] - ch_b.T[None] * un[:, :, None]) * on_sec[:, None, :]
    d1, d2 = Rn[:, :, 0], Rn[:, :, 1]
    dpp[:] = (
        du[:, None, 1, :] * d1[:, :, None]
        + un[:, None, 1, None] * dR[:, :, 0, :]
        - du[:, None, 0, :] * d2[:, :, None]
        - un[:, None, 0, None] * dR[:, :, 1, :]
    )
    w, x, y, z = (q[:, i, None] for i in range(4))
    a, b, c, d = (T[:, 3 + i, :] for i in range(4))
    rot[:] = 2.0 * np.stack(
        [
            -a * x + b * w - c * z + d * y,
            -a * y + c * w - d * x + b * z,
            -a * z + d * w - b * y + c * x,
        ],
        axis=1,
    )
