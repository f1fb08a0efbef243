"""Optional interactive 3D view (plotly HTML) of the CBHA cases of the validation report.

plotly is the optional ``interactive`` extra (``pip install 'softshape[interactive]'``); it is
imported only when :func:`write_interactive` runs, and a missing plotly skips the file cleanly.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plotly_available", "write_interactive"]


def plotly_available() -> bool:
    """Whether plotly can be imported."""
    return importlib.util.find_spec("plotly") is not None


def _traces(go: Any, curves: list[tuple[str, np.ndarray, dict]], cps: np.ndarray | None) -> list:
    out = []
    for name, pts, line in curves:
        q = np.asarray(pts) * 1e3
        out.append(
            go.Scatter3d(x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="lines", name=name, line=line)
        )
    if cps is not None:
        c = np.asarray(cps).reshape(-1, 3) * 1e3
        out.append(
            go.Scatter3d(
                x=c[:, 0],
                y=c[:, 1],
                z=c[:, 2],
                mode="lines+markers",
                name="control points",
                line={"color": "gray", "dash": "dash", "width": 2},
                marker={"size": 3, "color": "gray"},
            )
        )
    return out


def _equal_axes(case: dict, keys: tuple[str, ...]) -> dict:
    """Scene axes of one equal scale on x, y and z, spanning the case's curves (mm).

    Plotly's ``aspectmode="data"`` collapses an axis along which the curves do not extend (a
    robot bending in a coordinate plane): the box turns flat and the curves vanish edge-on.
    """
    pts = [np.asarray(case[k], dtype=np.float64).reshape(-1, 3) for k in keys if k in case]
    pts = [p for p in pts if p.size] or [np.zeros((1, 3))]
    q = np.concatenate(pts) * 1e3
    lo, hi = q.min(axis=0), q.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.55 * max(float(np.max(hi - lo)), 1.0)
    out: dict = {"aspectmode": "cube"}
    for k, ax in enumerate("xyz"):
        out[f"{ax}axis"] = {"title": f"{ax} [mm]", "range": [mid[k] - half, mid[k] + half]}
    return out


def write_interactive(results: dict[str, Any], path: str | Path) -> tuple[Path | None, str]:
    """Write an HTML page with the CBHA free and payload cases as rotatable 3D plots (mm).

    Parameters
    ----------
    results : dict
        :func:`softshape.validation.experiments.run_all` output (uses the ``"figure"`` arrays
        of ``cbha_free`` and ``cbha_payload``).
    path : str or Path
        Output HTML file; plotly.js is written beside it (``plotly.min.js``), so the page
        opens without a network connection.

    Returns
    -------
    path : Path or None
        The file written, or ``None`` when skipped.
    note : str
        Why it was skipped, or ``"written"``.
    """
    if not plotly_available():
        return None, "plotly is not installed (pip install 'softshape[interactive]')"
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    free = (results.get("cbha_free") or {}).get("figure") or {}
    pay = (results.get("cbha_payload") or {}).get("figure") or {}
    if not free and not pay:
        return None, "no CBHA case in the results"
    fig = make_subplots(
        rows=1,
        cols=2,
        specs=[[{"type": "scene"}, {"type": "scene"}]],
        subplot_titles=("CBHA free case (Fig. 10)", "CBHA, 200 g at the tip (Fig. 11)"),
    )
    red = {"color": "red", "width": 8}
    blue = {"color": "royalblue", "width": 4}
    green = {"color": "green", "width": 4, "dash": "dash"}
    if free:
        for tr in _traces(
            go,
            [
                ("desired shape", free["target"], red),
                ("PH modeling", free["ph"], blue),
                ("PH-EB modeling", free["ph_eb"], green),
            ],
            free.get("control_points"),
        ):
            fig.add_trace(tr, row=1, col=1)
    if pay:
        for tr in _traces(
            go,
            [
                ("desired shape (200 g)", pay["target"], red),
                ("PH modeling (loads ignored)", pay["ph_loads_ignored"], blue),
                ("PH-EB modeling (load-aware)", pay["ph_eb_load_aware"], green),
            ],
            pay.get("control_points"),
        ):
            fig.add_trace(tr, row=1, col=2)
    fig.update_layout(
        scene=_equal_axes(free, ("target", "ph", "ph_eb", "control_points")),
        scene2=_equal_axes(
            pay, ("target", "ph_loads_ignored", "ph_eb_load_aware", "control_points")
        ),
        title="softshape validation: CBHA cases",
    )
    out = Path(path)
    fig.write_html(str(out), include_plotlyjs="directory")
    return out, "written"
