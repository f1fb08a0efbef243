"""Sweep output: one Parquet file, written crash-safely chunk by chunk, resumable.

Layout while a sweep runs (``out = sweep.parquet``)::

    sweep.parquet.parts/manifest.json        the sweep's metadata and spec hash
    sweep.parquet.parts/chunk-000123.parquet one file per finished chunk
    sweep.parquet.lock                       pid and host of the run writing the output

Each chunk's file is written under a temporary name, flushed to disk (``fsync``) and renamed:
a part file either is complete or does not exist, whatever stops the run (Ctrl-C, a crash,
``kill -9``). When the run ends, normally or interrupted, the finished chunks, those of an
earlier ``sweep.parquet`` of the same sweep included, are merged in chunk order into a new
``sweep.parquet`` (again written under a temporary name and renamed): **one row group per
chunk**, the sweep description in the file metadata. The parts folder is removed only once the
merged file is in place, so a crash during the merge loses nothing either.

Resuming: a run whose output exists checks that the file (and any parts folder) holds the same
sweep (same spec hash: spec, robot description and evaluator); it then skips the chunks
present. A different sweep is an error unless ``overwrite=True``.

File metadata (Arrow schema metadata, JSON values): ``softshape.version`` and
``softshape.sweep`` with ``format``, ``format_version``, ``softshape_version``, ``spec`` (the
:meth:`SweepSpec.to_dict`, robot description text included), ``spec_hash``, ``evaluator``,
``robot`` (summary, sections, chambers), ``n_samples``, ``n_chunks``, ``chunks_done``,
``complete``, ``units`` (per column) and ``written_utc``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import socket
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from .._validation import SoftshapeError
from . import _require
from .evaluate import chamber_column, model_prefix, sweep_schema
from .spec import SweepSpec

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "SweepData",
    "SweepStore",
    "SweepStoreError",
    "read_sweep",
    "sweep_metadata",
]

FORMAT = "softshape-sweep"
FORMAT_VERSION = 1
META_KEY = b"softshape.sweep"
VERSION_KEY = b"softshape.version"


class SweepStoreError(SoftshapeError):
    """A sweep output cannot be written, resumed or read."""


def _pa():
    return _require("pyarrow")


def _pq():
    _require("pyarrow")
    return _require("pyarrow.parquet")


def _softshape_version() -> str:
    return __version__


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def column_units(schema: pa.Schema) -> dict[str, str]:
    """Unit of each column, from its name suffix (``_m``, ``_pa``, ``_kg``, ``_s``, ``_rad``)."""
    units = {}
    for name in schema.names:
        for suffix, unit in (
            ("_pa", "Pa"),
            ("_kg", "kg"),
            ("_rad", "rad"),
            ("_s", "s"),
            ("_m", "m"),
        ):
            if name.endswith(suffix):
                units[name] = unit
                break
        else:
            units[name] = "1"
    return units


def robot_description(spec: SweepSpec) -> dict[str, Any]:
    """The robot's summary and section and chamber parameters (SI), JSON-compatible."""
    robot = spec.robot()

    def clean(d: dict[str, Any]) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    return {
        "summary": robot.summary(),
        "sections": [clean(dataclasses.asdict(s)) for s in robot.sections],
        "chambers": [clean(dataclasses.asdict(c)) for c in robot.chambers],
        "base_position_m": np.asarray(robot.base_position_m).tolist(),
        "base_rotation": np.asarray(robot.base_rotation).tolist(),
        "gravity_m_s2": np.asarray(robot.gravity_m_s2).tolist(),
    }


