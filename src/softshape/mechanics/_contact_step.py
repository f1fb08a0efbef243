"""One Newton step of the contact statics on the contact forces: the linear complementarity
problem of the linearised rod (:func:`lcp`), the compliance of the candidate stations with
normals that follow the contact points, and the mixed step with stuck (held in the tangent
plane by an elastic stick) and slipping contacts (Coulomb friction; :func:`lemke`).

Used by ``_contact_newton`` (its active-set iterations); the method is described in
``docs/contact.md`` ("Method", "Friction").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import nnls

from ._compliance import point_force_compliance_blocks
from ._contact_step_kernels import follower_lcp_nb, lcp_nb, predicted_normals_nb

if TYPE_CHECKING:  # annotations only: the iterations import this module
    from ._contact_newton import Problem, State
    from ._solver import RodSolution

FREE, STICK, SLIP = 0, 1, 2  # a contact's mode: frictionless or free, stuck, slipping


class _Unstable(Exception):
    """A rod solve failed, or the linearised rod has no unique response."""


def _section_kinv(prob) -> np.ndarray:
    """Inverse section stiffnesses (n_sections, 3) of the compliance at the problem's pressures,
    kept with its loads (never written)."""
    store = prob.loads._cache.setdefault("contact_kinv", {})
    key = (prob.spec, tuple(prob.P.tolist()))
    hit = store.get(key)
    if hit is None:
        if len(store) >= 8:
            store.clear()
        hit = store[key] = 1.0 / prob.spec.section_stiffness(prob.P)[0]
    return hit


def lcp(jac: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Forces ``x >= 0`` with ``c + J x >= 0`` and ``x . (c + J x) = 0`` (an LCP, as a QP).

    With ``J`` symmetric positive definite this is ``min 1/2 x'Jx + c'x`` over ``x >= 0``,
    solved as a non-negative least-squares problem on a square root of ``J``.
    """
    n = len(c)
    # close stations make the compliance nearly singular (a smooth Green's function): floor
    # its spectrum at a small fraction of its scale (a Cholesky factor when that suffices; the
    # eigen-decomposition is many times slower with a multi-threaded BLAS on a busy machine)
    scale = float(jac.trace()) / n
    if not scale > 0.0:
        raise _Unstable("the contact compliance is not positive (an unstable rod)")
    x = np.empty(n)
    if lcp_nb(jac, c, x) == 0:  # compiled, on the normal equations of the same problem
        return x
    try:
        chol_t = np.linalg.cholesky(jac + 1e-9 * scale * np.eye(n)).T  # A'A = J
        b = -np.linalg.solve(chol_t.T, c)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(jac)
        if not w[-1] > 0.0:
            raise _Unstable("the contact compliance is not positive (an unstable rod)") from None
        w = np.maximum(w, 1e-9 * w[-1])
        chol_t = np.sqrt(w)[:, None] * v.T
        b = -(v.T @ c) / np.sqrt(w)
    x, _r = nnls(chol_t, b, maxiter=50 * n + 50)
    return x


def _blocks(prob: Problem, st: State, sol: RodSolution) -> np.ndarray:
    """Compliance (M, 3, M, 3) [m/N] of the candidates, symmetrised."""
    s_list = [a[0] for a in st.active]
    s = np.array(s_list)
    try:
        if prob._kinv is None:
            prob._kinv = _section_kinv(prob)
        dm0 = np.empty((len(s), 3, 3))
        G = point_force_compliance_blocks(prob.spec, sol, s, prob._kinv, dm0)
    except np.linalg.LinAlgError:
        raise _Unstable("the rod has no unique linear response (an unstable equilibrium)") from None
    M = len(s)
    G2 = G.reshape(3 * M, 3 * M)
    prob._base_response = (sol, s_list, st.forces(), dm0, G2)
    return (0.5 * (G2 + G2.T)).reshape(M, 3, M, 3)


