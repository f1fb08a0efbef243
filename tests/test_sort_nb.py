"""The kernels' small sort and search helpers against numpy's, on seeded random arrays."""

from __future__ import annotations

import numpy as np

from softshape._sort_nb import searchsorted_left, sort_inplace, sort_unique


def test_sort_unique_is_numpy_unique_of_the_prefix():
    rng = np.random.default_rng(11)
    for n in (0, 1, 2, 7, 40):
        values = rng.integers(0, 6, size=n + 3).astype(np.float64)  # repeats, and a tail
        want = np.unique(values[:n])
        tail = values[n:].copy()
        count = sort_unique(values, n)
        np.testing.assert_array_equal(values[:count], want)
        np.testing.assert_array_equal(values[n:], tail)  # beyond n: untouched


def test_searchsorted_left_is_numpys():
    rng = np.random.default_rng(12)
    a = np.sort(rng.integers(0, 10, size=25).astype(np.float64))
    for x in np.concatenate([a, rng.uniform(-1.0, 11.0, 30)]):
        assert searchsorted_left(a, x) == np.searchsorted(a, x, side="left")
    assert searchsorted_left(np.empty(0), 1.0) == 0


def test_sort_inplace_is_numpy_sort_of_the_prefix():
    rng = np.random.default_rng(13)
    for n in (0, 1, 2, 5, 24, 257, 1500):
        for values in (
            rng.normal(size=n + 4),
            np.concatenate([np.arange(n, 0, -1.0), rng.normal(size=4)]),  # descending prefix
            rng.integers(0, 4, size=n + 4).astype(np.float64),  # many repeats
        ):
            want = np.sort(values[:n])
            tail = values[n:].copy()
            sort_inplace(values, n)
            np.testing.assert_array_equal(values[:n], want)
            np.testing.assert_array_equal(values[n:], tail)
