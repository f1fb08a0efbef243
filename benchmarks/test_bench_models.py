"""Speed of the PH-EB models (pytest-benchmark; run with --benchmark-enable to measure).

Targets of the PH-EB issue, median single call, target given as a PHSpline (the paper's case):
ph-eb inverse without loads <= 50 us (fingers) and <= 0.4 ms (cbha); load-aware ph-eb <= 3 ms;
optimal <= 30 ms; forward(model="ph-eb") <= 0.5 ms. ``evaluate=False`` is the inverse alone
(pressures); the default also predicts the shape with the rod model and measures its errors.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import softshape
from softshape.mechanics.loads import Loads

NO_G = Loads(gravity=(0.0, 0.0, 0.0))
CASES = {"fea-1": [30e3], "fea-2": [20e3, 45e3], "cbha": [120e3, 0, 30e3, 0, 90e3, 10e3]}


def _loaded(r):
    return r.loads(scenario="payload-200g") if r.scenarios else None


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.curves.CurveWarning)
        yield


@pytest.mark.parametrize("name", list(CASES))
def test_bench_inverse_ph_eb_free_pressures_only(benchmark, name):
    r = softshape.load_robot(name)
    curve = r.forward(CASES[name], loads=NO_G, model="ph-eb").curve
    res = benchmark(r.inverse, curve, loads=NO_G, evaluate=False)
    np.testing.assert_allclose(res.pressures_pa, CASES[name], rtol=1e-6, atol=1.0)


@pytest.mark.parametrize("name", list(CASES))
def test_bench_inverse_ph_eb_free_with_prediction(benchmark, name):
    r = softshape.load_robot(name)
    curve = r.forward(CASES[name], loads=NO_G, model="ph-eb").curve
    res = benchmark(r.inverse, curve, loads=NO_G)
    assert res.success


@pytest.mark.parametrize("name", list(CASES))
def test_bench_inverse_ph_eb_loaded(benchmark, name):
    r = softshape.load_robot(name)
    ld = _loaded(r)
    curve = r.forward(CASES[name], loads=ld, model="ph-eb").curve
    res = benchmark(r.inverse, curve, loads=ld)
    assert res.sme_m < 0.005 * r.length_m


@pytest.mark.parametrize("name", list(CASES))
def test_bench_inverse_optimal(benchmark, name):
    r = softshape.load_robot(name)
    ld = _loaded(r)
    curve = r.forward(CASES[name], loads=ld, model="ph-eb").curve
    res = benchmark(r.inverse, curve, loads=ld, method="optimal")
    assert res.success


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("loaded", [False, True])
def test_bench_forward_ph_eb(benchmark, name, loaded):
    r = softshape.load_robot(name)
    ld = _loaded(r) if loaded else NO_G
    shp = benchmark(r.forward, CASES[name], loads=ld, model="ph-eb")
    assert shp.success


@pytest.mark.parametrize("name", list(CASES))
def test_bench_inverse_from_points(benchmark, name):
    """From raw points: the fit_ph time comes on top."""
    r = softshape.load_robot(name)
    ld = _loaded(r)
    pts = r.forward(CASES[name], loads=ld).points(400)
    res = benchmark(r.inverse, pts, loads=ld)
    assert np.all(np.isfinite(res.pressures_pa))


def test_bench_inverse_optimal_redundant_chambers(benchmark):
    """CBHA with 200 g asked for its own-weight shape: the smallest-pressure step does work."""
    r = softshape.load_robot("cbha")
    pts = r.forward([100e3, 0, 50e3, 0, 80e3, 0]).points(400)
    res = benchmark(r.inverse, pts, loads=_loaded(r), method="optimal")
    assert res.success and np.max(res.pressures_pa) < 0.75 * 150e3
