"""Shared test set-up: ``tests/`` on ``sys.path`` so that tests import ``_support.<module>``."""

from __future__ import annotations

import os
import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)

import pytest  # noqa: E402

from _support.parallel import pytest_cmdline_main, pytest_configure  # noqa: E402, F401
from softshape import load_robot  # noqa: E402


# the built-in robots, shared by every test (robots are immutable)
@pytest.fixture(scope="session")
def fea1():
    return load_robot("fea-1")


@pytest.fixture(scope="session")
def fea2():
    return load_robot("fea-2")


@pytest.fixture(scope="session")
def cbha():
    return load_robot("cbha")


# the reference firmware compiled with the system C compiler (once per session)
@pytest.fixture(scope="session")
def firmware_program(tmp_path_factory):
    from _support.firmware import build, compiler

    if compiler() is None:
        if os.environ.get("CI"):  # CI has one: its absence is a failure there
            pytest.fail("no C compiler (cc, gcc or clang) to build the reference firmware")
        pytest.skip("no C compiler (cc, gcc or clang) to build the reference firmware")
    return build(tmp_path_factory.mktemp("firmware"))
