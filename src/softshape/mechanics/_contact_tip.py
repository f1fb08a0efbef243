"""A push whose tip force the free rod cannot carry as a dead load: the tip held on the surface.

When the contact continuation (``_contact_newton.continuation``) stops because the rod under
its tip contact force, applied as a dead load, reaches its stability limit (the free rod's
dead-load branch folds there), the contact is put inside the shooting system instead: the
unknowns are the base moment and the tip force's magnitude, the conditions the free tip's
moment and a closed gap, the force along the obstacle's normal at the tip. The rod with its tip
held on the surface is stable well beyond the free rod's limit. Used by
:func:`softshape.mechanics.contact.solve_contact_statics`; described in ``docs/contact.md``.
"""

from __future__ import annotations

import numpy as np

from .._status import ContactStatus, RodStatus
from ._contact_newton import Problem, State, summary
from ._grid import _build_grid, _load_setup, _segment_nodes
from ._rod_kernels import NUMBA_KERNELS
from ._shooting import _Shooter
from ._solver import RodSolution, _shot_solution, _station_fields
from ._spec import _section_params
from .loads import Loads, PointLoad

_MAX_NEWTON = 30
_FD_REL = 1e-7  # relative step of the difference quotients of the Jacobian


class _TipShooter:
    """The rod of ``prob`` with a tip force ``lam * normal`` added to its loads: one shooting
    integration per evaluation (simple shooting from the base moment)."""

    def __init__(self, prob: Problem, force_bound: np.ndarray):
        spec = self.spec = prob.spec
        self.prob = prob
        kinv, ustar, ch_a, ch_b = _section_params(spec, prob.P)
        # the grid's step counts are bounded with the largest force expected
        ld = _with_tip_force(prob.loads, force_bound, spec.length_m)
        ls = _load_setup(spec, ld)
        grid = _build_grid(spec, ls, ustar, kinv, prob.rod_tol, None)
        self.shoot = _Shooter(
            spec, grid, kinv, ustar, ch_a, ch_b, 0, _segment_nodes(grid, spec, 1), NUMBA_KERNELS
        )
        self.nb_base = ls.iv_nb - force_bound[None, :]  # the distal force without the tip's
        self.q0 = self.shoot.q0[None, :].copy()

    def __call__(self, m0: np.ndarray, force: np.ndarray):
        """Tip-moment residual (3,) [N m], tip position (3,) [m] and the shooter's measures."""
        sh = self.shoot
        sh.nb = np.ascontiguousarray(self.nb_base + force[None, :])
        out, _step = sh(self.q0, m0[None, :].copy())
        return sh.F.copy(), sh.node_y[-1, 0:3].copy(), out


def _with_tip_force(loads: Loads, force: np.ndarray, length_m: float) -> Loads:
    """``loads`` plus a point force at the tip."""
    return Loads(
        gravity=loads.gravity,
        tip_force=loads.tip_force,
        tip_moment=loads.tip_moment,
        point_loads=(*loads.point_loads, PointLoad(length_m, force=force)),
    )


def _gap(prob: Problem, k: int, p: np.ndarray):
    d, n = prob.obs[k].signed_distance(p[None, :])
    return float(d[0]) - prob.radius, n[0]


def _newton(ts: _TipShooter, k: int, m0, lam, normal, m_scale: float):
    """Newton on ``(m0, lam)`` with the force along ``normal``; ``None`` when it fails."""
    prob = ts.prob
    L = prob.spec.length_m
    scale = np.r_[np.full(3, 1.0 / m_scale), 1.0 / L]
    for _ in range(_MAX_NEWTON):
        r_m, tip, out = ts(m0, lam * normal)
        g, _n = _gap(prob, k, tip)
        r = np.r_[r_m, g] * scale
        if not np.isfinite(r).all() or out[2] == 0.0:
            return None
        if out[1] <= prob.rod_tol and abs(g) <= prob.rod_tol:
            return m0, lam, tip, out
        J = np.empty((4, 4))
        for c in range(4):
            m1, l1 = m0.copy(), lam
            if c < 3:
                h = _FD_REL * m_scale
                m1[c] += h
            else:
                h = _FD_REL * max(abs(lam), 1e-3)
                l1 = lam + h
            rm1, tip1, _o = ts(m1, l1 * normal)
            g1, _n1 = _gap(prob, k, tip1)
            J[:, c] = (np.r_[rm1, g1] * scale - r) / h
        try:
            dz = -np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            return None
        m0 = m0 + dz[:3]
        lam = lam + dz[3]
    return None


