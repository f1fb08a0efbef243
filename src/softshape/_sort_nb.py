"""Small sorting and searching helpers for compiled kernels (numba).

numba's ``np.unique`` and ``np.searchsorted`` compile a general sort or search with their
error paths, which costs seconds of first-run compilation per caller; the kernels sort a few
dozen values at most, so these plain loops serve them (``docs/speed.md``).
"""

from __future__ import annotations

from numba import njit

__all__ = ["searchsorted_left", "sort_unique"]


@njit(cache=True)
def searchsorted_left(a, x):  # pragma: no cover - compiled
    """The first index ``i`` of the sorted 1-D array ``a`` with ``a[i] >= x`` (``len(a)`` if
    none): ``np.searchsorted(a, x, side="left")``."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def sort_unique(values, n):  # pragma: no cover - compiled
    """Sort ``values[:n]`` in place (insertion sort) and move its distinct values to the
    front; returns how many there are (``values[:count]`` is then ``np.unique(values[:n])``)."""
    for a in range(1, n):
        x = values[a]
        b = a - 1
        while b >= 0 and values[b] > x:
            values[b + 1] = values[b]
            b -= 1
        values[b + 1] = x
    count = 0
    for a in range(n):
        if count == 0 or values[a] != values[count - 1]:
            values[count] = values[a]
            count += 1
    return count
