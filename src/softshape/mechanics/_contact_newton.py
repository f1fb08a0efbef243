"""The iterations of the contact statics: candidate stations, Newton on the contact forces
(one linear complementarity problem of the linearised rod per step), the load continuation.

Used by :func:`softshape.mechanics.contact.solve_contact_statics`; the method is described in
``docs/contact.md`` ("Method").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import nnls

from .._status import ContactStatus
from .._validation import SoftshapeError
from ._compliance import point_force_compliance_blocks
from ._contact_kernels import hermite_positions_nb, new_candidates_nb, violation_nb
from ._contact_rod import ContactRod
from ._contact_step_kernels import follower_lcp_nb, lcp_nb, predicted_normals_nb
from ._solver import RodSolution, _solve_statics
from .loads import Loads
from .obstacles import Cylinder, Sphere

#: modes of a candidate station
FREE, STICK, SLIP = 0, 1, 2
_ANGLE_TOL = 1e-6  # [rad] the force direction has settled
_FORCE_LIMIT = 100.0  # [EI/L^2] largest contact force tried
_NO_CDIAG = np.zeros(0)
_NO_FORCES = np.zeros((0, 3))  # never written
_RADIAL = (Sphere, Cylinder)  # obstacles that fill given arrays (``_distance_into``)
_STICK_RCOND = 1e-6  # relative eigenvalue below which a stick compliance mode is dropped


class _Unstable(Exception):
    """A rod solve failed, or the linearised rod has no unique response."""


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
        if type(ob) in _RADIAL and pts.ndim == 2:  # in place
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


def _section_kinv(prob) -> np.ndarray:
    """Inverse section stiffnesses (n_sections, 3) of the compliance at the problem's pressures,
    kept with its loads (never written)."""
    store = prob.loads._cache.setdefault("contact_kinv", {})
    key = (prob.spec, tuple(prob.P.tolist()))
    hit = store.get(key)
    if hit is None:
        if len(store) >= 8:
            store.clear()
        hit = store[key] = 1.0 / prob.spec.section_stiffness(prob.P)[0]
    return hit


class Problem:
    """The fixed data of one contact solve and its rod solves (counted)."""

    def __init__(self, spec, P, loads, obs, radius, tol, rod_tol, n_check, friction=0.0):
        self.spec, self.P, self.loads, self.obs = spec, P, loads, obs
        self.radius, self.tol, self.rod_tol = radius, tol, rod_tol
        self.friction = friction
        self.s_check, self.coarse, self.force_limit = _stations(spec, loads, n_check)
        self.n_check = n_check
        self.nfev = 0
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


def lcp(jac: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Forces ``x >= 0`` with ``c + J x >= 0`` and ``x . (c + J x) = 0`` (an LCP, as a QP).

    With ``J`` symmetric positive definite this is ``min 1/2 x'Jx + c'x`` over ``x >= 0``,
    solved as a non-negative least-squares problem on a square root of ``J``.
    """
    n = len(c)
    # close stations make the compliance nearly singular (a smooth Green's function): floor
    # its spectrum at a small fraction of its scale (a Cholesky factor when that suffices; the
    # eigen-decomposition is many times slower with a multi-threaded BLAS on a busy machine)
    scale = float(jac.trace()) / n
    if not scale > 0.0:
        raise _Unstable("the contact compliance is not positive (an unstable rod)")
    x = np.empty(n)
    if lcp_nb(jac, c, x) == 0:  # compiled, on the normal equations of the same problem
        return x
    try:
        chol_t = np.linalg.cholesky(jac + 1e-9 * scale * np.eye(n)).T  # A'A = J
        b = -np.linalg.solve(chol_t.T, c)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(jac)
        if not w[-1] > 0.0:
            raise _Unstable("the contact compliance is not positive (an unstable rod)") from None
        w = np.maximum(w, 1e-9 * w[-1])
        chol_t = np.sqrt(w)[:, None] * v.T
        b = -(v.T @ c) / np.sqrt(w)
    x, _r = nnls(chol_t, b, maxiter=50 * n + 50)
    return x


