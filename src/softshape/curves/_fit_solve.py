"""The least-squares stages of :func:`softshape.curves.fit_ph`.

1. arc-length correspondence: residual ``r(s_j) - q_j`` (in-plane components for planar fits);
2. orthogonal distance: the component of ``r(t_j) - q_j`` normal to the curve at the foot
   point ``t_j`` (the full distance where the foot point is an end of the spline).

Both run ``scipy.optimize.least_squares(method="lm")`` with the chain-rule Jacobians of
:mod:`softshape.curves._fit_kernels`; planar fits re-choose the lowest-energy planar candidate
of each section between solves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .._status import FitStatus
from ._fit_init import FitPoints, FitSetup
from ._fit_kernels import _nb_chain, _nb_jac, _nb_project, _nb_res1, _nb_res2

_FOLD = 1e-2  # a section whose speed drops below this fraction of its mean has folded back


class Chain:
    """The spline as a function of the fit parameters, built into shared work arrays.

    Parameters
    ----------
    setup : FitSetup
        Base pose, section lengths and plane.
    refs, nref : ndarray, shape (nsec, 3, 3) and (nsec, 3)
        Reference frames of the spatial end tangents and roll references of the sections.
    """

    def __init__(self, setup: FitSetup, refs: np.ndarray, nref: np.ndarray) -> None:
        nsec = setup.nsec
        self.planar = setup.planar
        self.lens = setup.lens
        self.args = (setup.planar, setup.pb, setup.tb, setup.lens, setup.E, refs, nref)
        self.E = setup.E
        self.A = np.empty((nsec, 3, 4))
        self.cp = np.empty((nsec, 6, 3))
        self.arc = np.empty((nsec, 6))
        self.cout = np.empty(nsec, np.int64)
        self.poses = np.empty((nsec + 1, 2, 3))
        self.big = 10.0 * setup.total
        self.free = np.full(nsec, -1, np.int64)
        #: planar candidate of each section (-1: choose the lowest-energy one)
        self.cand = np.full(nsec, -1, np.int64)
        self.nfev = 0
        self.njev = 0

    def build(self, x: np.ndarray, cand: np.ndarray) -> int:
        """Build the sections of x with the planar candidates cand; nonzero on failure."""
        return _nb_chain(
            x, *self.args, cand, False, self.A, self.cp, self.arc, self.cout, self.poses, 0
        )

    def choose(self, x: np.ndarray) -> bool:
        """Planar: the lowest-energy candidates at x; True if they changed."""
        if not self.planar or self.build(x, self.free):
            return False
        changed = bool(np.any(self.cout != self.cand))
        self.cand[:] = self.cout
        return changed

    def jacobian(self, x, sec, tloc, stage, end, T, J) -> None:
        _nb_jac(x, *self.args, self.cand, sec, tloc, stage, end, T, J)

    def min_speed_ratio(self) -> float:
        """Smallest ratio of parametric speed to its mean over the sections (65 samples each)."""
        t = np.linspace(0.0, 1.0, 65)
        out = np.inf
        for k in range(self.cp.shape[0]):
            h = 5.0 * np.diff(self.cp[k], axis=0)
            s = 1.0 - t
            B = np.stack([s**4, 4 * s**3 * t, 6 * s**2 * t**2, 4 * s * t**3, t**4], axis=1)
            sp = np.linalg.norm(B @ h, axis=1)
            out = min(out, float(np.min(sp)) / max(float(self.arc[k, 5]), 1e-300))
        return out


class _Stage:
    """Residuals and Jacobian of one stage; the Jacobian reuses the residual's build at x."""

    def __init__(self, chain: Chain, m: int) -> None:
        self.chain = chain
        self.m = m
        self._last: np.ndarray | None = None

    def _evaluate(self, r: np.ndarray) -> None:
        raise NotImplementedError

    def _jacobian(self, x: np.ndarray, J: np.ndarray) -> None:
        raise NotImplementedError

    def fun(self, x: np.ndarray) -> np.ndarray:
        self.chain.nfev += 1
        r = np.empty(self.m)
        self._last = None
        if self.chain.build(x, self.chain.cand):
            r[:] = self.chain.big
            return r
        self._evaluate(r)
        self._last = x.copy()
        return r

    def jac(self, x: np.ndarray) -> np.ndarray:
        self.chain.njev += 1
        J = np.empty((self.m, x.size), order="F")
        if self._last is None or not np.array_equal(x, self._last):
            if self.chain.build(x, self.chain.cand):
                J[:] = 0.0
                return J
            self._evaluate(np.empty(self.m))
        self._jacobian(x, J)
        return J


class ArcLengthStage(_Stage):
    """Stage 1: point j matched to the curve point at its arc length."""

    def __init__(self, chain: Chain, pts: FitPoints) -> None:
        super().__init__(chain, pts.m)
        self.pts = pts
        self._T = np.zeros((pts.q.shape[0], 2, 3))
        self._end = np.zeros(pts.q.shape[0], np.int64)

    def _evaluate(self, r: np.ndarray) -> None:
        c, p = self.chain, self.pts
        _nb_res1(c.cp, c.arc, p.starts, p.sloc, p.q, c.planar, c.E, p.tloc, r)

    def _jacobian(self, x: np.ndarray, J: np.ndarray) -> None:
        self.chain.jacobian(x, self.pts.sec, self.pts.tloc, 1, self._end, self._T, J)