def _follower(prob, st, G, pts, use):
    """Compliance with the normals following the contact points (``dn = D dp``) of the
    stations ``use``: ``(I - G B)^-1 G`` (M, 3, M, 3), ``B = blockdiag(lam_j D_j)``; also ``D``
    (M, 3, 3)."""
    D = _normal_derivatives(prob, st, pts)
    fc = _follower_reduced(st, G, D, np.zeros((len(st.active), 3)), use)
    if fc is None:
        return G, D
    M, l3 = fc.G_L.shape[0], fc.G_L.shape[2]
    GL = fc.G_L.reshape(3 * M, l3)  # G[:, L] Y^-1 B G[L, :] as matrix products
    return G + (GL @ fc.YB @ GL.T).reshape(M, 3, M, 3), D


def newton_target(prob: Problem, st: State, sol: RodSolution, g, n_now, pts):
    """One Newton step of the normal forces: the target forces and normals, and the
    compliance's diagonal along the normals (a displacement scale per unit force)."""
    G = _blocks(prob, st, sol)
    if st.mode.any():  # a stick or slip contact (FREE is 0)
        Gf, D = _follower(prob, st, G, pts, st.mode != STICK)
        return _mixed_target(prob, st, Gf, D, g, n_now, pts)
    F_used = st.forces()
    D = _normal_derivatives(prob, st, pts)
    M = len(st.active)
    loaded = ((st.mode == FREE) & (st.lam > 0.0)).nonzero()[0]
    if loaded.size and not D[loaded].any():
        loaded = loaded[:0]  # no loaded normal turns
    l3 = 3 * loaded.size
    J0, c0, J, c = np.empty((M, M)), np.empty(M), np.empty((M, M)), np.empty(M)
    YB = np.empty((l3, l3))
    follows = follower_lcp_nb(G, n_now, g, F_used, D, st.lam, loaded, J0, c0, J, c, YB)
    follows = follows and loaded.size > 0
    for follow in (follows, False):
        if not follow:
            J, c = J0, c0
        try:
            lam_t = lcp(0.5 * (J + J.T), c)
        except _Unstable:
            if not follow:
                raise
            continue
        break
    n_t = np.empty((M, 3))
    predicted_normals_nb(G, n_now, F_used, D, lam_t, loaded, YB, follow, n_t)
    target = st.with_forces(lam_t, n_t, st.ft.copy())
    return target, J.diagonal().copy()


def _normal_derivatives(prob, st, pts) -> np.ndarray:
    """``d normal / d point`` (M, 3, 3) [1/m] at the candidates' positions."""
    if len(prob.obs) == 1:
        return prob.obs[0].normal_derivative(pts)
    M = len(st.active)
    D = np.zeros((M, 3, 3))
    ks = np.array([a[1] for a in st.active])
    for k in np.unique(ks):
        sel = ks == k
        D[sel] = prob.obs[k].normal_derivative(pts[sel])
    return D


class _FollowerCorrection:
    """The follower correction of the compliance on the loaded stations only.

    With ``B = blockdiag(lam_j D_j)`` on the loaded set ``L`` and ``Y = I - B G_LL``:
    ``(I - G B)^-1 G = G + G[:, L] Y^-1 B G[L, :]`` (Woodbury), contracted with the normals.
    """

    def __init__(self, G_L, YB, n_now):
        self.G_L, self.YB = G_L, YB  # (M, 3, 3l), (3l, 3l)
        self.U = np.einsum("ia,iak->ik", n_now, G_L)  # (M, 3l): N^T G[:, L]

    def __call__(self, F_used):
        Z = self.YB @ self.U.T  # (3l, M)
        ZF = self.YB @ np.einsum("iak,ia->k", self.G_L, F_used)
        return self.U, Z, ZF

    def correction(self, w):
        return np.einsum("iak,k->ia", self.G_L, self.YB @ np.einsum("iak,ia->k", self.G_L, w))


def _follower_reduced(st, G, D, n_now, use) -> _FollowerCorrection | None:
    """The follower correction of the loaded stations ``use``, or None when no loaded
    station's normal turns."""
    idx = np.flatnonzero(use & (st.lam > 0.0))
    if not idx.size or not np.any(D[idx]):
        return None
    l = idx.size
    B = np.zeros((l, 3, l, 3))
    for r, j in enumerate(idx):
        B[r, :, r, :] = st.lam[j] * D[j]
    B = B.reshape(3 * l, 3 * l)
    G_L = G[:, :, idx, :].reshape(-1, 3, 3 * l)
    G_LL = G_L[idx].reshape(3 * l, 3 * l)
    try:
        YB = np.linalg.solve(np.eye(3 * l) - B @ G_LL, B)
    except np.linalg.LinAlgError:
        return None
    # symmetrised as the compliance it corrects (a blended polygon normal has a slightly
    # non-symmetric derivative)
    return _FollowerCorrection(G_L, 0.5 * (YB + YB.T), n_now)


