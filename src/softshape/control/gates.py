"""Plausibility gate of a shape sensor: every measurement is checked against what the robot
can be before the controller uses it (design in ``docs/control.md``, section 2).

Three checks, each on the visible markers of one measurement:

- **envelope**: a marker at arc length ``s`` lies within ``s`` (plus a margin) of the base
  (as :func:`softshape.models.plausibility.envelope_excess_m`);
- **model**: the mean distance of the markers to the model's prediction (the plan's shape at
  the measurement's time) is at most ``max_model_distance_m``;
- **speed**: no marker moved faster than ``max_speed_m_s`` since the last accepted
  measurement (a marker swap, a jump of the transform).

A rejected measurement leaves the integral correction as it was (the loop keeps its
feed-forward); ``max_rejections`` rejections in a row stop the run, vented.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import SoftshapeError, as_finite_float, as_int
from ..models.plausibility import (
    PLAUSIBILITY_HINT,
    default_envelope_margin_m,
    describe_distance,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..models.robot import Robot

__all__ = ["GateVerdict", "PlausibilityGate"]

#: default model-distance limit, as a fraction of the robot's length
_MODEL_FRACTION = 0.5
#: default marker speed limit, in robot lengths per second
_SPEED_LENGTHS_PER_S = 20.0


@dataclass(frozen=True)
class GateVerdict:
    """The gate's decision on one measurement.

    Attributes
    ----------
    accepted : bool
    check : str
        ``""`` when accepted, else ``"envelope"``, ``"model"`` or ``"speed"``.
    reason : str
        The rejection in words (``""`` when accepted).
    model_distance_m : float
        Mean distance of the visible markers to the prediction [m] (NaN without a prediction
        or visible marker).
    """

    accepted: bool
    check: str = ""
    reason: str = ""
    model_distance_m: float = math.nan


class PlausibilityGate:
    """Checks measured shapes against what the robot can be.

    Parameters
    ----------
    robot : Robot
        The model (its length and base position).
    max_model_distance_m : float, optional
        Largest mean distance of the markers to the model's prediction [m]; default half the
        robot's length.
    envelope_margin_m : float, optional
        Margin of the reachable envelope [m]; default
        :func:`~softshape.models.plausibility.default_envelope_margin_m`.
    max_speed_m_s : float, optional
        Largest marker speed between two accepted measurements [m/s]; default 20 robot
        lengths per second.
    max_rejections : int
        Rejections in a row after which the run stops (default 10).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        max_model_distance_m: float | None = None,
        envelope_margin_m: float | None = None,
        max_speed_m_s: float | None = None,
        max_rejections: int = 10,
    ) -> None:
        L = float(robot.length_m)
        self.robot = robot
        self.max_model_distance_m = as_finite_float(
            _MODEL_FRACTION * L if max_model_distance_m is None else max_model_distance_m,
            "max_model_distance_m",
            unit="m",
            positive=True,
        )
        self.envelope_margin_m = as_finite_float(
            default_envelope_margin_m(robot) if envelope_margin_m is None else envelope_margin_m,
            "envelope_margin_m",
            unit="m",
            nonnegative=True,
        )
        self.max_speed_m_s = as_finite_float(
            _SPEED_LENGTHS_PER_S * L if max_speed_m_s is None else max_speed_m_s,
            "max_speed_m_s",
            unit="m/s",
            positive=True,
        )
        self.max_rejections = as_int(max_rejections, "max_rejections", minimum=1)
        self._base_list = [float(v) for v in np.asarray(robot.base_position_m).reshape(3)]
        self._last_points: list | None = None
        self._last_list: list = []
        self._last_time: float | None = None
        self.n_rejected = 0
        self.in_a_row = 0
        self.first_reason: str | None = None
        self.last_reason: str | None = None

    def reset(self) -> None:
        """Forget the last accepted measurement and the counts (a new session)."""
        self._last_points = None
        self._last_time = None
        self.n_rejected = 0
        self.in_a_row = 0
        self.first_reason = None
        self.last_reason = None

    @property
    def tripped(self) -> bool:
        """Whether ``max_rejections`` measurements in a row were rejected."""
        return self.in_a_row >= self.max_rejections

    def check(
        self,
        points_m: np.ndarray,
        arc_lengths_m: np.ndarray,
        *,
        time_s: float,
        predicted_m: np.ndarray | None = None,
        visible: np.ndarray | None = None,
        model_distance_m: float | None = None,
    ) -> GateVerdict:
        """Check one measurement and count it (accepted or rejected).

        Parameters
        ----------
        points_m : ndarray, shape (M, 3)
            Marker positions, world frame [m] (NaN rows: occluded).
        arc_lengths_m : ndarray, shape (M,)
            Their arc lengths [m].
        time_s : float
            Capture time [s] (any time base, increasing).
        predicted_m : ndarray, shape (M, 3), optional
            The model's prediction of the markers [m]; without it (and without
            ``model_distance_m``) the model check is skipped.
        visible : ndarray of bool, shape (M,), optional
            The visible markers, if already known.
        model_distance_m : float, optional
            The mean distance of the visible markers to the prediction [m], if already known
            (NaN: skip the model check).

        Returns
        -------
        GateVerdict
        """
        p = np.asarray(points_m, dtype=np.float64)
        vis = np.isfinite(p.sum(axis=1)) if visible is None else visible
        if not vis.any():
            return GateVerdict(accepted=True)
        if model_distance_m is None:
            model_distance_m = math.nan
            if predicted_m is not None:
                e = p[vis] - np.asarray(predicted_m)[vis]
                model_distance_m = float(np.sqrt((e * e).sum(axis=1)).mean())
        verdict = self._verdict(p, np.asarray(arc_lengths_m), vis, float(time_s), model_distance_m)
        if verdict.accepted:
            self.in_a_row = 0
            self._last_points = self._last_list
            self._last_time = float(time_s)
        else:
            self.n_rejected += 1
            self.in_a_row += 1
            self.last_reason = verdict.reason
            if self.first_reason is None:
                self.first_reason = verdict.reason
        return verdict

    def _verdict(
        self, p: np.ndarray, s: np.ndarray, vis: np.ndarray, t: float, dist: float
    ) -> GateVerdict:
        # plain floats: a handful of markers is checked faster than with array operations
        pts = p.tolist()
        bx, by, bz = self._base_list
        seen = vis.tolist()
        sl = s.tolist()
        worst, worst_k = -math.inf, -1
        for k, (x, y, z) in enumerate(pts):
            if seen[k]:
                e = math.sqrt((x - bx) ** 2 + (y - by) ** 2 + (z - bz) ** 2) - sl[k]
                if e > worst:
                    worst, worst_k = e, k
        if worst > self.envelope_margin_m:
            return self._reject(
                "envelope",
                f"marker {worst_k + 1} (arc length {describe_distance(sl[worst_k])}) is "
                f"{describe_distance(worst + sl[worst_k])} from the base, beyond what the robot "
                "can reach",
                dist,
            )
        if dist > self.max_model_distance_m:
            return self._reject(
                "model",
                f"markers {describe_distance(dist)} from the model (limit "
                f"{describe_distance(self.max_model_distance_m)})",
                dist,
            )
        last = self._last_points
        if last is not None and self._last_time is not None and t > self._last_time:
            v2 = -1.0
            for (x, y, z), (a, b, c) in zip(pts, last, strict=True):
                d2 = (x - a) ** 2 + (y - b) ** 2 + (z - c) ** 2
                if d2 > v2:  # False for NaN: occluded now or then
                    v2 = d2
            if v2 >= 0.0:
                speed = math.sqrt(v2) / (t - self._last_time)
                if speed > self.max_speed_m_s:
                    return self._reject(
                        "speed",
                        f"a marker moved at {speed:.3g} m/s (limit {self.max_speed_m_s:.3g} m/s)",
                        dist,
                    )
        self._last_list = pts
        return GateVerdict(accepted=True, model_distance_m=dist)

    @staticmethod
    def _reject(check: str, reason: str, dist: float) -> GateVerdict:
        return GateVerdict(accepted=False, check=check, reason=reason, model_distance_m=dist)

    def stop_message(self) -> str:
        """The message of a run stopped by the gate."""
        if self.in_a_row < 1:
            raise SoftshapeError("PlausibilityGate.stop_message: nothing was rejected")
        return (
            f"sensor: {self.in_a_row} implausible measurements in a row, the last: "
            f"{self.last_reason}: {PLAUSIBILITY_HINT}"
        )
