"""Coulomb friction along the load continuation of the contact statics.

A contact that sticks holds its material point, in the tangent plane, where it touched down
moved by its tangential force times a small stick compliance (an elastic stick; unilateral along
the normal); when the tangential force would exceed ``mu`` times the normal force it slips, with
the friction ``mu f_n`` opposing the sliding. The stick/slip set of each continuation step is
iterated until it is consistent. The method is described in ``docs/contact.md``
("Friction").
"""

from __future__ import annotations

import numpy as np

from .._status import ContactStatus
from ._contact_newton import Problem, State, active_set, summary
from ._contact_step import FREE, SLIP, STICK, _Unstable

_MAX_PASSES = 12  # stick/slip passes per continuation step
_TOUCH = 1e-6  # [1/L] penetration beyond which a step is cut back to the touch-down


def _update_modes(prob: Problem, st: State, sol, lifted: dict | None = None) -> bool:
    """Coulomb's law on the converged forces: a stick contact that pulls lifts off, one whose
    tangential force leaves the friction cone slips, with the friction along that trial force
    (a return mapping; a slipping contact is tried as stuck again at the next step). A contact
    that lifted off within the step (``lifted``: where it was held and its anchor, by
    ``(s, obstacle)``, filled here) and bears on the surface again slides there: it slips,
    against its slide from where it was held.

    Returns whether any contact changed its mode (the forces of ``st`` are updated).
    """
    mu = prob.friction
    _g, n_now, pts = prob.query(sol, st)
    F = st.forces()
    scale = max(float(np.abs(F).max(initial=0.0)), 1e-300)
    changed = False
    for j in range(len(st.active)):
        n = n_now[j]
        if st.mode[j] == STICK:
            fn = float(F[j] @ n)
            ftv = F[j] - fn * n
            ftn = float(np.linalg.norm(ftv))
            if fn < -1e-12 * scale or not st.lam[j] > 0.0:  # pulls or bears nothing: lifts off
                if lifted is not None:  # (where it was held, its anchor, its trial force)
                    lifted[st.active[j]] = (
                        st.anchor[j] - prob.stick_c * st.ft[j],
                        st.anchor[j],
                        ftv,
                    )
                st.mode[j], st.lam[j], st.ft[j] = FREE, 0.0, 0.0
                changed = True
            elif ftn > mu * fn * (1.0 + 1e-9) + 1e-12 * scale:
                st.mode[j] = SLIP
                st.slip_dir[j] = ftv / ftn
                st.lam[j], st.normals[j] = fn, n
                st.ft[j] = mu * fn * st.slip_dir[j]
                changed = True
        elif st.mode[j] == FREE and st.lam[j] > 0.0 and lifted and st.active[j] in lifted:
            held, anchor, trial = lifted[st.active[j]]
            d = pts[j] - held
            d -= (d @ n) * n
            dn = float(np.linalg.norm(d))
            if dn > prob.tol:  # (a shorter slide is within the contact tolerance)
                # the friction along the stuck trial force (the return mapping's direction; the
                # frictionless slide would weight the rod's compliant directions)
                trial = trial - (trial @ n) * n
                tn = float(np.linalg.norm(trial))
                st.anchor[j] = anchor
                st.mode[j] = SLIP
                st.slip_dir[j] = trial / tn if tn > 0.0 else -d / dn
                st.normals[j] = n
                st.ft[j] = mu * st.lam[j] * st.slip_dir[j]
                changed = True
    return changed


def _solved(sub: Problem, st: State, initial):
    """The rod with the contact forces of ``st`` (from ``initial``), or None when that solve
    fails."""
    try:
        sol = sub.solve(st, initial)
    except _Unstable:
        return None
    return sol if sol.success else None


