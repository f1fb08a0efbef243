"""Rod statics with unilateral contact against rigid obstacles (frictionless).

The rod of :func:`softshape.mechanics.solve_statics` touching rigid obstacles
(:mod:`softshape.mechanics.obstacles`): contact forces push along the obstacle's outward
normal, only where the gap between the rod's surface and the obstacle is closed, and never
pull (the complementarity conditions ``gap >= 0``, ``force >= 0``, ``gap * force = 0``).
The method (an active set of point contacts on a dense set of candidate stations, Newton on
the contact forces of the active set) is described in ``docs/contact.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import nnls

from .._status import ContactStatus
from .._validation import SoftshapeError, as_finite_float
from ._compliance import point_force_compliance
from ._solver import RodSolution, solve_statics
from ._spec import RodSpec
from .loads import Loads, PointLoad
from .obstacles import Obstacle

__all__ = ["Contact", "ContactSolution", "solve_contact_statics"]


@dataclass(frozen=True)
class Contact:
    """One point contact between the rod and an obstacle.

    Attributes
    ----------
    s_m : float
        Arc length of the contact station [m] from the base.
    position_m : ndarray, shape (3,)
        Point of the obstacle's surface touched [m], world frame.
    normal : ndarray, shape (3,)
        Outward unit normal of the obstacle there (the direction of the force on the rod).
    force_n : ndarray, shape (3,)
        Contact force on the rod [N], world frame (the obstacle feels ``-force_n``).
    obstacle : int
        Index of the obstacle in the ``obstacles`` sequence.
    gap_m : float
        Remaining gap between the rod's surface and the obstacle [m] (0 within tolerance;
        negative is penetration).
    """

    s_m: float
    position_m: np.ndarray
    normal: np.ndarray
    force_n: np.ndarray
    obstacle: int
    gap_m: float


@dataclass(frozen=True)
class ContactSolution:
    """Result of :func:`solve_contact_statics` (scipy-style).

    Attributes
    ----------
    rod : RodSolution
        The rod's equilibrium with the contact forces applied as point loads.
    contacts : tuple of Contact
        The active contacts, ordered by arc length; a stretch lying on an obstacle appears as
        consecutive stations.
    obstacle_forces_n : ndarray, shape (n_obstacles, 3)
        Total force the rod exerts on each obstacle [N] (minus the sum of its contact forces).
    max_penetration_m : float
        Largest penetration of the rod's surface into any obstacle over a dense check of the
        whole length [m] (0 when nothing penetrates).
    success : bool
        Whether the complementarity conditions hold to the tolerance and the rod converged.
    status : ContactStatus
        See ``docs/results.md``.
    message : str
        Human-readable outcome.
    residual_m : float
        Largest violation of the contact conditions [m]: the gap of an active contact, or a
        penetration.
    nit : int
        Newton iterations on the contact forces (all active sets).
    nfev : int
        Rod solves.
    """

    rod: RodSolution
    contacts: tuple[Contact, ...]
    obstacle_forces_n: np.ndarray
    max_penetration_m: float
    success: bool
    status: ContactStatus
    message: str
    residual_m: float
    nit: int
    nfev: int
    active_sets: int = field(default=1, repr=False)


def _check_obstacles(obstacles: object) -> tuple[Obstacle, ...]:
    if isinstance(obstacles, Obstacle):
        obstacles = (obstacles,)
    try:
        obs = tuple(obstacles)  # type: ignore[arg-type]
    except TypeError:
        raise SoftshapeError(
            f"obstacles = {obstacles!r}: expected a sequence of Sphere, Cylinder, Plane or Prism"
        ) from None
    for i, ob in enumerate(obs):
        if not isinstance(ob, Obstacle):
            raise SoftshapeError(
                f"obstacles[{i}] = {ob!r}: expected a softshape Sphere, Cylinder, Plane or Prism"
            )
    return obs


def _gaps(obs: tuple[Obstacle, ...], pts: np.ndarray, radius: float):
    """Gaps (n_obs, N) [m] and outward normals (n_obs, N, 3) of points ``pts`` (N, 3)."""
    g = np.empty((len(obs), len(pts)))
    nrm = np.empty((len(obs), len(pts), 3))
    for k, ob in enumerate(obs):
        d, n = ob.signed_distance(pts)
        g[k] = d - radius
        nrm[k] = n
    return g, nrm


class _Problem:
    """The fixed data of one contact solve and its rod solves (counted)."""

    def __init__(self, spec, P, loads, obs, radius, tol, rod_tol, n_check):
        self.spec, self.P, self.loads, self.obs = spec, P, loads, obs
        self.radius, self.tol, self.rod_tol = radius, tol, rod_tol
        L = spec.length_m
        self.s_check = np.linspace(0.0, L, n_check + 1)[1:]
        self.coarse = np.unique(np.r_[np.arange(3, n_check, 4), n_check - 1])
        ei = min(s.youngs_modulus_pa * float(np.min(s.second_moment_m4)) for s in spec.sections)
        self.force_scale = ei / L**2
        self.nfev = 0
        self.last: RodSolution | None = None

    def solve(self, active, lam, normals, initial):
        pls = [
            PointLoad(s, force=lam[j] * normals[j])
            for j, (s, _) in enumerate(active)
            if lam[j] != 0.0
        ]
        ld = Loads(
            gravity=self.loads.gravity,
            tip_force=self.loads.tip_force,
            tip_moment=self.loads.tip_moment,
            point_loads=tuple(self.loads.point_loads) + tuple(pls),
        )
        self.nfev += 1
        try:
            return solve_statics(self.spec, self.P, ld, tol_m=self.rod_tol, initial=initial)
        except SoftshapeError as exc:  # forces so large that the grid cannot resolve them
            raise _Unstable(str(exc)) from None

    def _active_query(self, sol, active):
        """Gaps (n,) [m] and normals (n, 3) of the candidate stations, one query per obstacle."""
        g = np.zeros(len(active))
        nrm = np.zeros((len(active), 3))
        if not active:
            return g, nrm
        pts = sol.at(np.array([a[0] for a in active]))
        ks = np.array([a[1] for a in active])
        for k in np.unique(ks):
            sel = ks == k
            d, n = self.obs[k].signed_distance(pts[sel])
            g[sel] = d - self.radius
            nrm[sel] = n
        return g, nrm

    def active_gaps(self, sol, active):
        return self._active_query(sol, active)[0]

    def active_normals(self, sol, active):
        return self._active_query(sol, active)[1]

    def dense_gaps(self, sol):
        return _gaps(self.obs, sol.at(self.s_check), self.radius)


def _compliance(prob: _Problem, st: _State, sol: RodSolution) -> np.ndarray:
    """Compliance ``d gap_i / d force_j`` [m/N] of the candidate stations (linearised rod)."""
    s = np.array([a[0] for a in st.active])
    try:
        jac = point_force_compliance(prob.spec, sol, s, st.normals)
    except np.linalg.LinAlgError:
        raise _Unstable("the rod has no unique linear response (an unstable equilibrium)") from None
    return 0.5 * (jac + jac.T)


class _Unstable(Exception):
    """A rod solve failed while probing the compliance."""


def _lcp_step(jac: np.ndarray, g: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Forces ``x >= 0`` of the linearised contact problem (an LCP, solved as a QP).

    ``gap(x) = g + J (x - lam) >= 0``, ``x >= 0``, ``x . gap(x) = 0``; with ``J`` symmetric
    positive definite this is ``min 1/2 x'Jx + (g - J lam)'x`` over ``x >= 0``, solved as a
    non-negative least-squares problem on a square root of ``J``.
    """
    c = g - jac @ lam
    # close stations make the compliance nearly singular (a smooth Green's function): floor
    # its spectrum at a small fraction of its scale (a Cholesky factor when that suffices; the
    # eigen-decomposition is many times slower with a multi-threaded BLAS on a busy machine)
    scale = float(np.trace(jac)) / len(g)
    if not scale > 0.0:
        raise _Unstable("the contact compliance is not positive (an unstable rod)")
    try:
        chol_t = np.linalg.cholesky(jac + 1e-9 * scale * np.eye(len(g))).T  # A'A = J
        b = -np.linalg.solve(chol_t.T, c)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(jac)
        w = np.maximum(w, 1e-9 * w[-1])
        chol_t = np.sqrt(w)[:, None] * v.T
        b = -(v.T @ c) / np.sqrt(w)
    x, _r = nnls(chol_t, b, maxiter=50 * len(g) + 50)
    return x


