"""The ahead-of-first-use compilation that the test run starts with on a cold cache."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from softshape.models._precompile import (
    DEFAULT_GROUPS,
    DEMO_GROUPS,
    GROUPS,
    cache_is_warm,
    precompile,
)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"groups = \['rods'\]"):
        precompile(["rods"])
    with pytest.raises(ValueError, match="jobs = 0"):
        precompile(jobs=0)


@pytest.mark.slow  # compiles the curve kernels into an empty cache: about a minute
def test_an_empty_cache_is_cold_and_a_group_run_warms_it(tmp_path):
    """In a fresh cache folder: cold; after the curves group ran there, its kernels load."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    probe = [
        sys.executable,
        "-c",
        "from softshape.curves._ph_kernels import _nb_g1; "
        "print(len(_nb_g1._cache._cache_file._load_index()))",
    ]
    cold = subprocess.run(
        [
            sys.executable,
            "-c",
            "from softshape.models._precompile import cache_is_warm; print(cache_is_warm())",
        ],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert cold.stdout.strip() == "False"
    assert subprocess.run(probe, env=env, capture_output=True, text=True).stdout.strip() == "0"
    # the curves group in its own process, as precompile runs it
    run = subprocess.run(
        [sys.executable, "-m", "softshape.models._precompile", "--group", "curves"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    assert int(subprocess.run(probe, env=env, capture_output=True, text=True).stdout) >= 1


def test_groups_and_the_warm_check():
    assert set(GROUPS) == {"curves", "curves-only", "models"}
    assert set(DEFAULT_GROUPS) <= set(GROUPS) and set(DEMO_GROUPS) <= set(GROUPS)
    assert isinstance(cache_is_warm(), bool)