def _release(sub: Problem, trial: State, sol0, budget, snap: bool = False):
    """After a failed Newton with stuck or slipping contacts: the one farthest along the rod is
    released for the step (frictionless) to find which way it slides, then slips with the
    friction ``mu f_n`` against that slide (the end of a stretch that lies on the surface
    cannot hold an inextensible rod that must slide there). When it is the only contact that
    holds and no frictionless equilibrium lies near (or ``snap``: at the second release), its
    slip equilibria have ended in a fold and it snaps: the frictionless equilibrium of the load
    found afresh is where it slides to. ``(state, rod, dense, nit)`` to go on from, or
    None."""
    held = np.flatnonzero((trial.mode == STICK) | ((trial.mode == SLIP) & (trial.lam > 0.0)))
    if not held.size:
        return None
    j = int(held[np.argmax([trial.active[i][0] for i in held])])
    free = trial.copy()
    free.mode[j], free.ft[j] = FREE, 0.0
    sol1 = None if snap and held.size == 1 else _solved(sub, free, sol0)
    status, nit, snapped = ContactStatus.NOT_CONVERGED, 0, False
    if sol1 is not None:
        dense, _n = sub.dense(sol1)
        t2, sol_t, status, _m = active_set(sub, free, sol1, dense, budget)
        nit = t2.nit
    if status != ContactStatus.CONVERGED and held.size == 1:
        # the only contact that holds slides away from a fold of its slip equilibria (a
        # snap): the frictionless equilibrium of this load, from the rod without contact
        t2, sol_t, status, nit2 = _snapped(sub, trial, sol0, budget - nit)
        nit += nit2
        snapped = True
    if status != ContactStatus.CONVERGED:
        return None
    k = [i for i, a in enumerate(t2.active) if a == trial.active[j]]
    if not k or not t2.lam[k[0]] > 0.0:
        return None
    k = k[0]
    _g, n_now, pts = sub.query(sol_t, t2)
    d = pts[k] - trial.anchor[j]
    d -= (d @ n_now[k]) * n_now[k]
    if not np.linalg.norm(d) > 0.0:
        return None
    t2.mode[k] = SLIP
    t2.anchor[k] = trial.anchor[j]
    t2.slip_dir[k] = -d / np.linalg.norm(d)
    t2.normals[k] = n_now[k]
    t2.ft[k] = sub.friction * t2.lam[k] * t2.slip_dir[k]
    sol2 = _solved(sub, t2, sol_t)
    if sol2 is None:
        return None
    t2.nit = 0
    dense, _n = sub.dense(sol2)
    sub.snapped = sub.snapped or snapped
    return t2, sol2, dense, nit


def _snapped(sub: Problem, trial: State, sol0, budget):
    """The frictionless contact equilibrium of the loads of ``sub`` found afresh from the rod
    without contact forces (the contacts of ``trial`` forgotten): ``(state, rod, status,
    nit)``."""
    bare = State()
    sol_free = _solved(sub, bare, sol0)
    if sol_free is None:
        return bare, sol0, ContactStatus.ROD_FAILED, 0
    dense, _n = sub.dense(sol_free)
    t2, sol_t, status, _m = active_set(sub, bare, sol_free, dense, budget)
    return t2, sol_t, status, t2.nit


def _touch_down(prob, st, dense_prev, dense_new):
    """The deepest penetration [m] of a penetrating stretch that holds no candidate (a new
    contact) and its gap in the previous accepted state, or None."""
    taken = {(round(s / prob.s_check[0]) - 1, k) for s, k in st.active}
    worst = None
    for k in range(dense_new.shape[0]):
        idx = np.flatnonzero(dense_new[k] < -prob.tol)
        if not idx.size:
            continue
        for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            if any((j, k) in taken for j in range(run[0] - 1, run[-1] + 2)):
                continue
            j = run[int(np.argmin(dense_new[k, run]))]
            if worst is None or dense_new[k, j] < worst[0]:
                worst = (float(dense_new[k, j]), float(dense_prev[k, j]))
    return worst


def _step(sub: Problem, st: State, sol, dense_prev, budget, refine):
    """One continuation step with friction: ``(outcome, state, rod, status, message, nit)``,
    outcome ``"ok"``, ``"fail"`` or a float (a shorter step that ends at a touch-down)."""
    trial = st.copy()
    trial.mode[trial.mode == SLIP] = STICK  # tried as stuck where it slid to (same forces)
    try:
        sol0 = sub.solve(trial, sol)
    except _Unstable as exc:
        return "fail", st, sol, ContactStatus.ROD_FAILED, str(exc), 0
    if not sol0.success:
        return "fail", st, sol, ContactStatus.ROD_FAILED, sol0.message, 0
    dense, _n = sub.dense(sol0)
    worst = _touch_down(sub, trial, dense_prev, dense)
    deep = worst is not None and worst[0] < -_TOUCH * sub.spec.length_m and worst[1] > 0.0
    if deep and refine:
        # a new contact: end the step where it touches (the gap is nearly linear in alpha)
        frac = (worst[1] + 0.5 * _TOUCH * sub.spec.length_m) / (worst[1] - worst[0])
        return min(max(frac, 1e-3), 0.999), st, sol, ContactStatus.CONVERGED, "", 0
    return _passes(sub, st, trial, sol0, dense, budget, sol)


