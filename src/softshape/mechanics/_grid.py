"""The loaded rod on its integration grid: intervals, explicit internal force, step counts.

Everything here depends on the rod and the loads (and, for the step counts, on the pressures),
not on the unknowns of the shooting problem.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import SoftshapeError
from ._rod_setup_kernels import distal_moments_nb
from ._spec import RodSpec
from .loads import Loads

# Auto step rule: steps of an interval = ceil(length * curvature bound / h_theta) with
# h_theta = _STEP_COEF * (tol_m / L) ** 0.25 (RK4: error ~ L (h kappa)^4), clipped below.
_STEP_COEF = 3.0
_STEP_ANGLE_MAX = 0.5  # [rad] never coarser than this
_MIN_STEPS = 2
_LOAD_SCALE_CURV = 1.0
# multiple shooting: one segment while k L <= _KL_SINGLE (k^2 = |n| / EI), else k L / _KL_SEGMENT
_KL_SINGLE = 2.0
_KL_SEGMENT = 0.75
_MAX_STEPS_TOTAL = 200_000


@dataclass
class _LoadSetup:
    """Everything of a (spec, loads) pair that does not depend on the pressures."""

    iv_a: np.ndarray  # (nI,) interval starts [m]
    iv_b: np.ndarray  # (nI,) interval ends [m]
    iv_len: np.ndarray
    iv_sec: np.ndarray  # (nI,) section of each interval
    iv_nb: np.ndarray  # (nI, 3) n(b^-) [N]
    iv_f: np.ndarray  # (nI, 3) mu g [N/m]
    iv_jump: np.ndarray  # (nI, 3) concentrated moment at b (interior) [N m]
    iv_zero: np.ndarray  # (nI, 3) zeros (the unloaded rod's loads)
    m_tip: np.ndarray  # (3,) tip moment incl. point moments at L
    m_bound: np.ndarray  # (nI,) bound of |m| on each interval [N m]
    pt_iv: np.ndarray  # (k,) interval whose start holds point force k (nI for the tip)
    pt_force: np.ndarray  # (k, 3) point forces incl. the tip force
    pt_s: np.ndarray  # (k,) their arc lengths [m]
    moment_sum: np.ndarray  # (3,) all concentrated moments incl. the tip moment
    has_weight: bool
    n_bound0: float  # bound of |n| at the base [N]
    load_moment_scale: float = 0.0  # moment scale of the loads alone [N m] (residual floor)
    steps_input: tuple = ()  # per interval (section, length [m], m_bound [N m]) as floats
    # the grids built on this set-up, by their step counts (a grid is never written)
    grids: dict = field(default_factory=dict, repr=False, compare=False)


def _snap_station(s: float, inner_breaks, known, eps: float) -> float:
    """The arc length ``s`` [m] of a point load moved onto an inner section break or an
    earlier load's arc length within ``eps`` [m] of it (those act at one point)."""
    for bk in inner_breaks:
        if abs(bk - s) <= eps:
            s = float(bk)
    for s_old in known:
        if abs(s_old - s) <= eps:
            s = s_old
    return s


