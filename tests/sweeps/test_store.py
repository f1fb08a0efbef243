"""What a sweep records (columns, units, metadata, errors) and how the output is stored
(one row group per chunk, crash-safe parts, resume, locks)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

import softshape  # noqa: E402
from _support.sweep_toy import PH_EB_GAIN_OFFSET, constant_curvature_forward  # noqa: E402
from softshape._geometry import quaternion_from_matrix  # noqa: E402
from softshape.sweeps import (  # noqa: E402
    ForwardEvaluator,
    SweepStoreError,
    evaluate_chunk,
    grid_spec,
    read_sweep,
    run_sweep,
)
from softshape.sweeps.evaluate import output_schema  # noqa: E402
from softshape.sweeps.store import SweepStore  # noqa: E402

TOY = ForwardEvaluator(forward=constant_curvature_forward)


def _no_times(t):
    return t.drop([c for c in t.column_names if c.endswith("_solve_time_s")])


def _fea1_spec(**kw):
    kw.setdefault("payloads_kg", "0,0.05")
    kw.setdefault("models", "rod,ph-eb")
    kw.setdefault("n_points", 9)
    kw.setdefault("chunk_size", 4)
    return grid_spec("fea-1", "p1=0:55kPa:6", **kw)


# ---------------------------------------------------------------------------------------------
# closed form of the toy arc of fea-1, written independently (planar, in the xy-plane)
# ---------------------------------------------------------------------------------------------
def _fea1_kappa(p_pa: float, payload_kg: float) -> float:
    robot = softshape.load_robot("fea-1")
    sec, ch = robot.sections[0], robot.chambers[0]
    L = robot.length_m
    # chamber moment plus half the base moment of the payload's weight (9.81 m/s^2 along -y)
    return (ch.psi_m3 * p_pa + 9.81 * payload_kg * L / 2) / (
        sec.youngs_modulus_pa * sec.second_moment_m4[0]
    )


def _fea1_arc(kappa: float, s: np.ndarray) -> np.ndarray:
    """Points of fea-1's arc: base at the origin along +x, bending towards -y."""
    if kappa == 0:
        return np.stack([s, 0 * s, 0 * s], -1)
    return np.stack([np.sin(kappa * s) / kappa, -(1 - np.cos(kappa * s)) / kappa, 0 * s], -1)


