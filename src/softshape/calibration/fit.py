"""Calibration of a robot's parameters from measured marker positions (rod model).

The fitted quantities are scale factors of the robot file's values, log-parameterised:
``E_k = E0_k exp(theta)`` and so on, bounded (default factors in ``[0.2, 5]``). The objective
is the marker residual: for every visible marker of every training experiment, the rod
model's position at the marker's arc length minus the measured position (world frame, m).
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds) minimises its sum of
squares; its Jacobian is by finite differences of warm-started rod solves.

Uncertainty and identifiability come from the Jacobian at the solution
(:mod:`softshape.calibration.identifiability`); parameters the data do not determine are
named in the message. See ``docs/calibration.md``.
"""

from __future__ import annotations

import datetime as _dt
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from .. import __version__
from .._status import CalibrationStatus
from .._validation import SoftshapeError, as_finite_float, as_int, readonly
from ..models.robot import Robot, load_robot, robot_from_dict
from ..robots.files import robot_data, scaled_robot_data
from .experiments import (
    CalibrationWarning,
    Experiment,
    ExperimentSet,
    check_experiments,
    load_experiments,
)
from .identifiability import Identifiability, identifiability
from .model import ExperimentModel, model_marker_positions
from .params import PARAMETER_KINDS, Param, build_params, factors, parse_params
from .plausible import MISFIT_FRACTION, CalibrationRefused, envelope_violations, misfit_message
from .result import CalibrationResult

__all__ = [
    "PARAMETER_KINDS",
    "CalibrationResult",
    "calibrate",
    "calibrate_from_folder",
    "model_marker_positions",
    "noise_floor_m",
]

# residual standard deviation beyond this multiple of the given noise: reported as a misfit
# (for a right model it is 1 within about sqrt(1 / (2 dof)), a few per cent)
_MISFIT_RATIO = 1.25
_MEAN_3D_GAUSS = math.sqrt(8.0 / math.pi)  # E|e| / sigma for a 3D isotropic Gaussian
_OPTIMIZER_SCALE_M = 1e-3  # residual scale of the optimiser without a given noise


# ---------------------------------------------------------------------------------------------
# stages
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Options:
    """Validated arguments of :func:`calibrate`."""

    holdout: float
    bounds: tuple[float, float]
    noise_m: float | None
    tol_m: float
    max_nfev: int | None


def _check_options(
    *,
    holdout: object,
    bounds: tuple[float, float],
    noise_m: object,
    tol_m: object,
    max_nfev: object,
) -> _Options:
    h = as_finite_float(holdout, "holdout", unit="(fraction)")
    if not 0.0 <= h < 1.0:
        raise SoftshapeError(f"holdout = {holdout!r}: expected a fraction in [0, 1)")
    try:
        lo_b, hi_b = (as_finite_float(b, "bounds", positive=True) for b in bounds)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, SoftshapeError):
            raise
        raise SoftshapeError(f"bounds = {bounds!r}: expected (low, high) scale factors") from None
    if not lo_b < 1.0 < hi_b:
        raise SoftshapeError(
            f"bounds = {tuple(bounds)!r}: expected (low, high) scale factors with "
            "low < 1 < high (the fit starts at the robot file's values)"
        )
    noise = (
        None if noise_m is None else as_finite_float(noise_m, "noise_m", unit="m", positive=True)
    )
    tol = as_finite_float(tol_m, "tol_m", unit="m", positive=True)
    nfev = None if max_nfev is None else as_int(max_nfev, "max_nfev", minimum=1)
    return _Options(h, (lo_b, hi_b), noise, tol, nfev)


def _usable_experiments(
    robot: Robot, experiments: Sequence[Experiment], *, skip_invalid: bool
) -> tuple[ExperimentSet, list[Experiment], int]:
    """The valid experiments and the number of occluded marker observations (warned)."""
    checked = check_experiments(robot, experiments, skip_invalid=skip_invalid)
    exps = list(checked.experiments)
    if not exps:
        why = ("; ".join(checked.rejected)) if checked.rejected else "none given"
        raise SoftshapeError(f"no valid experiment to calibrate with ({why})")
    occluded = [e for e in exps if e.n_visible < e.n_markers]
    n_occ = sum(e.n_markers - e.n_visible for e in exps)
    if occluded:
        listing = ", ".join(f"{e.id} ({e.n_markers - e.n_visible})" for e in occluded[:10])
        warnings.warn(
            f"{n_occ} occluded marker observation(s) skipped, in experiment(s) {listing}"
            + (" ..." if len(occluded) > 10 else ""),
            CalibrationWarning,
            stacklevel=3,
        )
    return checked, exps, n_occ