def sweep_metadata(spec: SweepSpec, *, spec_hash: str, evaluator: str) -> dict[str, Any]:
    """The ``softshape.sweep`` metadata of a sweep (without the progress fields)."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "softshape_version": _softshape_version(),
        "spec_hash": spec_hash,
        "evaluator": evaluator,
        "spec": spec.to_dict(),
        "robot": robot_description(spec),
        "n_samples": spec.n_samples,
        "n_chunks": spec.n_chunks,
        "units": column_units(sweep_schema(spec)),
    }


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_file_meta(path: Path) -> dict[str, Any] | None:
    """The ``softshape.sweep`` metadata of a Parquet file, ``None`` if it has none."""
    pq = _pq()
    try:
        schema = pq.read_schema(path)
    except Exception as exc:
        raise SweepStoreError(
            f"{path}: exists but is not a readable Parquet file ({exc})"
        ) from None
    raw = (schema.metadata or {}).get(META_KEY)
    if raw is None:
        return None
    try:
        return json.loads(raw)
    except ValueError:
        return None


def _spec_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    sa, sb = a.get("spec", {}), b.get("spec", {})
    diff = sorted(k for k in set(sa) | set(sb) if sa.get(k) != sb.get(k))
    if a.get("evaluator") != b.get("evaluator"):
        diff.append("evaluator")
    return diff


class SweepStore:
    """Writer of one sweep output (see the module docstring for the layout).

    Parameters
    ----------
    path : str or path
        The output file (``.parquet``).
    spec : SweepSpec
        The sweep.
    spec_hash : str
        Hash identifying the sweep (spec and evaluator).
    evaluator : str
        Evaluator identity (stored in the metadata).
    """

    def __init__(
        self, path: str | os.PathLike, *, spec: SweepSpec, spec_hash: str, evaluator: str
    ) -> None:
        self.path = Path(path)
        self.spec = spec
        self.spec_hash = spec_hash
        self.meta = sweep_metadata(spec, spec_hash=spec_hash, evaluator=evaluator)
        self.schema = sweep_schema(spec)
        self.parts_dir = self.path.with_name(self.path.name + ".parts")
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._locked = False
        # floats of shapes do not repeat: dictionary-encode only the solver messages
        self._write_options = {
            "compression": "zstd",
            "use_dictionary": [n for n in self.schema.names if n.endswith("_message")],
        }
        # a part is read once, by the merge: compressed fast (lz4), the merged file small (zstd)
        self._part_options = {**self._write_options, "compression": "lz4"}
        self._final_ids: list[int] = []  # chunk ids of the existing output, in row-group order
        self._part_ids: set[int] = set()

    # -- locking -----------------------------------------------------------------------------
    def _lock(self) -> None:
        host = socket.gethostname()
        text = json.dumps({"pid": os.getpid(), "host": host})
        for _ in range(2):
            try:
                fd = os.open(self.lock_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    other = json.loads(self.lock_path.read_text())
                except (OSError, ValueError):
                    other = {}
                pid, ohost = other.get("pid"), other.get("host")
                if ohost == host and isinstance(pid, int) and not _pid_alive(pid):
                    self.lock_path.unlink(missing_ok=True)  # stale lock of a dead run
                    continue
                raise SweepStoreError(
                    f"{self.path}: another sweep (pid {pid} on {ohost}) is writing this output "
                    f"(lock file {self.lock_path}); wait for it, or delete the lock file if that "
                    "run is gone"
                ) from None
            with os.fdopen(fd, "w") as f:
                f.write(text)
            self._locked = True
            return
        raise SweepStoreError(f"{self.path}: cannot take the lock {self.lock_path}")

    def close(self) -> None:
        """Release the lock (the data stays)."""
        if self._locked:
            self.lock_path.unlink(missing_ok=True)
            self._locked = False

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- opening -----------------------------------------------------------------------------
    def _check_same(self, other: dict[str, Any] | None, where: Path) -> None:
        if other is None or other.get("format") != FORMAT:
            raise SweepStoreError(
                f"{where}: exists and is not a softshape sweep output; choose another output or "
                "pass overwrite=True to replace it"
            )
        if other.get("format_version") != FORMAT_VERSION:
            raise SweepStoreError(
                f"{where}: sweep format version {other.get('format_version')!r}, this softshape "
                f"writes version {FORMAT_VERSION}; pass overwrite=True to replace it"
            )
        if other.get("spec_hash") != self.spec_hash:
            diff = _spec_differences(other, self.meta)
            raise SweepStoreError(
                f"{where}: holds a different sweep (differs in: {', '.join(diff) or 'spec hash'}; "
                f"spec hash {str(other.get('spec_hash'))[:12]} vs {self.spec_hash[:12]}); "
                "choose another output or pass overwrite=True to replace it"
            )

    def open(self, *, overwrite: bool = False) -> set[int]:
        """Take the lock, check or clear existing output; return the finished chunk ids."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock()
        try:
            return self._open(overwrite)
        except BaseException:
            self.close()
            raise

    def _open(self, overwrite: bool) -> set[int]:
        pq = _pq()
        if overwrite:
            if self.parts_dir.exists():
                shutil.rmtree(self.parts_dir)
            self.path.unlink(missing_ok=True)
        self._final_ids = []
        if self.path.exists():
            if self.path.is_dir():
                raise SweepStoreError(f"{self.path}: is a directory, expected a .parquet file")
            self._check_same(_read_file_meta(self.path), self.path)
            pf = pq.ParquetFile(self.path)
            for i in range(pf.num_row_groups):
                ids = pf.read_row_group(i, columns=["chunk_id"]).column(0).to_numpy()
                self._final_ids.append(int(ids[0]) if len(ids) else -1)
        self._part_ids = set()
        if self.parts_dir.exists():
            manifest = self.parts_dir / "manifest.json"
            try:
                other = json.loads(manifest.read_text())
            except (OSError, ValueError):
                other = None
            if other is None and not any(self.parts_dir.glob("chunk-*.parquet")):
                shutil.rmtree(self.parts_dir)  # an empty leftover
            else:
                self._check_same(other, self.parts_dir)
        if not self.parts_dir.exists():
            self.parts_dir.mkdir()
            self._write_manifest()
        for f in self.parts_dir.iterdir():
            if f.name.endswith(".tmp"):
                f.unlink(missing_ok=True)  # a chunk being written when the run stopped
            elif f.name.startswith("chunk-") and f.name.endswith(".parquet"):
                try:
                    cid = int(f.name[len("chunk-") : -len(".parquet")])
                    pq.read_metadata(f)
                except Exception:  # a misnamed or unreadable file: redo that chunk
                    f.unlink(missing_ok=True)
                    continue
                self._part_ids.add(cid)
        valid = set(range(self.spec.n_chunks))
        return (set(self._final_ids) | self._part_ids) & valid

    def _write_manifest(self) -> None:
        tmp = self.parts_dir / "manifest.json.tmp"
        tmp.write_text(json.dumps(self.meta))
        os.replace(tmp, self.parts_dir / "manifest.json")

    # -- writing -----------------------------------------------------------------------------
    def write_chunk(self, chunk_id: int, table: pa.Table) -> None:
        """Store one finished chunk (atomically; durable once this returns)."""
        pq = _pq()
        if not self._locked:
            raise SweepStoreError("SweepStore.write_chunk before open()")
        table = table.cast(self.schema)
        ids = table.column("chunk_id").to_numpy()
        if len(ids) == 0 or np.any(ids != chunk_id):
            raise SweepStoreError(f"table of chunk {chunk_id} has chunk ids {np.unique(ids)}")
        final = self.parts_dir / f"chunk-{chunk_id:06d}.parquet"
        tmp = final.with_name(final.name + ".tmp")
        pq.write_table(table, tmp, row_group_size=max(1, table.num_rows), **self._part_options)
        _fsync_file(tmp)
        os.replace(tmp, final)
        self._part_ids.add(int(chunk_id))

    def done_ids(self) -> set[int]:
        """Chunk ids stored so far (merged file and parts)."""
        return set(self._final_ids) | self._part_ids

    def finalize(self) -> Path | None:
        """Merge the finished chunks into the output file; remove the parts folder.

        Returns the output path, or ``None`` when no chunk is finished (nothing written).
        """
        pq = _pq()
        part_files = {}
        if self.parts_dir.exists():
            for f in self.parts_dir.glob("chunk-*.parquet"):
                with contextlib.suppress(ValueError):
                    part_files[int(f.name[len("chunk-") : -len(".parquet")])] = f
        valid = set(range(self.spec.n_chunks))
        ids = sorted((set(self._final_ids) | set(part_files)) & valid)
        if not part_files and self.path.exists() and self._final_ids == ids:
            self._remove_parts()
            return self.path
        if not ids:
            self._remove_parts()
            return None
        done = len(ids)
        meta = dict(self.meta)
        meta.update(chunks_done=done, complete=done == self.spec.n_chunks, written_utc=_now())
        schema = self.schema.with_metadata(
            {
                META_KEY: json.dumps(meta).encode(),
                VERSION_KEY: _softshape_version().encode(),
            }
        )
        rg_of = {cid: i for i, cid in enumerate(self._final_ids)}
        old = pq.ParquetFile(self.path) if self.path.exists() and rg_of else None
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with pq.ParquetWriter(tmp, schema, **self._write_options) as writer:
                for cid in ids:
                    if cid in part_files:
                        t = pq.read_table(part_files[cid])
                    else:
                        assert old is not None
                        t = old.read_row_group(rg_of[cid])
                    t = t.cast(self.schema)
                    writer.write_table(t, row_group_size=max(1, t.num_rows))
            _fsync_file(tmp)
            if old is not None:
                old.close()
            os.replace(tmp, self.path)
            _fsync_dir(self.path.parent)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self._final_ids = ids
        self._remove_parts()
        return self.path

    def _remove_parts(self) -> None:
        if self.parts_dir.exists():
            shutil.rmtree(self.parts_dir)
        self._part_ids = set()


