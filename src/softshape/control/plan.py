"""Feed-forward planning of the shape controller: pressures and sensor gains at plan nodes.

:func:`build_plan` computes, before a run, the feed-forward pressures of a trajectory at its
keyframes and at intermediate nodes, and (with a sensor) the rod model's shape Jacobians at
the marker arc lengths and their damped pseudo-inverses (``docs/control.md``, section 2).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._status import InverseStatus
from .._validation import SoftshapeError, readonly
from ..curves import CurveWarning, PHSpline
from ..mechanics.rod import solve_statics
from ..models.inverse import inverse
from .trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..mechanics.rod import RodSpec
    from ..models.robot import Robot

__all__ = ["N_SME", "FeedForwardPlan", "PlanSettings", "as_trajectory", "build_plan"]

N_SME = 21
"""Points of the SME evaluation (uniform in arc length)."""


@dataclass(frozen=True, eq=False)
class FeedForwardPlan:
    """Feed-forward pressures of a trajectory on a grid of times (:meth:`Controller.plan`).

    Attributes
    ----------
    trajectory : Trajectory
    times_s : ndarray, shape (G,)
        Node times [s] (keyframes and intermediate times), non-decreasing.
    pressures_pa : ndarray, shape (G, n_chambers)
        Feed-forward pressures [Pa]; NaN at invalid nodes.
    valid : ndarray of bool, shape (G,)
        Whether a node's target was accepted.
    saturated : ndarray of bool, shape (G, n_chambers)
        Chambers at a bound in the feed-forward.
    keyframe : ndarray of int, shape (G,)
        Keyframe index of the segment each node belongs to (0-based).
    messages : tuple of str
        Why nodes were rejected (and other remarks).
    method : str
        Inverse method.
    sensor_arc_lengths_m : ndarray, shape (m,)
        Marker arc lengths the Jacobians are for (empty without a sensor).
    sensor_targets_m : ndarray, shape (G, m, 3)
        Target at the marker arc lengths at every node [m].
    jacobians : ndarray, shape (G, 3 m, n_chambers) or None
        Rod-model shape Jacobians at the markers [m/Pa] (NaN where unavailable).
    gains : ndarray, shape (G, n_chambers, 3 m) or None
        Their damped, range-scaled pseudo-inverses [Pa/m].
    sme_arc_lengths_m : ndarray, shape (21,)
        Arc lengths of the SME evaluation [m].
    sme_targets_m : ndarray, shape (G, 21, 3)
        Target at those arc lengths at every node [m].
    inverse_times_s : ndarray, shape (G,)
        Wall time of each node's inverse [s] (a measure of the planning cost only).
    setup_time_s : float
        Wall time of the whole plan [s].
    """

    trajectory: Trajectory
    times_s: np.ndarray
    pressures_pa: np.ndarray
    valid: np.ndarray
    saturated: np.ndarray
    keyframe: np.ndarray
    messages: tuple[str, ...]
    method: str
    sensor_arc_lengths_m: np.ndarray
    sensor_targets_m: np.ndarray
    jacobians: np.ndarray | None
    gains: np.ndarray | None
    sme_arc_lengths_m: np.ndarray
    sme_targets_m: np.ndarray
    inverse_times_s: np.ndarray
    setup_time_s: float
    _times_list: list = field(default_factory=list, repr=False)

    @property
    def n_nodes(self) -> int:
        """Number of nodes ``G``."""
        return int(self.times_s.size)

    @property
    def n_invalid(self) -> int:
        """Number of rejected nodes."""
        return int(np.count_nonzero(~self.valid))


@dataclass(frozen=True, eq=False)
class PlanSettings:
    """What :func:`build_plan` needs from a controller (validated there).

    Attributes
    ----------
    robot : Robot
    spec : RodSpec
        The robot's rod model.
    loads : Loads
    method : str
        Inverse method.
    target_fit : {"poses", "fit"}
    ff_substeps : int
        Intermediate nodes between two keyframes.
    lo_pa, hi_pa : ndarray, shape (n_chambers,)
        Command bounds [Pa].
    span_pa : ndarray, shape (n_chambers,)
        Range scaling of the pseudo-inverse [Pa].
    damping : float
        Relative Tikhonov damping of the pseudo-inverse.
    sensor_arc_lengths_m : ndarray, shape (m,)
        Marker arc lengths (empty without a sensor) [m].
    """

    robot: Robot
    spec: RodSpec
    loads: Loads
    method: str
    target_fit: str
    ff_substeps: int
    lo_pa: np.ndarray
    hi_pa: np.ndarray
    span_pa: np.ndarray
    damping: float
    sensor_arc_lengths_m: np.ndarray


# ------------------------------------------------------------------------------------------
# linear algebra helpers
# ------------------------------------------------------------------------------------------
def index_weights(s: np.ndarray, L: float, M: int) -> np.ndarray:
    """Matrix ``W (len(s), M)``: target(s) = W @ points, with point i at s = L i / (M - 1)."""
    x = np.clip(np.asarray(s, dtype=np.float64) / L, 0.0, 1.0) * (M - 1)
    i0 = np.minimum(np.floor(x).astype(int), M - 2)
    f = x - i0
    W = np.zeros((x.size, M))
    W[np.arange(x.size), i0] = 1.0 - f
    W[np.arange(x.size), i0 + 1] += f
    return W


def damped_pinv(J: np.ndarray, span: np.ndarray, damping: float) -> np.ndarray:
    """``S (J S)^+`` with Tikhonov damping ``damping * sigma_max`` (``S = diag(span)``)."""
    Js = J * span[None, :]
    U, S, Vt = np.linalg.svd(Js, full_matrices=False)
    if S.size == 0 or not S[0] > 0:
        return np.zeros((J.shape[1], J.shape[0]))
    lam = damping * S[0]
    sinv = S / (S * S + lam * lam)
    return span[:, None] * ((Vt.T * sinv) @ U.T)


def null_directions(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per section: (chamber indices, positive null-space direction) when the chambers'
    moments can cancel (e.g. three bellows at 120 degrees)."""
    out = []
    for k in range(robot.n_sections):
        idx = np.array(robot.chambers_of_section(k), dtype=int)
        if idx.size < 2:
            continue
        D = np.array(
            [robot.chambers[i].psi_m3 * robot.chambers[i].moment_direction[:2] for i in idx]
        ).T  # (2, n)
        _, sv, vt = np.linalg.svd(D, full_matrices=True)
        rank = int(np.sum(sv > 1e-12 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
        null = vt[rank:]
        if null.shape[0] != 1:
            continue
        v = null[0]
        if np.all(v < 0):
            v = -v
        if np.all(v > 1e-9):
            out.append((idx, v / np.max(v)))
    return out


def shift_to_lower_bounds(
    req: np.ndarray, lo: np.ndarray, null: list[tuple[np.ndarray, np.ndarray]]
) -> np.ndarray:
    """Shift (in place) the chambers of each section along its null-space direction
    (:func:`null_directions`) until none is below its lower bound ``lo`` (same moments)."""
    for idx, v in null:
        t = float(np.max((lo[idx] - req[idx]) / v))
        if t > 0.0:
            req[idx] += t * v
    return req


# ------------------------------------------------------------------------------------------
# targets
# ------------------------------------------------------------------------------------------
def as_trajectory(target: object) -> Trajectory:
    """A trajectory, or one target shape as a trajectory of one keyframe."""
    if isinstance(target, Trajectory):
        return target
    try:
        return Trajectory.from_target(target)
    except SoftshapeError:
        raise
    except (TypeError, ValueError) as exc:
        raise SoftshapeError(f"target: {exc}") from None


def _quadratic_at(p: np.ndarray, u: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and derivative at local index ``u`` of the quadratic through ``p[0..2]``
    (points at indices 0, 1, 2, spacing ``h``)."""
    a0, a1, a2 = p
    b1 = a1 - a0
    b2 = a2 - 2.0 * a1 + a0
    pos = a0 + u * b1 + 0.5 * u * (u - 1.0) * b2
    der = (b1 + (u - 0.5) * b2) / h
    return pos, der


def _section_end_poses(robot: Robot, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and unit-free tangents at the section ends of target points ``x (M, 3)``."""
    L = robot.length_m
    M = x.shape[0]
    h = L / (M - 1)
    br = np.asarray(robot.section_breaks_m)
    pos = np.empty((br.size, 3))
    tan = np.empty((br.size, 3))
    pos[0] = robot.base_position_m
    tan[0] = robot.base_tangent
    for k in range(1, br.size):
        u = min(br[k] / h, M - 1.0)  # fractional index
        ests = []
        i_left = min(math.floor(u + 1e-9), M - 1)
        if i_left >= 2:
            ests.append(_quadratic_at(x[i_left - 2 : i_left + 1], u - (i_left - 2), h))
        if k < br.size - 1 and i_left + 3 <= M - 1:
            ests.append(_quadratic_at(x[i_left + 1 : i_left + 4], u - (i_left + 1), h))
        dn = [float(np.linalg.norm(e[1])) for e in ests]
        if not all(d > 1e-9 for d in dn):
            raise SoftshapeError(
                f"target has no tangent at the end of section {k} (repeated points)"
            )
        pos[k] = np.mean([e[0] for e in ests], axis=0)
        tan[k] = np.mean([e[1] / d for e, d in zip(ests, dn, strict=True)], axis=0)
    return pos, tan


def pose_spline(robot: Robot, x: np.ndarray) -> PHSpline:
    """PH spline of the robot's section lengths through the target's section end poses.

    Parameters
    ----------
    robot : Robot
    x : ndarray, shape (M, 3)
        Target points [m], point ``i`` at arc length ``L i / (M - 1)``.

    Returns
    -------
    PHSpline
        At every section end the position and the tangent come from the quadratics through
        the three nearest points on each side (one-sided, so that the curvature jump at a
        section end does not bias them), averaged; at the tip from the last three points; the
        base pose is the robot's. Projected on the bending plane for planar robots.

    Raises
    ------
    SoftshapeError
        A target that does not start at the base or whose poses no PH quintic of the section
        length can join.
    """
    L = robot.length_m
    base = np.asarray(robot.base_position_m)
    gap = float(np.linalg.norm(x[0] - base))
    if gap > 0.05 * L:
        raise SoftshapeError(
            f"target starts {gap * 1e3:.3f} mm from the robot's base: expected points "
            "from the base towards the tip (world frame, m)"
        )
    if x.shape[0] < 7:
        raise SoftshapeError(f"target has {x.shape[0]} points: expected at least 7")
    pos, tan = _section_end_poses(robot, x)
    nrm = robot.bending_plane_normal
    if nrm is not None:
        nv = np.asarray(nrm)
        pos = pos - np.outer((pos - base) @ nv, nv)
        tan = tan - np.outer(tan @ nv, nv)
    norms = np.linalg.norm(tan, axis=1)
    if not np.all(norms > 1e-9):
        raise SoftshapeError("target has a degenerate tangent (repeated points)")
    return PHSpline.g1_chain(
        pos,
        tan / norms[:, None],
        robot.section_lengths_m,
        angles="planar" if nrm is not None else "optimal",
        normal=nrm,
    )


# ------------------------------------------------------------------------------------------
# the plan's stages
# ------------------------------------------------------------------------------------------
def plan_nodes(
    traj: Trajectory, ff_substeps: int
) -> tuple[list[float], list[np.ndarray], list[int]]:
    """Node times, target points and keyframe index: every keyframe, and ``ff_substeps``
    blended targets between two keyframes at distinct times."""
    times: list[float] = []
    pts: list[np.ndarray] = []
    kf: list[int] = []
    T = traj.times_s
    for k in range(traj.n_keyframes):
        times.append(float(T[k]))
        pts.append(np.array(traj.points_m[k]))
        kf.append(k)
        if k + 1 < traj.n_keyframes and T[k + 1] > T[k]:
            for j in range(1, ff_substeps + 1):
                f = j / (ff_substeps + 1)
                times.append(float(T[k] + f * (T[k + 1] - T[k])))
                pts.append(traj.blend(k, k + 1, f))
                kf.append(k)
    return times, pts, kf


def _node_name(times: list[float], kf: list[int], T: np.ndarray, g: int) -> str:
    at_key = g == 0 or kf[g] != kf[g - 1] or times[g] == T[kf[g]]
    return f"keyframe {kf[g] + 1}" + (
        f" at t = {times[g]:g} s" if at_key else f" (interpolated, t = {times[g]:g} s)"
    )


def _node_feed_forward(
    cfg: PlanSettings, x: np.ndarray, where: str, messages: list[str]
) -> tuple[np.ndarray | None, np.ndarray | None, float]:
    """Inverse of one node's target: (pressures, saturated) or (None, None) with a message
    saying why the node is held; and the wall time of the inverse [s]."""
    if not np.all(np.isfinite(x)):
        messages.append(f"{where}: target has non-finite values; held")
        return None, None, 0.0
    nc = cfg.robot.n_chambers
    t0 = time.perf_counter()
    try:
        tgt = pose_spline(cfg.robot, x) if cfg.target_fit == "poses" else x
        res = inverse(
            cfg.robot,
            tgt,
            loads=cfg.loads,
            method=cfg.method,
            allow_short=True,
            evaluate=cfg.method == "optimal",
        )
    except (SoftshapeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        messages.append(f"{where}: target rejected ({exc}); held")
        return None, None, time.perf_counter() - t0
    dt = time.perf_counter() - t0
    p = np.asarray(res.pressures_pa, dtype=np.float64)
    if p.shape != (nc,) or not np.all(np.isfinite(p)):
        messages.append(f"{where}: the inverse gave no finite pressures; held")
        return None, None, dt
    if not res.success and res.status in (
        InverseStatus.UNREACHABLE,
        InverseStatus.PREDICTION_FAILED,
    ):
        messages.append(f"{where}: {res.message}; held")
        return None, None, dt
    if not res.success:
        messages.append(f"{where}: {res.message}")
    if np.any(p < cfg.lo_pa - 1e-6) or np.any(p > cfg.hi_pa + 1e-6):
        messages.append(
            f"{where}: feed-forward {np.round(p / 1e3, 3).tolist()} kPa outside the "
            "driver's bounds; held"
        )
        return None, None, dt
    return np.clip(p, cfg.lo_pa, cfg.hi_pa), np.asarray(res.saturated, dtype=bool), dt


def _sensor_gains(
    cfg: PlanSettings, times: list[float], P: np.ndarray, valid: np.ndarray, messages: list[str]
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Shape Jacobians at the markers and their damped pseudo-inverses at the valid nodes."""
    s_sen = cfg.sensor_arc_lengths_m
    if not s_sen.size:
        return None, None
    G, nc = P.shape
    m3 = 3 * s_sen.size
    jac = np.full((G, m3, nc), np.nan)
    gains = np.zeros((G, nc, m3))
    prev = None
    for g in range(G):
        if not valid[g]:
            continue
        sol = solve_statics(cfg.spec, P[g], cfg.loads, initial=prev, jacobian=True)
        if not sol.success:
            messages.append(
                f"node at t = {times[g]:g} s: rod solve for the Jacobian failed "
                f"({sol.message}); no integral action there"
            )
            continue
        prev = sol
        J = np.asarray(sol.shape_jacobian(s_sen)).reshape(m3, nc)
        jac[g] = J
        gains[g] = damped_pinv(J, cfg.span_pa, cfg.damping)
    return jac, gains


def build_plan(cfg: PlanSettings, target: object) -> FeedForwardPlan:
    """Feed-forward pressures (and sensor gains) of a target or trajectory.

    Parameters
    ----------
    cfg : PlanSettings
    target : Trajectory, PHSpline, Shape or array_like (N, 3)
        A trajectory, or one target shape (points in the world frame [m]).

    Returns
    -------
    FeedForwardPlan
        Invalid nodes are reported, never raised.
    """
    t_setup = time.perf_counter()
    traj = as_trajectory(target)
    times, pts, kf = plan_nodes(traj, cfg.ff_substeps)
    G, nc = len(times), cfg.robot.n_chambers
    P = np.full((G, nc), np.nan)
    valid = np.zeros(G, dtype=bool)
    sat = np.zeros((G, nc), dtype=bool)
    inv_t = np.zeros(G)
    messages: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        for g in range(G):
            where = _node_name(times, kf, traj.times_s, g)
            p, s, inv_t[g] = _node_feed_forward(cfg, pts[g], where, messages)
            if p is not None:
                P[g], sat[g], valid[g] = p, s, True
    L, M = cfg.robot.length_m, traj.n_points
    stacked = np.stack(pts)
    s_sme = np.linspace(0.0, L, N_SME)
    sme_t = np.einsum("sm,gmd->gsd", index_weights(s_sme, L, M), stacked)
    s_sen = cfg.sensor_arc_lengths_m
    W_sen = index_weights(s_sen, L, M) if s_sen.size else np.zeros((0, M))
    sen_t = np.einsum("sm,gmd->gsd", W_sen, stacked)
    jac, gains = _sensor_gains(cfg, times, P, valid, messages)
    return FeedForwardPlan(
        trajectory=traj,
        times_s=readonly(np.asarray(times)),
        pressures_pa=readonly(P),
        valid=readonly(valid, bool),
        saturated=readonly(sat, bool),
        keyframe=np.asarray(kf, dtype=int),
        messages=tuple(messages),
        method=cfg.method,
        sensor_arc_lengths_m=readonly(s_sen),
        sensor_targets_m=readonly(sen_t),
        jacobians=None if jac is None else readonly(jac),
        gains=None if gains is None else readonly(gains),
        sme_arc_lengths_m=readonly(s_sme),
        sme_targets_m=readonly(sme_t),
        inverse_times_s=readonly(inv_t),
        setup_time_s=time.perf_counter() - t_setup,
        _times_list=list(times),
    )