def _violation(prob: _Problem, st: _State, sol: RodSolution) -> tuple[float, np.ndarray]:
    """Largest violation [m] of the contact conditions and the candidates' gaps."""
    g = prob.active_gaps(sol, st.active)
    dense, _n = prob.dense_gaps(sol)
    pen = max(0.0, -float(dense.min()))
    loaded = st.lam > 0.0
    closed = float(np.max(np.abs(g[loaded]), initial=0.0))
    return max(pen, closed, max(0.0, -float(np.min(g, initial=0.0)))), g


def solve_contact_statics(
    spec: RodSpec,
    pressures_pa: object,
    loads: Loads,
    obstacles: Sequence[Obstacle] | Obstacle,
    *,
    radius_m: float = 0.0,
    tol_m: float | None = None,
    initial: RodSolution | ContactSolution | None = None,
    max_iter: int = 200,
    n_check: int = 200,
) -> ContactSolution:
    """Static equilibrium of a clamped rod pressed against rigid obstacles (frictionless).

    Parameters
    ----------
    spec : RodSpec
        The rod.
    pressures_pa : array_like, shape (n_chambers,)
        Chamber gauge pressures [Pa].
    loads : Loads
        External dead loads with an explicit gravity.
    obstacles : Obstacle or sequence of Obstacle
        Rigid obstacles in the world frame (:class:`~softshape.mechanics.obstacles.Sphere`,
        ``Cylinder``, ``Plane``, ``Prism``).
    radius_m : float, optional
        Contact radius of the rod [m]: the gap is measured from the centreline minus this.
        Default 0 (the centreline touches).
    tol_m : float, optional
        Allowed gap of an active contact and allowed penetration [m]. Default ``1e-6 L``.
    initial : RodSolution or ContactSolution, optional
        Warm start: of the rod solves, and with a ``ContactSolution`` (of nearby pressures or
        loads) also of the contacts and their forces.
    max_iter : int, optional
        Budget of Newton iterations on the contact forces, over all active sets.
    n_check : int, optional
        Number of candidate stations, uniform in arc length, at which contact is checked and
        may act. Default 200.

    Returns
    -------
    ContactSolution
        ``success=False`` with the residual and the reason when no contact equilibrium was
        found; the rod then holds the last iterate (never reported as a success while it
        penetrates).
    """
    obs = _check_obstacles(obstacles)
    L = spec.length_m
    radius = as_finite_float(radius_m, "radius_m", unit="m", nonnegative=True)
    tol = 1e-6 * L if tol_m is None else as_finite_float(tol_m, "tol_m", unit="m")
    if not tol > 0:
        raise SoftshapeError(f"tol_m = {tol!r} m: expected a positive tolerance")
    if isinstance(n_check, bool) or not isinstance(n_check, int | np.integer) or n_check < 8:
        raise SoftshapeError(f"n_check = {n_check!r}: expected an integer >= 8")
    base = np.asarray(spec.base_position_m, dtype=float)
    g0, _ = _gaps(obs, base[None], radius)
    for k in range(len(obs)):
        if g0[k, 0] < -tol:
            what = "contains the base" if g0[k, 0] + radius < 0 else "overlaps the clamped base"
            raise SoftshapeError(
                f"obstacles[{k}] {what}: the base is {1e3 * (g0[k, 0] + radius):.3f} mm from its "
                f"surface (rod radius {1e3 * radius:.3f} mm); expected the base outside the "
                "obstacle or on its surface"
            )
    P = np.asarray(pressures_pa, dtype=float)
    prob = _Problem(spec, P, loads, obs, radius, tol, 0.1 * tol, int(n_check))
    seed = initial if isinstance(initial, ContactSolution) else None
    if seed is not None:
        initial = seed.rod
    sol = solve_statics(spec, P, loads, tol_m=0.1 * tol, initial=initial)
    prob.nfev += 1
    if not sol.success:
        return _result(
            prob,
            sol,
            _State(),
            0,
            1,
            ContactStatus.ROD_FAILED,
            f"the rod solve without contact failed: {sol.message}",
        )
    gaps, _n = prob.dense_gaps(sol)
    if not (gaps < -tol).any():
        return _result(
            prob,
            sol,
            _State(),
            0,
            1,
            ContactStatus.CONVERGED,
            "no contact: the rod does not reach any obstacle",
        )
    status = ContactStatus.NOT_CONVERGED
    if seed is not None and seed.contacts and len(seed.obstacle_forces_n) == len(obs):
        # a nearby contact solution: start from its contacts and forces
        st = _State(
            [(c.s_m, c.obstacle) for c in seed.contacts],
            np.array([float(np.linalg.norm(c.force_n)) for c in seed.contacts]),
            np.array([c.normal for c in seed.contacts]),
        )
        sol_seed = prob.solve(st.active, st.lam, st.normals, seed.rod)
        if sol_seed.success:
            st, sol_s, status, message = _active_set(prob, st, sol_seed, gaps, max_iter)
            if status == ContactStatus.CONVERGED:
                sol = sol_s
    if status != ContactStatus.CONVERGED:
        st, sol_d, status, message = _active_set(prob, _State(), sol, gaps, min(max_iter, 12))
        if status == ContactStatus.CONVERGED:
            sol = sol_d
    if status != ContactStatus.CONVERGED:
        # the path matters: pressurise (and load) the rod progressively from where it first
        # touches, carrying the active set along
        st, sol, status, message = _continuation(spec, P, loads, obs, prob, initial, max_iter)
    return _result(prob, sol, st, st.nit, st.sets, status, message)


