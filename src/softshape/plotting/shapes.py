"""Figures of shapes: target, fitted PH curve with its control points, predicted shape.

matplotlib is imported here only (the ``plot`` extra), with the Agg backend; axes in mm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._mpl import pyplot
from .axes import describe_loads, equal_aspect_3d, legend_below, mark_base_tip, plain_tick_labels

__all__ = ["plane_axes", "plot_grasp", "plot_inverse", "plot_shapes", "pyplot"]


def plane_axes(robot: Any) -> tuple[np.ndarray, np.ndarray, str, str]:
    """Two in-plane world axes of a planar robot's bending plane, with labels.

    The first is the base tangent, the second the in-plane perpendicular; when both are world
    axes their names are used (``x [mm]``).
    """
    t = np.asarray(robot.base_tangent, dtype=float)
    nrm = robot.bending_plane_normal
    if nrm is None:
        nrm = np.array([0.0, 0.0, 1.0])
    b = np.cross(nrm, t)
    names = "xyz"

    def label(v: np.ndarray) -> str:
        i = int(np.argmax(np.abs(v)))
        if abs(abs(v[i]) - 1) < 1e-9:
            return f"{'-' if v[i] < 0 else ''}{names[i]} [mm]"
        return "[mm]"

    # prefer positive world axes for readability
    for v in (t, b):
        i = int(np.argmax(np.abs(v)))
        if v[i] < 0:
            v *= -1
    return t, b, label(t), label(b)


def plot_shapes(
    robot: Any,
    curves: list[tuple[np.ndarray, dict]],
    *,
    control_points: np.ndarray | None = None,
    title: str = "",
    tip_label: str = "tip",
    out: str | Path | None = None,
    ax: Any = None,
) -> Any:
    """Plot named point lists (m) of a robot in mm: in its bending plane, or in 3D.

    Axes are drawn to scale (3D: limits close around the data, an equal-aspect box), the base
    and the tip (end of the first curve) are marked, and the legend sits under the axes.

    Parameters
    ----------
    curves : list of (points (N, 3) [m], matplotlib style dict with a ``label``)
    control_points : ndarray, shape (n_sections, 6, 3), optional
        PH control points, drawn as a dashed control polygon with markers.
    tip_label : str
        Legend entry of the tip marker (e.g. ``"tip, m = 200 g"``).
    out : str or Path, optional
        Write a PNG there and close the figure.
    ax : matplotlib axes, optional
        Draw into these (3D axes for a spatial robot); default a new figure.

    Returns
    -------
    matplotlib Figure
    """
    plt = pyplot()
    planar = robot.is_planar
    if ax is None:
        fig = plt.figure(figsize=(6.4, 6.0))
        ax = fig.add_subplot(111) if planar else fig.add_subplot(111, projection="3d")
    else:
        fig = ax.figure
    base = np.asarray(robot.base_position_m, dtype=float)
    tip = np.asarray(curves[0][0], dtype=float)[-1] if curves else base
    cp = None if control_points is None else np.asarray(control_points).reshape(-1, 3)
    cp_style = {"ls": "--", "color": "0.45", "lw": 0.8, "marker": "o", "ms": 4}
    if planar:
        e1, e2, l1, l2 = plane_axes(robot)

        def proj(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            q = (np.asarray(p) - base) * 1e3
            return q @ e1, q @ e2

        for pts, style in curves:
            ax.plot(*proj(pts), **style)
        if cp is not None:
            ax.plot(*proj(cp), label="control points", **cp_style)
        ends = [np.ravel(proj(p[None])) for p in (base, tip)]
        mark_base_tip(ax, ends[0], ends[1], tip_label=tip_label)
        ax.set_xlabel(l1)
        ax.set_ylabel(l2)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
    else:
        drawn = []
        for pts, style in curves:
            q = np.asarray(pts) * 1e3
            ax.plot(q[:, 0], q[:, 1], q[:, 2], **style)
            drawn.append(q)
        if cp is not None:
            q = cp * 1e3
            ax.plot(q[:, 0], q[:, 1], q[:, 2], label="control points", **cp_style)
            drawn.append(q)
        mark_base_tip(ax, base * 1e3, tip * 1e3, tip_label=tip_label)
        equal_aspect_3d(ax, [*drawn, base[None] * 1e3])
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]", labelpad=10)
    plain_tick_labels(ax)
    legend_below(ax)
    if title:
        ax.set_title(title, fontsize=10)
    if out is not None:
        _save(plt, fig, out)
    return fig


def _save(plt: Any, fig: Any, out: str | Path) -> None:
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


def _error_panel(ax: Any, robot: Any, result: Any, target_pts: np.ndarray) -> None:
    """Distance to the target along the length [mm], for the PH fit and the rod shape."""
    pts = np.asarray(target_pts, dtype=float)
    s = np.linspace(0.0, robot.length_m, pts.shape[0])
    fit = np.linalg.norm(result.target_fit.position_at(s) - pts, axis=1)
    lines = [(fit, {"color": "tab:blue", "lw": 1.2, "label": "PH-EB modeling (fit)"})]
    if result.shape is not None:
        rod = np.linalg.norm(result.shape.at(s) - pts, axis=1)
        lines.append((rod, {"color": "k", "lw": 1.0, "ls": ":", "label": "model shape (rod)"}))
    for d, style in lines:
        mean = float(np.mean(d)) * 1e3
        style = {**style, "label": f"{style['label']}: mean {mean:.3g} mm"}
        # s = 0 left out: the base is clamped, its distance 0 by construction
        ax.semilogy(s[1:] * 1e3, np.maximum(d[1:] * 1e3, 1e-9), **style)
    ax.set_xlabel("arc length s [mm]")
    ax.set_ylabel("distance to the desired shape [mm]")
    ax.set_title("error along the length", fontsize=10)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(loc="lower right", fontsize=8)


def plot_inverse(
    robot: Any,
    result: Any,
    target_pts: np.ndarray,
    *,
    loads: Any = None,
    out: str | Path | None = None,
) -> Any:
    """The paper's Figs. 8-11: target, fitted PH curve with control points, predicted shape,
    and the error along the length.

    Parameters
    ----------
    robot : Robot
    result : InverseResult
    target_pts : ndarray, shape (N, 3)
        The target, points uniform in arc length over the robot's length [m]
        (:func:`softshape.models.inverse.target_points`).
    loads : Loads, optional
        The loads of the inverse (named in the title); default the robot's gravity.
    out : str or Path, optional
        Write a PNG there and close the figure.

    Returns
    -------
    matplotlib Figure
        Two axes: the shapes (left; 3D for a spatial robot), the distance to the target
        against arc length (right, mm).
    """
    plt = pyplot()
    fig = plt.figure(figsize=(12.0, 5.8))
    grid = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.0 if robot.is_planar else 1.3))
    if robot.is_planar:
        ax = fig.add_subplot(grid[0])
    else:
        ax = fig.add_subplot(grid[0], projection="3d")
    fit = result.target_fit
    L = robot.length_m
    curves = [
        (target_pts, {"color": "tab:red", "lw": 2.5, "alpha": 0.6, "label": "desired shape"}),
        (fit.points(200), {"color": "tab:blue", "lw": 1.2, "label": "PH-EB modeling (fit)"}),
    ]
    if result.shape is not None:
        curves.append(
            (
                result.shape.points(200),
                {
                    "color": "k",
                    "lw": 1.0,
                    "ls": ":",
                    "label": f"model shape (rod), SME {result.sme_m * 1e3:.3g} mm "
                    f"({100 * result.sme_m / L:.3g} % L)",
                },
            )
        )
    what = describe_loads(robot, loads)
    payload = [p for p in what.split(", ") if p.endswith(" at the tip")]
    plot_shapes(
        robot,
        curves,
        control_points=fit.control_points,
        tip_label=", ".join(["tip", *(p[: -len(" at the tip")] for p in payload)]),
        ax=ax,
    )
    _error_panel(fig.add_subplot(grid[1]), robot, result, target_pts)
    kpa = ", ".join(f"{p / 1e3:.1f}" for p in result.pressures_pa)
    fig.suptitle(f"{robot.name}, {result.method} inverse: P = [{kpa}] kPa; {what}", fontsize=11)
    fig.tight_layout()
    legend_below(ax)
    if out is not None:
        _save(plt, fig, out)
    return fig


# the grasp figure has its own module; this name stays importable from here
from .grasp import plot_grasp  # noqa: E402
