"""Real roots of a low-degree polynomial on the unit interval, for compiled kernels (numba).

numba's ``np.roots`` builds a companion matrix and calls LAPACK's eigenvalue routine, which
costs several seconds of first-run compilation (the eigenvalue solver, its checks and error
messages); the kernels need only the real roots in ``(0, 1)`` of a quartic, which these
plain loops find by isolating them between the roots of the derivatives (``docs/speed.md``).
"""

from __future__ import annotations

import numpy as np

from ._kernel_cache import njit

__all__ = ["unit_interval_roots"]

_BISECTIONS = 200  # more than enough: the loop stops when the bracket stops shrinking


@njit(cache=True)
def _horner(D, k, deg, t):  # pragma: no cover - compiled
    """Value at ``t`` of the polynomial with power coefficients ``D[k, :deg + 1]``."""
    v = D[k, deg]
    for i in range(deg - 1, -1, -1):
        v = v * t + D[k, i]
    return v


@njit(cache=True)
def _bracketed_root(D, k, deg, a, b, fa):  # pragma: no cover - compiled
    """The root in ``(a, b)`` of polynomial ``D[k]`` (one sign change, ``fa`` its value at
    ``a``), by bisection to the last representable bracket."""
    for _ in range(_BISECTIONS):
        m = 0.5 * (a + b)
        if m <= a or m >= b:
            break
        fm = _horner(D, k, deg, m)
        if fm == 0.0:
            return m
        if (fm < 0.0) == (fa < 0.0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


@njit(cache=True)
def unit_interval_roots(c, out):  # pragma: no cover - compiled
    """The real roots in the open interval (0, 1) of ``sum_i c[i] t**i``, ascending.

    Every root where the polynomial changes sign is found (to the last bit of the bracket),
    and so is a root that falls exactly on a root of its derivative; a root of even
    multiplicity between two samples (the polynomial touches zero without crossing) may be
    missed. The roots of each derivative split the interval into pieces on which the
    polynomial is monotone, from the highest derivative down.

    Parameters
    ----------
    c : ndarray, shape (n + 1,)
        Power coefficients, constant first (degree ``n <= 8``).
    out : ndarray, shape (>= n,)
        Receives the roots.

    Returns
    -------
    int
        How many roots were written to ``out``.
    """
    n = c.shape[0] - 1
    D = np.zeros((n + 1, n + 1))  # D[k]: the k-th derivative's power coefficients
    for i in range(n + 1):
        D[0, i] = c[i]
    for k in range(1, n + 1):
        for i in range(n + 1 - k):
            D[k, i] = D[k - 1, i + 1] * (i + 1)
    edges = np.empty(n + 2)  # 0, the roots of the next derivative, 1
    found = np.empty(n + 1)
    nf = 0  # roots of derivative k + 1 (none for the constant n-th derivative)
    for k in range(n - 1, -1, -1):
        deg = n - k
        edges[0] = 0.0
        for j in range(nf):
            edges[j + 1] = found[j]
        ne = nf + 2
        edges[ne - 1] = 1.0
        nf = 0
        a = edges[0]
        fa = _horner(D, k, deg, a)
        for j in range(1, ne):
            b = edges[j]
            fb = _horner(D, k, deg, b)
            if fb == 0.0 and j < ne - 1:
                if nf == 0 or found[nf - 1] < b:
                    found[nf] = b
                    nf += 1
            elif fa != 0.0 and fb != 0.0 and (fa < 0.0) != (fb < 0.0):
                found[nf] = _bracketed_root(D, k, deg, a, b, fa)
                nf += 1
            a, fa = b, fb
    for j in range(nf):
        out[j] = found[j]
    return nf
