"""Numba kernels of the global minimisation of the free angles' objective on the torus: a coarse
grid, finite-difference Newton polishing with the tie-break towards the best planar member,
and the warm-started search (``docs/curves.md``). The family members and their energies are
in :mod:`softshape.curves._angle_kernels`; the numpy reference twins live in the test support
(``tests/_support``).
"""

from __future__ import annotations

import math

import numpy as np

from .._kernel_cache import njit
from ._angle_kernels import (
    _AGREE,
    _W24,
    _W32,
    _X24,
    _X32,
    _nb_bv,
    _nb_coeffs,
    _nb_energy_mesh,
    _nb_energy_on_mesh,
    _nb_energy_rule,
    _nb_family_energy,
    _nb_grid_energy,
    _nb_hopf_power,
)

#: Default coarse grid size per angle and number of grid minima polished.
GRID = 16
STARTS = 4

_TWO_PI = 2.0 * math.pi
# finite-difference stencil of the polish (offsets in steps): +-x, +-y, (+1, +1), (-1, -1),
# then +-2x, +-2y for the fourth-order gradient
_STX = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 2.0, -2.0, 0.0, 0.0])
_STY = np.array([0.0, 0.0, 1.0, -1.0, 1.0, -1.0, 0.0, 0.0, 2.0, -2.0])
# Tolerances (dimensionless)
_FD_H = 1e-4  # finite-difference step of the Newton polishing [rad]
_SHORT = 1e-5  # a step shorter than this [rad] that passed only after shrinking ends the polish
_SLACK_STEP = 1e-3  # Newton steps (positive-definite Hessian) shorter than this [rad] ...
_SLACK = 1e-13  # ... are accepted if the objective grows by less than this (relative)
_REFREEZE = 1e-3  # after an accepted step longer than this [rad] the quadrature is re-chosen
_XTOL = 1e-7  # a positive-definite Newton step shorter than this [rad] ends the polish
_FINE = 1e-2  # after a step shorter than this [rad] the polish's gradient is fourth order
#: Tie-break of the optimal angles: the polished objective is ``E (1 + TIE d)`` with ``d`` the
#: periodic squared distance ``sum(2 - 2 cos(psi - psi_anchor))`` to the best planar member
#: (docs/curves.md, "Choosing the free angles").
TIE = 1e-5
#: Coarse grid of the warm-started search's check.
WARM_GRID = 8
_ANCHOR_START = 2.0  # the full search polishes the anchor if its energy is within this factor
_WARM_MARGIN = 1e-12  # a coarse grid point lower than the warm result by more than this rejects it


# --------------------------------------------------------------------------------------------
# optimisation on the torus (numba)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _nb_objective(kind, td, x, y, accurate, cutoff, A, P):  # pragma: no cover - compiled
    if kind == 0:
        return _nb_family_energy(td, x, y, accurate, cutoff, A, P)
    return _nb_bv(td, x, y, A)


@njit(cache=True, inline="always")
def _nb_tie(x, y, ax, ay, tie):  # pragma: no cover - compiled
    """The tie-break factor ``1 + tie d``."""
    return 1.0 + tie * (4.0 - 2.0 * math.cos(x - ax) - 2.0 * math.cos(y - ay))


@njit(cache=True)
def _nb_frozen(kind, td, x, y, edges, ne, ax, ay, tie, A, P):  # pragma: no cover - compiled
    """The polishing objective: for the energy, a fixed quadrature (frozen mesh), so that the
    objective is a smooth function of the angles for the finite differences, times the
    tie-break factor ``1 + tie d`` (``d`` the periodic squared distance of (x, y) to the
    anchor (ax, ay))."""
    if kind == 0:
        rho = _nb_coeffs(td, math.cos(x), math.sin(x), math.cos(y), math.sin(y), A)
        if rho <= 0.0:
            return 1e300
        _nb_hopf_power(A, P)
        f = _nb_energy_on_mesh(P, edges, ne)
        if tie > 0.0:
            f *= _nb_tie(x, y, ax, ay, tie)
        return f
    return _nb_bv(td, x, y, A)


