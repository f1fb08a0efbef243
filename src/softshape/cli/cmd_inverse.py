"""``softshape inverse``: a target shape to chamber pressures."""

from __future__ import annotations

import argparse

from .._jit_notice import watch_compiles
from ..io.points_csv import read_points_csv
from ..models.checks import collect_input_warnings
from ..models.inverse import target_points
from ..models.robot import load_robot
from ..plotting.shapes import plot_inverse
from ._common import add_load_options, add_robot_option, loads_from_args, loads_json, loads_line
from ._output import cli_message, console, dump_json, fmt, output_file, print_warning, table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inverse", help="chamber pressures that give a target shape")
    add_robot_option(p)
    p.add_argument(
        "--target",
        required=True,
        help="CSV of ordered points from the base to the tip (x_mm,y_mm,z_mm or x_m,y_m,z_m)",
    )
    add_load_options(p)
    p.add_argument(
        "--method",
        choices=["ph-eb", "ph-eb-paper", "optimal"],
        default="ph-eb",
        help="ph-eb: the PH-EB inverse (a PH fit of the target, each section's mean curvature, "
        "the pressures in closed form; fast); ph-eb-paper: the paper's Eq. 41 as printed, for "
        "comparison; optimal: least squares of the rod model's shape against the target, "
        "started from the PH-EB answer (slower; closer under loads)",
    )
    p.add_argument(
        "--allow-short", action="store_true", help="accept a target shorter than the robot"
    )
    p.add_argument("--json", action="store_true", help="machine-readable result (SI units)")
    p.add_argument("--plot", default=None, help="write a figure (PNG): target, PH fit, prediction")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    target = read_points_csv(args.target)
    loads = loads_from_args(robot, args)
    compiled_before = watch_compiles().count
    with collect_input_warnings() as notes:
        res = robot.inverse(target, loads=loads, method=args.method, allow_short=args.allow_short)
        compiled = watch_compiles().count > compiled_before
        if args.plot:
            pts, _, _ = target_points(robot, target, allow_short=args.allow_short)
    for note in notes:
        print_warning("inverse", note)
    if args.plot:
        plot_inverse(robot, res, pts, loads=loads, out=output_file(args.plot, option="--plot"))
    if args.json:
        print(
            dump_json(
                {
                    "robot": robot.name,
                    "method": res.method,
                    "pressures_pa": res.pressures_pa,
                    "sme_m": res.sme_m,
                    "mte_m": res.mte_m,
                    "max_error_m": res.max_error_m,
                    "saturated": res.saturated,
                    "success": res.success,
                    "status": res.status,
                    "message": cli_message(res.message),
                    "loads": {**loads_json(loads), "payload_kg": args.payload_kg},
                    "time_s": res.time_s,
                    "time_includes_compilation": compiled,
                    "control_points_m": res.target_fit.control_points,
                    "warnings": notes,
                }
            )
        )
        return 0 if res.success else 1
    con = console()
    L = robot.length_m
    rows = [
        [c.name, str(c.section + 1), fmt(p / 1e3), "yes" if s else ""]
        for c, p, s in zip(robot.chambers, res.pressures_pa, res.saturated, strict=True)
    ]
    con.print(
        table(
            f"{robot.name}: {res.method} inverse",
            ["chamber", "section", "P [kPa]", "at bound"],
            rows,
        )
    )
    con.print(
        f"shape mean error {fmt(res.sme_m * 1e3)} mm ({fmt(100 * res.sme_m / L, 3)} % L), "
        f"tip error {fmt(res.mte_m * 1e3)} mm, max {fmt(res.max_error_m * 1e3)} mm; "
        f"{fmt(res.time_s * 1e3)} ms"
        + (" (including the first-run compilation of the numerical kernels)" if compiled else "")
    )
    con.print(loads_line(loads, args))
    con.print(f"{'ok' if res.success else 'NOT REACHED'}: {cli_message(res.message)}")
    if args.plot:
        con.print(f"wrote {args.plot}")
    return 0 if res.success else 1
