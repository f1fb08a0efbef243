"""Calibration report: measured shapes against the model before and after, residuals.

matplotlib (the ``plot`` extra) is imported on first use only, and only its object-oriented
API with the Agg canvas (no pyplot, the global backend is left alone).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import SoftshapeError, as_int, optional_import
from ..curves import fit_ph
from ..mechanics.rod import solve_statics
from ..robots.robot import Robot
from .experiments import Experiment
from .result import CalibrationResult

__all__ = ["model_shapes", "plot_calibration", "reconstruct_shapes"]


def reconstruct_shapes(
    robot: Robot, experiments: Sequence[Experiment]
) -> list[tuple[Any | None, str]]:
    """Reconstruct each measured shape from its visible markers with :func:`softshape.fit_ph`.

    The PH spline has the robot's section lengths and is clamped at the robot's base pose
    (planar for a planar robot). This is for looking at the data: the calibration itself fits
    the rod model to the markers directly.

    Parameters
    ----------
    robot : Robot
    experiments : sequence of Experiment

    Returns
    -------
    list of (FitResult or None, str)
        Per experiment: the fit (``None`` if it could not be made) and a message.
    """
    out: list[tuple[Any | None, str]] = []
    for e in experiments:
        vis = e.visible
        order = np.argsort(e.marker_s_m[vis], kind="stable")
        pts = e.marker_positions_m[vis][order]
        s = e.marker_s_m[vis][order]
        if pts.shape[0] < 2:
            out.append((None, f"{e.describe()}: fewer than 2 visible markers"))
            continue
        kw: dict[str, Any] = {
            "base_position": np.asarray(robot.base_position_m),
            "base_tangent": np.asarray(robot.base_tangent),
            "planar": True if robot.is_planar else None,
        }
        extra: dict[str, Any] = {"arc_lengths": s}
        if robot.bending_plane_normal is not None:
            extra["normal"] = np.asarray(robot.bending_plane_normal)
        lengths = np.asarray(robot.section_lengths_m)
        try:
            fit = fit_ph(pts, lengths, **kw, **extra)
        except (SoftshapeError, ValueError, ArithmeticError) as exc:
            out.append((None, f"{e.describe()}: fit_ph failed: {exc}"))
            continue
        out.append((fit, str(getattr(fit, "message", ""))))
    return out


def model_shapes(
    robot: Robot, experiments: Sequence[Experiment], *, n: int = 60, tol_m: float = 1e-8
) -> np.ndarray:
    """Rod-model centrelines of the experiments, ``(n_exp, n, 3)`` [m] (NaN if not converged)."""
    spec = robot.rod_spec()
    out = np.full((len(experiments), n, 3), np.nan)
    prev = None
    for i, e in enumerate(experiments):
        sol = solve_statics(
            spec, e.pressures_pa, robot.loads(payload_kg=e.payload_kg), tol_m=tol_m, initial=prev
        )
        if sol.success:
            out[i] = sol.points(n)
            prev = sol
    return out


def _plane_axes(robot: Robot) -> np.ndarray:
    """Two drawing axes (2, 3) spanning the bending plane of a planar robot.

    World axes when the plane normal is one (e.g. the xy-plane of the fingers), else the base
    tangent and its in-plane perpendicular.
    """
    normal = np.asarray(robot.bending_plane_normal, dtype=float)
    i = int(np.argmax(np.abs(normal)))
    if abs(normal[i]) > 1 - 1e-9:
        e = np.eye(3)
        return np.stack([e[(i + 1) % 3], e[(i + 2) % 3]])
    e1 = np.asarray(robot.base_tangent, dtype=float)
    e2 = np.cross(normal, e1)
    return np.stack([e1, e2 / np.linalg.norm(e2)])


def plot_calibration(
    result: CalibrationResult,
    path: str | Path | None = None,
    *,
    max_shapes: int = 12,
    reconstruct: bool = True,
    dpi: int = 120,
):
    """Figure of a calibration: shapes before/after and the residual of every experiment.

    Left: measured markers (dots), the rod model with the initial robot (dashed) and with the
    calibrated robot (solid), and the :func:`softshape.fit_ph` reconstruction of the markers
    (dotted, when available), for up to ``max_shapes`` experiments, in the bending plane of a
    planar robot or in 3D. Right: mean marker distance of every experiment before and after
    the fit (held-out experiments hatched), with the noise floor ``noise_m sqrt(8/pi)``.

    Parameters
    ----------
    result : CalibrationResult
    path : str or Path, optional
        Save the figure there (format from the extension: ``.png``, ``.pdf``, ``.svg``).
    max_shapes : int, optional
        Number of experiments drawn on the left (held-out ones first). Default 12.
    reconstruct : bool, optional
        Draw the ``fit_ph`` reconstructions. Default True.
    dpi : int, optional
        Resolution of a saved raster image.

    Returns
    -------
    matplotlib.figure.Figure
    """
    mpl = optional_import("matplotlib", extra="plot", purpose="plot_calibration")
    backend_agg = optional_import("matplotlib.backends.backend_agg", extra="plot")
    figure = optional_import("matplotlib.figure", extra="plot")
    max_shapes = as_int(max_shapes, "max_shapes", minimum=1)

    exps = list(result.experiments)
    hold = np.asarray(result.holdout_mask, dtype=bool)
    order = list(np.flatnonzero(hold)) + list(np.flatnonzero(~hold))
    shown = order[:max_shapes]
    sel = [exps[i] for i in shown]
    before = model_shapes(result.initial_robot, sel)
    after = model_shapes(result.robot, sel)
    recon = reconstruct_shapes(result.robot, sel) if reconstruct else [(None, "")] * len(sel)
    robot = result.robot
    planar = robot.is_planar

    fig = figure.Figure(figsize=(12.5, 5.6), layout="constrained")
    backend_agg.FigureCanvasAgg(fig)
    if planar:
        ax = fig.add_subplot(1, 2, 1)
    else:
        ax = fig.add_subplot(1, 2, 1, projection="3d")
    axr = fig.add_subplot(1, 2, 2)
    colors = mpl.colormaps["tab10" if len(sel) <= 10 else "tab20"]
    axes2 = _plane_axes(robot) if planar else None

    def proj(p: np.ndarray) -> tuple[np.ndarray, ...]:
        p = np.asarray(p, dtype=float) * 1e3
        if axes2 is not None:
            return tuple((p @ axes2.T).T)
        return (p[..., 0], p[..., 1], p[..., 2])

    for k, (e, pb, pa, (fit, _)) in enumerate(zip(sel, before, after, recon, strict=True)):
        col = colors(k % colors.N)
        tag = f"{e.id}{' (held out)' if hold[shown[k]] else ''}"
        ax.plot(*proj(pb), ls="--", lw=1.0, color=col, alpha=0.6)
        ax.plot(*proj(pa), ls="-", lw=1.6, color=col, label=tag)
        if fit is not None:
            try:
                pts = fit.curve.points(80)
                ax.plot(*proj(pts), ls=":", lw=1.2, color=col)
            except (AttributeError, ValueError, SoftshapeError):
                pass
        m = e.marker_positions_m[e.visible]
        if m.size:
            ax.scatter(*proj(m), s=14, color=col, edgecolors="k", linewidths=0.4, zorder=3)
    base = proj(np.asarray(robot.base_position_m)[None, :])
    if planar:
        ax.plot(*base, marker="s", color="k", ms=6)
        ax.set_aspect("equal", adjustable="datalim")
        names = {0: "x", 1: "y", 2: "z"}
        labels = []
        for a in axes2:
            j = int(np.argmax(np.abs(a)))
            labels.append(f"{names[j]} [mm]" if abs(a[j]) > 1 - 1e-9 else "in plane [mm]")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
    else:
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]")  # type: ignore[attr-defined]
        pts = (
            np.concatenate(
                [after.reshape(-1, 3), before.reshape(-1, 3)] + [e.marker_positions_m for e in sel]
            )
            * 1e3
        )
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if pts.size:  # equal scales on the three axes
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            mid, half = 0.5 * (lo + hi), 0.5 * max(float(np.max(hi - lo)), 1e-9)
            ax.set_xlim(mid[0] - half, mid[0] + half)
            ax.set_ylim(mid[1] - half, mid[1] + half)
            ax.set_zlim(mid[2] - half, mid[2] + half)  # type: ignore[attr-defined]
            ax.set_box_aspect((1, 1, 1))  # type: ignore[arg-type]
    ax.set_title(
        "markers (dots), model before (dashed) and after (solid)"
        + (", fit_ph (dotted)" if reconstruct else ""),
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="best", ncol=2 if len(sel) > 6 else 1)

    # residuals per experiment
    n = len(exps)
    x = np.arange(n)
    r0 = np.asarray(result.initial_per_experiment_residual_m) * 1e3
    r1 = np.asarray(result.per_experiment_residual_m) * 1e3
    w = 0.4
    axr.bar(x - w / 2, r0, w, color="0.7", label="initial robot")
    bars = axr.bar(x + w / 2, r1, w, color="tab:blue", label="calibrated robot")
    for i in np.flatnonzero(hold):
        bars[i].set_hatch("//")
        bars[i].set_edgecolor("k")
    floor = result.noise_m * math.sqrt(8.0 / math.pi) * 1e3
    axr.axhline(
        floor,
        color="tab:red",
        lw=1.0,
        ls="--",
        label=f"noise floor {floor:.3g} mm (sigma {result.noise_m * 1e3:.3g} mm/axis)",
    )
    axr.set_yscale("log")
    axr.set_xticks(
        x,
        [f"{eid}{'*' if h else ''}" for eid, h in zip(result.experiment_ids, hold, strict=True)],
        rotation=90,
        fontsize=7,
    )
    axr.set_ylabel("mean marker distance [mm]")
    title = f"train SME {result.initial_train_sme_m * 1e3:.3g} -> {result.train_sme_m * 1e3:.3g} mm"
    if np.any(hold):
        title += (
            f"; held out (*, hatched) {result.initial_holdout_sme_m * 1e3:.3g} -> "
            f"{result.holdout_sme_m * 1e3:.3g} mm"
        )
    axr.set_title(title, fontsize=9)
    axr.legend(fontsize=7)
    fig.suptitle(
        f"calibration of {robot.name}: "
        + ", ".join(
            f"{nm} x{sc:.3g}{'' if ok else ' (not identifiable)'}"
            for nm, sc, ok in zip(result.params, result.scales, result.identifiable, strict=True)
        ),
        fontsize=10,
    )
    if path is not None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(p, dpi=dpi)
    return fig
