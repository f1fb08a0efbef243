"""Rod solves of one rod under one load set at many pressure sets (the sweeps' rod solves).

:class:`RodBatch` gives for each pressure vector the :class:`RodSolution` of
``solve_statics(spec, P, loads, initial=...)`` with the default options (the same solution,
array for array): the load set-up is made once, and every grid of the batch keeps its
shooter, which a new pressure vector only rebinds to its section parameters.
:class:`RodStack` queries the stations of many solutions at once (points, tips, values at
given stations). The design is in ``docs/speed.md`` ("Batched rod solves").
"""

from __future__ import annotations

import numpy as np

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
from ._shooting import _Shooter
from ._solver import (
    DEFAULT_TOL_M,
    RodSolution,
    _residual_floor,
    _residual_floor_rows,
    _solve_shooter,
)
from ._spec import RodSpec, _check_pressure_batch, _section_params, _section_params_rows
from ._stations import _tangent_rate, _uniform_points_flat
from .loads import Loads

__all__ = ["RodBatch", "RodStack"]

_MAX_ITER = 100  # ``solve_statics``'s default budget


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
        spec, ls, tol = self.spec, self.ls, self.tol
        P = _check_pressure_batch(spec, pressures_pa)
        if P.ndim != 2:
            raise SoftshapeError(
                f"pressures_pa has shape {P.shape}: expected (m, {spec.n_chambers}), one row of "
                "gauge pressures [Pa] per solve"
            )
        m, nc = P.shape
        if m == 0:
            return []
        if nc == 0:  # the one parameter set of a rod without chambers, shared by its solves
            return [self.solve(p) for p in P]
        kinv, ustar, ch_a, ch_b = _section_params_rows(spec, P)
        counts = _auto_step_counts_rows(spec, ls, ustar, kinv, tol).tolist()
        K = _n_segments_rows(spec, ls, kinv).tolist()
        rfloor = _residual_floor_rows(ls, kinv, ustar).tolist()
        sols = []
        for i in range(m):
            shoot = self._shooter(tuple(counts[i]), K[i], kinv[i], ustar[i], ch_a[i], ch_b[i])
            sols.append(
                _solve_shooter(shoot, P[i], self.loads, None, tol, rfloor[i], _MAX_ITER, False)
            )
        return sols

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
            own = self.s_m[a:b]
            idx = np.minimum(np.searchsorted(own, s, side="left"), len(own) - 1)
            if np.abs(own[idx] - s).max() <= 1e-12:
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


def _rows(arrays: list[np.ndarray], shape: tuple) -> np.ndarray:
    """The arrays concatenated along their first axis (rows of ``shape``; none: no rows)."""
    return np.concatenate(arrays) if arrays else np.empty((0, *shape))
