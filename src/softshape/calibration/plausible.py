"""Whether calibration data can be explained by the robot at all: markers inside the robot's
reachable envelope before the fit, a fitted model within a stated distance of the markers
after it. Data that fail are refused (:class:`CalibrationRefused`) unless forced."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._validation import SoftshapeError
from ..models.plausibility import (
    PLAUSIBILITY_HINT,
    default_envelope_margin_m,
    describe_distance,
    envelope_excess_m,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..models.robot import Robot
    from .experiments import Experiment

__all__ = [
    "MISFIT_FRACTION",
    "CalibrationRefused",
    "envelope_violations",
    "misfit_message",
]

MISFIT_FRACTION = 0.1
"""Default largest train SME of a calibration, as a fraction of the robot's length."""


class CalibrationRefused(SoftshapeError):
    """The data cannot be explained by the robot within the parameter bounds (not forced)."""


def envelope_violations(robot: Robot, experiments: Sequence[Experiment]) -> str | None:
    """The experiments whose markers lie beyond the robot's reach, in words, or ``None``.

    A marker at arc length ``s`` farther than ``s`` plus
    :func:`~softshape.models.plausibility.default_envelope_margin_m` from the base cannot be
    explained by any parameter set.
    """
    margin = default_envelope_margin_m(robot)
    bad: list[tuple[str, float]] = []
    for e in experiments:
        x = np.asarray(e.marker_positions_m, dtype=np.float64)
        vis = np.all(np.isfinite(x), axis=1)
        if not np.any(vis):
            continue
        s = np.asarray(e.marker_s_m, dtype=np.float64)
        ex = envelope_excess_m(x[vis], s[vis], robot.base_position_m)
        if float(np.max(ex)) > margin:
            bad.append((e.id, float(np.max(ex))))
    if not bad:
        return None
    worst = max(bad, key=lambda b: b[1])
    shown = ", ".join(b[0] for b in bad[:5]) + (", ..." if len(bad) > 5 else "")
    return (
        f"markers of {len(bad)} experiment(s) ({shown}) lie beyond the robot's reach from its "
        f"base (worst: {describe_distance(worst[1])} beyond, in {worst[0]}): no parameter set "
        f"explains them; {PLAUSIBILITY_HINT}"
    )


def misfit_message(
    robot: Robot, train_sme_m: float, *, limit_m: float, bounds: tuple[float, float]
) -> str | None:
    """The refusal of a fit whose train SME exceeds ``limit_m``, or ``None``."""
    if not train_sme_m > limit_m:
        return None
    return (
        f"the best parameters within the bounds {bounds} leave the markers "
        f"{describe_distance(train_sme_m)} from the model on average (limit "
        f"{describe_distance(limit_m)}, {100 * limit_m / robot.length_m:.3g} % of the robot's "
        f"length): no parameter set within the bounds explains these data; {PLAUSIBILITY_HINT}"
    )
