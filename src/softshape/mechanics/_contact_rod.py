"""The contact Newton's rod solves on a reused grid: point forces at candidate stations.

Each Newton step of the contact statics solves the rod with new contact forces at the same
candidate stations. :class:`ContactRod` keeps, per set of loaded stations, the intervals of the
load set-up (the loaded stations as breaks), and per step count of the grid its shooter; a new
force vector only refills the distal force sums (``iv_nb``, a short loop on plain floats) before the
shooting Newton of the rod solver runs. The set-up equals the rod solver's ``_load_setup`` for
the loads plus those point forces (the same arithmetic, so the same grid and the same solution;
tested against ``_solve_statics``). Used by ``_contact_newton.Problem.solve``; the design is in
``docs/contact.md`` ("Speed").
"""

from __future__ import annotations

import math

import numpy as np

from .._status import RodStatus
from ._grid import (
    _KL_SINGLE,
    _auto_step_counts,
    _build_grid,
    _LoadSetup,
    _segment_nodes,
    _snap_station,
    _step_rule,
)
from ._rod_kernels import NUMBA_KERNELS
from ._shooting import _newton, _Shooter
from ._solver import _outcome_message, _pressure_moment_sum, _shot_solution, _station_fields
from ._spec import RodSpec, _section_params
from .loads import Loads

_NEWTON_BUDGET = 25  # the rod solver's first Newton (``_solver._solve``) with its default budget
_SKIP, _TIP = -2, -1  # a force on the clamp (no effect), a force at the tip
_KEPT_RODS = 8  # rod solves kept per loads object (pressures, rods, tolerances)


def _point_force_sums(F, load_group, n_groups, tip_force, m_tip_norm, lens, mu, iv_f, gn, start):
    """Distal force sums and moment bounds of the rod with point forces: ``_load_setup``'s
    backward pass, the same operations in the same order, on plain floats (a handful of
    intervals; a compiled kernel here would cost seconds of compilation for microseconds).

    ``F`` (k, 3) [N] the point forces (lists), ``load_group`` (k,) the interior point of each
    (``-1`` the tip, ``-2`` the clamp), ``start`` (n_iv,) the interior point at each interval
    start (``-1`` none); ``lens``, ``mu`` (n_iv,), ``iv_f`` (n_iv, 3) as lists. Returns
    ``iv_nb`` (n_iv, 3) [N], ``m_bound`` (n_iv,) [N m], the forces at the load points, the
    tip's first (n_pts, 3) [N], their intervals (n_pts,) and the force bound at the base [N].
    """
    n_iv = len(lens)
    acc = [[0.0, 0.0, 0.0] for _ in range(n_groups)]
    x, y, z = tip_force
    for f, g in zip(F, load_group, strict=True):
        if g == _TIP:
            x, y, z = x + f[0], y + f[1], z + f[2]
        elif g >= 0:
            a = acc[g]
            a[0], a[1], a[2] = a[0] + f[0], a[1] + f[1], a[2] + f[2]
    pt_force = [[x, y, z]]
    pt_iv = [n_iv]
    nbound = math.sqrt(x * x + y * y + z * z)
    mbound = m_tip_norm
    iv_nb = [None] * n_iv
    m_bound = [0.0] * n_iv
    for i in range(n_iv - 1, -1, -1):
        iv_nb[i] = (x, y, z)
        h = lens[i]
        n_a = nbound + gn * mu[i] * h
        mbound += 0.5 * (nbound + n_a) * h
        m_bound[i] = mbound
        fi = iv_f[i]
        x, y, z = x + fi[0] * h, y + fi[1] * h, z + fi[2] * h
        nbound = n_a
        g = start[i]
        if i > 0 and g >= 0:
            a = acc[g]
            x, y, z = x + a[0], y + a[1], z + a[2]
            nbound += math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
            pt_force.append(a)
            pt_iv.append(i)
    return iv_nb, m_bound, pt_force, pt_iv, nbound


