"""Placement search: the approach direction and gripper width that suit the fingers best.

:func:`search_grasp` scores candidate placements (approach directions every 15 degrees,
widths of 30 to 80 % of the object's width across each) by the shape error the worse finger
is expected to leave where the object's convex envelope bends beyond that finger section's
reach (a curvature deficit at ``s`` turns the rest of the finger away: on average about
``excess(s) (L - s)^2 / (2 L)`` per unit length). It plans the best few in full (pressures
and rod-model shapes) and returns the plan whose fingers' worst mean error is smallest. The
default placement of :func:`plan_grasp` (the principal axis, 60 % width) is always among
them, so the search never does worse than that rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import as_int
from ..models.robot import Robot, load_robot
from .contour import Contour
from .fairing import convex_envelope, fair_contour
from .grasp import GraspError, GraspPlan, _arc_curvature, _as_contour, _base_on_contour, plan_grasp

__all__ = ["Placement", "search_grasp"]

_ANGLES_DEG = np.arange(0.0, 360.0, 15.0)
_WIDTHS = (0.3, 0.45, 0.6, 0.8)


@dataclass(frozen=True)
class Placement:
    """A candidate placement and its score (lower is better)."""

    approach_deg: float
    width_m: float
    score: float


def _score(env: Contour, robot: Robot, a: np.ndarray, w: float) -> float:
    b = np.array([-a[1], a[0]])
    c = np.asarray(env.centroid_m)
    lat = (np.asarray(env.points_m) - c) @ b
    if w / 2 >= min(lat.max(), -lat.min()):
        return math.inf
    L = robot.length_m
    br = robot.section_breaks_m
    reach = robot.max_curvatures_1_m
    sl = np.linspace(0.0, L, 200)
    k_sec = np.clip(np.searchsorted(br, sl, side="right") - 1, 0, robot.n_sections - 1)
    total = 0.0
    for side in (1, -1):
        s0 = _base_on_contour(env, a=a, b=b, centroid=c, offset=side * w / 2)
        t = np.asarray(env.tangent_at(s0))
        direction = 1 if float(t @ b) * side > 0 else -1
        kap = _arc_curvature(env, s0, direction, L)
        excess = np.maximum(kap - reach[k_sec], 0.0)
        # a curvature deficit at s turns the rest of the finger away: the shape error it
        # leaves, averaged over the finger, is about excess(s) (L - s)^2 / (2 L) per length
        total = max(total, float(np.trapezoid(excess * (L - sl) ** 2 / (2 * L), sl)))
    return total


def search_grasp(
    contour_or_object: object,
    robot: Robot | str,
    *,
    n_full: int = 3,
    **kwargs: object,
) -> tuple[GraspPlan, tuple[Placement, ...]]:
    """Plan a grasp at the placement that suits the fingers best (see the module notes).

    Parameters
    ----------
    contour_or_object, robot
        As :func:`~softshape.planning.grasp.plan_grasp`.
    n_full : int
        How many of the best-scored placements are planned in full (besides the default).
    **kwargs
        Passed to :func:`~softshape.planning.grasp.plan_grasp` (``gravity``, ``method``,
        ``n_points``, ``noise_m``); not ``approach`` or ``width_m``, which the search sets.

    Returns
    -------
    plan : GraspPlan
        The fully planned candidate with the smallest worst-finger mean error (a successful
        plan first).
    ranked : tuple of Placement
        Every candidate with a finite score, best first.
    """
    if "approach" in kwargs or "width_m" in kwargs:
        raise GraspError("search_grasp chooses the approach and width: use plan_grasp to fix them")
    n_full = as_int(n_full, "n_full", minimum=1)
    contour = _as_contour(contour_or_object)
    robot = load_robot(robot)
    noise = kwargs.get("noise_m")
    env, _ = convex_envelope(fair_contour(contour, noise_m=noise))  # type: ignore[arg-type]
    ranked = []
    for deg in _ANGLES_DEG:
        a = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        b = np.array([-a[1], a[0]])
        lat = (np.asarray(env.points_m) - np.asarray(env.centroid_m)) @ b
        width = float(lat.max() - lat.min())
        for frac in _WIDTHS:
            s = _score(env, robot, a, frac * width)
            if math.isfinite(s):
                ranked.append(Placement(float(deg), frac * width, s))
    ranked.sort(key=lambda p: p.score)
    plans = []
    errors = []
    for p in [None, *ranked[:n_full]]:  # the default rule first
        place = {} if p is None else {"approach": p.approach_deg, "width_m": p.width_m}
        try:
            plans.append(plan_grasp(contour, robot, **place, **kwargs))
        except GraspError as exc:  # a placement whose fingers cannot enclose the object
            errors.append(exc)
    if not plans:
        raise errors[0]
    best = min(plans, key=lambda q: (not q.success, max(f.sme_m for f in q.fingers)))
    return best, tuple(ranked)
