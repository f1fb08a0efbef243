"""The iterations of the contact statics: candidate stations, Newton on the contact forces
(one linear complementarity problem of the linearised rod per step), the load continuation.

Used by :func:`softshape.mechanics.contact.solve_contact_statics`; the method is described in
``docs/contact.md`` ("Method").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._status import ContactStatus
from .._validation import SoftshapeError
from ._contact_kernels import hermite_positions_nb, new_candidates_nb, violation_nb
from ._contact_rod import ContactRod
from ._contact_step import FREE, STICK, _Unstable, newton_target, refresh_slip
from ._solver import RodSolution, _solve_statics
from .loads import Loads

#: modes of a candidate station
_ANGLE_TOL = 1e-6  # [rad] the force direction has settled
_FORCE_LIMIT = 100.0  # [EI/L^2] largest contact force tried
#: [L^3/EI] the tangential compliance of a stuck contact (``docs/contact.md``, "Friction"):
#: its elastic slide stays within the contact tolerance 1e-6 L up to forces of 10 EI/L^2
STICK_COMPLIANCE = 1e-7
_NO_CDIAG = np.zeros(0)
_NO_FORCES = np.zeros((0, 3))  # never written


def positions(sol: RodSolution, s: np.ndarray) -> np.ndarray:
    """Centreline positions (Q, 3) [m] of ``sol`` at arc lengths ``s`` (Q,) within [0, L]
    (``sol.at`` compiled)."""
    sq = np.ascontiguousarray(s, dtype=float)
    out = np.empty((sq.shape[0], 3))
    hermite_positions_nb(sol.s_m, sol.p, sol.R, sol.u, sq, out)
    return out


def gaps(obs, pts: np.ndarray, radius: float):
    """Gaps (n_obs, N) [m] and outward normals (n_obs, N, 3) of points ``pts`` (N, 3)."""
    g = np.empty((len(obs), len(pts)))
    nrm = np.empty((len(obs), len(pts), 3))
    for k, ob in enumerate(obs):
        if pts.ndim == 2:  # in place
            ob._distance_into(pts, g[k], nrm[k])
            g[k] -= radius
            continue
        d, n = ob._distance(pts)
        g[k] = d - radius
        nrm[k] = n
    return g, nrm


@dataclass
class State:
    """The candidate stations ``(s, obstacle)`` and the forces the rod was solved with.

    ``lam`` (M,) normal force magnitudes [N] along ``normals`` (M, 3); ``ft`` (M, 3) the
    tangential (friction) forces [N]; ``mode`` (M,) FREE (frictionless unilateral), STICK
    (the material point held at ``anchor`` (M, 3) [m]) or SLIP (friction ``mu lam`` along
    ``slip_dir`` (M, 3)).
    """

    active: list = field(default_factory=list)
    lam: np.ndarray = field(default_factory=lambda: np.zeros(0))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    ft: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    mode: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    anchor: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    slip_dir: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    nit: int = 0
    sets: int = 0
    _index: tuple | None = field(default=None, repr=False)  # Problem.station_index's

    def copy(self) -> State:
        out = State(
            list(self.active),
            self.lam.copy(),
            self.normals.copy(),
            self.ft.copy(),
            self.mode.copy(),
            self.anchor.copy(),
            self.slip_dir.copy(),
        )
        out._index = self._index
        return out

    def with_forces(self, lam: np.ndarray, normals: np.ndarray, ft: np.ndarray) -> State:
        """A copy with the forces ``lam``, ``normals``, ``ft`` (taken, not copied)."""
        out = State(
            list(self.active),
            lam,
            normals,
            ft,
            self.mode.copy(),
            self.anchor.copy(),
            self.slip_dir.copy(),
        )
        out._index = self._index
        return out

    def forces(self) -> np.ndarray:
        """Contact forces on the rod (M, 3) [N]."""
        return self.lam[:, None] * self.normals + self.ft

    def append(self, add: list, normals: np.ndarray, at=None) -> None:
        """Add free candidates (appended: earlier rows of the compliance stay valid).

        ``at``, when the candidates are check stations: ``(s_check, j, k)``, the check
        stations, the index (k,) of each added one among them and its obstacle (k,) (int64),
        which extend the station index (``Problem.station_index``) instead of dropping it."""
        k = len(add)
        hit = self._index
        if at is None or (self.active and (hit is None or hit[1] is None or hit[0] is not at[0])):
            self._index = None
        elif self.active:
            self._index = (at[0], np.concatenate([hit[1], at[1]]), np.concatenate([hit[2], at[2]]))
        else:
            self._index = (at[0], at[1].copy(), at[2].copy())
        self.active.extend(add)
        self.lam = np.concatenate([self.lam, np.zeros(k)])
        self.normals = np.concatenate([self.normals, normals])
        self.ft = np.concatenate([self.ft, np.zeros((k, 3))])
        self.mode = np.concatenate([self.mode, np.zeros(k, dtype=np.int64)])
        self.anchor = np.concatenate([self.anchor, np.zeros((k, 3))])
        self.slip_dir = np.concatenate([self.slip_dir, np.zeros((k, 3))])

    def keep(self, idx) -> None:
        idx = np.asarray(idx, dtype=np.int64)
        hit = self._index
        if hit is not None and hit[1] is not None:
            self._index = (hit[0], hit[1].take(idx), hit[2].take(idx))
        else:
            self._index = None
        self.active = [self.active[i] for i in idx.tolist()]
        for name in ("lam", "normals", "ft", "mode", "anchor", "slip_dir"):
            setattr(self, name, getattr(self, name).take(idx, axis=0))


def _with_base_moment(initial: RodSolution, m0: np.ndarray, ld: Loads) -> RodSolution:
    """``initial`` with base moment ``m0`` and loads ``ld``: a warm start for ``ld``."""
    m = initial.m.copy()
    m[0] = m0
    values = dict(initial.__dict__)
    values.update(m=m, loads=ld, jacobians=None, _cache={})
    return RodSolution._trusted(values)


def _stations(spec, loads: Loads, n_check: int):
    """The check stations (n_check,) [m], the coarse ones among them (indices) and the largest
    contact force tried [N] of a rod, kept with ``loads`` (never written)."""
    store = loads._cache.setdefault("contact_stations", {})
    hit = store.get((spec, n_check))
    if hit is None:
        L = spec.length_m
        s_check = np.linspace(0.0, L, n_check + 1)[1:]
        coarse = list(range(3, n_check, 4))
        if coarse[-1] != n_check - 1:
            coarse.append(n_check - 1)
        ei = min(s.youngs_modulus_pa * float(np.min(s.second_moment_m4)) for s in spec.sections)
        force_limit = _FORCE_LIMIT * ei / L**2  # [N] far beyond what bends the rod
        if len(store) >= 8:
            store.clear()
        hit = store[(spec, n_check)] = (s_check, np.array(coarse, dtype=np.int64), force_limit)
    return hit


def stick_compliance(spec) -> float:
    """The tangential compliance [m/N] of a stuck contact on the rod ``spec``:
    ``STICK_COMPLIANCE L^3 / EI``, EI the smallest bending stiffness of its sections."""
    ei = min(s.youngs_modulus_pa * float(np.min(s.second_moment_m4)) for s in spec.sections)
    return STICK_COMPLIANCE * spec.length_m**3 / ei


class Problem:
    """The fixed data of one contact solve and its rod solves (counted)."""

    def __init__(
        self, spec, P, loads, obs, radius, tol, rod_tol, n_check, friction=0.0, stick_c=None
    ):
        self.spec, self.P, self.loads, self.obs = spec, P, loads, obs
        self.radius, self.tol, self.rod_tol = radius, tol, rod_tol
        self.friction = friction
        self.s_check, self.coarse, self.force_limit = _stations(spec, loads, n_check)
        # [m/N] the tangential compliance of a stuck contact
        if stick_c is None:
            stick_c = stick_compliance(spec) if friction > 0.0 else 0.0
        self.stick_c = stick_c
        self.n_check = n_check
        self.nfev = 0
        self.snapped = False  # a slipping contact snapped in a step of these loads (friction)
        self._kinv = None
        # the linear response of the base moment about the last linearised rod: (solution,
        # station arc lengths (a list of M), forces (M, 3) [N], d m(0) / d F (M, 3, 3) [m],
        # the compliance blocks (3M, 3M) [m/N])
        self._base_response = None
        self._rod = None  # the lean rod solves (``_contact_rod.ContactRod``), on first use

    def scaled(self, alpha: float) -> Problem:
        return Problem(
            self.spec,
            self.P * alpha,
            self.loads.scaled(alpha),
            self.obs,
            self.radius,
            self.tol,
            self.rod_tol,
            self.n_check,
            self.friction,
            self.stick_c,
        )

    def release(self) -> None:
        """Hand the lean rod solves on to the next contact solve of these loads."""
        if self._rod is not None:
            self._rod.give_back()
            self._rod = None

    def solve_plain(self, initial) -> RodSolution:
        self.nfev += 1
        return _solve_statics(self.spec, self.P, self.loads, tol_m=self.rod_tol, initial=initial)

    def solve_free(self) -> RodSolution:
        """The rod without contact forces: ``solve_statics`` from its own start (checked
        arguments). Without any load that start is the zero base moment (the moment balance of
        no loads on the unloaded shape), which the lean rod solves take directly: the same
        solution, without integrating the unloaded shape or building the grid again."""
        self.nfev += 1
        ld = self.loads
        if not (ld.point_loads or ld.gravity.any() or ld.tip_force.any() or ld.tip_moment.any()):
            if self._rod is None:
                self._rod = ContactRod.take(self.spec, self.P, ld, self.rod_tol)
            sol = self._rod.solve((), _NO_FORCES, np.zeros(3), ld)
            if sol is not None:
                return sol
        return _solve_statics(self.spec, self.P, ld, tol_m=self.rod_tol)

    def solve(self, st: State, initial) -> RodSolution:
        """The rod with the contact forces of ``st`` as dead point loads."""
        F = st.forces()
        big = float(np.sqrt(np.add.reduce(F * F, axis=1)).max(initial=0.0))  # the rows' norms
        if big > self.force_limit:
            raise _Unstable(
                f"a contact force of {big:.4g} N, beyond {_FORCE_LIMIT:g} EI/L^2 "
                f"({self.force_limit:.4g} N): the contact set cannot hold the rod"
            )
        on = (F != 0.0).any(axis=1).nonzero()[0]
        s_on = [st.active[j][0] for j in on.tolist()]
        F_on = F[on]
        ld = self.loads._with_point_forces(s_on, F_on)
        self.nfev += 1
        m0 = self._predicted_moment(initial, st, F)
        try:
            if m0 is not None and ContactRod.applies(self.loads):
                if self._rod is None:
                    self._rod = ContactRod.take(self.spec, self.P, self.loads, self.rod_tol)
                sol = self._rod.solve(tuple(s_on), F_on, m0, ld)
                if sol is not None:
                    return sol
            if m0 is not None:
                initial = _with_base_moment(initial, m0, ld)
            return _solve_statics(self.spec, self.P, ld, tol_m=self.rod_tol, initial=initial)
        except SoftshapeError as exc:  # forces so large that the grid cannot resolve them
            raise _Unstable(str(exc)) from None

    def _predicted_moment(self, initial, st: State, F: np.ndarray):
        """The base moment (3,) [N m] of ``initial`` moved by the linear response to the change
        of the contact forces (a single-segment solution linearised last), as a warm start;
        else None."""
        hit = self._base_response
        if hit is None or hit[0] is not initial or initial.segments != 1:
            return None
        _sol, s_lin, F_lin, dm0, G2 = hit
        if [a[0] for a in st.active] != s_lin:
            return None
        dF = F - F_lin
        if self.friction != 0.0:
            return initial.m[0] + np.einsum("jac,jc->a", dm0, dF)
        # without friction also the moment of the force changes about the points they move
        # (``dp = G dF``): the second-order term of the moment balance of point loads, a closer
        # start when the forces change much (the first step from the free rod)
        dl = dF.tolist()
        on = [j for j, f in enumerate(dl) if f[0] or f[1] or f[2]]
        if len(on) > 3:
            m0 = initial.m[0] + np.einsum("jac,jc->a", dm0, dF)
            # (sum_j dp_j x dF_j from the antisymmetric part of sum_j dp_j dF_j^T)
            a = ((G2 @ dF.reshape(-1)).reshape(-1, 3).T @ dF).tolist()
            m0 += np.array([a[1][2] - a[2][1], a[2][0] - a[0][2], a[0][1] - a[1][0]])
            return m0
        x, y, z = initial.m[0].tolist()  # a few changed stations: plain floats
        for j in on:
            f = dl[j]
            (d0, d1, d2) = dm0[j].tolist()
            x += d0[0] * f[0] + d0[1] * f[1] + d0[2] * f[2]
            y += d1[0] * f[0] + d1[1] * f[1] + d1[2] * f[2]
            z += d2[0] * f[0] + d2[1] * f[1] + d2[2] * f[2]
            p0 = p1 = p2 = 0.0
            for k in on:
                e = dl[k]
                (g0, g1, g2) = G2[3 * j : 3 * j + 3, 3 * k : 3 * k + 3].tolist()
                p0 += g0[0] * e[0] + g0[1] * e[1] + g0[2] * e[2]
                p1 += g1[0] * e[0] + g1[1] * e[1] + g1[2] * e[2]
                p2 += g2[0] * e[0] + g2[1] * e[1] + g2[2] * e[2]
            x += p1 * f[2] - p2 * f[1]
            y += p2 * f[0] - p0 * f[2]
            z += p0 * f[1] - p1 * f[0]
        return np.array([x, y, z])

    def query(self, sol, st: State):
        """Gaps (M,) [m], normals (M, 3) and positions (M, 3) [m] of the candidates (looked up
        in the check stations' fields when every candidate is a check station)."""
        M = len(st.active)
        if not M:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        j, ks = self.station_index(st)
        if j is not None:
            dg, dn, dp = self._check_fields(sol)
            # ``take`` on the flat (obstacle, station) index: ``dg[ks, j]`` etc., faster
            at = j if len(self.obs) == 1 else ks * self.n_check + j
            return (
                dg.reshape(-1).take(at),
                dn.reshape(-1, 3).take(at, axis=0),
                dp.take(j, axis=0),
            )
        g = np.zeros(M)
        nrm = np.zeros((M, 3))
        s = np.array([a[0] for a in st.active])
        pts = positions(sol, s)
        for k in np.unique(ks):
            sel = ks == k
            d, n = self.obs[k]._distance(pts[sel])
            g[sel] = d - self.radius
            nrm[sel] = n
        return g, nrm, pts

    def station_index(self, st: State):
        """The check-station index (M,) of each candidate (None unless every candidate is a
        check station) and its obstacle (M,), kept with ``st`` until its set changes."""
        hit = st._index
        if hit is None or hit[0] is not self.s_check:
            # a few dozen candidates: plain floats (``round`` is ``np.rint``: half to even)
            s = [a[0] for a in st.active]
            ks = np.array([a[1] for a in st.active], dtype=np.int64)
            h, n = float(self.s_check[0]), self.n_check
            jl = [round(x / h) - 1 for x in s]
            ok = min(jl) >= 0 and max(jl) < n
            if ok:
                sc = self.s_check
                ok = all(float(sc[jj]) == x for jj, x in zip(jl, s, strict=True))
            hit = (self.s_check, np.array(jl, dtype=np.int64) if ok else None, ks)
            st._index = hit
        return hit[1], hit[2]

    def taken(self, st: State) -> np.ndarray:
        """The check stations (n_obs, n_check) nearest to a candidate of ``st``."""
        out = np.zeros((len(self.obs), self.n_check), dtype=np.bool_)
        if not st.active:
            return out
        j, ks = self.station_index(st)
        if j is None:
            a = np.array(st.active, dtype=float)
            j = np.rint(a[:, 0] / self.s_check[0]).astype(np.int64) - 1
            ok = (j >= 0) & (j < self.n_check)
            j, ks = j[ok], ks[ok]
        # ``out[ks, j] = True`` on the flat index (faster)
        out.reshape(-1).put(j if len(self.obs) == 1 else ks * self.n_check + j, True)
        return out

    def dense(self, sol):
        """Gaps (n_obs, n_check) [m] and normals (n_obs, n_check, 3) at the check stations
        (read-only, kept with ``sol``)."""
        g, nrm, _p = self._check_fields(sol)
        return g, nrm

    def _check_fields(self, sol):
        """Gaps, normals and positions (n_check, 3) [m] at the check stations, computed once
        per solution (``sol._cache``) for these obstacles, radius and stations."""
        hit = sol._cache.get("contact_check")
        if hit is not None and hit[0] is self.obs and hit[1] == self.radius:
            if hit[2] is self.s_check or np.array_equal(hit[2], self.s_check):
                return hit[3]
        pts = positions(sol, self.s_check)
        g, nrm = gaps(self.obs, pts, self.radius)
        for a in (g, nrm, pts):
            a.flags.writeable = False
        sol._cache["contact_check"] = (self.obs, self.radius, self.s_check, (g, nrm, pts))
        return g, nrm, pts


def violation(prob: Problem, st: State, sol: RodSolution, cdiag=None, dense=None):
    """Largest violation [m] of the contact conditions, the candidates' gaps, normals and
    positions, the dense gaps (``dense`` when given: those of ``sol``), and the largest turn
    of a loaded force direction [rad]."""
    g, n_now, pts = prob.query(sol, st)
    if dense is None:
        dense, _n = prob.dense(sol)
    pen = max(0.0, -float(dense.min()))
    viol, merit, angle = violation_nb(
        g,
        n_now,
        pts,
        pen,
        st.lam,
        st.mode,
        held_at(prob, st),
        st.normals,
        _NO_CDIAG if cdiag is None else cdiag,
    )
    return viol, merit, angle, g, n_now, pts, dense


def held_at(prob: Problem, st: State) -> np.ndarray:
    """Where the stuck contacts' material points belong (M, 3) [m]: the anchor moved by the
    stick's tangential compliance, ``anchor - c_t f_t`` (the anchor itself when rigid)."""
    if prob.stick_c == 0.0 or not (st.mode == STICK).any():
        return st.anchor
    return st.anchor - prob.stick_c * st.ft


def active_set(prob: Problem, st: State, sol: RodSolution, dense: np.ndarray, max_iter: int):
    """Newton on the contact forces of the candidate stations, each step a complementarity
    problem of the linearised rod; candidates are added where the rod penetrates.

    ``sol`` is the rod solved with the forces of ``st``.
    """
    margin = 0.005 * prob.spec.length_m
    st.sets += 1
    add_candidates(prob, st, sol, dense, margin)
    cdiag = None
    known = None  # the violation of (st, sol) from the line search, while st's set holds
    while True:
        if not st.active:
            return st, sol, ContactStatus.CONVERGED, summary(st)
        if known is None:
            known = violation(prob, st, sol, cdiag, dense)
            # without a compliance of this set the merit lacks the turn of the force directions
            unscaled = cdiag is None or cdiag.shape[0] != len(st.active)
        viol, merit, angle, g, n_now, pts, _d = known
        if viol <= prob.tol and angle <= _ANGLE_TOL:
            prune(st)
            return st, sol, ContactStatus.CONVERGED, summary(st)
        if st.nit >= max_iter:
            break
        st.nit += 1
        try:
            target, cdiag = newton_target(prob, st, sol, g, n_now, pts)
            if unscaled:  # judged on the same scale as the trials (their merit has the turn)
                merit = _scaled_merit(st, viol, angle, n_now, cdiag)
            trial, sol_t, known = _line_search(prob, st, sol, target, merit, cdiag)
        except _Unstable as exc:
            return (
                st,
                sol,
                ContactStatus.NOT_CONVERGED,
                f"the contact forces did not converge: {exc}",
            )
        if trial is None:
            return (
                st,
                sol,
                ContactStatus.NOT_CONVERGED,
                (
                    "the contact forces did not converge (no Newton step lowered the "
                    f"violation of {1e3 * merit:.4g} mm)"
                ),
            )
        trial.nit, trial.sets = st.nit, st.sets
        st, sol = trial, sol_t
        unscaled = False
        dense = known[6]
        n_before = len(st.active)
        dropped = _drop_far(st, known[3], margin)
        add_candidates(prob, st, sol, dense, margin)
        if dropped or len(st.active) != n_before:
            known = None
    return (
        st,
        sol,
        ContactStatus.ITERATION_LIMIT,
        f"no contact equilibrium within the budget of {max_iter} Newton iterations",
    )


def _scaled_merit(st: State, viol: float, angle: float, n_now, cdiag: np.ndarray) -> float:
    """The merit of :func:`violation` of a state with violation ``viol`` [m], largest turn of
    a loaded force direction ``angle`` [rad] and current normals ``n_now`` (M, 3): ``viol`` or
    the largest turn of a loaded, not stuck force direction times its force and its
    compliance ``cdiag`` (M,) [m/N], if larger."""
    if not angle * float((st.lam * cdiag).max()) > viol:  # (a bound: nothing to add)
        return viol
    use = (st.lam > 0.0) & (st.mode != STICK)
    d = n_now[use] - st.normals[use]
    turn = np.sqrt(np.einsum("ia,ia->i", d, d))
    return max(viol, float(np.max(turn * st.lam[use] * cdiag[use], initial=0.0)))


def _line_search(prob, st, sol, target, merit, cdiag):
    """The first of the halved steps towards the target that lowers the violation."""
    a = 1.0
    stick = st.mode == STICK
    free = not st.mode.any()  # all frictionless (FREE is 0): no stick, no friction forces
    for _ in range(6):
        lam = st.lam + a * (target.lam - st.lam)
        nn = st.normals + a * (target.normals - st.normals)
        nn = nn / np.sqrt(np.add.reduce(nn * nn, axis=1))[:, None]  # unit rows
        if free:  # what ``refresh_slip`` leaves: no friction
            trial = st.with_forces(np.maximum(lam, 0.0), nn, np.zeros(st.ft.shape))
        else:
            trial = st.with_forces(
                np.where(stick, lam, np.maximum(lam, 0.0)), nn, st.ft + a * (target.ft - st.ft)
            )
            refresh_slip(trial, prob.friction)
        try:
            sol_t = prob.solve(trial, sol)
        except _Unstable:  # forces beyond reason: a shorter step
            a *= 0.5
            continue
        if sol_t.success:
            v_t, m_t, _a, _g, _n, _p, dense = violation(prob, trial, sol_t, cdiag)
            if m_t < merit or (v_t <= prob.tol and m_t <= prob.tol):
                return trial, sol_t, (v_t, m_t, _a, _g, _n, _p, dense)
        a *= 0.5
    return None, None, None


def _drop_far(st, g, margin) -> bool:
    """Forget the unloaded free candidates that have moved away from the obstacles (``g`` their
    gaps [m]); whether any was dropped."""
    keep = (st.lam > 0.0) | (st.mode != FREE) | (g < margin)
    if keep.all():
        return False
    st.keep(keep.nonzero()[0])
    return True


def add_candidates(prob, st, sol, dense, margin) -> None:
    """Add the deepest penetrations and the coarse stations near an obstacle as candidates."""
    out = np.empty((dense.size, 2), dtype=np.int64)
    c = new_candidates_nb(dense, prob.coarse, prob.taken(st), prob.tol, margin, out)
    if not c:
        return
    jk = out[:c]
    add = [(float(prob.s_check[j]), k) for j, k in jk.tolist()]
    _g, dn, _p = prob._check_fields(sol)
    j, k = jk[:, 0].copy(), jk[:, 1].copy()
    at = j if len(prob.obs) == 1 else k * prob.n_check + j  # ``dn[k, j]``, faster
    st.append(add, dn.reshape(-1, 3).take(at, axis=0), (prob.s_check, j, k))


def prune(st: State) -> None:
    """Keep only the loaded candidates as the reported contacts, ordered by arc length."""
    order = np.argsort([a[0] for a in st.active], kind="stable").tolist()
    lam, mode = st.lam.tolist(), st.mode.tolist()
    st.keep([i for i in order if lam[i] > 0.0 or mode[i] == STICK])


def summary(st: State) -> str:
    n = int(np.count_nonzero(st.lam > 0.0))
    return f"contact equilibrium with {n} contact station{'s' if n != 1 else ''}"


def continuation(prob: Problem, initial, max_iter: int, held=None):
    """Active-set solves along ``alpha * (P, loads)``, alpha from 0 to 1 in adaptive steps.

    ``held(prob, st, sol, alpha)``, when given, is tried once at the first failed step (the
    tip held on its obstacle, ``_contact_tip.tip_held_continuation``) and taken when it reaches
    the full load without penetration. Returns ``(st, sol, status, message, alpha)``: on
    failure the last converged state and its load factor ``alpha``."""
    sol = prob.scaled(0.0).solve_plain(initial)
    prob.nfev += 1
    st = State()
    alpha, step = 0.0, 0.25
    status, message = ContactStatus.CONVERGED, ""
    total = 0
    while alpha < 1.0:
        a_try = min(1.0, alpha + step)
        sub = prob.scaled(a_try)
        trial = st.copy()
        try:
            sol_t = sub.solve(trial, sol)
        except _Unstable as exc:
            sol_t, message = None, str(exc)
        ok = sol_t is not None and sol_t.success
        if sol_t is not None and not ok:
            message = f"a rod solve with contact forces failed: {sol_t.message}"
        if ok:
            dense, _n = sub.dense(sol_t)
            trial, sol_t, status, message = active_set(sub, trial, sol_t, dense, max_iter - total)
            ok = status == ContactStatus.CONVERGED
        prob.nfev += sub.nfev
        total += trial.nit
        st.sets += trial.sets
        if ok:
            alpha, sol = a_try, sol_t
            sets = st.sets
            st = trial
            st.sets = sets
            step = min(2.0 * step, 0.5)
        else:
            if held is not None and alpha > 0.0:
                h = held(prob, st, sol, alpha)
                held = None  # once
                if h is not None and h[2] == ContactStatus.CONVERGED:
                    d_h, _n = prob.dense(h[1])
                    if not (d_h < -prob.tol).any():
                        h[0].nit, h[0].sets = total, st.sets
                        return (*h, 1.0)
            step *= 0.5
            if step < 1.0 / 64 or total >= max_iter:
                st.nit = total
                status = ContactStatus.NOT_CONVERGED if total < max_iter else status
                return (
                    st,
                    sol,
                    status,
                    (
                        f"{message} (contact continuation stopped at {100 * alpha:.1f} % of the "
                        "pressures and loads)"
                    ),
                    alpha,
                )
    st.nit = total
    return st, sol, ContactStatus.CONVERGED, summary(st), 1.0