@dataclass
class _State:
    """The active set: contact stations ``(s, obstacle)``, force magnitudes and normals."""

    active: list = field(default_factory=list)
    lam: np.ndarray = field(default_factory=lambda: np.zeros(0))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    nit: int = 0
    sets: int = 0


def _active_set(prob: _Problem, st: _State, sol: RodSolution, gaps: np.ndarray, max_iter: int):
    """Newton on the contact forces of the candidate stations, each step a complementarity
    problem of the linearised rod; candidates are added where the rod penetrates.
    """
    margin = 0.005 * prob.spec.length_m
    _add_candidates(prob, st, sol, gaps, margin)
    while True:
        st.sets += 1
        if not st.active:
            return st, sol, ContactStatus.CONVERGED, _summary(st)
        st.normals = prob.active_normals(sol, st.active)
        sol = prob.solve(st.active, st.lam, st.normals, sol)
        if not sol.success:
            return (
                st,
                sol,
                ContactStatus.ROD_FAILED,
                (f"a rod solve with contact forces failed: {sol.message}"),
            )
        viol, g = _violation(prob, st, sol)
        moved = True
        if viol <= prob.tol:
            n_now = prob.active_normals(sol, st.active)
            moved = np.max(np.abs(n_now - st.normals), initial=0.0) > 1e-6  # rad
            if not moved:
                _prune(st)
                return st, sol, ContactStatus.CONVERGED, _summary(st)
        if st.nit >= max_iter:
            break
        st.nit += 1
        try:
            target = _lcp_step(_compliance(prob, st, sol), g, st.lam)
        except _Unstable as exc:
            return (
                st,
                sol,
                ContactStatus.NOT_CONVERGED,
                (f"the contact forces did not converge: {exc}"),
            )
        trial, sol_t = _line_search(prob, st, sol, target, viol)
        if trial is None:
            if moved and viol <= prob.tol:
                continue
            return (
                st,
                sol,
                ContactStatus.NOT_CONVERGED,
                (
                    "the contact forces did not converge (no Newton step lowered the "
                    f"violation of {1e3 * viol:.4g} mm)"
                ),
            )
        st.lam, sol = trial, sol_t
        dense, _n = prob.dense_gaps(sol)
        _add_candidates(prob, st, sol, dense, margin)
    return (
        st,
        sol,
        ContactStatus.ITERATION_LIMIT,
        (f"no contact equilibrium within the budget of {max_iter} Newton iterations"),
    )