# ----------------------------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SweepData:
    """A sweep output read back: the table, its metadata and numpy views.

    Attributes
    ----------
    path : Path
    table : pyarrow.Table
        One row per sample, in sample order.
    metadata : dict
        The ``softshape.sweep`` metadata (see the module docstring).
    spec : SweepSpec
    """

    path: Path
    table: Any
    metadata: dict[str, Any]
    spec: SweepSpec

    @property
    def n_samples(self) -> int:
        """Rows in the file (fewer than ``spec.n_samples`` for an interrupted sweep)."""
        return int(self.table.num_rows)

    @property
    def complete(self) -> bool:
        return bool(self.metadata.get("complete", False))

    @property
    def models(self) -> tuple[str, ...]:
        return self.spec.models

    def column(self, name: str) -> np.ndarray:
        """A scalar column as a numpy array."""
        if name not in self.table.column_names:
            raise SweepStoreError(
                f"{self.path}: no column {name!r} (columns: {', '.join(self.table.column_names)})"
            )
        return self.table.column(name).to_numpy()

    def _prefix(self, model: str) -> str:
        if model not in self.spec.models:
            raise SweepStoreError(
                f"{self.path}: model {model!r} not in this sweep ({', '.join(self.spec.models)})"
            )
        return model_prefix(model)

    @property
    def sample_index(self) -> np.ndarray:
        return self.column("sample_index")

    @property
    def pressures_pa(self) -> np.ndarray:
        """Chamber pressures [Pa], shape ``(N, n_chambers)``."""
        return np.stack([self.column(chamber_column(n)) for n in self.spec.chamber_names], -1)

    @property
    def payload_kg(self) -> np.ndarray:
        return self.column("payload_kg")

    def success(self, model: str) -> np.ndarray:
        return self.column(f"{self._prefix(model)}_success")

    def tip_position(self, model: str) -> np.ndarray:
        """Tip positions [m], shape ``(N, 3)``."""
        p = self._prefix(model)
        return np.stack([self.column(f"{p}_tip_{a}_m") for a in "xyz"], -1)

    def tip_quaternion(self, model: str) -> np.ndarray:
        """Tip frames as unit quaternions (w, x, y, z), shape ``(N, 4)``."""
        p = self._prefix(model)
        return np.stack([self.column(f"{p}_tip_q{a}") for a in "wxyz"], -1)

    def points(self, model: str) -> np.ndarray:
        """Shape points [m], shape ``(N, n_points, 3)``."""
        p = self._prefix(model)
        col = self.table.column(f"{p}_points_m").combine_chunks()
        flat = col.flatten().flatten().to_numpy()
        return flat.reshape(self.n_samples, self.spec.n_points, 3)

    def control_points(self, model: str) -> list[np.ndarray | None]:
        """The curve control points [m] of each sample, ``(K, 3)`` arrays or ``None``."""
        p = self._prefix(model)
        out: list[np.ndarray | None] = []
        for v in self.table.column(f"{p}_control_points_m").to_pylist():
            out.append(None if v is None else np.asarray(v, dtype=float).reshape(-1, 3))
        return out

    def error(self, model: str, kind: str = "mean_err_m") -> np.ndarray:
        """Model-vs-rod error column ``<m>_vs_rod_<kind>`` (``mean_err_m``, ``max_err_m``,
        ``tip_err_m``, ``tip_angle_err_rad``)."""
        return self.column(f"{self._prefix(model)}_vs_rod_{kind}")

    @property
    def error_models(self) -> tuple[str, ...]:
        """Models with model-vs-rod error columns."""
        if "rod" not in self.spec.models:
            return ()
        return tuple(m for m in self.spec.models if m != "rod")


def read_sweep(path: str | os.PathLike, *, columns: list[str] | None = None) -> SweepData:
    """Read a sweep output written by :func:`~softshape.sweeps.run_sweep`.

    Parameters
    ----------
    path : str or path
        The ``.parquet`` file.
    columns : list of str, optional
        Read only these columns (``chunk_id`` and ``sample_index`` are always read).
    """
    pq = _pq()
    p = Path(path)
    if not p.is_file():
        hint = ""
        parts = p.with_name(p.name + ".parts")
        if parts.exists():
            hint = f" (a run left {parts}: rerun the sweep to resume and merge it)"
        raise SweepStoreError(f"{p}: no such sweep file{hint}")
    meta = _read_file_meta(p)
    if meta is None or meta.get("format") != FORMAT:
        raise SweepStoreError(f"{p}: not a softshape sweep file (no {META_KEY.decode()} metadata)")
    cols = None
    if columns is not None:
        cols = list(dict.fromkeys(["chunk_id", "sample_index", *columns]))
    table = pq.read_table(p, columns=cols)
    spec = SweepSpec.from_dict(meta["spec"])
    return SweepData(path=p, table=table, metadata=meta, spec=spec)