@njit(cache=True)
def _nb_freeze(kind, td, x, y, edges, A, P):  # pragma: no cover - compiled
    """Choose the quadrature of the polish from the member at (x, y): the 32-point rule if it
    agrees with 24 points, else the adaptive mesh of this member. Returns the edge count."""
    if kind != 0:
        return 0
    rho = _nb_coeffs(td, math.cos(x), math.sin(x), math.cos(y), math.sin(y), A)
    if rho <= 0.0:
        return 0
    _nb_hopf_power(A, P)
    e24 = _nb_energy_rule(P, 0.0, 1.0, _X24, _W24)
    e32 = _nb_energy_rule(P, 0.0, 1.0, _X32, _W32)
    if abs(e32 - e24) <= _AGREE * e32:
        return 0
    return _nb_energy_mesh(P, edges)


@njit(cache=True)
def _nb_modified_newton(gx, gy, hxx, hyy, hxy):  # pragma: no cover - compiled
    """Newton step with the Hessian's eigenvalues replaced by their absolute values (floored at
    1e-8 of the largest): a descent direction that follows flat valleys."""
    tr = 0.5 * (hxx + hyy)
    dd = math.sqrt(0.25 * (hxx - hyy) ** 2 + hxy * hxy)
    l1 = tr + dd
    l2 = tr - dd
    ax = hxy
    ay = l1 - hxx
    bx = l1 - hyy
    by = hxy
    if ax * ax + ay * ay >= bx * bx + by * by:
        vx, vy = ax, ay
    else:
        vx, vy = bx, by
    nv = math.sqrt(vx * vx + vy * vy)
    if nv == 0.0:
        vx, vy = 1.0, 0.0
    else:
        vx /= nv
        vy /= nv
    lm = max(abs(l1), abs(l2))
    if not lm > 0.0:
        return -gx, -gy
    m1 = max(abs(l1), 1e-8 * lm)
    m2 = max(abs(l2), 1e-8 * lm)
    c1 = (vx * gx + vy * gy) / m1
    c2 = (-vy * gx + vx * gy) / m2
    return -(c1 * vx - c2 * vy), -(c1 * vy + c2 * vx)


