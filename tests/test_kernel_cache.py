"""The kernel cache guard: every kernel module is fingerprinted, and a changed one clears
the cached kernels of all of them (numba alone would keep a caller's stale machine code)."""

from __future__ import annotations

import os
from pathlib import Path

import softshape
from softshape import _kernel_cache as kc

ROOT = Path(softshape.__file__).resolve().parent


def test_the_list_of_kernel_modules_is_the_modules_with_kernels():
    with_kernels = sorted(
        p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*.py") if "@njit" in p.read_text()
    )
    assert sorted(kc.KERNEL_MODULES) == with_kernels
    # and each takes njit from the guard (so the guard has run before any kernel is made)
    for rel in kc.KERNEL_MODULES:
        text = (ROOT / rel).read_text()
        assert "_kernel_cache import njit" in text and "from numba import njit" not in text


def test_a_changed_module_clears_every_cached_kernel(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    mods = ("a_nb.py", "sub/b_kernels.py")
    for rel in mods:
        (pkg / rel).write_text("x = 1\n")
    assert kc.invalidate_if_changed(pkg, mods)  # no stamp yet: cleared (nothing there)
    caches = [
        pkg / "__pycache__" / "a_nb.f-3.py311.nbi",
        pkg / "sub/__pycache__/b_kernels.g-9.py311.nbc",
    ]
    other = pkg / "sub/__pycache__/unrelated.h-1.py311.nbi"  # not a listed module: kept
    for f in (*caches, other):
        f.parent.mkdir(exist_ok=True)
        f.write_text("cached")
    assert not kc.invalidate_if_changed(pkg, mods)  # unchanged sources: kept
    assert all(f.exists() for f in caches)
    st = (pkg / "a_nb.py").stat()
    os.utime(pkg / "a_nb.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # edited
    assert kc.invalidate_if_changed(pkg, mods)
    assert not any(f.exists() for f in caches)  # the other module's callers too
    assert other.exists()
    assert not kc.invalidate_if_changed(pkg, mods)  # the new fingerprint is stored
