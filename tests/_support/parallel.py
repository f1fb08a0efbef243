"""The test run's two worker processes (pytest-xdist) and their compiled kernels.

``pytest`` runs on two workers (``-n 2`` in pyproject's addopts). Two fresh workers would
compile the same numba kernels at the same time, so on a cold cache the main process first
compiles them once, in two processes side by side (``softshape.models._precompile``); the
workers then load them from the cache. Benchmarks measure in one process: with
``--benchmark-enable`` (or ``--benchmark-only``) the run uses no workers.

Both ``tests/conftest.py`` and ``benchmarks/conftest.py`` import these hooks; they act once.
"""

from __future__ import annotations

import sys
import time

import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config: pytest.Config) -> None:
    opt = config.option
    if getattr(opt, "_softshape_parallel", False):
        return
    opt._softshape_parallel = True
    benchmarking = getattr(opt, "benchmark_only", False) or (
        getattr(opt, "benchmark_enable", False) and not getattr(opt, "benchmark_disable", False)
    )
    if benchmarking and getattr(opt, "numprocesses", None):
        opt.numprocesses = 0  # pytest-benchmark measures nothing under xdist


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput") or getattr(config, "_softshape_precompiled", False):
        return  # a worker, or done already
    config._softshape_precompiled = True
    n = getattr(config.option, "numprocesses", None)
    if not isinstance(n, int) or n < 2 or config.option.collectonly:
        return
    from softshape.models._precompile import cache_is_warm, precompile

    if cache_is_warm():
        return
    print(
        f"softshape: compiling the numerical kernels in {n} processes before the workers start "
        "(first run only)",
        file=sys.stderr,
        flush=True,
    )
    t0 = time.perf_counter()
    rep = precompile(jobs=n)
    status = (
        "done" if rep.success else f"exit codes {rep.returncodes} (the workers compile the rest)"
    )
    print(
        f"softshape: kernels compiled in {time.perf_counter() - t0:.0f} s, {status}",
        file=sys.stderr,
    )
