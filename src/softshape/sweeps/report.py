"""Sweep report: a PNG with the workspace and the model-error maps of a sweep file.

Panels:

1. **Workspace**: the tip positions of the reference model (``rod`` when it was run, else the
   first model) of the successful samples, coloured by the model-vs-rod error of the reported
   model (mm) or, without error columns, by the payload or the total pressure. Planar robots are
   drawn in their bending plane, others in 3D.
2. **Error vs pressure** (when the sweep has error columns), per payload (at most
   :data:`MAX_PAYLOAD_PANELS`): a colour map over the two pressures of a 2-D grid, a curve over
   the pressure of a 1-D grid, or, for random designs and larger grids, the error against the
   total pressure.

matplotlib is imported when a report is drawn (the ``plot`` extra), with the Agg canvas and no
pyplot state.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError
from ..plotting.axes import equal_aspect_3d, plain_tick_labels
from . import _require
from .store import SweepData, read_sweep

__all__ = ["MAX_PAYLOAD_PANELS", "SweepReport", "grid_indices", "sweep_report"]

#: At most this many payloads get an error-vs-pressure panel (spread over the list).
MAX_PAYLOAD_PANELS = 4

_ERROR_KINDS = ("mean_err_m", "max_err_m", "tip_err_m")


@dataclass(frozen=True)
class SweepReport:
    """What :func:`sweep_report` drew.

    Attributes
    ----------
    path : Path
        The PNG written.
    n_samples : int
        Samples in the sweep file.
    model : str or None
        Model whose error colours the plots (``None`` without error columns).
    error : str
        Error kind (``mean_err_m``, ``max_err_m`` or ``tip_err_m``).
    n_success : dict of str to int
        Successful samples per model.
    error_mean_m, error_max_m : dict of str to float
        Mean and max of the error over the samples where both models succeeded [m].
    panels : tuple of str
        Titles of the panels drawn.
    """

    path: Path
    n_samples: int
    model: str | None
    error: str
    n_success: dict[str, int] = field(default_factory=dict)
    error_mean_m: dict[str, float] = field(default_factory=dict)
    error_max_m: dict[str, float] = field(default_factory=dict)
    panels: tuple[str, ...] = ()


def grid_indices(data: SweepData) -> tuple[np.ndarray, np.ndarray]:
    """Grid position of every row of a grid sweep.

    Returns
    -------
    axes_index : ndarray, shape (N, n_axes)
        Index along each grid axis.
    payload_index : ndarray, shape (N,)
        Index in the payload list.
    """
    spec = data.spec
    if spec.design != "grid":
        raise SoftshapeError(f"{data.path}: a {spec.design} design has no grid")
    idx = data.sample_index
    npay = len(spec.payloads_kg)
    j = idx // npay
    sub = np.stack(np.unravel_index(j, spec.grid_shape), axis=-1)
    return sub, idx % npay


def _payload_panels(n: int) -> list[int]:
    if n <= MAX_PAYLOAD_PANELS:
        return list(range(n))
    return sorted({round(x) for x in np.linspace(0, n - 1, MAX_PAYLOAD_PANELS)})


def _plane_axes(robot, tips: np.ndarray) -> tuple[int, int] | None:
    """Two world axes to draw a planar robot's workspace in, or ``None`` for 3D."""
    normal = robot.bending_plane_normal
    if normal is None:
        return None
    drop = int(np.argmax(np.abs(normal)))
    ax = [i for i in range(3) if i != drop]
    return ax[0], ax[1]


