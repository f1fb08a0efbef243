"""Calibration of a robot's parameters from measured marker positions (rod model).

The fitted quantities are scale factors of the robot file's values, log-parameterised:
``E_k = E0_k exp(theta)`` and so on, bounded (default factors in ``[0.2, 5]``). The objective
is the marker residual: for every visible marker of every training experiment, the rod
model's position at the marker's arc length minus the measured position (world frame, m).
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds) minimises its sum of
squares; its Jacobian is by finite differences of warm-started rod solves.

Uncertainty and identifiability come from the Jacobian ``J`` at the solution (central
differences): the covariance of ``theta`` is ``s^2 (J^T J)^-1`` (``s`` the marker noise per
axis when given, else the residual standard deviation); the singular values of the
column-normalised Jacobian reveal parameter combinations the data do not determine (for
example ``E`` and ``Psi`` of a section measured at a single pressure level without gravity:
only ``Psi / E`` counts); such parameters get ``identifiable = False`` and ``inf`` standard
errors. Parameters determined too loosely (relative standard error above 10 %) are flagged
too. Both are named in the message. See ``docs/calibration.md``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError, as_finite_float
from .experiments import CalibrationWarning, Experiment, check_experiments

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.rod import RodSolution, RodSpec
    from ..models.robot import Robot

__all__ = [
    "PARAMETER_KINDS",
    "CalibrationResult",
    "calibrate",
    "calibrate_from_folder",
    "model_marker_positions",
    "noise_floor_m",
]

#: Parameter kinds that can be calibrated: the robot-file quantity each one scales.
PARAMETER_KINDS = {
    "E": ("youngs_modulus_pa", "Pa", "Young's modulus"),
    "psi": ("psi_m3", "m^3", "pressure-to-moment gain Psi"),
    "I": ("second_moment_m4", "m^4", "second moments of area (Ix and Iy scaled together)"),
    "mu": ("linear_density_kg_m", "kg/m", "linear density"),
}

_FD_STEP = 1e-3  # finite-difference step in log-scale (0.1 %)
# residual standard deviation beyond this multiple of the given noise: reported as a misfit
# (for a right model it is 1 within about sqrt(1 / (2 dof)), a few per cent)
_MISFIT_RATIO = 1.25
_FAILED_RESIDUAL_M = 1.0  # residual of a marker whose rod solve gave no finite position
_MEAN_3D_GAUSS = math.sqrt(8.0 / math.pi)  # E|e| / sigma for a 3D isotropic Gaussian


# ---------------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Param:
    name: str  # "E_1", "psi_2", "psi_P3", "E"
    kind: str  # "E", "psi", "I", "mu"
    members: tuple[int, ...]  # section indices (E, I, mu) or chamber indices (psi)
    initial: float  # value of the first member
    unit: str
    label: str


def _parse_params(params: object) -> list[str]:
    if isinstance(params, str):
        tokens = [t.strip() for t in params.split(",")]
    else:
        try:
            tokens = [str(t).strip() for t in params]  # type: ignore[union-attr]
        except TypeError:
            raise SoftshapeError(
                f"params = {params!r}: expected names among E, psi, I, mu (a sequence or a "
                "comma-separated string)"
            ) from None
    tokens = [t for t in tokens if t]
    if not tokens:
        raise SoftshapeError("params is empty: expected at least one of E, psi, I, mu")
    allowed = {"e": "E", "psi": "psi", "i": "I", "mu": "mu", "psi_chamber": "psi_chamber"}
    out = []
    for t in tokens:
        key = allowed.get(t.lower())
        if key is None:
            raise SoftshapeError(
                f"params: unknown parameter {t!r}; expected E (Young's modulus), psi "
                "(pressure-to-moment gain, per section; psi_chamber: per chamber), I (second "
                "moments) or mu (linear density)"
            )
        if key in out or (key.startswith("psi") and any(o.startswith("psi") for o in out)):
            raise SoftshapeError(f"params: {t!r} given twice")
        out.append(key)
    return out


def _per_section_kinds(per_section: object) -> set[str]:
    if isinstance(per_section, bool | np.bool_):
        return set(PARAMETER_KINDS) if per_section else set()
    if isinstance(per_section, str):
        per_section = [k.strip() for k in per_section.split(",") if k.strip()]
    try:
        kinds = [str(k) for k in per_section]  # type: ignore[union-attr]
    except TypeError:
        raise SoftshapeError(
            f"per_section = {per_section!r}: expected True, False or a sequence of parameter "
            "kinds (e.g. ['psi'])"
        ) from None
    canon = {k.lower(): k for k in PARAMETER_KINDS}
    out = set()
    for k in kinds:
        if k.lower() not in canon:
            raise SoftshapeError(
                f"per_section: unknown parameter kind {k!r}; expected among "
                f"{', '.join(PARAMETER_KINDS)}"
            )
        out.add(canon[k.lower()])
    return out


def _build_params(robot: Robot, kinds: list[str], per_section: object) -> list[_Param]:
    out: list[_Param] = []
    ns = robot.n_sections
    sec_kinds = _per_section_kinds(per_section)
    for kind in kinds:
        per = (kind if kind != "psi_chamber" else "psi") in sec_kinds
        if kind in ("E", "I", "mu"):
            attr, unit, label = PARAMETER_KINDS[kind]

            def first(k: int, attr: str = attr) -> float:
                v = getattr(robot.sections[k], attr)
                return float(v[0]) if isinstance(v, tuple) else float(v)

            if kind == "mu" and all(s.linear_density_kg_m == 0 for s in robot.sections):
                raise SoftshapeError(
                    f"params: mu cannot be calibrated: robot {robot.name!r} is weightless "
                    "(linear_density_kg_m = 0 in every section; a scale factor of 0 stays 0)"
                )
            if per and ns > 1:
                for k in range(ns):
                    if kind == "mu" and robot.sections[k].linear_density_kg_m == 0:
                        continue
                    out.append(
                        _Param(
                            f"{kind}_{k + 1}",
                            kind,
                            (k,),
                            first(k),
                            unit,
                            f"{label} of section {k + 1}",
                        )
                    )
            else:
                members = (
                    tuple(range(ns))
                    if kind != "mu"
                    else tuple(k for k in range(ns) if robot.sections[k].linear_density_kg_m > 0)
                )
                out.append(
                    _Param(
                        kind,
                        kind,
                        members,
                        first(members[0]),
                        unit,
                        f"{label} (all sections, one factor)",
                    )
                )
        else:  # psi
            if robot.n_chambers == 0:
                raise SoftshapeError(
                    f"params: psi cannot be calibrated: robot {robot.name!r} has no chambers"
                )
            unit = "m^3"
            label = PARAMETER_KINDS["psi"][2]
            if kind == "psi_chamber":
                for j, c in enumerate(robot.chambers):
                    out.append(
                        _Param(
                            f"psi_{c.name}",
                            "psi",
                            (j,),
                            c.psi_m3,
                            unit,
                            f"{label} of chamber {c.name}",
                        )
                    )
            elif per and ns > 1:
                for k in range(ns):
                    members = robot.chambers_of_section(k)
                    if members:
                        out.append(
                            _Param(
                                f"psi_{k + 1}",
                                "psi",
                                members,
                                robot.chambers[members[0]].psi_m3,
                                unit,
                                f"{label} of the chambers of section {k + 1}",
                            )
                        )
            else:
                members = tuple(range(robot.n_chambers))
                out.append(
                    _Param(
                        "psi",
                        "psi",
                        members,
                        robot.chambers[0].psi_m3,
                        unit,
                        f"{label} (all chambers, one factor)",
                    )
                )
    return out


def _factors(robot: Robot, params: list[_Param], theta: np.ndarray) -> dict[str, np.ndarray]:
    f = {k: np.ones(robot.n_sections) for k in ("E", "I", "mu")}
    f["psi"] = np.ones(robot.n_chambers)
    for p, t in zip(params, theta, strict=True):
        f[p.kind][list(p.members)] *= math.exp(float(t))
    return f


def _scaled_spec(base: RodSpec, f: dict[str, np.ndarray]) -> RodSpec:
    secs = tuple(
        dataclasses.replace(
            s,
            youngs_modulus_pa=s.youngs_modulus_pa * f["E"][k],
            shear_modulus_pa=s.shear_modulus_pa * f["E"][k],  # G = E / (2 (1 + nu))
            second_moment_m4=(s.second_moment_m4[0] * f["I"][k], s.second_moment_m4[1] * f["I"][k]),
            linear_density_kg_m=s.linear_density_kg_m * f["mu"][k],
        )
        for k, s in enumerate(base.sections)
    )
    chs = tuple(
        dataclasses.replace(c, psi_m3=c.psi_m3 * f["psi"][j]) for j, c in enumerate(base.chambers)
    )
    return dataclasses.replace(base, sections=secs, chambers=chs)


# ---------------------------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------------------------
class _Model:
    """Rod solves of a set of experiments, warm-started from the last solution of each."""

    def __init__(
        self, robot: Robot, experiments: Sequence[Experiment], params: list[_Param], tol_m: float
    ) -> None:
        self.robot = robot
        self.base = robot.rod_spec()
        self.exps = list(experiments)
        self.params = params
        self.tol = tol_m
        self.loads = [robot.loads(payload_kg=e.payload_kg) for e in self.exps]
        self.vis = [e.visible for e in self.exps]
        self.s = [e.marker_s_m[v] for e, v in zip(self.exps, self.vis, strict=True)]
        self.meas = [e.marker_positions_m[v] for e, v in zip(self.exps, self.vis, strict=True)]
        self.warm: list[RodSolution | None] = [None] * len(self.exps)
        self.n_solves = 0
        self.failed: set[int] = set()

    def spec(self, theta: np.ndarray) -> RodSpec:
        return _scaled_spec(self.base, _factors(self.robot, self.params, theta))

    def solve(self, spec: RodSpec, i: int, initial: RodSolution | None) -> RodSolution:
        from ..mechanics.rod import solve_statics

        e = self.exps[i]
        self.n_solves += 1
        sol = solve_statics(spec, e.pressures_pa, self.loads[i], tol_m=self.tol, initial=initial)
        if not sol.success and initial is not None:
            self.n_solves += 1
            sol = solve_statics(spec, e.pressures_pa, self.loads[i], tol_m=self.tol)
        return sol

    def positions(
        self,
        theta: np.ndarray,
        idx: Sequence[int],
        *,
        update: bool = True,
        all_markers: bool = False,
    ) -> list[np.ndarray]:
        """Model positions of the (visible) markers of experiments ``idx`` at ``theta``."""
        spec = self.spec(theta)
        out = []
        for i in idx:
            sol = self.solve(spec, i, self.warm[i])
            if sol.success:
                self.failed.discard(i)
                if update:
                    self.warm[i] = sol
            else:
                self.failed.add(i)
            s = self.exps[i].marker_s_m if all_markers else self.s[i]
            out.append(sol.at(s))
        return out

    def residuals(self, theta: np.ndarray, idx: Sequence[int]) -> np.ndarray:
        pos = self.positions(theta, idx)
        r = np.concatenate([(p - self.meas[i]).ravel() for p, i in zip(pos, idx, strict=True)])
        # a failed solve far from the data must not stop the optimiser: a large finite
        # residual makes it reject the step
        return np.where(np.isfinite(r), r, _FAILED_RESIDUAL_M)

    def jacobian(
        self, theta: np.ndarray, idx: Sequence[int], ub: np.ndarray, *, r0: np.ndarray | None = None
    ) -> np.ndarray:
        """Finite-difference Jacobian of the residuals [m per unit log-scale].

        Forward differences from the residuals ``r0`` at ``theta`` [m] when given, else
        central differences. Perturbed solves start from the current warm starts.
        """
        base_sols = list(self.warm)
        cols = []
        central = r0 is None
        for j in range(theta.size):
            h = _FD_STEP
            if central:
                tp, tm = theta.copy(), theta.copy()
                tp[j] += h
                tm[j] -= h
                rp = self._perturbed(tp, idx, base_sols)
                rm = self._perturbed(tm, idx, base_sols)
                cols.append((rp - rm) / (2 * h))
            else:
                if theta[j] + h > ub[j]:
                    h = -h
                tp = theta.copy()
                tp[j] += h
                cols.append((self._perturbed(tp, idx, base_sols) - r0) / h)
        self.warm = base_sols
        return np.column_stack(cols) if cols else np.zeros((0, 0))

    def _perturbed(
        self, theta: np.ndarray, idx: Sequence[int], base_sols: list[RodSolution | None]
    ) -> np.ndarray:
        spec = self.spec(theta)
        parts = []
        for i in idx:
            sol = self.solve(spec, i, base_sols[i])
            parts.append((sol.at(self.s[i]) - self.meas[i]).ravel())
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, _FAILED_RESIDUAL_M)


def model_marker_positions(
    robot: Robot, experiment: Experiment, *, tol_m: float = 1e-9
) -> np.ndarray:
    """Rod-model positions of an experiment's markers (all of them, occluded included).

    Parameters
    ----------
    robot : Robot
    experiment : Experiment
        Its pressures, payload and marker arc lengths.
    tol_m : float, optional
        Accuracy of the rod solve [m].

    Returns
    -------
    ndarray, shape (M, 3)
        World-frame positions [m] at ``experiment.marker_s_m``.
    """
    from ..mechanics.rod import solve_statics

    sol = solve_statics(
        robot.rod_spec(),
        robot.check_pressures(experiment.pressures_pa),
        robot.loads(payload_kg=experiment.payload_kg),
        tol_m=tol_m,
    )
    return sol.at(experiment.marker_s_m)


# ---------------------------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Outcome of :func:`calibrate` (scipy-style).

    Attributes
    ----------
    robot : Robot
        The calibrated robot (the input robot's file with the fitted values and a
        ``[calibration]`` table); write it with :func:`write_calibrated_robot`.
    initial_robot : Robot
        The robot the fit started from.
    params : tuple of str
        Parameter names: ``E_1``, ``psi_2``, ``I_1``, ``mu_2`` (per section, 1-based),
        ``psi_P3`` (per chamber) or ``E``, ``psi``, ``I``, ``mu`` (one factor for all).
    kinds : tuple of str
        ``"E"``, ``"psi"``, ``"I"`` or ``"mu"`` per parameter.
    units : tuple of str
        Unit of each value (``Pa``, ``m^3``, ``m^4``: ``Ix``, ``kg/m``).
    values : ndarray, shape (n_params,)
        Fitted values [SI]: of the first section/chamber a parameter scales (``I``: ``Ix``).
    initial_values : ndarray, shape (n_params,)
        The robot file's values.
    scales : ndarray, shape (n_params,)
        ``values / initial_values``: the fitted factor, applied to every member.
    std_errors : ndarray, shape (n_params,)
        Standard errors of ``values`` [SI], from ``s^2 (J^T J)^-1`` (delta method on the
        log-scale); ``inf`` for a parameter the data do not determine.
    identifiable : ndarray of bool, shape (n_params,)
        False for parameters the data do not determine: in a near-null direction of the
        column-normalised Jacobian (condition beyond ``max_condition``), without any effect,
        with a relative standard error beyond ``max_relative_error``, or (if asked) with a
        correlation beyond ``max_correlation``. Not to be trusted individually.
    correlation : ndarray, shape (n_params, n_params)
        Correlation matrix of the estimates.
    singular_values : ndarray, shape (n_params,)
        Singular values of the column-normalised Jacobian, largest first.
    condition_number : float
        Their ratio (largest over smallest).
    noise_m : float
        The per-axis marker noise used for the standard errors [m]: the given ``noise_m``, or
        the estimate ``sqrt(SSR / (m - n))`` from the training residuals.
    residual_noise_m : float
        ``sqrt(SSR / (m - n))``: the per-axis standard deviation of the training residuals
        [m] (``m`` residuals, ``n`` fitted parameters). With a given ``noise_m``, a value
        beyond 1.25 times it is reported as a model misfit in the message.
    train_sme_m, holdout_sme_m : float
        Shape matching error after the fit: mean distance between model and measured marker
        positions over the visible markers of the training / held-out experiments [m]
        (``nan`` without held-out experiments).
    initial_train_sme_m, initial_holdout_sme_m : float
        The same with the initial robot.
    per_experiment_residual_m, initial_per_experiment_residual_m : ndarray, shape (n_exp,)
        Mean marker distance of each experiment after / before the fit [m].
    experiment_ids : tuple of str
    holdout_mask : ndarray of bool, shape (n_exp,)
        True for the held-out experiments.
    experiments : tuple of Experiment
        The experiments used (training and held out).
    n_markers_used : int
        Visible marker positions in the training set (each gives three residuals).
    n_occluded : int
        Occluded marker observations skipped (all experiments).
    rejected : tuple of str
        Experiments left out and why.
    success : bool
        The optimiser converged and every final rod solve converged.
    status : int
        :func:`scipy.optimize.least_squares` status (``-2`` for failed rod solves).
    message : str
        Outcome, identifiability warnings included.
    nfev, njev : int
        Objective and Jacobian evaluations of the optimiser.
    n_solves : int
        Rod solves in all.
    cost : float
        Half the sum of squared training residuals [m^2].
    robot_data : dict
        The calibrated robot file as a dict (what :func:`write_calibrated_robot` writes).
    """

    robot: Robot
    initial_robot: Robot
    params: tuple[str, ...]
    kinds: tuple[str, ...]
    units: tuple[str, ...]
    values: np.ndarray
    initial_values: np.ndarray
    scales: np.ndarray
    std_errors: np.ndarray
    identifiable: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    condition_number: float
    noise_m: float
    residual_noise_m: float
    train_sme_m: float
    holdout_sme_m: float
    initial_train_sme_m: float
    initial_holdout_sme_m: float
    per_experiment_residual_m: np.ndarray
    initial_per_experiment_residual_m: np.ndarray
    experiment_ids: tuple[str, ...]
    holdout_mask: np.ndarray
    experiments: tuple[Experiment, ...] = field(repr=False)
    n_markers_used: int
    n_occluded: int
    rejected: tuple[str, ...]
    success: bool
    status: int
    message: str
    nfev: int
    njev: int
    n_solves: int
    cost: float
    robot_data: dict = field(repr=False)

    @property
    def n_params(self) -> int:
        return len(self.params)

    def value(self, name: str) -> float:
        """Fitted value of parameter ``name`` [SI]."""
        return float(self.values[self._index(name)])

    def std_error(self, name: str) -> float:
        """Standard error of parameter ``name`` [SI]."""
        return float(self.std_errors[self._index(name)])

    def _index(self, name: str) -> int:
        if name not in self.params:
            raise SoftshapeError(f"no parameter {name!r}; fitted: {', '.join(self.params)}")
        return self.params.index(name)

    def table(self) -> list[dict[str, Any]]:
        """One dict per parameter: name, unit, initial, value, std_error, scale, identifiable."""
        return [
            {
                "name": n,
                "unit": u,
                "initial": float(v0),
                "value": float(v),
                "std_error": float(se),
                "scale": float(sc),
                "identifiable": bool(ok),
            }
            for n, u, v0, v, se, sc, ok in zip(
                self.params,
                self.units,
                self.initial_values,
                self.values,
                self.std_errors,
                self.scales,
                self.identifiable,
                strict=True,
            )
        ]


