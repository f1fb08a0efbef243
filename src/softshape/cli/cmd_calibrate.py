"""``softshape calibrate``: fit a robot's parameters to measured shapes."""

from __future__ import annotations

import argparse

from ..calibration.fit import calibrate_from_folder
from ..calibration.report import plot_calibration
from ..calibration.writer import write_calibrated_robot
from ._output import console, fmt, output_file, table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="identify robot parameters from measured shapes")
    p.add_argument("--robot", required=True, help="built-in robot or robot file (.toml)")
    p.add_argument("--data", required=True, help="folder of experiments (docs/calibration.md)")
    p.add_argument("--params", default="E,psi", help="parameters to fit: E, psi, I, mu")
    p.add_argument("--holdout", type=float, default=0.2, help="held-out fraction (default 0.2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the held-out selection")
    p.add_argument("--noise-mm", type=float, default=None, help="marker noise sigma per axis [mm]")
    p.add_argument("--out", required=True, help="calibrated robot file to write (.toml)")
    p.add_argument("--plot", default=None, help="figure: shapes before/after, residuals (PNG)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    res = calibrate_from_folder(
        args.robot,
        args.data,
        params=args.params,
        holdout=args.holdout,
        seed=args.seed,
        noise_m=None if args.noise_mm is None else args.noise_mm * 1e-3,
    )
    con = console()
    rows = [
        [
            r["name"],
            r["unit"],
            fmt(r["initial"]),
            fmt(r["value"]),
            fmt(r["std_error"]),
            "yes" if r["identifiable"] else "NO",
        ]
        for r in res.table()
    ]
    con.print(
        table(
            "Calibration",
            ["parameter", "unit", "initial", "fitted", "std error", "identifiable"],
            rows,
        )
    )
    con.print(res.message)
    path = write_calibrated_robot(res, output_file(args.out, option="--out"))
    con.print(f"wrote {path}")
    if args.plot:
        plot_calibration(res, output_file(args.plot, option="--plot"))
        con.print(f"wrote {args.plot}")
    return 0 if res.success else 1
