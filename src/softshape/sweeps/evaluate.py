"""Evaluating a chunk of samples: the pluggable model step of a sweep.

An *evaluator* is any picklable callable

    evaluator(robot, chunk, *, models, n_points) -> pyarrow.Table

returning the **output** columns of :func:`output_schema` (one row per sample of the chunk, in
order); the sweep machinery adds the input columns (:func:`input_table`). The default,
:class:`ForwardEvaluator`, calls ``robot.forward(pressures_pa, loads=..., model=...)`` (or any
function of that signature) per sample and model and records what a
:class:`~softshape.models.Shape` offers: ``tip_position``, ``tip_rotation``, ``points(n)``,
``success``, ``nit``, ``message`` and, when the shape has a ``curve`` with ``control_points``,
those. Anything with these attributes works (duck typing), which is how the tests plug in a
closed-form model.

Columns (units in the names; ``<m>`` is the model name with every run of characters other than
letters and digits replaced by ``_``, e.g. ``ph_eb``):

========================================  ==================================================
``chunk_id`` (int64), ``sample_index``    chunk id and index of the sample in the sweep
``pressure_<chamber>_pa`` (float64)       chamber pressures [Pa] (``pressure_p1_pa``, ...)
``payload_kg`` (float64)                  tip payload [kg]
``<m>_success`` (bool)                    solver success
``<m>_nit`` (int64)                       solver iterations (-1 if unknown)
``<m>_solve_time_s`` (float64)            wall time of the model call [s]
``<m>_message`` (string)                  solver message when not successful, else ""
``<m>_tip_x_m``, ``_y_m``, ``_z_m``       tip position [m], world frame
``<m>_tip_qw``, ``_qx``, ``_qy``, ``_qz`` tip frame as a unit quaternion (w, x, y, z), ``w >= 0``
``<m>_points_m``                          ``n_points`` centreline points [m], base to tip,
                                          uniform in arc length: fixed-size list of
                                          fixed-size lists of 3 (x, y, z)
``<m>_control_points_m``                  the model curve's control points [m] (list of 3-lists;
                                          null when the shape has no curve)
``<m>_vs_rod_mean_err_m``, ``_max_err_m`` mean and max distance between the model's and the
                                          rod's points [m] (models other than ``rod``, when
                                          ``rod`` is run too; NaN unless both succeeded)
``<m>_vs_rod_tip_err_m``                  tip position distance [m]
``<m>_vs_rod_tip_angle_err_rad``          angle between the tip frames [rad]
========================================  ==================================================
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import load_robot
from .._geometry import quaternion_from_matrix
from .._validation import SoftshapeError
from . import _require

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

    from ..robots import Robot
    from .spec import SampleChunk

__all__ = [
    "ForwardEvaluator",
    "ModelColumns",
    "chamber_column",
    "evaluate_chunk",
    "evaluator_id",
    "input_schema",
    "input_table",
    "model_prefix",
    "output_schema",
    "shape_columns",
    "sweep_schema",
]

REFERENCE_MODEL = "rod"


def _pa():
    return _require("pyarrow")


def model_prefix(model: str) -> str:
    """Column prefix of a model: ``"ph-eb"`` -> ``"ph_eb"``."""
    return re.sub(r"[^a-z0-9]+", "_", model.lower()).strip("_")


def chamber_column(name: str) -> str:
    """Pressure column of a chamber: ``"P1"`` -> ``"pressure_p1_pa"``."""
    return f"pressure_{model_prefix(name)}_pa"


def _points_type(pa, n_points: int):
    return pa.list_(pa.field("element", pa.list_(pa.field("element", pa.float64()), 3)), n_points)


def _cp_type(pa):
    return pa.list_(pa.field("element", pa.list_(pa.field("element", pa.float64()), 3)))


def input_schema(chamber_names: Sequence[str]) -> pa.Schema:
    """Schema of the input columns (ids, pressures [Pa], payload [kg])."""
    pa = _pa()
    cols = [
        pa.field("chunk_id", pa.int64(), nullable=False),
        pa.field("sample_index", pa.int64(), nullable=False),
    ]
    seen = set()
    for n in chamber_names:
        c = chamber_column(n)
        if c in seen:
            raise SoftshapeError(f"chamber names {list(chamber_names)} give the column {c} twice")
        seen.add(c)
        cols.append(pa.field(c, pa.float64(), nullable=False))
    cols.append(pa.field("payload_kg", pa.float64(), nullable=False))
    return pa.schema(cols)


def output_schema(models: Sequence[str], n_points: int) -> pa.Schema:
    """Schema of the output columns of ``models`` with ``n_points`` shape points."""
    pa = _pa()
    prefixes = [model_prefix(m) for m in models]
    if len(set(prefixes)) != len(prefixes) or not all(prefixes):
        raise SoftshapeError(f"models {list(models)}: their column prefixes {prefixes} clash")
    cols = []
    for m in prefixes:
        cols += [
            pa.field(f"{m}_success", pa.bool_(), nullable=False),
            pa.field(f"{m}_nit", pa.int64(), nullable=False),
            pa.field(f"{m}_solve_time_s", pa.float64(), nullable=False),
            pa.field(f"{m}_message", pa.string(), nullable=False),
        ]
        cols += [pa.field(f"{m}_tip_{a}_m", pa.float64(), nullable=False) for a in "xyz"]
        cols += [pa.field(f"{m}_tip_q{a}", pa.float64(), nullable=False) for a in "wxyz"]
        cols.append(pa.field(f"{m}_points_m", _points_type(pa, n_points), nullable=False))
        cols.append(pa.field(f"{m}_control_points_m", _cp_type(pa), nullable=True))
    if REFERENCE_MODEL in models:
        for mm, m in zip(models, prefixes, strict=True):
            if mm == REFERENCE_MODEL:
                continue
            cols += [
                pa.field(f"{m}_vs_rod_{k}", pa.float64(), nullable=False)
                for k in ("mean_err_m", "max_err_m", "tip_err_m", "tip_angle_err_rad")
            ]
    return pa.schema(cols)


def sweep_schema(spec) -> pa.Schema:
    """Full schema (inputs then outputs) of a :class:`~softshape.sweeps.SweepSpec`."""
    pa = _pa()
    return pa.unify_schemas(
        [input_schema(spec.chamber_names), output_schema(spec.models, spec.n_points)]
    )


def input_table(chunk: SampleChunk, chamber_names: Sequence[str]) -> pa.Table:
    """The input columns of a chunk."""
    pa = _pa()
    schema = input_schema(chamber_names)
    P = np.asarray(chunk.pressures_pa, dtype=np.float64).reshape(chunk.n_samples, -1)
    if P.shape[1] != len(chamber_names):
        raise SoftshapeError(
            f"chunk {chunk.chunk_id} has {P.shape[1]} pressure(s) per sample for "
            f"{len(chamber_names)} chamber(s)"
        )
    arrays = [
        pa.array(np.full(chunk.n_samples, chunk.chunk_id, dtype=np.int64)),
        pa.array(chunk.sample_index),
    ]
    arrays += [pa.array(np.ascontiguousarray(P[:, i])) for i in range(P.shape[1])]
    arrays.append(pa.array(np.asarray(chunk.payload_kg, dtype=np.float64)))
    return pa.Table.from_arrays(arrays, schema=schema)


# ----------------------------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------------------------
def _angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle of ``q1* q2`` [rad], in ``[0, pi]``."""
    dot = np.abs(np.sum(q1 * q2, axis=-1))
    # |vector part of q1* q2| = sqrt(1 - dot^2), computed stably from the difference
    diff = np.minimum(np.linalg.norm(q1 - q2, axis=-1), np.linalg.norm(q1 + q2, axis=-1))
    s = diff * np.sqrt(np.maximum(1.0 - diff**2 / 4.0, 0.0))  # = sin(theta / 2)
    return 2.0 * np.arctan2(s, dot)