def _passes(sub: Problem, st: State, trial: State, sol0, dense, budget, sol):
    """The stick/slip passes of one step from ``trial`` (the rod ``sol0`` solved with its
    forces, ``dense`` its check gaps): ``(outcome, state, rod, status, message, nit)``; on
    failure the state ``st`` and the rod ``sol`` the step started from."""
    nit = 0
    released = 0
    lifted: dict = {}  # the anchors of the stick contacts that lifted off in this step
    for _ in range(_MAX_PASSES):
        t2, sol_t, status, message = active_set(sub, trial, sol0, dense, budget - nit)
        nit += t2.nit
        changed = _update_modes(sub, t2, sol_t, lifted)
        if status != ContactStatus.CONVERGED and not changed:
            rel = None
            if released < 2:
                rel = _release(sub, trial, sol0, budget - nit, snap=released > 0)
            if rel is None:
                return "fail", st, sol, status, message, nit
            released += 1
            trial, sol0, dense, k = rel
            nit += k
            continue
        if not changed:
            return "ok", t2, sol_t, status, message, nit
        t2.nit = 0
        trial = t2
        try:
            sol0 = sub.solve(trial, sol_t)
        except _Unstable as exc:
            return "fail", st, sol, ContactStatus.ROD_FAILED, str(exc), nit
        if not sol0.success:
            return "fail", st, sol, ContactStatus.ROD_FAILED, sol0.message, nit
        dense, _n = sub.dense(sol0)
    return "fail", st, sol, ContactStatus.NOT_CONVERGED, "the stick/slip set did not settle", nit


#: Newton iterations along the whole continuation, in units of the per-step budget: a
#: stretch that settles on the surface takes many (the C-clip with mu = 0.8: 800 with
#: max_iter = 200), and a failing path stops after this many instead of running on
_PATH_BUDGET = 5


def friction_continuation(prob: Problem, initial, max_iter: int):
    """The contact statics with Coulomb friction along ``alpha * (P, loads)``, alpha from 0
    to 1: the order in which a finger closes on an object, which friction remembers."""
    sub0 = prob.scaled(0.0)
    sol = sub0.solve_plain(initial)
    prob.nfev += 1
    dense_prev, _n = sub0.dense(sol)
    st = State()
    alpha, step, total, sets = 0.0, 0.25, 0, 0
    message = ""
    snaps = []  # the load factors of the accepted steps in which a contact snapped
    while alpha < 1.0:
        a_try = min(1.0, alpha + step)
        sub = prob.scaled(a_try)
        # the budget of Newton iterations is per step: a stretch that settles on the
        # surface takes many (nearly singular stick sets, released slips)
        out, trial, sol_t, status, message, nit = _step(
            sub, st, sol, dense_prev, max_iter, step > 1e-5
        )
        total += nit
        sets += trial.sets
        prob.nfev += sub.nfev
        if isinstance(out, float):
            step = (a_try - alpha) * out
            continue
        if out == "ok":
            g_t, n_t, pts = sub.query(sol_t, trial)
            touched = (trial.mode == FREE) & (trial.lam > 0.0)
            # from now on it holds where it touched down or slid to (a slipping contact is
            # tried as stuck at the next step, and slips again if the cone cannot hold it)
            trial.mode[touched] = STICK
            moved = touched | (trial.mode == SLIP)
            # on the surface exactly (the point touched within the tolerance)
            # (a slipping one where its friction holds it: ``anchor = p + c_t f_t``)
            trial.anchor[moved] = (
                pts[moved] - g_t[moved, None] * n_t[moved] + sub.stick_c * trial.ft[moved]
            )
            alpha, sol, st = a_try, sol_t, trial
            if sub.snapped:
                snaps.append(alpha)
            dense_prev, _n = sub.dense(sol)
            step = min(2.0 * step, 0.25)
        else:
            step *= 0.5
            if step < 1e-5 or total >= _PATH_BUDGET * max_iter:
                st.nit, st.sets = total, sets
                if total >= _PATH_BUDGET * max_iter:
                    status = ContactStatus.ITERATION_LIMIT
                    message = (
                        f"{total} Newton iterations along the path (at most "
                        f"{_PATH_BUDGET} x max_iter = {_PATH_BUDGET * max_iter})"
                    )
                elif status == ContactStatus.CONVERGED:
                    status = ContactStatus.NOT_CONVERGED
                return (
                    st,
                    sol,
                    status,
                    f"{message} (contact continuation with friction stopped at "
                    f"{100 * alpha:.1f} % of the pressures and loads)",
                )
    st.nit, st.sets = total, sets
    message = summary(st)
    if snaps:  # not hidden: where a contact slid away from the end of its slip equilibria
        at = ", ".join(f"{100 * a:.1f} %" for a in snaps)
        message += (
            f" (a contact snapped in the step to {at} of the pressures and loads: its slip "
            "equilibria ended in a fold, it slid to the frictionless equilibrium there)"
        )
    return st, sol, ContactStatus.CONVERGED, message
