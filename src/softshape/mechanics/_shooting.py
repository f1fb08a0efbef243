"""Shooting for the rod statics solver: the problem of one rod, pressure set and load set on its
grid (:class:`_Shooter`: integration of the segments, residuals, Jacobians, reused work arrays)
and the damped Newton on the segment starts' frames and moments (:func:`_newton`).

Used by ``_solver`` (``docs/rod.md``, "Method") and by the contact solvers' lean rod solves.
"""

from __future__ import annotations

import numpy as np

from .._status import RodStatus
from ._rod_setup_kernels import segment_update_nb, unloaded_nodes_nb

_MAX_STEP_ROT = 1.0  # [rad] largest frame rotation of one Newton step
_SPARE_MAX_NODES = 1024  # work arrays of larger grids are not kept for the next solve


class _Shooter:
    """(Multiple) shooting evaluations for one rod, pressure set and load set.

    The unknowns are the frames ``seg_q`` (K, 4) and moments ``seg_m`` (K, 3) at the segment
    starts (``seg_q[0]`` is the clamp frame, fixed). Buffers hold the last evaluation.
    """

    def __init__(self, spec, grid, kinv, ustar, ch_a, ch_b, n_pcols, seg_node, kernels):
        self.spec = spec
        self.grid = grid
        self.ls = grid.ls
        self.seg_node = seg_node
        self.K = K = len(seg_node)
        self.nloc = 3 if K == 1 else 6
        self.ncol = self.nloc + n_pcols
        self.nz = 3 + 6 * (K - 1)
        self.eval = kernels.shoot_eval
        self.post = kernels.postprocess
        self._unstable = kernels.unstable_node
        self.station_jac = kernels.station_jacobians
        # the work arrays: those of an earlier solve on this grid when one was released
        key = (K, self.ncol)
        pool = grid.spare.get(key)
        bufs = None
        if pool:
            try:
                bufs = pool.pop()
            except IndexError:  # another thread took the last one
                pass
        if bufs is None:
            bufs = _work_arrays(grid.n_nodes, K, self.ncol, self.nz, n_pcols)
        self._bufs = (key, bufs)
        (
            self.node_s,
            self.node_y,
            self.node_dy,
            self.end_y,
            self.end_dy,
            self.F,
            self.Jz,
            self.Jp,
            self.step,
            self._un_s,
            self._un_y,
        ) = bufs
        self.L = spec._length
        self.p0 = spec._p0
        self.q0 = spec._q0
        self.rebind(kinv, ustar, ch_a, ch_b)

    def rebind(self, kinv, ustar, ch_a, ch_b) -> None:
        """Start a solve with these section parameters (of other pressures: the grid, the
        loads and the work arrays stay): no evaluations yet, at load factor 1."""
        self.kinv = kinv
        self.ustar = ustar
        self.ch_a = ch_a
        self.ch_b = ch_b
        self.step.fill(0.0)
        self.nfev = 0
        ls = self.ls
        self.lam = 1.0  # set_lambda(1.0)
        self.nb, self.f, self.jump, self.mtip = ls.iv_nb, ls.iv_f, ls.iv_jump, ls.m_tip

    def set_lambda(self, lam: float) -> None:
        if lam == self.lam:
            return
        ls = self.ls
        self.lam = lam
        if lam == 1.0:
            self.nb, self.f, self.jump, self.mtip = ls.iv_nb, ls.iv_f, ls.iv_jump, ls.m_tip
        else:
            self.nb = ls.iv_nb * lam
            self.f = ls.iv_f * lam
            self.jump = ls.iv_jump * lam
            self.mtip = ls.m_tip * lam

    def __call__(self, seg_q: np.ndarray, seg_m: np.ndarray):
        self.nfev += 1
        ls = self.ls
        out = self.eval(
            self.p0,
            self.seg_node,
            seg_q,
            seg_m,
            self.nloc,
            self.ncol,
            ls.iv_a,
            ls.iv_b,
            self.grid.iv_steps,
            ls.iv_sec,
            self.nb,
            self.f,
            self.jump,
            self.ustar,
            self.kinv,
            self.spec._ch_sec,
            self.ch_a,
            self.ch_b,
            self.mtip,
            self.L,
            self.node_s,
            self.node_y,
            self.node_dy,
            self.end_y,
            self.end_dy,
            self.F,
            self.Jz,
            self.Jp,
            self.step,
        )
        # the measures as plain floats: the Newton loop reads them several times
        return out.tolist(), self.step.copy()

    def release(self) -> None:
        """Hand the work arrays to the next solve on this grid (call when done with them: the
        solution built from them holds copies)."""
        key, bufs = self._bufs
        if self.grid.n_nodes <= _SPARE_MAX_NODES:
            self.grid.spare.setdefault(key, []).append(bufs)

    def update(self, seg_q: np.ndarray, seg_m: np.ndarray, dz: np.ndarray, alpha: float = 1.0):
        """The unknowns after the Newton correction ``alpha dz`` (new arrays)."""
        q = np.empty(seg_q.shape)
        m = np.empty(seg_m.shape)
        segment_update_nb(seg_q, seg_m, dz, alpha, q, m)
        return q, m

    def unstable_at(self) -> float | None:
        """Arc length of the first focal point of the last evaluation, or None if stable."""
        k = self._unstable(self.node_dy, self.seg_node, self.nloc, self.end_y, self.end_dy)
        return None if k < 0 else float(self.node_s[k])

    def unloaded(self) -> tuple[np.ndarray, np.ndarray]:
        """Node arc lengths, positions and quaternions of the unloaded rod (``m = 0``): the
        closed-form arcs of ``u = u*`` on the grid's nodes."""
        ls = self.ls
        node_s = self._un_s
        node_y = self._un_y
        unloaded_nodes_nb(
            self.p0,
            self.q0,
            ls.iv_a,
            ls.iv_b,
            self.grid.iv_steps,
            ls.iv_sec,
            self.ustar,
            node_s,
            node_y,
        )
        return node_s, node_y[:, 0:3], node_y[:, 3:7]


