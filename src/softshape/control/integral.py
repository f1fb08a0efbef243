"""The controller's integral action: a shape measurement, its marker error, and the integral
correction of the feed-forward pressures with anti-windup (``docs/control.md``, section 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import SoftshapeError
from .plan import damped_pinv, null_directions, shift_to_lower_bounds

if TYPE_CHECKING:  # pragma: no cover
    from ..models.robot import Robot

__all__ = ["DT_MEAS_MAX_S", "IntegralAction", "MarkerError", "marker_error", "measurement_dt"]

DT_MEAS_MAX_S = 0.1
"""Largest integration step of one measurement [s] (a sensor gap does not wind up)."""


@dataclass(frozen=True, eq=False)
class MarkerError:
    """The error of one shape measurement against the target.

    Attributes
    ----------
    error_m : ndarray, shape (S, 3)
        Target minus measured marker position [m]; NaN rows for occluded markers.
    visible : ndarray of bool, shape (S,)
        Markers seen in this measurement.
    sme_m : float
        Mean distance over the visible markers [m]; NaN if none is visible.
    """

    error_m: np.ndarray
    visible: np.ndarray
    sme_m: float

    @property
    def any_visible(self) -> bool:
        return bool(np.any(self.visible))


def marker_error(points_m: object, targets_m: np.ndarray) -> MarkerError:
    """Marker error of measured points ``(S, 3)`` against targets ``(S, 3)`` [m]."""
    pts = np.asarray(points_m, dtype=np.float64)
    vis = np.all(np.isfinite(pts), axis=1)
    err = targets_m - pts
    sme = float(np.mean(np.sqrt(np.sum(err[vis] ** 2, axis=1)))) if np.any(vis) else math.nan
    return MarkerError(error_m=err, visible=vis, sme_m=sme)


def measurement_dt(t_s: float, t_last_s: float | None) -> float:
    """Integration step of a measurement at ``t_s`` after one at ``t_last_s`` [s]: 0 for the
    first, at most :data:`DT_MEAS_MAX_S`, never negative."""
    if t_last_s is None:
        return 0.0
    return min(max(t_s - t_last_s, 0.0), DT_MEAS_MAX_S)


@dataclass(frozen=True, eq=False)
class IntegralAction:
    """Integral correction ``z`` of the pressures from marker errors.

    Parameters
    ----------
    ki : float
        Integral gain [1/s].
    lo_pa, hi_pa : ndarray, shape (n_chambers,)
        Pressure bounds of the command [Pa].
    span_pa : ndarray, shape (n_chambers,)
        Pressure scale of the damped pseudo-inverse [Pa].
    damping : float
        Relative Tikhonov damping of the pseudo-inverse.
    null : list of (ndarray, ndarray)
        Null-space directions of the sections (:func:`~softshape.control.plan.null_directions`).
    """

    ki: float
    lo_pa: np.ndarray
    hi_pa: np.ndarray
    span_pa: np.ndarray
    damping: float
    null: list

    @classmethod
    def of(
        cls, robot: Robot, driver_max_pa: object, *, ki: float, damping: float
    ) -> IntegralAction:
        """The integral action of ``robot`` driven by regulators of maximum ``driver_max_pa``
        (shape ``(n_chambers,)`` [Pa]): the command bounds are the chambers' pressure bounds
        capped by the driver's maximum.

        Raises
        ------
        SoftshapeError
            A driver's maximum below a chamber's minimum.
        """
        bounds = np.array(robot.pressure_bounds_pa)
        dmax = np.asarray(driver_max_pa, dtype=np.float64)
        lo = bounds[:, 0].copy()
        hi = np.minimum(bounds[:, 1], dmax)
        if np.any(hi < lo):
            i = int(np.flatnonzero(hi < lo)[0])
            raise SoftshapeError(
                f"chamber {robot.chambers[i].name}: the driver's maximum {dmax[i]:.6g} Pa is "
                f"below the chamber's minimum {lo[i]:.6g} Pa"
            )
        span = np.maximum(hi - lo, 1.0)
        return cls(
            ki=ki, lo_pa=lo, hi_pa=hi, span_pa=span, damping=damping, null=null_directions(robot)
        )

    def bounded(self, req: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The request shifted along the null space off the lower bounds (``req`` is changed
        in place), and that shifted request clamped to the bounds [Pa]."""
        shifted = shift_to_lower_bounds(req, self.lo_pa, self.null)
        return shifted, np.minimum(np.maximum(shifted, self.lo_pa), self.hi_pa)

    def gain(self, jacobian: np.ndarray, gain: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """Gain matrix of the visible markers: the plan's ``gain`` when all are visible, else
        the damped pseudo-inverse of the visible rows of ``jacobian`` (shape ``(3 S, n)``)."""
        if np.all(visible):
            return gain
        return damped_pinv(jacobian[np.repeat(visible, 3)], self.span_pa, self.damping)

    def update(
        self,
        z: np.ndarray,
        p_ff: np.ndarray,
        err: MarkerError,
        *,
        jacobian: np.ndarray,
        gain: np.ndarray,
        dt_s: float,
    ) -> np.ndarray:
        """The integral after one measurement, with anti-windup: the part of the step that
        would push ``p_ff + z`` beyond a bound is removed. ``z`` itself when the result is
        not finite.

        Parameters
        ----------
        z : ndarray, shape (n_chambers,)
            Integral now [Pa].
        p_ff : ndarray, shape (n_chambers,)
            Feed-forward pressures now [Pa].
        err : MarkerError
            With at least one visible marker.
        jacobian, gain : ndarray, shapes (3 S, n_chambers) and (n_chambers, 3 S)
            The plan's shape Jacobian at the markers and its damped pseudo-inverse.
        dt_s : float
            Integration step [s].
        """
        G = self.gain(jacobian, gain, err.visible)
        e = err.error_m[err.visible].reshape(-1)
        z_new = z + (self.ki * dt_s) * (G @ e)
        shifted, out = self.bounded(p_ff + z_new)
        z_new = z_new + (out - shifted)
        return z_new if np.all(np.isfinite(z_new)) else z
