"""Evaluation kernels of PH quintics (numba) and their numpy helpers: Bernstein and Bezier
evaluation, the inverse of the arc-length function, points uniform in arc length, bending
energies and the integrated Darboux (turning) vector.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .._kernel_cache import njit
from ._angle_kernels import _nb_energy_of_coefficients

_X10, _W10 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(10))

# --------------------------------------------------------------------------------------------
# evaluation kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_power5(cp, C):  # pragma: no cover - compiled
    """Power-basis coefficients C (6, 3) of the quintic Bezier curve with control points cp."""
    for d in range(3):
        b0 = cp[0, d]
        b1 = cp[1, d]
        b2 = cp[2, d]
        b3 = cp[3, d]
        b4 = cp[4, d]
        b5 = cp[5, d]
        C[0, d] = b0
        C[1, d] = 5.0 * (b1 - b0)
        C[2, d] = 10.0 * (b2 - 2.0 * b1 + b0)
        C[3, d] = 10.0 * (b3 - 3.0 * b2 + 3.0 * b1 - b0)
        C[4, d] = 5.0 * (b4 - 4.0 * b3 + 6.0 * b2 - 4.0 * b1 + b0)
        C[5, d] = b5 - 5.0 * b4 + 10.0 * b3 - 10.0 * b2 + 5.0 * b1 - b0


@njit(cache=True, inline="always")
def _nb_bernstein5(t):  # pragma: no cover - compiled
    """The six degree-5 Bernstein basis functions at t."""
    s = 1.0 - t
    return (
        s * s * s * s * s,
        5.0 * t * s * s * s * s,
        10.0 * t * t * s * s * s,
        10.0 * t * t * t * s * s,
        5.0 * t * t * t * t * s,
        t * t * t * t * t,
    )


@njit(cache=True)
def _nb_basis5(t, B):  # pragma: no cover - compiled
    """The degree-5 Bernstein basis at t into B (6,)."""
    b = _nb_bernstein5(t)
    for m in range(6):
        B[m] = b[m]


@njit(cache=True)
def _nb_bern5_scalar(c, t):  # pragma: no cover - compiled
    """Degree-5 Bernstein polynomial with scalar coefficients c (6,) at t."""
    b0, b1, b2, b3, b4, b5 = _nb_bernstein5(t)
    return b0 * c[0] + b1 * c[1] + b2 * c[2] + b3 * c[3] + b4 * c[4] + b5 * c[5]


@njit(cache=True)
def _nb_speed_from_arc(c, t):  # pragma: no cover - compiled
    """ds/dt from the arc-length Bernstein coefficients c (6,)."""
    s = 1.0 - t
    b0 = s * s * s * s
    b1 = 4.0 * t * s * s * s
    b2 = 6.0 * t * t * s * s
    b3 = 4.0 * t * t * t * s
    b4 = t * t * t * t
    return 5.0 * (
        b0 * (c[1] - c[0])
        + b1 * (c[2] - c[1])
        + b2 * (c[3] - c[2])
        + b3 * (c[4] - c[3])
        + b4 * (c[5] - c[4])
    )


@njit(cache=True)
def _nb_invert(arc, s, t, lo, hi):  # pragma: no cover - compiled
    """Safeguarded Newton for arc(t) = s on [lo, hi] starting at t."""
    L = arc[5]
    tol = 4e-16 * L
    for _ in range(100):
        f = _nb_bern5_scalar(arc, t) - s
        if abs(f) <= tol:
            break
        if f > 0.0:
            hi = t
        else:
            lo = t
        d = _nb_speed_from_arc(arc, t)
        tn = t - f / d if d > 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - t) <= 1e-16:
            t = tn
            break
        t = tn
    return t


@njit(cache=True)
def _nb_arc_power(arc, a, b):  # pragma: no cover - compiled
    """Power coefficients a (6,) of s(t) and b (5,) of s'(t) = sigma(t) from Bernstein arc."""
    a[0] = arc[0]
    a[1] = 5.0 * (arc[1] - arc[0])
    a[2] = 10.0 * (arc[2] - 2.0 * arc[1] + arc[0])
    a[3] = 10.0 * (arc[3] - 3.0 * arc[2] + 3.0 * arc[1] - arc[0])
    a[4] = 5.0 * (arc[4] - 4.0 * arc[3] + 6.0 * arc[2] - 4.0 * arc[1] + arc[0])
    a[5] = arc[5] - 5.0 * arc[4] + 10.0 * arc[3] - 10.0 * arc[2] + 5.0 * arc[1] - arc[0]
    for k in range(5):
        b[k] = (k + 1.0) * a[k + 1]