def _load_setup(spec: RodSpec, loads: Loads) -> _LoadSetup:
    cache = loads._cache
    hit = cache.get("rod_setup")
    if hit is not None and hit[0] is spec:
        return hit[1]
    L = spec.length_m
    eps = 1e-12 * L
    g = loads.gravity
    F_tip = loads.tip_force.copy()
    M_tip = loads.tip_moment.copy()
    moment_sum = M_tip.copy()
    pts: dict[float, list[np.ndarray]] = {}
    for i, pl in enumerate(loads.point_loads):
        if pl.s_m > L + eps:
            raise SoftshapeError(
                f"loads.point_loads[{i}].s_m = {pl.s_m:.6g} m: beyond the rod's length "
                f"L = {L:.6g} m"
            )
        if pl.s_m <= eps:
            continue  # acts on the clamp
        moment_sum = moment_sum + pl.moment
        if pl.s_m >= L - eps:
            F_tip = F_tip + pl.force
            M_tip = M_tip + pl.moment
            continue
        s = _snap_station(float(pl.s_m), spec._breaks[1:-1], pts, eps)
        acc = pts.setdefault(s, [np.zeros(3), np.zeros(3)])
        acc[0] = acc[0] + pl.force
        acc[1] = acc[1] + pl.moment
    if pts:
        bps = np.unique(np.concatenate([spec._breaks, np.fromiter(pts.keys(), dtype=float)]))
    else:
        bps = spec._breaks
    n_iv = len(bps) - 1
    iv_a = bps[:-1].copy()
    iv_b = bps[1:].copy()
    lens = iv_b - iv_a
    mid = 0.5 * (iv_a + iv_b)
    iv_sec = np.clip(
        np.searchsorted(spec._breaks, mid, side="right") - 1, 0, spec.n_sections - 1
    ).astype(np.int64)
    mu = spec._sec_mu[iv_sec]
    iv_f = mu[:, None] * g[None, :]
    iv_nb = np.empty((n_iv, 3))
    iv_jump = np.zeros((n_iv, 3))
    m_bound = np.empty(n_iv)
    gn = float(np.linalg.norm(g))
    n_here = F_tip.copy()
    nbound = float(np.linalg.norm(F_tip))
    mbound = float(np.linalg.norm(M_tip))
    pt_iv = [n_iv]
    pt_force = [F_tip]
    for i in range(n_iv - 1, -1, -1):
        iv_nb[i] = n_here
        h = float(lens[i])
        n_a = nbound + gn * float(mu[i]) * h
        mbound += 0.5 * (nbound + n_a) * h
        m_bound[i] = mbound
        n_here = n_here + iv_f[i] * h
        nbound = n_a
        a = float(iv_a[i])
        if i > 0 and a in pts:
            F, M = pts[a]
            n_here = n_here + F
            nbound += float(np.linalg.norm(F))
            mbound += float(np.linalg.norm(M))
            iv_jump[i - 1] = M
            pt_iv.append(i)
            pt_force.append(F)
    setup = _LoadSetup(
        iv_a=iv_a,
        iv_b=iv_b,
        iv_len=lens,
        iv_sec=iv_sec,
        iv_nb=iv_nb,
        iv_f=iv_f,
        iv_jump=iv_jump,
        iv_zero=np.zeros((n_iv, 3)),
        m_tip=M_tip,
        m_bound=m_bound,
        pt_iv=np.array(pt_iv, dtype=np.int64),
        pt_force=np.array(pt_force).reshape(-1, 3),
        pt_s=np.array([L if k == n_iv else float(iv_a[k]) for k in pt_iv]),
        moment_sum=moment_sum,
        has_weight=bool(gn > 0 and np.any(mu > 0)),
        n_bound0=float(nbound),
        load_moment_scale=float(
            np.abs(moment_sum).sum()
            + sum(float(np.abs(F).sum()) for F in pt_force) * L
            + float(np.abs(g).sum()) * float(spec._sec_mu @ spec._sec_len) * L
        ),
        steps_input=tuple(zip(iv_sec.tolist(), lens.tolist(), m_bound.tolist(), strict=True)),
    )
    cache["rod_setup"] = (spec, setup)
    return setup


@dataclass(eq=False)
class _Grid:
    ls: _LoadSetup
    iv_steps: np.ndarray
    iv_first: np.ndarray  # (nI + 1,) node index of each interval start; last = N - 1 (tip)
    node_iv: np.ndarray
    n_nodes: int
    # work arrays of the solves on this grid, reused from solve to solve (``_solver``)
    spare: dict = field(default_factory=dict, repr=False)
    # segment start nodes by segment count (:func:`_segment_nodes`; never written)
    seg_nodes: dict = field(default_factory=dict, repr=False)
    # node index of each point load of ``ls`` (``iv_first[ls.pt_iv]``; never written)
    pt_node: np.ndarray | None = field(default=None, repr=False)
    # ``(spec, args)``: the grid's arguments of the cold-start kernel (``_solver._guess_args``)
    guess_args: tuple | None = field(default=None, repr=False)


#: grids kept per load set-up (different step counts: other tolerances or pressures)
_MAX_GRIDS = 16


def _step_angle(spec: RodSpec, tol_m: float) -> float:
    """The automatic rule's step angle ``h_theta`` [rad] for the tolerance ``tol_m`` [m]."""
    return min(_STEP_ANGLE_MAX, _STEP_COEF * (tol_m / spec.length_m) ** 0.25)


def _step_rule(spec: RodSpec, ustar: np.ndarray, kinv: np.ndarray, tol_m: float) -> tuple:
    """The pressure-dependent constants of the automatic step rule: the step angle
    ``h_theta`` [rad], and per section ``|u*|`` [1/m] and the largest inverse stiffness
    [1/(N m^2)] (lists)."""
    h_theta = _step_angle(spec, tol_m)
    unorm = [math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) for u in ustar.tolist()]
    # positive finite: the same maxima as numpy's, on plain floats
    return h_theta, unorm, [max(row) for row in kinv.tolist()]


