"""Figures of shapes: target, fitted PH curve with its control points, predicted shape.

matplotlib is imported here only (the ``plot`` extra), with the Agg backend; axes in mm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._mpl import pyplot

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
    out: str | Path | None = None,
    ax: Any = None,
) -> Any:
    """Plot named point lists (m) of a robot in mm: in its bending plane, or in 3D.

    Parameters
    ----------
    curves : list of (points (N, 3) [m], matplotlib style dict with a ``label``)
    control_points : ndarray, shape (n_sections, 6, 3), optional
        PH control points, drawn as a dashed control polygon with markers.
    """
    plt = pyplot()
    planar = robot.is_planar
    if ax is None:
        fig = plt.figure(figsize=(6.4, 5.2))
        ax = fig.add_subplot(111) if planar else fig.add_subplot(111, projection="3d")
    else:
        fig = ax.figure
    if planar:
        e1, e2, l1, l2 = plane_axes(robot)
        base = np.asarray(robot.base_position_m)

        def proj(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            q = (np.asarray(p) - base) * 1e3
            return q @ e1, q @ e2

        for pts, style in curves:
            ax.plot(*proj(pts), **style)
        if control_points is not None:
            cp = np.asarray(control_points).reshape(-1, 3)
            ax.plot(
                *proj(cp), ls="--", color="0.45", lw=0.8, marker="o", ms=4, label="control points"
            )
        ax.set_xlabel(l1)
        ax.set_ylabel(l2)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
    else:
        for pts, style in curves:
            q = np.asarray(pts) * 1e3
            ax.plot(q[:, 0], q[:, 1], q[:, 2], **style)
        if control_points is not None:
            cp = np.asarray(control_points).reshape(-1, 3) * 1e3
            ax.plot(
                cp[:, 0],
                cp[:, 1],
                cp[:, 2],
                ls="--",
                color="0.45",
                lw=0.8,
                marker="o",
                ms=4,
                label="control points",
            )
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]")
        allp = np.concatenate([np.asarray(p) for p, _ in curves]) * 1e3
        c = (allp.max(0) + allp.min(0)) / 2
        r = (allp.max(0) - allp.min(0)).max() / 2 * 1.1
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    if out is not None:
        fig.tight_layout()
        fig.savefig(out, dpi=130)
        plt.close(fig)
    return fig


def plot_inverse(robot: Any, result: Any, target_pts: np.ndarray, *, out: str | Path) -> Any:
    """The paper's Figs. 8-11: target, fitted PH curve with control points, predicted shape."""
    fit = result.target_fit
    L = robot.length_m
    curves = [
        (target_pts, {"color": "tab:red", "lw": 2.5, "alpha": 0.6, "label": "desired shape"}),
        (fit.points(200), {"color": "tab:blue", "lw": 1.2, "label": "PH-EB modeling (fit)"}),
        (
            result.shape.points(200),
            {
                "color": "k",
                "lw": 1.0,
                "ls": ":",
                "label": f"model shape (rod), SME {result.sme_m * 1e3:.2f} mm "
                f"({100 * result.sme_m / L:.2f} % L)",
            },
        ),
    ]
    kpa = ", ".join(f"{p / 1e3:.1f}" for p in result.pressures_pa)
    return plot_shapes(
        robot,
        curves,
        control_points=fit.control_points,
        title=f"{robot.name}, {result.method}: P = [{kpa}] kPa",
        out=out,
    )


# the grasp figure has its own module; this name stays importable from here
from .grasp import plot_grasp  # noqa: E402