def _split(n: int, holdout: float, seed: int | None) -> np.ndarray:
    """Held-out mask of ``n`` experiments: ``round(holdout n)`` of them (at least one)."""
    mask = np.zeros(n, dtype=bool)
    if holdout == 0 or n < 2:
        return mask
    k = round(holdout * n)
    k = min(max(k, 1), n - 1)
    rng = np.random.default_rng(seed)
    mask[rng.permutation(n)[:k]] = True
    return mask


def _check_enough_training(
    n_train: int, n_test: int, n_exp: int, plist: list[Param], holdout: float
) -> None:
    n_par = len(plist)
    if n_train < n_par:
        names = ", ".join(p.name for p in plist)
        raise SoftshapeError(
            f"{n_train} training experiment(s) for {n_par} parameter(s) ({names})"
            f": need at least as many experiments (pressure/load cases) as parameters; "
            f"{n_exp} valid experiment(s), {n_test} held out (holdout = {holdout:g}). "
            "Add experiments, lower holdout or fit fewer parameters"
        )
    # every experiment has a visible marker (3 residuals): n_res >= 3 n_par > n_par here


@dataclass(frozen=True)
class _Fit:
    """Outcome of the optimiser."""

    theta: np.ndarray
    n_active: int
    ls_status: int  # scipy least_squares status; 0 also when nothing was fitted
    ls_message: str
    nfev: int
    njev: int


def _optimise(
    model: ExperimentModel,
    train: list[int],
    *,
    lb: np.ndarray,
    ub: np.ndarray,
    sigma_r: float,
    max_nfev: int | None,
) -> _Fit:
    """Bounded least squares of the scaled training residuals over the effective parameters.

    Parameters without any effect on these data (e.g. the psi of a chamber never
    pressurised) stay at their initial values: the optimiser must not wander along them.
    """
    theta0 = np.zeros(lb.size)
    fun, jac = _objective(model, train, ub=ub, sigma_r=sigma_r)
    J0 = jac(theta0)
    cn = np.linalg.norm(J0, axis=0)
    active = cn > 1e-12 * max(float(cn.max()), 1e-300)
    n_act = int(np.count_nonzero(active))
    if not n_act:
        return _Fit(
            theta0, 0, 0, "no parameter has any effect on the markers of these experiments", 0, 0
        )

    def expand(x: np.ndarray) -> np.ndarray:
        th = theta0.copy()
        th[active] = x
        return th

    def fun_a(x: np.ndarray) -> np.ndarray:
        return fun(expand(x))

    def jac_a(x: np.ndarray) -> np.ndarray:
        th = expand(x)
        if np.array_equal(th, theta0):
            return J0[:, active]
        return jac(th)[:, active]

    ls = least_squares(
        fun_a,
        theta0[active],
        jac=jac_a,
        bounds=(lb[active], ub[active]),
        method="trf",
        x_scale=1.0,
        xtol=1e-10,
        ftol=1e-12,
        gtol=1e-10,
        max_nfev=max_nfev,
    )
    return _Fit(expand(ls.x), n_act, int(ls.status), ls.message, int(ls.nfev), int(ls.njev or 0))


def _objective(
    model: ExperimentModel, train: list[int], *, ub: np.ndarray, sigma_r: float
) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """Scaled residuals (cached at the last ``theta``) and their forward-difference Jacobian."""
    cache: dict[bytes, np.ndarray] = {}

    def fun(theta: np.ndarray) -> np.ndarray:
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = model.residuals(theta, train) / sigma_r
        return cache[key]

    def jac(theta: np.ndarray) -> np.ndarray:
        r0 = fun(theta) * sigma_r  # also sets the warm starts at theta
        return model.jacobian(theta, train, ub, r0=r0) / sigma_r

    return fun, jac


def _distances(model: list[np.ndarray], exps: Sequence[Experiment]) -> list[np.ndarray]:
    return [
        np.linalg.norm(p - e.marker_positions_m[e.visible], axis=1)
        for p, e in zip(model, exps, strict=True)
    ]


def _sme(dists: list[np.ndarray], mask: np.ndarray) -> float:
    sel = [d for d, m in zip(dists, mask, strict=True) if m]
    if not sel:
        return math.nan
    return float(np.concatenate(sel).mean())


