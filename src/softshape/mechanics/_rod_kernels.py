"""Compiled kernels of the rod solver (numba).

The integration with its tangent columns, the shooting residual and its Newton step are one
compiled scheme written out component by component, so that numba emits straight-line code
without temporary arrays. The stability test and the station Jacobians, which read the tangent
columns this scheme leaves behind, are in :mod:`._rod_stability_kernels`; the per-solve set-up
kernels in :mod:`._rod_setup_kernels`.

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

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .._geometry_nb import (
    matrix_from_quaternion,
    matrix_from_quaternion_derivative,
    pure_qmul,
    qmul_conj,
    qmul_pure,
    rotation_vector_of_change,
)
from .._kernel_cache import njit
from ._rod_stability_kernels import station_jacobians_nb, unstable_node_nb

__all__ = [
    "NUMBA_KERNELS",
    "RodKernels",
    "assemble_nb",
    "integrate_nb",
    "newton_step_nb",
    "postprocess_nb",
    "shoot_eval_nb",
    "station_jacobians_nb",
    "step_measures_nb",
    "unstable_node_nb",
]


@njit(cache=True, error_model="numpy")
def _rhs(
    y,
    dy,
    nloc,
    ncol,
    n0,
    n1,
    n2,
    us0,
    us1,
    us2,
    ki0,
    ki1,
    ki2,
    sec,
    ch_sec,
    ch_a,
    ch_b,
    f,
    df,
    R,
    dR,
):
    w, x, yy, z = y[3], y[4], y[5], y[6]
    matrix_from_quaternion(w, x, yy, z, R)
    m0, m1, m2 = y[7], y[8], y[9]
    v0 = R[0, 0] * m0 + R[1, 0] * m1 + R[2, 0] * m2
    v1 = R[0, 1] * m0 + R[1, 1] * m1 + R[2, 1] * m2
    v2 = R[0, 2] * m0 + R[1, 2] * m1 + R[2, 2] * m2
    u0 = us0 + ki0 * v0
    u1 = us1 + ki1 * v1
    u2 = us2 + ki2 * v2
    t0, t1, t2 = R[0, 2], R[1, 2], R[2, 2]
    f[0] = t0
    f[1] = t1
    f[2] = t2
    qw, qx, qy, qz = qmul_pure(w, x, yy, z, u0, u1, u2)
    f[3] = 0.5 * qw
    f[4] = 0.5 * qx
    f[5] = 0.5 * qy
    f[6] = 0.5 * qz
    # m' = -t x n = n x t
    f[7] = n1 * t2 - n2 * t1
    f[8] = n2 * t0 - n0 * t2
    f[9] = n0 * t1 - n1 * t0
    for c in range(ncol):
        a = dy[3, c]
        b = dy[4, c]
        cc = dy[5, c]
        d = dy[6, c]
        matrix_from_quaternion_derivative(w, x, yy, z, a, b, cc, d, R, dR)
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
        du0 = ki0 * dv0
        du1 = ki1 * dv1
        du2 = ki2 * dv2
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
        # d/dc of q (0, u) / 2: dq (0, u) / 2 + q (0, du) / 2
        pw, px, py, pz = qmul_pure(a, b, cc, d, u0, u1, u2)
        qw, qx, qy, qz = qmul_pure(w, x, yy, z, du0, du1, du2)
        df[3, c] = 0.5 * (pw + qw)
        df[4, c] = 0.5 * (px + qx)
        df[5, c] = 0.5 * (py + qy)
        df[6, c] = 0.5 * (pz + qz)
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
        for i in range(3):  # 0.5 (0, e_i) q
            e0 = 0.5 if i == 0 else 0.0
            e1 = 0.5 if i == 1 else 0.0
            e2 = 0.5 if i == 2 else 0.0
            dy[3, i], dy[4, i], dy[5, i], dy[6, i] = pure_qmul(e0, e1, e2, q[0], q[1], q[2], q[3])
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
    for r in range(3):
        y[r] = p0[r]
        y[7 + r] = seg_m[0, r]
    for r in range(4):
        y[3 + r] = seg_q[0, r]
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
        # the section's u* and K^-1 as scalars: fewer arguments per right-hand-side call
        us0, us1, us2 = sec_ustar[sec, 0], sec_ustar[sec, 1], sec_ustar[sec, 2]
        ki0, ki1, ki2 = sec_kinv[sec, 0], sec_kinv[sec, 1], sec_kinv[sec, 2]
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
                us0,
                us1,
                us2,
                ki0,
                ki1,
                ki2,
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
                us0,
                us1,
                us2,
                ki0,
                ki1,
                ki2,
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
                us0,
                us1,
                us2,
                ki0,
                ki1,
                ki2,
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
                us0,
                us1,
                us2,
                ki0,
                ki1,
                ki2,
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
            cw, cx, cy, cz = qmul_conj(
                end_y[k, 3], end_y[k, 4], end_y[k, 5], end_y[k, 6], qn[0], qn[1], qn[2], qn[3]
            )
            sg = 1.0
            if cw < 0.0:
                sg = -1.0
                cw, cx, cy, cz = -cw, -cx, -cy, -cz
            F[row] = 2.0 * cx
            F[row + 1] = 2.0 * cy
            F[row + 2] = 2.0 * cz
            for j in range(nl):
                c = l0 + j
                _, dx, dyy, dz = qmul_conj(
                    end_dy[k, 3, c],
                    end_dy[k, 4, c],
                    end_dy[k, 5, c],
                    end_dy[k, 6, c],
                    qn[0],
                    qn[1],
                    qn[2],
                    qn[3],
                )
                Jz[row, z0 + j] = 2.0 * sg * dx
                Jz[row + 1, z0 + j] = 2.0 * sg * dyy
                Jz[row + 2, z0 + j] = 2.0 * sg * dz
            for j in range(npc):
                c = nloc + j
                _, dx, dyy, dz = qmul_conj(
                    end_dy[k, 3, c],
                    end_dy[k, 4, c],
                    end_dy[k, 5, c],
                    end_dy[k, 6, c],
                    qn[0],
                    qn[1],
                    qn[2],
                    qn[3],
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
        o0, o1, o2 = rotation_vector_of_change(end_y[k, 3:7], qa, qb, qc, qd)
        om = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        rotmax = max(rotmax, om)
        if k == K - 1:
            rotsum += om
    return pred + length * rotsum, rotmax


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

    Two compiled calls, :func:`integrate_nb` and :func:`newton_step_nb` (one compiled
    function holding both would compile the integration a second time).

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
    # the kernel fills an array made here: an array returned by a kernel costs more (boxing)
    out = np.zeros(6)
    newton_step_nb(seg_q, seg_m, nloc, ncol, m_tip, length, end_y, end_dy, F, Jz, Jp, step, out)
    return out


@njit(cache=True, error_model="numpy")
def newton_step_nb(seg_q, seg_m, nloc, ncol, m_tip, length, end_y, end_dy, F, Jz, Jp, step, out):
    """Residual, Jacobians and Newton step from the segment ends of an integration.

    Fills ``out`` (6,), zeros on entry, as :func:`shoot_eval_nb` returns it.
    """
    assemble_nb(seg_q, seg_m, nloc, ncol, m_tip, end_y, end_dy, F, Jz, Jp)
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
        return
    for r in range(nz):
        for c in range(nz):
            if not np.isfinite(Jz[r, c]):
                return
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
            return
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


@njit(cache=True, error_model="numpy")
def postprocess_nb(
    node_s, node_y, node_iv, iv_b, iv_nb, iv_f, iv_sec, sec_ustar, sec_kinv, R_out, n_out, u_out
):
    """Frames, internal forces and curvatures at the nodes (fills the three outputs)."""
    R = np.empty((3, 3))
    for k in range(node_s.shape[0]):
        i = node_iv[k]
        sec = iv_sec[i]
        matrix_from_quaternion(node_y[k, 3], node_y[k, 4], node_y[k, 5], node_y[k, 6], R)
        lv = iv_b[i] - node_s[k]
        for r in range(3):
            n_out[k, r] = iv_nb[i, r] + iv_f[i, r] * lv
            for c in range(3):
                R_out[k, r, c] = R[r, c]
        for c in range(3):
            v = R[0, c] * node_y[k, 7] + R[1, c] * node_y[k, 8] + R[2, c] * node_y[k, 9]
            u_out[k, c] = sec_ustar[sec, c] + sec_kinv[sec, c] * v


class RodKernels(NamedTuple):
    """A kernel set of the rod solver: the functions :func:`solve_statics` calls.

    Each takes and fills the arrays of its numba implementation here (``shoot_eval_nb``,
    ``postprocess_nb``, ``unstable_node_nb``, ``station_jacobians_nb``).
    """

    shoot_eval: Callable
    postprocess: Callable
    unstable_node: Callable
    station_jacobians: Callable


#: The compiled kernels (the default ``backend="numba"``).
NUMBA_KERNELS = RodKernels(
    shoot_eval=shoot_eval_nb,
    postprocess=postprocess_nb,
    unstable_node=unstable_node_nb,
    station_jacobians=station_jacobians_nb,
)
