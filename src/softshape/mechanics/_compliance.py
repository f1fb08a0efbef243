"""Linearised response of a rod equilibrium to point forces: the contact compliance.

The variational equations of the Kirchhoff rod about a solution (world-frame rotation
perturbation ``dtheta``, ``dR = [dtheta]x R``):

    dtheta' = C [m]x dtheta + C dm,     C = R K^-1 R^T
    dm'     = ((n . d3) I - d3 n^T) dtheta - [d3]x dn
    dp'     = -[d3]x dtheta

with ``dn(s)`` the sum of the added forces distal to ``s`` (dead loads, a free tip), the
clamp ``dtheta(0) = dp(0) = 0`` and a free tip ``dm(L) = 0``. Integrated by Heun's rule on the
solution's stations plus the load points (the compiled kernel of ``_contact_kernels.py``);
the three unknown base moments follow from the tip condition (simple shooting).
"""

from __future__ import annotations

import numpy as np

from ._contact_kernels import compliance_blocks_nb, merged_stations_nb, station_fields_nb
from ._solver import RodSolution
from ._spec import RodSpec

__all__ = ["point_force_compliance", "point_force_compliance_blocks", "station_fields"]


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
    e = np.asarray(directions, dtype=float)
    G = point_force_compliance_blocks(spec, sol, s_m)
    return np.einsum("ia,iajb,jb->ij", e, G, e)


def point_force_compliance_blocks(
    spec: RodSpec,
    sol: RodSolution,
    s_m: np.ndarray,
    kinv_sections: np.ndarray | None = None,
    base_moments: np.ndarray | None = None,
) -> np.ndarray:
    """Full compliance blocks ``d p(s_i) / d F_j`` [m/N] of point forces at ``s_j``.

    Parameters
    ----------
    spec : RodSpec
        The rod of ``sol``.
    sol : RodSolution
        The equilibrium to linearise about.
    s_m : ndarray, shape (M,)
        Arc lengths of the load (and measurement) points [m], in ``(0, L]``.
    kinv_sections : ndarray, shape (n_sections, 3), optional
        The inverse section stiffnesses ``1 / K`` [1/(N m^2)] at the solution's pressures, when
        the caller has them (computed otherwise).
    base_moments : ndarray, shape (M, 3, 3), optional
        Filled with the change of the base moment ``m(0)`` per unit force vector at ``s_j``
        [m] (float64, C-contiguous), when given.

    Returns
    -------
    ndarray, shape (M, 3, M, 3)
        ``G[i, :, j, :]``: the displacement of point ``i`` per unit force vector at point
        ``j`` (world frame). Raises ``numpy.linalg.LinAlgError`` for an unstable equilibrium.
    """
    s_m = np.ascontiguousarray(s_m, dtype=float).reshape(-1)
    M = s_m.shape[0]
    if kinv_sections is None:
        K, _ustar = spec.section_stiffness(sol.pressures_pa)
        kinv_sections = 1.0 / K
    d3 = sol._cache.get("d3")
    if d3 is None:
        d3 = sol._cache["d3"] = np.ascontiguousarray(sol.R[:, :, 2])
    # the load points that are not stations of the solution are inserted (interpolated)
    N = sol.s_m.shape[0]
    grid, R, m, n = (
        np.empty(N + M),
        np.empty((N + M, 3, 3)),
        np.empty((N + M, 3)),
        np.empty((N + M, 3)),
    )
    kinv, at = np.empty((N + M - 1, 3)), np.empty(M, dtype=np.int64)
    T = merged_stations_nb(
        sol.s_m,
        sol._quat(),
        sol.u,
        sol.R,
        sol.m,
        sol.n,
        d3,
        s_m,
        1e-12 * sol.s_m[-1],
        np.ascontiguousarray(kinv_sections, dtype=float),
        spec._breaks,  # float64, C-contiguous, never written
        grid,
        R,
        m,
        n,
        kinv,
        at,
    )
    grid, R, m, n, kinv = grid[:T], R[:T], m[:T], n[:T], kinv[: T - 1]
    G = np.empty((M, 3, M, 3))
    dm0 = np.empty((M, 3, 3)) if base_moments is None else base_moments
    ok = compliance_blocks_nb(grid, R, m, n, kinv, at, G, dm0)
    if not ok or not np.isfinite(G).all():
        raise np.linalg.LinAlgError("the clamped rod has no unique linear response")
    return G


def station_fields(sol: RodSolution, s_m: np.ndarray):
    """Frames (Q, 3, 3), internal moments and forces (Q, 3) of ``sol`` at arc lengths ``s_m``
    (Q,) [m] within ``[0, L]``: ``sol.frames``, ``internal_moment``, ``internal_force`` compiled."""
    sq = np.ascontiguousarray(s_m, dtype=float)
    Q = sq.shape[0]
    R, m, n = np.empty((Q, 3, 3)), np.empty((Q, 3)), np.empty((Q, 3))
    station_fields_nb(
        sol.s_m, sol._quat(), sol.u, sol.m, sol.n, np.ascontiguousarray(sol.R[:, :, 2]), sq, R, m, n
    )
    return R, m, n
