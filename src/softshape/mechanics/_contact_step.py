"""One Newton step of the contact statics on the contact forces: the linear complementarity
problem of the linearised rod (:func:`lcp`), the compliance of the candidate stations with
normals that follow the contact points, and the mixed step with stuck (bilateral) and
slipping contacts (Coulomb friction).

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
_STICK_RCOND = 1e-6  # relative eigenvalue below which a stick compliance mode is dropped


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


def _mixed_target(prob, st, G, D, g, n_now, pts):
    """Newton step with friction: stick contacts are bilateral (their material point held at
    its anchor, force vector unknown), the others unilateral along the normal (a slipping
    contact's friction ``mu lam t`` follows its normal force, lagged in the linearisation).
    The stick forces are eliminated (a Schur complement) and the rest is an LCP."""
    M = len(st.active)
    S = np.flatnonzero(st.mode == STICK)
    U = np.flatnonzero(st.mode != STICK)
    F_used = st.forces()
    G2 = G.reshape(3 * M, 3 * M)
    rows = lambda idx: (3 * idx[:, None] + np.arange(3)).ravel()  # noqa: E731
    rS, rU = rows(S), rows(U)
    G_SS = G2[np.ix_(rS, rS)]
    G_SU = G2[np.ix_(rS, rU)]
    G_US = G2[np.ix_(rU, rS)]
    G_UU = G2[np.ix_(rU, rU)]
    resid = (st.anchor[S] - pts[S]).ravel()  # the stick points' distance from their anchors
    try:
        W = _stick_solve(G_SS, np.c_[resid, G_SU]) if S.size else np.zeros((0, 1 + rU.size))
    except np.linalg.LinAlgError:
        raise _Unstable("the stick contacts' compliance is singular") from None
    w0, W1 = W[:, 0], W[:, 1:]
    target = st.copy()
    nU = n_now[U]
    FU = F_used[U].ravel()
    lam_U = np.zeros(0)
    cdiag = np.zeros(M)
    if U.size:
        Gs = G_UU - G_US @ W1  # the unilateral compliance with the stick points held
        N = np.zeros((rU.size, U.size))
        Dm = np.zeros((rU.size, U.size))  # force directions: the normal, plus friction
        tU = np.zeros((U.size, 3))
        slipU = st.mode[U] == SLIP
        if slipU.any():
            tmp = st.copy()
            tmp.normals[U] = nU
            tmp.lam[:] = 1.0
            refresh_slip(tmp, prob.friction)
            tU = tmp.ft[U] * slipU[:, None]
        for r in range(U.size):
            N[3 * r : 3 * r + 3, r] = nU[r]
            Dm[3 * r : 3 * r + 3, r] = nU[r] + tU[r]
        # N^T Gs (U, 3U) from the 3x3 blocks (N holds one normal per column): O(U^2), not
        # the dense product's O(U^3)
        NtG = np.einsum("ra,rasb->rsb", nU, Gs.reshape(U.size, 3, U.size, 3)).reshape(
            U.size, rU.size
        )
        J = NtG @ N
        # the stick forces change by W0 - W1 dF_U; the gap moves by N^T (G_US dF_S + G_UU dF_U)
        c = g[U] + np.einsum("ra,ra->r", nU, (G_US @ w0).reshape(U.size, 3)) - NtG @ FU
        lam_U = lcp(0.5 * (J + J.T), c)
        if slipU.any():
            # the friction turns the LCP non-symmetric: the exact step on the loaded set that
            # the symmetric problem predicts
            Jf = NtG @ Dm
            on = lam_U > 0.0
            try:
                x = np.linalg.solve(Jf[np.ix_(on, on)], -c[on])
            except np.linalg.LinAlgError:
                x = None
            if x is not None and np.all(x >= 0.0):
                lam_U = np.zeros(U.size)
                lam_U[on] = x
        cdiag[U] = np.diag(J)
        dF_U = Dm @ lam_U - FU
    else:
        dF_U = np.zeros(0)
    dF_S = w0 - W1 @ dF_U
    if S.size:
        F_S = F_used[S] + dF_S.reshape(-1, 3)
        target.lam[S] = np.einsum("ia,ia->i", F_S, st.normals[S])
        target.ft[S] = F_S - target.lam[S, None] * st.normals[S]
        cdiag[S] = np.einsum("ia,iab,ib->i", st.normals[S], G[S, :, S, :], st.normals[S])
    target.lam[U] = lam_U
    dF = np.zeros(3 * M)
    dF[rS], dF[rU] = dF_S, dF_U
    dp = (G2 @ dF).reshape(M, 3)
    n_t = nU + np.einsum("iab,ib->ia", D[U], dp[U])
    target.normals[U] = n_t / np.linalg.norm(n_t, axis=1)[:, None]
    refresh_slip(target, prob.friction)
    return target, cdiag


def _stick_solve(G_SS: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``G_SS^+ rhs``: the stick forces' increments on the well-determined modes only.

    Stuck stations close together on an inextensible rod make the stick compliance nearly
    singular (a tension along a stretch that lies on the surface moves no stick point); its
    modes below ``_STICK_RCOND`` of the largest carry no increment.
    """
    w, v = np.linalg.eigh(0.5 * (G_SS + G_SS.T))
    if not w[-1] > 0.0:
        raise _Unstable("the stick contacts' compliance is not positive")
    keep = w > _STICK_RCOND * w[-1]
    return v[:, keep] @ ((v[:, keep].T @ rhs) / w[keep, None])


def refresh_slip(st: State, mu: float) -> None:
    """The friction of the slipping contacts from their normal forces: ``mu lam t``, ``t`` the
    slip direction projected on the tangent plane; none on the free ones."""
    slip = st.mode == SLIP
    st.ft[st.mode == FREE] = 0.0
    if not slip.any():
        return
    n = st.normals[slip]
    t = st.slip_dir[slip] - np.einsum("ia,ia->i", st.slip_dir[slip], n)[:, None] * n
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
    st.ft[slip] = mu * st.lam[slip, None] * t
