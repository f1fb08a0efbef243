"""Checks of valid but probably mistaken model inputs: units and loads beyond the robot.

Each check issues an :class:`InputWarning` and leaves the computation as asked; the thresholds
are explained in ``docs/models.md`` ("Warnings").
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from ..mechanics.loads import Loads
from ..robots.robot import RobotDescription

__all__ = [
    "KPA_LOOKALIKE_PA",
    "LIFT_FACTOR",
    "InputWarning",
    "PressureUnitsWarning",
    "check_loads",
    "check_pressure_units",
    "collect_input_warnings",
    "lift_ratio",
    "warn_input",
]

#: pressures all below this [Pa], with bounds at least ten times higher, look like kPa
KPA_LOOKALIKE_PA = 1e3

#: loads whose moment exceeds this many times what the chambers can make are warned about
LIFT_FACTOR = 10.0


class InputWarning(UserWarning):
    """A model input that is valid but probably not what was meant.

    Pressures that look like kPa given as Pa, a target that is cut at the robot's length, a
    load far beyond what the chambers can lift. The computation runs as asked.
    """


class PressureUnitsWarning(InputWarning):
    """Pressures given in Pa that look like kPa (``robot.forward([20, 45])``)."""


def warn_input(message: str, category: type[InputWarning] = InputWarning) -> None:
    """Issue an :class:`InputWarning` attributed to the first caller outside the models."""
    level = 2
    frame = sys._getframe(1)
    while frame is not None and frame.f_globals.get("__name__", "").startswith("softshape.models"):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)


@contextmanager
def collect_input_warnings(*, ignore: tuple[type[InputWarning], ...] = ()) -> Iterator[list[str]]:
    """Collect the :class:`InputWarning` messages of a block instead of showing them.

    Yields a list that receives each distinct message once, in order (the command line prints
    them as messages); the categories in ``ignore`` are dropped. Other warnings pass through.
    """
    messages: list[str] = []
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always", InputWarning)
            for cat in ignore:
                warnings.simplefilter("ignore", cat)
            try:
                yield messages
            finally:
                caught.extend(rec)
    finally:
        # outside the recording block: the other warnings go to the filters of the caller
        for w in caught:
            if issubclass(w.category, InputWarning):
                if str(w.message) not in messages:
                    messages.append(str(w.message))
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def check_pressure_units(robot: RobotDescription, pressures_pa: np.ndarray) -> None:
    """Warn when pressures that are within bounds look like kPa given as Pa.

    That is: some pressure is at least 0.1, all are below :data:`KPA_LOOKALIKE_PA` while some
    chamber's upper bound is at least ten times higher, every value has at most one decimal
    (typed by hand, not computed) and the values read as kPa are within the bounds.
    """
    p = pressures_pa
    if p.size == 0:
        return
    pmax = float(p.max())
    # at least 0.1, the smallest positive value written with one decimal (computed pressures
    # round-off away from zero, such as 1e-26 Pa, are no typed kPa)
    if not 0.1 <= pmax < KPA_LOOKALIKE_PA:
        return
    bounds = robot.pressure_bounds_pa
    hi = float(bounds[:, 1].max())
    if hi < 10.0 * KPA_LOOKALIKE_PA:
        return
    if not np.allclose(p * 10.0, np.round(p * 10.0), rtol=0.0, atol=1e-6):
        return
    as_kpa = p * 1e3
    if np.any(as_kpa < bounds[:, 0]) or np.any(as_kpa > bounds[:, 1]):
        return
    vals = ", ".join(f"{v:g}" for v in p)
    warn_input(
        f"pressures_pa = [{vals}] Pa: all below {KPA_LOOKALIKE_PA / 1e3:g} kPa while the "
        f"chambers go up to {hi / 1e3:g} kPa; they look like kPa: pressures are in Pa "
        f"(multiply by 1000 for kPa)",
        PressureUnitsWarning,
    )


def lift_ratio(robot: RobotDescription, loads: Loads) -> tuple[float, int]:
    """How far the external loads exceed what the chambers can hold, and where.

    For every section with chambers, the largest moment the loads can make about the section's
    start (each force with its full lever arm along the robot, plus the moments) is divided by
    the largest moment one of its chambers makes at its upper bound (``Psi P_max``). The
    robot's own weight is not counted.

    Returns
    -------
    ratio : float
        The largest of those ratios (0 without external loads).
    section : int
        The section where it occurs (0-based; -1 without external loads).
    """
    tip_f = math.sqrt(float(loads.tip_force @ loads.tip_force))
    tip_m = math.sqrt(float(loads.tip_moment @ loads.tip_moment))
    pls = [
        (pl.s_m, float(np.linalg.norm(pl.force)), float(np.linalg.norm(pl.moment)))
        for pl in loads.point_loads
    ]
    if tip_f == 0.0 and tip_m == 0.0 and not any(f or m for _, f, m in pls):
        return 0.0, -1
    L = robot.length_m
    breaks = robot.section_breaks_m
    hi = robot.pressure_bounds_pa[:, 1]
    best, where = 0.0, -1
    for k in range(robot.n_sections):
        cap = max(
            (robot.chambers[i].psi_m3 * float(hi[i]) for i in robot.chambers_of_section(k)),
            default=0.0,
        )
        if cap <= 0.0:
            continue
        s0 = float(breaks[k])
        demand = tip_f * (L - s0) + tip_m
        demand += sum(f * (s - s0) + m for s, f, m in pls if s > s0)
        if demand / cap > best:
            best, where = demand / cap, k
    return best, where


def check_loads(robot: RobotDescription, loads: Loads) -> None:
    """Warn when the external loads exceed :data:`LIFT_FACTOR` times what the chambers hold."""
    # robots and loads are immutable: the ratio of a pair is computed once
    hit = loads._cache.get("lift_ratio")
    if hit is not None and hit[0] is robot:
        ratio, k = hit[1]
    else:
        ratio, k = lift_ratio(robot, loads)
        loads._cache["lift_ratio"] = (robot, (ratio, k))
    if ratio <= LIFT_FACTOR:
        return
    g = float(np.linalg.norm(robot.gravity_m_s2))
    f = float(np.linalg.norm(loads.tip_force))
    what = "the external loads"
    if f > 0:
        what = f"the tip force of {f:.3g} N" + (f" ({f / g:.3g} kg)" if g > 0 else "")
    sec = robot.sections[k].name or f"section {k + 1}"
    warn_input(
        f"loads: {what} makes a moment up to {ratio:.3g} times the largest that the chambers "
        f"of {sec} make at their pressure bounds: far more than the robot can lift, its shape "
        "is set by the load rather than by the pressures (a payload is in kg)"
    )