# ----------------------------------------------------------------------------------------------
# shapes -> columns
# ----------------------------------------------------------------------------------------------
@dataclass
class ModelColumns:
    """The outputs of one model for the ``m`` samples of a chunk (mutable, filled in place).

    A batch evaluator fills these arrays directly and passes them to :func:`shape_columns`.

    Attributes
    ----------
    success : ndarray of bool, shape (m,)
    nit : ndarray of int64, shape (m,)
        Solver iterations (-1 if unknown).
    time_s : ndarray, shape (m,)
        Wall time of the model call [s].
    message : list of str, length m
        Solver message of failed samples ("" otherwise).
    tip : ndarray, shape (m, 3)
        Tip positions [m].
    rot : ndarray, shape (m, 3, 3)
        Tip frames ``[d1 d2 d3]`` (columns).
    points : ndarray, shape (m, n_points, 3)
        Shape points [m], base to tip, uniform in arc length.
    cps : list of (K, 3) arrays or None, length m
        Control points of the model's curve [m].
    """

    success: np.ndarray
    nit: np.ndarray
    time_s: np.ndarray
    message: list[str]
    tip: np.ndarray
    rot: np.ndarray
    points: np.ndarray
    cps: list[np.ndarray | None]

    @classmethod
    def empty(cls, m: int, n_points: int) -> ModelColumns:
        return cls(
            success=np.zeros(m, dtype=bool),
            nit=np.full(m, -1, dtype=np.int64),
            time_s=np.zeros(m),
            message=[""] * m,
            tip=np.full((m, 3), np.nan),
            rot=np.tile(np.eye(3), (m, 1, 1)),
            points=np.full((m, n_points, 3), np.nan),
            cps=[None] * m,
        )

    def record(self, i: int, shape: Any, n_points: int, time_s: float) -> None:
        """Fill sample ``i`` from a shape (``tip_position``, ``tip_rotation``, ``points``, ...)."""
        self.time_s[i] = time_s
        self.success[i] = bool(getattr(shape, "success", True))
        nit = getattr(shape, "nit", -1)
        self.nit[i] = int(nit) if nit is not None else -1
        if not self.success[i]:
            self.message[i] = str(getattr(shape, "message", "") or "not successful")
        self.tip[i] = np.asarray(shape.tip_position, dtype=np.float64).reshape(3)
        self.rot[i] = np.asarray(shape.tip_rotation, dtype=np.float64).reshape(3, 3)
        pts = np.asarray(shape.points(n_points), dtype=np.float64)
        if pts.shape != (n_points, 3):
            raise SoftshapeError(
                f"shape.points({n_points}) has shape {pts.shape}: expected ({n_points}, 3)"
            )
        self.points[i] = pts
        curve = getattr(shape, "curve", None)
        cp = getattr(curve, "control_points", None) if curve is not None else None
        if callable(cp):
            cp = cp()
        if cp is not None:
            self.cps[i] = np.asarray(cp, dtype=np.float64).reshape(-1, 3)