class _Intervals:
    """The intervals of the rod with point loads at fixed arc lengths (``_load_setup``'s
    grouping: a load on the clamp does nothing, one at the tip adds to the tip force, loads
    within ``1e-12 L`` of a section break or of each other act at one point)."""

    def __init__(self, spec: RodSpec, gravity: np.ndarray, s_loads: tuple):
        L = spec.length_m
        eps = 1e-12 * L
        keys: list[float] = []
        group = []
        for s in s_loads:
            if s <= eps:
                group.append(_SKIP)
                continue
            if s >= L - eps:
                group.append(_TIP)
                continue
            s = _snap_station(s, spec._breaks[1:-1], keys, eps)
            if s not in keys:
                keys.append(s)
            group.append(keys.index(s))
        self.load_group = np.array(group, dtype=np.int64)
        self.n_groups = len(keys)
        if keys:  # sorted, each once (``np.unique`` of a handful of floats)
            bps = np.array(sorted(set(spec._breaks.tolist() + keys)), dtype=float)
        else:
            bps = spec._breaks
        self.iv_a = bps[:-1].copy()
        self.iv_b = bps[1:].copy()
        self.lens = self.iv_b - self.iv_a
        mid = 0.5 * (self.iv_a + self.iv_b)
        self.iv_sec = np.clip(
            np.searchsorted(spec._breaks, mid, side="right") - 1, 0, spec.n_sections - 1
        ).astype(np.int64)
        self.mu = spec._sec_mu[self.iv_sec]
        self.iv_f = self.mu[:, None] * gravity[None, :]
        where = {s: g for g, s in enumerate(keys)}
        self.start_group = np.array(
            [where.get(float(a), -1) for a in self.iv_a.tolist()], dtype=np.int64
        )
        n_iv = len(self.iv_a)
        self.iv_jump = np.zeros((n_iv, 3))
        self.iv_zero = np.zeros((n_iv, 3))
        self.has_weight = bool(float(np.linalg.norm(gravity)) > 0 and np.any(self.mu > 0))
        self.sec_list = self.iv_sec.tolist()
        self.group_list = self.load_group.tolist()
        self.start_list = self.start_group.tolist()
        self.mu_list = self.mu.tolist()
        self.f_list = self.iv_f.tolist()
        self.len_list = self.lens.tolist()
        self.shooters: dict[tuple, _Shooter] = {}  # by the grid's step counts


