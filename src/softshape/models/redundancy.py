"""Redundant chambers: the smallest pressures among equally good answers of the optimal inverse.

Three chambers at 120 degrees in a section (the CBHA) bend it in two directions: the third
pressure combination, the same pressure in all three, only stiffens the section (pressure
stiffening), so it barely changes the shape. The least squares of the ``"optimal"`` inverse
then may wander along that nearly flat valley, up to a bound, for a negligible gain in shape
error. The secondary step here takes, among the pressures whose shape is as good as the least
squares' answer within :data:`RMS_RTOL` (and :data:`RMS_ATOL_L`), those with the smallest
range-normalised Euclidean norm ``sum_i (P_i / (hi_i - lo_i))^2``, on the linear model of the
residual at the least-squares answer; :func:`softshape.models.inverse.inverse` checks the
step with a rod solve (``docs/models.md``, "Redundant chambers").
"""

from __future__ import annotations

import math

import numpy as np

from ..robots.robot import RobotDescription

__all__ = [
    "RMS_ATOL_L",
    "RMS_RTOL",
    "box_qp",
    "has_redundant_chambers",
    "rms_limit",
    "smallest_pressures_step",
]

#: The step may raise the RMS distance to the target (at the least squares' points) by this
#: fraction of the least squares' own RMS distance ...
RMS_RTOL = 1e-3

#: ... plus this many robot lengths (for targets the robot reaches exactly).
RMS_ATOL_L = 1e-7

#: steps of the search for the fit weight, and the share of the budget (log) it stops at
_MAX_STEPS = 30
_USED = math.log(0.9)
_DECADES = math.log(1e3)


def has_redundant_chambers(robot: RobotDescription) -> bool:
    """Whether a section has more chambers than bending directions (2 in 3D, 1 if planar).

    Parameters
    ----------
    robot : RobotDescription

    Returns
    -------
    bool
    """
    dirs = 1 if robot.is_planar else 2
    return any(len(robot.chambers_of_section(k)) > dirs for k in range(robot.n_sections))


def rms_limit(rms: float) -> float:
    """Largest RMS distance [robot lengths] the step may reach from the optimum's ``rms``."""
    return float(rms) * (1.0 + RMS_RTOL) + RMS_ATOL_L