def _tangent_bases(n: np.ndarray) -> np.ndarray:
    """Two orthonormal tangents (K, 3, 2) perpendicular to each unit normal of ``n`` (K, 3)."""
    a = np.zeros_like(n)
    along_z = np.abs(n[:, 2]) < 0.9
    a[along_z, 2] = 1.0
    a[~along_z, 0] = 1.0
    t1 = a - np.einsum("ia,ia->i", a, n)[:, None] * n
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    return np.stack([t1, np.cross(n, t1)], axis=2)


def _mixed_target(prob, st, G, D, g, n_now, pts):
    """Newton step with friction. Every contact is unilateral along its normal; a stuck one
    also holds its material point in the tangent plane where its tangential force puts it
    (``P_t (p - anchor) = -c_t f_t``, ``c_t`` the stick compliance), a slipping one carries
    the friction ``mu lam t`` (lagged direction ``t``). The stuck tangential forces are
    eliminated (a Schur complement, positive definite with ``c_t > 0``) and the normal forces
    solve an LCP (non-symmetric with slipping contacts: Lemke)."""
    M = len(st.active)
    stick = st.mode == STICK
    S = np.flatnonzero(stick)
    slip = st.mode == SLIP
    F_used = st.forces()
    G2 = G.reshape(3 * M, 3 * M)
    nrm = n_now.copy()
    nrm[S] = st.normals[S]  # a stuck contact keeps its anchor's normal
    dirs = nrm.copy()  # the force per unit normal force: the normal, plus friction
    if slip.any():
        dirs[slip] += prob.friction * _slip_tangents(st.slip_dir[slip], nrm[slip])
    G4 = G.reshape(M, 3, M, 3)
    NtG = np.einsum("ia,iajb->ijb", nrm, G4)  # (M, M, 3): n_i^T G_ij
    Jn = np.einsum("ijb,jb->ij", NtG, nrm)  # N^T G N
    Jd = Jn if not slip.any() else np.einsum("ijb,jb->ij", NtG, dirs)
    c = g - np.einsum("ijb,jb->i", NtG, F_used)
    if S.size:
        c_t = prob.stick_c
        T = _tangent_bases(nrm[S])  # (S, 3, 2)
        TtG = np.einsum("rak,rajb->rkjb", T, G4[S]).reshape(2 * S.size, M, 3)
        K = np.einsum("psb,sbk->psk", TtG[:, S, :], T).reshape(2 * S.size, 2 * S.size)
        K = 0.5 * (K + K.T) + c_t * np.eye(2 * S.size)
        r_t = np.einsum("rak,ra->rk", T, st.anchor[S] - pts[S]).ravel()
        rhs = np.c_[r_t + np.einsum("pjb,jb->p", TtG, F_used), np.einsum("pjb,jb->pj", TtG, dirs)]
        try:
            chol = np.linalg.cholesky(K)
            X = np.linalg.solve(chol.T, np.linalg.solve(chol, rhs))
        except np.linalg.LinAlgError:
            raise _Unstable("the stick contacts' tangential compliance is singular") from None
        x0, X1 = X[:, 0], X[:, 1:]
        NtGT = np.einsum("isb,sbk->isk", NtG[:, S, :], T).reshape(M, 2 * S.size)
        c = c + NtGT @ x0
        Jd = Jd - NtGT @ X1
    if slip.any():
        lam = _nonsymmetric_lcp(Jd, c)
    else:
        lam = lcp(0.5 * (Jd + Jd.T), c)
    F_new = lam[:, None] * dirs
    if S.size:
        ft_S = np.einsum("rak,rk->ra", T, (x0 - X1 @ lam).reshape(-1, 2))
        F_new[S] += ft_S
    dp = (G2 @ (F_new - F_used).ravel()).reshape(M, 3)
    target = st.copy()
    target.lam = lam
    U = np.flatnonzero(~stick)
    n_t = n_now[U] + np.einsum("iab,ib->ia", D[U], dp[U])
    target.normals[U] = n_t / np.linalg.norm(n_t, axis=1)[:, None]
    if S.size:
        target.ft[S] = ft_S
    refresh_slip(target, prob.friction)
    return target, Jn.diagonal().copy()