def _blocks(prob: Problem, st: State, sol: RodSolution) -> np.ndarray:
    """Compliance (M, 3, M, 3) [m/N] of the candidates, symmetrised."""
    s_list = [a[0] for a in st.active]
    s = np.array(s_list)
    try:
        if prob._kinv is None:
            prob._kinv = _section_kinv(prob)
        dm0 = np.empty((len(s), 3, 3))
        G = point_force_compliance_blocks(prob.spec, sol, s, prob._kinv, dm0)
    except np.linalg.LinAlgError:
        raise _Unstable("the rod has no unique linear response (an unstable equilibrium)") from None
    M = len(s)
    G2 = G.reshape(3 * M, 3 * M)
    prob._base_response = (sol, s_list, st.forces(), dm0, G2)
    return (0.5 * (G2 + G2.T)).reshape(M, 3, M, 3)


def _follower(prob, st, G, pts, use):
    """Compliance with the normals following the contact points (``dn = D dp``) of the
    stations ``use``: ``(I - G B)^-1 G`` (M, 3, M, 3), ``B = blockdiag(lam_j D_j)``; also ``D``
    (M, 3, 3)."""
    D = _normal_derivatives(prob, st, pts)
    fc = _follower_reduced(st, G, D, np.zeros((len(st.active), 3)), use)
    if fc is None:
        return G, D
    M, l3 = fc.G_L.shape[0], fc.G_L.shape[2]
    GL = fc.G_L.reshape(3 * M, l3)  # G[:, L] Y^-1 B G[L, :] as matrix products
    return G + (GL @ fc.YB @ GL.T).reshape(M, 3, M, 3), D


def newton_target(prob: Problem, st: State, sol: RodSolution, g, n_now, pts):
    """One Newton step of the normal forces: the target forces and normals, and the
    compliance's diagonal along the normals (a displacement scale per unit force)."""
    G = _blocks(prob, st, sol)
    if st.mode.any():  # a stick or slip contact (FREE is 0)
        Gf, D = _follower(prob, st, G, pts, st.mode != STICK)
        return _mixed_target(prob, st, Gf, D, g, n_now, pts)
    F_used = st.forces()
    D = _normal_derivatives(prob, st, pts)
    M = len(st.active)
    loaded = ((st.mode == FREE) & (st.lam > 0.0)).nonzero()[0]
    if loaded.size and not D[loaded].any():
        loaded = loaded[:0]  # no loaded normal turns
    l3 = 3 * loaded.size
    J0, c0, J, c = np.empty((M, M)), np.empty(M), np.empty((M, M)), np.empty(M)
    YB = np.empty((l3, l3))
    follows = follower_lcp_nb(G, n_now, g, F_used, D, st.lam, loaded, J0, c0, J, c, YB)
    follows = follows and loaded.size > 0
    for follow in (follows, False):
        if not follow:
            J, c = J0, c0
        try:
            lam_t = lcp(0.5 * (J + J.T), c)
        except _Unstable:
            if not follow:
                raise
            continue
        break
    n_t = np.empty((M, 3))
    predicted_normals_nb(G, n_now, F_used, D, lam_t, loaded, YB, follow, n_t)
    target = st.with_forces(lam_t, n_t, st.ft.copy())
    return target, J.diagonal().copy()


def _normal_derivatives(prob, st, pts) -> np.ndarray:
    """``d normal / d point`` (M, 3, 3) [1/m] at the candidates' positions."""
    if len(prob.obs) == 1:
        return prob.obs[0].normal_derivative(pts)
    M = len(st.active)
    D = np.zeros((M, 3, 3))
    ks = np.array([a[1] for a in st.active])
    for k in np.unique(ks):
        sel = ks == k
        D[sel] = prob.obs[k].normal_derivative(pts[sel])
    return D


