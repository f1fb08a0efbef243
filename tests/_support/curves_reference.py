"""Pure-numpy twins of the numba kernels of softshape.curves (the reference paths the tests
compare the kernels with): family members and energies of the free angles, the global energy
minimisation, and the fixed-angle G1 construction.

They implement the same algorithms as the kernels (``softshape.curves._angle_kernels``,
``_ph_kernels``) with the same tolerances, vectorised over angles where that is natural.
"""

from __future__ import annotations

import math

import numpy as np

from softshape.curves import i_product, multiply, quaternion_from_matrix
from softshape.curves._angle_kernels import (
    _ADAPT_RTOL,
    _AGREE,
    _W10,
    _W16,
    _W24,
    _W32,
    _X10,
    _X16,
    _X24,
    _X32,
)
from softshape.curves._angle_search_kernels import (
    _ANCHOR_START,
    _FD_H,
    _FINE,
    _REFREEZE,
    _SHORT,
    _SLACK,
    _SLACK_STEP,
    _XTOL,
    GRID,
    STARTS,
    TIE,
)
from softshape.curves.angles import _np_family_coefficients, _pose


def family_energy(p0, t0, p1, t1, length, psi0, psi2, *, normal=None) -> np.ndarray:
    """numpy twin of :func:`softshape.curves.family_energy`."""
    _R, D, lam, tc, tf = _pose(p0, t0, p1, t1, length, normal)
    psi0, psi2 = np.broadcast_arrays(
        np.asarray(psi0, dtype=np.float64), np.asarray(psi2, dtype=np.float64)
    )
    A, _ = _np_family_coefficients(tc, tf, lam, psi0, psi2)
    return energy_accurate(A) / D


def optimal_angles(
    p0, t0, p1, t1, length, *, normal=None, grid=GRID, starts=STARTS
) -> tuple[float, float, float]:
    """numpy twin of :func:`softshape.curves.optimal_angles`."""
    _R, D, lam, tc, tf = _pose(p0, t0, p1, t1, length, normal)
    x, y, e = minimise_energy(tc, tf, lam, int(grid), int(starts))
    return float(x), float(y), float(e / D)