def test_recorded_columns_match_closed_form_arcs_and_errors():
    spec = _fea1_spec()
    robot = spec.robot()
    L = robot.length_m
    table = pa.concat_tables(
        [
            evaluate_chunk(robot, c, models=spec.models, n_points=spec.n_points, evaluator=TOY)
            for c in spec.chunks()
        ]
    )
    assert table.num_rows == spec.n_samples == 12
    s = np.linspace(0, L, spec.n_points)
    for row in table.to_pylist():
        k = _fea1_kappa(row["pressure_p1_pa"], row["payload_kg"])
        k2 = k * (1 + PH_EB_GAIN_OFFSET)
        rod, ph = _fea1_arc(k, s), _fea1_arc(k2, s)
        np.testing.assert_allclose(row["rod_points_m"], rod, atol=1e-12)
        np.testing.assert_allclose(row["ph_eb_points_m"], ph, atol=1e-12)
        np.testing.assert_allclose([row[f"rod_tip_{a}_m"] for a in "xyz"], rod[-1], atol=1e-12)
        # tip frame: a rotation about z by -kappa L; quaternion (cos, 0, 0, -sin) of half of it
        th = k * L
        np.testing.assert_allclose(
            [row[f"rod_tip_q{a}"] for a in "wxyz"],
            quaternion_from_matrix(
                robot.base_rotation
                @ np.array([[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
            ),
            atol=1e-12,
        )
        dist = np.linalg.norm(rod - ph, axis=-1)
        assert row["ph_eb_vs_rod_mean_err_m"] == pytest.approx(dist.mean(), abs=1e-13)
        assert row["ph_eb_vs_rod_max_err_m"] == pytest.approx(dist.max(), abs=1e-13)
        assert row["ph_eb_vs_rod_tip_err_m"] == pytest.approx(dist[-1], abs=1e-13)
        assert row["ph_eb_vs_rod_tip_angle_err_rad"] == pytest.approx((k2 - k) * L, abs=1e-9)
        assert row["rod_success"] and row["ph_eb_success"]
        assert row["rod_message"] == "" and row["rod_solve_time_s"] >= 0
        # control points: the toy ph-eb curve has 6, the rod shape none
        assert row["rod_control_points_m"] is None
        np.testing.assert_allclose(
            row["ph_eb_control_points_m"], _fea1_arc(k2, np.linspace(0, L, 6)), atol=1e-12
        )


def test_quaternions_match_an_independent_conversion():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q.T
    R = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    got = quaternion_from_matrix(R)
    want = q * np.sign(q[:, :1])
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.all(got[:, 0] >= 0)
    # half turns (w = 0) and the identity
    for R1, q1 in (
        (np.diag([1.0, -1.0, -1.0]), [0, 1, 0, 0]),
        (np.diag([-1.0, 1.0, -1.0]), [0, 0, 1, 0]),
        (np.diag([-1.0, -1.0, 1.0]), [0, 0, 0, 1]),
        (np.eye(3), [1, 0, 0, 0]),
    ):
        np.testing.assert_allclose(np.abs(quaternion_from_matrix(R1)), q1, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# failures and evaluator contract
# ---------------------------------------------------------------------------------------------
class _Failing:
    """A shape that reports a failed solve."""

    def __init__(self, shape):
        self._s = shape
        self.success = False
        self.message = "did not converge"
        self.nit = 50

    def __getattr__(self, name):
        return getattr(self._s, name)


def forward_ph_fails_above_30kpa(robot, p, *, loads, model):
    shape = constant_curvature_forward(robot, p, loads=loads, model=model)
    return _Failing(shape) if model == "ph-eb" and p[0] > 30e3 else shape


def forward_raises_above_30kpa(robot, p, *, loads, model):
    if model == "ph-eb" and p[0] > 30e3:
        raise FloatingPointError("overflow in the model")
    return constant_curvature_forward(robot, p, loads=loads, model=model)


def test_failed_solves_are_flagged_and_errors_are_nan():
    spec = _fea1_spec(payloads_kg=None)
    robot = spec.robot()
    t = pa.concat_tables(
        [
            evaluate_chunk(
                robot,
                c,
                models=spec.models,
                n_points=spec.n_points,
                evaluator=ForwardEvaluator(forward_ph_fails_above_30kpa),
            )
            for c in spec.chunks()
        ]
    ).to_pydict()
    bad = np.array(t["pressure_p1_pa"]) > 30e3
    assert bad.sum() == 3
    np.testing.assert_array_equal(t["ph_eb_success"], ~bad)
    assert all(t["rod_success"])
    assert [m for m, b in zip(t["ph_eb_message"], bad, strict=True) if b] == [
        "did not converge"
    ] * 3
    np.testing.assert_array_equal(np.array(t["ph_eb_nit"])[bad], 50)
    err = np.array(t["ph_eb_vs_rod_tip_err_m"])
    assert np.all(np.isnan(err[bad])) and np.all(np.isfinite(err[~bad]))


def test_exceptions_raise_by_default_or_are_recorded():
    spec = _fea1_spec(payloads_kg=None)
    robot = spec.robot()
    chunk = spec.chunk(1)  # 33 and 44 kPa
    with pytest.raises(FloatingPointError, match="overflow"):
        evaluate_chunk(
            robot,
            chunk,
            models=spec.models,
            n_points=5,
            evaluator=ForwardEvaluator(forward_raises_above_30kpa),
        )
    t = evaluate_chunk(
        robot,
        chunk,
        models=spec.models,
        n_points=5,
        evaluator=ForwardEvaluator(forward_raises_above_30kpa, on_error="record"),
    ).to_pydict()
    assert t["ph_eb_success"] == [False] * chunk.n_samples
    assert all(m.startswith("FloatingPointError: overflow") for m in t["ph_eb_message"])
    assert all(math.isnan(x) for x in t["ph_eb_tip_x_m"])
    assert t["rod_success"] == [True] * chunk.n_samples


def bad_columns_evaluator(robot, chunk, *, models, n_points):
    return pa.table({"rod_success": pa.array([True] * chunk.n_samples)})


def test_evaluator_with_wrong_columns_is_a_clear_error(tmp_path):
    spec = _fea1_spec(models="rod")
    with pytest.raises(softshape.SoftshapeError, match=r"missing: .*rod_tip_x_m"):
        evaluate_chunk(
            spec.robot(),
            spec.chunk(0),
            models=spec.models,
            n_points=spec.n_points,
            evaluator=bad_columns_evaluator,
        )


def test_models_without_rod_have_no_error_columns():
    names = output_schema(("ph-eb",), 5).names
    assert not any("_vs_rod_" in n for n in names)
    assert "ph_eb_points_m" in names


# ---------------------------------------------------------------------------------------------
# the file: schema, units, metadata, row groups
# ---------------------------------------------------------------------------------------------
def test_file_schema_units_metadata_and_row_groups(tmp_path):
    spec = grid_spec(
        "cbha",
        "p1=0:150kPa:4,p4=0:150kPa:3",
        payloads_kg="0,0.2",
        models="rod,ph-eb",
        n_points=7,
        chunk_size=5,
    )
    res = run_sweep(spec, out=tmp_path / "s.parquet", evaluator=TOY, progress=False)
    assert res.complete and res.n_chunks_run == spec.n_chunks == 5
    pf = pq.ParquetFile(res.path)
    assert pf.num_row_groups == spec.n_chunks
    assert [pf.metadata.row_group(i).num_rows for i in range(5)] == [5, 5, 5, 5, 4]
    schema = pf.schema_arrow
    expected_inputs = ["chunk_id", "sample_index"] + [f"pressure_p{i}_pa" for i in range(1, 7)]
    assert schema.names[:9] == [*expected_inputs, "payload_kg"]
    for col in (
        "rod_tip_x_m",
        "rod_tip_qw",
        "rod_points_m",
        "ph_eb_control_points_m",
        "ph_eb_vs_rod_mean_err_m",
        "ph_eb_vs_rod_tip_angle_err_rad",
        "rod_solve_time_s",
    ):
        assert col in schema.names
    assert schema.field("rod_points_m").type.list_size == 7
    meta = json.loads(schema.metadata[b"softshape.sweep"])
    assert schema.metadata[b"softshape.version"].decode() == softshape.__version__
    assert meta["softshape_version"] == softshape.__version__
    assert meta["complete"] is True and meta["chunks_done"] == 5
    assert meta["robot"]["summary"]["name"] == "cbha"
    assert len(meta["robot"]["chambers"]) == 6
    assert meta["robot"]["chambers"][3]["max_pressure_pa"] == 150e3
    assert meta["robot"]["sections"][0]["length_m"] == pytest.approx(0.17)
    assert "[[chamber]]" in meta["spec"]["robot_toml"]
    assert meta["units"]["pressure_p1_pa"] == "Pa" and meta["units"]["payload_kg"] == "kg"
    assert meta["units"]["rod_points_m"] == "m" and meta["units"]["rod_tip_qw"] == "1"
    assert meta["units"]["rod_solve_time_s"] == "s"
    # read back
    data = read_sweep(res.path)
    assert data.complete and data.n_samples == spec.n_samples
    np.testing.assert_array_equal(data.sample_index, np.arange(spec.n_samples))
    P, m = spec.samples(0, spec.n_samples)
    np.testing.assert_array_equal(data.pressures_pa, P)
    np.testing.assert_array_equal(data.payload_kg, m)
    pts = data.points("rod")
    assert pts.shape == (spec.n_samples, 7, 3)
    np.testing.assert_array_equal(pts[:, -1], data.tip_position("rod"))
    assert data.error_models == ("ph-eb",)
    q = data.tip_quaternion("ph-eb")
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    cps = data.control_points("ph-eb")
    assert all(c.shape == (6, 3) for c in cps)
    assert data.control_points("rod") == [None] * spec.n_samples
    with pytest.raises(SweepStoreError, match="model 'fem' not in this sweep"):
        data.points("fem")
    assert res.n_success == {"rod": spec.n_samples, "ph-eb": spec.n_samples}


# ---------------------------------------------------------------------------------------------
# resume, crash safety, locks
# ---------------------------------------------------------------------------------------------
class CountingEvaluator:
    """Toy evaluator that remembers which chunks it evaluated (in-process use)."""

    sweep_id = "counting-toy"

    def __init__(self, fail_at: int | None = None):
        self.seen: list[int] = []
        self.fail_at = fail_at

    def __call__(self, robot, chunk, *, models, n_points):
        if chunk.chunk_id == self.fail_at:
            raise RuntimeError(f"boom at chunk {chunk.chunk_id}")
        self.seen.append(chunk.chunk_id)
        return TOY(robot, chunk, models=models, n_points=n_points)


def test_crash_keeps_finished_chunks_and_resume_completes_identically(tmp_path):
    spec = _fea1_spec()
    out = tmp_path / "s.parquet"
    crashing = CountingEvaluator(fail_at=2)
    with pytest.raises(RuntimeError, match="boom at chunk 2"):
        run_sweep(spec, out=out, evaluator=crashing, progress=False)
    assert crashing.seen == [0, 1]
    partial = read_sweep(out)
    assert not partial.complete
    assert sorted(set(partial.column("chunk_id"))) == [0, 1]
    assert not out.with_name("s.parquet.parts").exists()
    assert not out.with_name("s.parquet.lock").exists()
    again = CountingEvaluator()
    res = run_sweep(spec, out=out, evaluator=again, progress=False)
    assert again.seen == [2]
    assert res.complete and res.n_chunks_skipped == 2 and res.n_chunks_run == 1
    clean = run_sweep(
        spec, out=tmp_path / "clean.parquet", evaluator=CountingEvaluator(), progress=False
    )
    assert _no_times(pq.read_table(out)).equals(_no_times(pq.read_table(clean.path)))
    assert pq.ParquetFile(out).num_row_groups == spec.n_chunks
    # nothing left to do
    idle = CountingEvaluator()
    res = run_sweep(spec, out=out, evaluator=idle, progress=False)
    assert idle.seen == [] and res.n_chunks_run == 0 and res.complete


def test_resume_from_parts_left_by_a_killed_run(tmp_path):
    """A run killed before merging leaves part files: they are used, torn files redone."""
    spec = _fea1_spec()
    out = tmp_path / "s.parquet"
    ev = CountingEvaluator()
    h = spec.spec_hash({"evaluator": ev.sweep_id})
    store = SweepStore(out, spec=spec, spec_hash=h, evaluator=ev.sweep_id)
    store.open()
    robot = spec.robot()
    for cid in (0, 2):
        store.write_chunk(
            cid,
            evaluate_chunk(
                robot, spec.chunk(cid), models=spec.models, n_points=spec.n_points, evaluator=ev
            ),
        )
    parts = out.with_name("s.parquet.parts")
    # parts are written lz4-compressed (read once, by the merge), the merged file zstd
    part0 = pq.ParquetFile(parts / "chunk-000000.parquet").metadata.row_group(0)
    assert {part0.column(j).compression for j in range(part0.num_columns)} == {"LZ4"}
    # as after kill -9: a half-written temporary file, a torn chunk file, the lock of a dead pid
    (parts / "chunk-000001.parquet.tmp").write_bytes(b"PAR1 half")
    (parts / "chunk-000001.parquet").write_bytes(b"not parquet at all")
    store._locked = False
    out.with_name("s.parquet.lock").write_text(
        json.dumps({"pid": _dead_pid(), "host": os.uname().nodename})
    )
    assert not out.exists()
    resumed = CountingEvaluator()
    res = run_sweep(spec, out=out, evaluator=resumed, progress=False)
    assert sorted(resumed.seen) == [1]
    assert res.complete and res.n_chunks_skipped == 2
    assert not parts.exists()
    merged = pq.ParquetFile(out).metadata
    assert {
        merged.row_group(i).column(j).compression
        for i in range(merged.num_row_groups)
        for j in range(merged.num_columns)
    } == {"ZSTD"}
    clean = run_sweep(
        spec, out=tmp_path / "clean.parquet", evaluator=CountingEvaluator(), progress=False
    )
    assert _no_times(pq.read_table(out)).equals(_no_times(pq.read_table(clean.path)))


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_live_lock_is_an_error(tmp_path):
    spec = _fea1_spec()
    out = tmp_path / "s.parquet"
    out.with_name("s.parquet.lock").write_text(
        json.dumps({"pid": os.getpid(), "host": os.uname().nodename})
    )
    with pytest.raises(SweepStoreError, match=f"another sweep \\(pid {os.getpid()}"):
        run_sweep(spec, out=out, evaluator=CountingEvaluator(), progress=False)


def test_different_spec_is_an_error_unless_overwrite(tmp_path):
    out = tmp_path / "s.parquet"
    run_sweep(_fea1_spec(), out=out, evaluator=TOY, progress=False)
    other = _fea1_spec(n_points=11)
    with pytest.raises(SweepStoreError, match=r"different sweep .*n_points"):
        run_sweep(other, out=out, evaluator=TOY, progress=False)
    with pytest.raises(SweepStoreError, match=r"different sweep .*evaluator"):
        run_sweep(_fea1_spec(), out=out, evaluator=CountingEvaluator(), progress=False)
    res = run_sweep(other, out=out, evaluator=TOY, progress=False, overwrite=True)
    assert res.complete and res.n_chunks_skipped == 0
    assert read_sweep(out).spec.n_points == 11


def test_foreign_files_are_not_overwritten_silently(tmp_path):
    spec = _fea1_spec()
    plain = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), plain)
    with pytest.raises(SweepStoreError, match="not a softshape sweep output"):
        run_sweep(spec, out=plain, evaluator=TOY, progress=False)
    junk = tmp_path / "junk.parquet"
    junk.write_text("hello")
    with pytest.raises(SweepStoreError, match="not a readable Parquet file"):
        run_sweep(spec, out=junk, evaluator=TOY, progress=False)
    assert junk.read_text() == "hello"
    with pytest.raises(SweepStoreError, match="not a softshape sweep file"):
        read_sweep(plain)
    with pytest.raises(SweepStoreError, match="no such sweep file"):
        read_sweep(tmp_path / "missing.parquet")
    res = run_sweep(spec, out=plain, evaluator=TOY, progress=False, overwrite=True)
    assert res.complete


def test_store_rejects_a_table_of_another_chunk(tmp_path: Path):
    spec = _fea1_spec()
    store = SweepStore(tmp_path / "s.parquet", spec=spec, spec_hash="x", evaluator="toy")
    store.open()
    try:
        t = evaluate_chunk(
            spec.robot(), spec.chunk(1), models=spec.models, n_points=spec.n_points, evaluator=TOY
        )
        with pytest.raises(SweepStoreError, match="table of chunk 0 has chunk ids"):
            store.write_chunk(0, t)
    finally:
        store.close()


def straight_batch_evaluator(robot, chunk, *, models, n_points):
    """A batch evaluator: fills the columns of the whole chunk at once (a straight robot)."""
    from softshape.sweeps.evaluate import ModelColumns, shape_columns

    m = chunk.n_samples
    s = np.linspace(0.0, robot.length_m, n_points)
    line = robot.base_position_m + s[:, None] * robot.base_tangent
    cols = {}
    for model in models:
        c = ModelColumns.empty(m, n_points)
        c.success[:] = True
        c.nit[:] = 0
        c.points[:] = line
        c.tip[:] = line[-1]
        c.rot[:] = robot.base_rotation
        cols[model] = c
    return shape_columns(cols, models=models, n_points=n_points)


def test_batch_evaluator_contract(tmp_path):
    spec = grid_spec("cbha", "p1=0:150kPa:3", models="rod,ph-eb", n_points=5, chunk_size=2)
    res = run_sweep(
        spec, out=tmp_path / "b.parquet", evaluator=straight_batch_evaluator, progress=False
    )
    data = read_sweep(res.path)
    np.testing.assert_allclose(data.tip_position("rod"), [[0.0, 0.0, 0.3]] * 3, atol=1e-15)
    np.testing.assert_array_equal(data.tip_quaternion("ph-eb"), [[1.0, 0.0, 0.0, 0.0]] * 3)
    np.testing.assert_array_equal(data.error("ph-eb", "max_err_m"), 0.0)
    assert data.metadata["evaluator"].endswith("straight_batch_evaluator")
