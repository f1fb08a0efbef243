"""The shared input helpers of softshape._validation: integers, read-only arrays, extras."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from softshape._validation import SoftshapeError, as_int, optional_import, readonly


class _Custom(SoftshapeError):
    pass


def test_as_int_accepts_integers_only():
    assert as_int(3, "n") == 3 and type(as_int(np.int64(3), "n")) is int
    assert as_int(5, "n", minimum=5, maximum=5) == 5
    for bad in (True, np.bool_(False), 2.0, "3", None, np.float64(1.0)):
        with pytest.raises(SoftshapeError, match=r"^n = .*: expected an integer$"):
            as_int(bad, "n")
    with pytest.raises(SoftshapeError, match=r"^n = 1: expected an integer >= 2$"):
        as_int(1, "n", minimum=2)
    with pytest.raises(SoftshapeError, match=r"^n = 9: expected an integer <= 8$"):
        as_int(9, "n", maximum=8)
    with pytest.raises(_Custom, match=r"^k = 0 px: expected an integer in \[1, 3\] px$"):
        as_int(0, "k", minimum=1, maximum=3, unit="px", error=_Custom)


def test_readonly_copies_or_views():
    a = np.arange(3)
    r = readonly(a)
    assert r.dtype == np.float64 and not r.flags.writeable
    a[0] = 7
    assert r[0] == 0.0  # a copy
    with pytest.raises(ValueError, match="read-only"):
        r[0] = 1.0
    b = readonly([True, False], bool)
    assert b.dtype == bool and not b.flags.writeable
    c = np.zeros(2)
    v = readonly(c, copy=False)
    c[1] = 5.0
    assert v[1] == 5.0 and not v.flags.writeable and c.flags.writeable


def test_optional_import_names_the_extra(monkeypatch):
    assert optional_import("json", extra="none").dumps([1]) == "[1]"
    monkeypatch.setitem(sys.modules, "skimage", None)
    with pytest.raises(
        ImportError, match=r"scikit-image \(needed for contours\) .*softshape\[vision\]"
    ):
        optional_import("skimage", extra="vision", package="scikit-image", purpose="contours")
    with pytest.raises(ImportError, match=r"^no_such_pkg_xyz is an optional dependency.*\[plot\]"):
        optional_import("no_such_pkg_xyz.sub", extra="plot")
