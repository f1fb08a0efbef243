"""A batched evaluator of the forward models for sweeps (the default of ``softshape sweep``).

Same columns as :class:`~softshape.sweeps.evaluate.ForwardEvaluator`, computed a chunk at a
time:

- ``rod``: one :func:`~softshape.mechanics.solve_statics` per sample from the solver's own
  start (the distal loads' moments on the unloaded shape), as ``robot.forward`` solves it, on
  set-ups kept for the chunk (:class:`~softshape.mechanics._rod_batch.RodBatch`): the same
  solution as a single call, whatever the chunk and its order.
- ``ph-eb``: the section end poses of every sample at once, in closed form when the robot
  carries no load (vectorised circular arcs) and from the rod solves otherwise (without the
  ``rod`` model: taken from the solver's nodes, no solutions built, ``RodBatch.station_rows``),
  then one batched PH construction (``PHSpline.g1_chain`` on ``(m, n + 1, 3)`` poses) and
  batched points.

The per-sample ``<m>_solve_time_s`` of a batched model is the chunk's time divided by the
number of samples. The two evaluators agree to the rod solver's tolerance (tested).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._geometry import smallest_rotations
from ..curves import PHSpline
from ..curves.ph_spline import _nb_spline_points_batch
from ..mechanics._rod_batch import RodBatch, RodStack
from ..mechanics.rod import intrinsic_curvature
from ..models.arcs import section_end_poses
from ..models.forward import _is_unloaded, arc_plane_normals
from ..models.robot import Robot, load_robot
from ..robots.robot import RobotDescription
from .evaluate import ModelColumns, shape_columns

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

    from .spec import SampleChunk

__all__ = ["BatchEvaluator"]


def _arc_poses(robot: Robot, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Section end positions (m, n + 1, 3), frames (m, n + 1, 3, 3) and arc-plane normals
    (m, n, 3) of the unloaded robot under pressures ``P`` (m, n_chambers)."""
    u = intrinsic_curvature(robot.rod_spec(), P)
    pos, rot = section_end_poses(
        u,
        robot.section_lengths_m,
        base_position_m=robot.base_position_m,
        base_rotation=robot.base_rotation,
    )
    return pos, rot, arc_plane_normals(u, rot)


def _transported_tip_frames(robot: Robot, tangents: np.ndarray) -> np.ndarray:
    """Tip frames of PH-EB shapes (m, 3, 3): the base frame carried section by section by the
    smallest rotation between the section's end tangents (as ``robot.forward(model="ph-eb")``).
    """
    t = tangents / np.linalg.norm(tangents, axis=-1, keepdims=True)
    turns = smallest_rotations(t[:, :-1], t[:, 1:])  # (m, n, 3, 3)
    frame = np.broadcast_to(np.asarray(robot.base_rotation), (turns.shape[0], 3, 3))
    for k in range(turns.shape[1]):
        frame = turns[:, k] @ frame
    return frame


