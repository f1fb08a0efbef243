"""``softshape forward``: pressures and loads to the robot's shape."""

from __future__ import annotations

import argparse

import numpy as np

from ..io.points_csv import write_points_csv
from ..models.checks import PressureUnitsWarning, collect_input_warnings
from ..models.robot import load_robot
from ._common import (
    add_load_options,
    add_robot_option,
    int_at_least,
    loads_from_args,
    loads_json,
    loads_line,
    parse_kpa_list,
)
from ._output import cli_message, console, dump_json, fmt, output_file, print_warning, table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("forward", help="shape of a robot under chamber pressures and loads")
    add_robot_option(p)
    p.add_argument(
        "--pressure-kpa",
        required=True,
        help="chamber pressures in kPa, comma-separated in chamber order (one value: all)",
    )
    add_load_options(p)
    p.add_argument(
        "--model",
        choices=["rod", "ph-eb"],
        default="rod",
        help="rod: the Kirchhoff rod statics, the reference model (any loads); ph-eb: the "
        "paper's PH-EB model, one PH quintic per section through the section end poses (closed "
        "form without loads, fast)",
    )
    p.add_argument(
        "--points",
        type=int_at_least(2),
        default=50,
        help="points written/printed, base and tip included (at least 2)",
    )
    p.add_argument("--out", default=None, help="write the shape points as CSV (x_mm,y_mm,z_mm)")
    p.add_argument("--json", action="store_true", help="machine-readable result (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    P = parse_kpa_list(args.pressure_kpa, n=robot.n_chambers)
    robot.check_pressures(P)
    loads = loads_from_args(robot, args)
    # --pressure-kpa speaks kPa: the library's kPa-given-as-Pa check does not apply
    with collect_input_warnings(ignore=(PressureUnitsWarning,)) as notes:
        shape = robot.forward(P, loads=loads, model=args.model)
    for note in notes:
        print_warning("forward", note)
    n = args.points
    pts = shape.points(n)
    if args.out:
        write_points_csv(
            output_file(args.out, option="--out"), pts, s_m=np.linspace(0, shape.length_m, n)
        )
    br = robot.section_breaks_m
    ends = shape.at(br[1:])
    if args.json:
        out = {
            "robot": robot.name,
            "model": args.model,
            "pressures_pa": P,
            "loads": {**loads_json(loads), "payload_kg": args.payload_kg},
            "tip_position_m": shape.tip_position,
            "tip_rotation": shape.tip_rotation,
            "section_end_positions_m": ends,
            "points_m": pts,
            "success": shape.success,
            "message": cli_message(shape.message),
            "residual": shape.residual,
            "nit": shape.nit,
            "warnings": notes,
        }
        if args.model == "ph-eb":
            out["control_points_m"] = shape.curve.control_points
        print(dump_json(out))
        return 0 if shape.success else 1
    con = console()
    con.print(
        f"{robot.name}, model {args.model}: pressures "
        + ", ".join(f"{c.name} {fmt(v / 1e3)} kPa" for c, v in zip(robot.chambers, P, strict=True))
    )
    con.print(loads_line(loads, args))
    rows = []
    for k, (sec, e) in enumerate(zip(robot.sections, ends, strict=True)):
        rows.append([f"{k + 1} {sec.name}", *(fmt(x * 1e3) for x in e)])
    t = shape.tip_rotation[:, 2]
    rows.append(["tip tangent d3", *(fmt(x) for x in t)])
    con.print(table("Section ends", ["", "x [mm]", "y [mm]", "z [mm]"], rows))
    con.print(f"{'ok' if shape.success else 'FAILED'}: {cli_message(shape.message)}")
    if args.out:
        con.print(f"wrote {n} points to {args.out}")
    return 0 if shape.success else 1
