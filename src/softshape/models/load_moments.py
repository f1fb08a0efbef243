"""Internal moments that dead loads make along a known shape (for load-aware inverses).

With dead loads (world frame) the internal moment of a Kirchhoff rod at arc length ``s`` is the
moment, about ``p(s)``, of every load applied beyond ``s`` (the distal part)::

    m(s) = M_tip + (p(L) - p(s)) x F_tip
         + sum_{s_i > s} [M_i + (p(s_i) - p(s)) x F_i]
         + integral_s^L (p(sigma) - p(s)) x mu(sigma) g dsigma

Given the *desired* shape, this is what the chamber moments must balance so that the loaded
robot takes that shape (the load-aware PH-EB inverse).
"""

from __future__ import annotations

import numpy as np

__all__ = ["internal_moments", "section_mean"]


def _cumulative_from_tip(s: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``integral_s^L f`` on the grid ``s`` (trapezoid), shape like ``f``."""
    ds = np.diff(s)
    seg = 0.5 * (f[1:] + f[:-1]) * ds.reshape((-1,) + (1,) * (f.ndim - 1))
    out = np.zeros_like(f)
    out[:-1] = np.cumsum(seg[::-1], axis=0)[::-1]
    return out


def internal_moments(
    s_m: np.ndarray,
    p_m: np.ndarray,
    *,
    mu_kg_m: np.ndarray,
    gravity_m_s2: np.ndarray,
    tip_force_n: np.ndarray,
    tip_moment_nm: np.ndarray,
    point_loads: tuple = (),
    position_at: object = None,
) -> np.ndarray:
    """Internal moment ``m(s)`` (world frame) of dead loads along a given shape.

    Parameters
    ----------
    s_m : ndarray, shape (N,)
        Increasing arc lengths from 0 to L [m] (a dense grid).
    p_m : ndarray, shape (N, 3)
        Positions of the shape at ``s_m`` [m].
    mu_kg_m : ndarray, shape (N,)
        Linear density at ``s_m`` [kg/m].
    gravity_m_s2, tip_force_n, tip_moment_nm : ndarray, shape (3,)
        World-frame loads.
    point_loads : sequence of PointLoad
        Wrenches at arc lengths (``s_m``, ``force``, ``moment``).
    position_at : callable, optional
        ``position_at(s) -> (3,)`` position at a point load's arc length; linear interpolation
        of ``p_m`` when omitted.

    Returns
    -------
    ndarray, shape (N, 3)
        ``m(s)`` [N m].
    """
    s = np.asarray(s_m, dtype=float)
    p = np.asarray(p_m, dtype=float)
    g = np.asarray(gravity_m_s2, dtype=float)
    mu = np.asarray(mu_kg_m, dtype=float)
    w = _cumulative_from_tip(s, mu)  # mass beyond s
    q = _cumulative_from_tip(s, mu[:, None] * p)  # first moment of the mass beyond s
    m = np.cross(q - p * w[:, None], g)
    m += np.asarray(tip_moment_nm, dtype=float) + np.cross(p[-1] - p, np.asarray(tip_force_n))
    for pl in point_loads:
        si = float(pl.s_m)
        if position_at is not None:
            pi = np.asarray(position_at(si), dtype=float)
        else:
            pi = np.array([np.interp(si, s, p[:, j]) for j in range(3)])
        beyond = s < si
        m[beyond] += np.asarray(pl.moment) + np.cross(pi - p[beyond], np.asarray(pl.force))
    return m


def section_mean(s_m: np.ndarray, values: np.ndarray, s0: float, s1: float) -> np.ndarray:
    """Mean of ``values`` over ``[s0, s1]`` (trapezoid on the grid points inside).

    ``s_m`` must contain ``s0`` and ``s1`` as grid points.
    """
    s = np.asarray(s_m, dtype=float)
    v = np.asarray(values, dtype=float)
    i0 = int(np.searchsorted(s, s0 - 1e-12 * max(1.0, abs(s0))))
    i1 = int(np.searchsorted(s, s1 + 1e-12 * max(1.0, abs(s1)), side="right"))
    ss, vv = s[i0:i1], v[i0:i1]
    ds = np.diff(ss).reshape((-1,) + (1,) * (vv.ndim - 1))
    return np.sum(0.5 * (vv[1:] + vv[:-1]) * ds, axis=0) / (s1 - s0)
