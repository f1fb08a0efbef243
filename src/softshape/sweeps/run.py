"""Running a sweep: chunks to a backend, results streamed to the store, a progress bar."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from .._status import SweepStatus
from .._validation import SoftshapeError
from .backends import Backend, ChunkTask, make_backend
from .evaluate import ForwardEvaluator, evaluator_id, model_prefix
from .spec import SweepSpec
from .store import SweepStore, _pq

__all__ = ["SweepInterrupted", "SweepResult", "run_sweep"]


@dataclass(frozen=True)
class SweepResult:
    """What a sweep run did (scipy-style report).

    Attributes
    ----------
    path : Path or None
        The output file (``None`` if no chunk was finished).
    n_samples, n_chunks : int
        Size of the whole sweep.
    n_chunks_done : int
        Chunks in the output file now.
    n_chunks_skipped : int
        Chunks already present when the run started (resumed).
    n_chunks_run, n_samples_run : int
        Chunks and samples evaluated by this run.
    elapsed_s : float
        Wall time of the evaluation [s] (setup and the final merge excluded).
    samples_per_s : float
        ``n_samples_run / elapsed_s``.
    backend : str
        Description of the backend.
    n_success : dict of str to int
        Successful samples per model, over the whole output file.
    complete : bool
        Every chunk is in the output file.
    interrupted : bool
        The run was stopped by Ctrl-C (finished chunks kept).
    success, status, message :
        ``success = complete``; ``status`` a :class:`~softshape._status.SweepStatus`
        (``COMPLETE``, ``INTERRUPTED``, ``INCOMPLETE``); ``message`` says why.
    """

    path: Path | None
    n_samples: int
    n_chunks: int
    n_chunks_done: int
    n_chunks_skipped: int
    n_chunks_run: int
    n_samples_run: int
    elapsed_s: float
    samples_per_s: float
    backend: str
    n_success: dict[str, int] = field(default_factory=dict)
    complete: bool = False
    interrupted: bool = False
    success: bool = False
    status: SweepStatus = SweepStatus.COMPLETE
    message: str = ""


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep; finished chunks are kept. ``result`` is the :class:`SweepResult`."""

    def __init__(self, result: SweepResult) -> None:
        super().__init__(result.message)
        self.result = result


class _RateColumn(ProgressColumn):
    """Samples per second of a progress bar."""

    def render(self, task) -> Text:
        speed = task.finished_speed or task.speed
        return Text("- samples/s" if speed is None else f"{speed:,.0f} samples/s")


def _progress(total: int, completed: int, description: str):
    prog = Progress(
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        _RateColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=False,
    )
    task_id = prog.add_task(description, total=total, completed=completed)
    return prog, task_id


def _count_success(path: Path, models: tuple[str, ...]) -> dict[str, int]:
    cols = [f"{model_prefix(m)}_success" for m in models]
    t = _pq().read_table(path, columns=cols)
    return {m: int(t.column(c).to_numpy().sum()) for m, c in zip(models, cols, strict=True)}