def _solve_held(prob: Problem, k: int, m0, lam, normal, m_scale: float):
    """The equilibrium with the tip on obstacle ``k``: Newton with the normal at the tip
    updated until it settles. Returns ``(shooter, m0, lam, normal, out)`` or ``None``."""
    for _ in range(10):
        ts = _TipShooter(prob, 1.5 * max(lam, 1e-3) * normal)
        res = _newton(ts, k, m0, lam, normal, m_scale)
        if res is None or not res[1] > 0.0:
            return None
        m0, lam, tip, out = res
        _g, n_new = _gap(prob, k, tip)
        turned = float(np.linalg.norm(n_new - normal))
        normal = n_new
        if turned <= 1e-10:
            # the shooter's buffers hold this last evaluation
            ts(m0, lam * normal)
            return ts, m0, lam, normal, out
    return None


def tip_held_continuation(prob: Problem, st: State, sol: RodSolution, alpha: float):
    """Continue a dead-load contact continuation that stopped at load factor ``alpha`` with
    one loaded contact, at the tip: the tip held on its obstacle up to the full load.

    Returns ``(st, sol, status, message)`` like the continuation, or ``None`` when the
    state is not a single tip contact (the caller keeps its own outcome).
    """
    L = prob.spec.length_m
    loaded = np.flatnonzero(st.lam > 0.0)
    if sol.segments != 1 or loaded.size != 1 or st.active[loaded[0]][0] < L * (1 - 1e-12):
        return None
    j = int(loaded[0])
    s_tip, k = st.active[j]
    lam, normal = float(st.lam[j]), st.normals[j].copy()
    ei = min(s.youngs_modulus_pa * float(np.min(s.second_moment_m4)) for s in prob.spec.sections)
    m_scale = ei / L
    m0 = sol.m[0].copy()
    step = 0.5 * (1.0 - alpha)
    done = None
    while alpha < 1.0:
        a_try = min(1.0, alpha + step)
        sub = prob.scaled(a_try)
        res = _solve_held(sub, k, m0, lam, normal, m_scale)
        if res is None or np.linalg.norm(res[2] * res[3]) > prob.force_limit:
            step *= 0.5
            if step < 1e-4:
                return (
                    st,
                    sol,
                    ContactStatus.NOT_CONVERGED,
                    (
                        "the tip held on the obstacle did not converge beyond "
                        f"{100 * alpha:.1f} % of the pressures and loads"
                    ),
                )
            continue
        done, alpha = res, a_try
        _ts, m0, lam, normal, _out = res
        step = min(2.0 * step, 1.0 - alpha) if alpha < 1.0 else step
    ts, m0, lam, normal, out = done
    force = lam * normal
    rod = _held_solution(ts, prob, force, out)
    new = State([(s_tip, k)])
    new.lam, new.normals = np.array([lam]), normal[None, :].copy()
    new.ft, new.mode = np.zeros((1, 3)), np.zeros(1, dtype=np.int64)
    new.anchor, new.slip_dir = np.zeros((1, 3)), np.zeros((1, 3))
    new.nit, new.sets = st.nit, st.sets
    return new, rod, ContactStatus.CONVERGED, summary(new) + " (the tip held on the obstacle)"


def _held_solution(ts: _TipShooter, prob: Problem, force: np.ndarray, out) -> RodSolution:
    """The rod solution of the shooter's last evaluation (the tip force as a load)."""
    loads = _with_tip_force(prob.loads, force, prob.spec.length_m)
    return _shot_solution(
        ts.shoot,
        _station_fields(ts.shoot),
        status=RodStatus.CONVERGED,
        message=(
            "converged with the tip held on the obstacle (as a free rod under this dead "
            "tip force the equilibrium is past its stability limit)"
        ),
        out=out,
        nit=0,
        pressures_pa=prob.P,
        loads=loads,
        jacobians=None,
    )
