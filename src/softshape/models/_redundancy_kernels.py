"""Compiled kernels of :mod:`softshape.models.redundancy`: a small box QP and the search for
the smallest pressures within the shape limit (numba, ``cache=True``, compiled on first use).

The problems have one variable per chamber (a handful), where numpy's per-call overhead would
dominate; the algorithms are described in :mod:`softshape.models.redundancy`.
"""

from __future__ import annotations

import math

import numpy as np

from .._kernel_cache import njit

__all__ = ["box_qp_kernel", "smallest_step_kernel"]

#: steps of the search for the fit weight; the share of the budget (log) it stops at; the
#: factor (log) by which the bracket grows
_MAX_STEPS = 30
_USED = math.log(0.9)
_DECADES = math.log(1e3)


@njit(cache=True)
def _matvec(a, x):  # pragma: no cover - compiled
    n = x.size
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        s = 0.0
        for j in range(n):
            s += a[i, j] * x[j]
        out[i] = s
    return out


@njit(cache=True)
def _solve_free(a, b, x, fixed):  # pragma: no cover - compiled
    """Solve the free rows of ``A y = b`` with the fixed variables held at ``x`` (Gaussian
    elimination with partial pivoting on the small system)."""
    n = b.size
    m = np.empty((n, n))
    rhs = np.empty(n)
    for i in range(n):
        if fixed[i]:
            for j in range(n):
                m[i, j] = 0.0
            m[i, i] = 1.0
            rhs[i] = x[i]
        else:
            for j in range(n):
                m[i, j] = a[i, j]
            rhs[i] = b[i]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(m[i, k]) > abs(m[p, k]):
                p = i
        if p != k:
            for j in range(n):
                m[k, j], m[p, j] = m[p, j], m[k, j]
            rhs[k], rhs[p] = rhs[p], rhs[k]
        for i in range(k + 1, n):
            r = m[i, k] / m[k, k]
            if r != 0.0:
                for j in range(k, n):
                    m[i, j] -= r * m[k, j]
                rhs[i] -= r * rhs[k]
    y = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = rhs[i]
        for j in range(i + 1, n):
            s -= m[i, j] * y[j]
        y[i] = s / m[i, i]
    return y


@njit(cache=True)
def box_qp_kernel(a, b, lo, hi, x, at_lo, at_hi):  # pragma: no cover - compiled
    """``argmin 1/2 y^T A y - b^T y`` over ``lo <= y <= hi``, primal active set, warm started
    from the feasible ``x`` with the bounds ``at_lo`` / ``at_hi`` held (all updated in place).
    Returns ``x``."""
    n = b.size
    fixed = np.empty(n, dtype=np.bool_)
    scale = 1.0
    for i in range(n):
        scale = max(scale, 1.0 + abs(b[i]))
    for _ in range(8 * n + 8):
        for i in range(n):
            fixed[i] = at_lo[i] or at_hi[i]
        target = _solve_free(a, b, x, fixed)
        # the first free variable to reach a bound on the way to the target
        t_min = 1.0
        j = -1
        for i in range(n):
            if fixed[i]:
                continue
            d = target[i] - x[i]
            if d < 0.0:
                t = (lo[i] - x[i]) / d
            elif d > 0.0:
                t = (hi[i] - x[i]) / d
            else:
                continue
            if t < t_min:
                t_min, j = t, i
        if j >= 0:
            down = target[j] < x[j]
            for i in range(n):
                if not fixed[i]:
                    x[i] = min(max(x[i] + t_min * (target[i] - x[i]), lo[i]), hi[i])
            if down:
                x[j], at_lo[j] = lo[j], True
            else:
                x[j], at_hi[j] = hi[j], True
            continue
        for i in range(n):
            x[i] = target[i]
        # multipliers of the held bounds: the gradient is >= 0 at lo, <= 0 at hi
        g = _matvec(a, x) - b
        worst, k = -1e-14 * scale, -1
        for i in range(n):
            if at_lo[i]:
                mult = g[i]
            elif at_hi[i]:
                mult = -g[i]
            else:
                continue
            if mult < worst:
                worst, k = mult, i
        if k < 0:
            break
        at_lo[k] = False
        at_hi[k] = False
    return x