@njit(cache=True)
def _nb_params_uniform(arc, s, out):  # pragma: no cover - compiled
    """Parameters of increasing arc lengths s (n,): inverse cubic-Hermite interpolation on 32
    knots, two branch-free Newton steps, then a safeguarded Newton where not converged."""
    n = s.shape[0]
    a = np.empty(6)
    b = np.empty(5)
    _nb_arc_power(arc, a, b)
    L = arc[5]
    K = 32
    tk = np.empty(K + 1)
    sk = np.empty(K + 1)
    gk = np.empty(K + 1)
    for j in range(K + 1):
        t = j / K
        tk[j] = t
        sk[j] = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5]))))
        sg = b[0] + t * (b[1] + t * (b[2] + t * (b[3] + t * b[4])))
        gk[j] = 1.0 / max(sg, 1e-12 * L)
    sk[0] = 0.0
    sk[K] = L
    j = 0
    k = 0
    while k < n:
        while j < K - 1 and s[k] > sk[j + 1]:
            j += 1
        k0 = k
        while k < n and (j == K - 1 or s[k] <= sk[j + 1]):
            k += 1
        ds = sk[j + 1] - sk[j]
        t0 = tk[j]
        dt = tk[j + 1] - tk[j]
        m0 = gk[j] * ds
        m1 = gk[j + 1] * ds
        inv = 1.0 / ds if ds > 0.0 else 0.0
        for m in range(k0, k):
            u = (s[m] - sk[j]) * inv
            u = min(max(u, 0.0), 1.0)
            u2 = u * u
            u3 = u2 * u
            h00 = 2.0 * u3 - 3.0 * u2 + 1.0
            h10 = u3 - 2.0 * u2 + u
            h01 = -2.0 * u3 + 3.0 * u2
            h11 = u3 - u2
            out[m] = h00 * t0 + h10 * m0 + h01 * (t0 + dt) + h11 * m1
    for _ in range(2):
        for m in range(n):
            t = min(max(out[m], 0.0), 1.0)
            f = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5])))) - s[m]
            sg = b[0] + t * (b[1] + t * (b[2] + t * (b[3] + t * b[4])))
            out[m] = min(max(t - f / max(sg, 1e-300), 0.0), 1.0)
    tol = 1e-15 * L
    for m in range(n):
        t = out[m]
        f = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5])))) - s[m]
        if not abs(f) <= tol:
            out[m] = _nb_invert(arc, s[m], 0.5, 0.0, 1.0)


@njit(cache=True)
def _nb_points(cp, arc, n, out):  # pragma: no cover - compiled
    """n points uniformly spaced in arc length into out (n, 3)."""
    L = arc[5]
    s = np.empty(n)
    for k in range(n):
        s[k] = L * k / (n - 1.0)
    s[n - 1] = L
    tt = np.empty(n)
    _nb_params_uniform(arc, s, tt)
    C = np.empty((6, 3))
    _nb_power5(cp, C)
    for k in range(n):
        t = tt[k]
        for d in range(3):
            out[k, d] = C[0, d] + t * (
                C[1, d] + t * (C[2, d] + t * (C[3, d] + t * (C[4, d] + t * C[5, d])))
            )
    for d in range(3):
        out[0, d] = cp[0, d]
        out[n - 1, d] = cp[5, d]


@njit(cache=True)
def _nb_points_batch(cp, arc, n, out):  # pragma: no cover - compiled
    for b in range(cp.shape[0]):
        _nb_points(cp[b], arc[b], n, out[b])


@njit(cache=True)
def _nb_energy_batch(A, out):  # pragma: no cover - compiled
    for b in range(A.shape[0]):
        out[b] = _nb_energy_of_coefficients(A[b])