def _work_arrays(n_nodes: int, K: int, ncol: int, nz: int, n_pcols: int) -> tuple:
    """The work arrays of a :class:`_Shooter` (every one filled by the kernels before it is
    read): nodes, segment ends, residual, Jacobians, step, and the unloaded rod's nodes."""
    return (
        np.empty(n_nodes),
        np.empty((n_nodes, 10)),
        np.empty((n_nodes, 10, ncol)),
        np.empty((K, 10)),
        np.empty((K, 10, ncol)),
        np.empty(nz),
        np.empty((nz, nz)),
        np.empty((nz, n_pcols)),
        np.empty(nz),
        np.empty(n_nodes),
        np.empty((n_nodes, 10)),
    )


def _newton(shoot: _Shooter, seg_q, seg_m, tol: float, max_iter: int, rfloor: float):
    """Damped Newton (natural-level test, rotation trust region).

    Returns ``(status, seg_q, seg_m, out, nit)`` (status a :class:`RodStatus` other than
    ``UNSTABLE``); the shooter's buffers hold the returned iterate.
    """
    out, step = shoot(seg_q, seg_m)
    nit = 0
    while True:
        if out[2] == 0.0:
            return RodStatus.NUMERICAL_FAILURE, seg_q, seg_m, out, nit
        if out[1] <= tol or out[0] <= rfloor:
            return RodStatus.CONVERGED, seg_q, seg_m, out, nit
        if nit >= max_iter:
            return RodStatus.ITERATION_LIMIT, seg_q, seg_m, out, nit
        # trust region: one step may turn a frame by at most _MAX_STEP_ROT (keeps Newton on the
        # branch it starts on instead of jumping to a looped one)
        alpha = min(1.0, _MAX_STEP_ROT / out[3]) if out[3] > 0 else 1.0
        accepted = False
        for _ in range(8):
            q_try, m_try = shoot.update(seg_q, seg_m, step, alpha)
            o2, s2 = shoot(q_try, m_try)
            # natural monotonicity test: the next Newton correction must shrink
            if o2[2] != 0.0 and o2[1] <= (1.0 - 0.25 * alpha) * out[1]:
                accepted = True
                break
            alpha *= 0.5
        nit += 1
        if not accepted:
            out, step = shoot(seg_q, seg_m)  # restore the buffers of the last iterate
            return RodStatus.STALLED, seg_q, seg_m, out, nit
        seg_q, seg_m, out, step = q_try, m_try, o2, s2
