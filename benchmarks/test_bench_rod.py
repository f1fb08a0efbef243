"""Speed of the rod solver (targets of docs/rod.md, medians on the 2-core CI machine, 1e-6 L).

- cbha, default gravity and the 200 g tip payload, chamber 1 at 150 kPa: cold solve
  (target <= 1 ms), warm start from a nearby solution (<= 0.3 ms), with the pressure Jacobian;
- fea-2 at 30 + 30 kPa with gravity (<= 0.5 ms), cold and warm;
- one SoRoSim case of each rod (the bvp ratio is in ``test_bench_peers.py``).

Every benchmark first checks that its solve is within 1e-6 L of a very fine solve (accuracy,
not timing, is asserted). Run:

``pytest benchmarks/test_bench_rod.py --benchmark-enable --benchmark-only -q``
"""

from __future__ import annotations

import numpy as np
import pytest

import softshape
from softshape.io.sorosim import SOROSIM_RODS, load_sorosim_statics, sorosim_data_dir
from softshape.mechanics import Loads, PointLoad, RodSection, RodSpec, solve_statics

ACCURACY = 1e-6  # fraction of L


# the built-in robot files (their parameters are robots.md's, tests/robots checks it)
CBHA = softshape.load_robot("cbha").rod_spec()
CBHA_P = np.array([150e3, 0.0, 0.0, 0.0, 0.0, 0.0])
CBHA_NEAR = CBHA_P + np.array([2e3, 0.0, 1e3, 0.0, 1.5e3, 0.0])  # a control-loop step
CBHA_LOADS = Loads(gravity=(0.0, 0.0, -9.81), tip_force=(0.0, 0.0, -0.2 * 9.81))
FEA2 = softshape.load_robot("fea-2").rod_spec()
FEA2_P = np.array([30e3, 30e3])
FEA2_NEAR = FEA2_P + np.array([1e3, -1e3])
FEA2_LOADS = Loads(gravity=(0.0, -9.81, 0.0))


def _check_accuracy(spec, P, loads, sol, benchmark):
    fine = solve_statics(spec, P, loads, steps=2000, tol_m=1e-13)
    s = np.linspace(0, spec.length_m, 301)
    err = float(np.linalg.norm(sol.at(s) - fine.at(s), axis=1).max() / spec.length_m)
    benchmark.extra_info.update(
        error_over_L=err, stations=len(sol.s_m), nit=sol.nit, nfev=sol.nfev, segments=sol.segments
    )
    assert sol.success, sol.message
    assert err <= ACCURACY


def test_bench_cbha_payload_cold(benchmark):
    sol = solve_statics(CBHA, CBHA_P, CBHA_LOADS)  # compile outside the timing
    _check_accuracy(CBHA, CBHA_P, CBHA_LOADS, sol, benchmark)
    benchmark(solve_statics, CBHA, CBHA_P, CBHA_LOADS)


def test_bench_cbha_payload_warm(benchmark):
    prev = solve_statics(CBHA, CBHA_P, CBHA_LOADS)
    sol = solve_statics(CBHA, CBHA_NEAR, CBHA_LOADS, initial=prev)
    _check_accuracy(CBHA, CBHA_NEAR, CBHA_LOADS, sol, benchmark)
    benchmark(solve_statics, CBHA, CBHA_NEAR, CBHA_LOADS, initial=prev)


def test_bench_cbha_payload_warm_from_jacobian(benchmark):
    """Warm start from a solve with ``jacobian=True`` (first-order predictor of m(0))."""
    prev = solve_statics(CBHA, CBHA_P, CBHA_LOADS, jacobian=True)
    sol = solve_statics(CBHA, CBHA_NEAR, CBHA_LOADS, initial=prev)
    _check_accuracy(CBHA, CBHA_NEAR, CBHA_LOADS, sol, benchmark)
    benchmark(solve_statics, CBHA, CBHA_NEAR, CBHA_LOADS, initial=prev)


def test_bench_cbha_payload_cold_with_jacobian(benchmark):
    sol = solve_statics(CBHA, CBHA_P, CBHA_LOADS, jacobian=True)
    _check_accuracy(CBHA, CBHA_P, CBHA_LOADS, sol, benchmark)
    benchmark(solve_statics, CBHA, CBHA_P, CBHA_LOADS, jacobian=True)


def test_bench_cbha_payload_warm_with_jacobian(benchmark):
    """The inverse models' inner call: warm start and Jacobian together."""
    prev = solve_statics(CBHA, CBHA_P, CBHA_LOADS, jacobian=True)
    sol = solve_statics(CBHA, CBHA_NEAR, CBHA_LOADS, initial=prev, jacobian=True)
    _check_accuracy(CBHA, CBHA_NEAR, CBHA_LOADS, sol, benchmark)
    benchmark(solve_statics, CBHA, CBHA_NEAR, CBHA_LOADS, initial=prev, jacobian=True)


def test_bench_fea2_cold(benchmark):
    sol = solve_statics(FEA2, FEA2_P, FEA2_LOADS)
    _check_accuracy(FEA2, FEA2_P, FEA2_LOADS, sol, benchmark)
    benchmark(solve_statics, FEA2, FEA2_P, FEA2_LOADS)


def test_bench_fea2_warm(benchmark):
    prev = solve_statics(FEA2, FEA2_P, FEA2_LOADS)
    sol = solve_statics(FEA2, FEA2_NEAR, FEA2_LOADS, initial=prev)
    _check_accuracy(FEA2, FEA2_NEAR, FEA2_LOADS, sol, benchmark)
    benchmark(solve_statics, FEA2, FEA2_NEAR, FEA2_LOADS, initial=prev)


@pytest.mark.parametrize("rod_name", ["TPURod", "SpringSteelRod"])
def test_bench_sorosim_case(benchmark, rod_name):
    rod = SOROSIM_RODS[rod_name]
    case = load_sorosim_statics(sorosim_data_dir() / rod.file)[0]
    sec = RodSection.solid_circle(
        length_m=rod.length_m,
        radius_m=rod.radius_m,
        youngs_modulus_pa=rod.youngs_modulus_pa,
        poisson_ratio=rod.poisson_ratio,
        density_kg_m3=rod.density_kg_m3,
    )
    spec = RodSpec(
        sections=[sec], base_rotation=np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    )
    loads = Loads(
        gravity=case.gravity_m_s2,
        tip_force=case.tip_force_n,
        tip_moment=case.tip_moment_nm,
        point_loads=[
            PointLoad(rod.length_m / 2, force=case.mid_force_n, moment=case.mid_moment_nm)
        ],
    )
    sol = solve_statics(spec, [], loads)
    _check_accuracy(spec, [], loads, sol, benchmark)
    benchmark(solve_statics, spec, [], loads)