@njit(cache=True)
def _model(y, x, g, c, f2):  # pragma: no cover - compiled
    d = y - x
    gd = _matvec(g, d)
    s = f2
    for i in range(d.size):
        s += (2.0 * c[i] + gd[i]) * d[i]
    return s


@njit(cache=True)
def _penalised(w, x, g, c, zero, ws, at_lo, at_hi):  # pragma: no cover - compiled
    """Box QP of ``|y - zero|^2 + w |f + J (y - x)|^2`` over [0, 1], warm started from ``ws``."""
    n = x.size
    a = w * g
    for i in range(n):
        a[i, i] += 1.0
    b = zero + w * (_matvec(g, x) - c)
    y = box_qp_kernel(a, b, np.zeros(n), np.ones(n), ws, at_lo, at_hi)
    return y.copy()


@njit(cache=True)
def _excess(u, x, g, c, f2, zero, budget, ws, at_lo, at_hi):  # pragma: no cover - compiled
    """Log of the model's rise over the budget at fit weight ``exp(u)`` (``<= 0`` meets it)."""
    y = _penalised(math.exp(u), x, g, c, zero, ws, at_lo, at_hi)
    rise = max(_model(y, x, g, c, f2) - f2, 1e-30 * budget)
    return math.log(rise / budget), y


@njit(cache=True)
def smallest_step_kernel(x, g, c, f2, zero, lim2):  # pragma: no cover - compiled
    """The point of :func:`softshape.models.redundancy.smallest_pressures_step` (``G = J^T J``,
    ``c = J^T f``, ``f2 = |f|^2``, ``lim2`` the squared limit); ``x`` itself when nothing
    smaller meets the limit."""
    y0 = np.minimum(np.maximum(zero, 0.0), 1.0)
    if _model(y0, x, g, c, f2) <= lim2:
        return y0
    budget = max(lim2 - f2, 1e-300)
    # warm start: the least squares' answer and its bounds
    ws = x.copy()
    at_lo = ws <= 0.0
    at_hi = (ws >= 1.0) & ~at_lo
    # a bracket of the log weight: u_hi meets the limit, u_lo does not
    u_hi = math.log(1.0 / budget)
    found = False
    e_hi, y_hi = 0.0, x.copy()
    for _ in range(8):
        e_hi, y_hi = _excess(u_hi, x, g, c, f2, zero, budget, ws, at_lo, at_hi)
        if e_hi <= 0.0:
            found = True
            break
        u_hi += _DECADES
    if not found:
        return x.copy()
    u_lo = u_hi - _DECADES
    e_lo = 0.0
    found = False
    for _ in range(8):
        e_lo, y_lo = _excess(u_lo, x, g, c, f2, zero, budget, ws, at_lo, at_hi)
        if e_lo > 0.0:
            found = True
            break
        u_hi, e_hi, y_hi = u_lo, e_lo, y_lo
        u_lo -= _DECADES
    if found:
        # regula falsi (Illinois) on the log weight, until 90 % of the budget is used
        side = 0
        for _ in range(_MAX_STEPS):
            if e_hi >= _USED or u_hi - u_lo < 1e-2:
                break
            u = (u_lo * e_hi - u_hi * e_lo) / (e_hi - e_lo)
            e, y = _excess(u, x, g, c, f2, zero, budget, ws, at_lo, at_hi)
            if e <= 0.0:
                u_hi, e_hi, y_hi = u, e, y
                if side == -1:
                    e_lo = e_lo / 2
                side = -1
            else:
                u_lo, e_lo = u, e
                if side == 1:
                    e_hi = e_hi / 2
                side = 1
    if np.sum((y_hi - zero) ** 2) >= np.sum((x - zero) ** 2):
        return x.copy()
    return y_hi