@njit(cache=True)
def _nb_polish(kind, td, x, y, delta, ax, ay, tie, A, P):  # pragma: no cover - compiled
    """Finite-difference Newton with a trust radius from (x, y) on the objective times the
    tie-break factor ``1 + tie d`` (anchor (ax, ay)); returns (x, y, f, F, nfev, convex), f the
    accurate objective at the result, F = f (1 + tie d), convex whether every iteration had a
    positive-definite Hessian.

    The objective uses a quadrature frozen at the start point (smooth in the angles). The
    Hessian is a second-order central difference, the gradient too until a step is shorter
    than ``_FINE``, then a fourth-order one; the polish ends when a Newton step of a
    positive-definite Hessian (with the fourth-order gradient) is shorter than ``_XTOL``."""
    h = _FD_H
    edges = np.empty(260)
    ne = _nb_freeze(kind, td, x, y, edges, A, P)
    e = _nb_frozen(kind, td, x, y, edges, ne, ax, ay, tie, A, P)
    nfev = 1
    convex = True
    fine = False
    fs = np.empty(10)
    for _ in range(60):
        # the stencil (one call site: the objective is compiled into the loop once)
        nst = 10 if fine else 6
        for k in range(nst):
            fs[k] = _nb_frozen(
                kind, td, x + _STX[k] * h, y + _STY[k] * h, edges, ne, ax, ay, tie, A, P
            )
        nfev += nst
        exp_ = fs[0]
        exm = fs[1]
        eyp = fs[2]
        eym = fs[3]
        exy = fs[4]
        emm = fs[5]
        if fine:
            gx = (8.0 * (exp_ - exm) - (fs[6] - fs[7])) / (12.0 * h)
            gy = (8.0 * (eyp - eym) - (fs[8] - fs[9])) / (12.0 * h)
        else:
            gx = (exp_ - exm) / (2.0 * h)
            gy = (eyp - eym) / (2.0 * h)
        hxx = (exp_ - 2.0 * e + exm) / (h * h)
        hyy = (eyp - 2.0 * e + eym) / (h * h)
        hxy = (exy + emm - exp_ - exm - eyp - eym + 2.0 * e) / (2.0 * h * h)
        det = hxx * hyy - hxy * hxy
        newton = hxx > 0.0 and det > 0.0
        convex = convex and newton
        if newton:
            sx = -(hyy * gx - hxy * gy) / det
            sy = -(hxx * gy - hxy * gx) / det
        else:
            sx, sy = _nb_modified_newton(gx, gy, hxx, hyy, hxy)
            if sx == 0.0 and sy == 0.0:
                break
        sn = math.sqrt(sx * sx + sy * sy)
        if newton and sn < _XTOL and fine:
            # converged: the minimiser is this step away (to the Hessian's accuracy)
            x += sx
            y += sy
            break
        # near the minimiser (a step below _FINE) the gradient is taken to fourth order
        fine = fine or sn < _FINE
        if sn > delta:
            sx *= delta / sn
            sy *= delta / sn
            sn = delta
        # a short Newton step may change the objective by less than its rounding noise (in a
        # flat valley): accept it within that noise
        slack = _SLACK * abs(e) if (newton and sn < _SLACK_STEP) else 0.0
        accepted = False
        shrunk = 0
        while sn >= 1e-11:
            et = _nb_frozen(kind, td, x + sx, y + sy, edges, ne, ax, ay, tie, A, P)
            nfev += 1
            if et <= e + slack:
                accepted = True
                break
            sx *= 0.25
            sy *= 0.25
            sn *= 0.25
            shrunk += 1
        if accepted and not newton and et < 0.5 * e:
            # steep descent (a near-cusp start): extrapolate while the objective keeps falling
            for _ in range(8):
                if 2.0 * sn > delta:
                    break
                e2 = _nb_frozen(kind, td, x + 2.0 * sx, y + 2.0 * sy, edges, ne, ax, ay, tie, A, P)
                nfev += 1
                if not e2 < et:
                    break
                sx *= 2.0
                sy *= 2.0
                sn *= 2.0
                et = e2
        if accepted:
            x += sx
            y += sy
            e = et
            if 2.0 * sn > delta:
                delta = min(2.0 * sn, 1.5)
            if sn > _REFREEZE:
                # far from where the quadrature was chosen: choose it again here
                ne = _nb_freeze(kind, td, x, y, edges, A, P)
                e = _nb_frozen(kind, td, x, y, edges, ne, ax, ay, tie, A, P)
                nfev += 1
        # stuck: a tiny step, or a short step that only passed after shrinking (the quadratic
        # model is then limited by the finite-difference error)
        if sn < 1e-9 or (shrunk >= 2 and sn < _SHORT):
            break
    f = _nb_objective(kind, td, x, y, np.bool_(True), 1e300, A, P)
    F = f * _nb_tie(x, y, ax, ay, tie) if tie > 0.0 else f
    return x, y, f, F, nfev + 1, convex


@njit(cache=True)
def _nb_anchor(kind, td, A, P):  # pragma: no cover - compiled
    """The tie-break's anchor and weight: for the energy (kind 0) the planar member of the
    lowest fast (grid) energy, none for the C1 family. Returns (ax, ay, tie, its fast
    energy)."""
    if kind != 0:
        return 0.0, 0.0, 0.0, np.inf
    h = 0.5 * math.pi
    c1 = math.cos(h)
    s1 = math.sin(h)
    c3 = math.cos(3.0 * h)
    s3 = math.sin(3.0 * h)
    best = np.inf
    ib = 0
    for k in range(4):
        e = _nb_grid_energy(
            td,
            c1 if k < 2 else c3,
            s1 if k < 2 else s3,
            c1 if k % 2 == 0 else c3,
            s1 if k % 2 == 0 else s3,
            A,
            P,
        )
        if e < best:
            best = e
            ib = k
    return (h if ib < 2 else 3.0 * h), (h if ib % 2 == 0 else 3.0 * h), TIE, best


