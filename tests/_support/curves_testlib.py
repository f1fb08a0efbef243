"""Shared helpers of the curves tests: random data and independent reference computations.

The references use only the Bezier control points and generic formulas (no quaternions, no
Hopf form, no code of softshape.curves), so they check the library independently.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.integrate import quad


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = unit(rng.normal(size=4))
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_g1(rng: np.random.Generator, lam_range=(1.05, 3.0)):
    """Random spatial G1 data with length / chord in lam_range."""
    p0 = rng.normal(size=3)
    p1 = p0 + rng.normal(size=3) * rng.uniform(0.2, 3.0)
    t0 = unit(rng.normal(size=3))
    t1 = unit(rng.normal(size=3))
    L = float(np.linalg.norm(p1 - p0) * rng.uniform(*lam_range))
    return p0, t0, p1, t1, L


def bezier_derivative(cp: np.ndarray, t, k: int) -> np.ndarray:
    """k-th derivative of the Bezier curve with control points cp (m+1, 3) at t (n,)."""
    P = np.asarray(cp, dtype=float)
    for _ in range(k):
        P = (len(P) - 1) * np.diff(P, axis=0)
    n = len(P) - 1
    t = np.atleast_1d(np.asarray(t, dtype=float))
    B = np.array([[math.comb(n, i) * x**i * (1 - x) ** (n - i) for i in range(n + 1)] for x in t])
    return B @ P


_GX, _GW = np.polynomial.legendre.leggauss(40)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW


def length_from_control_points(cp: np.ndarray) -> float:
    """int_0^1 |r'(t)| dt with 40-point Gauss-Legendre (exact if |r'| is a polynomial)."""
    return float(np.linalg.norm(bezier_derivative(cp, _GX, 1), axis=1) @ _GW)


def energy_from_control_points(cp: np.ndarray, a: float = 0.0, b: float = 1.0) -> float:
    """int kappa^2 ds = int |r' x r''|^2 / |r'|^5 dt by adaptive quadrature (scipy.quad)."""

    def f(t: float) -> float:
        r1 = bezier_derivative(cp, t, 1)[0]
        r2 = bezier_derivative(cp, t, 2)[0]
        c = np.cross(r1, r2)
        return float(c @ c / np.linalg.norm(r1) ** 5)

    # split at the minimum of the speed on a fine grid, where the integrand peaks
    tt = np.linspace(a, b, 2001)
    sp = np.linalg.norm(bezier_derivative(cp, tt, 1), axis=1)
    tm = float(tt[int(np.argmin(sp))])
    pts = sorted({a, b, tm} | {min(max(tm + d, a), b) for d in (-1e-2, -1e-4, 1e-4, 1e-2)})
    total = 0.0
    for x0, x1 in itertools.pairwise(pts):
        if x1 > x0:
            total += quad(f, x0, x1, epsabs=0.0, epsrel=1e-13, limit=500)[0]
    return total


def darboux_integral(cp: np.ndarray, a: float, b: float, panels: int = 400) -> np.ndarray:
    """int_a^b (r' x r'') / |r'|^2 dt (the turning vector) by composite 16-point Gauss-Legendre
    on equal panels, evaluated with generic Bezier derivatives."""
    x, w = np.polynomial.legendre.leggauss(16)
    e = np.linspace(a, b, panels + 1)
    h = np.diff(e)
    t = (e[:-1, None] + 0.5 * h[:, None] * (x + 1)).ravel()
    wt = (0.5 * h[:, None] * w).ravel()
    r1 = bezier_derivative(cp, t, 1)
    r2 = bezier_derivative(cp, t, 2)
    f = np.cross(r1, r2) / np.sum(r1 * r1, axis=1, keepdims=True)
    return wt @ f


def arc_length_at(cp: np.ndarray, t: float, t0: float = 0.0) -> float:
    """int_t0^t |r'| dt by scipy.quad."""
    return quad(
        lambda x: float(np.linalg.norm(bezier_derivative(cp, x, 1)[0])),
        t0,
        t,
        epsabs=0.0,
        epsrel=2e-14,
        limit=200,
    )[0]
