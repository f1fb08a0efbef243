"""Python overhead against kernel time, measured in one run with cProfile (ratios, not times).

A call's compiled-kernel time and the Python around it come from the same profiled calls
(:func:`softshape.validation._overhead.kernel_split`), so the ratio does not depend on the
machine's speed or load the way absolute times do (less so under heavy load, where the
profiler's own cost grows). These are regression guards: the Python around a warm rod solve and
a rod-model forward must stay within a few times the kernel time (measured under the profiler:
2.0 and 2.4 at load average 5, up to 3.1 at load 7; about 1 without the profiler; before this
guard, 3.5 for the solve and about 7 for the forward). The PH-EB inverse from a spline target
(pressures only) is one kernel call of a few microseconds, so the profiler's own cost of about
1 us per Python or C call dominates its profiled Python share (12 to 25); without the profiler
(``python_unprofiled_over_kernel``: the unprofiled median less the kernel time) it was 3 to 4
with the spline copied into three arrays and the whole result built, about 2 since the spline
goes into one work array and the result's derived fields are built on first access; the numpy
step it replaced measured 120 to 310 under the profiler, 40 to 130 without.
The numbers are in ``softshape bench`` (``docs/speed.md``).

``pytest benchmarks/test_bench_overhead.py -s`` prints them.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from softshape import CurveWarning, load_robot
from softshape.mechanics import Loads, solve_statics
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


@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_ph_eb_inverse_python_within_a_few_kernel_times(name):
    robot = load_robot(name)
    no = Loads(gravity=(0.0, 0.0, 0.0))
    rng = np.random.default_rng(104)
    lo, hi = robot.pressure_bounds_pa.T
    targets = [robot.forward(rng.uniform(lo, hi), loads=no, model="ph-eb").curve for _ in range(5)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        r = kernel_split(
            lambda t: robot.inverse(t, loads=no, evaluate=False),
            [(t,) for t in targets],
            calls=300,
        )
    print(f"\ninverse ph-eb {name}, PHSpline target, pressures only: {r}")
    assert r["kernel_calls"] == 1.0  # the whole step in one compiled call
    assert r["python_unprofiled_over_kernel"] <= 5.0
    assert r["python_over_kernel"] <= 60.0