@dataclass(frozen=True)
class _Errors:
    """Shape matching errors before and after the fit."""

    init_d: list[np.ndarray]
    fin_d: list[np.ndarray]
    train_sme: float
    hold_sme: float
    init_train: float
    init_hold: float


def _errors(init_d: list[np.ndarray], fin_d: list[np.ndarray], hold: np.ndarray) -> _Errors:
    return _Errors(
        init_d,
        fin_d,
        _sme(fin_d, ~hold),
        _sme(fin_d, hold),
        _sme(init_d, ~hold),
        _sme(init_d, hold),
    )


def _status(fit: _Fit, final_failed: list[int]) -> CalibrationStatus:
    if final_failed:
        return CalibrationStatus.ROD_SOLVE_FAILED
    if fit.n_active == 0:
        return CalibrationStatus.NO_EFFECT
    if fit.ls_status > 0:
        return CalibrationStatus.CONVERGED
    if fit.ls_status == 0:
        return CalibrationStatus.EVALUATION_LIMIT
    return CalibrationStatus.OPTIMIZER_FAILED


def _message(
    *,
    names: list[str],
    fit: _Fit,
    status: CalibrationStatus,
    final_failed: list[str],
    err: _Errors,
    n_train: int,
    n_test: int,
    n_train_markers: int,
    noise_m: float | None,
    resid_noise: float,
    at_bound: list[str],
    bounds: tuple[float, float],
    idf: Identifiability,
) -> str:
    """The outcome in words: errors, failures, misfit, bounds and identifiability."""
    parts = [
        f"fitted {len(names)} parameter(s) ({', '.join(names)}) to {n_train} training "
        f"experiment(s), {n_train_markers} marker position(s): train SME "
        f"{err.train_sme * 1e3:.4g} mm (initial {err.init_train * 1e3:.4g} mm)"
    ]
    if n_test:
        parts[0] += (
            f", held-out SME {err.hold_sme * 1e3:.4g} mm on {n_test} experiment(s) "
            f"(initial {err.init_hold * 1e3:.4g} mm)"
        )
    if final_failed:
        parts.append(
            "rod solve(s) did not converge at the solution for experiment(s) "
            + ", ".join(final_failed)
        )
    elif status != CalibrationStatus.CONVERGED:
        parts.append(f"optimiser: {fit.ls_message}")
    if noise_m is not None and resid_noise > _MISFIT_RATIO * noise_m:
        parts.append(
            f"MODEL MISFIT: the training residuals ({resid_noise * 1e3:.3g} mm per axis) are "
            f"{resid_noise / noise_m:.3g} x the given marker noise ({noise_m * 1e3:.3g} mm): "
            "the model with these parameters does not explain the data (wrong or missing "
            "parameters, bad data or a wrong Motive-to-world transform); the standard errors "
            "assume it does and are too small"
        )
    if at_bound:
        parts.append(
            f"at a bound of the scale factors {bounds}: {', '.join(at_bound)} "
            "(widen bounds or check the data)"
        )
    if idf.messages:
        bad = [n for n, ok in zip(names, idf.identifiable, strict=True) if not ok]
        parts.append(
            "NOT IDENTIFIABLE from these data: "
            + ", ".join(bad)
            + " ("
            + "; ".join(idf.messages)
            + "): their individual values are not trustworthy, "
            "only the combinations the data determine are; add experiments that "
            "separate them (other pressure levels, payloads) or fit fewer parameters"
        )
    return "; ".join(parts)


def _calibration_table(
    *,
    robot: Robot,
    checked: ExperimentSet,
    exps: list[Experiment],
    test: np.ndarray,
    opts: _Options,
    seed: int,
    n_train_markers: int,
    n_occ: int,
    noise: float,
    resid_noise: float,
    err: _Errors,
    success: bool,
    message: str,
    cond: float,
    table: list[dict[str, Any]],
) -> dict[str, Any]:
    """The ``[calibration]`` table of the calibrated robot file."""
    return {
        "softshape_version": str(__version__),
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "method": "bounded least squares (scipy trf) of rod-model marker residuals, "
        "log-scale factors of the initial values",
        "initial_robot": robot.source or robot.name,
        "data": checked.folder or "<python>",
        "n_experiments": len(exps),
        "n_train": len(exps) - int(test.size),
        "n_holdout": int(test.size),
        "holdout_ids": [exps[i].id for i in test],
        "holdout_fraction": opts.holdout,
        "seed": int(seed),
        "n_markers": int(sum(e.n_markers for e in exps)),
        "n_markers_used": int(n_train_markers),
        "n_occluded": int(n_occ),
        "rejected": list(checked.rejected),
        "noise_m": float(noise),
        "residual_noise_m": float(resid_noise),
        "noise_given": opts.noise_m is not None,
        "train_sme_m": err.train_sme,
        "holdout_sme_m": err.hold_sme,
        "initial_train_sme_m": err.init_train,
        "initial_holdout_sme_m": err.init_hold,
        "success": success,
        "message": message,
        "condition_number": cond,
        "parameters": {
            row["name"]: {
                "description": row["description"],
                "unit": row["unit"],
                "initial": row["initial"],
                "value": row["value"],
                "std_error": row["std_error"],
                "scale": row["scale"],
                "identifiable": row["identifiable"],
            }
            for row in table
        },
    }


