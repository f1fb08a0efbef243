"""The compiled unit-interval root finder against numpy's companion-matrix roots."""

import numpy as np
import pytest

from softshape._roots_nb import unit_interval_roots


def _numpy_unit_roots(c):
    r = np.roots(c[::-1])
    real = r[np.abs(r.imag) <= 1e-9 * np.maximum(1.0, np.abs(r))].real
    return np.sort(real[(real > 0.0) & (real < 1.0)])


def _roots(c):
    out = np.empty(len(c))
    return out[: unit_interval_roots(np.asarray(c, dtype=np.float64), out)]


@pytest.mark.parametrize("degree", [1, 2, 3, 4])
def test_polynomials_from_their_roots(degree):
    rng = np.random.default_rng(40 + degree)
    for _ in range(400):
        roots = np.sort(rng.uniform(-0.5, 1.5, degree))
        c = np.polynomial.polynomial.polyfromroots(roots) * rng.uniform(0.1, 10.0)
        inside = roots[(roots > 0.0) & (roots < 1.0)]
        got = _roots(c)
        if np.min(np.diff(roots), initial=1.0) > 1e-3:  # well separated: every one is found
            np.testing.assert_allclose(got, inside, atol=1e-12)
        assert np.all(np.diff(got) > 0.0) and np.all((got > 0.0) & (got < 1.0))


def test_random_quartics_agree_with_numpy():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        c = rng.normal(size=5)
        want = _numpy_unit_roots(c)
        got = _roots(c)
        # every real root numpy sees is found, unless the polynomial only touches zero there
        for w in want:
            assert np.min(np.abs(got - w)) < 1e-9 * max(1.0, abs(w)) or _touches(c, w)
        for g in got:  # and every root found is one
            assert abs(np.polynomial.polynomial.polyval(g, c)) <= 1e-12 * np.sum(np.abs(c))


def _touches(c, t):
    """numpy's root ``t`` is a near-double root (the polynomial does not cross zero there)."""
    d = np.polynomial.polynomial.polyder(c)
    return abs(np.polynomial.polynomial.polyval(t, d)) < 1e-6 * np.sum(np.abs(c))


def test_special_cases():
    # a root on the derivative's root (double root at 0.5), roots at the ends, constants
    np.testing.assert_allclose(_roots([0.25, -1.0, 1.0]), [0.5])
    assert _roots([0.0, 1.0]).size == 0  # t = 0 is not inside (0, 1)
    assert _roots([-1.0, 1.0]).size == 0  # t = 1 neither
    assert _roots([0.0, 0.0, 0.0]).size == 0
    assert _roots([3.0, 0.0, 0.0, 0.0, 0.0]).size == 0
    np.testing.assert_allclose(_roots([-0.3, 1.0, 0.0, 0.0, 0.0]), [0.3])  # degenerate quartic
    np.testing.assert_allclose(_roots([0.0, 0.0, 0.0, 0.0, 1.0]), [])