def _auto_step_counts(steps_input: tuple, rule: tuple, L: float) -> list[int]:
    """Steps per interval of the automatic rule (``steps_input`` of a :class:`_LoadSetup`,
    ``rule`` of :func:`_step_rule`); a handful of intervals: plain floats."""
    h_theta, unorm, kmax = rule
    counts = []
    for k, length, mb in steps_input:
        ub = unorm[k] + mb * kmax[k]
        ub += _LOAD_SCALE_CURV / L  # the loads vary on the scale of L
        counts.append(max(_MIN_STEPS, math.ceil(length * ub / h_theta)))
    return counts


def _auto_step_counts_rows(
    spec: RodSpec, ls: _LoadSetup, ustar: np.ndarray, kinv: np.ndarray, tol_m: float
) -> np.ndarray:
    """:func:`_step_counts` (automatic rule) of many pressure sets at once, ``ustar``, ``kinv``
    (m, nsec, 3): the same arithmetic elementwise, so the same counts. Returns (m, n_iv) int64;
    raises when a row's total is too large."""
    L = spec.length_m
    h_theta = _step_angle(spec, tol_m)
    unorm = np.sqrt(
        ustar[:, :, 0] * ustar[:, :, 0]
        + ustar[:, :, 1] * ustar[:, :, 1]
        + ustar[:, :, 2] * ustar[:, :, 2]
    )
    kmax = kinv.max(axis=2)
    counts = np.empty((ustar.shape[0], len(ls.steps_input)), dtype=np.int64)
    for i, (k, length, mb) in enumerate(ls.steps_input):
        ub = unorm[:, k] + mb * kmax[:, k]
        ub += _LOAD_SCALE_CURV / L
        counts[:, i] = np.maximum(_MIN_STEPS, np.ceil(length * ub / h_theta))
    total = counts.sum(axis=1)
    bad = np.flatnonzero(total > _MAX_STEPS_TOTAL)
    if bad.size:
        raise _too_many_steps(int(total[bad[0]]), tol_m)
    return counts


def _too_many_steps(total: int, tol_m: float) -> SoftshapeError:
    return SoftshapeError(
        f"tol_m = {tol_m:.3g} m asks for {total} integration steps "
        f"(more than {_MAX_STEPS_TOTAL}); use a looser tolerance or give steps"
    )


def _build_grid(
    spec: RodSpec,
    ls: _LoadSetup,
    ustar: np.ndarray,
    kinv: np.ndarray,
    tol_m: float,
    steps: int | None,
) -> _Grid:
    return _grid_of(ls, _step_counts(spec, ls, ustar, kinv, tol_m, steps))


def _step_counts(
    spec: RodSpec,
    ls: _LoadSetup,
    ustar: np.ndarray,
    kinv: np.ndarray,
    tol_m: float,
    steps: int | None,
) -> tuple[int, ...]:
    """Steps per interval of the grid of :func:`_build_grid` (automatic rule, or ``steps`` per
    section); raises when the total is too large."""
    L = spec.length_m
    if steps is None:
        counts = _auto_step_counts(ls.steps_input, _step_rule(spec, ustar, kinv, tol_m), L)
    else:
        counts = [
            max(1, round(length / spec._sec_len[k] * steps)) for k, length, _ in ls.steps_input
        ]
    total = sum(counts)
    if total > _MAX_STEPS_TOTAL:
        raise _too_many_steps(total, tol_m)
    return tuple(counts)


def _grid_of(ls: _LoadSetup, counts: tuple[int, ...]) -> _Grid:
    """The grid of ``ls`` with ``counts`` steps per interval (kept on ``ls``)."""
    hit = ls.grids.get(counts)
    if hit is not None:
        return hit
    # node index of each interval start, and the interval of each node (Python lists: fewer
    # numpy calls for a handful of intervals)
    first_l = [0]
    node_l: list[int] = []
    for i, c in enumerate(counts):
        first_l.append(first_l[-1] + c + 1)
        node_l += [i] * (c + 1)
    n_nodes = first_l[-1]
    first_l[-1] = n_nodes - 1
    iv_steps = np.array(counts, dtype=np.int64)
    first = np.array(first_l, dtype=np.int64)
    node_iv = np.array(node_l, dtype=np.int64)
    grid = _Grid(ls=ls, iv_steps=iv_steps, iv_first=first, node_iv=node_iv, n_nodes=n_nodes)
    if len(ls.grids) >= _MAX_GRIDS:
        ls.grids.clear()
    ls.grids[counts] = grid
    return grid


def _grid_node_s(grid: _Grid) -> np.ndarray:
    """Arc lengths of the grid nodes [m]."""
    ls = grid.ls
    parts = [ls.iv_a[i] + ls.iv_len[i] * np.arange(n + 1) / n for i, n in enumerate(grid.iv_steps)]
    return np.concatenate(parts)