def _fixed_points_array(pa, points: np.ndarray):
    n = points.shape[1]
    inner = pa.FixedSizeListArray.from_arrays(pa.array(points.reshape(-1)), 3)
    return pa.FixedSizeListArray.from_arrays(inner, n).cast(_points_type(pa, n))


def _cp_array(pa, cps: list[np.ndarray | None]):
    values = [c for c in cps if c is not None]
    flat = np.concatenate([c.reshape(-1) for c in values]) if values else np.zeros(0)
    offsets = np.zeros(len(cps) + 1, dtype=np.int32)
    offsets[1:] = np.cumsum([0 if c is None else len(c) for c in cps])
    inner = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float64()), 3)
    mask = pa.array([c is None for c in cps], type=pa.bool_())
    arr = pa.ListArray.from_arrays(pa.array(offsets), inner, mask=mask)
    return arr.cast(_cp_type(pa))


def shape_columns(
    records: Mapping[str, ModelColumns], *, models: Sequence[str], n_points: int
) -> pa.Table:
    """Output table (schema :func:`output_schema`) from the columns of each model.

    Parameters
    ----------
    records : mapping of str to ModelColumns
        One entry per model.
    models : sequence of str
        The models, in column order.
    n_points : int
        Shape points per sample.
    """
    pa = _pa()
    schema = output_schema(models, n_points)
    cols: dict[str, Any] = {}
    quats = {}
    for model in models:
        r = records[model]
        p = model_prefix(model)
        q = quaternion_from_matrix(r.rot)
        quats[model] = q
        cols[f"{p}_success"] = pa.array(r.success)
        cols[f"{p}_nit"] = pa.array(r.nit)
        cols[f"{p}_solve_time_s"] = pa.array(r.time_s)
        cols[f"{p}_message"] = pa.array(r.message, type=pa.string())
        for j, a in enumerate("xyz"):
            cols[f"{p}_tip_{a}_m"] = pa.array(np.ascontiguousarray(r.tip[:, j]))
        for j, a in enumerate("wxyz"):
            cols[f"{p}_tip_q{a}"] = pa.array(np.ascontiguousarray(q[:, j]))
        cols[f"{p}_points_m"] = _fixed_points_array(pa, r.points)
        cols[f"{p}_control_points_m"] = _cp_array(pa, r.cps)
    if REFERENCE_MODEL in models:
        ref = records[REFERENCE_MODEL]
        for model in models:
            if model == REFERENCE_MODEL:
                continue
            r = records[model]
            p = model_prefix(model)
            ok = r.success & ref.success
            dist = np.linalg.norm(r.points - ref.points, axis=-1)
            vals = {
                "mean_err_m": dist.mean(axis=-1),
                "max_err_m": dist.max(axis=-1),
                "tip_err_m": np.linalg.norm(r.tip - ref.tip, axis=-1),
                "tip_angle_err_rad": _angle_between(quats[model], quats[REFERENCE_MODEL]),
            }
            for k, v in vals.items():
                cols[f"{p}_vs_rod_{k}"] = pa.array(np.where(ok, v, np.nan))
    return pa.Table.from_arrays([cols[f.name] for f in schema], schema=schema)