@njit(cache=True)
def _nb_darboux_rule(H, a, b, out):  # pragma: no cover - compiled
    """int_a^b (r' x r'') / |r'|^2 dt into out (3,), 10-point rule; returns int |.| dt.

    H (5, 3): power coefficients of r'."""
    h = b - a
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    sabs = 0.0
    for k in range(_X10.shape[0]):
        t = a + h * _X10[k]
        r10 = H[0, 0] + t * (H[1, 0] + t * (H[2, 0] + t * (H[3, 0] + t * H[4, 0])))
        r11 = H[0, 1] + t * (H[1, 1] + t * (H[2, 1] + t * (H[3, 1] + t * H[4, 1])))
        r12 = H[0, 2] + t * (H[1, 2] + t * (H[2, 2] + t * (H[3, 2] + t * H[4, 2])))
        r20 = H[1, 0] + t * (2.0 * H[2, 0] + t * (3.0 * H[3, 0] + t * 4.0 * H[4, 0]))
        r21 = H[1, 1] + t * (2.0 * H[2, 1] + t * (3.0 * H[3, 1] + t * 4.0 * H[4, 1]))
        r22 = H[1, 2] + t * (2.0 * H[2, 2] + t * (3.0 * H[3, 2] + t * 4.0 * H[4, 2]))
        f = _W10[k] * h / (r10 * r10 + r11 * r11 + r12 * r12)
        cx = r11 * r22 - r12 * r21
        cy = r12 * r20 - r10 * r22
        cz = r10 * r21 - r11 * r20
        out[0] += f * cx
        out[1] += f * cy
        out[2] += f * cz
        sabs += f * math.sqrt(cx * cx + cy * cy + cz * cz)
    return sabs


@njit(cache=True)
def _nb_darboux(H, a, b, out):  # pragma: no cover - compiled
    """Adaptive int_a^b (r' x r'')/|r'|^2 dt (the turning vector) into out (3,), to ~1e-14 of
    the absolute turning int |kappa| ds (or to rounding where the integrand peaks)."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if not b > a:
        return
    sa = np.empty(256)
    sb = np.empty(256)
    sv = np.empty((256, 3))
    v = np.empty(3)
    vl = np.empty(3)
    vr = np.empty(3)
    est = _nb_darboux_rule(H, a, b, v)
    sa[0] = a
    sb[0] = b
    for d in range(3):  # element by element: a row assignment compiles a shape check
        sv[0, d] = v[d]
    n = 1
    while n > 0:
        n -= 1
        x0 = sa[n]
        x1 = sb[n]
        m = 0.5 * (x0 + x1)
        al = _nb_darboux_rule(H, x0, m, vl)
        ar = _nb_darboux_rule(H, m, x1, vr)
        err = 0.0
        for d in range(3):
            err = max(err, abs(vl[d] + vr[d] - sv[n, d]))
        if al + ar > est:
            est = al + ar
        if err <= 1e-14 * est or err <= 1e-14 * (al + ar) or x1 - x0 < 1e-12 or n >= 252:
            for d in range(3):
                out[d] += vl[d] + vr[d]
        else:
            sa[n] = x0
            sb[n] = m
            for d in range(3):
                sv[n, d] = vl[d]
            n += 1
            sa[n] = m
            sb[n] = x1
            for d in range(3):
                sv[n, d] = vr[d]
            n += 1


# --------------------------------------------------------------------------------------------
# numpy helpers
# --------------------------------------------------------------------------------------------


def _bernstein(n: int, t: np.ndarray) -> np.ndarray:
    """Bernstein basis of degree n at t (m,): (m, n + 1)."""
    s = 1.0 - t
    k = np.arange(n + 1)
    binom = np.array([math.comb(n, i) for i in range(n + 1)], dtype=np.float64)
    return binom * t[:, None] ** k * s[:, None] ** (n - k)


def _bezier(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Bezier curve with control points (..., m+1, 3) at t (n,): (..., n, 3)."""
    B = _bernstein(ctrl.shape[-2] - 1, t)
    return np.einsum("nk,...kd->...nd", B, ctrl)


#: Bernstein (degree 4) to power basis
_BERNSTEIN4_TO_POWER = np.array(
    [
        [1, 0, 0, 0, 0],
        [-4, 4, 0, 0, 0],
        [6, -12, 6, 0, 0],
        [-4, 12, -12, 4, 0],
        [1, -4, 6, -4, 1],
    ],
    dtype=np.float64,
)


def _power_hodograph(cp: np.ndarray) -> np.ndarray:
    """Power-basis coefficients (5, 3) of r'(t) from control points (6, 3)."""
    return _BERNSTEIN4_TO_POWER @ (5.0 * (cp[1:] - cp[:-1]))


