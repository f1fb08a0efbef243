"""Compiled parts of the frictionless Newton step of the contact statics (numba): the
linearised complementarity problem with the normals following the contact points, and the
predicted normals after the step.

The method (Woodbury form of the follower correction on the loaded stations) is described in
``docs/contact.md`` ("Method", step 3); ``_contact_step.newton_target`` drives these.
"""

from __future__ import annotations

import numpy as np

from .._kernel_cache import njit
from ._contact_kernels import _solve_small

__all__ = ["follower_lcp_nb", "lcp_nb", "predicted_normals_nb"]


@njit(cache=True)
def follower_lcp_nb(G, n_now, g, F, D, lam, loaded, J0, c0, J, c, YB):  # pragma: no cover
    """The LCP data of one Newton step (fills ``J0``, ``c0``, ``J``, ``c``, ``YB``).

    ``G`` (M, 3, M, 3) [m/N] the compliance of the candidates, ``n_now`` (M, 3) their normals,
    ``g`` (M,) [m] their gaps, ``F`` (M, 3) [N] the forces the rod was solved with, ``D``
    (M, 3, 3) [1/m] the normals' derivatives, ``lam`` (M,) [N] the force magnitudes and
    ``loaded`` (l,) the stations whose normals follow. Plain: ``J0 = N^T G N``,
    ``c0 = g - N^T G F``; with the follower correction ``Y = I - B G_LL``,
    ``B = blockdiag(lam_j D_j)``, ``YB = sym(Y^-1 B)`` (3l, 3l): ``J = J0 + U YB U^T``,
    ``c = c0 - U YB G_L^T F``, ``U = N^T G[:, L]``. Returns False when ``Y`` is singular
    (``J``, ``c`` are then the plain ones).
    """
    M = g.shape[0]
    l = loaded.shape[0]
    GN = np.empty((M, 3, M))  # G[i, a, j, :] . n_j
    for i in range(M):
        for a in range(3):
            for j in range(M):
                GN[i, a, j] = (
                    G[i, a, j, 0] * n_now[j, 0]
                    + G[i, a, j, 1] * n_now[j, 1]
                    + (G[i, a, j, 2] * n_now[j, 2])
                )
    for i in range(M):
        acc_c = 0.0
        for j in range(M):
            acc = 0.0
            for a in range(3):
                acc += n_now[i, a] * GN[i, a, j]
                for b in range(3):
                    acc_c += n_now[i, a] * G[i, a, j, b] * F[j, b]
            J0[i, j] = acc
        c0[i] = g[i] - acc_c
    for i in range(M):
        for j in range(M):
            J[i, j] = J0[i, j]
        c[i] = c0[i]
    if l == 0:
        return True
    L3 = 3 * l
    B = np.zeros((L3, L3))
    Y = np.zeros((L3, L3))
    for r in range(l):
        jr = loaded[r]
        for a in range(3):
            for b in range(3):
                B[3 * r + a, 3 * r + b] = lam[jr] * D[jr, a, b]
    # Y = I - B G_LL
    for r in range(l):
        for a in range(3):
            for q in range(l):
                for b in range(3):
                    acc = 0.0
                    for e in range(3):
                        acc += B[3 * r + a, 3 * r + e] * G[loaded[r], e, loaded[q], b]
                    Y[3 * r + a, 3 * q + b] = (1.0 if (r == q and a == b) else 0.0) - acc
    X = _solve_small(Y, B)
    for a in range(L3):
        for b in range(L3):
            if not np.isfinite(X[a, b]):
                return False
    for a in range(L3):
        for b in range(L3):
            YB[a, b] = 0.5 * (X[a, b] + X[b, a])
    # U = N^T G[:, L] (M, 3l), f = G_L^T F (3l,)
    U = np.empty((M, L3))
    f = np.zeros(L3)
    for i in range(M):
        for q in range(l):
            for b in range(3):
                acc = 0.0
                for a in range(3):
                    acc += n_now[i, a] * G[i, a, loaded[q], b]
                    f[3 * q + b] += G[i, a, loaded[q], b] * F[i, a]
                U[i, 3 * q + b] = acc
    Z = np.zeros((L3, M))  # YB U^T
    zf = np.zeros(L3)  # YB f
    for a in range(L3):
        for b in range(L3):
            zf[a] += YB[a, b] * f[b]
            for i in range(M):
                Z[a, i] += YB[a, b] * U[i, b]
    for i in range(M):
        acc_c = 0.0
        for k in range(L3):
            acc_c += U[i, k] * zf[k]
        c[i] = c0[i] - acc_c
        for j in range(M):
            acc = 0.0
            for k in range(L3):
                acc += U[i, k] * Z[k, j]
            J[i, j] = J0[i, j] + acc
    return True