# ----------------------------------------------------------------------------------------------
# the default evaluator
# ----------------------------------------------------------------------------------------------
def _callable_name(fn: Callable | None) -> str:
    if fn is None:
        return "Robot.forward"
    mod = getattr(fn, "__module__", None) or type(fn).__module__
    qual = getattr(fn, "__qualname__", None) or type(fn).__qualname__
    return f"{mod}.{qual}"


@dataclass(frozen=True, eq=False)
class ForwardEvaluator:
    """Evaluate samples one by one with a forward model.

    Parameters
    ----------
    forward : callable, optional
        ``forward(robot, pressures_pa, *, loads, model) -> Shape``; default
        ``robot.forward(pressures_pa, loads=loads, model=model)``. Must be picklable (a
        top-level function) for the process-pool and Dask backends.
    options : mapping, optional
        Extra keyword arguments per model, e.g. ``{"rod": {"tol_m": 1e-8}}``.
    on_error : {"raise", "record"}
        What an exception of a model call does: stop the sweep (default: an exception is a
        bug or a bad input, not a solver failure, which shapes report with ``success=False``),
        or record the sample as failed with the exception in ``<m>_message``.
    gravity : bool
        Whether the robot's self weight acts (``Robot.loads(gravity=...)``); the payload's
        weight always does.
    """

    forward: Callable[..., Any] | None = None
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    on_error: str = "raise"
    gravity: bool = True

    def __post_init__(self) -> None:
        if self.on_error not in ("raise", "record"):
            raise SoftshapeError(f"on_error = {self.on_error!r}: expected 'raise' or 'record'")

    @property
    def sweep_id(self) -> str:
        """Identity of the evaluator, part of a sweep file's spec hash."""
        opts = {k: dict(v) for k, v in sorted(self.options.items())}
        return (
            f"ForwardEvaluator(forward={_callable_name(self.forward)}, options={opts!r}, "
            f"gravity={self.gravity})"
        )

    def _call(self, robot: Robot, p: np.ndarray, loads: Any, model: str) -> Any:
        opts = dict(self.options.get(model, {}))
        if self.forward is None:
            return robot.forward(p, loads=loads, model=model, **opts)
        return self.forward(robot, p, loads=loads, model=model, **opts)

    def __call__(
        self, robot: Robot, chunk: SampleChunk, *, models: Sequence[str], n_points: int
    ) -> pa.Table:
        m = chunk.n_samples
        records = {model: ModelColumns.empty(m, n_points) for model in models}
        loads_cache: dict[float, Any] = {}
        for i in range(m):
            payload = float(chunk.payload_kg[i])
            loads = loads_cache.get(payload)
            if loads is None:
                loads = robot.loads(payload_kg=payload, gravity=self.gravity)
                loads_cache[payload] = loads
            p = np.array(chunk.pressures_pa[i], dtype=np.float64)
            for model in models:
                t0 = time.perf_counter()
                try:
                    shape = self._call(robot, p, loads, model)
                    dt = time.perf_counter() - t0
                    records[model].record(i, shape, n_points, dt)
                except Exception as exc:
                    if self.on_error == "raise":
                        raise
                    rec = records[model]
                    rec.time_s[i] = time.perf_counter() - t0
                    rec.success[i] = False
                    rec.message[i] = f"{type(exc).__name__}: {exc}"
        return shape_columns(records, models=models, n_points=n_points)


