"""Inverse models: from a desired shape to the chamber pressures (the paper's Section III.B).

Methods
-------
``"ph-eb"`` (default)
    Fit the target with a PH spline of the robot's section lengths (:func:`softshape.fit_ph`),
    take each section's mean curvature (corrected Eq. 40) in the section's material frame and
    solve the corrected Eq. 41 for the chamber pressures: each section is driven by its own
    chambers, with pressure stiffening, and the smallest pressures within the bounds resolve
    several chambers per section. With loads, the pressures also carry the mean internal moment
    that the loads make over each section *along the target shape*, so that the loaded robot
    takes the target shape.
``"ph-eb-paper"``
    The paper's Eq. 41 as printed: the moments of the chambers of the distal sections also act
    in the proximal ones (``M1 + M2`` in section 1). For comparison only.
``"optimal"``
    Bounded nonlinear least squares on the rod model (distance between the robot's shape and
    the target at points uniform in arc length), started from the PH-EB answer, with the rod
    model's exact pressure Jacobian; with redundant chambers, then the smallest pressures whose
    shape is as good (:mod:`softshape.models.redundancy`).

Every method returns an :class:`InverseResult` whose ``shape`` is the rod model's prediction
under the returned pressures and the loads, and whose errors are measured against the target.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from .._geometry import polyline_arc_lengths, resample_at
from .._status import InverseStatus
from .._validation import SoftshapeError, as_array, as_finite_float
from ..curves import PHSpline, fit_ph
from ..mechanics.loads import Loads
from ..mechanics.rod import RodSolution, solve_statics
from ..robots.robot import RobotDescription
from ._ph_eb_kernels import PHEBArrays, ph_eb_arrays
from .checks import check_loads, warn_input
from .forward import _is_unloaded, forward, resolve_loads
from .ph_eb_step import ph_eb_step, unloaded_spline_step
from .redundancy import has_redundant_chambers, rms_limit, smallest_pressures_step
from .shape import Shape

__all__ = ["METHODS", "InverseResult", "InverseStatus", "inverse", "shape_errors", "target_points"]

METHODS = ("ph-eb", "ph-eb-paper", "optimal")

#: number of points uniform in arc length over which shape errors are measured
N_ERROR_POINTS = 400

#: relative shortfall of a target's polyline length still taken as spanning the robot
SHORT_TOLERANCE = 0.01

#: relative excess of a target's polyline length cut without an :class:`InputWarning`
LONG_TOLERANCE = 0.05

#: a target extending this many robot lengths from the base is checked for millimetres
MM_EXTENT = 50.0

_NAN = float("nan")
#: the errors of a result without a predicted shape (read-only)
_NAN_ERRORS = np.full(N_ERROR_POINTS, _NAN)
_NAN_ERRORS.flags.writeable = False

#: the plain message of each status of :class:`InverseResult` (details are added to it)
STATUS = {
    InverseStatus.REACHED: "target reached",
    InverseStatus.UNREACHABLE: "a section's curvature is not reachable within the pressure bounds",
    InverseStatus.PREDICTION_FAILED: "the rod solve of the predicted shape failed",
    InverseStatus.MISSED_TOLERANCE: "the predicted shape misses the target by more than the "
    "tolerance",
    InverseStatus.NOT_CONVERGED: "the least-squares solve did not converge",
}


@dataclass(frozen=True, eq=False)
class InverseResult:
    """Result of :func:`inverse` (scipy-style).

    Attributes
    ----------
    pressures_pa : ndarray, shape (n_chambers,)
        Chamber pressures [Pa], always within the chambers' bounds.
    shape : Shape or None
        The robot's predicted shape under these pressures and the loads (rod model);
        ``None`` with ``evaluate=False`` (pressures only).
    target_fit : PHSpline
        The PH spline of the robot's section lengths fitted to the target.
    sme_m : float
        Shape mean error: mean distance between the predicted shape and the target over
        400 points uniform in arc length [m].
    mte_m : float
        Tip error [m].
    max_error_m : float
        Largest distance over those points [m].
    saturated : ndarray of bool, shape (n_chambers,)
        Chambers at one of their pressure bounds.
    success : bool
        The target is reached: every section's curvature within the bounds, the rod solve
        converged and ``sme_m <= tol_m``.
    status : InverseStatus
        ``REACHED`` (0), ``UNREACHABLE`` (1, a section's curvature beyond the pressure
        bounds), ``PREDICTION_FAILED`` (2, the rod solve failed), ``MISSED_TOLERANCE`` (3,
        error above the tolerance), ``NOT_CONVERGED`` (4, the ``"optimal"`` least squares
        stopped before converging, e.g. its evaluation budget spent). See ``docs/results.md``.
    message : str
        Why, in words.
    nit : int
        Iterations (fit + pressure solve + least squares, with the rod solves that check its
        smallest-pressure step).
    time_s : float
        Wall time of the whole inverse [s].
    method : str
    section_curvatures : ndarray, shape (n_sections, 3)
        Mean curvature of each section of the fit, material frame ``(d1, d2, d3)`` [1/m].
    load_moments_nm : ndarray, shape (n_sections, 3)
        Mean internal moment of the loads over each section, material frame [N m].
    section_residuals_nm : ndarray, shape (n_sections,)
        Moment residual of each section's pressure equation [N m] (PH-EB methods).
    errors_m : ndarray, shape (400,)
        Distance between prediction and target along the length.
    fit_rms_m : float
        RMS distance of the target points to the fitted spline [m].
    """

    pressures_pa: np.ndarray
    shape: Shape | None
    target_fit: PHSpline
    sme_m: float
    mte_m: float
    max_error_m: float
    saturated: np.ndarray
    success: bool
    status: InverseStatus
    message: str
    nit: int
    time_s: float
    method: str
    section_curvatures: np.ndarray = field(repr=False)
    load_moments_nm: np.ndarray = field(repr=False)
    section_residuals_nm: np.ndarray = field(repr=False)
    errors_m: np.ndarray = field(repr=False)
    fit_rms_m: float = 0.0

    def __bool__(self) -> bool:  # pragma: no cover - convenience
        return bool(self.success)

    def __getattr__(self, name: str) -> Any:
        # reached only for an attribute missing from the instance: the fields of a
        # pressures-only result that are built on first access (_spline_result)
        lazy = self.__dict__.get("_lazy") if name in _LAZY_FIELDS else None
        if lazy is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        d = self.__dict__
        d.update(_lazy_fields(*lazy))
        d.pop("_lazy", None)
        return d[name]

    @classmethod
    def _trusted(cls, values: dict[str, Any]) -> InverseResult:
        """A result from values :func:`inverse` built itself, every field given: no
        ``__init__`` (the per-call cost of a pressures-only inverse)."""
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj


#: the fields of a pressures-only result from a spline target built on first access
_LAZY_FIELDS = frozenset({"saturated", "section_curvatures", "section_residuals_nm"})

#: the fields of a pressures-only result of the unloaded ``"ph-eb"`` step solved in closed form
#: that do not depend on the target
_SPLINE_REACHED = {
    "shape": None,
    "sme_m": _NAN,
    "mte_m": _NAN,
    "max_error_m": _NAN,
    "success": True,
    "status": InverseStatus.REACHED,
    "message": STATUS[InverseStatus.REACHED],
    "nit": 0,
    "method": "ph-eb",
    "errors_m": _NAN_ERRORS,
    "fit_rms_m": 0.0,
}


def _spline_result(
    arrays: PHEBArrays, spline: PHSpline, out: np.ndarray, t_start: float
) -> InverseResult:
    """The result of a pressures-only ``"ph-eb"`` inverse whose step was one kernel call
    (:func:`~softshape.models.ph_eb_step.unloaded_spline_step`, every section reached): the
    saturation flags, curvatures and residuals are views of ``out`` made on first access."""
    obj = object.__new__(InverseResult)
    d = obj.__dict__
    d.update(_SPLINE_REACHED)
    d["pressures_pa"] = out[arrays.pressures_in_out]
    d["target_fit"] = spline
    d["load_moments_nm"] = arrays.zeros
    d["_lazy"] = (arrays, out)
    d["time_s"] = time.perf_counter() - t_start
    return obj


def _lazy_fields(arrays: PHEBArrays, out: np.ndarray) -> dict[str, np.ndarray]:
    """The fields of :data:`_LAZY_FIELDS` from :func:`_spline_result`'s kernel output."""
    n, nc = arrays.n_sections, arrays.n_chambers
    P = out[3 * n : 3 * n + nc]
    return {
        "saturated": (P <= arrays.saturated_below) | (P >= arrays.saturated_above),
        "section_curvatures": out[: 3 * n].reshape(n, 3),
        "section_residuals_nm": out[3 * n + nc : 4 * n + nc],
    }


