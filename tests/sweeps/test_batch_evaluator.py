"""The batched evaluator agrees with the per-sample one (the real models)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import softshape

pytest.importorskip("pyarrow")

from softshape.sweeps import grid_spec
from softshape.sweeps.batch import BatchEvaluator
from softshape.sweeps.evaluate import ForwardEvaluator, evaluate_chunk


@pytest.mark.parametrize(
    ("name", "grid"),
    [("fea-2", "p1=0:55kPa:3,p2=0:55kPa:3"), ("cbha", "p1=0:150kPa:3,p5=0:150kPa:2")],
)
@pytest.mark.parametrize("gravity", [False, True])
def test_batch_matches_per_sample(name, grid, gravity):
    robot = softshape.load_robot(name)
    spec = grid_spec(name, grid, payloads_kg="0,0.1", models=("rod", "ph-eb"), n_points=21)
    chunk = spec.chunk(0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.CurveWarning)
        a = evaluate_chunk(
            robot,
            chunk,
            models=("rod", "ph-eb"),
            n_points=21,
            evaluator=BatchEvaluator(gravity=gravity),
        ).to_pydict()
        b = evaluate_chunk(
            robot,
            chunk,
            models=("rod", "ph-eb"),
            n_points=21,
            evaluator=ForwardEvaluator(gravity=gravity),
        ).to_pydict()
    L = robot.length_m
    assert all(a["rod_success"]) and all(a["ph_eb_success"])
    for m in ("rod", "ph_eb"):
        pa_, pb_ = np.array(a[f"{m}_points_m"]), np.array(b[f"{m}_points_m"])
        np.testing.assert_allclose(pa_, pb_, atol=1e-6 * L)
        for q in ("qw", "qx", "qy", "qz"):
            np.testing.assert_allclose(a[f"{m}_tip_{q}"], b[f"{m}_tip_{q}"], atol=1e-6)
    np.testing.assert_allclose(
        a["ph_eb_vs_rod_mean_err_m"], b["ph_eb_vs_rod_mean_err_m"], atol=1e-6 * L
    )


def test_batch_rod_columns_equal_per_sample_solves_bit_for_bit():
    """The batched rod solves and station queries give the columns of one ``solve_statics`` per
    sample (from the solver's own start, as ``robot.forward``) recorded sample by sample."""
    from softshape.mechanics import solve_statics
    from softshape.sweeps.evaluate import ModelColumns, shape_columns

    name = "cbha"
    robot = softshape.load_robot(name)
    spec = grid_spec(name, "p1=0:150kPa:3,p5=0:150kPa:3", payloads_kg="0,0.1", n_points=21)
    chunk = spec.chunk(0)
    got = BatchEvaluator(gravity=True)(robot, chunk, models=("rod",), n_points=21).to_pydict()
    m = chunk.n_samples
    P = np.asarray(chunk.pressures_pa, dtype=np.float64).reshape(m, robot.n_chambers)
    rec = ModelColumns.empty(m, 21)
    rod = robot.rod_spec()
    g = np.asarray(robot.gravity_m_s2)
    for i in range(m):
        ld = robot.loads(payload_kg=float(chunk.payload_kg[i]), gravity=True).resolved(g)
        rec.record(i, solve_statics(rod, P[i], ld), 21, 0.0)
    want = shape_columns({"rod": rec}, models=("rod",), n_points=21).to_pydict()
    assert got.keys() == want.keys()
    for k in want:
        if "time" not in k:
            assert got[k] == want[k], k


@pytest.mark.parametrize("gravity", [False, True])
def test_batch_ph_eb_alone_equals_ph_eb_beside_the_rod(gravity):
    """Without the rod model the PH-EB columns take the section ends from the rod solver's
    nodes (no solutions built): the same columns as beside the rod model, bit for bit."""
    name = "cbha"
    robot = softshape.load_robot(name)
    spec = grid_spec(name, "p1=0:150kPa:3,p5=0:150kPa:3", payloads_kg="0,0.1", n_points=21)
    chunk = spec.chunk(0)
    ev = BatchEvaluator(gravity=gravity)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.CurveWarning)
        alone = ev(robot, chunk, models=("ph-eb",), n_points=21).to_pydict()
        both = ev(robot, chunk, models=("rod", "ph-eb"), n_points=21).to_pydict()
    keys = [k for k in alone if "time" not in k]
    assert any(k.startswith("ph_eb_points") for k in keys)
    for k in keys:
        assert alone[k] == both[k], k
    assert all(alone["ph_eb_success"])