def evaluator_id(evaluator: Any) -> str:
    """Identity of an evaluator: its ``sweep_id`` attribute, else its qualified name."""
    sid = getattr(evaluator, "sweep_id", None)
    if isinstance(sid, str):
        return sid
    return _callable_name(evaluator)


def evaluate_chunk(
    robot: Robot | str,
    chunk: SampleChunk,
    *,
    models: Sequence[str],
    n_points: int,
    evaluator: Callable[..., Any] | None = None,
) -> pa.Table:
    """Evaluate one chunk: inputs and outputs, schema ``input_schema + output_schema``.

    Parameters
    ----------
    robot : Robot or str
        The robot, or a built-in name or robot file.
    chunk : SampleChunk
        The samples.
    models : sequence of str
        Models to run, e.g. ``("rod", "ph-eb")``.
    n_points : int
        Shape points per model and sample.
    evaluator : callable, optional
        ``evaluator(robot, chunk, *, models, n_points) -> Table`` of output columns;
        default :class:`ForwardEvaluator()` (``robot.forward``).

    Returns
    -------
    pyarrow.Table
        One row per sample.
    """
    pa = _pa()
    if isinstance(robot, str):
        robot = load_robot(robot)
    models = tuple(models)
    ev = ForwardEvaluator() if evaluator is None else evaluator
    out = ev(robot, chunk, models=models, n_points=n_points)
    if isinstance(out, Mapping):
        out = pa.table(dict(out))
    schema = output_schema(models, n_points)
    if out.num_rows != chunk.n_samples:
        raise SoftshapeError(
            f"evaluator {evaluator_id(ev)} returned {out.num_rows} row(s) for chunk "
            f"{chunk.chunk_id} of {chunk.n_samples} sample(s)"
        )
    if out.schema.names != schema.names:
        missing = [n for n in schema.names if n not in out.schema.names]
        extra = [n for n in out.schema.names if n not in schema.names]
        raise SoftshapeError(
            f"evaluator {evaluator_id(ev)} returned columns that do not match the sweep "
            f"schema (missing: {missing or 'none'}, unexpected: {extra or 'none'}, or another "
            "order): build them with softshape.sweeps.evaluate.shape_columns"
        )
    out = out.cast(schema)
    inputs = input_table(chunk, [c.name for c in robot.chambers])
    arrays = list(inputs.columns) + list(out.columns)
    return pa.Table.from_arrays(arrays, schema=pa.unify_schemas([inputs.schema, schema]))