class _FollowerCorrection:
    """The follower correction of the compliance on the loaded stations only.

    With ``B = blockdiag(lam_j D_j)`` on the loaded set ``L`` and ``Y = I - B G_LL``:
    ``(I - G B)^-1 G = G + G[:, L] Y^-1 B G[L, :]`` (Woodbury), contracted with the normals.
    """

    def __init__(self, G_L, YB, n_now):
        self.G_L, self.YB = G_L, YB  # (M, 3, 3l), (3l, 3l)
        self.U = np.einsum("ia,iak->ik", n_now, G_L)  # (M, 3l): N^T G[:, L]

    def __call__(self, F_used):
        Z = self.YB @ self.U.T  # (3l, M)
        ZF = self.YB @ np.einsum("iak,ia->k", self.G_L, F_used)
        return self.U, Z, ZF

    def correction(self, w):
        return np.einsum("iak,k->ia", self.G_L, self.YB @ np.einsum("iak,ia->k", self.G_L, w))


def _follower_reduced(st, G, D, n_now, use) -> _FollowerCorrection | None:
    """The follower correction of the loaded stations ``use``, or None when no loaded
    station's normal turns."""
    idx = np.flatnonzero(use & (st.lam > 0.0))
    if not idx.size or not np.any(D[idx]):
        return None
    l = idx.size
    B = np.zeros((l, 3, l, 3))
    for r, j in enumerate(idx):
        B[r, :, r, :] = st.lam[j] * D[j]
    B = B.reshape(3 * l, 3 * l)
    G_L = G[:, :, idx, :].reshape(-1, 3, 3 * l)
    G_LL = G_L[idx].reshape(3 * l, 3 * l)
    try:
        YB = np.linalg.solve(np.eye(3 * l) - B @ G_LL, B)
    except np.linalg.LinAlgError:
        return None
    # symmetrised as the compliance it corrects (a blended polygon normal has a slightly
    # non-symmetric derivative)
    return _FollowerCorrection(G_L, 0.5 * (YB + YB.T), n_now)


