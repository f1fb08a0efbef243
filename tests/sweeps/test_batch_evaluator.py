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