@njit(cache=True)
def _nb_minimise(kind, td, G, K, A, P, x0, y0, warm):  # pragma: no cover - compiled
    """Global minimum on the torus: G x G grid, Newton polishing of the K best grid minima.

    For the energy (kind 0) the polished objective carries the tie-break (``_nb_polish``), the
    tie-break's anchor is polished too (if its energy is within ``_ANCHOR_START`` of the
    grid's lowest), and the polished minima are compared by the tie-broken objective. Returns
    (x, y, objective, nfev).

    ``warm`` (kind 0): first the warm-started search. Newton polishing from the better (by the
    tie-broken objective) of (x0, y0) (skipped if not finite) and the anchor; if an iteration
    met a Hessian that is not positive definite (a saddle on the way, such as a planar member
    between two mirror minima), also from the result's mirror image through the start, the
    better kept. The result is returned when no point of a coarse ``WARM_GRID`` x
    ``WARM_GRID`` grid has a lower tie-broken fast energy, else the full search runs. (One
    loop over the starts of both phases: a single call site of the polish keeps the compile
    time down.)"""
    ax, ay, tie, ea = _nb_anchor(kind, td, A, P)
    nfev = 4 if kind == 0 else 0
    xs = np.empty(K + 1)
    ys = np.empty(K + 1)
    bx = 0.0
    by = 0.0
    be = np.inf
    bF = np.inf
    ns = 0
    phase = 1  # 0: warm polishes, 1: the full search's grid is next, 2: full polishes
    delta = 0.5 * _TWO_PI / WARM_GRID
    sx = ax
    sy = ay
    if warm and kind == 0:
        phase = 0
        if math.isfinite(x0) and math.isfinite(y0):
            e0 = _nb_grid_energy(td, math.cos(x0), math.sin(x0), math.cos(y0), math.sin(y0), A, P)
            nfev += 1
            if e0 * _nb_tie(x0, y0, ax, ay, tie) < ea:
                sx, sy = x0, y0
        xs[0] = sx
        ys[0] = sy
        ns = 1
    k = 0
    while True:
        if k == ns:
            if phase == 2:
                break
            if phase == 0:
                # the warm result stands unless a coarse grid point is lower
                Gw = WARM_GRID
                stw = _TWO_PI / Gw
                cw, sw = _nb_grid_cos_sin(Gw)
                # the tie-break's cosines per row and column (as _nb_tie computes them)
                tx = np.empty(Gw)
                ty = np.empty(Gw)
                for i in range(Gw):
                    tx[i] = 2.0 * math.cos(i * stw - ax)
                    ty[i] = 2.0 * math.cos(i * stw - ay)
                ok = True
                for i in range(Gw):
                    for j in range(Gw):
                        v = _nb_grid_energy(td, cw[i], sw[i], cw[j], sw[j], A, P)
                        nfev += 1
                        tf = 1.0 + tie * (4.0 - tx[i] - ty[j])
                        if v * tf < bF * (1.0 - _WARM_MARGIN):
                            ok = False
                            break
                    if not ok:
                        break
                if ok:
                    return bx % _TWO_PI, by % _TWO_PI, be, nfev
                bx = 0.0
                by = 0.0
                be = np.inf
                bF = np.inf
            phase = 2
            ns = _nb_grid_starts(kind, td, G, K, ax, ay, tie, ea, xs, ys, A, P)
            nfev += G * G
            delta = _TWO_PI / G
            k = 0
            continue
        x, y, e, F, nf, convex = _nb_polish(kind, td, xs[k], ys[k], delta, ax, ay, tie, A, P)
        nfev += nf
        if F < bF:
            bF = F
            be = e
            bx = x
            by = y
        if phase == 0 and k == 0 and not convex:
            # a saddle on the way: also from the result's mirror image through the start
            xs[1] = 2.0 * sx - x
            ys[1] = 2.0 * sy - y
            ns = 2
        k += 1
    return bx % _TWO_PI, by % _TWO_PI, be, nfev