def _mixed_target(prob, st, G, D, g, n_now, pts):
    """Newton step with friction: stick contacts are bilateral (their material point held at
    its anchor, force vector unknown), the others unilateral along the normal (a slipping
    contact's friction ``mu lam t`` follows its normal force, lagged in the linearisation).
    The stick forces are eliminated (a Schur complement) and the rest is an LCP."""
    M = len(st.active)
    S = np.flatnonzero(st.mode == STICK)
    U = np.flatnonzero(st.mode != STICK)
    F_used = st.forces()
    G2 = G.reshape(3 * M, 3 * M)
    rows = lambda idx: (3 * idx[:, None] + np.arange(3)).ravel()  # noqa: E731
    rS, rU = rows(S), rows(U)
    G_SS = G2[np.ix_(rS, rS)]
    G_SU = G2[np.ix_(rS, rU)]
    G_US = G2[np.ix_(rU, rS)]
    G_UU = G2[np.ix_(rU, rU)]
    resid = (st.anchor[S] - pts[S]).ravel()  # the stick points' distance from their anchors
    try:
        W = _stick_solve(G_SS, np.c_[resid, G_SU]) if S.size else np.zeros((0, 1 + rU.size))
    except np.linalg.LinAlgError:
        raise _Unstable("the stick contacts' compliance is singular") from None
    w0, W1 = W[:, 0], W[:, 1:]
    target = st.copy()
    nU = n_now[U]
    FU = F_used[U].ravel()
    lam_U = np.zeros(0)
    cdiag = np.zeros(M)
    if U.size:
        Gs = G_UU - G_US @ W1  # the unilateral compliance with the stick points held
        N = np.zeros((rU.size, U.size))
        Dm = np.zeros((rU.size, U.size))  # force directions: the normal, plus friction
        tU = np.zeros((U.size, 3))
        slipU = st.mode[U] == SLIP
        if slipU.any():
            tmp = st.copy()
            tmp.normals[U] = nU
            tmp.lam[:] = 1.0
            refresh_slip(tmp, prob.friction)
            tU = tmp.ft[U] * slipU[:, None]
        for r in range(U.size):
            N[3 * r : 3 * r + 3, r] = nU[r]
            Dm[3 * r : 3 * r + 3, r] = nU[r] + tU[r]
        # N^T Gs (U, 3U) from the 3x3 blocks (N holds one normal per column): O(U^2), not
        # the dense product's O(U^3)
        NtG = np.einsum("ra,rasb->rsb", nU, Gs.reshape(U.size, 3, U.size, 3)).reshape(
            U.size, rU.size
        )
        J = NtG @ N
        # the stick forces change by W0 - W1 dF_U; the gap moves by N^T (G_US dF_S + G_UU dF_U)
        c = g[U] + np.einsum("ra,ra->r", nU, (G_US @ w0).reshape(U.size, 3)) - NtG @ FU
        lam_U = lcp(0.5 * (J + J.T), c)
        if slipU.any():
            # the friction turns the LCP non-symmetric: the exact step on the loaded set that
            # the symmetric problem predicts
            Jf = NtG @ Dm
            on = lam_U > 0.0
            try:
                x = np.linalg.solve(Jf[np.ix_(on, on)], -c[on])
            except np.linalg.LinAlgError:
                x = None
            if x is not None and np.all(x >= 0.0):
                lam_U = np.zeros(U.size)
                lam_U[on] = x
        cdiag[U] = np.diag(J)
        dF_U = Dm @ lam_U - FU
    else:
        dF_U = np.zeros(0)
    dF_S = w0 - W1 @ dF_U
    if S.size:
        F_S = F_used[S] + dF_S.reshape(-1, 3)
        target.lam[S] = np.einsum("ia,ia->i", F_S, st.normals[S])
        target.ft[S] = F_S - target.lam[S, None] * st.normals[S]
        cdiag[S] = np.einsum("ia,iab,ib->i", st.normals[S], G[S, :, S, :], st.normals[S])
    target.lam[U] = lam_U
    dF = np.zeros(3 * M)
    dF[rS], dF[rU] = dF_S, dF_U
    dp = (G2 @ dF).reshape(M, 3)
    n_t = nU + np.einsum("iab,ib->ia", D[U], dp[U])
    target.normals[U] = n_t / np.linalg.norm(n_t, axis=1)[:, None]
    refresh_slip(target, prob.friction)
    return target, cdiag


def _stick_solve(G_SS: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``G_SS^+ rhs``: the stick forces' increments on the well-determined modes only.

    Stuck stations close together on an inextensible rod make the stick compliance nearly
    singular (a tension along a stretch that lies on the surface moves no stick point); its
    modes below ``_STICK_RCOND`` of the largest carry no increment.
    """
    w, v = np.linalg.eigh(0.5 * (G_SS + G_SS.T))
    if not w[-1] > 0.0:
        raise _Unstable("the stick contacts' compliance is not positive")
    keep = w > _STICK_RCOND * w[-1]
    return v[:, keep] @ ((v[:, keep].T @ rhs) / w[keep, None])


def refresh_slip(st: State, mu: float) -> None:
    """The friction of the slipping contacts from their normal forces: ``mu lam t``, ``t`` the
    slip direction projected on the tangent plane; none on the free ones."""
    slip = st.mode == SLIP
    st.ft[st.mode == FREE] = 0.0
    if not slip.any():
        return
    n = st.normals[slip]
    t = st.slip_dir[slip] - np.einsum("ia,ia->i", st.slip_dir[slip], n)[:, None] * n
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
    st.ft[slip] = mu * st.lam[slip, None] * t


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
        st.anchor,
        st.normals,
        _NO_CDIAG if cdiag is None else cdiag,
    )
    return viol, merit, angle, g, n_now, pts, dense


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
        viol, merit, angle, g, n_now, pts, _d = known
        if viol <= prob.tol and angle <= _ANGLE_TOL:
            prune(st)
            return st, sol, ContactStatus.CONVERGED, summary(st)
        if st.nit >= max_iter:
            break
        st.nit += 1
        try:
            target, cdiag = newton_target(prob, st, sol, g, n_now, pts)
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