@dataclass(frozen=True, eq=False)
class BatchEvaluator:
    """Evaluate a chunk of samples with batched models (see the module docstring).

    Parameters
    ----------
    gravity : bool
        Whether the robot's self weight acts; a payload's weight always does.
    """

    gravity: bool = True

    @property
    def sweep_id(self) -> str:
        """Identity of the evaluator, part of a sweep file's spec hash."""
        return f"BatchEvaluator(gravity={self.gravity})"

    def __call__(
        self,
        robot: Robot | RobotDescription | str | Path,
        chunk: SampleChunk,
        *,
        models: Sequence[str],
        n_points: int,
    ) -> pa.Table:
        """Output columns of ``chunk`` (one row per sample) for ``models``.

        ``robot`` is a :class:`~softshape.Robot` (or description), a built-in robot name or
        the path of a robot file.
        """
        robot = load_robot(robot)
        m = chunk.n_samples
        P = np.asarray(chunk.pressures_pa, dtype=np.float64).reshape(m, robot.n_chambers)
        payload = np.asarray(chunk.payload_kg, dtype=np.float64)
        records = {model: ModelColumns.empty(m, n_points) for model in models}
        spec = robot.rod_spec()
        loads_of: dict[float, Any] = {}
        unloaded_of: dict[float, bool] = {}
        for x in np.unique(payload):
            loads_of[float(x)] = robot.loads(payload_kg=float(x), gravity=self.gravity).resolved(
                np.asarray(robot.gravity_m_s2)
            )
            unloaded_of[float(x)] = _is_unloaded(robot, loads_of[float(x)])
        unloaded = np.array([unloaded_of[float(x)] for x in payload], dtype=bool)
        need_rod = "rod" in models or ("ph-eb" in models and not unloaded.all())
        br = robot.section_breaks_m
        n = robot.n_sections
        end_pos = np.empty((m, n + 1, 3))
        end_tan = np.empty((m, n + 1, 3))
        rod_ok = np.ones(m, dtype=bool)
        rod_msg = [""] * m
        rod_dt = np.zeros(m)
        if need_rod and "rod" not in models:
            # the PH-EB model needs the section ends of the rod solves only: taken from the
            # solver's nodes without building the solutions (the same floats)
            for x, loads in loads_of.items():
                idx = np.flatnonzero((payload == x) & ~unloaded)
                if idx.size == 0:
                    continue
                t0 = time.perf_counter()
                got = RodBatch(spec, loads).station_rows(P[idx], br)
                rod_dt[idx] = (time.perf_counter() - t0) / idx.size
                end_pos[idx], end_tan[idx] = got.positions_m, got.tangents
                rod_ok[idx] = got.success
                for i, msg in zip(idx.tolist(), got.message, strict=True):
                    rod_msg[i] = msg
        elif need_rod:
            # one batch of rod solves per load set (the payload), set up at once and on grids
            # kept for the chunk; from the solver's own start: on random designs the previous
            # sample's shape is a worse guess (2.8 against 2.0 shootings a sample for cbha)
            sols: list = [None] * m
            for x, loads in loads_of.items():
                idx = np.flatnonzero(payload == x)
                t0 = time.perf_counter()
                for i, sol in zip(idx, RodBatch(spec, loads).solve_rows(P[idx]), strict=True):
                    sols[i] = sol
                rod_dt[idx] = (time.perf_counter() - t0) / idx.size
            for i, sol in enumerate(sols):
                rod_ok[i] = sol.success
                rod_msg[i] = "" if sol.success else sol.message
            stack = RodStack(sols)
            if "ph-eb" in models:
                # the section ends are stations of the solutions: taken exactly, as in forward
                end_pos[:], end_tan[:] = stack.at_stations(br)
            rec = records.get("rod")
            if rec is not None:  # as ``rec.record(i, sol, n_points, dt)`` for every sample
                rec.time_s[:] = rod_dt
                rec.success[:] = rod_ok
                rec.nit[:] = [sol.nit for sol in sols]
                for i in np.flatnonzero(~rod_ok):
                    rec.message[i] = str(rod_msg[i] or "not successful")
                rec.tip[:] = stack.tip_positions
                rec.rot[:] = stack.tip_rotations
                rec.points[:] = stack.points(n_points)
        if "ph-eb" in models:
            rec = records["ph-eb"]
            t0 = time.perf_counter()
            free = np.flatnonzero(unloaded)
            loaded = np.flatnonzero(~unloaded)
            normals = np.zeros((m, n, 3))
            if free.size:
                pos, rot, nrm = _arc_poses(robot, P[free])
                end_pos[free] = pos
                end_tan[free] = rot[:, :, :, 2]
                normals[free] = nrm
                rod_ok[free] = True
                for i in free:
                    rod_msg[i] = ""
            planar = robot.is_planar
            lengths = np.broadcast_to(robot.section_lengths_m, (m, n))
            cp_all = np.empty((m, n, 6, 3))
            arc_all = np.empty((m, n, 6))
            # as robot.forward(model="ph-eb"): unloaded sections are arcs (best planar candidate
            # in each arc's plane), loaded 3D sections take the energy-optimal angles
            groups = [(free, "planar", normals[free] if not planar else None), (loaded, None, None)]
            for idx, rule, nrm in groups:
                if idx.size == 0:
                    continue
                start = None
                if planar:
                    rule, nrm = "planar", robot.bending_plane_normal
                elif rule is None:
                    # the optimum warm-started at the best planar member: the same angles as
                    # the full search of robot.forward (to ~1e-6 rad), independent of the order
                    rule, start = "optimal", "planar"
                sub = PHSpline.g1_chain(
                    end_pos[idx], end_tan[idx], lengths[idx], angles=rule, normal=nrm, start=start
                )
                cp_all[idx] = np.asarray(sub.control_points)
                arc_all[idx] = np.stack([np.asarray(q._arc) for q in sub.sections], axis=-2)
            pts = np.empty((m, n_points, 3))
            _nb_spline_points_batch(
                np.ascontiguousarray(cp_all), np.ascontiguousarray(arc_all), n_points, pts
            )
            cps = cp_all
            dt = (time.perf_counter() - t0) / m
            rec.time_s[:] = dt + np.where(unloaded, 0.0, rod_dt)  # loaded: the rod solve too
            rec.success[:] = rod_ok
            rec.nit[:] = 0
            rec.message[:] = rod_msg
            rec.tip[:] = end_pos[:, -1]
            rec.rot[:] = _transported_tip_frames(robot, end_tan)
            rec.points[:] = pts
            rec.cps[:] = [cps[i].reshape(-1, 3) for i in range(m)]
        return shape_columns(records, models=models, n_points=n_points)