class ContactRod:
    """Rod solves of one contact problem (rod, pressures, loads without point loads) with
    point forces at candidate stations, warm-started from a base moment.

    ``solve`` returns the :class:`RodSolution` that ``_solve_statics`` gives for the loads plus
    the point forces when its first Newton converges to a stable equilibrium, else ``None``
    (the caller then runs the rod solver, with its load continuation).
    """

    def __init__(self, spec: RodSpec, P: np.ndarray, loads: Loads, tol_m: float):
        self.spec, self.P, self.loads, self.tol = spec, P, loads, tol_m
        self.kinv, self.ustar, self.ch_a, self.ch_b = _section_params(spec, P)
        g = loads.gravity
        self.gn = float(np.linalg.norm(g))
        self.m_tip = loads.tip_moment.copy()
        self.m_tip_norm = float(np.linalg.norm(self.m_tip))
        self.tip_list = loads.tip_force.tolist()
        self.g_abs = float(np.abs(g).sum()) * float(spec._sec_mu @ spec._sec_len)
        self._intervals: dict[tuple, _Intervals] = {}
        # the pressure-dependent constants of the rod solver's grid rule (``_build_grid``), of
        # its segment count (``_n_segments``) and residual floor (``_residual_floor``)
        self.L = spec.length_m
        self.rule = _step_rule(spec, self.ustar, self.kinv, tol_m)
        self.bend = 1.0 / float(np.maximum.reduce(self.kinv[:, 0:2], axis=None))
        self.m_abs = np.abs(self.m_tip).sum()
        self.rfloor_sum = _pressure_moment_sum(self.ustar, self.kinv)

    @classmethod
    def take(cls, spec: RodSpec, P: np.ndarray, loads: Loads, tol_m: float) -> ContactRod:
        """The rod solves of an earlier contact solve of this rod, pressures, loads and
        tolerance handed back with :meth:`give_back` (kept with ``loads``), else new ones.
        Taken out of the store while in use: a solve in another thread makes its own."""
        key = (spec, tuple(P.tolist()), tol_m)
        store = loads._cache.get("contact_rods")
        rod = store.pop(key, None) if store is not None else None
        return rod if rod is not None else cls(spec, P, loads, tol_m)

    def give_back(self) -> None:
        """Keep these rod solves with their loads for the next contact solve (:meth:`take`)."""
        store = self.loads._cache.setdefault("contact_rods", {})
        if len(store) >= _KEPT_RODS:
            store.clear()
        store[(self.spec, tuple(self.P.tolist()), self.tol)] = self

    @staticmethod
    def applies(loads: Loads) -> bool:
        """Whether the lean path covers these loads (no point loads of their own)."""
        return not loads.point_loads

    def _intervals_of(self, s_loads: tuple) -> _Intervals:
        iv = self._intervals.get(s_loads)
        if iv is None:
            if len(self._intervals) > 64:
                self._intervals.clear()
            iv = self._intervals[s_loads] = _Intervals(self.spec, self.loads.gravity, s_loads)
        return iv

    def _force_sums(self, iv: _Intervals, F: np.ndarray) -> tuple:
        """:func:`_point_force_sums` of the point forces ``F`` (k, 3) [N] on ``iv``."""
        return _point_force_sums(
            np.asarray(F, dtype=float).reshape(-1, 3).tolist(),
            iv.group_list,
            iv.n_groups,
            self.tip_list,
            self.m_tip_norm,
            iv.len_list,
            iv.mu_list,
            iv.f_list,
            self.gn,
            iv.start_list,
        )

    def setup(self, s_loads: tuple, F: np.ndarray) -> tuple[_LoadSetup, _Intervals]:
        """The rod solver's load set-up of the loads plus point forces ``F`` (k, 3) [N] at arc
        lengths ``s_loads`` (k,) [m]."""
        iv = self._intervals_of(s_loads)
        n_iv = len(iv.iv_a)
        nb, mb, pf, piv, nbound0 = self._force_sums(iv, F)
        iv_nb = np.array(nb)
        m_bound = np.array(mb)
        pt_force = np.array(pf)
        pt_iv = np.array(piv, dtype=np.int64)
        L = self.spec.length_m
        iv_a = iv.iv_a
        moment_sum = self.m_tip.copy()
        ls = _LoadSetup(
            iv_a=iv_a,
            iv_b=iv.iv_b,
            iv_len=iv.lens,
            iv_sec=iv.iv_sec,
            iv_nb=iv_nb,
            iv_f=iv.iv_f,
            iv_jump=iv.iv_jump,
            iv_zero=iv.iv_zero,
            m_tip=self.m_tip,
            m_bound=m_bound,
            pt_iv=pt_iv,
            pt_force=pt_force,
            pt_s=np.where(pt_iv == n_iv, L, iv_a[np.minimum(pt_iv, n_iv - 1)]),
            moment_sum=moment_sum,
            has_weight=iv.has_weight,
            n_bound0=float(nbound0),
            load_moment_scale=float(
                np.abs(moment_sum).sum()
                + sum(float(np.abs(f).sum()) for f in pt_force) * L
                + self.g_abs * L
            ),
            steps_input=tuple(zip(iv.sec_list, iv.len_list, mb, strict=True)),
        )
        return ls, iv

    def solve(self, s_loads: tuple, F: np.ndarray, m0: np.ndarray, loads: Loads):
        """The rod with point forces ``F`` (k, 3) [N] at ``s_loads`` (k,) [m] (``loads``: the
        problem's loads plus those forces, kept with the solution), from the base moment
        ``m0`` (3,) [N m]; ``None`` when the first Newton does not reach a stable equilibrium or
        the rod needs multiple shooting."""
        spec, kinv, ustar, L = self.spec, self.kinv, self.ustar, self.L
        iv = self._intervals_of(s_loads)
        # the set-up's force sums and bounds only (``setup`` builds all of it for a new grid)
        nb, mb, pf, _piv, nbound0 = self._force_sums(iv, F)
        if not L * math.sqrt(nbound0 / self.bend) <= _KL_SINGLE:  # ``_n_segments(...) != 1``
            return None
        steps_input = zip(iv.sec_list, iv.len_list, mb, strict=True)
        key = tuple(_auto_step_counts(steps_input, self.rule, L))
        shoot = iv.shooters.get(key)
        if shoot is None:
            ls, _iv = self.setup(s_loads, F)
            grid = _build_grid(spec, ls, ustar, kinv, self.tol, None)
            shoot = _Shooter(
                spec,
                grid,
                kinv,
                ustar,
                self.ch_a,
                self.ch_b,
                0,
                _segment_nodes(grid, spec, 1),
                NUMBA_KERNELS,
            )
            iv.shooters[key] = shoot
        # the forces change the distal force sums only (the shooter reads them at lambda 1;
        # of its set-up ``shoot.ls`` it reads the intervals, the same for these stations)
        shoot.nb = np.array(nb)
        shoot.nfev = 0
        # ``_residual_floor`` of the set-up's ``load_moment_scale``, the same arithmetic
        lms = self.m_abs + sum(abs(f[0]) + abs(f[1]) + abs(f[2]) for f in pf) * L + self.g_abs * L
        rfloor = 1e-13 * max(float(lms) + self.rfloor_sum, 1e-300)
        seg_q = shoot.q0[None, :].copy()
        seg_m = np.ascontiguousarray(m0, dtype=float).reshape(1, 3).copy()
        status, seg_q, seg_m, out, nit = _newton(
            shoot, seg_q, seg_m, self.tol, _NEWTON_BUDGET, rfloor
        )
        if status != RodStatus.CONVERGED or shoot.unstable_at() is not None:
            return None
        message = _outcome_message(status, "", nit, 100, None, out)
        return _shot_solution(
            shoot,
            _station_fields(shoot),
            status=status,
            message=message,
            out=out,
            nit=int(nit),
            pressures_pa=self.P,
            loads=loads,
            jacobians=None,
        )
