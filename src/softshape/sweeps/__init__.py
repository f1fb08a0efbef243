"""Sweeps and datasets at scale: forward models over grids or random designs of pressures.

A sweep evaluates one or more models (``"rod"``, ``"ph-eb"``) over a grid or a seeded random
design of chamber pressures and tip payloads and writes one row per sample to an Apache Parquet
file (inputs, tip pose, shape points, the model curve's control points, model-vs-rod errors,
success flags, solve times). It runs in-process, on a local process pool or on a Dask
distributed cluster, with the same results whichever runs it, streams finished chunks to disk
(Ctrl-C keeps them) and resumes. See ``docs/sweeps.md``.

Needs the ``sweep`` extra (``pip install 'softshape[sweep]'``: pyarrow, and dask[distributed]
for clusters); importing this package is cheap and does not import them.

>>> from softshape.sweeps import grid_spec, run_sweep          # doctest: +SKIP
>>> spec = grid_spec("fea-2", "p1=0:55kPa:8,p2=0:55kPa:8", models="rod,ph-eb")
>>> result = run_sweep(spec, out="sweep.parquet", workers=2)
"""

from __future__ import annotations

from typing import Any

from .._lazy import lazy_exports
from .._validation import optional_import

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_N_POINTS",
    "KNOWN_MODELS",
    "BatchEvaluator",
    "ForwardEvaluator",
    "GridAxis",
    "MissingExtraError",
    "PressureRange",
    "SampleChunk",
    "SweepBackendError",
    "SweepData",
    "SweepInterrupted",
    "SweepReport",
    "SweepResult",
    "SweepSpec",
    "SweepSpecError",
    "SweepStatus",
    "SweepStoreError",
    "evaluate_chunk",
    "grid_spec",
    "output_schema",
    "parse_cli_options",
    "parse_grid",
    "random_spec",
    "read_sweep",
    "run_sweep",
    "sweep_report",
    "sweep_schema",
]

_LAZY = {
    "DEFAULT_CHUNK_SIZE": "spec",
    "DEFAULT_N_POINTS": "spec",
    "KNOWN_MODELS": "spec",
    "GridAxis": "spec",
    "PressureRange": "spec",
    "SampleChunk": "spec",
    "SweepSpec": "spec",
    "SweepSpecError": "spec",
    "grid_spec": "spec",
    "parse_cli_options": "spec",
    "parse_grid": "spec",
    "random_spec": "spec",
    "ForwardEvaluator": "evaluate",
    "evaluate_chunk": "evaluate",
    "output_schema": "evaluate",
    "sweep_schema": "evaluate",
    "SweepBackendError": "backends",
    "SweepData": "store",
    "SweepStoreError": "store",
    "read_sweep": "store",
    "SweepInterrupted": "run",
    "SweepResult": "run",
    "SweepStatus": "run",
    "BatchEvaluator": "batch",
    "run_sweep": "run",
    "SweepReport": "report",
    "sweep_report": "report",
}

#: The optional packages of the ``sweep`` extra: import name -> pip requirement.
EXTRA_PACKAGES = {
    "pyarrow": "pyarrow>=16",
    "dask": "dask[distributed]>=2024.1",
    "distributed": "dask[distributed]>=2024.1",
}


class MissingExtraError(ImportError):
    """An optional dependency of the ``sweep`` extra is not installed."""


def _require(module: str) -> Any:
    """Import ``module`` or raise :class:`MissingExtraError` naming the ``sweep`` extra."""
    top = module.split(".")[0]
    try:
        return optional_import(
            module, extra="sweep", package=EXTRA_PACKAGES.get(top, top), purpose="sweeps"
        )
    except ImportError as exc:
        raise MissingExtraError(str(exc)) from None


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
