"""Throughput of the sweep machinery (samples/s), without the real models.

Two stand-in models, for cbha with models ``rod,ph-eb`` (two model calls per sample), 21 shape
points, chunks of 512 samples, a random design:

- ``null``: a forward function returning a precomputed shape: the pure overhead of the sweep
  (sample generation, recording the columns, model-vs-rod errors, Parquet writes with fsync,
  the final merge, and for the pool the worker start-up and result transfer);
- ``toy``: ``constant_curvature_forward`` of the test support (``tests/_support/sweep_toy.py``),
  a closed-form arc (a few microseconds of numpy per call).

Backends: in-process and a pool of 2 local worker processes. ``extra_info`` holds the samples/s
of the whole ``run_sweep`` call (``samples_per_s_total``) and of its evaluation loop
(``samples_per_s``, as reported in ``SweepResult``). The real-model figures (rod, ph-eb) are
added where ``robot.forward`` exists.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pyarrow", reason="pyarrow (extra 'sweep') not installed")

from _support.sweep_toy import constant_curvature_forward
from softshape.sweeps import ForwardEvaluator, random_spec, run_sweep

N_POINTS = 21


class _ConstShape:
    success = True
    nit = 0
    message = ""
    curve = None
    tip_rotation = np.eye(3)

    def __init__(self) -> None:
        s = np.linspace(0.0, 0.3, N_POINTS)
        self._pts = np.stack([0 * s, 0 * s, s], -1)
        self.tip_position = self._pts[-1].copy()

    def points(self, n: int) -> np.ndarray:
        return self._pts


_CONST = _ConstShape()


def null_forward(robot, pressures_pa, *, loads, model):
    """A forward 'model' that costs nothing: the sweep's own overhead."""
    return _CONST


EVALUATORS = {
    "null": ForwardEvaluator(forward=null_forward),
    "toy": ForwardEvaluator(forward=constant_curvature_forward),
}


@pytest.mark.parametrize(
    "workers",
    # the process pool's start-up costs seconds: the 2-worker runs go with the slow tests
    [1, pytest.param(2, marks=pytest.mark.slow)],
    ids=["in-process", "2-workers"],
)
@pytest.mark.parametrize("model", ["null", "toy"])
def test_bench_sweep_throughput(benchmark, tmp_path, model, workers):
    n = 4096 * workers
    spec = random_spec("cbha", n, seed=0, models="rod,ph-eb", n_points=N_POINTS, chunk_size=512)
    ev = EVALUATORS[model]
    results = []

    def run():
        results.append(
            run_sweep(
                spec,
                out=tmp_path / "bench.parquet",
                evaluator=ev,
                workers=workers,
                progress=False,
                overwrite=True,
            )
        )

    benchmark.pedantic(run, rounds=3, iterations=1, warmup_rounds=0)
    r = results[-1]
    assert r.complete and r.n_samples_run == spec.n_samples
    total = benchmark.stats.stats.mean if benchmark.stats is not None else None
    benchmark.extra_info.update(
        {
            "samples": spec.n_samples,
            "samples_per_s": r.samples_per_s,
            "samples_per_s_total": spec.n_samples / total if total else None,
            "backend": r.backend,
        }
    )


# ----------------------------------------------------------------------------------------------
# the real models, batched (softshape sweep's evaluator): cbha, 512 random samples
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("models", [("rod",), ("ph-eb",)])
@pytest.mark.parametrize("gravity", [False, True])
def test_bench_batch_evaluator_cbha(benchmark, models, gravity):
    pytest.importorskip("pyarrow")
    import warnings

    import softshape
    from softshape.sweeps import random_spec
    from softshape.sweeps.batch import BatchEvaluator
    from softshape.sweeps.evaluate import evaluate_chunk

    robot = softshape.load_robot("cbha")
    spec = random_spec("cbha", 512, seed=1, models=models, n_points=21, chunk_size=512)
    chunk = spec.chunk(0)
    ev = BatchEvaluator(gravity=gravity)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.CurveWarning)
        table = benchmark(evaluate_chunk, robot, chunk, models=models, n_points=21, evaluator=ev)
    assert table.num_rows == 512
    if benchmark.stats is not None:
        benchmark.extra_info["samples_per_s"] = 512 / benchmark.stats.stats.min


def test_bench_batch_evaluator_cbha_distinct_chunks(benchmark):
    """The loaded PH-EB evaluator on four different chunks a round (a sweep's mix of grids and
    angle searches, which the repeated chunk above flatters: ``docs/speed.md``);
    ``samples_per_s`` of the fastest round."""
    pytest.importorskip("pyarrow")
    import warnings

    import softshape
    from softshape.sweeps import random_spec
    from softshape.sweeps.batch import BatchEvaluator
    from softshape.sweeps.evaluate import evaluate_chunk

    robot = softshape.load_robot("cbha")
    models = ("ph-eb",)
    spec = random_spec("cbha", 2048, seed=3, models=models, n_points=21, chunk_size=512)
    chunks = [spec.chunk(k) for k in range(spec.n_chunks)]
    ev = BatchEvaluator(gravity=True)

    def run():
        return [evaluate_chunk(robot, c, models=models, n_points=21, evaluator=ev) for c in chunks]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.CurveWarning)
        tables = benchmark(run)
    assert [t.num_rows for t in tables] == [512] * 4
    assert all(all(t.column("ph_eb_success").to_pylist()) for t in tables)
    if benchmark.stats is not None:
        benchmark.extra_info["samples_per_s"] = spec.n_samples / benchmark.stats.stats.min
