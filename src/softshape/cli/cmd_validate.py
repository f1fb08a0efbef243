"""``softshape validate``: the paper's experiments reproduced, as a report with figures."""

from __future__ import annotations

import argparse

from .. import validation  # a lazy package: the experiments load when the command runs
from ._output import console, dump_json, fmt, output_folder, table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="reproduce the paper's experiments: report.md, results.json and figures",
    )
    p.add_argument(
        "--out",
        default="softshape-validation",
        help="folder of the report (default ./softshape-validation)",
    )
    p.add_argument(
        "--quick", action="store_true", help="fewer targets and repeats (CI, under 2 minutes)"
    )
    peers = p.add_mutually_exclusive_group()
    peers.add_argument(
        "--peers",
        dest="peers",
        action="store_true",
        default=None,
        help="time PyElastica (default: in the full run when it is installed)",
    )
    peers.add_argument("--no-peers", dest="peers", action="store_false", help="skip PyElastica")
    p.add_argument("--no-figures", action="store_true", help="write no PNG figures")
    p.add_argument("--json", action="store_true", help="print the checks and paths as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    con = console()
    quiet = bool(args.json)
    if not quiet:
        con.print(
            f"softshape validate ({'quick' if args.quick else 'full'} run) -> {args.out}",
            markup=False,
        )

    def progress(name: str, seconds: float) -> None:
        if not quiet:
            con.print(f"  {name}: {fmt(seconds)} s", markup=False)

    results = validation.run_all(quick=args.quick, peers=args.peers, progress=progress)
    out = output_folder(args.out, option="--out")
    paths = validation.write_report(results, out, figures=not args.no_figures)
    checks = paths["checks"]
    ok = all(c["passed"] for c in checks)
    if args.json:
        print(
            dump_json(
                {
                    "report": str(paths["report"]),
                    "results": str(paths["results"]),
                    "figures": paths["figures"],
                    "interactive": None
                    if paths["interactive"] is None
                    else str(paths["interactive"]),
                    "checks": checks,
                    "passed": ok,
                }
            )
        )
        return 0 if ok else 1
    rows = [
        [
            c["name"],
            fmt(c["value"], 3, flush_below=0.0),  # errors of 1e-10 are not "0"
            fmt(c["limit"], 3, flush_below=0.0),
            "pass" if c["passed"] else "FAIL",
        ]
        for c in checks
    ]
    con.print(
        table(
            "Accuracy targets (worst over the targets, fraction of L)",
            ["check", "value", "limit", "result"],
            rows,
        )
    )
    con.print(
        f"wrote {paths['report']}, {paths['results']} and {len(paths['figures'])} figures",
        markup=False,
    )
    if paths["interactive"] is None:
        con.print(f"interactive view skipped: {paths['interactive_note']}", markup=False)
    else:
        con.print(f"wrote {paths['interactive']}", markup=False)
    if not ok:
        con.print("some accuracy targets were missed (see the report)", markup=False)
    return 0 if ok else 1
