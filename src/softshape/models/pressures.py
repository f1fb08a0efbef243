"""Chamber pressures from section curvatures: the inverse step (corrected Eq. 41).

For section ``k`` with chambers ``i`` (angle ``beta_i``, gain ``Psi_i``) the rod's constitutive
law averaged over the section gives, in the section's material frame (bending rows only; the
torsion row of the chamber moments is zero)::

    (E + s sum_i P_i) I kappa = sum_i Psi_i P_i d_i + m_load

with ``I = diag(Ix, Iy)``, ``d_i = (sin beta_i, -cos beta_i)``, ``s = 1`` with pressure
stiffening (``0`` without), ``kappa`` the section's mean curvature and ``m_load`` the mean
internal moment that the external loads make over the section (``0`` without loads). This is
linear in the pressures::

    A P = b,    A = [Psi_i d_i] - s (I kappa) 1^T,    b = E I kappa - m_load.

One chamber (the fingers) gives ``P = E I kappa / (Psi - I kappa)`` without loads. Three
chambers (CBHA) give a rank-2 system with a one-dimensional family of solutions: softshape
takes the **smallest pressures** (minimum Euclidean norm) within the chambers' bounds, in closed
form. A target beyond reach (the equation has no solution within the bounds) gives the best
bounded answer, in the least-squares sense, with ``success=False`` and the moment residual:
never a negative or infinite pressure. A pressure that the equation puts beyond a bound by less
than :data:`BOUND_RTOL` of the chamber's range is within the inverse's own accuracy: it is set
to the bound and the curvature counts as reached (``docs/models.md``, "Bound tolerance").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

__all__ = [
    "BOUND_RTOL",
    "SectionPressureResult",
    "section_system",
    "single_chamber_pressure",
    "solve_section_pressures",
]

#: Tolerance on the pressure bounds, as a fraction of a chamber's range (upper - lower bound):
#: a pressure beyond a bound by less than this is set to the bound and counts as reachable.
#: Twice the PH-EB inverse's worst pressure error on reachable targets (``docs/models.md``).
BOUND_RTOL = 2e-3


@dataclass(frozen=True)
class SectionPressureResult:
    """Pressures of one section's chambers.

    Attributes
    ----------
    pressures_pa : ndarray, shape (n,)
        Chamber pressures [Pa], within bounds.
    residual_nm : float
        Norm of the moment residual ``|A P - b|`` [N m] (0 when the curvature is reached).
    saturated : ndarray of bool, shape (n,)
        Chambers at one of their bounds.
    success : bool
        Whether the equation is satisfied within the bounds.
    message : str
    """

    pressures_pa: np.ndarray
    residual_nm: float
    saturated: np.ndarray
    success: bool
    message: str


def section_system(
    *,
    kappa: np.ndarray,
    moment_load: np.ndarray,
    psi_m3: np.ndarray,
    angle_rad: np.ndarray,
    youngs_modulus_pa: float,
    second_moment_m4: tuple[float, float],
    pressure_stiffening: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The linear system ``A P = b`` of one section (module docstring).

    Parameters
    ----------
    kappa : ndarray, shape (2,) or (3,)
        Mean curvature of the section in its material frame [1/m] (bending components used).
    moment_load : ndarray, shape (2,) or (3,)
        Mean internal moment of the loads over the section, material frame [N m].
    psi_m3, angle_rad : ndarray, shape (n,)
        The section's chambers.
    youngs_modulus_pa : float
    second_moment_m4 : (Ix, Iy) [m^4]
    pressure_stiffening : bool

    Returns
    -------
    A : ndarray, shape (2, n)  [m^3]
    b : ndarray, shape (2,)  [N m]
    """
    k = np.asarray(kappa, dtype=float)[:2]
    ml = np.asarray(moment_load, dtype=float)[:2]
    psi = np.asarray(psi_m3, dtype=float)
    beta = np.asarray(angle_rad, dtype=float)
    dirs = np.stack([np.sin(beta), -np.cos(beta)])  # (2, n)
    ik = np.asarray(second_moment_m4, dtype=float) * k  # I kappa  (2,)
    a = dirs * psi[None, :]
    if pressure_stiffening:
        a = a - ik[:, None]
    b = youngs_modulus_pa * ik - ml
    return a, b


