"""Small sorting and searching helpers for compiled kernels (numba).

numba's ``np.unique``, ``np.sort`` and ``np.searchsorted`` compile a general sort or search
with their error paths, which costs seconds of first-run compilation per caller; the kernels
sort at most a few hundred values, so these plain loops serve them (``docs/speed.md``).
"""

from __future__ import annotations

from ._kernel_cache import njit

__all__ = ["searchsorted_left", "sort_inplace", "sort_unique"]

_GAPS = (701, 301, 132, 57, 23, 10, 4, 1)  # Ciura's shell-sort gaps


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
    """Sort ``values[:n]`` in place (:func:`sort_inplace`) and move its distinct values to the
    front; returns how many there are (``values[:count]`` is then ``np.unique(values[:n])``)."""
    sort_inplace(values, n)
    count = 0
    for a in range(n):
        if count == 0 or values[a] != values[count - 1]:
            values[count] = values[a]
            count += 1
    return count


@njit(cache=True)
def sort_inplace(values, n):  # pragma: no cover - compiled
    """Sort ``values[:n]`` in place, ascending (a shell sort: insertion sorts over shrinking
    gaps; NaN-free input): ``values[:n] = np.sort(values[:n])``."""
    for gap in _GAPS:
        for a in range(gap, n):
            x = values[a]
            b = a
            while b >= gap and values[b - gap] > x:
                values[b] = values[b - gap]
                b -= gap
            values[b] = x
