"""numba's on-disk cache of softshape's kernels, kept consistent across source changes.

numba keys a cached kernel by its own source file (its modification time and size) only. A
kernel that calls kernels of another file is compiled together with them, and its cache
entry stays valid when only that other file changes (a limitation numba documents), so an
edited or updated checkout could go on running the old callee. Every softshape kernel module
takes :func:`njit` from here: the first such import compares the fingerprint of all kernel
modules (paths, sizes, modification times) with the one stored beside the cache, and when it
differs deletes every softshape kernel cache entry there, so that each kernel is compiled
afresh on first use. Best effort: an unwritable cache location is left to numba.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba import njit as njit

__all__ = ["KERNEL_MODULES", "fingerprint", "invalidate_if_changed", "njit"]

_ROOT = Path(__file__).resolve().parent

#: the package's modules that define numba kernels (relative to the package; a test checks
#: the list against the sources)
KERNEL_MODULES = (
    "_geometry_nb.py",
    "_roots_nb.py",
    "_sort_nb.py",
    "curves/_angle_kernels.py",
    "curves/_angle_search_kernels.py",
    "curves/_fit_kernels.py",
    "curves/_ph_eval.py",
    "curves/_ph_kernels.py",
    "curves/ph_spline.py",
    "curves/quaternion.py",
    "mechanics/_contact_kernels.py",
    "mechanics/_contact_step_kernels.py",
    "mechanics/_rod_kernels.py",
    "mechanics/_rod_setup_kernels.py",
    "mechanics/_rod_stability_kernels.py",
    "mechanics/obstacles.py",
    "models/_ph_eb_kernels.py",
    "models/_redundancy_kernels.py",
    "models/_shape_kernels.py",
)

_STAMP = "softshape-kernels.stamp"


def fingerprint(root: Path = _ROOT, modules: tuple[str, ...] = KERNEL_MODULES) -> str:
    """A digest of the kernel modules' paths, sizes and modification times (what numba's
    cache index records of each file)."""
    h = hashlib.sha1()
    for rel in modules:
        st = (root / rel).stat()
        h.update(f"{rel}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def _probe() -> None:  # pragma: no cover - a function for numba's locators to look at
    pass


def _cache_dir(path: Path) -> Path | None:
    """The directory numba caches the kernels of source file ``path`` in (its own choice of
    locator), or None."""
    from numba.core.caching import CacheImpl

    for cls in CacheImpl._locator_classes:
        try:
            loc = cls.from_function(_probe, str(path))
        except Exception:  # a locator that needs the function itself: not ours
            continue
        if loc is not None:
            return Path(loc.get_cache_path())
    return None


def invalidate_if_changed(root: Path = _ROOT, modules: tuple[str, ...] = KERNEL_MODULES) -> bool:
    """Delete the cached kernels of ``modules`` when their fingerprint is not the one stored
    with the cache; returns whether it deleted (or found nothing to compare with)."""
    fp = fingerprint(root, modules)
    home = _cache_dir(root / modules[0])
    if home is None:
        return False
    stamp = home / _STAMP
    try:
        if stamp.read_text() == fp:
            return False
    except OSError:
        pass
    for rel in modules:
        src = root / rel
        where = _cache_dir(src)
        if where is None or not where.is_dir():
            continue
        for f in where.glob(f"{src.stem}.*.nb[ic]"):
            try:
                f.unlink()
            except OSError:
                pass
    try:
        home.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}")
        tmp.write_text(fp)
        os.replace(tmp, stamp)
    except OSError:
        pass
    return True


try:
    invalidate_if_changed()
except OSError:  # pragma: no cover - a source tree that cannot be read or a cache not ours
    pass