def _line_search(prob, st, sol, target, viol):
    """The first of the halved steps towards ``target`` that lowers the violation."""
    step = target - st.lam
    for _ in range(6):
        trial = np.maximum(st.lam + step, 0.0)
        sol_t = prob.solve(st.active, trial, st.normals, sol)
        if sol_t.success:
            v_t, _g = _violation(prob, _State(st.active, trial, st.normals), sol_t)
            if v_t < viol or v_t <= prob.tol:
                return trial, sol_t
        step = 0.5 * step
    return None, None


def _add_candidates(prob, st, sol, dense, margin) -> None:
    """Add the coarse stations near an obstacle and the deepest penetrations as candidates."""
    new = _new_contacts(prob, dense, st.active)
    coarse = prob.coarse
    for k in range(dense.shape[0]):
        for j in coarse[dense[k, coarse] < margin]:
            new.append((float(prob.s_check[j]), k))
    have = {(round(s / prob.s_check[0]), k) for s, k in st.active}
    add = []
    for s, k in new:
        key = (round(s / prob.s_check[0]), k)
        if key not in have:
            have.add(key)
            add.append((s, k))
    if not add:
        return
    st.active.extend(add)  # appended: the compliance's older rows and columns stay valid
    st.lam = np.concatenate([st.lam, np.zeros(len(add))])
    st.normals = prob.active_normals(sol, st.active)