def sweep_report(
    path: str | os.PathLike,
    *,
    out_png: str | os.PathLike | None = None,
    model: str | None = None,
    error: str = "mean_err_m",
    dpi: int = 120,
) -> SweepReport:
    """Draw the workspace and error-vs-pressure maps of a sweep file.

    Parameters
    ----------
    path : str or path
        A sweep file written by :func:`~softshape.sweeps.run_sweep`.
    out_png : str or path, optional
        Output image; default ``path`` with the suffix ``.png``.
    model : str, optional
        Model whose error vs the rod is shown (default: the first model other than ``rod``).
    error : {"mean_err_m", "max_err_m", "tip_err_m"}
        Which error.
    dpi : int
        Resolution of the PNG.

    Returns
    -------
    SweepReport
    """
    if error not in _ERROR_KINDS:
        raise SoftshapeError(f"error = {error!r}: expected one of {', '.join(_ERROR_KINDS)}")
    data = read_sweep(path)
    spec = data.spec
    out = Path(out_png) if out_png is not None else Path(path).with_suffix(".png")
    err_models = data.error_models
    if model is not None and model not in err_models:
        raise SoftshapeError(
            f"model = {model!r}: no error columns for it in {data.path} (models with errors: "
            f"{', '.join(err_models) or 'none; run rod and another model'})"
        )
    model = model if model is not None else (err_models[0] if err_models else None)
    n_success = {m: int(data.success(m).sum()) for m in spec.models}
    err_mean, err_max = {}, {}
    for m in err_models:
        e = data.error(m, error)
        e = e[np.isfinite(e)]
        err_mean[m] = float(e.mean()) if e.size else float("nan")
        err_max[m] = float(e.max()) if e.size else float("nan")

    _require("matplotlib")
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ref = "rod" if "rod" in spec.models else spec.models[0]
    ok = data.success(ref)
    if model is not None:
        ok = ok & data.success(model)
    tips_mm = data.tip_position(ref)[ok] * 1e3
    if model is not None:
        colour = data.error(model, error)[ok] * 1e3
        clabel = f"{model} vs rod {error[:-2].replace('_', ' ')} [mm]"
    elif len(spec.payloads_kg) > 1:
        colour = data.payload_kg[ok]
        clabel = "payload [kg]"
    else:
        colour = data.pressures_pa[ok].sum(axis=-1) / 1e3
        clabel = "total pressure [kPa]"

    # which error panels
    err_panels: list[tuple[str, int]] = []  # (kind, payload index)
    varied: list[int] = []
    if model is not None:
        pay = _payload_panels(len(spec.payloads_kg))
        if spec.design == "grid":
            varied = [i for i, n in enumerate(spec.grid_shape) if n > 1]
        kind = "map" if len(varied) == 2 else ("line" if len(varied) == 1 else "scatter")
        err_panels = [(kind, k) for k in pay]

    n_panels = 1 + len(err_panels)
    ncols = min(n_panels, 3)
    nrows = -(-n_panels // ncols)
    fig = Figure(figsize=(5.2 * ncols, 4.4 * nrows), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    titles = []
    robot = spec.robot()
    plane = _plane_axes(robot, tips_mm)
    names = "xyz"
    title = f"{spec.robot_name}: workspace ({ref} tips, {int(ok.sum())} samples)"
    if plane is not None:
        ax = fig.add_subplot(nrows, ncols, 1)
        sc = ax.scatter(tips_mm[:, plane[0]], tips_mm[:, plane[1]], c=colour, s=8, cmap="viridis")
        ax.set_xlabel(f"{names[plane[0]]} [mm]")
        ax.set_ylabel(f"{names[plane[1]]} [mm]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax = fig.add_subplot(nrows, ncols, 1, projection="3d")
        sc = ax.scatter(tips_mm[:, 0], tips_mm[:, 1], tips_mm[:, 2], c=colour, s=6, cmap="viridis")
        base_mm = np.asarray(robot.base_position_m, dtype=float)[None] * 1e3
        equal_aspect_3d(ax, [tips_mm, base_mm])
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]", labelpad=8)
    plain_tick_labels(ax)
    ax.set_title(title, fontsize=9)
    titles.append(title)
    if colour.size:
        # 3D axes draw their z label beyond their box: the colour bar keeps clear of it
        fig.colorbar(sc, ax=ax, label=clabel, shrink=0.85, pad=0.12 if plane is None else 0.05)

    if err_panels:
        assert model is not None
        e_mm = data.error(model, error) * 1e3
        P_kpa = data.pressures_pa / 1e3
        if spec.design == "grid":
            sub, pidx = grid_indices(data)
        else:
            pidx = data.sample_index % len(spec.payloads_kg)
        for n, (kind, k) in enumerate(err_panels):
            ax = fig.add_subplot(nrows, ncols, n + 2)
            sel = pidx == k
            what = f"{model} vs rod {error[:-2].replace('_', ' ')}"
            title = f"{what}, payload {spec.payloads_kg[k]:g} kg"
            if kind == "map":
                a0, a1 = varied
                v0 = np.asarray(spec.axes[a0].values_pa) / 1e3
                v1 = np.asarray(spec.axes[a1].values_pa) / 1e3
                grid = np.full((len(v1), len(v0)), np.nan)
                grid[sub[sel, a1], sub[sel, a0]] = e_mm[sel]
                mesh = ax.pcolormesh(v0, v1, grid, shading="nearest", cmap="magma")
                fig.colorbar(mesh, ax=ax, label="error [mm]", shrink=0.85)
                ax.set_xlabel(f"{spec.chamber_names[spec.axes[a0].chamber]} [kPa]")
                ax.set_ylabel(f"{spec.chamber_names[spec.axes[a1].chamber]} [kPa]")
            elif kind == "line":
                (a0,) = varied
                ch = spec.axes[a0].chamber
                order = np.argsort(P_kpa[sel, ch], kind="stable")
                ax.plot(P_kpa[sel, ch][order], e_mm[sel][order], ".-")
                ax.set_xlabel(f"{spec.chamber_names[ch]} [kPa]")
                ax.set_ylabel("error [mm]")
            else:
                ax.scatter(P_kpa[sel].sum(axis=-1), e_mm[sel], s=6)
                ax.set_xlabel("total pressure [kPa]")
                ax.set_ylabel("error [mm]")
            ax.set_title(title, fontsize=9)
            titles.append(title)
    fig.suptitle(f"softshape sweep {Path(path).name}: {spec.describe()}", fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")  # 3D axis labels reach beyond the layout
    return SweepReport(
        path=out,
        n_samples=data.n_samples,
        model=model,
        error=error,
        n_success=n_success,
        error_mean_m=err_mean,
        error_max_m=err_max,
        panels=tuple(titles),
    )