def _slip_tangents(slip_dir: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The unit slip directions ``slip_dir`` (K, 3) projected on the tangent planes of ``n``."""
    t = slip_dir - np.einsum("ia,ia->i", slip_dir, n)[:, None] * n
    return t / np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]


def _nonsymmetric_lcp(J: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``x >= 0`` with ``c + J x >= 0`` and ``x . (c + J x) = 0``, ``J`` not symmetric (the
    friction of slipping contacts): the loaded set of the symmetric part's problem, solved
    exactly on it, when that is complementary; else Lemke's method; else (ray termination)
    the symmetric part's answer, for the line search to judge."""
    x = lcp(0.5 * (J + J.T), c)
    on = x > 0.0
    try:
        y = np.linalg.solve(J[np.ix_(on, on)], -c[on])
    except np.linalg.LinAlgError:
        y = None
    if y is not None and np.all(y >= 0.0):
        x = np.zeros(c.size)
        x[on] = y
        w = c + J @ x
        if np.all(w[~on] >= -1e-12 * max(float(np.abs(c).max()), 1e-300)):
            return x
    z = lemke(J, c)
    return x if z is None else z


def lemke(A: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """``z >= 0`` with ``w = q + A z >= 0`` and ``z . w = 0`` for a square, not necessarily
    symmetric ``A`` (Lemke's complementary pivoting, covering vector of ones; ``A`` floored by
    ``1e-9`` of its mean diagonal as in :func:`lcp`); None on ray termination or at the pivot
    limit."""
    n = q.size
    if not (q < 0.0).any():
        return np.zeros(n)
    scale = float(np.abs(np.diag(A)).mean())
    # tableau of w - A z - e z0 = q: columns w (n), z (n), z0, right-hand side
    T = np.zeros((n, 2 * n + 2))
    T[:, :n] = np.eye(n)
    T[:, n : 2 * n] = -(A + 1e-9 * scale * np.eye(n))
    T[:, 2 * n] = -1.0
    T[:, -1] = q
    basis = np.arange(n)
    z0 = 2 * n

    def pivot(r, e):
        T[r] /= T[r, e]
        col = T[:, e].copy()
        col[r] = 0.0
        T[:] -= np.outer(col, T[r])

    r = int(np.argmin(q))
    pivot(r, z0)
    leaving, basis[r] = int(basis[r]), z0
    for _ in range(10 * n + 10):
        entering = leaving + n if leaving < n else leaving - n
        col = T[:, entering]
        big = float(np.abs(col).max())
        pos = col > 1e-12 * big
        if not pos.any():
            return None
        ratios = np.full(n, np.inf)
        ratios[pos] = T[pos, -1] / col[pos]
        best = ratios.min()
        ties = np.flatnonzero(ratios <= best + 1e-12 * max(abs(best), 1e-300))
        z0_row = ties[basis[ties] == z0]
        r = int(z0_row[0]) if z0_row.size else int(ties[0])
        pivot(r, entering)
        leaving, basis[r] = int(basis[r]), entering
        if leaving == z0:
            z = np.zeros(n)
            isz = (basis >= n) & (basis < 2 * n)
            z[basis[isz] - n] = np.maximum(T[isz, -1], 0.0)
            return z
    return None


def refresh_slip(st: State, mu: float) -> None:
    """The friction of the slipping contacts from their normal forces: ``mu lam t``, ``t`` the
    slip direction projected on the tangent plane; none on the free ones."""
    slip = st.mode == SLIP
    st.ft[st.mode == FREE] = 0.0
    if not slip.any():
        return
    st.ft[slip] = mu * st.lam[slip, None] * _slip_tangents(st.slip_dir[slip], st.normals[slip])