# ------------------------------------------------------------------------------------------
# targets
# ------------------------------------------------------------------------------------------
def _prepare_points(robot: RobotDescription, pts: np.ndarray, *, allow_short: bool) -> np.ndarray:
    """Target polyline from the base, cut at the robot's length (or extended if short)."""
    L = robot.length_m
    base = np.asarray(robot.base_position_m)
    _check_millimetres(robot, pts)
    gap = float(np.linalg.norm(pts[0] - base))
    if gap > 0.05 * L:
        raise SoftshapeError(
            f"target starts {gap * 1e3:.3f} mm from the robot's base "
            f"{np.round(base * 1e3, 3).tolist()} mm: expected ordered points from the base "
            "towards the tip (world frame, m)"
        )
    if gap > 1e-12 * L:
        pts = np.vstack([base, pts])
    c = polyline_arc_lengths(pts)
    total = float(c[-1])
    # a polyline through coarse or noisy points mis-measures length by a little: within
    # SHORT_TOLERANCE it is taken to span the robot (the fit rescales its arc lengths)
    if total < L * (1 - SHORT_TOLERANCE):
        if not allow_short:
            raise SoftshapeError(
                f"target is {total * 1e3:.3f} mm long, shorter than the robot "
                f"({L * 1e3:.3f} mm): give a longer target or allow_short=True (the target is "
                "then continued straight along its end tangent)"
            )
        d = pts[-1] - pts[-2]
        d = d / np.linalg.norm(d)
        pts = np.vstack([pts, pts[-1] + (L - total) * d])
        c = polyline_arc_lengths(pts)
        total = float(c[-1])
    if total > L * (1 + LONG_TOLERANCE):
        warn_input(
            f"target is {total * 1e3:.4g} mm long, {total / L:.3g} times the robot's length "
            f"({L * 1e3:.4g} mm): only its first {L * 1e3:.4g} mm are used"
        )
    if total > L:
        keep = c < L
        end = resample_at(pts, np.array([L]))
        pts = np.vstack([pts[keep], end])
    return pts


