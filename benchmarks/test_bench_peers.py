"""Peers of the rod solver on the SoRoSim reference cases: scipy's solve_bvp and PyElastica.

- ``test_bench_bvp_reference``: median time of one :func:`solve_statics_bvp` solve (the
  reference of the "ratio to ``scipy.integrate.solve_bvp``") on 10 SoRoSim cases.
- ``test_ratio_solve_statics_vs_bvp``: softshape's :func:`solve_statics` and
  :func:`solve_statics_bvp` on the same 10 cases, each at the loosest setting that puts every
  station within 1e-6 L of a very fine solve; prints the median times and their ratio (run
  with ``-s`` to see it) and guards the ratio (>= 20; both timed in this run).
- ``test_bench_pyelastica``: PyElastica (optional ``peers`` extra,
  :mod:`softshape.validation._peers`) settling one TPU case with 50 elements; slow (seconds),
  so it runs only with ``SOFTSHAPE_PEERS=1``.

``pytest benchmarks/test_bench_peers.py --benchmark-enable --benchmark-only -s``
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from softshape.io.sorosim import SOROSIM_RODS, load_sorosim_statics, sorosim_loads, sorosim_rod_spec
from softshape.mechanics import solve_statics
from softshape.mechanics.bvp_reference import solve_statics_bvp
from softshape.validation._peers import run_pyelastica_sorosim

# The 10 cases: the first five shapes of each published file.
CASES = [(name, i) for name in ("TPURod", "SpringSteelRod") for i in range(5)]
BVP_TOL = 1e-5  # within 1e-7 L of a tol = 1e-10 solve on these cases
ACCURACY = 1e-6  # matched accuracy, fraction of L


def _problems():
    out = []
    for name, i in CASES:
        rod = SOROSIM_RODS[name]
        case = load_sorosim_statics(rod.path)[i]
        out.append((rod, sorosim_rod_spec(rod), sorosim_loads(case), case))
    return out


@pytest.fixture(scope="module")
def problems():
    return _problems()


def _median_time(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


@pytest.mark.parametrize("k", range(len(CASES)), ids=[f"{n}-{i}" for n, i in CASES])
def test_bench_bvp_reference(benchmark, problems, k: int) -> None:
    rod, spec, loads, case = problems[k]
    sol = benchmark(solve_statics_bvp, spec, [], loads, tol=BVP_TOL)
    assert sol.success, sol.message
    # The published shape, for the record (0.1 % L, as in the tests).
    assert np.abs(sol.at(case.s_m) - case.positions_m).max() < 1e-3 * rod.length_m


@pytest.mark.slow  # a measurement run of several seconds: .ci/run runs it
def test_ratio_solve_statics_vs_bvp(problems) -> None:
    rows = []
    for rod, spec, loads, _case in problems:
        length = rod.length_m
        s = np.linspace(0.0, length, 41)
        fine = solve_statics_bvp(spec, [], loads, tol=1e-10)
        assert fine.success, fine.message
        ref = fine.at(s)

        def err(sol, ref=ref, s=s, length=length):
            return np.abs(sol.at(s) - ref).max() / length

        # Loosest setting of each solver that meets the accuracy (same rule for both).
        for tol in (1e-4, 3e-5, 1e-5, 3e-6, 1e-6):
            if err(solve_statics_bvp(spec, [], loads, tol=tol)) <= ACCURACY:
                break
        else:
            pytest.fail("solve_statics_bvp did not reach 1e-6 L")
        solve_statics(spec, [], loads, tol_m=1e-6 * length)  # numba compilation, once
        for tol_m in (1e-6, 3e-7, 1e-7, 3e-8, 1e-8):
            main = solve_statics(spec, [], loads, tol_m=tol_m * length)
            if main.success and err(main) <= ACCURACY:
                break
        else:
            pytest.fail("solve_statics did not reach 1e-6 L")
        t_bvp = _median_time(
            lambda spec=spec, loads=loads, tol=tol: solve_statics_bvp(spec, [], loads, tol=tol)
        )
        t_main = _median_time(
            lambda spec=spec, loads=loads, t=tol_m * length: solve_statics(
                spec, [], loads, tol_m=t
            ),
            repeats=20,
        )
        rows.append((rod.name, tol, tol_m, t_bvp, t_main))
    print("\nrod              bvp tol   main tol_m/L   solve_bvp [ms]   solve_statics [ms]   ratio")
    for name, tol, tol_m, tb, tm in rows:
        print(
            f"{name:15s} {tol:8.0e} {tol_m:12.0e} {tb * 1e3:14.2f} {tm * 1e3:18.3f} {tb / tm:9.1f}"
        )
    tb = np.median([r[3] for r in rows])
    tm = np.median([r[4] for r in rows])
    print(
        f"median over the 10 cases: solve_bvp {tb * 1e3:.2f} ms, solve_statics "
        f"{tm * 1e3:.3f} ms, ratio {tb / tm:.1f}"
    )
    # regression guard on a ratio of two timings of this run (never on absolute times)
    assert tb / tm >= 20.0


@pytest.mark.skipif(os.environ.get("SOFTSHAPE_PEERS") != "1", reason="slow: SOFTSHAPE_PEERS=1")
def test_bench_pyelastica(benchmark) -> None:
    pytest.importorskip("elastica")
    result = benchmark.pedantic(
        run_pyelastica_sorosim,
        args=(0,),
        kwargs={"final_time_s": 1.0},
        rounds=1,
        iterations=1,
    )
    benchmark.extra_info["error_pct_length"] = result.error_pct_length
    benchmark.extra_info["wall_time_s"] = result.wall_time_s
    print(
        f"\nPyElastica, TPU case 1, 50 elements, {result.final_time_s:.2f} s simulated in "
        f"{result.n_steps} steps: {result.wall_time_s:.2f} s wall, station error "
        f"{result.error_pct_length:.2f} % L, max node speed {result.max_speed_m_s:.1e} m/s"
    )
    assert np.isfinite(result.error_pct_length)