# ---------------------------------------------------------------------------------------------
# calibrate
# ---------------------------------------------------------------------------------------------
def calibrate(
    robot: Robot,
    experiments: Sequence[Experiment],
    *,
    params: Sequence[str] | str = ("E", "psi"),
    per_section: bool | Sequence[str] = True,
    holdout: float = 0.2,
    seed: int | None = 0,
    noise_m: float | None = None,
    bounds: tuple[float, float] = (0.2, 5.0),
    skip_invalid: bool = False,
    tol_m: float = 1e-9,
    max_nfev: int = 100,
    max_condition: float = 1e5,
    max_relative_error: float = 0.1,
    max_correlation: float | None = None,
    max_misfit_m: float | None = None,
    force: bool = False,
) -> CalibrationResult:
    """Fit a robot's parameters to measured marker positions with the rod model.

    Parameters
    ----------
    robot : Robot
        The robot and its nominal parameters (the starting point).
    experiments : sequence of Experiment
        Measured poses (see :func:`load_experiments`); occluded markers (NaN) are skipped.
    params : sequence of str or str, optional
        Quantities to fit, among ``"E"`` (Young's modulus), ``"psi"`` (pressure-to-moment
        gain of the chambers), ``"I"`` (second moments, ``Ix`` and ``Iy`` together) and
        ``"mu"`` (linear density); ``"psi_chamber"`` fits one ``psi`` per chamber. A string
        ``"E,psi,I"`` is accepted. Default ``("E", "psi")``.
    per_section : bool or sequence of str, optional
        One factor per section (``psi``: for the chambers of each section) if True (default),
        one factor for the whole robot if False, or per section only for the kinds listed
        (e.g. ``("psi",)``: one ``E`` for the robot, one ``psi`` per section).
    holdout : float, optional
        Fraction of the experiments held out (in ``[0, 1)``), chosen at random with ``seed``;
        they are not fitted and report the held-out SME. Default 0.2.
    seed : int or None, optional
        Seed of the held-out split (default 0); ``None`` draws one, recorded in the
        ``[calibration]`` table.
    noise_m : float, optional
        Marker noise, standard deviation per axis [m] (e.g. 0.35e-3 for OptiTrack): scales
        the standard errors. Default: estimated from the training residuals.
    bounds : (float, float), optional
        Bounds of every scale factor (value / initial value). Default ``(0.2, 5)``.
    skip_invalid : bool, optional
        Leave out experiments with pressures out of range, markers beyond the tip or no
        visible marker (listed in ``rejected``) instead of raising. Default False.
    tol_m : float, optional
        Accuracy of each rod solve [m]. Default 1e-9.
    max_nfev : int, optional
        Budget of objective evaluations of the optimiser.
    max_condition : float, optional
        Singular values of the column-normalised Jacobian below ``largest / max_condition``
        mark near-null directions (parameters not identifiable). Default 1e5.
    max_relative_error : float, optional
        A parameter whose relative standard error exceeds this (default 0.1: 10 %) is
        reported as not identifiable from these data (practically: the data do not pin it).
    max_correlation : float, optional
        If given, a correlation beyond it between two estimates also marks both as not
        identifiable (off by default: strongly correlated estimates may still be precise;
        their standard errors already account for the correlation).
    max_misfit_m : float, optional
        Largest train SME of an acceptable fit [m]; default 10 % of the robot's length.
    force : bool, optional
        Calibrate data that no parameter set explains (markers beyond the robot's reach, or a
        fit worse than ``max_misfit_m``) instead of refusing them: the result then has status
        ``UNEXPLAINED`` and ``success`` False. Default False.

    Returns
    -------
    CalibrationResult
        ``status`` is a :class:`softshape._status.CalibrationStatus` (``0``: converged).

    Raises
    ------
    SoftshapeError
        Bad arguments; invalid experiments (unless ``skip_invalid``); fewer training
        experiments or residuals than parameters.
    CalibrationRefused
        Data that no parameter set within the bounds explains (unless ``force``).
    """
    if not isinstance(robot, Robot):
        raise SoftshapeError(f"robot = {type(robot).__name__}: expected a softshape Robot")
    opts = _check_options(
        holdout=holdout, bounds=bounds, noise_m=noise_m, tol_m=tol_m, max_nfev=max_nfev
    )
    plist = build_params(robot, parse_params(params), per_section)
    names = [p.name for p in plist]
    n_par = len(plist)

    # data: valid experiments, held-out split
    checked, exps, n_occ = _usable_experiments(robot, experiments, skip_invalid=skip_invalid)
    if seed is None:  # a random split, recorded so that it can be repeated
        seed = int(np.random.default_rng().integers(2**31))
    hold = _split(len(exps), opts.holdout, seed)
    train = [int(i) for i in np.flatnonzero(~hold)]
    test = np.flatnonzero(hold)
    _check_enough_training(len(train), test.size, len(exps), plist, opts.holdout)
    n_train_markers = sum(exps[i].n_visible for i in train)
    misfit_limit = as_finite_float(
        MISFIT_FRACTION * robot.length_m if max_misfit_m is None else max_misfit_m,
        "max_misfit_m",
        unit="m",
        positive=True,
    )
    refusal = envelope_violations(robot, exps)
    if refusal is not None and not force:
        raise CalibrationRefused(f"calibration refused: {refusal} (or force it)")

    # fit (the initial solves are the warm starts of everything)
    model = ExperimentModel(robot, exps, plist, opts.tol_m)
    all_idx = list(range(len(exps)))
    init_d = _distances(model.positions(np.zeros(n_par), all_idx), exps)
    lb = np.full(n_par, math.log(opts.bounds[0]))
    ub = np.full(n_par, math.log(opts.bounds[1]))
    sigma_r = opts.noise_m if opts.noise_m is not None else _OPTIMIZER_SCALE_M
    fit = _optimise(model, train, lb=lb, ub=ub, sigma_r=sigma_r, max_nfev=opts.max_nfev)
    theta = fit.theta

    # final state: residuals, the central-difference Jacobian, errors
    r = model.residuals(theta, train)
    J = model.jacobian(theta, train, ub)
    fin_d = _distances(model.positions(theta, all_idx), exps)
    final_failed = sorted(model.failed)
    err = _errors(init_d, fin_d, hold)
    ssr = float(r @ r)
    resid_noise = math.sqrt(ssr / max(3 * n_train_markers - fit.n_active, 1))  # per axis
    noise = opts.noise_m if opts.noise_m is not None else resid_noise
    idf = identifiability(
        J,
        names,
        noise_m=noise,
        max_condition=max_condition,
        max_relative_error=max_relative_error,
        max_correlation=max_correlation,
    )
    scales = np.exp(theta)
    init_vals = np.array([p.initial for p in plist])
    values = init_vals * scales
    std = values * idf.std_theta
    std[idf.structural | ~np.isfinite(std)] = math.inf

    # outcome (the misfit is judged at a converged optimum only: the best within the bounds)
    status = _status(fit, final_failed)
    if refusal is None and status == CalibrationStatus.CONVERGED:
        refusal = misfit_message(robot, err.train_sme, limit_m=misfit_limit, bounds=opts.bounds)
    if refusal is not None and not force:
        raise CalibrationRefused(f"calibration refused: {refusal} (or force it)")
    if refusal is not None:
        status = CalibrationStatus.UNEXPLAINED
    success = status == CalibrationStatus.CONVERGED
    at_bound = [names[k] for k in range(n_par) if min(theta[k] - lb[k], ub[k] - theta[k]) < 1e-6]
    message = _message(
        names=names,
        fit=fit,
        status=status,
        final_failed=[exps[i].id for i in final_failed],
        err=err,
        n_train=len(train),
        n_test=int(test.size),
        n_train_markers=n_train_markers,
        noise_m=opts.noise_m,
        resid_noise=resid_noise,
        at_bound=at_bound,
        bounds=bounds,
        idf=idf,
    )
    if refusal is not None:
        message = f"UNEXPLAINED (forced): {refusal}; " + message
    if idf.messages or "MODEL MISFIT" in message or refusal is not None:
        warnings.warn(message, CalibrationWarning, stacklevel=2)

    # the calibrated robot
    table = [
        {
            "name": p.name,
            "description": p.label,
            "unit": p.unit,
            "initial": float(v0),
            "value": float(v),
            "std_error": float(se),
            "scale": float(sc),
            "identifiable": bool(ok),
        }
        for p, v0, v, se, sc, ok in zip(
            plist, init_vals, values, std, scales, idf.identifiable, strict=True
        )
    ]
    data = scaled_robot_data(robot_data(robot), robot, factors(robot, plist, theta))
    data["calibration"] = cal = _calibration_table(
        robot=robot,
        checked=checked,
        exps=exps,
        test=test,
        opts=opts,
        seed=seed,
        n_train_markers=n_train_markers,
        n_occ=n_occ,
        noise=noise,
        resid_noise=resid_noise,
        err=err,
        success=success,
        message=message,
        cond=idf.condition_number,
        table=table,
    )
    new_robot = robot_from_dict(data, source=f"{robot.name} calibrated ({cal['date']})")

    return CalibrationResult(
        robot=new_robot,
        initial_robot=robot,
        params=tuple(names),
        kinds=tuple(p.kind for p in plist),
        units=tuple(p.unit for p in plist),
        values=readonly(values),
        initial_values=readonly(init_vals),
        scales=readonly(scales),
        std_errors=readonly(std),
        identifiable=readonly(idf.identifiable, bool),
        correlation=readonly(idf.correlation),
        singular_values=readonly(idf.singular_values),
        condition_number=idf.condition_number,
        noise_m=float(noise),
        residual_noise_m=float(resid_noise),
        train_sme_m=err.train_sme,
        holdout_sme_m=err.hold_sme,
        initial_train_sme_m=err.init_train,
        initial_holdout_sme_m=err.init_hold,
        per_experiment_residual_m=readonly([float(d.mean()) for d in fin_d]),
        initial_per_experiment_residual_m=readonly([float(d.mean()) for d in init_d]),
        experiment_ids=tuple(e.id for e in exps),
        holdout_mask=readonly(hold, bool),
        experiments=tuple(exps),
        n_markers_used=int(n_train_markers),
        n_occluded=int(n_occ),
        rejected=tuple(checked.rejected),
        success=success,
        status=status,
        message=message,
        nfev=fit.nfev,
        njev=fit.njev,
        n_solves=int(model.n_solves),
        cost=0.5 * ssr,
        robot_data=data,
    )