@njit(cache=True)
def _nb_grid_cos_sin(G):  # pragma: no cover - compiled
    """Cosines and sines (G,) of the angles ``2 pi i / G`` of a G x G grid on the torus."""
    step = _TWO_PI / G
    cs = np.empty(G)
    sn = np.empty(G)
    for i in range(G):
        cs[i] = math.cos(i * step)
        sn[i] = math.sin(i * step)
    return cs, sn


@njit(cache=True)
def _nb_grid_starts(kind, td, G, K, ax, ay, tie, ea, xs, ys, A, P):  # pragma: no cover
    """The full search's starts into xs, ys (>= K + 1): the K lowest local minima of the
    G x G grid, then the anchor (kind 0; unless it is one of them, or its energy ea is more than
    ``_ANCHOR_START`` times the grid's lowest). Returns their number."""
    E = np.empty((G, G))
    step = _TWO_PI / G
    cs, sn = _nb_grid_cos_sin(G)
    for i in range(G):
        for j in range(G):
            if kind == 0:
                E[i, j] = _nb_grid_energy(td, cs[i], sn[i], cs[j], sn[j], A, P)
            else:
                E[i, j] = _nb_bv(td, i * step, j * step, A)
    best_v = np.full(K, np.inf)
    best_i = np.zeros(K, np.int64)
    best_j = np.zeros(K, np.int64)
    for i in range(G):
        for j in range(G):
            v = E[i, j]
            if v >= best_v[K - 1]:
                continue
            ok = True
            for di in range(-1, 2):
                for dj in range(-1, 2):
                    if (di != 0 or dj != 0) and E[(i + di) % G, (j + dj) % G] < v:
                        ok = False
            if not ok:
                continue
            k = K - 1
            while k > 0 and best_v[k - 1] > v:
                best_v[k] = best_v[k - 1]
                best_i[k] = best_i[k - 1]
                best_j[k] = best_j[k - 1]
                k -= 1
            best_v[k] = v
            best_i[k] = i
            best_j[k] = j
    anchor = tie > 0.0 and ea <= _ANCHOR_START * best_v[0]
    n = 0
    for k in range(K):
        if not best_v[k] < np.inf:
            break
        xs[n] = best_i[k] * step
        ys[n] = best_j[k] * step
        if abs(xs[n] - ax) < 1e-12 and abs(ys[n] - ay) < 1e-12:
            anchor = False
        n += 1
    if anchor:
        xs[n] = ax
        ys[n] = ay
        n += 1
    return n


@njit(cache=True)
def _nb_planar_best(td, A, P):  # pragma: no cover - compiled
    """Index (0..3) and energy of the lowest-energy planar candidate (canonical units).

    The accurate energies are taken in the order of the fast (16-point) ones, each cut off at
    the lowest so far (an adaptive integration stops once it exceeds it): the same minimum and
    index (the lowest index among equal energies) as in index order, for less work when the
    loops of the other candidates would need adaptive quadrature."""
    h = 0.5 * math.pi
    fast = np.empty(4)
    for k in range(4):
        p0 = h if k < 2 else 3.0 * h
        p2 = h if k % 2 == 0 else 3.0 * h
        fast[k] = _nb_family_energy(td, p0, p2, np.bool_(False), 1e300, A, P)
    # the four indices by fast energy (insertion sort: stable)
    order = np.arange(4)
    for i in range(1, 4):
        j = i
        while j > 0 and fast[order[j - 1]] > fast[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1
    best = 1e300
    ib = 0
    for r in range(4):
        k = order[r]
        p0 = h if k < 2 else 3.0 * h
        p2 = h if k % 2 == 0 else 3.0 * h
        e = _nb_family_energy(td, p0, p2, np.bool_(True), best, A, P)
        if e < best or (e == best and k < ib):
            best = e
            ib = k
    return ib, best
