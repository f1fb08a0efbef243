"""Execution backends of a sweep: in-process, a local process pool, a Dask cluster.

Every backend runs the same :class:`ChunkTask` (a picklable top-level object holding the spec
and the evaluator) on chunk ids and yields ``(chunk_id, table)`` pairs as chunks finish, in any
order. A chunk's samples are rebuilt from the spec where it runs and its table depends only on
the spec, the evaluator and the chunk id, so every backend writes the same bits (timing columns
aside).

- :class:`InProcessBackend`: in the calling process, chunk after chunk (the default).
- :class:`ProcessPoolBackend`: ``workers`` processes of this machine
  (``concurrent.futures.ProcessPoolExecutor``, *spawn* start method; workers ignore SIGINT so
  that Ctrl-C is handled once, by the caller).
- :class:`DaskBackend`: a ``dask.distributed`` cluster at ``scheduler`` (``"tcp://host:8786"``)
  or an existing ``distributed.Client``: one task per chunk, results streamed with
  ``as_completed``. A task whose worker dies is rerun by the scheduler (and ``retries`` times on
  an exception); at the end the backend checks that every chunk came back and resubmits the
  missing ones (``resubmits`` rounds) before giving up with an error naming them.
"""

from __future__ import annotations

import multiprocessing
import os
import secrets
import signal
import socket
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._validation import SoftshapeError, as_int
from . import _require
from .evaluate import evaluate_chunk
from .spec import SweepSpec

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

__all__ = [
    "Backend",
    "ChunkTask",
    "DaskBackend",
    "InProcessBackend",
    "ProcessPoolBackend",
    "SweepBackendError",
    "make_backend",
    "run_chunk_task",
]


class SweepBackendError(SoftshapeError):
    """A backend cannot start (e.g. unreachable scheduler) or lost chunks it cannot redo."""


@dataclass(frozen=True, eq=False)
class ChunkTask:
    """What every worker runs: the spec and the evaluator (picklable)."""

    spec: SweepSpec
    evaluator: Callable[..., Any] | None = None

    def __call__(self, chunk_id: int) -> pa.Table:
        spec = self.spec
        return evaluate_chunk(
            spec.robot(),
            spec.chunk(chunk_id),
            models=spec.models,
            n_points=spec.n_points,
            evaluator=self.evaluator,
        )


def run_chunk_task(task: ChunkTask, chunk_id: int) -> tuple[int, pa.Table]:
    """Top-level entry point of workers (spawn- and Dask-safe)."""
    return chunk_id, task(chunk_id)


