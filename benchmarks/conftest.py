"""Benchmark set-up: ``tests/`` on ``sys.path`` so that benchmarks share ``_support.<module>``."""

from __future__ import annotations

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parents[1] / "tests")
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)

from _support.parallel import pytest_cmdline_main, pytest_configure  # noqa: E402, F401