def _new_contacts(prob: _Problem, gaps: np.ndarray, active) -> list[tuple[float, int]]:
    """The deepest penetrating station of each penetrating stretch, per obstacle."""
    taken = {(round(s / prob.s_check[0]), k) for s, k in active}
    out = []
    for k in range(gaps.shape[0]):
        idx = np.flatnonzero(gaps[k] < -prob.tol)
        if not idx.size:
            continue
        for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            free = [j for j in run if (j + 1, k) not in taken]
            if free:
                j = free[int(np.argmin(gaps[k, free]))]
                out.append((float(prob.s_check[j]), k))
    return out


def _prune(st) -> None:
    """Keep only the loaded candidates as the reported contacts."""
    keep = [i for i in np.argsort([a[0] for a in st.active], kind="stable") if st.lam[i] > 0.0]
    st.active = [st.active[i] for i in keep]
    st.lam = st.lam[keep]
    st.normals = st.normals[keep]


def _continuation(spec, P, loads, obs, prob, initial, max_iter):
    """Active-set solves along ``alpha * (P, loads)``, alpha from 0 to 1 in adaptive steps."""
    sub = _Problem(
        spec,
        P * 0.0,
        loads.scaled(0.0),
        obs,
        prob.radius,
        prob.tol,
        prob.rod_tol,
        len(prob.s_check),
    )
    sol = solve_statics(spec, P * 0.0, loads.scaled(0.0), tol_m=prob.rod_tol, initial=initial)
    prob.nfev += 1
    st = _State()
    alpha, step = 0.0, 0.25
    status, message = ContactStatus.CONVERGED, ""
    total = 0
    while alpha < 1.0:
        a_try = min(1.0, alpha + step)
        sub = _Problem(
            spec,
            P * a_try,
            loads.scaled(a_try),
            obs,
            prob.radius,
            prob.tol,
            prob.rod_tol,
            len(prob.s_check),
        )
        trial = _State(list(st.active), st.lam.copy(), st.normals.copy())
        sol_t = sub.solve(trial.active, trial.lam, trial.normals, sol)
        ok = sol_t.success
        if ok:
            gaps, _n = sub.dense_gaps(sol_t)
            trial, sol_t, status, message = _active_set(sub, trial, sol_t, gaps, max_iter - total)
            ok = status == ContactStatus.CONVERGED
        prob.nfev += sub.nfev
        total += trial.nit
        st.sets += trial.sets
        if ok:
            alpha, sol = a_try, sol_t
            st.active, st.lam, st.normals = trial.active, trial.lam, trial.normals
            step = min(2.0 * step, 0.5)
        else:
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
                )
    st.nit = total
    return st, sol, ContactStatus.CONVERGED, _summary(st)


def _summary(st) -> str:
    n = int(np.count_nonzero(st.lam > 0.0))
    return f"contact equilibrium with {n} contact station{'s' if n != 1 else ''}"


def _result(prob, sol, st, nit, sets, status, message) -> ContactSolution:
    active, lam, normals = st.active, st.lam, st.normals
    gaps, _n = prob.dense_gaps(sol)
    pen = float(max(0.0, -gaps.min())) if gaps.size else 0.0
    ag = prob.active_gaps(sol, active)
    residual = max(pen, float(np.max(np.abs(ag), initial=0.0)))
    if lam.size and lam.min() < 0.0:
        residual = max(residual, prob.tol * 2)
    contacts = []
    s_act = np.array([a[0] for a in active]) if active else np.zeros(0)
    pts = sol.at(s_act) if active else np.zeros((0, 3))
    f_obs = np.zeros((len(prob.obs), 3))
    for j, (s, k) in enumerate(active):
        f = lam[j] * normals[j]
        surface = pts[j] - (ag[j] + prob.radius) * normals[j]
        contacts.append(
            Contact(
                s_m=float(s),
                position_m=surface,
                normal=normals[j].copy(),
                force_n=f,
                obstacle=int(k),
                gap_m=float(ag[j]),
            )
        )
        f_obs[k] -= f
    success = bool(status == ContactStatus.CONVERGED and sol.success and residual <= prob.tol)
    if status == ContactStatus.CONVERGED and not success:
        status = ContactStatus.PENETRATION
        message = (
            f"the rod penetrates an obstacle by {1e3 * pen:.4f} mm "
            f"(tolerance {1e3 * prob.tol:.4f} mm)"
        )
    return ContactSolution(
        rod=sol,
        contacts=tuple(contacts),
        obstacle_forces_n=f_obs,
        max_penetration_m=pen,
        success=success,
        status=status,
        message=message,
        residual_m=residual,
        nit=nit,
        nfev=prob.nfev,
        active_sets=sets,
    )