@njit(cache=True)
def predicted_normals_nb(G, n_now, F, D, lam_t, loaded, YB, follow, n_out):  # pragma: no cover
    """The normals after a step to the forces ``lam_t n_now`` (fills ``n_out`` (M, 3)):
    ``n + D dp``, normalised, ``dp = G w`` (plus, when ``follow``, the follower correction
    ``G_L YB G_L^T w``), ``w = lam_t n - F``."""
    M = lam_t.shape[0]
    l = loaded.shape[0]
    w = np.empty((M, 3))
    for j in range(M):
        for b in range(3):
            w[j, b] = lam_t[j] * n_now[j, b] - F[j, b]
    dp = np.zeros((M, 3))
    for i in range(M):
        for a in range(3):
            acc = 0.0
            for j in range(M):
                for b in range(3):
                    acc += G[i, a, j, b] * w[j, b]
            dp[i, a] = acc
    if follow and l > 0:
        L3 = 3 * l
        v = np.zeros(L3)  # G_L^T w
        for q in range(l):
            for b in range(3):
                acc = 0.0
                for i in range(M):
                    for a in range(3):
                        acc += G[i, a, loaded[q], b] * w[i, a]
                v[3 * q + b] = acc
        y = np.zeros(L3)
        for a in range(L3):
            for b in range(L3):
                y[a] += YB[a, b] * v[b]
        for i in range(M):
            for a in range(3):
                acc = 0.0
                for q in range(l):
                    for b in range(3):
                        acc += G[i, a, loaded[q], b] * y[3 * q + b]
                dp[i, a] += acc
    for i in range(M):
        r = 0.0
        for a in range(3):
            x = n_now[i, a] + D[i, a, 0] * dp[i, 0] + D[i, a, 1] * dp[i, 1] + D[i, a, 2] * dp[i, 2]
            n_out[i, a] = x
            r += x * x
        r = np.sqrt(r)
        for a in range(3):
            n_out[i, a] /= r


@njit(cache=True)
def _cholesky(A, idx, Lf):  # pragma: no cover - compiled
    """Cholesky factor of ``A[idx][:, idx]`` into ``Lf`` (lower, (p, p) used); False unless
    positive definite."""
    p = idx.shape[0]
    for i in range(p):
        for j in range(i + 1):
            acc = A[idx[i], idx[j]]
            for k in range(j):
                acc -= Lf[i, k] * Lf[j, k]
            if i == j:
                if not acc > 0.0:
                    return False
                Lf[i, i] = np.sqrt(acc)
            else:
                Lf[i, j] = acc / Lf[j, j]
    return True


@njit(cache=True)
def _chol_solve(Lf, p, rhs, out):  # pragma: no cover - compiled
    """``out = (Lf Lf^T)^-1 rhs`` on the leading ``p`` rows."""
    for i in range(p):
        acc = rhs[i]
        for k in range(i):
            acc -= Lf[i, k] * out[k]
        out[i] = acc / Lf[i, i]
    for i in range(p - 1, -1, -1):
        acc = out[i]
        for k in range(i + 1, p):
            acc -= Lf[k, i] * out[k]
        out[i] = acc / Lf[i, i]


@njit(cache=True)
def lcp_nb(J, c, x):  # pragma: no cover - compiled
    """``x >= 0`` with ``c + J x >= 0`` and ``x . (c + J x) = 0`` for a symmetric positive
    definite ``J`` (M, M) [m/N], ``c`` (M,) [m] (fills ``x``): the quadratic programme
    ``min 1/2 x'Jx + c'x`` over ``x >= 0`` by the active-set method of Lawson and Hanson (the
    non-negative least squares of ``_contact_step.lcp`` on its normal equations), ``J``
    floored by ``1e-9`` of its mean diagonal. Returns 0 when solved, 1 when ``J`` is not
    positive definite, 2 at the iteration limit."""
    n = c.shape[0]
    scale = 0.0
    for i in range(n):
        scale += J[i, i]
    scale /= n
    A = J.copy()
    for i in range(n):
        A[i, i] += 1e-9 * scale
    all_idx = np.arange(n)
    Lf = np.empty((n, n))
    if not _cholesky(A, all_idx, Lf):
        return 1
    for i in range(n):
        x[i] = 0.0
    passive = np.zeros(n, dtype=np.bool_)
    w = np.empty(n)
    s = np.empty(n)
    idx = np.empty(n, dtype=np.int64)
    rhs = np.empty(n)
    z = np.empty(n)
    cmax = 0.0
    for i in range(n):
        cmax = max(cmax, abs(c[i]))
    tol = 1e-13 * max(cmax, 1e-300)
    for _outer in range(3 * n + 3):
        # the gradient's descent directions among the bound variables
        best, t = tol, -1
        for i in range(n):
            acc = -c[i]
            for k in range(n):
                acc -= A[i, k] * x[k]
            w[i] = acc
            if not passive[i] and acc > best:
                best, t = acc, i
        if t < 0:
            return 0
        passive[t] = True
        for _inner in range(3 * n + 3):
            p = 0
            for i in range(n):
                if passive[i]:
                    idx[p] = i
                    rhs[p] = -c[i]
                    p += 1
            if not _cholesky(A, idx[:p], Lf):
                return 1
            _chol_solve(Lf, p, rhs, z)
            for i in range(n):
                s[i] = 0.0
            low = np.inf
            for q in range(p):
                s[idx[q]] = z[q]
                low = min(low, z[q])
            if low > 0.0 or p == 0:
                break
            # step towards s until the first passive variable reaches zero
            alpha, first = 2.0, -1
            for q in range(p):
                i = idx[q]
                if s[i] <= 0.0 and x[i] / (x[i] - s[i]) < alpha:
                    alpha, first = x[i] / (x[i] - s[i]), i
            for i in range(n):
                x[i] += alpha * (s[i] - x[i])
                if passive[i] and (i == first or x[i] <= 0.0):
                    passive[i] = False
                    x[i] = 0.0
        else:
            return 2
        for i in range(n):
            x[i] = s[i]
    return 2
