"""Figures checked for what they must show (matplotlib Agg, artists inspected, no image diff).

- the inverse figure: an error panel (distance to the target against arc length, mm) with one
  line per model drawn;
- the CBHA 3D figure: equal-aspect limits close around the data, base and tip marked, the
  payload in the title, the legend clear of the axes;
- the sweep report's 3D workspace: no offset text on its axes, the colour bar's label clear of
  the 3D axes.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

mpl = pytest.importorskip("matplotlib")
mpl.use("Agg")

import softshape  # noqa: E402
from softshape.mechanics import Loads  # noqa: E402
from softshape.models.inverse import target_points  # noqa: E402
from softshape.plotting.axes import describe_loads, equal_aspect_3d  # noqa: E402
from softshape.plotting.shapes import plot_inverse, pyplot  # noqa: E402


@pytest.fixture(autouse=True)
def _quiet_and_closed():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.curves.CurveWarning)
        yield
    pyplot().close("all")


def _inverse_figure(robot, pressures_kpa, loads):
    target = robot.forward(np.asarray(pressures_kpa) * 1e3, loads=loads).points(400)
    res = robot.inverse(target, loads=loads)
    pts, _, _ = target_points(robot, target)
    return plot_inverse(robot, res, pts, loads=loads), res, pts


def _is_3d(ax):
    return hasattr(ax, "zaxis")


def _extent_without_legend(ax, renderer):
    leg = ax.get_legend()
    extra = [a for a in ax.get_default_bbox_extra_artists() if a is not leg]
    return ax.get_tightbbox(renderer, bbox_extra_artists=extra)


def test_inverse_figure_has_an_error_panel_in_mm(fea2):
    fig, res, pts = _inverse_figure(fea2, [20.0, 45.0], None)
    shapes, errors = fig.axes
    assert "arc length" in errors.get_xlabel() and "[mm]" in errors.get_xlabel()
    assert "[mm]" in errors.get_ylabel() and "distance" in errors.get_ylabel()
    lines = errors.get_lines()
    assert len(lines) == 2  # the PH fit and the rod shape
    s_mm = np.linspace(0.0, fea2.length_m, 400)[1:] * 1e3
    rod = lines[1]
    np.testing.assert_allclose(rod.get_xdata(), s_mm)
    # the rod line is the distance of the predicted shape to the target, in mm
    np.testing.assert_allclose(
        rod.get_ydata(), np.maximum(res.errors_m[1:] * 1e3, 1e-9), rtol=1e-9, atol=1e-12
    )
    fit = np.linalg.norm(res.target_fit.position_at(s_mm / 1e3) - pts[1:], axis=1) * 1e3
    np.testing.assert_allclose(lines[0].get_ydata(), np.maximum(fit, 1e-9), rtol=1e-9)
    # the planar shapes: markers at the base and the tip
    labels = [ln.get_label() for ln in shapes.get_lines()]
    assert "base" in labels and "tip" in labels


def test_cbha_3d_figure_to_scale_marked_titled_legend_clear(cbha):
    pay = cbha.loads(scenario="payload-200g")
    fig, _, pts = _inverse_figure(cbha, [30.0, 60.0, 0.0, 0.0, 0.0, 60.0], pay)
    ax = next(a for a in fig.axes if _is_3d(a))
    # equal aspect: the box's sides are in proportion to the axis ranges
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    ranges = lims[:, 1] - lims[:, 0]
    box = np.asarray(ax.get_box_aspect(), dtype=float)
    np.testing.assert_allclose(box / box.max(), ranges / ranges.max(), rtol=1e-9)
    # close around the data: every drawn point inside, the longest axis barely longer
    drawn = np.concatenate(
        [np.column_stack(ln.get_data_3d()) for ln in ax.get_lines() if len(ln.get_xdata())]
    )
    assert np.all(drawn >= lims[:, 0] - 1e-9) and np.all(drawn <= lims[:, 1] + 1e-9)
    span = drawn.max(axis=0) - drawn.min(axis=0)
    k = int(np.argmax(span))
    assert ranges[k] <= 1.15 * span[k]
    # base and tip marked where they are
    by_label = {ln.get_label(): ln for ln in ax.get_lines()}
    base = np.column_stack(by_label["base"].get_data_3d())[0]
    np.testing.assert_allclose(base, np.asarray(cbha.base_position_m) * 1e3)
    tip = np.column_stack(by_label["tip, m = 200 g"].get_data_3d())[0]
    np.testing.assert_allclose(tip, pts[-1] * 1e3)
    # the title names robot, pressures in kPa and the payload
    title = fig.get_suptitle()
    assert "cbha" in title and "kPa" in title and "m = 200 g" in title
    # the legend overlaps neither the axes nor their tick and axis labels
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    leg = ax.get_legend().get_window_extent(r)
    assert not leg.overlaps(ax.get_window_extent(r))
    assert not leg.overlaps(_extent_without_legend(ax, r))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        assert axis.get_offset_text().get_text() == ""


def test_cli_inverse_plot_names_the_payload(tmp_path, monkeypatch, capsys):
    """``softshape inverse --payload-kg 0.2 --plot``: the figure's title has the payload."""
    import softshape.cli.cmd_inverse as cmd
    from softshape.cli.main import main

    figures = []

    def keep(*args, **kwargs):
        fig = plot_inverse(*args, **{**kwargs, "out": None})
        figures.append(fig)
        fig.savefig(kwargs["out"])
        return fig

    monkeypatch.setattr(cmd, "plot_inverse", keep)
    tgt, png = tmp_path / "t.csv", tmp_path / "inv.png"
    pay = ["--payload-kg", "0.2"]
    fwd = ["forward", "--robot", "cbha", "--pressure-kpa", "100,0,50,0,80,0", "--out", str(tgt)]
    assert main([*fwd, *pay]) == 0
    assert main(["inverse", "--robot", "cbha", "--target", str(tgt), "--plot", str(png), *pay]) == 0
    capsys.readouterr()
    (fig,) = figures
    assert "m = 200 g" in fig.get_suptitle() and png.stat().st_size > 10_000
    assert len(fig.axes) == 2


