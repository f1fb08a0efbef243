"""The result of a calibration: fitted values, uncertainties, errors and the new robot."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._status import CalibrationStatus
from .._validation import SoftshapeError
from ..robots.robot import Robot
from .experiments import Experiment

__all__ = ["CalibrationResult"]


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
    status : CalibrationStatus
        Outcome code (``0``: converged; the others in :class:`softshape._status.
        CalibrationStatus`).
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
    status: CalibrationStatus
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
