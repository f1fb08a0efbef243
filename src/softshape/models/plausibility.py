"""What a measured shape of a robot can be: the reachable envelope of its markers and the
wording of the plausibility checks shared by the controller's gate and the calibration.

A marker at arc length ``s`` on an inextensible robot clamped at its base lies within ``s``
of the base position (the straight robot is the farthest it can be); a marker outside that
ball, beyond a margin for the marker's offset from the centre line and the noise, cannot be a
marker of this robot where the measurement says it is: the units, the marker names (the
marker-to-arc-length mapping) or the transform from the motion-capture frame to the robot's
world frame are wrong.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._validation import SoftshapeError

if TYPE_CHECKING:  # pragma: no cover
    from .robot import Robot

__all__ = [
    "PLAUSIBILITY_HINT",
    "default_envelope_margin_m",
    "describe_distance",
    "envelope_excess_m",
]

PLAUSIBILITY_HINT = "check units, marker names or the Motive transform"
"""The advice of every implausible-measurement message."""


def default_envelope_margin_m(robot: Robot) -> float:
    """Default margin of the reachable envelope [m]: 5 % of the robot's length, at least 5 mm
    (markers sit on the surface, off the centre line, and carry noise)."""
    return max(0.05 * float(robot.length_m), 5e-3)


def envelope_excess_m(
    points_m: object, arc_lengths_m: object, base_position_m: object
) -> np.ndarray:
    """How far each marker lies outside the ball its arc length can reach from the base.

    Parameters
    ----------
    points_m : array_like, shape (M, 3)
        Marker positions, world frame [m]; NaN rows for occluded markers.
    arc_lengths_m : array_like, shape (M,)
        Arc length of every marker from the base [m].
    base_position_m : array_like, shape (3,)
        The robot's base position, world frame [m].

    Returns
    -------
    ndarray, shape (M,)
        ``max(0, |x_i - base| - s_i)`` [m]; NaN for occluded markers.
    """
    p = np.asarray(points_m, dtype=np.float64)
    s = np.asarray(arc_lengths_m, dtype=np.float64).reshape(-1)
    b = np.asarray(base_position_m, dtype=np.float64).reshape(3)
    if p.ndim != 2 or p.shape != (s.size, 3):
        raise SoftshapeError(
            f"points_m [m] has shape {p.shape}, arc_lengths_m {s.shape}: expected (M, 3) and (M,)"
        )
    d = np.sqrt(np.sum((p - b) ** 2, axis=1))
    return np.maximum(d - s, 0.0)


def describe_distance(distance_m: float) -> str:
    """A distance in words with a unit that fits it (``"2.2 m"``, ``"53 mm"``)."""
    d = float(distance_m)
    if abs(d) >= 1.0:
        return f"{d:.3g} m"
    return f"{d * 1e3:.3g} mm"