class DistanceStage(_Stage):
    """Stage 2: normal components of ``r(t_j) - q_j`` at the foot points ``tg`` (in/out)."""

    def __init__(self, chain: Chain, pts: FitPoints, tg: np.ndarray, end: np.ndarray) -> None:
        N = pts.q.shape[0]
        super().__init__(chain, (1 if chain.planar else 2) * N)
        self.pts = pts
        self.tg = tg
        self.end = end
        self._Pm = np.empty((N, 2, 3))
        self._Aref = np.zeros((N, 3))

    def _evaluate(self, r: np.ndarray) -> None:
        c, q = self.chain, self.pts.q
        self.end[:] = _nb_project(c.cp, q, self.tg)
        _nb_res2(c.cp, q, self.tg, self.end, c.planar, c.E, r, self._Pm, self._Aref)

    def _jacobian(self, x: np.ndarray, J: np.ndarray) -> None:
        self.chain.jacobian(x, self.pts.sec, self.tg, 2, self.end, self._Pm, J)


@dataclass(frozen=True)
class Solve:
    """Outcome of one ``least_squares`` run."""

    x: np.ndarray
    status: FitStatus
    message: str
    cost: float

    @property
    def success(self) -> bool:
        return self.status == FitStatus.CONVERGED


def solve(stage: _Stage, x: np.ndarray, *, ftol: float, xtol: float, max_nfev: int) -> Solve:
    """One Levenberg-Marquardt solve of a stage from x."""
    try:
        res = least_squares(
            stage.fun,
            x,
            jac=stage.jac,
            method="lm",
            ftol=ftol,
            xtol=xtol,
            gtol=xtol,
            max_nfev=max_nfev,
        )
    except (ValueError, np.linalg.LinAlgError) as e:  # pragma: no cover - defensive
        return Solve(x, FitStatus.SOLVER_FAILED, f"least_squares failed: {e}", np.inf)
    if res.status > 0:
        status = FitStatus.CONVERGED
    elif res.status == 0:
        status = FitStatus.EVALUATION_LIMIT
    else:
        status = FitStatus.SOLVER_FAILED
    return Solve(res.x, status, str(res.message), float(res.cost))


def arc_length_stage(
    chain: Chain, pts: FitPoints, x0: np.ndarray, *, refine: bool, ftol, xtol, max_nfev
) -> Solve:
    """Stage 1 (on at most ~100 points when it only initialises the refinement), re-choosing
    the planar candidates up to three times."""
    N = pts.q.shape[0]
    nsec = chain.cp.shape[0]
    stride = max(1, math.ceil(N / 100)) if refine else 1
    sub = pts.subset(
        np.unique(np.concatenate([np.arange(0, N, stride), [N - 1]])), nsec, chain.planar
    )
    if sub.m < x0.size:
        sub = pts
    stage = ArcLengthStage(chain, sub)
    tol = 1e-6 if refine else ftol
    x = x0
    for _ in range(4):
        s = solve(stage, x, ftol=tol, xtol=xtol, max_nfev=max_nfev)
        x = s.x
        if not chain.choose(x):
            break
    chain.build(x, chain.cand)
    return s


def foot_points(chain: Chain, pts: FitPoints) -> tuple[np.ndarray, np.ndarray]:
    """Foot points ``tg`` (global parameters) of the points on the current chain, from their
    arc-length correspondences, and whether each is an end of the spline."""
    _nb_res1(
        chain.cp,
        chain.arc,
        pts.starts,
        pts.sloc,
        pts.q,
        chain.planar,
        chain.E,
        pts.tloc,
        np.empty(pts.m),
    )
    tg = pts.sec + pts.tloc
    end = _nb_project(chain.cp, pts.q, tg)
    return tg, end


def distance_stage(
    chain: Chain,
    pts: FitPoints,
    first: Solve,
    tg: np.ndarray,
    end: np.ndarray,
    *,
    ftol,
    xtol,
    max_nfev,
) -> Solve:
    """Stage 2 from the stage-1 result, keeping the stage-1 fit if the refinement folds a
    section back on itself (distances alone cannot see cusps or near-zero speed)."""
    stage = DistanceStage(chain, pts, tg, end)
    x = first.x
    x1 = x.copy()
    cand1 = chain.cand.copy()
    chain.build(x1, cand1)
    slow1 = chain.min_speed_ratio()
    cost1 = 0.5 * float(np.sum(stage.fun(x) ** 2))
    for _ in range(4):
        s = solve(stage, x, ftol=ftol, xtol=xtol, max_nfev=max_nfev)
        if s.cost <= cost1:
            x = s.x
        if not chain.choose(x):
            break
    chain.build(x, chain.cand)
    # converged only if both stages did
    out = Solve(x, max(s.status, first.status), s.message, s.cost)
    if chain.min_speed_ratio() < min(_FOLD, slow1):
        # back to the arc-length correspondence, now on all points to full tolerance
        chain.cand[:] = cand1
        s = solve(ArcLengthStage(chain, pts), x1, ftol=ftol, xtol=xtol, max_nfev=max_nfev)
        chain.build(s.x, chain.cand)
        out = Solve(
            s.x,
            s.status,
            "refinement rejected (it folded a section back on itself); arc-length fit: "
            + s.message,
            s.cost,
        )
    return out