def run_sweep(
    spec: SweepSpec,
    *,
    out: str | Path,
    backend: str | Backend | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    evaluator: Callable[..., Any] | None = None,
    progress: bool = True,
    overwrite: bool = False,
    retries: int = 2,
    connect_timeout_s: float = 5.0,
) -> SweepResult:
    """Run (or resume) a sweep and write it to a Parquet file.

    Parameters
    ----------
    spec : SweepSpec
        The sweep (:func:`~softshape.sweeps.grid_spec`, :func:`~softshape.sweeps.random_spec`).
    out : str or path
        Output ``.parquet`` file. If it exists and holds the same sweep, finished chunks are
        skipped (resume); a different sweep is an error unless ``overwrite``.
    backend : {"in-process", "processes", "dask"} or Backend, optional
        Default: ``"dask"`` with ``scheduler``, ``"processes"`` with ``workers > 1``, else
        ``"in-process"``.
    workers : int, optional
        Local worker processes (``"processes"`` backend).
    scheduler : str or distributed.Client, optional
        Dask scheduler address, e.g. ``"tcp://host:8786"``.
    evaluator : callable, optional
        ``evaluator(robot, chunk, *, models, n_points) -> pyarrow.Table`` of output columns;
        default :class:`~softshape.sweeps.ForwardEvaluator` (``robot.forward``). Must be
        picklable for the process and Dask backends. Part of the output's identity (resuming
        with another evaluator is an error).
    progress : bool
        Show a progress bar (rich, on stderr) with samples/s and ETA.
    overwrite : bool
        Replace an existing output instead of resuming it.
    retries : int
        Dask retries of a failed task.
    connect_timeout_s : float
        Dask connection timeout [s].

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepInterrupted
        (a ``KeyboardInterrupt``) on Ctrl-C, after the finished chunks were written; its
        ``result`` attribute is the :class:`SweepResult`.
    SweepStoreError, SweepBackendError, SweepSpecError
        Bad output, unreachable scheduler, chunks that cannot be computed, bad spec.
    """
    if not isinstance(spec, SweepSpec):
        raise SoftshapeError(f"spec = {type(spec).__name__}: expected a SweepSpec")
    ev = ForwardEvaluator() if evaluator is None else evaluator
    ev_id = evaluator_id(ev)
    spec_hash = spec.spec_hash({"evaluator": ev_id})
    store = SweepStore(out, spec=spec, spec_hash=spec_hash, evaluator=ev_id)
    interrupted = False
    bk: Backend | None = None
    bk_desc = "none (nothing to do)"
    prog = None
    n_run = n_samples_run = 0
    elapsed = 0.0
    done_before: set[int] = set()
    try:
        done_before = store.open(overwrite=overwrite)
        todo = [c for c in range(spec.n_chunks) if c not in done_before]
        skipped_samples = sum(
            spec.chunk_size if c < spec.n_chunks - 1 else spec.n_samples - c * spec.chunk_size
            for c in done_before
        )
        if todo:
            bk = make_backend(
                backend,
                workers=workers,
                scheduler=scheduler,
                connect_timeout_s=connect_timeout_s,
                retries=retries,
            )
            bk_desc = bk.describe()
            if progress:
                prog, tid = _progress(
                    spec.n_samples, skipped_samples, f"sweep {spec.robot_name} [{bk_desc}]"
                )
                prog.start()
            task = ChunkTask(spec=spec, evaluator=ev)
            t0 = time.perf_counter()
            results = bk.run(task, todo)
            try:
                for cid, table in results:
                    store.write_chunk(cid, table)
                    n_run += 1
                    n_samples_run += table.num_rows
                    if prog is not None:
                        prog.advance(tid, table.num_rows)
            except KeyboardInterrupt:
                interrupted = True
            finally:
                elapsed = time.perf_counter() - t0
                results.close()
    finally:
        if prog is not None:
            prog.stop()
        try:
            if bk is not None:
                try:
                    bk.close()
                except KeyboardInterrupt:  # pragma: no cover - a second Ctrl-C
                    interrupted = True
            path = store.finalize() if store._locked else None
        finally:
            store.close()
    done = len(store.done_ids() & set(range(spec.n_chunks)))
    complete = done == spec.n_chunks
    n_success = _count_success(path, spec.models) if path is not None else {}
    rate = n_samples_run / elapsed if elapsed > 0 else 0.0
    if interrupted:
        where = f"kept in {path}" if path is not None else "kept (nothing written)"
        status, msg = (
            SweepStatus.INTERRUPTED,
            f"interrupted: {done}/{spec.n_chunks} chunks {where}; rerun the same sweep to resume",
        )
    elif complete:
        status, msg = (
            SweepStatus.COMPLETE,
            (
                f"{spec.n_samples} samples in {path} ({n_samples_run} evaluated, "
                f"{len(done_before)} chunk(s) resumed)"
            ),
        )
    else:  # pragma: no cover - a backend returned without every chunk (raises normally)
        status, msg = SweepStatus.INCOMPLETE, f"incomplete: {done}/{spec.n_chunks} chunks in {path}"
    result = SweepResult(
        path=path,
        n_samples=spec.n_samples,
        n_chunks=spec.n_chunks,
        n_chunks_done=done,
        n_chunks_skipped=len(done_before),
        n_chunks_run=n_run,
        n_samples_run=n_samples_run,
        elapsed_s=elapsed,
        samples_per_s=rate,
        backend=bk_desc,
        n_success=n_success,
        complete=complete,
        interrupted=interrupted,
        success=complete,
        status=status,
        message=msg,
    )
    if interrupted:
        raise SweepInterrupted(result)
    return result
