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

import numpy as np

from ..robots.robot import RobotDescription
from ._redundancy_kernels import box_qp_kernel, smallest_step_kernel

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
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    lo = np.ascontiguousarray(lo, dtype=float)
    hi = np.ascontiguousarray(hi, dtype=float)
    if start is None:
        x = np.clip(np.linalg.solve(a, b), lo, hi)
        at_lo, at_hi = x <= lo, x >= hi
    else:
        x = np.clip(np.asarray(start[0], dtype=float), lo, hi)
        at_lo, at_hi = np.array(start[1], dtype=bool), np.array(start[2], dtype=bool)
    at_hi &= ~at_lo
    x = np.where(at_lo, lo, np.where(at_hi, hi, x))
    box_qp_kernel(a, b, lo, hi, x, at_lo, at_hi)
    return x, (x.copy(), at_lo, at_hi)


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
    ``min |y - zero|^2 + w |f + J (y - x)|^2`` (a box QP each, :func:`box_qp`) and a regula
    falsi on ``log w`` for the smallest fit weight ``w`` that meets the limit (stopping once
    90 % of the allowed rise of the squared residual is used).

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
        Within ``[0, 1]``; equal to ``x`` when no smaller point meets the limit.
    """
    x = np.ascontiguousarray(x, dtype=float)
    f = np.asarray(f, dtype=float)
    jac = np.asarray(jac, dtype=float)
    g = np.ascontiguousarray(jac.T @ jac)
    c = np.ascontiguousarray(jac.T @ f)
    zero = np.ascontiguousarray(zero, dtype=float)
    return smallest_step_kernel(x, g, c, float(f @ f), zero, float(limit) ** 2)