def test_describe_loads(cbha, fea2):
    assert describe_loads(cbha, cbha.loads(scenario="payload-200g")) == (
        "gravity, m = 200 g at the tip"
    )
    assert describe_loads(fea2, None) == "gravity"
    assert describe_loads(fea2, fea2.loads(gravity=False)) == "no gravity"
    # a tip force across gravity is no payload
    across = Loads(gravity=None, tip_force=(0.1, 0.0, 0.0))
    assert describe_loads(fea2, across) == "gravity, tip force (0.1, 0, 0) N"


def test_equal_aspect_keeps_a_flat_data_set_readable():
    plt = pyplot()
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    pts = np.column_stack([np.full(5, -1e-14), np.linspace(0, 100, 5), np.linspace(0, 200, 5)])
    lims = equal_aspect_3d(ax, [pts], min_fraction=0.3)
    ranges = lims[:, 1] - lims[:, 0]
    assert ranges[0] == pytest.approx(0.3 * ranges[2])
    assert lims[0, 0] < -1e-14 < lims[0, 1]


def test_sweep_report_3d_axes_without_offset(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    from matplotlib.figure import Figure

    from _support.sweep_toy import constant_curvature_forward
    from softshape.sweeps import ForwardEvaluator, grid_spec, run_sweep, sweep_report

    def forward(robot, pressures_pa, *, loads=None, model="rod"):
        # the toy arc, with the round-off of a real solve across the bending plane (1e-17 m)
        shp = constant_curvature_forward(robot, pressures_pa, loads=loads, model=model)
        jitter = np.array([1e-17 * (1 + float(np.sum(pressures_pa)) / 1e5), 0.0, 0.0])
        return dataclasses.replace(shp, base_position_m=shp.base_position_m - jitter)

    spec = grid_spec(
        "cbha", "p1=0:150kPa:5,p4=0:150kPa:4", models="rod,ph-eb", n_points=5, chunk_size=50
    )
    out = tmp_path / "s.parquet"
    run_sweep(spec, out=out, evaluator=ForwardEvaluator(forward=forward), progress=False)
    drawn = []
    save = Figure.savefig

    def keep(self, *args, **kwargs):
        drawn.append(self)
        return save(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    sweep_report(out, out_png=tmp_path / "s.png")
    (fig,) = drawn
    ax = next(a for a in fig.axes if _is_3d(a))
    r = fig.canvas.get_renderer()
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        assert axis.get_offset_text().get_text() == ""
        assert "[mm]" in axis.get_label_text()
    # its colour bar (the axes right of it) keeps its label clear of the 3D axes' labels
    cbar = next(a for a in fig.axes if a is not ax and a.get_ylabel().endswith("[mm]"))
    label = cbar.yaxis.label.get_window_extent(r)
    assert not label.overlaps(ax.zaxis.label.get_window_extent(r))
    assert not cbar.get_window_extent(r).overlaps(ax.zaxis.label.get_window_extent(r))