def _check_millimetres(robot: RobotDescription, pts: np.ndarray) -> None:
    """Refuse a target that extends far beyond the robot but fits it once read as mm."""
    L = robot.length_m
    base = np.asarray(robot.base_position_m)
    extent = float(np.max(np.linalg.norm(pts - base, axis=1)))
    if extent <= MM_EXTENT * L:
        return
    as_m = pts * 1e-3
    if float(np.linalg.norm(as_m[0] - base)) > 0.05 * L:
        return
    if float(np.max(np.linalg.norm(as_m - base, axis=1))) > 3.0 * L:
        return
    raise SoftshapeError(
        f"target extends {extent:.4g} m from the robot's base, {extent / L:.3g} times the "
        f"robot's length ({L * 1e3:.4g} mm): it looks like millimetres; give the points in "
        "metres (divide by 1000)"
    )


def target_points(
    robot: RobotDescription, target: object, *, n: int = N_ERROR_POINTS, allow_short: bool = False
) -> tuple[np.ndarray, PHSpline | None, np.ndarray | None]:
    """The target as ``n`` points uniform in arc length over the robot's length.

    Returns
    -------
    points : ndarray, shape (n, 3)
    spline : PHSpline or None
        The target itself when it is a spline (or a shape carrying one) of the robot's section
        lengths: it is then used as the fit directly.
    polyline : ndarray, shape (M, 3) or None
        The (cut) target polyline to fit otherwise.
    """
    L = robot.length_m
    curve = None
    if isinstance(target, Shape):
        curve = target.curve if isinstance(target.curve, PHSpline) else None
        if curve is None:
            target = target.points(max(n, 400))
    elif isinstance(target, PHSpline):
        curve = target
    if curve is not None:
        if curve.ndim != 0:
            raise SoftshapeError("target: expected a single PHSpline, not a batch")
        lengths = np.asarray(curve.lengths)
        own = robot.section_lengths_m
        if lengths.shape == own.shape and float(np.max(np.abs(lengths - own) / own)) <= 1e-9:
            return (curve.points(n) if n > 2 else None), curve, None
        target = curve.points(max(n, 400))
    pts = as_array(target, "target", shape=(None, 3), unit="m")
    if pts.shape[0] < 2:
        raise SoftshapeError(f"target has {pts.shape[0]} point(s): expected at least 2")
    poly = _prepare_points(robot, pts, allow_short=allow_short)
    return resample_at(poly, np.linspace(0.0, L, n)), None, poly


