"""Identifiability of calibrated parameters from the Jacobian of the marker residuals.

The covariance of the log-scale parameters is ``s^2 (J^T J)^-1``; the singular values of the
column-normalised Jacobian reveal parameter combinations the data do not determine (near-null
directions); parameters too loosely determined (relative standard error) or (optionally) too
strongly correlated are flagged too. See ``docs/calibration.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Identifiability", "identifiability", "jacobian_analysis"]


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


def jacobian_analysis(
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


@dataclass(frozen=True, eq=False)
class Identifiability:
    """What the Jacobian at the solution says about the log-scale parameters ``theta``.

    Attributes
    ----------
    covariance : ndarray, shape (n, n)
        ``s^2 (J^T J)^+`` of ``theta`` (without near-null directions).
    correlation : ndarray, shape (n, n)
    singular_values : ndarray, shape (n,)
        Of the column-normalised Jacobian, largest first.
    condition_number : float
    std_theta : ndarray, shape (n,)
        Standard errors of ``theta``: the relative standard errors of the values.
    relative_error : ndarray, shape (n,)
        ``std_theta``, ``inf`` for structurally unidentifiable parameters.
    structural : ndarray of bool, shape (n,)
        In a near-null direction or without any effect.
    identifiable : ndarray of bool, shape (n,)
    messages : tuple of str
        One explanation per problem found.
    """

    covariance: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    condition_number: float
    std_theta: np.ndarray
    relative_error: np.ndarray
    structural: np.ndarray
    identifiable: np.ndarray
    messages: tuple[str, ...]


def identifiability(
    J: np.ndarray,
    names: Sequence[str],
    *,
    noise_m: float,
    max_condition: float,
    max_relative_error: float,
    max_correlation: float | None,
) -> Identifiability:
    """Uncertainty and identifiability of the parameters from the Jacobian ``J`` (m, n).

    Parameters
    ----------
    J : ndarray, shape (m, n)
        Jacobian of the marker residuals [m] with respect to the log-scale factors.
    names : sequence of str
        Parameter names, for the messages.
    noise_m : float
        Per-axis marker noise [m] scaling the covariance.
    max_condition, max_relative_error, max_correlation :
        As for :func:`softshape.calibration.calibrate`.
    """
    n_par = len(names)
    cov_u, corr, sv, cond, msgs, structural = jacobian_analysis(J, names, cond_max=max_condition)
    cov = cov_u * noise_m**2
    se_theta = np.sqrt(np.maximum(np.diag(cov), 0.0))  # = relative std error of the values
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
        msgs.append(text)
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
                    msgs.append(
                        f"{names[i]} and {names[j]} are correlated (r = "
                        f"{r_ij:+.5f}, above max_correlation = {max_correlation:g})"
                    )
    return Identifiability(
        covariance=cov,
        correlation=corr,
        singular_values=sv,
        condition_number=cond,
        std_theta=se_theta,
        relative_error=rel,
        structural=structural,
        identifiable=ident,
        messages=tuple(msgs),
    )
