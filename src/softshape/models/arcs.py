"""Closed-form shapes of unloaded sections: piecewise circular arcs (the paper's Eq. 9 and 16).

Without external loads the internal moment vanishes, so each section bends with its intrinsic
curvature ``u*_k`` (material frame, constant over the section): a circular arc. Its end pose
follows from the exponential map::

    R(s) = R_k exp(s [u]x),    p(s) = p_k + R_k (integral_0^s exp(t [u]x) dt) e3

with ``integral_0^s exp(t[u]x) dt = s I + (1 - cos ws)/w^2 [u]x + (s/w^2 - sin(ws)/w^3) [u]x^2``,
``w = |u|``.
"""

from __future__ import annotations

import numpy as np

from .._geometry import skew
from .._validation import kernel_input
from ._shape_kernels import arc_end_poses_nb

__all__ = ["arc_points", "section_end_poses"]


def _coefficients(w: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, ...]:
    """Stable ``sin(ws)/w``, ``(1-cos ws)/w^2`` and ``(s - sin(ws)/w)/w^2`` (series near 0)."""
    ws = w * s
    small = np.abs(ws) < 1e-3
    wsafe = np.where(small, 1.0, w)
    x2 = ws * ws
    a = np.where(small, s * (1 - x2 / 6 + x2 * x2 / 120), np.sin(ws) / wsafe)
    b = np.where(small, s * s * (0.5 - x2 / 24 + x2 * x2 / 720), (1 - np.cos(ws)) / wsafe**2)
    c = np.where(
        small, s**3 * (1 / 6 - x2 / 120 + x2 * x2 / 5040), (s - np.sin(ws) / wsafe) / wsafe**2
    )
    return a, b, c


def _exp_and_integral(u: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``exp(s[u]x)`` and ``(integral_0^s exp(t[u]x) dt) e3`` for ``u`` (..., 3), ``s`` (...)."""
    w = np.linalg.norm(u, axis=-1)
    k = skew(u)
    k2 = k @ k
    a, b, c = _coefficients(w, s)
    eye = np.eye(3)
    rot = eye + a[..., None, None] * k + b[..., None, None] * k2
    e3 = np.array([0.0, 0.0, 1.0])
    disp = s[..., None] * e3 + b[..., None] * (k @ e3) + c[..., None] * (k2 @ e3)
    return rot, disp


def section_end_poses(
    ustar: np.ndarray,
    lengths_m: np.ndarray,
    *,
    base_position_m: np.ndarray,
    base_rotation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Poses at the section ends of robots made of circular arcs.

    Parameters
    ----------
    ustar : ndarray, shape (..., n_sections, 3)
        Material curvature of each section [1/m]; leading axes are a batch of robots.
    lengths_m : ndarray, shape (n_sections,)
        Section lengths [m].
    base_position_m : ndarray, shape (3,)
        Clamp position [m].
    base_rotation : ndarray, shape (3, 3)
        Clamp frame (columns ``d1 d2 d3``).

    Returns
    -------
    positions : ndarray, shape (..., n_sections + 1, 3)
        Base first [m].
    rotations : ndarray, shape (..., n_sections + 1, 3, 3)
    """
    u = np.asarray(ustar, dtype=np.float64)
    batch, n = u.shape[:-2], u.shape[-2]
    u = kernel_input(u.reshape(-1, n, 3))
    pos = np.empty((u.shape[0], n + 1, 3))
    rots = np.empty((u.shape[0], n + 1, 3, 3))
    arc_end_poses_nb(
        u,
        kernel_input(np.asarray(lengths_m, dtype=np.float64)),
        kernel_input(np.asarray(base_position_m, dtype=np.float64)),
        kernel_input(np.asarray(base_rotation, dtype=np.float64)),
        pos,
        rots,
    )
    return pos.reshape(*batch, n + 1, 3), rots.reshape(*batch, n + 1, 3, 3)


def arc_points(
    ustar: np.ndarray,
    lengths_m: np.ndarray,
    s_m: np.ndarray,
    *,
    base_position_m: np.ndarray,
    base_rotation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and frames at arc lengths ``s_m`` along a robot made of circular arcs.

    Returns
    -------
    positions : ndarray, shape (len(s_m), 3)
    rotations : ndarray, shape (len(s_m), 3, 3)
    """
    u = np.asarray(ustar, dtype=float)
    lengths = np.asarray(lengths_m, dtype=float)
    pos, rots = section_end_poses(
        u, lengths, base_position_m=base_position_m, base_rotation=base_rotation
    )
    breaks = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.asarray(s_m, dtype=float)
    k = np.clip(np.searchsorted(breaks, s, side="right") - 1, 0, u.shape[0] - 1)
    local = s - breaks[k]
    r, d = _exp_and_integral(u[k], local)
    p = pos[k] + np.einsum("nij,nj->ni", rots[k], d)
    return p, rots[k] @ r