def energy_integrand(A: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4 |w|^2 / sigma^3 at parameters t (..., m) for coefficients A (..., 3, 4)."""
    al = A[..., 0] + 1j * A[..., 1]
    be = A[..., 3] + 1j * A[..., 2]
    p = [al[..., 0], 2 * (al[..., 1] - al[..., 0]), al[..., 0] - 2 * al[..., 1] + al[..., 2]]
    q = [be[..., 0], 2 * (be[..., 1] - be[..., 0]), be[..., 0] - 2 * be[..., 1] + be[..., 2]]
    w = [
        p[0] * q[1] - p[1] * q[0],
        2 * (p[0] * q[2] - p[2] * q[0]),
        p[1] * q[2] - p[2] * q[1],
    ]
    ex = (..., None)
    a_ = p[0][ex] + t * (p[1][ex] + t * p[2][ex])
    b_ = q[0][ex] + t * (q[1][ex] + t * q[2][ex])
    w_ = w[0][ex] + t * (w[1][ex] + t * w[2][ex])
    s = np.abs(a_) ** 2 + np.abs(b_) ** 2
    return 4.0 * np.abs(w_) ** 2 / s**3


def energy_fast(A: np.ndarray) -> np.ndarray:
    return energy_integrand(A, _X16) @ _W16


def energy_accurate(A: np.ndarray) -> np.ndarray:
    """Accurate energies (...) of coefficient arrays (..., 3, 4)."""
    A = np.asarray(A, dtype=np.float64)
    batch = A.shape[:-2]
    Af = A.reshape(-1, 3, 4)
    e24 = energy_integrand(Af, _X24) @ _W24
    e32 = energy_integrand(Af, _X32) @ _W32
    out = e32.copy()
    for k in np.flatnonzero(~(np.abs(e32 - e24) <= _AGREE * e32)):
        out[k] = energy_adaptive(Af[k])
    return out.reshape(batch)


def energy_adaptive(A: np.ndarray, *, return_edges: bool = False):
    """Level-by-level vectorised bisection with the 10-point rule; with
    ``return_edges`` also the edges of the accepted intervals."""

    def rule(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        t = a[:, None] + (b - a)[:, None] * _X10
        return (energy_integrand(A, t) @ _W10) * (b - a)

    a = np.array([0.0])
    b = np.array([1.0])
    v = rule(a, b)
    total = 0.0
    est = float(v[0])
    left = [np.zeros(0)]
    for _ in range(60):
        if a.size == 0:
            break
        m = 0.5 * (a + b)
        vl = rule(a, m)
        vr = rule(m, b)
        ok = (np.abs(vl + vr - v) <= _ADAPT_RTOL * max(est, total)) | (b - a < 1e-12)
        total += float(np.sum((vl + vr)[ok]))
        left.append(np.concatenate([a[ok], m[ok]]))
        est = max(est, float(np.max(vl + vr)))
        keep = ~ok
        a = np.concatenate([a[keep], m[keep]])
        b = np.concatenate([m[keep], b[keep]])
        v = np.concatenate([vl[keep], vr[keep]])
    total += float(np.sum(v))
    if return_edges:
        left.append(a)
        return total, np.concatenate([np.sort(np.concatenate(left)), [1.0]])
    return total


def minimise_energy(
    tc: np.ndarray, tf: np.ndarray, lam: float, G: int, K: int
) -> tuple[float, float, float]:
    """Same algorithm as ``_nb_minimise`` for the energy (with its tie-break), in numpy."""
    step = 2.0 * np.pi / G
    g = np.arange(G) * step
    A, _ = _np_family_coefficients(tc, tf, lam, g[:, None], g[None, :])
    E = energy_fast(A)
    nb = np.stack([np.roll(np.roll(E, di, 0), dj, 1) for di in (-1, 0, 1) for dj in (-1, 0, 1)])
    is_min = np.all(E[None] <= nb, axis=0)
    idx = np.argwhere(is_min)
    vals = E[is_min]
    order = np.argsort(vals, kind="stable")[:K]
    # the tie-break's anchor: the planar member of the lowest fast energy
    hp = 0.5 * np.pi
    pc = np.array([[hp, hp], [hp, 3 * hp], [3 * hp, hp], [3 * hp, 3 * hp]])
    Ap, _ = _np_family_coefficients(tc, tf, lam, pc[:, 0], pc[:, 1])
    ep = energy_fast(Ap)
    ax, ay = pc[int(np.argmin(ep))]

    def tie(x: float, y: float) -> float:
        return 1.0 + TIE * (4.0 - 2.0 * math.cos(x - ax) - 2.0 * math.cos(y - ay))

    starts = [tuple(idx[o] * step) for o in order]
    if (
        not any(abs(x0 - ax) < 1e-12 and abs(y0 - ay) < 1e-12 for x0, y0 in starts)
        and ep.min() <= _ANCHOR_START * vals[order[0]]
    ):
        starts.append((ax, ay))

    def f_accurate(x: float, y: float) -> float:
        A1, _ = _np_family_coefficients(tc, tf, lam, np.array(x), np.array(y))
        return float(energy_accurate(A1[None])[0])

    best = (np.inf, 0.0, 0.0, np.inf)
    h = _FD_H
    for x, y in starts:
        delta = step
        # quadrature frozen where the polish starts, and again after long steps (_nb_polish)
        frozen: dict = {"edges": None}

        def freeze(x: float, y: float, frozen: dict = frozen) -> None:
            A0, _ = _np_family_coefficients(tc, tf, lam, np.array(x), np.array(y))
            e24 = float(energy_integrand(A0, _X24) @ _W24)
            e32 = float(energy_integrand(A0, _X32) @ _W32)
            frozen["edges"] = (
                None
                if abs(e32 - e24) <= _AGREE * e32
                else energy_adaptive(A0, return_edges=True)[1]
            )

        def f(x: float, y: float, frozen: dict = frozen) -> float:
            A1, _ = _np_family_coefficients(tc, tf, lam, np.array(x), np.array(y))
            edges = frozen["edges"]
            if edges is None:
                return float(energy_integrand(A1, _X32) @ _W32) * tie(x, y)
            a, b = edges[:-1], edges[1:]
            t = a[:, None] + (b - a)[:, None] * _X10
            return float(np.sum((energy_integrand(A1, t) @ _W10) * (b - a))) * tie(x, y)

        freeze(x, y)
        e = f(x, y)
        fine = False
        for _ in range(60):
            exp_, exm, eyp, eym, exy, emm = (
                f(x + h, y),
                f(x - h, y),
                f(x, y + h),
                f(x, y - h),
                f(x + h, y + h),
                f(x - h, y - h),
            )
            if fine:
                ex2, exm2 = f(x + 2 * h, y), f(x - 2 * h, y)
                ey2, eym2 = f(x, y + 2 * h), f(x, y - 2 * h)
                gx = (8 * (exp_ - exm) - (ex2 - exm2)) / (12 * h)
                gy = (8 * (eyp - eym) - (ey2 - eym2)) / (12 * h)
            else:
                gx, gy = (exp_ - exm) / (2 * h), (eyp - eym) / (2 * h)
            hxx, hyy = (exp_ - 2 * e + exm) / h**2, (eyp - 2 * e + eym) / h**2
            hxy = (exy + emm - exp_ - exm - eyp - eym + 2 * e) / (2 * h**2)
            det = hxx * hyy - hxy * hxy
            newton = hxx > 0 and det > 0
            if newton:
                sx, sy = -(hyy * gx - hxy * gy) / det, -(hxx * gy - hxy * gx) / det
            else:
                lam_, V = np.linalg.eigh(np.array([[hxx, hxy], [hxy, hyy]]))
                mm = np.maximum(np.abs(lam_), 1e-8 * np.max(np.abs(lam_)))
                if not np.max(np.abs(lam_)) > 0:
                    mm = np.ones(2)
                st = -V @ ((V.T @ np.array([gx, gy])) / mm)
                sx, sy = float(st[0]), float(st[1])
                if sx == 0 and sy == 0:
                    break
            sn = math.hypot(sx, sy)
            if newton and sn < _XTOL and fine:
                x, y = x + sx, y + sy
                break
            fine = fine or sn < _FINE
            if sn > delta:
                sx, sy, sn = sx * delta / sn, sy * delta / sn, delta
            slack = _SLACK * abs(e) if (newton and sn < _SLACK_STEP) else 0.0
            accepted = False
            shrunk = 0
            while sn >= 1e-11:
                et = f(x + sx, y + sy)
                if et <= e + slack:
                    accepted = True
                    break
                sx, sy, sn = 0.25 * sx, 0.25 * sy, 0.25 * sn
                shrunk += 1
            if accepted and not newton and et < 0.5 * e:
                for _ in range(8):
                    if 2 * sn > delta:
                        break
                    e2 = f(x + 2 * sx, y + 2 * sy)
                    if not e2 < et:
                        break
                    sx, sy, sn, et = 2 * sx, 2 * sy, 2 * sn, e2
            if accepted:
                x, y, e = x + sx, y + sy, et
                if 2 * sn > delta:
                    delta = min(2 * sn, 1.5)
                if sn > _REFREEZE:
                    freeze(x, y)
                    e = f(x, y)
            if sn < 1e-9 or (shrunk >= 2 and sn < _SHORT):
                break
        e = f_accurate(x, y)
        if e * tie(x, y) < best[0]:
            best = (e * tie(x, y), x, y, e)
    return best[1] % (2 * np.pi), best[2] % (2 * np.pi), best[3]


def g1_reference(p0, t0, p1, t1, length, psi0, psi2, normal=None) -> tuple[np.ndarray, ...]:
    """World coefficients and control points of a fixed-angle G1 curve, in plain numpy."""
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    t0 = np.asarray(t0, float) / np.linalg.norm(t0)
    t1 = np.asarray(t1, float) / np.linalg.norm(t1)
    D = float(np.linalg.norm(p1 - p0))
    e1 = (p1 - p0) / D
    if normal is not None:
        nv = np.asarray(normal, float)
        c = nv - (nv @ e1) * e1
    else:
        c = np.cross(e1, t0)
        if np.linalg.norm(c) <= 1e-12:
            c = np.cross(e1, t1)
            if np.linalg.norm(c) <= 1e-12:
                c = np.cross(e1, np.eye(3)[int(np.argmin(np.abs(e1)))])
    e3 = c / np.linalg.norm(c)
    e2 = np.cross(e3, e1)
    R = np.stack([e1, e2, e3])
    Ac, _ = _np_family_coefficients(
        R @ t0, R @ t1, float(length) / D, np.array(psi0), np.array(psi2)
    )
    Q = quaternion_from_matrix(R.T)
    A = np.sqrt(D) * multiply(Q, Ac)
    a0, a1, a2 = A
    steps = [
        i_product(a0, a0) / 5,
        (i_product(a0, a1) + i_product(a1, a0)) / 10,
        (i_product(a0, a2) + 4 * i_product(a1, a1) + i_product(a2, a0)) / 30,
        (i_product(a1, a2) + i_product(a2, a1)) / 10,
        i_product(a2, a2) / 5,
    ]
    cp = p0 + np.cumsum(np.vstack([np.zeros(3), *steps]), axis=0)
    return A, cp