def _kept_segment_nodes(grid: _Grid, spec: RodSpec, K: int) -> np.ndarray:
    """:func:`_segment_nodes`, kept on the grid (one array per ``K``, shared by the solves on
    the grid: read only)."""
    hit = grid.seg_nodes.get(K)
    if hit is None:
        hit = grid.seg_nodes[K] = _segment_nodes(grid, spec, K)
    return hit


def _segment_nodes(grid: _Grid, spec: RodSpec, K: int) -> np.ndarray:
    """Node indices of the segment starts: node 0, then nodes inside intervals near j L / K."""
    if K <= 1:
        return np.zeros(1, dtype=np.int64)
    ls = grid.ls
    # interior nodes of every interval (plain floats: a few dozen nodes)
    idx: list[int] = []
    s: list[float] = []
    for first, n, a, length in zip(
        grid.iv_first[:-1].tolist(),
        grid.iv_steps.tolist(),
        ls.iv_a.tolist(),
        ls.iv_len.tolist(),
        strict=True,
    ):
        for i in range(1, n):
            idx.append(first + i)
            s.append(a + i / n * length)
    chosen = [0]
    L = spec.length_m
    n_cand = len(idx)
    for j in range(1, K):
        target = j * L / K
        # the nearest of the candidates after the last segment start plus one, the first of
        # equally near ones (``s`` and ``idx`` increase: bisect instead of a scan)
        lb = bisect.bisect_right(idx, chosen[-1] + 1)
        if lb >= n_cand:
            break
        pos = bisect.bisect_left(s, target, lb)
        if pos == n_cand or (pos > lb and abs(s[pos - 1] - target) <= abs(s[pos] - target)):
            pos -= 1
            while pos > lb and s[pos - 1] == s[pos]:
                pos -= 1
        if idx[pos] >= grid.n_nodes - 2:
            break
        chosen.append(idx[pos])
    return np.array(chosen, dtype=np.int64)


def _distal_moments(
    ls: _LoadSetup,
    spec: RodSpec,
    gravity: np.ndarray,
    s_nodes: np.ndarray,
    p_nodes: np.ndarray,
    p_points: np.ndarray,
    idx: np.ndarray,
) -> np.ndarray:
    """Moments ``m(s_j)`` at nodes ``idx`` from the balance of the distal loads on a shape.

    ``m(s) = M_tip + sum_{s_i > s} M_i + sum_{s_i > s} (p_i - p(s)) x F_i
    + int_s^L (p - p(s)) x mu g``; ``p_points`` are the positions of ``ls.pt_force``
    (weight integrated with the trapezoid rule on the nodes). The positions are the first
    three columns of ``p_nodes`` (N, >= 3) and ``p_points`` (k, >= 3). Returns
    ``(len(idx), 3)``.
    """
    out = np.empty((idx.shape[0], 3))
    distal_moments_nb(
        s_nodes,
        p_nodes if p_nodes.flags.c_contiguous else np.ascontiguousarray(p_nodes),
        spec._breaks,
        spec._sec_mu,
        gravity,
        ls.has_weight,
        ls.pt_s,
        p_points if p_points.flags.c_contiguous else np.ascontiguousarray(p_points),
        ls.pt_force,
        ls.iv_b,
        ls.iv_jump,
        ls.m_tip,
        ls.moment_sum,
        idx if idx.dtype == np.int64 else idx.astype(np.int64),
        1e-15 * spec._length,
        out,
    )
    return out


def _n_segments(spec: RodSpec, ls: _LoadSetup, kinv: np.ndarray) -> int:
    """Segments for multiple shooting: perturbations grow like ``exp(k s)``, ``k^2 = |n|/EI``."""
    # a handful of sections: plain floats (positive finite: the same maximum as numpy's)
    bend = 1.0 / max(max(row[0], row[1]) for row in kinv.tolist())
    kL = spec.length_m * math.sqrt(ls.n_bound0 / bend)
    if kL <= _KL_SINGLE:
        return 1
    return math.ceil(kL / _KL_SEGMENT)


def _n_segments_rows(spec: RodSpec, ls: _LoadSetup, kinv: np.ndarray) -> np.ndarray:
    """:func:`_n_segments` of many pressure sets, ``kinv`` (m, nsec, 3): the same arithmetic
    elementwise. Returns (m,) int64."""
    bend = 1.0 / kinv[:, :, 0:2].max(axis=(1, 2))
    kL = spec.length_m * np.sqrt(ls.n_bound0 / bend)
    return np.where(kL <= _KL_SINGLE, 1, np.ceil(kL / _KL_SEGMENT)).astype(np.int64)