def _ignore_sigint() -> None:  # pragma: no cover - runs in pool workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Backend:
    """Base class: ``run(task, chunk_ids)`` yields ``(chunk_id, table)`` as chunks finish."""

    name = "backend"

    def run(self, task: ChunkTask, chunk_ids: Sequence[int]) -> Iterator[tuple[int, pa.Table]]:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name

    def close(self) -> None:
        """Release workers or connections (idempotent)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InProcessBackend(Backend):
    """Evaluate chunk after chunk in the calling process."""

    name = "in-process"

    def run(self, task: ChunkTask, chunk_ids: Sequence[int]) -> Iterator[tuple[int, pa.Table]]:
        for cid in chunk_ids:
            yield run_chunk_task(task, int(cid))


class ProcessPoolBackend(Backend):
    """A pool of ``workers`` local processes (spawn start method).

    Parameters
    ----------
    workers : int
        Number of processes (>= 1).
    max_in_flight : int, optional
        Chunks submitted ahead of the results (default ``2 * workers``).
    """

    name = "process pool"

    def __init__(self, workers: int, *, max_in_flight: int | None = None) -> None:
        self.workers = as_int(workers, "workers", minimum=1, error=SweepBackendError)
        self.max_in_flight = max_in_flight or 2 * workers
        self._executor = None

    def describe(self) -> str:
        return f"process pool ({self.workers} workers)"

    def _pool(self):
        if self._executor is None:
            self._executor = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_ignore_sigint,
            )
        return self._executor

    def run(self, task: ChunkTask, chunk_ids: Sequence[int]) -> Iterator[tuple[int, pa.Table]]:
        pool = self._pool()
        todo = list(chunk_ids)[::-1]
        pending: set = set()
        try:
            while todo or pending:
                while todo and len(pending) < self.max_in_flight:
                    pending.add(pool.submit(run_chunk_task, task, int(todo.pop())))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        res = fut.result()
                    except BrokenProcessPool as exc:
                        raise SweepBackendError(
                            f"a worker process of the pool died ({exc}); finished chunks are "
                            "kept, rerun to resume. (A script that starts a process-pool sweep "
                            "needs an `if __name__ == '__main__':` guard: workers are spawned "
                            "and import the main module.)"
                        ) from None
                    yield res
        finally:
            for fut in pending:
                fut.cancel()

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


def _connect(scheduler: Any, timeout_s: float):
    _require("dask")
    distributed = _require("distributed")
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise SweepBackendError(
            f"scheduler = {scheduler!r}: expected a Dask scheduler address such as "
            "'tcp://127.0.0.1:8786' or a distributed.Client"
        )
    address = scheduler.strip()
    try:
        from distributed.comm.addressing import parse_address, parse_host_port

        scheme, loc = parse_address(address)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as exc:
        raise SweepBackendError(
            f"scheduler = {address!r}: not a Dask scheduler address ({exc}); expected e.g. "
            "'tcp://127.0.0.1:8786'"
        ) from None
    hint = (
        f"start one with 'dask scheduler' and workers with 'dask worker {address}', or "
        "check the address"
    )
    if host is not None:
        # a plain TCP probe first: a clear, quick answer without a half-started Client
        try:
            socket.create_connection((host, int(port)), timeout=timeout_s).close()
        except OSError as exc:
            raise SweepBackendError(
                f"cannot reach the Dask scheduler at {address!r} within {timeout_s:g} s "
                f"({exc}); {hint}"
            ) from None
    try:
        client = distributed.Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepBackendError(
            f"cannot connect to the Dask scheduler at {address!r} within {timeout_s:g} s "
            f"({exc}); {hint}"
        ) from None
    return client, True


class DaskBackend(Backend):
    """A Dask distributed cluster: one task per chunk.

    Parameters
    ----------
    scheduler : str or distributed.Client
        Scheduler address (``"tcp://host:8786"``) or a connected client (not closed here).
    connect_timeout_s : float
        Give up connecting after this long [s] (an unreachable scheduler is an error).
    retries : int
        Dask reruns of a task that raised (a task whose worker died is rerun by the scheduler
        regardless, up to ``distributed.scheduler.allowed-failures`` times).
    resubmits : int
        Rounds of resubmitting chunks that did not come back (errored or lost).
    """

    name = "dask"

    def __init__(
        self,
        scheduler: Any,
        *,
        connect_timeout_s: float = 5.0,
        retries: int = 2,
        resubmits: int = 2,
    ) -> None:
        self.client, self._own = _connect(scheduler, float(connect_timeout_s))
        self.retries = int(retries)
        self.resubmits = int(resubmits)
        self._futures: dict = {}

    def describe(self) -> str:
        try:
            n = len(self.client.scheduler_info(n_workers=-1).get("workers", {}))
        except TypeError:  # older distributed: no n_workers argument
            n = len(self.client.scheduler_info().get("workers", {}))
        except Exception:  # pragma: no cover - informational only
            n = -1
        return f"dask ({self.client.scheduler.address}, {n} workers)"

    def run(self, task: ChunkTask, chunk_ids: Sequence[int]) -> Iterator[tuple[int, pa.Table]]:
        from distributed import as_completed

        token = secrets.token_hex(4)
        wanted = [int(c) for c in chunk_ids]
        received: set[int] = set()
        errors: dict[int, BaseException] = {}
        client = self.client
        try:
            for attempt in range(self.resubmits + 1):
                missing = [c for c in wanted if c not in received]
                if not missing:
                    break
                futures = {
                    client.submit(
                        run_chunk_task,
                        task,
                        cid,
                        key=f"softshape-sweep-{token}-chunk{cid}-a{attempt}",
                        retries=self.retries,
                        pure=False,
                        priority=-cid,
                    ): cid
                    for cid in missing
                }
                self._futures = futures
                for fut in as_completed(list(futures), loop=client.loop):
                    cid = futures[fut]
                    if fut.status == "finished":
                        try:
                            got_id, table = fut.result()
                        except Exception as exc:  # lost between finishing and fetching
                            errors[cid] = exc
                            continue
                        fut.release()
                        if got_id in received:
                            continue
                        received.add(got_id)
                        errors.pop(got_id, None)
                        yield got_id, table
                    else:
                        try:
                            errors[cid] = fut.exception()
                        except Exception as exc:  # pragma: no cover - cancelled etc.
                            errors[cid] = exc
                        fut.release()
                self._futures = {}
            missing = [c for c in wanted if c not in received]
            if missing:
                first = errors.get(missing[0])
                raise SweepBackendError(
                    f"{len(missing)} chunk(s) failed on the Dask cluster after "
                    f"{self.resubmits + 1} round(s) of {self.retries + 1} tries "
                    f"(chunk ids {missing[:10]}{' ...' if len(missing) > 10 else ''}); first "
                    f"error: {type(first).__name__}: {first}"
                ) from first
        finally:
            if self._futures:
                try:
                    client.cancel(list(self._futures), force=True)
                except Exception:  # pragma: no cover - best effort on shutdown
                    pass
                self._futures = {}

    def close(self) -> None:
        if self._own and self.client is not None:
            try:
                self.client.close(timeout=5)
            except Exception:  # pragma: no cover - best effort
                pass
        self.client = None


def make_backend(
    backend: str | Backend | None = None,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    connect_timeout_s: float = 5.0,
    retries: int = 2,
) -> Backend:
    """The backend for the run options.

    Parameters
    ----------
    backend : {"in-process", "processes", "dask"} or Backend, optional
        Default: ``"dask"`` with a ``scheduler``, ``"processes"`` with ``workers > 1``, else
        ``"in-process"``.
    workers : int, optional
        Processes of the ``"processes"`` backend (default ``os.cpu_count()``).
    scheduler : str or distributed.Client, optional
        Dask scheduler address or client.
    """
    if isinstance(backend, Backend):
        return backend
    if backend is None:
        backend = (
            "dask"
            if scheduler is not None
            else ("processes" if workers is not None and workers > 1 else "in-process")
        )
    key = str(backend).lower().replace("_", "-")
    if key in ("in-process", "inprocess", "local"):
        return InProcessBackend()
    if key in ("processes", "process", "pool", "process-pool"):
        n = workers if workers is not None else (os.cpu_count() or 1)
        return ProcessPoolBackend(n)
    if key == "dask":
        if scheduler is None:
            raise SweepBackendError(
                "backend 'dask' needs a scheduler address (e.g. scheduler='tcp://host:8786')"
            )
        return DaskBackend(scheduler, connect_timeout_s=connect_timeout_s, retries=retries)
    raise SweepBackendError(f"backend = {backend!r}: expected 'in-process', 'processes' or 'dask'")