def _np_parameter_at(arc: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Vectorised safeguarded Newton: t (..., n) with s(t) = s for arc (..., 6) and s
    broadcastable to (..., n)."""
    L = arc[..., 5:6]
    shape = np.broadcast_shapes((*arc.shape[:-1], 1), np.shape(s))
    s = np.minimum(np.broadcast_to(np.clip(s, 0.0, None), shape), L)
    t = s / L
    lo = np.zeros_like(t)
    hi = np.ones_like(t)
    d5 = 5.0 * np.diff(arc, axis=-1)  # Bernstein coefficients of s'(t), degree 4
    for _ in range(100):
        f = (
            np.einsum("...nk,...k->...n", _bernstein(5, t.reshape(-1)).reshape((*t.shape, 6)), arc)
            - s
        )
        done = np.abs(f) <= 4e-16 * L
        if np.all(done):
            break
        hi = np.where(f > 0, t, hi)
        lo = np.where(f <= 0, t, lo)
        d = np.einsum("...nk,...k->...n", _bernstein(4, t.reshape(-1)).reshape((*t.shape, 5)), d5)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = t - f / d
        tn = np.where((tn > lo) & (tn < hi), tn, 0.5 * (lo + hi))
        tn = np.where(done, t, tn)
        if np.all(np.abs(tn - t) <= 1e-16):
            t = tn
            break
        t = tn
    return t


# --------------------------------------------------------------------------------------------
# turning vector without the full turns of near-cusps (numpy + the adaptive kernel)
# --------------------------------------------------------------------------------------------


def _speed_stretches(arc: np.ndarray, ta: float, tb: float, slow: float) -> list:
    """``[(t_lo, t_hi, is_slow), ...]`` tiling ``[ta, tb]``: where the parametric speed
    ``sigma(t) = s'(t)`` is below ``slow`` [m] and where not (arc: (6,) Bernstein coefficients
    of ``s(t)``)."""
    b = 5.0 * np.diff(arc)  # Bernstein coefficients of sigma (degree 4): bounds from below
    if float(np.min(b)) >= slow:
        return [(ta, tb, False)]
    c = _BERNSTEIN4_TO_POWER @ b  # ascending power coefficients
    roots = np.roots((c - np.array([slow, 0.0, 0.0, 0.0, 0.0]))[::-1])
    real = roots.real[np.abs(roots.imag) <= 1e-12 * np.maximum(1.0, np.abs(roots))]
    knots = np.unique(np.concatenate([[ta, tb], real[(real > ta) & (real < tb)]]))
    out: list = []
    for lo, hi in itertools.pairwise(knots):
        m = 0.5 * (lo + hi)
        is_slow = bool(np.polyval(c[::-1], m) < slow)
        if out and out[-1][2] == is_slow:
            out[-1] = (out[-1][0], float(hi), is_slow)
        else:
            out.append((float(lo), float(hi), is_slow))
    return out


def _unit_tangent(H: np.ndarray, t: float) -> np.ndarray:
    """``r'(t) / |r'(t)|`` from the power coefficients H (5, 3) of ``r'``."""
    v = H[0] + t * (H[1] + t * (H[2] + t * (H[3] + t * H[4])))
    return v / np.linalg.norm(v)


def _np_turning(cp: np.ndarray, arc: np.ndarray, ta: float, tb: float, slow: float) -> np.ndarray:
    """Turning vector ``int kappa b ds`` over ``t in [ta, tb]`` (3,), each stretch where the
    parametric speed is below ``slow`` [m] bridged by the smallest rotation between the tangents
    at its ends.

    Where the speed nearly vanishes (a near-cusp: a G1 PH quintic whose length barely exceeds
    its chord) the tangent turns about a cone within a vanishing arc length, often a full turn:
    a contribution to the exact integral that is no bending of the curve's shape. Curves whose
    speed stays above ``slow`` get the exact integral.
    """
    H = _power_hodograph(cp)
    v = np.empty(3)
    c = arc.tolist()
    if 5.0 * min(c[1] - c[0], c[2] - c[1], c[3] - c[2], c[4] - c[3], c[5] - c[4]) >= slow:
        # the speed's Bernstein coefficients bound it from below: no slow stretch
        _nb_darboux(H, ta, tb, v)
        return v
    out = np.zeros(3)
    for lo, hi, is_slow in _speed_stretches(arc, ta, tb, slow):
        if not is_slow:
            _nb_darboux(H, lo, hi, v)
            out += v
            continue
        a = _unit_tangent(H, lo)
        b = _unit_tangent(H, hi)
        axis = np.cross(a, b)
        sn = float(np.linalg.norm(axis))
        angle = math.atan2(sn, float(a @ b))
        if sn > 1e-300:
            out += angle * axis / sn
        elif angle > 0.5 * math.pi:  # a half turn: its axis from the exact integral
            _nb_darboux(H, lo, hi, v)
            w = v - (v @ a) * a
            nw = float(np.linalg.norm(w))
            if nw > 0.0:
                out += angle * w / nw
    return out