def shape_errors(shape: Shape, target_pts: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """Mean, tip and max distance between a shape and target points uniform in arc length."""
    s = np.linspace(0.0, shape.length_m, target_pts.shape[0])
    d = np.linalg.norm(shape.at(s) - target_pts, axis=1)
    return float(np.mean(d)), float(d[-1]), float(np.max(d)), d


def _inverse_loads(robot: RobotDescription, loads: Loads | None) -> tuple[Loads, bool]:
    """The resolved, checked loads and whether nothing loads the robot.

    Kept with a given (immutable) :class:`Loads` for the robot last used; the lift check
    (:func:`check_loads`, which may warn) runs on every call.
    """
    hit = None if loads is None else loads._cache.get("inverse")
    if hit is not None and hit[0] is robot:
        ld, unloaded = hit[1], hit[2]
    else:
        ld = resolve_loads(robot, loads)
        unloaded = _is_unloaded(robot, ld)
        if loads is not None:
            loads._cache["inverse"] = (robot, ld, unloaded)
    if not unloaded:  # else nothing to lift
        check_loads(robot, ld)
    return ld, unloaded


# ------------------------------------------------------------------------------------------
# public
# ------------------------------------------------------------------------------------------
def inverse(
    robot: RobotDescription,
    target: object,
    *,
    loads: Loads | None = None,
    method: str = "ph-eb",
    allow_short: bool = False,
    tol_m: float | None = None,
    max_nfev: int = 50,
    n_fit_points: int = 60,
    evaluate: bool = True,
) -> InverseResult:
    """Chamber pressures that make ``robot`` take the ``target`` shape.

    The function behind :meth:`softshape.Robot.inverse` (``robot.inverse(...)``): the
    parameters, defaults and result are documented there; ``robot`` may be any
    :class:`~softshape.robots.RobotDescription`.
    """
    t_start = time.perf_counter()
    if method not in METHODS:
        raise SoftshapeError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    tol = None if tol_m is None else as_finite_float(tol_m, "tol_m", unit="m", positive=True)
    ld, unloaded = _inverse_loads(robot, loads)
    if not evaluate and method == "optimal":
        raise SoftshapeError("evaluate=False: only for the PH-EB methods, not 'optimal'")
    arrays = ph_eb_arrays(robot)
    coupled = method == "ph-eb-paper"
    nit = 0
    fit_rms = 0.0
    step = None
    if not evaluate and type(target) is PHSpline:  # the control loop's case: no points needed
        spline = target
        kernel = None
        if unloaded and not coupled:
            kernel = unloaded_spline_step(arrays, spline)
            if kernel is not None and kernel[0] == -1:
                return _spline_result(arrays, spline, kernel[1], t_start)
        step = ph_eb_step(
            robot,
            arrays,
            spline,
            arrays.lengths_m,
            ld,
            unloaded=unloaded,
            coupled=coupled,
            kernel=kernel,
        )
    if step is None:
        pts, spline, poly = target_points(
            robot, target, allow_short=allow_short, n=N_ERROR_POINTS if evaluate else 2
        )
        if spline is None:
            fit = fit_ph(
                poly,
                robot.section_lengths_m,
                base_position=robot.base_position_m,
                base_tangent=robot.base_tangent,
                planar=True if robot.is_planar else None,
                normal=robot.bending_plane_normal,
            )
            spline = fit.curve
            nit += int(fit.nit)
            fit_rms = float(fit.rms_m)
        lengths = np.array(spline.lengths, dtype=np.float64)
        step = ph_eb_step(robot, arrays, spline, lengths, ld, unloaded=unloaded, coupled=coupled)
    kappa, m_load, P, sec_res, reachable, sec_msg = step
    if not evaluate:
        saturated = (P <= arrays.saturated_below) | (P >= arrays.saturated_above)
        return InverseResult._trusted(
            {
                "pressures_pa": P,
                "shape": None,
                "target_fit": spline,
                "sme_m": _NAN,
                "mte_m": _NAN,
                "max_error_m": _NAN,
                "saturated": saturated,
                "success": reachable,
                "status": InverseStatus.REACHED if reachable else InverseStatus.UNREACHABLE,
                "message": STATUS[InverseStatus.REACHED]
                if reachable
                else f"target not reachable ({sec_msg})",
                "nit": nit,
                "time_s": time.perf_counter() - t_start,
                "method": method,
                "section_curvatures": kappa,
                "load_moments_nm": m_load,
                "section_residuals_nm": sec_res,
                "errors_m": _NAN_ERRORS,
                "fit_rms_m": fit_rms,
            }
        )
    if tol is None:
        tol = 0.01 * robot.length_m
    shape = forward(robot, P, loads=ld, model="rod", jacobian=method == "optimal")
    nit += 1
    ls_ok, ls_msg = True, ""
    if method == "optimal":
        P, shape, n_ls, ls_ok, ls_msg = _optimal(robot, P, shape, pts, ld, max_nfev, n_fit_points)
        nit += n_ls
        reachable = True  # judged on the final error below
    sme, mte, mx, d = shape_errors(shape, pts)
    saturated = (P <= arrays.saturated_below) | (P >= arrays.saturated_above)
    if not shape.success:
        status = InverseStatus.PREDICTION_FAILED
        msg = f"rod solve of the predicted shape failed: {shape.message}"
    elif not reachable:
        status = InverseStatus.UNREACHABLE
        msg = f"target not reachable within the pressure bounds ({sec_msg})"
    elif not ls_ok:
        status, msg = (
            InverseStatus.NOT_CONVERGED,
            f"{STATUS[InverseStatus.NOT_CONVERGED]}: {ls_msg}",
        )
    elif sme > tol:
        status = InverseStatus.MISSED_TOLERANCE
        msg = (
            f"predicted shape misses the target: mean error {sme * 1e3:.3f} mm > tolerance "
            f"{tol * 1e3:.3f} mm"
        )
        if saturated.any():
            names = ", ".join(c.name for c, s in zip(robot.chambers, saturated, strict=True) if s)
            msg += f" (saturated: {names})"
    else:
        status, msg = InverseStatus.REACHED, STATUS[InverseStatus.REACHED]
    if status == InverseStatus.MISSED_TOLERANCE and method != "optimal" and not saturated.any():
        msg += "; method='optimal' may do better"
    return InverseResult(
        pressures_pa=P,
        shape=shape,
        target_fit=spline,
        sme_m=sme,
        mte_m=mte,
        max_error_m=mx,
        saturated=saturated,
        success=status == InverseStatus.REACHED,
        status=status,
        message=msg,
        nit=nit,
        time_s=time.perf_counter() - t_start,
        method=method,
        section_curvatures=kappa,
        load_moments_nm=m_load,
        section_residuals_nm=sec_res,
        errors_m=d,
        fit_rms_m=fit_rms,
    )


def _optimal(
    robot: RobotDescription,
    p0: np.ndarray,
    shape0: Shape,
    target_pts: np.ndarray,
    loads: Loads,
    max_nfev: int,
    n_pts: int,
) -> tuple[np.ndarray, Shape, int, bool, str]:
    """Bounded least squares on the rod model, started from ``p0`` (the PH-EB answer).

    Returns the pressures, their rod shape, the rod solves used, whether the least squares
    converged (scipy ``status > 0``; ``0`` is the evaluation budget spent) and its message.
    """
    spec = robot.rod_spec()
    L = robot.length_m
    s = np.linspace(0.0, L, n_pts)
    tgt = resample_at(target_pts, s)
    bounds = robot.pressure_bounds_pa
    lo, hi = bounds[:, 0], bounds[:, 1]
    span = np.maximum(hi - lo, 1.0)
    scale = 1.0 / (L * np.sqrt(n_pts))
    state: dict[str, Any] = {"sol": shape0.solution, "x": None}

    def solve(x: np.ndarray) -> RodSolution:
        if state["x"] is not None and np.array_equal(x, state["x"]):
            return state["sol"]
        P = np.clip(lo + x * span, lo, hi)
        sol = solve_statics(spec, P, loads, initial=state["sol"], jacobian=True)
        if sol.success:
            state["sol"], state["x"] = sol, x.copy()
        return sol

    def fun(x: np.ndarray) -> np.ndarray:
        sol = solve(x)
        return ((sol.at(s) - tgt) * scale).ravel()

    def jac(x: np.ndarray) -> np.ndarray:
        sol = solve(x)
        J = sol.shape_jacobian(s)  # (n, 3, nc) per Pa
        return (J * span[None, None, :] * scale).reshape(-1, span.size)

    x0 = np.clip((p0 - lo) / span, 0.0, 1.0)
    res = least_squares(
        fun,
        x0,
        jac=jac,
        bounds=(np.zeros_like(x0), np.ones_like(x0)),
        method="trf",
        x_scale=1.0,
        ftol=1e-12,
        xtol=1e-10,
        gtol=1e-12,
        max_nfev=max_nfev,
    )
    P = np.clip(lo + res.x * span, lo, hi)
    sol, n_min = None, 0
    if res.success and has_redundant_chambers(robot):
        P, sol, n_min = _smallest_pressures(
            spec,
            res,
            loads,
            state["sol"],
            bounds=bounds,
            residual=lambda q: ((q.at(s) - tgt) * scale).ravel(),
        )
    if sol is None:
        if state["x"] is not None and np.array_equal(state["x"], res.x):
            sol = state["sol"]  # the least squares' last solve is at its answer
        else:
            sol = solve_statics(spec, P, loads, initial=state["sol"])
    shape = Shape.from_rod_solution(sol, pressures_pa=P)
    return P, shape, int(res.nfev) + n_min, bool(res.success), str(res.message)


def _smallest_pressures(
    spec: Any,
    res: Any,
    loads: Loads,
    initial: RodSolution,
    *,
    bounds: np.ndarray,
    residual: Any,
) -> tuple[np.ndarray, RodSolution | None, int]:
    """The secondary step of :func:`_optimal` for redundant chambers (``redundancy``).

    ``res`` is the least squares' result (normalised pressures, residual and Jacobian at its
    answer); ``bounds`` (n_chambers, 2) are the pressure bounds [Pa]; ``residual`` maps a rod
    solution to the same residual. The step of
    :func:`~softshape.models.redundancy.smallest_pressures_step` is checked with a rod solve
    and halved (at most three times) while the rod's residual exceeds the limit. Returns the
    pressures, their rod solution (``None``: the least squares' answer is kept, not yet solved)
    and the rod solves used.
    """
    lo, hi = bounds[:, 0], bounds[:, 1]
    span = np.maximum(hi - lo, 1.0)
    x_opt = np.asarray(res.x, dtype=float)
    p_opt = np.clip(lo + x_opt * span, lo, hi)
    limit = rms_limit(float(np.linalg.norm(res.fun)))
    y = smallest_pressures_step(x_opt, res.fun, np.asarray(res.jac), zero=-lo / span, limit=limit)
    n = 0
    for _ in range(4):
        if np.array_equal(y, x_opt):
            break
        P = np.clip(lo + y * span, lo, hi)
        sol = solve_statics(spec, P, loads, initial=initial)
        n += 1
        if sol.success and float(np.linalg.norm(residual(sol))) <= limit:
            return P, sol, n
        y = x_opt + 0.5 * (y - x_opt)
    return p_opt, None, n
