"""Pure-numpy reference twins of the rod solver's numba kernels.

Same discrete scheme as :mod:`softshape.mechanics._rod_kernels` (same arguments and outputs),
vectorised over the tangent columns. ``NUMPY_KERNELS`` is a kernel set for
``solve_statics(..., backend=NUMPY_KERNELS)``.
"""

from __future__ import annotations

import numpy as np

from softshape._geometry import matrix_from_quaternion, quaternion_conjugate, quaternion_multiply
from softshape.mechanics._rod_kernels import RodKernels

__all__ = [
    "NUMPY_KERNELS",
    "assemble_np",
    "distal_moments_np",
    "integrate_np",
    "postprocess_np",
    "shoot_eval_np",
    "station_jacobians_np",
    "step_measures_np",
    "unstable_node_np",
]


def _rot_np(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of ``q / |q|``, q (4, ...) -> (..., 3, 3)."""
    return matrix_from_quaternion(np.moveaxis(q, 0, -1))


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


def _qmul_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (4, ...) x (4, ...), scalar first."""
    return np.moveaxis(quaternion_multiply(np.moveaxis(a, 0, -1), np.moveaxis(b, 0, -1)), -1, 0)


def _qmul_pure_np(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``q (x) (0, u)`` for q (4, ...) and u (3, ...)."""
    u = np.asarray(u)
    return _qmul_np(q, np.concatenate([np.zeros((1, *u.shape[1:])), u]))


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
    qc = quaternion_conjugate(q).reshape(4, *([1] * (a.ndim - 1)))
    return _qmul_np(a, qc)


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


def distal_moments_np(
    ls,
    spec,
    gravity: np.ndarray,
    s_nodes: np.ndarray,
    p_nodes: np.ndarray,
    p_points: np.ndarray,
    idx: np.ndarray,
) -> np.ndarray:
    """Pure-numpy twin of ``distal_moments_nb`` (called as ``_grid._distal_moments``).

    Moments ``m(s_j)`` at nodes ``idx`` from the balance of the distal loads on a shape.

    ``m(s) = M_tip + sum_{s_i > s} M_i + sum_{s_i > s} (p_i - p(s)) x F_i
    + int_s^L (p - p(s)) x mu g``; ``p_points`` are the positions of ``ls.pt_force``
    (weight integrated with the trapezoid rule on the nodes). Returns ``(len(idx), 3)``.
    """
    if len(idx) == 1 and idx[0] == 0:  # the base moment: every load counts
        p0 = p_nodes[0]
        r = p_points - p0
        F = ls.pt_force
        M = ls.moment_sum + np.stack(
            [
                r[:, 1] * F[:, 2] - r[:, 2] * F[:, 1],
                r[:, 2] * F[:, 0] - r[:, 0] * F[:, 2],
                r[:, 0] * F[:, 1] - r[:, 1] * F[:, 0],
            ],
            axis=-1,
        ).sum(axis=0)
        if ls.has_weight:
            ds = s_nodes[1:] - s_nodes[:-1]
            sec = (
                np.searchsorted(spec._breaks, 0.5 * (s_nodes[1:] + s_nodes[:-1]), side="right") - 1
            )
            np.clip(sec, 0, spec.n_sections - 1, out=sec)
            w = spec._sec_mu[sec] * ds
            rc = w @ (0.5 * (p_nodes[1:] + p_nodes[:-1])) - w.sum() * p0
            M = M + np.cross(rc, gravity)
        return M[None, :]
    out = np.empty((len(idx), 3))
    has_w = ls.has_weight
    if has_w:
        ds = s_nodes[1:] - s_nodes[:-1]
        mid = 0.5 * (s_nodes[1:] + s_nodes[:-1])
        sec = np.searchsorted(spec._breaks, mid, side="right") - 1
        np.clip(sec, 0, spec.n_sections - 1, out=sec)
        w = spec._sec_mu[sec] * ds
        wp = w[:, None] * (0.5 * (p_nodes[1:] + p_nodes[:-1]))
        # suffix sums over node intervals
        W = np.concatenate([np.cumsum(w[::-1])[::-1], [0.0]])
        WP = np.concatenate([np.cumsum(wp[::-1], axis=0)[::-1], np.zeros((1, 3))])
    for r, j in enumerate(idx):
        sj = s_nodes[j]
        pj = p_nodes[j]
        sel = ls.pt_s > sj + 1e-15 * spec.length_m
        rr = p_points[sel] - pj
        F = ls.pt_force[sel]
        M = ls.m_tip + ls.iv_jump[ls.iv_b > sj].sum(axis=0) if j > 0 else ls.moment_sum.copy()
        M = M + np.stack(
            [
                rr[:, 1] * F[:, 2] - rr[:, 2] * F[:, 1],
                rr[:, 2] * F[:, 0] - rr[:, 0] * F[:, 2],
                rr[:, 0] * F[:, 1] - rr[:, 1] * F[:, 0],
            ],
            axis=-1,
        ).sum(axis=0)
        if has_w:
            M = M + np.cross(WP[j] - W[j] * pj, gravity)
        out[r] = M
    return out


NUMPY_KERNELS = RodKernels(
    shoot_eval=shoot_eval_np,
    postprocess=postprocess_np,
    unstable_node=unstable_node_np,
    station_jacobians=station_jacobians_np,
)