def solve_section_pressures(
    a: np.ndarray,
    b: np.ndarray,
    bounds_pa: np.ndarray,
    *,
    rtol: float = 1e-9,
    bound_rtol: float = BOUND_RTOL,
) -> SectionPressureResult:
    """Smallest pressures within bounds that solve ``A P = b`` (best bounded answer otherwise).

    Parameters
    ----------
    a : ndarray, shape (2, n)
    b : ndarray, shape (2,)
    bounds_pa : ndarray, shape (n, 2)
        Lower and upper pressure bounds [Pa].
    rtol : float
        Relative tolerance on the moment residual for ``success`` (relative to the moment
        scale ``|b| + |A| p_max``).
    bound_rtol : float
        Tolerance on the bounds, a fraction of each chamber's range: an exact solution beyond
        a bound by less than this is set to the bound and counts as a success (the reported
        residual is that of the returned, bounded pressures).

    Returns
    -------
    SectionPressureResult
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    bounds = np.asarray(bounds_pa, dtype=float).reshape(-1, 2)
    n = a.shape[1]
    lo, hi = bounds[:, 0], bounds[:, 1]
    if n == 0:
        # a passive section: only its natural (straight) shape is reachable
        res = float(np.linalg.norm(b))
        ok = res <= 1e-12
        return SectionPressureResult(
            np.zeros(0),
            res,
            np.zeros(0, dtype=bool),
            bool(ok),
            "passive section" if ok else "passive section cannot carry the required moment",
        )
    span = np.maximum(hi - lo, 1.0)
    if n == 1:
        p1, res, success = single_chamber_pressure(
            float(a[0, 0]),
            float(a[1, 0]),
            float(b[0]),
            float(b[1]),
            float(lo[0]),
            float(hi[0]),
            rtol=rtol,
            bound_rtol=bound_rtol,
        )
        p = np.array([p1])
    else:
        scale = float(np.linalg.norm(b) + np.linalg.norm(a) * np.max(hi)) or 1.0
        p, res, success = _several_chambers(a, b, lo, hi, 10 * rtol * scale, bound_rtol * span)
    saturated = (p <= lo + 1e-9 * span) | (p >= hi - 1e-9 * span)
    if success:
        msg = "curvature reached within the pressure bounds"
    else:
        msg = (
            f"curvature not reachable within the pressure bounds: best bounded answer leaves a "
            f"moment residual of {res:.3g} N m"
        )
    return SectionPressureResult(p, res, saturated, bool(success), msg)


def single_chamber_pressure(
    a0: float,
    a1: float,
    b0: float,
    b1: float,
    lo: float,
    hi: float,
    *,
    rtol: float = 1e-9,
    bound_rtol: float = BOUND_RTOL,
) -> tuple[float, float, bool]:
    """One chamber: the least-squares pressure ``a.b / a.a``, clipped to its bounds.

    Parameters
    ----------
    a0, a1 : float
        The chamber's column of ``A`` [m^3].
    b0, b1 : float
        The right-hand side ``b`` [N m].
    lo, hi : float
        The chamber's pressure bounds [Pa].
    rtol, bound_rtol : float
        As for :func:`solve_section_pressures`.

    Returns
    -------
    pressure_pa : float
        Within ``[lo, hi]``.
    residual_nm : float
        ``|a p - b|`` at the returned pressure [N m].
    success : bool
        The residual is within ``10 rtol (|b| + |a| hi)`` at the least-squares pressure
        clipped to the bounds widened by ``bound_rtol (hi - lo)``.
    """
    aa = a0 * a0 + a1 * a1
    p_ls = (a0 * b0 + a1 * b1) / aa if aa > 0 else lo
    p = min(max(p_ls, lo), hi)
    res = math.hypot(a0 * p - b0, a1 * p - b1)
    tol = 10 * rtol * (math.hypot(b0, b1) + math.sqrt(aa) * hi)
    if res <= tol:
        return p, res, True
    ptol = bound_rtol * max(hi - lo, 1.0)
    pw = min(max(p_ls, lo - ptol), hi + ptol)
    return p, res, math.hypot(a0 * pw - b0, a1 * pw - b1) <= tol


def _several_chambers(
    a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float, ptol: np.ndarray
) -> tuple[np.ndarray, float, bool]:
    """Pressures, residual and success of a section with several chambers.

    The exact solution within the bounds first; else one within the bounds widened by
    ``ptol`` (then set to the bounds); else the best bounded answer.
    """
    best = None
    for wlo, whi in ((lo, hi), (lo - ptol, hi + ptol)):
        p = _min_norm_within_bounds(a, b, wlo, whi, tol / 10)
        if p is None:
            p = _bounded_least_squares(a, b, wlo, whi)
        if float(np.linalg.norm(a @ p - b)) <= tol:
            p = np.clip(p, lo, hi)
            return p, float(np.linalg.norm(a @ p - b)), True
        best = p if best is None else best
    p = np.clip(best, lo, hi)
    return p, float(np.linalg.norm(a @ p - b)), False


def _min_norm_within_bounds(
    a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float
) -> np.ndarray | None:
    """Exact minimum-norm solution of ``A P = b`` inside the box, when it is easy to find.

    Handles the cases of the built-in robots in closed form: the unconstrained minimum-norm
    solution when it lies inside the box, and a one-dimensional solution family (``n`` chambers,
    rank ``n - 1``) clipped to the box. Returns ``None`` otherwise (no exact solution in the box,
    or a larger family: the caller falls back to bounded least squares).
    """
    u, sv, vt = np.linalg.svd(a, full_matrices=True)
    smax = sv[0] if sv.size else 0.0
    rank = int(np.sum(sv > 1e-12 * max(smax, 1e-300)))
    if rank == 0:
        return None
    # minimum-norm least-squares solution
    coef = (u[:, :rank].T @ b) / sv[:rank]
    p0 = vt[:rank].T @ coef
    if np.linalg.norm(a @ p0 - b) > tol:
        return None  # the equation has no exact solution at all
    if np.all(p0 >= lo) and np.all(p0 <= hi):
        return p0
    null = vt[rank:]
    if null.shape[0] != 1:
        return None
    v = null[0]
    # P(t) = p0 + t v inside the box: an interval of t
    t_lo, t_hi = -np.inf, np.inf
    for i in range(v.size):
        if abs(v[i]) < 1e-15:
            if p0[i] < lo[i] - 1e-12 * max(1.0, hi[i]) or p0[i] > hi[i] * (1 + 1e-12):
                return None
            continue
        t1 = (lo[i] - p0[i]) / v[i]
        t2 = (hi[i] - p0[i]) / v[i]
        if t1 > t2:
            t1, t2 = t2, t1
        t_lo, t_hi = max(t_lo, t1), min(t_hi, t2)
    if t_lo > t_hi:
        return None
    # p0 is orthogonal to the null space, so |P(t)|^2 = |p0|^2 + t^2: the smallest |t| wins
    t = min(max(0.0, t_lo), t_hi)
    return p0 + t * v


def _bounded_least_squares(
    a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Best bounded answer: min |A P - b| in the box, then the smallest pressures among them."""
    # scale columns to pressures in units of their range, and add a small norm penalty so
    # that the answer is unique (smallest pressures among the best)
    span = np.maximum(hi - lo, 1.0)
    a_s = a * span[None, :]
    mscale = float(np.linalg.norm(a_s)) or 1.0
    eps = 1e-6 * mscale
    n = a.shape[1]
    a_aug = np.vstack([a_s, eps * np.eye(n)])
    b_aug = np.concatenate([b, np.zeros(n)])
    res = lsq_linear(a_aug, b_aug, bounds=(lo / span, hi / span), method="bvls", tol=1e-14)
    return res.x * span
