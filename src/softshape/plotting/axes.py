"""Axes helpers shared by every figure: equal-aspect 3D boxes around the data, plain mm tick
labels, base and tip markers, legends beside the axes and a short description of the loads.

No matplotlib import here: the functions work on axes made by the caller.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "describe_loads",
    "equal_aspect_3d",
    "legend_below",
    "mark_base_tip",
    "plain_tick_labels",
]


def equal_aspect_3d(
    ax: Any,
    arrays_mm: list[np.ndarray],
    *,
    margin: float = 0.06,
    min_fraction: float = 0.3,
    nbins: int = 4,
) -> np.ndarray:
    """Limits close around the data and a box drawn to scale (one mm is as long on every axis).

    Parameters
    ----------
    ax : matplotlib 3D axes
    arrays_mm : list of ndarray, each reshapeable to (-1, 3)
        The data drawn [mm]; non-finite rows are ignored.
    margin : float
        Free space on each side, a fraction of each axis' data range.
    min_fraction : float
        An axis spans at least this fraction of the widest one (so that a flat data set, e.g.
        a planar workspace seen in 3D, keeps a readable box).
    nbins : int
        About this many tick intervals on the widest axis, fewer on narrower ones (an axis
        drawn to scale has room for labels in proportion to its length), at least 2.

    Returns
    -------
    ndarray, shape (3, 2)
        The limits set [mm].
    """
    pts = np.concatenate([np.asarray(a, dtype=float).reshape(-1, 3) for a in arrays_mm])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        pts = np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = (hi - lo) / 2 * (1.0 + 2.0 * margin)
    widest = float(np.max(half))
    half = np.maximum(half, max(min_fraction * widest, 1e-3))
    c = (lo + hi) / 2
    lims = np.stack([c - half, c + half], axis=1)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_zlim(*lims[2])
    ax.set_box_aspect(tuple(2 * half))
    from matplotlib.ticker import MaxNLocator

    for axis, h in zip((ax.xaxis, ax.yaxis, ax.zaxis), half, strict=True):
        n = max(2, round(nbins * float(h) / float(np.max(half))))
        axis.set_major_locator(MaxNLocator(nbins=n))
    return lims


def plain_tick_labels(ax: Any) -> None:
    """Tick labels as plain numbers: no offset (``1e-14``) and no scientific notation."""
    from matplotlib.ticker import ScalarFormatter

    axes = [ax.xaxis, ax.yaxis] + ([ax.zaxis] if hasattr(ax, "zaxis") else [])
    for axis in axes:
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        axis.set_major_formatter(fmt)


def mark_base_tip(ax: Any, base: np.ndarray, tip: np.ndarray, *, tip_label: str = "tip") -> None:
    """A square at the base and a triangle at the tip (coordinates as drawn: 2 or 3 values)."""
    b, t = np.asarray(base, dtype=float), np.asarray(tip, dtype=float)
    ax.plot(*[[v] for v in b], ls="", marker="s", ms=7, color="k", label="base", zorder=5)
    ax.plot(*[[v] for v in t], ls="", marker="v", ms=8, color="k", label=tip_label, zorder=5)


def legend_below(ax: Any, *, ncol: int = 2, fontsize: float = 8, pad_pt: float = 4.0) -> Any:
    """The axes' legend under them, clear of the axes, their tick labels and axis labels.

    Placed from the drawn extent of the axes (3D axes draw their labels outside their own
    box), so call it again after anything that moves the axes (``tight_layout``).
    """
    fig = ax.figure
    old = ax.get_legend()
    if old is not None:
        old.remove()
    renderer = fig.canvas.get_renderer()
    drawn = ax.get_tightbbox(renderer)
    box = ax.get_window_extent(renderer)
    pad = pad_pt * fig.dpi / 72.0
    y = (min(drawn.y0, box.y0) - pad - box.y0) / max(box.height, 1.0)
    return ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, y),
        ncol=ncol,
        fontsize=fontsize,
        frameon=False,
    )


def describe_loads(robot: Any, loads: Any) -> str:
    """The loads in a few words, e.g. ``"gravity, m = 200 g at the tip"``.

    Parameters
    ----------
    robot : RobotDescription
        Its gravity tells a payload (a tip force along it) from other tip forces.
    loads : Loads or None
        ``None`` or unresolved gravity: the robot's default gravity.
    """
    g_robot = np.asarray(robot.gravity_m_s2, dtype=float)
    if loads is None:
        return "gravity" if np.any(g_robot) else "no loads"
    g = g_robot if loads.gravity is None else np.asarray(loads.gravity, dtype=float)
    parts = ["gravity" if np.any(g) else "no gravity"]
    f = np.asarray(loads.tip_force, dtype=float)
    gn = float(np.linalg.norm(g_robot))
    if np.any(f):
        mass = float(f @ g_robot) / gn**2 if gn > 0 else 0.0
        if mass > 0 and np.allclose(f, mass * g_robot, rtol=1e-9, atol=1e-12):
            parts.append(f"m = {mass * 1e3:.4g} g at the tip")
        else:
            parts.append(f"tip force ({', '.join(f'{v:.3g}' for v in f)}) N")
    if np.any(loads.tip_moment):
        parts.append(f"tip moment ({', '.join(f'{v:.3g}' for v in loads.tip_moment)}) N m")
    if loads.point_loads:
        parts.append(f"{len(loads.point_loads)} point load(s)")
    return ", ".join(parts)
