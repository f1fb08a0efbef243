"""``softshape robots``: list the built-in robots; ``softshape robots show NAME``: parameters."""

from __future__ import annotations

import argparse
import math

import numpy as np

from .._validation import SoftshapeError
from ..models.robot import load_robot
from ..robots import builtin_robot_names
from ._output import console, dump_json, fmt, table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the built-in robots, or show one robot's parameters")
    p.add_argument(
        "action", nargs="?", choices=["list", "show"], default="list", help="list, or show NAME"
    )
    p.add_argument("name", nargs="?", help="built-in robot name or path of a robot file (.toml)")
    p.add_argument("--json", action="store_true", help="machine-readable output (SI units)")
    p.set_defaults(func=run)


def key_figures(robot) -> list[dict]:
    """Per-section reach: curvature and bend angle of the unloaded arc at full pressure."""
    return [
        {"kappa_max_1_m": float(k), "bend_max_deg": math.degrees(float(k) * s.length_m)}
        for k, s in zip(robot.max_curvatures_1_m, robot.sections, strict=True)
    ]


def run(args: argparse.Namespace) -> int:
    if args.action == "list" and args.name is None:
        robots = [load_robot(n) for n in builtin_robot_names()]
        if args.json:
            print(dump_json([r.summary() for r in robots]))
            return 0
        rows = []
        for r in robots:
            rows.append(
                [
                    r.name,
                    str(r.n_sections),
                    str(r.n_chambers),
                    " + ".join(fmt(x * 1e3) for x in r.section_lengths_m),
                    fmt(float(np.max(r.pressure_bounds_pa[:, 1])) / 1e3),
                    "2D" if r.is_planar else "3D",
                ]
            )
        con = console()
        con.print(
            table(
                "Built-in robots",
                ["name", "sections", "chambers", "lengths [mm]", "max P [kPa]", "motion"],
                rows,
            )
        )
        for r in robots:
            con.print(f"  {r.name}: {r.description}")
        con.print("Details: softshape robots show NAME (or a path to a robot .toml file)")
        return 0
    name = args.name if args.name is not None else None
    if name is None:
        raise SoftshapeError(
            "robots show needs a robot name or file, e.g. 'softshape robots show cbha'"
        )
    show(load_robot(name), as_json=args.json)
    return 0


def show(robot, *, as_json: bool = False) -> None:
    figs = key_figures(robot)
    if as_json:
        data = robot.summary()
        data["sections"] = [
            {
                "name": s.name,
                "length_m": s.length_m,
                "youngs_modulus_pa": s.youngs_modulus_pa,
                "poisson_ratio": s.poisson_ratio,
                "second_moment_m4": list(s.second_moment_m4),
                "bending_stiffness_nm2": list(s.bending_stiffness_nm2),
                "torsional_stiffness_nm2": s.torsional_stiffness_nm2,
                "linear_density_kg_m": s.linear_density_kg_m,
                "pressure_stiffening": s.pressure_stiffening,
                **f,
            }
            for s, f in zip(robot.sections, figs, strict=True)
        ]
        data["chambers"] = [
            {
                "name": c.name,
                "section": c.section + 1,
                "angle_deg": c.angle_deg,
                "psi_m3": c.psi_m3,
                "min_pressure_pa": c.min_pressure_pa,
                "max_pressure_pa": c.max_pressure_pa,
            }
            for c in robot.chambers
        ]
        data["base_position_m"] = robot.base_position_m
        data["base_rotation"] = robot.base_rotation
        data["gravity_m_s2"] = robot.gravity_m_s2
        print(dump_json(data))
        return
    con = console()
    con.print(f"[bold]{robot.name}[/bold]: {robot.description}")
    con.print(f"source: {robot.source}; total length {fmt(robot.length_m * 1e3)} mm")
    rows = []
    for k, (s, f) in enumerate(zip(robot.sections, figs, strict=True)):
        rows.append(
            [
                f"{k + 1} {s.name}",
                fmt(s.length_m * 1e3),
                fmt(s.youngs_modulus_pa / 1e6),
                fmt(s.poisson_ratio, 3),
                " / ".join(fmt(x) for x in s.bending_stiffness_nm2),
                fmt(s.torsional_stiffness_nm2),
                fmt(s.linear_density_kg_m),
                "yes" if s.pressure_stiffening else "no",
                fmt(f["bend_max_deg"]),
            ]
        )
    con.print(
        table(
            "Sections (base to tip)",
            [
                "section",
                "length [mm]",
                "E [MPa]",
                "nu",
                "EIx / EIy [N m^2]",
                "GJ [N m^2]",
                "mu [kg/m]",
                "(E+P)I",
                "max bend [deg]",
            ],
            rows,
        )
    )
    if robot.chambers:
        crow = [
            [
                c.name,
                str(c.section + 1),
                fmt(c.angle_deg),
                fmt(c.psi_m3 * 1e9),
                f"{fmt(c.min_pressure_pa / 1e3)} .. {fmt(c.max_pressure_pa / 1e3)}",
                fmt(c.psi_m3 * c.max_pressure_pa),
            ]
            for c in robot.chambers
        ]
        con.print(
            table(
                "Chambers",
                ["chamber", "section", "angle [deg]", "Psi [mm^3]", "range [kPa]", "max M [N m]"],
                crow,
            )
        )
    d = robot.base_rotation
    con.print(
        "base: position "
        f"{np.array2string(robot.base_position_m * 1e3, precision=3)} mm; "
        f"d1 = {np.array2string(d[:, 0], precision=4)}, "
        f"d2 = {np.array2string(d[:, 1], precision=4)}, "
        f"d3 = {np.array2string(d[:, 2], precision=4)}; gravity "
        f"{np.array2string(robot.gravity_m_s2, precision=3)} m/s^2"
    )
    for sc in robot.scenarios:
        con.print(f"scenario {sc.name}: {sc.description} (tip mass {fmt(sc.tip_mass_kg)} kg)")
    con.print(
        "max bend: unloaded bend angle of a section with its strongest chamber at its maximum "
        "pressure, Psi P / ((E + P) I) * l."
    )