def calibrate_from_folder(
    robot: Robot | str | Path,
    data_dir: str | Path,
    *,
    params: Sequence[str] | str = ("E", "psi"),
    holdout: float = 0.2,
    seed: int | None = 0,
    per_section: bool | Sequence[str] = True,
    noise_m: float | None = None,
    skip_invalid: bool = True,
    motive_types: tuple[str, ...] | None = None,
    **options: Any,
) -> CalibrationResult:
    """Load a robot and a data folder and calibrate (the ``softshape calibrate`` command).

    Parameters
    ----------
    robot : Robot, str or Path
        A robot or a name/path for :func:`softshape.load_robot`.
    data_dir : str or Path
        Folder with ``experiments.csv`` and the marker data (``docs/calibration.md``).
    params, holdout, seed, per_section, noise_m :
        As for :func:`calibrate`.
    skip_invalid : bool, optional
        Leave out invalid experiments (reported in the result and its ``[calibration]``
        table) rather than stop. Default True.
    motive_types : tuple of str, optional
        Motive column types of the takes (:func:`load_experiments`).
    **options
        Passed to :func:`calibrate` (``bounds``, ``tol_m``, ``max_nfev``...).

    Returns
    -------
    CalibrationResult
    """
    rob = load_robot(robot)
    exps = load_experiments(data_dir, rob, skip_invalid=skip_invalid, motive_types=motive_types)
    return calibrate(
        rob,
        exps,
        params=params,
        holdout=holdout,
        seed=seed,
        per_section=per_section,
        noise_m=noise_m,
        skip_invalid=skip_invalid,
        **options,
    )


def noise_floor_m(sigma_m: float) -> float:
    """Expected distance between a point and its measurement with isotropic Gaussian noise.

    ``sigma_m`` is the standard deviation per axis [m]; the distance follows a Maxwell
    distribution of mean ``sigma sqrt(8 / pi)`` (about ``1.596 sigma``): the SME of a perfect
    model.
    """
    return as_finite_float(sigma_m, "sigma_m", unit="m", nonnegative=True) * _MEAN_3D_GAUSS
