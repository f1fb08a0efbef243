"""Rod solves of one rod under one load set at many pressure sets (the sweeps' rod solves).

:class:`RodBatch` gives for each pressure vector the :class:`RodSolution` of
``solve_statics(spec, P, loads, initial=...)`` with the default options (the same solution,
array for array): the load set-up is made once, and every grid of the batch keeps its
shooter, which a new pressure vector only rebinds to its section parameters.
:class:`RodStack` queries the stations of many solutions at once (points, tips, values at
given stations); :meth:`RodBatch.station_rows` gives those values without building the
solutions. The design is in ``docs/speed.md`` ("Batched rod solves", "The loaded sweep without
rod solutions").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._geometry import quaternion_tangents
from .._status import RodStatus
from .._validation import SoftshapeError, as_finite_float
from ._grid import (
    _auto_step_counts_rows,
    _grid_of,
    _kept_segment_nodes,
    _load_setup,
    _n_segments,
    _n_segments_rows,
    _step_counts,
)
from ._rod_kernels import NUMBA_KERNELS
from ._shooting import _newton, _Shooter
from ._solver import (
    _FIRST_NEWTON,
    DEFAULT_TOL_M,
    RodSolution,
    _residual_floor,
    _residual_floor_rows,
    _solve_shooter,
    _Unloaded,
)
from ._spec import RodSpec, _check_pressure_batch, _section_params, _section_params_rows
from ._stations import _tangent_rate, _uniform_points_flat
from .loads import Loads

__all__ = ["RodBatch", "RodStack", "StationRows"]

_MAX_ITER = 100  # ``solve_statics``'s default budget


@dataclass(frozen=True, eq=False)
class StationRows:
    """Values at given stations of the rod solutions of many pressure vectors
    (:meth:`RodBatch.station_rows`).

    Attributes
    ----------
    positions_m : ndarray, shape (m, k, 3)
        Positions at the stations [m].
    tangents : ndarray, shape (m, k, 3)
        Unit tangents (the frames' third columns) at the stations.
    success : ndarray of bool, shape (m,)
        Whether each solve converged to a stable equilibrium.
    status : ndarray of int, shape (m,)
        Each solve's :class:`~softshape.RodStatus` code (``RodSolution.status``).
    message : list of str
        Each solve's message when it did not succeed, else ``""``.
    residual : ndarray, shape (m,)
        Each solve's shooting residual norm (``RodSolution.residual``).
    nit : ndarray of int, shape (m,)
        Newton iterations of each solve.
    """

    positions_m: np.ndarray
    tangents: np.ndarray
    success: np.ndarray
    status: np.ndarray
    message: list
    residual: np.ndarray
    nit: np.ndarray


class RodBatch:
    """Solves of ``spec`` under ``loads`` (resolved: an explicit gravity) to ``tol_m`` (default
    that of ``solve_statics``), one pressure vector at a time (:meth:`solve`).

    The shooters of all grids met are kept for the life of the object (a chunk of a sweep:
    a few hundred grids of a few hundred nodes at most).
    """

    def __init__(self, spec: RodSpec, loads: Loads, *, tol_m: float = DEFAULT_TOL_M):
        if not isinstance(spec, RodSpec):
            raise SoftshapeError(f"spec = {spec!r}: expected a RodSpec")
        if not isinstance(loads, Loads) or loads.gravity is None:
            raise SoftshapeError(
                f"loads = {loads!r}: expected a softshape.Loads with an explicit gravity"
            )
        self.spec = spec
        self.loads = loads
        self.tol = as_finite_float(tol_m, "tol_m", unit="m", positive=True)
        self.ls = _load_setup(spec, loads)
        self._shooters: dict[tuple, _Shooter] = {}  # by (step counts, segment count)
        # node indices of stations (by their bytes) on each shooter's grid (by its id)
        self._nodes_at: dict[bytes, dict[int, np.ndarray | None]] = {}

    def solve(self, pressures_pa: object, initial: RodSolution | None = None) -> RodSolution:
        """The solution of ``solve_statics(spec, pressures_pa, loads, initial=initial)``."""
        spec, ls, tol = self.spec, self.ls, self.tol
        P = spec.check_pressures(pressures_pa)
        if initial is not None and not isinstance(initial, RodSolution):
            raise SoftshapeError(f"initial = {type(initial).__name__}: expected a RodSolution")
        # the problem on its grid, as ``_solve_statics``
        kinv, ustar, ch_a, ch_b = _section_params(spec, P)
        counts = _step_counts(spec, ls, ustar, kinv, tol, None)
        K = _n_segments(spec, ls, kinv)
        shoot = self._shooter(counts, K, kinv, ustar, ch_a, ch_b)
        rfloor = _residual_floor(spec, self.loads, ls, kinv, ustar)
        return _solve_shooter(shoot, P, self.loads, initial, tol, rfloor, _MAX_ITER, False)

    def solve_rows(self, pressures_pa: object) -> list[RodSolution]:
        """The solutions of :meth:`solve` (from the solver's own start) of every row of
        ``pressures_pa`` (m, n_chambers) [Pa]: the set-up of all rows at once (section
        parameters, step counts, segment counts, residual floors; the same arithmetic)."""
        P, rows = self._rows_setup(pressures_pa)
        if rows is None:  # no chambers: the one parameter set, shared by the solves
            return [self.solve(p) for p in P]
        return [self._solve_row(P[i], row) for i, row in enumerate(rows)]

    def station_rows(self, pressures_pa: object, s_m: object) -> StationRows:
        """Positions and tangents at the arc lengths ``s_m`` (k,) [m] of the solutions of
        :meth:`solve_rows`, without building them.

        The values are those of ``RodStack(solve_rows(P)).at_stations(s_m)``, array for array:
        a solve whose first Newton run converges to a stable equilibrium (nearly all of them)
        gives the nodes at ``s_m`` of its last evaluation when ``s_m`` are nodes of its grid
        (section ends are); any other solve is made in full and queried.
        """
        s = np.asarray(s_m, dtype=np.float64).reshape(-1)
        P, rows = self._rows_setup(pressures_pa)
        m, k = P.shape[0], s.size
        y = np.empty((m, k, 7))
        pos = np.empty((m, k, 3))
        tan = np.empty((m, k, 3))
        full = {}  # row -> its solution (the solves not taken from the nodes)
        success = np.ones(m, dtype=bool)
        status = np.full(m, int(RodStatus.CONVERGED), dtype=np.int64)
        residual = np.empty(m)
        nit = np.zeros(m, dtype=np.int64)
        message = [""] * m
        nodes = self._nodes_at.setdefault(s.tobytes(), {})  # station nodes by shooter
        for i in range(m):
            row = rows[i] if rows is not None else None
            hit = self._first_newton(row, s, nodes) if row is not None else None
            if hit is None:
                full[i] = sol = self._solve_row(P[i], row) if row is not None else self.solve(P[i])
                success[i] = sol.success
                status[i] = int(sol.status)
                residual[i] = sol.residual
                nit[i] = sol.nit
                if not sol.success:
                    message[i] = sol.message
            else:
                y[i], residual[i], nit[i] = hit
        quick = np.ones(m, dtype=bool)
        quick[list(full)] = False
        pos[quick] = y[quick, :, 0:3]
        tan[quick] = quaternion_tangents(y[quick, :, 3:7])
        if full:
            idx = list(full)
            pos[idx], tan[idx] = RodStack(full.values()).at_stations(s)
        return StationRows(
            positions_m=pos,
            tangents=tan,
            success=success,
            status=status,
            message=message,
            residual=residual,
            nit=nit,
        )

    def _rows_setup(self, pressures_pa: object):
        """Checked pressures (m, n_chambers) and each row's set-up ``(counts, K, kinv, ustar,
        ch_a, ch_b, rfloor)`` (``None`` for a rod without chambers)."""
        spec, ls, tol = self.spec, self.ls, self.tol
        P = _check_pressure_batch(spec, pressures_pa)
        if P.ndim != 2:
            raise SoftshapeError(
                f"pressures_pa has shape {P.shape}: expected (m, {spec.n_chambers}), one row of "
                "gauge pressures [Pa] per solve"
            )
        m, nc = P.shape
        if m == 0:
            return P, []
        if nc == 0:
            return P, None
        kinv, ustar, ch_a, ch_b = _section_params_rows(spec, P)
        counts = _auto_step_counts_rows(spec, ls, ustar, kinv, tol).tolist()
        K = _n_segments_rows(spec, ls, kinv).tolist()
        rfloor = _residual_floor_rows(ls, kinv, ustar).tolist()
        rows = [
            (tuple(counts[i]), K[i], kinv[i], ustar[i], ch_a[i], ch_b[i], rfloor[i])
            for i in range(m)
        ]
        return P, rows

    def _solve_row(self, P: np.ndarray, row: tuple) -> RodSolution:
        """The full solve of one row of :meth:`_rows_setup`."""
        counts, K, kinv, ustar, ch_a, ch_b, rfloor = row
        shoot = self._shooter(counts, K, kinv, ustar, ch_a, ch_b)
        return _solve_shooter(shoot, P, self.loads, None, self.tol, rfloor, _MAX_ITER, False)

    def _first_newton(self, row: tuple, s: np.ndarray, nodes: dict):
        """``(nodes (k, 7), residual, nit)`` at the stations ``s`` when the solve of ``row``
        ends with its first Newton run (converged, stable: as ``_solver._solve``), else
        ``None``; ``nodes`` keeps the stations' node indices by shooter."""
        counts, K, kinv, ustar, ch_a, ch_b, rfloor = row
        shoot = self._shooter(counts, K, kinv, ustar, ch_a, ch_b)
        seg_q, seg_m = _Unloaded(shoot).cold_guess(self.loads)
        status, _, _, out, nit = _newton(
            shoot, seg_q, seg_m, self.tol, min(_MAX_ITER, _FIRST_NEWTON), rfloor
        )
        if status != RodStatus.CONVERGED or shoot.unstable_at() is not None:
            return None
        idx = nodes.get(id(shoot), False)
        if idx is False:
            idx = nodes[id(shoot)] = _station_nodes(shoot.node_s, s)
        if idx is None:
            return None
        return shoot.node_y[idx, 0:7], float(out[0]), nit

    def _shooter(self, counts: tuple, K: int, kinv, ustar, ch_a, ch_b) -> _Shooter:
        """The kept shooter of this grid and segment count, bound to these section parameters."""
        key = (counts, K)
        shoot = self._shooters.get(key)
        if shoot is None:
            grid = _grid_of(self.ls, counts)
            seg_node = _kept_segment_nodes(grid, self.spec, int(K))
            shoot = _Shooter(self.spec, grid, kinv, ustar, ch_a, ch_b, 0, seg_node, NUMBA_KERNELS)
            self._shooters[key] = shoot
        else:
            shoot.rebind(kinv, ustar, ch_a, ch_b)
        return shoot


class RodStack:
    """The stations of many solutions concatenated (positions, frames, curvatures), for
    queries on all of them at once.

    Parameters
    ----------
    sols : sequence of RodSolution
    """

    def __init__(self, sols):
        self.sols = list(sols)
        sizes = [len(s.s_m) for s in self.sols]
        self.offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(sizes, out=self.offsets[1:])
        # the solutions on the same stations (the same grid)
        by_nodes: dict[bytes, list[int]] = {}
        for j, s in enumerate(self.sols):
            by_nodes.setdefault(s.s_m.tobytes(), []).append(j)
        self.groups = list(by_nodes.values())
        self.s_m = _rows([s.s_m for s in self.sols], ())
        self.p = _rows([s.p for s in self.sols], (3,))
        self.R = _rows([s.R for s in self.sols], (3, 3))

    @property
    def tip_positions(self) -> np.ndarray:
        """Tip positions (m, 3) [m]."""
        return self.p[self.offsets[1:] - 1]

    @property
    def tip_rotations(self) -> np.ndarray:
        """Tip frames (m, 3, 3)."""
        return self.R[self.offsets[1:] - 1]

    def at_stations(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and tangents (m, k, 3) at arc lengths ``s`` (k,) [m]: the values at the
        stations there (their proximal limits) when ``s`` are stations, else interpolated."""
        m, k = len(self.sols), len(s)
        pos = np.empty((m, k, 3))
        tan = np.empty((m, k, 3))
        for members in self.groups:
            a, b = self.offsets[members[0]], self.offsets[members[0] + 1]
            idx = _station_nodes(self.s_m[a:b], s)
            if idx is not None:
                rows = self.offsets[members, None] + idx
                pos[members] = self.p[rows]
                tan[members] = self.R[rows, :, 2]
            else:
                for j in members:
                    pos[j] = self.sols[j].at(s)
                    tan[j] = self.sols[j].tangents(s)
        return pos, tan

    def points(self, n: int) -> np.ndarray:
        """``points(n)`` of every solution, (m, n, 3) [m]."""
        u = _rows([s.u for s in self.sols], (3,))
        return _uniform_points_flat(
            self.s_m,
            self.p,
            self.R[:, :, 2],
            _tangent_rate(u, self.R),
            self.offsets,
            self.groups,
            int(n),
        )


def _station_nodes(node_s: np.ndarray, s: np.ndarray) -> np.ndarray | None:
    """Indices of the nodes at the stations ``s`` (the first node at each, as
    :meth:`RodStack.at_stations`), or ``None`` if one is not a node."""
    idx = np.minimum(np.searchsorted(node_s, s, side="left"), len(node_s) - 1)
    return idx if np.abs(node_s[idx] - s).max(initial=0.0) <= 1e-12 else None


def _rows(arrays: list[np.ndarray], shape: tuple) -> np.ndarray:
    """The arrays concatenated along their first axis (rows of ``shape``; none: no rows)."""
    return np.concatenate(arrays) if arrays else np.empty((0, *shape))
