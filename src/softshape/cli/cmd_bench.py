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
    p.add_argument(
        "--markdown",
        action="store_true",
        help="the tables as Markdown with the machine they ran on (the README's speed table)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    res = validation.run_bench(quick=args.quick, peers=args.peers)
    if args.json:
        print(dump_json(res))
        return 0
    if args.markdown:
        print(markdown_bench(res))
        return 0
    print_bench(res)
    return 0


def _machine_line(m: dict) -> str:
    load = m.get("load_1min")
    return (
        f"{m['cpu_model']}, {m['cores']} cores ({m.get('cores_available', m['cores'])} "
        f"available), {m['platform']}; Python {m['python']}, numpy {m['numpy']}, scipy "
        f"{m['scipy']}, numba {m['numba']}, softshape {m['softshape']}; {m['date_utc']}"
        + (f"; load average {load:.2f} at the start" if load is not None else "")
    )


def _bvp_rows(b: dict) -> list[list[str]]:
    return [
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


_BVP_HEAD = [
    "SoRoSim case",
    "solve_bvp tol",
    "solve_statics tol_m/L",
    "solve_bvp [ms]",
    "solve_statics [ms]",
    "ratio",
]
_OVERHEAD_HEAD = [
    "call",
    "median [ms]",
    "kernels [ms]",
    "Python [ms]",
    "Python / kernels",
    "unprofiled Python / kernels",
]


def _overhead_rows(res: dict) -> list[list[str]]:
    return [
        [
            o["name"],
            fmt(o["median_s"] * 1e3),
            fmt(o["kernel_s"] * 1e3),
            fmt(o["python_s"] * 1e3),
            fmt(o["python_over_kernel"], 3),
            fmt(o["python_unprofiled_over_kernel"], 3),
        ]
        for o in res.get("overhead", [])
    ]


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def markdown_bench(res: dict) -> str:
    """The speed tables of a :func:`softshape.validation.bench.run_bench` result as Markdown."""
    b = res["bvp_ratio"]
    parts = [
        f"Measured by `softshape bench{' --quick' if res.get('quick') else ''} --markdown` on: "
        + _machine_line(res["machine"])
        + ". Median wall time of one call (numba compilation excluded by a warm-up call).",
        _md_table(
            ["operation", "median [ms]", "calls"],
            [[r["name"], fmt(r["median_s"] * 1e3), str(r["n_calls"])] for r in res["rows"]],
        ),
        "Kernel and Python time of one call (cProfile; the profiler slows Python, so its share "
        "is an upper bound; the last column is the unprofiled median less the kernel time, over "
        "the kernel time):",
        _md_table(_OVERHEAD_HEAD, _overhead_rows(res)),
        f"`solve_statics` against scipy's `solve_bvp` at matched accuracy ({b['accuracy']:g} L), "
        f"both timed in the same run: median ratio {fmt(b['ratio'], 3)}",
        _md_table(_BVP_HEAD, _bvp_rows(b)),
    ]
    return "\n\n".join(parts)


def print_bench(res: dict) -> None:
    """Rich tables of a :func:`softshape.validation.bench.run_bench` result (ms)."""
    con = console()
    con.print(_machine_line(res["machine"]), markup=False)
    rows = [[r["name"], fmt(r["median_s"] * 1e3), str(r["n_calls"])] for r in res["rows"]]
    con.print(table("Median time per call", ["operation", "median [ms]", "calls"], rows))
    if res.get("overhead"):
        con.print(
            table(
                "Kernel and Python time of one call (cProfile: an upper bound of Python)",
                _OVERHEAD_HEAD,
                _overhead_rows(res),
            )
        )
    b = res["bvp_ratio"]
    con.print(
        table(
            f"solve_statics vs scipy solve_bvp at matched accuracy ({b['accuracy']:g} L): "
            f"median ratio {fmt(b['ratio'], 3)}",
            _BVP_HEAD,
            _bvp_rows(b),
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