def box_qp(
    a: np.ndarray,
    b: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``argmin 1/2 x^T A x - b^T x`` over the box ``lo <= x <= hi`` (primal active set).

    Parameters
    ----------
    a : ndarray, shape (n, n)
        Symmetric positive definite.
    b : ndarray, shape (n,)
    lo, hi : ndarray, shape (n,)
        Bounds, ``lo <= hi``.
    start : (ndarray, ndarray of bool, ndarray of bool), optional
        A warm start: a point within the box and the variables first held at their lower and
        upper bounds (the answer of a similar problem).

    Returns
    -------
    x : ndarray, shape (n,)
        The minimiser (unique, ``A`` being positive definite).
    state : (ndarray, ndarray of bool, ndarray of bool)
        ``x`` and the variables at their lower and upper bounds, for a warm start.
    """
    n = b.size
    if start is None:
        x = np.clip(np.linalg.solve(a, b), lo, hi)
        at_lo, at_hi = x <= lo, x >= hi
    else:
        x = np.clip(start[0], lo, hi)
        at_lo, at_hi = start[1].copy(), start[2].copy()
        x = np.where(at_lo, lo, np.where(at_hi, hi, x))
    at_hi &= ~at_lo
    eye = np.eye(n)
    for _ in range(8 * n + 8):
        fixed = at_lo | at_hi
        # the free variables' equations, the fixed ones held: one n x n solve
        m = np.where(fixed[:, None], eye, a)
        target = np.linalg.solve(m, np.where(fixed, x, b))
        d = target - x
        with np.errstate(divide="ignore", invalid="ignore"):
            t_bound = np.where(d < 0, (lo - x) / d, np.where(d > 0, (hi - x) / d, np.inf))
        t_bound[fixed] = np.inf
        j = int(np.argmin(t_bound))
        if t_bound[j] < 1.0:
            # blocked by a bound on the way: hold that variable there
            x = x + t_bound[j] * d
            if d[j] < 0:
                x[j], at_lo[j] = lo[j], True
            else:
                x[j], at_hi[j] = hi[j], True
            x = np.clip(x, lo, hi)
            continue
        x = target
        g = a @ x - b  # multipliers of the held bounds: g >= 0 at lo, g <= 0 at hi
        mult = np.where(at_lo, g, np.where(at_hi, -g, 0.0))
        j = int(np.argmin(mult))
        if mult[j] >= -1e-14 * (1.0 + float(np.max(np.abs(b)))):
            break
        at_lo[j] = at_hi[j] = False
    return x, (x, at_lo, at_hi)


def smallest_pressures_step(
    x: np.ndarray,
    f: np.ndarray,
    jac: np.ndarray,
    *,
    zero: np.ndarray,
    limit: float,
) -> np.ndarray:
    """Point nearest ``zero`` whose linearised residual norm stays within ``limit``.

    Solves ``min |y - zero|^2`` subject to ``|f + J (y - x)| <= limit`` and ``0 <= y <= 1`` on
    the linear model of the residual at ``x``, through the penalised problems
    ``min |y - zero|^2 + w |f + J (y - x)|^2`` (a box QP each) and a regula falsi on
    ``log w`` for the smallest fit weight ``w`` that meets the limit (stopping once 90 % of the
    allowed rise of the squared residual is used).

    Parameters
    ----------
    x : ndarray, shape (n,)
        The least-squares answer, normalised pressures in ``[0, 1]``.
    f : ndarray, shape (m,)
        Residual at ``x``.
    jac : ndarray, shape (m, n)
        Its Jacobian with respect to ``x``.
    zero : ndarray, shape (n,)
        The zero pressures in normalised coordinates (``-lo / (hi - lo)``).
    limit : float
        Largest residual norm allowed, ``>= |f|``.

    Returns
    -------
    ndarray, shape (n,)
        Within ``[0, 1]``; ``x`` itself when no smaller point meets the limit.
    """
    n = x.size
    g = jac.T @ jac
    c = jac.T @ f
    f2 = float(f @ f)
    lim2 = float(limit) ** 2
    lo, hi = np.zeros(n), np.ones(n)

    def model(y: np.ndarray) -> float:
        d = y - x
        return f2 + 2.0 * float(c @ d) + float(d @ g @ d)

    active: list = [None]

    def penalised(w: float) -> np.ndarray:
        # |y - zero|^2 + w |f + J (y - x)|^2 = y^T (I + w G) y - 2 (zero + w (G x - c))^T y + ...
        y, active[0] = box_qp(np.eye(n) + w * g, zero + w * (g @ x - c), lo, hi, start=active[0])
        return y

    y0 = np.clip(zero, lo, hi)
    if model(y0) <= lim2:
        return y0
    budget = max(lim2 - f2, 1e-300)

    def excess(u: float) -> tuple[float, np.ndarray]:
        # log of the model's rise over the budget at fit weight exp(u); <= 0 meets the limit
        y = penalised(math.exp(u))
        return math.log(max(model(y) - f2, 1e-30 * budget) / budget), y

    # a bracket of the log weight: u_hi meets the limit, u_lo does not
    u_hi = math.log(1.0 / budget)
    for _ in range(8):
        e_hi, y_hi = excess(u_hi)
        if e_hi <= 0.0:
            break
        u_hi += _DECADES
    else:
        return x
    u_lo = u_hi - _DECADES
    for _ in range(8):
        e_lo, y_lo = excess(u_lo)
        if e_lo > 0.0:
            break
        u_hi, e_hi, y_hi = u_lo, e_lo, y_lo
        u_lo -= _DECADES
    else:
        return y_hi
    # regula falsi (Illinois) on the log weight, until 90 % of the budget is used
    side = 0
    for _ in range(_MAX_STEPS):
        if e_hi >= _USED or u_hi - u_lo < 1e-2:
            break
        u = (u_lo * e_hi - u_hi * e_lo) / (e_hi - e_lo)
        e, y = excess(u)
        if e <= 0.0:
            u_hi, e_hi, y_hi = u, e, y
            e_lo = e_lo / 2 if side == -1 else e_lo
            side = -1
        else:
            u_lo, e_lo = u, e
            e_hi = e_hi / 2 if side == 1 else e_hi
            side = 1
    if float(np.sum((y_hi - zero) ** 2)) >= float(np.sum((x - zero) ** 2)):
        return x
    return y_hi
