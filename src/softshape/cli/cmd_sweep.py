"""``softshape sweep`` and ``softshape sweep-report``: model evaluations in bulk (Parquet)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import sweeps  # a lazy package: the sweep machinery loads when a command runs
from ._common import int_at_least
from ._output import cli_message, output_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="evaluate models over a pressure grid or random design")
    p.add_argument("--robot", required=True, help="built-in robot or robot file (.toml)")
    p.add_argument("--grid", default=None, help='e.g. "p1=0:150kPa:16,p4=0:150kPa:16"')
    p.add_argument("--random", type=int, default=None, help="N random samples within bounds")
    p.add_argument("--seed", type=int, default=0, help="seed of --random")
    p.add_argument("--payload-kg", default=None, help='tip payloads, e.g. "0,0.1,0.2"')
    p.add_argument("--models", default="rod", help='models, e.g. "rod,ph-eb"')
    p.add_argument("--no-gravity", action="store_true", help="no self weight (payloads weigh)")
    p.add_argument(
        "--points", type=int_at_least(2), default=21, help="shape points per sample (at least 2)"
    )
    p.add_argument(
        "--chunk-size",
        type=int,
        default=512,
        help="samples per chunk (a unit of work and of resume)",
    )
    p.add_argument("--out", default="sweep.parquet", help="the Parquet file to write")
    p.add_argument("--workers", type=int, default=None, help="local worker processes")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://host:8786")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)

    r = sub.add_parser("sweep-report", help="workspace and error maps of a sweep file")
    r.add_argument("path", help="the sweep's Parquet file")
    r.add_argument("--out", default=None, help="figure path (default: next to the file, .png)")
    r.add_argument("--model", default=None, help="model to map (default: the first non-rod)")
    r.set_defaults(func=run_report)


def run(args: argparse.Namespace) -> int:
    spec = sweeps.parse_cli_options(
        args.robot,
        grid=args.grid,
        random=args.random,
        seed=args.seed,
        payload_kg=args.payload_kg,
        models=args.models,
        n_points=args.points,
        chunk_size=args.chunk_size,
    )
    try:
        res = sweeps.run_sweep(
            spec,
            out=output_file(args.out, option="--out"),
            workers=args.workers,
            scheduler=args.scheduler,
            overwrite=args.overwrite,
            progress=not args.no_progress,
            evaluator=sweeps.BatchEvaluator(gravity=not args.no_gravity),
        )
    except sweeps.SweepInterrupted as exc:
        print(f"softshape sweep: interrupted: {cli_message(exc.result.message)}", file=sys.stderr)
        return 130
    print(cli_message(res.message))
    if res.n_samples_run:
        print(
            f"{res.n_samples_run} samples in {res.elapsed_s:.2f} s: {res.samples_per_s:.0f} "
            f"samples/s ({res.backend})"
        )
    return 0 if res.success else 1


def run_report(args: argparse.Namespace) -> int:
    out = output_file(args.out or Path(args.path).with_suffix(".png"), option="--out")
    sweeps.sweep_report(args.path, out_png=out, model=args.model)
    print(f"wrote {out}")
    return 0
