"""Python overhead against kernel time, measured in one run with cProfile (ratios, not times).

A call's compiled-kernel time and the Python around it come from the same profiled calls
(:func:`softshape.validation._overhead.kernel_split`), so the ratio does not depend on the
machine's speed or load the way absolute times do (less so under heavy load, where the
profiler's own cost grows). These are regression guards: the Python around a warm rod solve and
a rod-model forward must stay within a few times the kernel time (measured under the profiler:
2.0 and 2.4 at load average 5, up to 3.1 at load 7; about 1 without the profiler; before this
guard, 3.5 for the solve and about 7 for the forward).
The numbers are in ``softshape bench`` (``docs/speed.md``).

``pytest benchmarks/test_bench_overhead.py -s`` prints them.
"""

from __future__ import annotations

import numpy as np
import pytest

from softshape import load_robot
from softshape.mechanics import solve_statics
from softshape.validation._overhead import kernel_split


@pytest.fixture(scope="module")
def cbha_payload():
    cbha = load_robot("cbha")
    loads = cbha.loads(scenario="payload-200g")
    return cbha, loads, np.array([150e3, 0, 0, 0, 0, 0])


def test_rod_solve_python_within_a_few_kernel_times(cbha_payload):
    robot, loads, P = cbha_payload
    spec, ld = robot.rod_spec(), loads.resolved(np.asarray(robot.gravity_m_s2))
    r = kernel_split(lambda: solve_statics(spec, P, ld), calls=100)
    print(f"\nsolve_statics cbha + 200 g: {r}")
    assert r["kernel_s"] > 0 and r["kernel_calls"] >= 4  # unloaded shape + >= 3 shootings
    assert r["python_over_kernel"] <= 4.5


def test_rod_forward_python_within_a_few_kernel_times(cbha_payload):
    robot, loads, P = cbha_payload
    r = kernel_split(lambda: robot.forward(P, loads=loads), calls=100)
    print(f"\nforward rod cbha + 200 g: {r}")
    assert r["python_over_kernel"] <= 5.0
