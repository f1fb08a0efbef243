"""``softshape demo``: the paper's pipeline on the built-in robots, with no argument.

target shape -> pressures (PH-EB, load-aware, and optimal) -> predicted shape (rod model) ->
errors -> figures; then the mango grasp with both fingers (the paper's Fig. 8), and a grasp
planned from a photograph (a bundled apple photo, CC0).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from .._status import GraspStatus
from ..curves import CurveWarning
from ..models._precompile import DEMO_GROUPS, cache_is_warm, precompile
from ..models.inverse import target_points
from ..models.robot import load_robot
from ..planning.grasp import GraspError, plan_grasp
from ..planning.photo import contour_from_photo
from ..planning.placement import search_grasp
from ..plotting.grasp import finger_status_words, plot_grasp
from ..plotting.shapes import plot_inverse, pyplot
from ..robots import builtin_robot_names
from ._output import console, direction_deg, fmt, output_folder, table

# demonstration targets: rod-model shapes at these pressures [kPa] under the robot's default
# scenario (cbha: with the 200 g payload of the paper's Table IV)
DEMO_TARGETS = {
    "fea-1": [35.0],
    "fea-2": [20.0, 45.0],
    "cbha": [120.0, 0.0, 30.0, 0.0, 90.0, 10.0],
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="run the paper's pipeline on the built-in robots (no argument needed)"
    )
    p.add_argument(
        "--out", default="softshape-demo", help="folder for the figures (default ./softshape-demo)"
    )
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.set_defaults(func=run)


#: The notice of a first run that compiles in several processes.
PARALLEL_NOTICE = (
    "softshape: compiling numerical kernels in {jobs} processes, first run only "
    "(cached for later runs; under a minute on two idle cores)"
)


def _compile_first(jobs: int | None = None) -> bool:
    """On a cold cache and a machine with several cores, compile the demo's kernels side by
    side in separate processes (:data:`~softshape.models._precompile.DEMO_GROUPS`) before
    the demo runs; whether that was done. One core, or a warm cache: nothing to gain."""
    jobs = min(len(DEMO_GROUPS), os.cpu_count() or 1) if jobs is None else jobs
    if jobs < 2 or cache_is_warm():
        return False
    print(PARALLEL_NOTICE.format(jobs=jobs), file=sys.stderr, flush=True)
    precompile(DEMO_GROUPS, jobs=jobs)  # a group that fails leaves its kernels to the demo
    return True


def run(args: argparse.Namespace) -> int:
    con = console()
    out = None if args.no_plots else output_folder(args.out, option="--out")
    _compile_first()
    robots = [load_robot(n) for n in builtin_robot_names()]
    con.rule("softshape demo")
    con.print(
        "Built-in robots: "
        + "; ".join(
            f"{r.name} ({r.n_sections} section(s), {r.n_chambers} chamber(s), "
            f"{fmt(r.length_m * 1e3)} mm)"
            for r in robots
        )
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        rows = _inverse_demo(robots, out)
        con.print(
            table(
                "Inverse: target shape (rod model under its loads) -> pressures -> predicted shape",
                [
                    "robot",
                    "loads",
                    "method",
                    "P [kPa]",
                    "SME [mm]",
                    "SME [% L]",
                    "tip [mm]",
                    "time [ms]",
                    "status",
                ],
                rows,
            )
        )
        grasp_rows = _grasp_demo(out)
        con.print(
            table(
                "Grasp of the mango (paper's Fig. 8): desired shape from the contour",
                ["robot", "finger", "P [kPa]", "mean error [mm]", "max error [mm]", "status"],
                grasp_rows,
            )
        )
    _photo_demo(out)
    if out is not None:
        con.print(f"figures in {out}/: " + ", ".join(sorted(p.name for p in out.glob("*.png"))))
    con.print(
        "Errors are against the target; the rod model (checked against SoRoSim data) is the "
        "reference. Times are wall times of one call on this machine."
    )
    return 0


def _inverse_demo(robots, out):
    rows = []
    for r in robots:
        loads = r.loads(scenario="payload-200g") if r.scenarios else r.default_loads()
        what = "gravity + 200 g" if r.scenarios else "gravity"
        P = np.array(DEMO_TARGETS.get(r.name, [0.5 * b for b in r.pressure_bounds_pa[:, 1] / 1e3]))
        target = r.forward(P * 1e3, loads=loads).points(400)
        for method in ("ph-eb", "optimal"):
            r.inverse(target, loads=loads, method=method)  # first call compiles (numba)
            res = r.inverse(target, loads=loads, method=method)
            rows.append(
                [
                    r.name,
                    what,
                    method,
                    ", ".join(fmt(p / 1e3, 3) for p in res.pressures_pa),
                    fmt(res.sme_m * 1e3, 3),
                    fmt(100 * res.sme_m / r.length_m, 3),
                    fmt(res.mte_m * 1e3, 3),
                    fmt(res.time_s * 1e3, 3),
                    "ok" if res.success else "NOT REACHED",
                ]
            )
            if out is not None and method == "ph-eb":
                pts, _, _ = target_points(r, target)
                plot_inverse(r, res, pts, loads=loads, out=out / f"inverse-{r.name}.png")
    return rows


def _grasp_demo(out):
    rows = []
    plans = []
    for name in ("fea-1", "fea-2"):
        plan = plan_grasp("mango", name)
        plans.append(plan)
        for f in plan.fingers:
            rows.append(
                [
                    name,
                    f"{f.side:+d}",
                    " / ".join(fmt(p / 1e3, 3) for p in f.pressures_pa),
                    fmt(f.sme_m * 1e3, 3),
                    fmt(f.max_error_m * 1e3, 3),
                    "ok"
                    if f.success
                    else (
                        "curvature beyond reach"
                        if f.status == GraspStatus.UNREACHABLE
                        else "not within 1 % L"
                    ),
                ]
            )
    if out is not None:
        plt = pyplot()
        fig, axes = plt.subplots(1, 2, figsize=(11, 5))
        for ax, plan in zip(axes, plans, strict=True):
            plot_grasp(plan, ax=ax)
        fig.tight_layout()
        fig.savefig(out / "grasp-mango.png", dpi=130)
        plt.close(fig)
    return rows


#: The bundled photograph and the scale that makes the apple 80 mm wide.
DEMO_PHOTO = Path(__file__).resolve().parents[1] / "data" / "photos" / "apple.jpg"
DEMO_PHOTO_MM_PER_PX = 0.32


def _photo_demo(out):
    """Photograph -> outline -> grasp with fea-1: the photo workflow of docs/grasp.md."""
    con = console()
    try:
        photo = contour_from_photo(DEMO_PHOTO, mm_per_px=DEMO_PHOTO_MM_PER_PX, name="apple")
    except ImportError as exc:  # scikit-image (the vision extra) is missing
        con.print(f"photo -> grasp step skipped: {exc}")
        return
    c = photo.contour
    con.print(
        f"Photo -> grasp: {DEMO_PHOTO.name} (CC0), {photo.scale_note}; outline "
        f"{fmt(c.size_m * 1e3, 3)} mm across, {fmt(c.length_m * 1e3, 3)} mm around"
    )
    try:
        plan, _ = search_grasp(c, "fea-1")  # the placement search, as softshape grasp does
    except GraspError as exc:
        con.print(f"  no grasp: {exc}")
        return
    con.print(
        f"  placement search: approach {fmt(direction_deg(plan.approach))} deg, width "
        f"{fmt(plan.width_m * 1e3)} mm"
    )
    for f in plan.fingers:
        kpa = " / ".join(fmt(p / 1e3, 3) for p in f.pressures_pa)
        con.print(f"  finger {f.side:+d}: P = {kpa} kPa, {finger_status_words(plan, f)}")
    if out is not None:
        plot_grasp(plan, out=out / "grasp-photo.png")
