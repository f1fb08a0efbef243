"""Where a call's time goes: compiled kernels against the Python around them (cProfile).

numba reports every call of a compiled function from Python to an active profiler under the
code object of its Python source, so ``cProfile`` sees each kernel call from Python as one
function whose own time is the kernel's (kernels called by kernels run inside it). The kernel
time of a call is the sum of those own times; the rest of the profiled time is Python
(validation, set-up, result objects). The profiler adds its own cost to every Python call, so
the Python share it reports is an upper bound; the unprofiled median time is reported too.
"""

from __future__ import annotations

import cProfile
import pstats
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numba.core.registry import CPUDispatcher

__all__ = ["kernel_modules", "kernel_split"]


def kernel_modules() -> list[str]:
    """Names of the imported softshape modules that hold compiled kernels."""
    return sorted(
        name
        for name, mod in list(sys.modules.items())
        if (name == "softshape" or name.startswith("softshape."))
        and mod is not None
        and any(isinstance(obj, CPUDispatcher) for obj in vars(mod).values())
    )


def _kernel_keys() -> set[tuple[str, int, str]]:
    """pstats keys ``(file, first line, name)`` of every compiled function of softshape.

    Every imported softshape module is searched (a kernel is imported before it is called).
    """
    keys = set()
    for name in kernel_modules():
        mod = sys.modules[name]
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher):
                code = obj.py_func.__code__
                keys.add((code.co_filename, code.co_firstlineno, code.co_name))
    return keys


def kernel_split(
    fn: Callable[..., Any],
    args: Sequence[tuple] = ((),),
    *,
    calls: int = 200,
    blocks: int = 4,
) -> dict[str, float]:
    """Time per call of ``fn`` split into compiled kernels and Python, measured with cProfile.

    Parameters
    ----------
    fn : callable
    args : sequence of tuples
        Argument tuples cycled through (call ``i`` uses ``args[i % len(args)]``).
    calls : int
        Number of profiled calls (after one untimed warm-up call per argument tuple).
    blocks : int
        The profiled calls are made in this many blocks, each with its own profiler; the
        figures are those of the block with the smallest Python share. A block in which the
        process was descheduled (a busy machine) counts the wait as Python or kernel time,
        whichever was running; the least disturbed block is the estimate.

    Returns
    -------
    dict
        ``median_s`` (unprofiled median of one call), ``profiled_s`` (mean under the
        profiler), ``kernel_s`` (mean time in compiled kernels), ``python_s``
        (``profiled_s - kernel_s``), ``python_over_kernel`` (their ratio), ``kernel_calls``
        (kernel calls from Python per call), ``kernel_min_s`` (the smallest kernel time per
        call of the blocks: a descheduled kernel only ever reads longer), all times [s]; and
        ``python_unprofiled_over_kernel``: ``(median_s - kernel_min_s) / kernel_min_s``, the
        Python share without the profiler's own cost per Python and C call (which the
        profiled ``python_s`` includes, and which dominates calls of a few tens of
        microseconds: ``docs/speed.md``).
    """
    args = list(args) or [()]
    for a in args:
        fn(*a)
    keys = _kernel_keys()
    times = []
    for i in range(max(calls // 4, len(args))):
        a = args[i % len(args)]
        t0 = time.perf_counter()
        fn(*a)
        times.append(time.perf_counter() - t0)
    n_block = max(calls // max(int(blocks), 1), 1)
    best = None
    kernel = float("inf")
    for b in range(max(int(blocks), 1)):
        r = _profiled_block(fn, args, keys, start=b * n_block, calls=n_block)
        kernel = min(kernel, r["kernel_s"])
        if best is None or r["python_over_kernel"] < best["python_over_kernel"]:
            best = r
    median = float(np.median(times))
    best["median_s"] = median
    best["kernel_min_s"] = kernel
    best["python_unprofiled_over_kernel"] = (
        max(median - kernel, 0.0) / kernel if kernel > 0 else float("inf")
    )
    return best


def _profiled_block(
    fn: Callable[..., Any], args: list, keys: set, *, start: int, calls: int
) -> dict[str, float]:
    """One profiled block of :func:`kernel_split`: ``calls`` calls under a fresh profiler."""
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    for i in range(start, start + calls):
        fn(*args[i % len(args)])
    prof.disable()
    profiled = (time.perf_counter() - t0) / calls
    stats = pstats.Stats(prof).stats  # key -> (primitive calls, calls, own time, cumulative, _)
    own = [(v[1], v[2]) for k, v in stats.items() if k in keys]
    kernel = sum(t for _, t in own) / calls
    python = max(profiled - kernel, 0.0)
    return {
        "profiled_s": profiled,
        "kernel_s": kernel,
        "python_s": python,
        "python_over_kernel": python / kernel if kernel > 0 else float("inf"),
        "kernel_calls": sum(n for n, _ in own) / calls,
    }
