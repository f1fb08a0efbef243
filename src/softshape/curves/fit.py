"""Fitting a PH spline of prescribed section lengths to an ordered point set.

:func:`fit_ph` finds the spline, clamped at the base (position and tangent), with one PH
quintic of prescribed arc length per section, that best fits ordered points (an object contour
arc, motion-capture markers, a desired shape given as points).

Parametrisation: per section, the end pose. The end point is ``p_{k+1} = p_k + l_k g(y)`` with
``g(y) = y / sqrt(1 + |y|^2)`` mapping ``R^3`` (``R^2`` in the plane) onto the open ball of
radius ``l_k``, the set of end points reachable with arc length ``l_k``; the end tangent is the
exponential map of two parameters about a reference direction (one angle in the plane).
Spatial fits also fit the two free angles of each section (the member of the PH family closest
to the data, not the energy-optimal one); planar fits use the lowest-energy planar candidate,
as the forward model of a planar robot does.

Two stages, both ``scipy.optimize.least_squares(method="lm")`` with analytic chain-rule
Jacobians (finite differences only of the control points with respect to the pose parameters):

1. correspondence by arc length: point ``j`` is matched to the curve point at arc length
   ``s_j`` (the data's cumulative chord length from the base scaled to the spline length, or
   given ``arc_lengths``), residual ``r(s_j) - q_j``;
2. (``refine``) orthogonal distance: each point is projected onto the spline (Newton), the
   residual is the component of ``r(t_j) - q_j`` normal to the curve (the full vector where the
   foot point is an end), so the fit minimises the sum of squared point-to-curve distances.

``rms_m`` and ``max_m`` are always point-to-curve (closest-point) distances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._status import FitStatus
from .._validation import SoftshapeError, as_array, as_unit_vector, kernel_input
from ._angle_kernels import _nb_canonical
from ._fit_init import (
    FitPoints,
    data_arc_lengths,
    fit_setup,
    initial_parameters,
    initial_poses,
    sort_points,
)
from ._fit_kernels import _nb_project
from ._fit_solve import Chain, Solve, arc_length_stage, distance_stage, foot_points
from .ph_spline import PHSpline

__all__ = ["FitResult", "FitStatus", "fit_ph"]

_STRAIGHT_RTOL = 1e-9  # data this close (of the length) to the base tangent line are straight


@dataclass(frozen=True)
class FitResult:
    """Result of :func:`fit_ph` (scipy-style).

    Attributes
    ----------
    curve : PHSpline
        The fitted spline.
    rms_m, max_m : float
        Root-mean-square and largest point-to-curve distance of the data [m].
    success : bool
        The least-squares solver converged.
    status : FitStatus
        ``CONVERGED`` (0, ``success``), ``EVALUATION_LIMIT`` (a stage spent ``max_nfev``) or
        ``SOLVER_FAILED``.
    message : str
        Solver message (of the last stage), or why the fit is what it is.
    nit : int
        Jacobian evaluations (iterations), all stages.
    nfev : int
        Residual evaluations, all stages.
    residuals_m : ndarray, shape (N,)
        Point-to-curve distance of each data point [m].
    arc_lengths_m : ndarray, shape (N,)
        Arc length of each point's foot point on the curve [m].
    planar : bool
        Whether the fit was restricted to a plane.
    x : ndarray
        Final parameter vector.
    """

    curve: PHSpline
    rms_m: float
    max_m: float
    success: bool
    status: FitStatus
    message: str
    nit: int
    nfev: int
    residuals_m: np.ndarray = field(repr=False)
    arc_lengths_m: np.ndarray = field(repr=False)
    planar: bool = False
    x: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


def fit_ph(
    points: object,
    lengths: object,
    *,
    base_position: object,
    base_tangent: object,
    planar: bool | None = None,
    normal: object = None,
    arc_lengths: object = None,
    refine: bool | None = None,
    initial: PHSpline | None = None,
    max_nfev: int = 200,
    ftol: float = 1e-8,
    xtol: float = 1e-12,
) -> FitResult:
    """Fit a PH spline of prescribed section lengths, clamped at the base, to ordered points.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Ordered data points from the base towards the tip [m].
    lengths : array_like, shape (n,)
        Arc length of each section [m].
    base_position : array_like, shape (3,)
        Start point of the spline [m] (clamped).
    base_tangent : array_like, shape (3,)
        Start tangent (clamped, normalised here).
    planar : bool, optional
        Restrict the spline to a plane through the base containing the base tangent (the plane
        ``normal`` or the best-fitting such plane). Default: planar if the data lie in such a
        plane to 1e-9 of their extent.
    normal : array_like, shape (3,), optional
        Plane normal for planar fits (its component orthogonal to ``base_tangent``).
    arc_lengths : array_like, shape (N,), optional
        Arc length along the spline of each point (e.g. marker positions) [m]. Default: the
        cumulative chord length of base + points, scaled to the total length (the data are
        assumed to run from the base to the tip).
    refine : bool, optional
        Run the orthogonal-distance stage after the arc-length stage. Default: ``True`` without
        ``arc_lengths`` (the correspondence is only approximate), ``False`` with them.
    initial : PHSpline, optional
        Initial guess (e.g. the previous fit when tracking a moving robot): its section end
        poses and free angles. Default: poses from the data polyline, angles from a search.
    max_nfev : int
        Residual evaluations allowed per stage.
    ftol, xtol : float
        Tolerances of the solver (``scipy.optimize.least_squares``): relative reduction of the
        sum of squares (the default 1e-8 gives the optimal sum of squares to about 1e-7;
        zero-residual fits converge quadratically to rounding) and relative step (also used as
        ``gtol``).

    Returns
    -------
    FitResult
        ``curve`` (a :class:`PHSpline`), ``rms_m``, ``max_m`` (point-to-curve distances),
        ``success``, ``status``, ``message``, ``nit``, ``nfev``, ...
    """
    q = as_array(points, "points", shape=(None, 3), unit="m")
    lens = kernel_input(as_array(lengths, "lengths", shape=(None,), unit="m"))
    pb = kernel_input(as_array(base_position, "base_position", shape=(3,), unit="m"))
    tb = kernel_input(
        as_unit_vector(as_array(base_tangent, "base_tangent", shape=(3,)), "base_tangent")
    )
    nsec = lens.shape[0]
    N = q.shape[0]
    if nsec < 1:
        raise SoftshapeError("lengths: expected at least one section")
    if np.any(lens <= 0):
        raise SoftshapeError(f"lengths = {lens.tolist()} m: expected positive section lengths")
    if N < 2:
        raise SoftshapeError(f"points has {N} rows: expected at least 2 data points")
    sd = data_arc_lengths(q, pb, float(np.sum(lens)), arc_lengths)
    if refine is None:
        refine = arc_lengths is None
    straight = _straight_fit(q, pb, tb, lens)
    if straight is not None:
        return straight
    setup = fit_setup(q, pb=pb, tb=tb, lens=lens, normal=normal, planar=planar)
    P0, T0, angles0 = initial_poses(q, sd, setup, initial)
    x0, refs, nref = initial_parameters(q, sd, setup, P0=P0, T0=T0, angles0=angles0)
    perm, pts = sort_points(q, sd, setup)
    if pts.m < x0.size:
        raise SoftshapeError(
            f"points has {N} rows: too few for {x0.size} fit parameters ({nsec} sections)"
        )
    chain = Chain(setup, refs, nref)
    chain.choose(x0)
    opts = {"ftol": ftol, "xtol": xtol, "max_nfev": max_nfev}
    res = arc_length_stage(chain, pts, x0, refine=refine, **opts)
    tg, end = foot_points(chain, pts)
    if refine:
        res = distance_stage(chain, pts, res, tg, end, **opts)
        tg, _end = foot_points(chain, pts)
    curve = _fitted_curve(chain, res.x, nref, nplane=setup.nplane)
    return _result(curve, pts, perm, tg, res, chain)


def _straight_fit(
    q: np.ndarray, pb: np.ndarray, tb: np.ndarray, lens: np.ndarray
) -> FitResult | None:
    """Exactly straight data (a robot at rest): the straight spline, which the family of
    curved members only approaches as length / chord -> 1; None for other data."""
    Ltot = float(np.sum(lens))
    off = (q - pb) - np.outer((q - pb) @ tb, tb)
    if not (
        float(np.max(np.linalg.norm(off, axis=1))) <= _STRAIGHT_RTOL * Ltot
        and np.all((q - pb) @ tb >= -_STRAIGHT_RTOL * Ltot)
    ):
        return None
    breaks = np.concatenate([[0.0], np.cumsum(lens)])
    P = pb + np.outer(breaks, tb)
    curve = PHSpline.g1_chain(P, np.tile(tb, (lens.shape[0] + 1, 1)), lens)
    along = np.clip((q - pb) @ tb, 0.0, Ltot)
    dist = np.linalg.norm(q - (pb + np.outer(along, tb)), axis=1)
    return FitResult(
        curve=curve,
        rms_m=float(np.sqrt(np.mean(dist**2))),
        max_m=float(np.max(dist)),
        success=True,
        status=FitStatus.CONVERGED,
        message="the data are straight along base_tangent: the straight spline",
        nit=0,
        nfev=0,
        residuals_m=dist,
        arc_lengths_m=along,
        planar=True,
        x=np.zeros(0),
    )


def _fitted_curve(chain: Chain, x: np.ndarray, nref: np.ndarray, *, nplane) -> PHSpline:
    """The fitted spline through the public constructors (same kernels, same candidates)."""
    lens = chain.lens
    nsec = lens.shape[0]
    poses_p = chain.poses[:, 0].copy()
    poses_t = chain.poses[:, 1].copy()
    if chain.planar:
        return PHSpline.g1_chain(poses_p, poses_t, lens, angles="planar", normal=nplane)
    # express the fitted angles in the default canonical frames (roll from the section
    # tangents): rolling e3 by gamma about e1 shifts both angles by -gamma
    angles = x.reshape(nsec, 7)[:, 5:7].copy()
    for k in range(nsec):
        Rd = np.empty((3, 3))
        Rf = np.empty((3, 3))
        _nb_canonical(poses_p[k], poses_t[k], poses_p[k + 1], poses_t[k + 1], np.zeros(3), Rd)
        _nb_canonical(poses_p[k], poses_t[k], poses_p[k + 1], poses_t[k + 1], nref[k], Rf)
        gamma = math.atan2(float(np.cross(Rd[2], Rf[2]) @ Rd[0]), float(Rd[2] @ Rf[2]))
        angles[k] -= gamma
    angles = np.mod(angles, 2.0 * np.pi)
    curve = PHSpline.g1_chain(poses_p, poses_t, lens, angles=angles)
    if not np.allclose(curve.control_points, chain.cp, rtol=0, atol=1e-9 * float(np.sum(lens))):
        # (not expected) keep the fit frames
        angles = np.mod(x.reshape(nsec, 7)[:, 5:7], 2.0 * np.pi)
        curve = PHSpline.g1_chain(poses_p, poses_t, lens, angles=angles, normal=nref)
    return curve


def _result(
    curve: PHSpline,
    pts: FitPoints,
    perm: np.ndarray,
    tg: np.ndarray,
    res: Solve,
    chain: Chain,
) -> FitResult:
    """Point-to-curve distances on the fitted spline (foot points from tg), in data order."""
    nsec = curve.n_sections
    N = pts.q.shape[0]
    _nb_project(np.ascontiguousarray(curve.control_points), pts.q, tg)
    tgc = np.clip(tg, 0, nsec)
    dist = np.empty(N)
    sfoot = np.empty(N)
    dist[perm] = np.linalg.norm(curve.evaluate(tgc) - pts.q, axis=1)
    sfoot[perm] = curve.arc_length(tgc)
    return FitResult(
        curve=curve,
        rms_m=float(np.sqrt(np.mean(dist**2))),
        max_m=float(np.max(dist)),
        success=res.success,
        status=res.status,
        message=res.message,
        nit=chain.njev,
        nfev=chain.nfev,
        residuals_m=dist,
        arc_lengths_m=sfoot,
        planar=chain.planar,
        x=res.x,
    )
