"""Measures and building blocks shared by the validation experiments.

Distances are in metres; ``L`` is the robot length [m].
"""

from __future__ import annotations

import contextlib
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from .._validation import SoftshapeError
from ..curves import CurveWarning, PHQuintic, PHSpline
from ..mechanics import Loads

__all__ = ["PH_SPEED_RULE", "paired_errors", "ph_baseline", "stats"]

#: the heuristic end speed of the PH baseline (see :func:`ph_baseline`)
PH_SPEED_RULE = "chord"


def stats(values: object, length_m: float) -> dict[str, float]:
    """Mean, median and max of distances [m], also in % of ``length_m``; ``n``; nan-safe."""
    v = np.asarray(values, dtype=float).reshape(-1)
    out: dict[str, float] = {"n": int(v.size)}
    for name, fn in (("mean", np.nanmean), ("median", np.nanmedian), ("max", np.nanmax)):
        x = float(fn(v)) if v.size and np.any(np.isfinite(v)) else float("nan")
        out[f"{name}_m"] = x
        out[f"{name}_pct_L"] = 100.0 * x / length_m
    return out


def paired_errors(points: np.ndarray, target: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """SME, tip error, max error [m] and the distances of index-paired point lists (N, 3)."""
    d = np.linalg.norm(np.asarray(points) - np.asarray(target), axis=1)
    return float(d.mean()), float(d[-1]), float(d.max()), d


@contextlib.contextmanager
def _no_curve_warnings() -> Iterator[None]:
    """Silence :class:`softshape.curves.CurveWarning` (near-cusp members while fitting)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        yield


def _timed(fn: Callable[[], Any], repeats: int) -> tuple[Any, list[float]]:
    """``fn()`` called ``repeats`` times: the first result and every wall time [s]."""
    times, out = [], None
    for i in range(max(int(repeats), 1)):
        t0 = time.perf_counter()
        r = fn()
        times.append(time.perf_counter() - t0)
        if i == 0:
            out = r
    return out, times


def _random_pressures(robot: Any, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.pressure_bounds_pa.T
    return [rng.uniform(lo, hi) for _ in range(int(n))]


def _no_loads() -> Loads:
    return Loads(gravity=(0.0, 0.0, 0.0))


def ph_baseline(robot: Any, shape: Any, *, speed_rule: str = PH_SPEED_RULE) -> Any:
    """The length-free "PH" baseline: one C1 Hermite PH quintic per section (Farouki).

    Each section ``k`` is :meth:`softshape.PHQuintic.c1` through the shape's section end
    points with end derivative vectors ``d = lambda_k l_k t`` (``t`` the unit tangents of the
    shape there) and the BV phases. Heuristic for the speed: ``speed_rule="chord"`` (default)
    takes ``lambda_k l_k = |p_{k+1} - p_k|``, the section's chord (the classical choice for
    Hermite interpolation, which gives a near-circular arc of roughly the right speed);
    ``"length"`` takes ``lambda_k = 1``, ``|d| = l_k``. Neither constrains the arc length:
    the curve's length differs from ``l_k``, which is the difference the paper measures.

    Parameters
    ----------
    robot : Robot
    shape : Shape
        Source of the section end poses (the rod model's shape).
    speed_rule : {"chord", "length"}

    Returns
    -------
    PHSpline
    """
    br = robot.section_breaks_m
    pos = np.asarray(shape.at(br))
    tan = np.asarray(shape.tangents(br))
    tan = tan / np.linalg.norm(tan, axis=1, keepdims=True)
    qs = []
    for k, lk in enumerate(robot.section_lengths_m):
        if speed_rule == "chord":
            sp = float(np.linalg.norm(pos[k + 1] - pos[k]))
        elif speed_rule == "length":
            sp = float(lk)
        else:
            raise SoftshapeError(f"speed_rule = {speed_rule!r}: expected 'chord' or 'length'")
        qs.append(PHQuintic.c1(pos[k], sp * tan[k], pos[k + 1], sp * tan[k + 1]))
    return PHSpline.from_quintics(qs)


def _method_block(label: str, L: float, **lists: list[float]) -> dict[str, Any]:
    out: dict[str, Any] = {"label": label}
    for name, vals in lists.items():
        out[name] = [float(v) for v in vals]
        if name.endswith("_m"):
            out[f"{name[:-2]}_stats"] = stats(vals, L)
        elif name.endswith("_s"):
            v = np.asarray(vals, dtype=float)
            out[f"{name[:-2]}_median_s"] = float(np.median(v)) if v.size else float("nan")
    return out
