"""``softshape bench``: the speed table alone (median times of every model and method)."""

from __future__ import annotations

import argparse

from .. import validation  # a lazy package: the speed table loads when the command runs
from ._output import console, dump_json, fmt, table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="median times of every model and method on this machine (< 1 minute)"
    )
    p.add_argument(
        "--quick", action="store_true", help="smaller time budgets (about 5 s instead of 15 s)"
    )
    p.add_argument(
        "--peers",
        action="store_true",
        help="also time PyElastica on a SoRoSim rod (the 'peers' extra; a few seconds)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable result (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    res = validation.run_bench(quick=args.quick, peers=args.peers)
    if args.json:
        print(dump_json(res))
        return 0
    print_bench(res)
    return 0


def print_bench(res: dict) -> None:
    """Rich tables of a :func:`softshape.validation.bench.run_bench` result (ms)."""
    con = console()
    m = res["machine"]
    con.print(
        f"{m['cpu_model']}, {m['cores']} cores, {m['platform']}; Python {m['python']}, "
        f"numpy {m['numpy']}, scipy {m['scipy']}, numba {m['numba']}, softshape "
        f"{m['softshape']}; {m['date_utc']}",
        markup=False,
    )
    rows = [[r["name"], fmt(r["median_s"] * 1e3), str(r["n_calls"])] for r in res["rows"]]
    con.print(table("Median time per call", ["operation", "median [ms]", "calls"], rows))
    b = res["bvp_ratio"]
    brows = [
        [
            f"{c['rod']} shape {c['case']}",
            f"{c['bvp_tol']:g}" if c["bvp_tol"] else "n/a",
            f"{c['rod_tol_rel']:g}" if c["rod_tol_rel"] else "n/a",
            fmt(c["bvp_s"] * 1e3),
            fmt(c["rod_s"] * 1e3),
            fmt(c["ratio"], 3),
        ]
        for c in b["cases"]
    ]
    con.print(
        table(
            f"solve_statics vs scipy solve_bvp at matched accuracy ({b['accuracy']:g} L): "
            f"median ratio {fmt(b['ratio'], 3)}",
            [
                "SoRoSim case",
                "solve_bvp tol",
                "solve_statics tol_m/L",
                "solve_bvp [ms]",
                "solve_statics [ms]",
                "ratio",
            ],
            brows,
        )
    )
    pe = res["pyelastica"]
    if "skipped" in pe:
        con.print(f"PyElastica: skipped ({pe['skipped']})", markup=False)
    else:
        con.print(
            f"PyElastica, {pe['case']}: {fmt(pe['wall_time_s'])} s wall for "
            f"{fmt(pe['final_time_s'])} s simulated, station error {fmt(pe['error_pct_L'])} % L; "
            f"softshape {fmt(pe['softshape_time_s'] * 1e3)} ms, "
            f"{fmt(pe['softshape_error_pct_L'])} % L",
            markup=False,
        )
    con.print(f"total {fmt(res['wall_time_s'])} s", markup=False)