# ---------------------------------------------------------------------------------------------
# identifiability
# ---------------------------------------------------------------------------------------------
def _combination_text(names: Sequence[str], v: np.ndarray) -> str:
    """Describe a near-null direction ``v`` (log-scale) of the named parameters."""
    big = np.flatnonzero(np.abs(v) > 0.1 * np.abs(v).max())
    if big.size == 1:
        return f"{names[big[0]]} has (almost) no effect on the markers"
    if big.size == 2:
        a, b = float(v[big[0]]), float(v[big[1]])
        n1, n2 = names[big[0]], names[big[1]]
        # moving along v keeps theta1 + e theta2 fixed with e = -a / b: n1 * n2^e is determined
        e = -a / b
        if abs(abs(e) - 1.0) < 0.05:
            inv = f"the ratio {n1}/{n2}" if e < 0 else f"the product {n1}*{n2}"
        else:
            inv = f"{n1}*{n2}^{e:.3g}"
        return f"only {inv} is determined ({n1} and {n2} can change together)"
    terms = " ".join(f"{'+' if v[k] >= 0 else '-'} {abs(v[k]):.2f} log {names[k]}" for k in big)
    return f"the combination ({terms}) is not determined"


def _jacobian_analysis(
    J: np.ndarray, names: Sequence[str], *, cond_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, list[str], np.ndarray]:
    """Covariance factor, correlation, singular values and near-null directions of ``J``.

    ``J`` (m, n) is the Jacobian of the residuals with respect to the log-scale factors.
    Its columns are normalised; singular values below ``largest / cond_max`` are near-null
    directions, and the parameters with a component above 0.1 on one are *structurally*
    unidentifiable (as are parameters without any effect, a zero column).

    Returns
    -------
    cov_unit : (n, n)
        ``(J^T J)^-1``, the pseudo-inverse without the near-null directions.
    corr : (n, n)
        Correlation matrix of the estimates (NaN for a parameter without effect).
    singular_values : (n,)
        Of the column-normalised Jacobian, largest first (0 for a zero column).
    cond : float
    messages : list of str
        One explanation per near-null direction.
    structural : (n,) bool
    """
    n = J.shape[1]
    c = np.linalg.norm(J, axis=0)
    ok_col = c > 0
    idx = np.flatnonzero(ok_col)
    msgs = [
        f"{names[k]} has no effect on the markers of these experiments"
        for k in np.flatnonzero(~ok_col)
    ]
    structural = ~ok_col
    sv = np.zeros(n)
    cov = np.full((n, n), np.nan)
    corr = np.full((n, n), np.nan)
    if idx.size:
        Js = J[:, idx] / c[idx]
        _, S, Vt = np.linalg.svd(Js, full_matrices=False)
        sv[: S.size] = S
        null = S < S[0] / cond_max
        sub = [names[k] for k in idx]
        for kk in np.flatnonzero(null):
            structural[idx[np.abs(Vt[kk]) > 0.1]] = True
            msgs.append(_combination_text(sub, Vt[kk]))
        inv_s2 = np.where(null, 0.0, 1.0 / np.where(null, 1.0, S) ** 2)
        covs = (Vt.T * inv_s2) @ Vt  # (Js^T Js)^+
        # correlations from the full inverse (near-null directions included): they show how
        # strongly the parameters of such a direction are tied
        full = (Vt.T / np.where(S > 0, S, np.inf) ** 2) @ Vt
        dd = np.sqrt(np.maximum(np.diag(full), 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr[np.ix_(idx, idx)] = np.clip(full / np.outer(dd, dd), -1.0, 1.0)
        cov[np.ix_(idx, idx)] = covs / np.outer(c[idx], c[idx])
    np.fill_diagonal(corr, 1.0)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    return cov, corr, sv, cond, msgs, structural


# ---------------------------------------------------------------------------------------------
# calibrate
# ---------------------------------------------------------------------------------------------
def _split(n: int, holdout: float, seed: int | None) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    if holdout == 0 or n < 2:
        return mask
    k = round(holdout * n)
    k = min(max(k, 1), n - 1)
    rng = np.random.default_rng(seed)
    mask[rng.permutation(n)[:k]] = True
    return mask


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

    Returns
    -------
    CalibrationResult

    Raises
    ------
    SoftshapeError
        Bad arguments; invalid experiments (unless ``skip_invalid``); fewer training
        experiments or residuals than parameters.
    """
    from scipy.optimize import least_squares

    from ..models.robot import Robot, robot_from_dict
    from ..robots.files import robot_data
    from ..robots.files import scaled_robot_data as apply_scales

    if not isinstance(robot, Robot):
        raise SoftshapeError(f"robot = {type(robot).__name__}: expected a softshape Robot")
    h = as_finite_float(holdout, "holdout", unit="(fraction)")
    if not 0.0 <= h < 1.0:
        raise SoftshapeError(f"holdout = {holdout!r}: expected a fraction in [0, 1)")
    lo_b, hi_b = (as_finite_float(b, "bounds", positive=True) for b in bounds)
    if not lo_b < 1.0 < hi_b:
        raise SoftshapeError(
            f"bounds = {tuple(bounds)!r}: expected (low, high) scale factors with "
            "low < 1 < high (the fit starts at the robot file's values)"
        )
    if noise_m is not None:
        noise_m = as_finite_float(noise_m, "noise_m", unit="m", positive=True)
    tol = as_finite_float(tol_m, "tol_m", unit="m", positive=True)
    kinds = _parse_params(params)
    plist = _build_params(robot, kinds, per_section)
    names = [p.name for p in plist]
    n_par = len(plist)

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
            stacklevel=2,
        )
    if seed is None:  # a random split, recorded so that it can be repeated
        seed = int(np.random.default_rng().integers(2**31))
    hold = _split(len(exps), h, seed)
    train = np.flatnonzero(~hold)
    test = np.flatnonzero(hold)
    n_train_markers = sum(exps[i].n_visible for i in train)
    n_res = 3 * n_train_markers
    if len(train) < n_par:
        raise SoftshapeError(
            f"{len(train)} training experiment(s) for {n_par} parameter(s) ({', '.join(names)})"
            f": need at least as many experiments (pressure/load cases) as parameters; "
            f"{len(exps)} valid experiment(s), {len(test)} held out (holdout = {h:g}). "
            "Add experiments, lower holdout or fit fewer parameters"
        )
    # every experiment has a visible marker (3 residuals): n_res >= 3 n_par > n_par here

    model = _Model(robot, exps, plist, tol)
    sigma_r = noise_m if noise_m is not None else 1e-3  # residual scale of the optimiser
    lb = np.full(n_par, math.log(lo_b))
    ub = np.full(n_par, math.log(hi_b))
    all_idx = list(range(len(exps)))

    # initial state (warm starts for everything)
    theta0 = np.zeros(n_par)
    init_pos = model.positions(theta0, all_idx)
    init_d = _distances(init_pos, exps)

    train_l = list(train)
    cache: dict[bytes, np.ndarray] = {}

    def fun(theta: np.ndarray) -> np.ndarray:
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = model.residuals(theta, train_l) / sigma_r
        return cache[key]

    def jac(theta: np.ndarray) -> np.ndarray:
        r0 = fun(theta) * sigma_r  # also sets the warm starts at theta
        return model.jacobian(theta, train_l, ub, r0=r0) / sigma_r

    # parameters without any effect on these data (e.g. the psi of a chamber never
    # pressurised) stay at their initial values: the optimiser must not wander along them
    J0 = jac(theta0)
    cn = np.linalg.norm(J0, axis=0)
    active = cn > 1e-12 * max(float(cn.max()), 1e-300)
    n_act = int(np.count_nonzero(active))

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

    if n_act:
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
        theta = expand(ls.x)
        ls_status, ls_success, ls_message = int(ls.status), bool(ls.success), ls.message
        nfev, njev = int(ls.nfev), int(ls.njev or 0)
    else:
        theta = theta0.copy()
        ls_status, ls_success = 0, False
        ls_message = "no parameter has any effect on the markers of these experiments"
        nfev = njev = 0
    # final state: residuals and the central-difference Jacobian
    r = model.residuals(theta, train_l)
    J = model.jacobian(theta, train_l, ub)
    fin_pos = model.positions(theta, all_idx)
    final_failed = sorted(model.failed)
    fin_d = _distances(fin_pos, exps)
    dof = n_res - n_act
    ssr = float(r @ r)
    resid_noise = math.sqrt(ssr / max(dof, 1))  # per-axis residual standard deviation
    s_noise = noise_m if noise_m is not None else resid_noise
    cov_u, corr, sv, cond, id_msgs, structural = _jacobian_analysis(
        J, names, cond_max=max_condition
    )
    cov = cov_u * s_noise**2
    se_theta = np.sqrt(np.maximum(np.diag(cov), 0.0))  # = relative std error of the values
    scales = np.exp(theta)
    init_vals = np.array([p.initial for p in plist])
    values = init_vals * scales
    std = values * se_theta
    std[structural | ~np.isfinite(std)] = math.inf
    rel = np.where(structural, math.inf, se_theta)
    ident = ~structural & (rel <= max_relative_error)
    for k in np.flatnonzero(~structural & ~ident):
        text = (
            f"{names[k]} has a relative standard error of {100 * rel[k]:.3g} % (above "
            f"{100 * max_relative_error:.3g} %)"
        )
        others = [j for j in range(n_par) if j != k and np.isfinite(corr[k, j])]
        if others:
            j = max(others, key=lambda j: abs(corr[k, j]))
            if abs(corr[k, j]) > 0.95:
                text += f", correlated with {names[j]} (r = {corr[k, j]:+.4f})"
        id_msgs.append(text)
    if max_correlation is not None:
        for i in range(n_par):
            for j in range(i + 1, n_par):
                r_ij = corr[i, j]
                if (
                    np.isfinite(r_ij)
                    and abs(r_ij) > max_correlation
                    and not (structural[i] and structural[j])
                ):
                    ident[i] = ident[j] = False
                    id_msgs.append(
                        f"{names[i]} and {names[j]} are correlated (r = "
                        f"{r_ij:+.5f}, above max_correlation = {max_correlation:g})"
                    )

    # outcome
    status = ls_status
    success = ls_success and not final_failed
    parts = []
    if final_failed:
        status = -2
        parts.append(
            "rod solve(s) did not converge at the solution for experiment(s) "
            + ", ".join(exps[i].id for i in final_failed)
        )
    elif not ls_success:
        parts.append(f"optimiser: {ls_message}")
    train_sme = _sme(fin_d, ~hold)
    hold_sme = _sme(fin_d, hold)
    init_train = _sme(init_d, ~hold)
    init_hold = _sme(init_d, hold)
    summary = (
        f"fitted {n_par} parameter(s) ({', '.join(names)}) to {len(train)} training "
        f"experiment(s), {n_train_markers} marker position(s): train SME "
        f"{train_sme * 1e3:.4g} mm (initial {init_train * 1e3:.4g} mm)"
    )
    if test.size:
        summary += (
            f", held-out SME {hold_sme * 1e3:.4g} mm on {test.size} experiment(s) "
            f"(initial {init_hold * 1e3:.4g} mm)"
        )
    parts.insert(0, summary)
    if noise_m is not None and resid_noise > _MISFIT_RATIO * noise_m:
        parts.append(
            f"MODEL MISFIT: the training residuals ({resid_noise * 1e3:.3g} mm per axis) are "
            f"{resid_noise / noise_m:.3g} x the given marker noise ({noise_m * 1e3:.3g} mm): "
            "the model with these parameters does not explain the data (wrong or missing "
            "parameters, bad data or a wrong Motive-to-world transform); the standard errors "
            "assume it does and are too small"
        )
    at_bound = [names[k] for k in range(n_par) if min(theta[k] - lb[k], ub[k] - theta[k]) < 1e-6]
    if at_bound:
        parts.append(
            f"at a bound of the scale factors {bounds}: {', '.join(at_bound)} "
            "(widen bounds or check the data)"
        )
    if id_msgs:
        bad = [names[k] for k in range(n_par) if not ident[k]]
        parts.append(
            "NOT IDENTIFIABLE from these data: "
            + ", ".join(bad)
            + " ("
            + "; ".join(id_msgs)
            + "): their individual values are not trustworthy, "
            "only the combinations the data determine are; add experiments that "
            "separate them (other pressure levels, payloads) or fit fewer parameters"
        )
    message = "; ".join(parts)
    if id_msgs or "MODEL MISFIT" in message:
        warnings.warn(message, CalibrationWarning, stacklevel=2)

    # the calibrated robot
    factors = _factors(robot, plist, theta)
    data = apply_scales(robot_data(robot), robot, factors)
    holdout_ids = [exps[i].id for i in test]
    cal: dict[str, Any] = {
        "softshape_version": _version(),
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "method": "bounded least squares (scipy trf) of rod-model marker residuals, "
        "log-scale factors of the initial values",
        "initial_robot": robot.source or robot.name,
        "data": checked.folder or "<python>",
        "n_experiments": len(exps),
        "n_train": len(train),
        "n_holdout": int(test.size),
        "holdout_ids": holdout_ids,
        "holdout_fraction": h,
        "seed": int(seed),
        "n_markers": int(sum(e.n_markers for e in exps)),
        "n_markers_used": int(n_train_markers),
        "n_occluded": int(n_occ),
        "rejected": list(checked.rejected),
        "noise_m": float(s_noise),
        "residual_noise_m": float(resid_noise),
        "noise_given": noise_m is not None,
        "train_sme_m": train_sme,
        "holdout_sme_m": hold_sme,
        "initial_train_sme_m": init_train,
        "initial_holdout_sme_m": init_hold,
        "success": success,
        "message": message,
        "condition_number": cond,
        "parameters": {
            p.name: {
                "description": p.label,
                "unit": p.unit,
                "initial": float(v0),
                "value": float(v),
                "std_error": float(se),
                "scale": float(sc),
                "identifiable": bool(ok),
            }
            for p, v0, v, se, sc, ok in zip(
                plist, init_vals, values, std, scales, ident, strict=True
            )
        },
    }
    data["calibration"] = cal
    new_robot = robot_from_dict(data, source=f"{robot.name} calibrated ({cal['date']})")

    return CalibrationResult(
        robot=new_robot,
        initial_robot=robot,
        params=tuple(names),
        kinds=tuple(p.kind for p in plist),
        units=tuple(p.unit for p in plist),
        values=_ro(values),
        initial_values=_ro(init_vals),
        scales=_ro(scales),
        std_errors=_ro(std),
        identifiable=_ro(ident, bool),
        correlation=_ro(corr),
        singular_values=_ro(sv),
        condition_number=cond,
        noise_m=float(s_noise),
        residual_noise_m=float(resid_noise),
        train_sme_m=train_sme,
        holdout_sme_m=hold_sme,
        initial_train_sme_m=init_train,
        initial_holdout_sme_m=init_hold,
        per_experiment_residual_m=_ro([float(d.mean()) for d in fin_d]),
        initial_per_experiment_residual_m=_ro([float(d.mean()) for d in init_d]),
        experiment_ids=tuple(e.id for e in exps),
        holdout_mask=_ro(hold, bool),
        experiments=tuple(exps),
        n_markers_used=int(n_train_markers),
        n_occluded=int(n_occ),
        rejected=tuple(checked.rejected),
        success=success,
        status=status,
        message=message,
        nfev=nfev,
        njev=njev,
        n_solves=int(model.n_solves),
        cost=0.5 * ssr,
        robot_data=data,
    )


def _ro(a: object, dtype: type = float) -> np.ndarray:
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


def _version() -> str:
    try:
        from .. import __version__

        return str(__version__)
    except ImportError:  # pragma: no cover
        return "unknown"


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
    **options
        Passed to :func:`calibrate` (``bounds``, ``tol_m``, ``max_nfev``...).

    Returns
    -------
    CalibrationResult
    """
    from ..models.robot import load_robot
    from .experiments import load_experiments

    rob = load_robot(robot)
    exps = load_experiments(data_dir, rob, skip_invalid=skip_invalid)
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
