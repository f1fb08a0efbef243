"""The grasp figure (the paper's Fig. 8): object, envelope, desired and model shapes (mm).

matplotlib is imported only when a figure is drawn (the ``plot`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._status import GraspStatus
from ._mpl import pyplot

__all__ = ["finger_status_words", "plot_grasp"]

_FINGER_STYLE = {1: ("tab:red", "s"), -1: ("tab:purple", "D")}


def _inside(poly: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Even-odd test of points ``q`` (M, 2) against the closed polygon ``poly`` (N, 2)."""
    x, y = q[:, 0][:, None], q[:, 1][:, None]
    a = poly[None, :, :]
    b = np.roll(poly, -1, axis=0)[None, :, :]
    cond = (a[..., 1] > y) != (b[..., 1] > y)
    xc = a[..., 0] + (y - a[..., 1]) * (b[..., 0] - a[..., 0]) / np.where(
        b[..., 1] != a[..., 1], b[..., 1] - a[..., 1], 1.0
    )
    return (np.count_nonzero(cond & (x < xc), axis=1) % 2) == 1


def _penetration_m(plan: Any, f: Any) -> float:
    """How deep the finger's model shape enters the object [m] (0 if it stays outside)."""
    poly = np.asarray(plan.contour.points_m)
    p = np.asarray(f.predicted_m)[:, :2]
    ins = _inside(poly, p)
    if not ins.any():
        return 0.0
    d = np.min(np.linalg.norm(p[ins][:, None, :] - poly[None, :, :], axis=2), axis=1)
    return float(d.max())


def finger_status_words(plan: Any, f: Any) -> str:
    """A finger's outcome in a few words: ok, curvature beyond reach, cuts into the object..."""
    depth = _penetration_m(plan, f)
    words = []
    if f.success:
        words.append(f"ok, mean error {f.sme_m * 1e3:.2f} mm")
    elif f.status == GraspStatus.UNREACHABLE:
        words.append("curvature beyond reach")
    else:
        words.append(f"not within 1 % L (mean error {f.sme_m * 1e3:.1f} mm)")
    if depth > 1e-3:
        words.append(f"cuts into the object by {depth * 1e3:.1f} mm")
    if f.bridges:
        words.append(f"{len(f.bridges)} concave stretch(es) bridged")
    return "; ".join(words)


def _draw_contact(ax: Any, pressed: Any) -> list[str]:
    """The pressed fingers and their contact forces on the object as arrows; legend lines."""
    forces = [c.force_n for f in pressed.fingers for c in f.contacts]
    f_max = max((float(np.linalg.norm(v)) for v in forces), default=0.0)
    scale = 10.0 / f_max if f_max > 0 else 0.0  # the largest force drawn 10 mm long
    lines = []
    for i, f in enumerate(pressed.fingers):
        sh = f.shape_m * 1e3
        ax.plot(
            sh[:, 0],
            sh[:, 1],
            color="tab:green",
            lw=1.4,
            ls="-" if f.success else ":",
            label=f"finger {f.side:+d} pressed on the object (contact statics)"
            if f.success
            else f"finger {f.side:+d}: contact solve failed (last equilibrium reached)",
        )
        if f.contacts:
            pos = np.array([c.position_m[:2] for c in f.contacts]) * 1e3
            push = -np.array([c.force_n[:2] for c in f.contacts]) * scale  # on the object
            ax.quiver(
                pos[:, 0] - push[:, 0],
                pos[:, 1] - push[:, 1],
                push[:, 0],
                push[:, 1],
                angles="xy",
                scale_units="xy",
                scale=1.0,
                color="tab:purple",
                width=0.006,
                label=f"contact forces on the object (largest {f_max:.3g} N)" if i == 0 else None,
            )
        kpa = " / ".join(f"{x / 1e3:.1f}" for x in f.pressures_pa)
        lines.append(
            f"finger {f.side:+d} pressed at {kpa} kPa: grip {f.grip_force_n:.3g} N, "
            f"{len(f.contacts)} contacts"
        )
    if pressed.hold is not None:
        lines.append(pressed.hold.message)
    return lines


def plot_grasp(plan: Any, *, out: str | Path | None = None, ax: Any = None) -> Any:
    """Object contour, its convex envelope, desired shapes, PH control points, model shapes.

    Each finger's base, id and status (in words) are in the legend; the pressures (and, for a
    plan with contact, the grip forces and the hold check) are listed in a box beside the axes,
    so that no label covers the shapes. With contact the pressed fingers are drawn with their
    contact forces on the object as arrows (the largest 10 mm long).
    """
    plt = pyplot()
    if ax is None:
        fig, ax = plt.subplots(figsize=(9.0, 5.8))
    else:
        fig = ax.figure
    c = np.asarray(plan.contour.points_m) * 1e3
    c = np.vstack([c, c[:1]])
    ax.fill(c[:, 0], c[:, 1], color="0.9", zorder=0)
    ax.plot(c[:, 0], c[:, 1], color="0.3", lw=1.0, label=f"object contour ({plan.object_name})")
    env = getattr(plan, "envelope", None)
    if env is not None and any(f.bridges for f in plan.fingers):
        e = np.asarray(env.points_m) * 1e3
        e = np.vstack([e, e[:1]])
        ax.plot(e[:, 0], e[:, 1], color="0.5", lw=0.8, ls="--", label="convex envelope")
    lines = []
    for i, f in enumerate(plan.fingers):
        first = i == 0
        colour, marker = _FINGER_STYLE.get(f.side, ("tab:red", "s"))
        d = f.desired_m * 1e3
        p = f.predicted_m * 1e3
        cp = f.control_points_m.reshape(-1, 3) * 1e3
        ax.plot(
            d[:, 0],
            d[:, 1],
            color="tab:red",
            lw=3,
            alpha=0.45,
            label="desired shape" if first else None,
        )
        ax.plot(
            cp[:, 0],
            cp[:, 1],
            ls="--",
            color="tab:blue",
            lw=0.8,
            marker="o",
            ms=3.5,
            label="PH control points" if first else None,
        )
        ax.plot(
            p[:, 0],
            p[:, 1],
            color="k",
            lw=1.2,
            label="model shape (PH-EB pressures)" if first else None,
        )
        ax.plot(
            *f.base_position_m[:2] * 1e3,
            marker=marker,
            color=colour,
            ms=8,
            ls="none",
            label=f"finger {f.side:+d} base: {finger_status_words(plan, f)}",
        )
        kpa = " / ".join(f"{x / 1e3:.1f}" for x in f.pressures_pa)
        lines.append(f"finger {f.side:+d}: P = {kpa} kPa")
    pressed = getattr(plan, "contact", None)
    if pressed is not None:
        lines += _draw_contact(ax, pressed)
    ax.text(  # beside the axes: a box in a corner would cover a finger
        1.02,
        1.0,
        "\n".join(lines),
        transform=ax.transAxes,
        fontsize=7,
        va="top",
        ha="left",
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9},
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, ncol=1, frameon=False)
    ax.set_title(f"{plan.robot_name} grasping the {plan.object_name}", fontsize=10)
    if out is not None:
        fig.tight_layout()
        fig.savefig(out, dpi=130, bbox_inches="tight")
        plt.close(fig)
    return fig
