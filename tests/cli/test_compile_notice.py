"""The first-run notice: printed once when numba really compiles, never when it loads a cache."""

from __future__ import annotations

import importlib.util
import io
import sys
import textwrap

import numpy as np
import pytest
from numba import njit

from softshape._jit_notice import NOTICE, CompileWatch, watch_compiles


@pytest.fixture
def watch():
    out = io.StringIO()
    w = CompileWatch(out).install()
    yield w, out
    w.uninstall()


def test_notice_once_on_the_first_compilation(watch):
    w, out = watch

    @njit
    def add(a, b):
        return a + b

    assert out.getvalue() == ""
    assert add(1, 2) == 3  # compiles (int64, int64)
    assert out.getvalue() == NOTICE + "\n"
    n = w.count
    assert n >= 1
    assert add(3, 4) == 7  # compiled already: no event
    assert w.count == n
    assert add(1.5, 2.0) == 3.5  # a new signature compiles, the notice is not repeated
    assert w.count > n
    assert out.getvalue().count(NOTICE) == 1


def _load(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_a_cached_kernel_loads_silently_and_a_stale_cache_compiles(tmp_path, watch):
    w, out = watch
    src = tmp_path / "kern_mod.py"
    src.write_text(
        textwrap.dedent(
            """
            from numba import njit

            @njit(cache=True)
            def scale(x):
                return 2.0 * x
            """
        )
    )
    try:
        first = _load(src, "_notice_kern_a")
        assert first.scale(np.float64(1.0)) == 2.0  # empty cache: compiles and writes it
        assert out.getvalue().count(NOTICE) == 1
        n = w.count
        # a fresh dispatcher of the same source finds the cache: no compilation
        second = _load(src, "_notice_kern_b")
        assert second.scale(np.float64(3.0)) == 6.0
        assert w.count == n
        # a changed source makes the cache stale: numba compiles again
        src.write_text(src.read_text().replace("2.0 * x", "3.0 * x") + "\n# changed\n")
        third = _load(src, "_notice_kern_c")
        assert third.scale(np.float64(1.0)) == 3.0
        assert w.count > n
    finally:
        for name in ("_notice_kern_a", "_notice_kern_b", "_notice_kern_c"):
            sys.modules.pop(name, None)


def test_uninstalled_watch_counts_nothing():
    out = io.StringIO()
    w = CompileWatch(out).install()
    w.uninstall()

    @njit
    def sub(a, b):
        return a - b

    assert sub(3, 1) == 2
    assert w.count == 0 and out.getvalue() == ""


def test_process_watch_is_one_object():
    assert watch_compiles() is watch_compiles()
