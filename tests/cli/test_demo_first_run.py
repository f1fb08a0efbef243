"""The first ``softshape demo`` on a cold cache compiles its kernels in two processes."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from softshape._jit_notice import NOTICE
from softshape.cli import cmd_demo
from softshape.models._precompile import DEMO_GROUPS


def test_a_cold_cache_is_compiled_side_by_side_first(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(cmd_demo, "cache_is_warm", lambda: False)
    monkeypatch.setattr(cmd_demo, "precompile", lambda groups, jobs: calls.append((groups, jobs)))
    assert cmd_demo._compile_first(jobs=2)
    assert calls == [(DEMO_GROUPS, 2)]
    assert "compiling numerical kernels in 2 processes, first run only" in capsys.readouterr().err


def test_a_warm_cache_or_one_core_compiles_nothing_ahead(monkeypatch, capsys):
    def never(*args, **kwargs):
        raise AssertionError("precompile called")

    monkeypatch.setattr(cmd_demo, "precompile", never)
    monkeypatch.setattr(cmd_demo, "cache_is_warm", lambda: True)
    assert not cmd_demo._compile_first(jobs=2)
    monkeypatch.setattr(cmd_demo, "cache_is_warm", lambda: False)
    assert not cmd_demo._compile_first(jobs=1)
    assert capsys.readouterr().err == ""


def _demo(env: dict, cwd) -> subprocess.CompletedProcess:
    """``softshape demo --no-plots`` in a new process (its output captured)."""
    return subprocess.run(
        [sys.executable, "-m", "softshape", "demo", "--no-plots"],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=1200,
    )


@pytest.mark.slow  # compiles the demo's kernels into an empty cache: one to two minutes
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: the demo compiles in-process")
def test_the_demo_groups_hold_every_kernel_the_demo_calls(tmp_path):
    """In an empty cache the demo compiles in two processes first, then nothing more itself:
    its own compile notice (printed at the first compilation in its process) never shows."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    run = _demo(env, tmp_path)
    assert run.returncode == 0, run.stderr
    assert "compiling numerical kernels in 2 processes" in run.stderr
    assert NOTICE not in run.stderr, "the demo compiled kernels its groups do not cover"
    # and the next demo finds the cache warm: no group processes, no notice of either kind
    again = _demo(env, tmp_path)
    assert again.returncode == 0, again.stderr
    assert "compiling numerical kernels" not in again.stderr
