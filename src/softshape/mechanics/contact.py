"""Rod statics with unilateral contact against rigid obstacles, optionally with friction.

The rod of :func:`softshape.mechanics.solve_statics` touching rigid obstacles
(:mod:`softshape.mechanics.obstacles`): contact forces push along the obstacle's outward
normal, only where the gap between the rod's surface and the obstacle is closed, and never
pull (the complementarity conditions ``gap >= 0``, ``force >= 0``, ``gap * force = 0``); with
Coulomb friction the contacts stick or slip. The method (candidate stations, Newton on the
contact forces, load continuation; ``_contact_newton.py``, ``_contact_friction.py``) is
described in ``docs/contact.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._status import ContactStatus
from .._validation import SoftshapeError, as_finite_float
from ._contact_friction import friction_continuation
from ._contact_newton import Problem, State, active_set, continuation, gaps
from ._contact_step import STICK, _Unstable
from ._contact_tip import tip_held_continuation
from ._solver import RodSolution, _check_arguments, solve_statics
from ._spec import RodSpec
from .loads import Loads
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
        Contact force on the rod [N], world frame (the obstacle feels ``-force_n``): the
        normal force along ``normal`` plus the friction ``tangential_force_n``.
    obstacle : int
        Index of the obstacle in the ``obstacles`` sequence.
    gap_m : float
        Remaining gap between the rod's surface and the obstacle [m] (0 within tolerance;
        negative is penetration).
    tangential_force_n : ndarray, shape (3,)
        The friction part of ``force_n`` [N] (perpendicular to ``normal``; zero without
        friction).
    state : {"frictionless", "stick", "slip"}
        ``"frictionless"`` (solved with ``friction=0``), ``"stick"`` (the material point holds
        where it touched, ``|tangential| <= mu * normal force``) or ``"slip"`` (it slides,
        ``|tangential| = mu * normal force`` against the sliding).
    stick : bool
        ``state == "stick"``.
    """

    s_m: float
    position_m: np.ndarray
    normal: np.ndarray
    force_n: np.ndarray
    obstacle: int
    gap_m: float
    tangential_force_n: np.ndarray = field(default_factory=lambda: np.zeros(3))
    state: str = "frictionless"

    @property
    def stick(self) -> bool:
        """Whether the contact sticks (``state == "stick"``; False without friction)."""
        return self.state == "stick"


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
    friction: float = 0.0,
) -> ContactSolution:
    """Static equilibrium of a clamped rod pressed against rigid obstacles.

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
        Budget of Newton iterations on the contact forces, over all active sets (with
        ``friction > 0``: of each step of the load continuation, and at most five times
        that along the whole continuation).
    n_check : int, optional
        Number of candidate stations, uniform in arc length, at which contact is checked and
        may act. Default 200.
    friction : float, optional
        Coulomb friction coefficient ``mu >= 0`` between rod and obstacles. Default 0
        (frictionless). With friction the contacts stick or slip along the load continuation
        from the unloaded rod (``Contact.state``); see ``docs/contact.md``.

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
    mu = as_finite_float(friction, "friction", unit="1", nonnegative=True)
    base = np.asarray(spec.base_position_m, dtype=float)
    g0, _ = gaps(obs, base[None], radius)
    for k in range(len(obs)):
        if g0[k, 0] < -tol:
            what = "contains the base" if g0[k, 0] + radius < 0 else "overlaps the clamped base"
            raise SoftshapeError(
                f"obstacles[{k}] {what}: the base is {1e3 * (g0[k, 0] + radius):.3f} mm from its "
                f"surface (rod radius {1e3 * radius:.3f} mm); expected the base outside the "
                "obstacle or on its surface"
            )
    P = np.asarray(pressures_pa, dtype=float)
    prob = Problem(spec, P, loads, obs, radius, tol, 0.1 * tol, int(n_check), mu)
    seed = initial if isinstance(initial, ContactSolution) else None
    if seed is not None:
        initial = seed.rod
    if initial is None:
        _check_arguments(spec, loads, prob.rod_tol, 100, None, None, None)
        prob.P = P = spec.check_pressures(P)
        sol = prob.solve_free()
    else:
        sol = solve_statics(spec, P, loads, tol_m=prob.rod_tol, initial=initial)
        prob.nfev += 1
    if not sol.success:
        return _result(
            prob,
            sol,
            State(),
            ContactStatus.ROD_FAILED,
            f"the rod solve without contact failed: {sol.message}",
        )
    dense, _n = prob.dense(sol)
    if not (dense < -tol).any():
        return _result(
            prob,
            sol,
            State(),
            ContactStatus.CONVERGED,
            "no contact: the rod does not reach any obstacle",
        )
    if mu > 0.0:
        # friction remembers the path: always from the unloaded rod
        st, sol, status, message = friction_continuation(prob, initial, max_iter)
        return _result(prob, sol, st, status, message)
    status = ContactStatus.NOT_CONVERGED
    if seed is not None and seed.contacts and len(seed.obstacle_forces_n) == len(obs):
        # a nearby contact solution: start from its contacts and forces
        st = State()
        st.append(
            [(c.s_m, c.obstacle) for c in seed.contacts],
            np.array([c.normal for c in seed.contacts]),
        )
        st.lam = np.array([float(c.force_n @ c.normal) for c in seed.contacts])
        try:
            sol_seed = prob.solve(st, seed.rod)
        except _Unstable:  # a failed warm start falls back to the cold path
            sol_seed = None
        if sol_seed is not None and sol_seed.success:
            d_seed, _n = prob.dense(sol_seed)
            st, sol_s, status, message = active_set(prob, st, sol_seed, d_seed, max_iter)
            if status == ContactStatus.CONVERGED:
                sol = sol_s
    if status != ContactStatus.CONVERGED:
        st, sol_d, status, message = active_set(prob, State(), sol, dense, min(max_iter, 12))
        if status == ContactStatus.CONVERGED:
            sol = sol_d
    if status != ContactStatus.CONVERGED:
        # the path matters: pressurise (and load) the rod progressively from where it first
        # touches, carrying the active set along
        st, sol, status, message, alpha = continuation(
            prob, initial, max_iter, held=tip_held_continuation
        )
        if status != ContactStatus.CONVERGED and alpha > 0.0:
            # a tip force the free rod cannot carry as a dead load: the tip held instead
            held = tip_held_continuation(prob, st, sol, alpha)
            if held is not None and held[2] == ContactStatus.CONVERGED:
                st, sol, status, message = held
    return _result(prob, sol, st, status, message)


def _result(prob, sol, st, status, message) -> ContactSolution:
    prob.release()
    active, lam, normals = st.active, st.lam, st.normals
    dense, _n = prob.dense(sol)
    pen = float(max(0.0, -dense.min())) if dense.size else 0.0
    ag, _nn, pts = prob.query(sol, st)
    residual = max(pen, float(np.max(np.abs(ag), initial=0.0)))
    if lam.size and lam.min() < 0.0:
        residual = max(residual, prob.tol * 2)
    contacts = []
    F = st.forces()
    f_obs = np.zeros((len(prob.obs), 3))
    _names = {0: "frictionless" if prob.friction == 0.0 else "slip", 1: "stick", 2: "slip"}
    for j, (s, k) in enumerate(active):
        n_j = normals[j] if st.mode[j] != STICK else _nn[j]
        surface = pts[j] - (ag[j] + prob.radius) * n_j
        f_t = F[j] - float(F[j] @ n_j) * n_j if prob.friction > 0.0 else np.zeros(3)
        contacts.append(
            Contact(
                s_m=float(s),
                position_m=surface,
                normal=n_j.copy(),
                force_n=F[j].copy(),
                obstacle=int(k),
                gap_m=float(ag[j]),
                tangential_force_n=f_t,
                state=_names[int(st.mode[j])],
            )
        )
        f_obs[k] -= F[j]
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
        nit=st.nit,
        nfev=prob.nfev,
        active_sets=max(st.sets, 1),
    )
