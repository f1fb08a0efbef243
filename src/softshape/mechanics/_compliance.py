"""Linearised response of a rod equilibrium to point forces: the contact compliance.

The variational equations of the Kirchhoff rod about a solution (world-frame rotation
perturbation ``dtheta``, ``dR = [dtheta]x R``):

    dtheta' = C [m]x dtheta + C dm,     C = R K^-1 R^T
    dm'     = ((n . d3) I - d3 n^T) dtheta - [d3]x dn
    dp'     = -[d3]x dtheta

with ``dn(s)`` the sum of the added forces distal to ``s`` (dead loads, a free tip), the
clamp ``dtheta(0) = dp(0) = 0`` and a free tip ``dm(L) = 0``. Integrated by Heun's rule on the
stations plus the load points, all columns at once; the three unknown base moments follow
from the tip condition (simple shooting).
"""

from __future__ import annotations

import numpy as np

from .._geometry import skew
from ._solver import RodSolution
from ._spec import RodSpec

__all__ = ["point_force_compliance"]


def point_force_compliance(
    spec: RodSpec, sol: RodSolution, s_m: np.ndarray, directions: np.ndarray
) -> np.ndarray:
    """Displacements ``d p(s_i) . e_i / d F_j`` [m/N] of unit forces ``e_j`` at ``s_j``.

    Parameters
    ----------
    spec : RodSpec
        The rod of ``sol``.
    sol : RodSolution
        The equilibrium to linearise about.
    s_m : ndarray, shape (M,)
        Arc lengths of the load (and measurement) points [m], in ``(0, L]``.
    directions : ndarray, shape (M, 3)
        Unit force directions; the displacement at point ``i`` is measured along ``e_i``.

    Returns
    -------
    ndarray, shape (M, M)
        The compliance; it is symmetric for a stable equilibrium (Maxwell-Betti). Raises
        ``numpy.linalg.LinAlgError`` when the clamped rod has no unique linear response
        (an unstable equilibrium).
    """
    s_m = np.asarray(s_m, dtype=float)
    e = np.asarray(directions, dtype=float)
    M = s_m.shape[0]
    grid = np.unique(np.concatenate([sol.s_m, s_m, spec.section_breaks_m]))
    R = sol.frames(grid)
    d3 = R[:, :, 2]
    m = sol.internal_moment(grid)
    n = sol.internal_force(grid)
    K, _ustar = spec.section_stiffness(sol.pressures_pa)
    sec = np.clip(
        np.searchsorted(spec.section_breaks_m, 0.5 * (grid[1:] + grid[:-1])) - 1,
        0,
        spec.n_sections - 1,
    )
    # coefficient matrices at both ends of every interval (the interval's section stiffness)
    kinv = 1.0 / K[sec]  # (N-1, 3)
    Sd3 = skew(d3)
    Sm = skew(m)
    G = np.einsum("i,ab->iab", np.einsum("ij,ij->i", n, d3), np.eye(3))
    G -= d3[:, :, None] * n[:, None, :]
    ends = []
    for lo, hi in ((0, -1), (1, None)):  # the interval's start, then its end
        Ri = R[lo:hi]
        C = np.einsum("kab,kb,kcb->kac", Ri, kinv, Ri)
        A = np.zeros((grid.shape[0] - 1, 9, 9))
        A[:, 0:3, 0:3] = C @ Sm[lo:hi]
        A[:, 0:3, 3:6] = C
        A[:, 3:6, 0:3] = G[lo:hi]
        A[:, 6:9, 0:3] = -Sd3[lo:hi]
        ends.append(A)
    A0, A1 = ends
    at = np.searchsorted(grid, s_m)  # grid index of each load point
    # forcing of the moment equation by the added forces distal to each interval
    distal = at[None, :] >= np.arange(1, grid.shape[0])[:, None]  # (N-1, M)
    f0 = -np.einsum("kab,jb->kaj", Sd3[:-1], e) * distal[:, None, :]
    f1 = -np.einsum("kab,jb->kaj", Sd3[1:], e) * distal[:, None, :]
    # columns: 3 homogeneous (unit base moments), then one per point force
    Y = np.zeros((9, 3 + M))
    Y[3:6, 0:3] = np.eye(3)
    P_at = np.zeros((M, 9, 3 + M))
    P_at[at == 0] = Y
    h_all = np.diff(grid)
    b = np.zeros((9, 3 + M))
    for k in range(grid.shape[0] - 1):
        h = h_all[k]
        b[3:6, 3:] = f0[k]
        k1 = A0[k] @ Y + b
        b[3:6, 3:] = f1[k]
        k2 = A1[k] @ (Y + h * k1) + b
        Y = Y + 0.5 * h * (k1 + k2)
        reach = at == k + 1
        if reach.any():
            P_at[reach] = Y
    H = Y[3:6, 0:3]  # tip moment per unit base moment
    dm0 = -np.linalg.solve(H, Y[3:6, 3:])  # (3, M) base moments that free the tip
    # displacement of point i under force j: homogeneous part times dm0 plus particular part
    dp = np.einsum("iab,bj->iaj", P_at[:, 6:9, 0:3], dm0) + P_at[:, 6:9, 3:]
    return np.einsum("ia,iaj->ij", e, dp)
