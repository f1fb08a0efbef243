"""``softshape calibrate``: fit a robot's parameters to measured shapes (or write example data)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError
from ..calibration.experiments import Experiment, write_experiments
from ..calibration.fit import calibrate_from_folder
from ..calibration.params import PARAMETER_KINDS
from ..calibration.report import plot_calibration
from ..calibration.writer import write_calibrated_robot
from ..models.checks import lift_ratio
from ..models.robot import Robot, load_robot
from ._common import motive_types
from ._output import cli_message, console, fmt, output_file, output_folder, table

#: The example data set of ``--write-example``: the robot's E and every chamber's Psi are
#: multiplied by these factors, markers get Gaussian noise of this standard deviation per axis.
EXAMPLE_E_FACTOR = 1.25
EXAMPLE_PSI_FACTOR = 0.8
EXAMPLE_NOISE_M = 0.35e-3
EXAMPLE_N_EXPERIMENTS = 20
EXAMPLE_N_MARKERS = 8
# payloads of the example: these fractions of the mass whose tip moment is 45 % of what one
# chamber makes at its upper bound (fea-2: 0, 20, 50, 100 g); loads separate E from Psi
_EXAMPLE_PAYLOAD_FRACTIONS = (0.0, 0.2, 0.5, 1.0)
_EXAMPLE_LIFT = 0.45

_PER_SECTION_HELP = (
    "parameters fitted per section, the others as one factor for the whole robot: "
    "comma-separated among E, psi, I, mu, or 'all', or 'none'"
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="identify robot parameters from measured shapes")
    p.add_argument("--robot", required=True, help="built-in robot or robot file (.toml)")
    p.add_argument(
        "--data",
        default=None,
        help="folder of experiments (docs/calibration.md); required unless --write-example",
    )
    p.add_argument("--params", default="E,psi", help="parameters to fit: E, psi, I, mu")
    p.add_argument("--per-section", default="psi", help=_PER_SECTION_HELP)
    p.add_argument("--holdout", type=float, default=0.2, help="held-out fraction (default 0.2)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the held-out selection and of the example data's noise",
    )
    p.add_argument("--noise-mm", type=float, default=None, help="marker noise sigma per axis [mm]")
    p.add_argument(
        "--out",
        default=None,
        help="calibrated robot file to write (.toml); required unless --write-example",
    )
    p.add_argument(
        "--motive-types",
        default=None,
        help="Motive column types of the takes, comma-separated (default: markers.toml's "
        "[motive] types, else Marker)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="calibrate even data that no parameter set within the bounds explains (markers "
        "beyond the robot's reach, or far from every model pose); the result is marked "
        "UNEXPLAINED and the exit status is 1",
    )
    p.add_argument("--plot", default=None, help="figure: shapes before/after, residuals (PNG)")
    p.add_argument(
        "--write-example",
        metavar="FOLDER",
        default=None,
        help=(
            "instead of calibrating, write a SYNTHETIC data set for --robot into FOLDER (rod "
            f"model of the robot with E x{EXAMPLE_E_FACTOR:g} and psi x{EXAMPLE_PSI_FACTOR:g}, "
            f"marker noise {EXAMPLE_NOISE_M * 1e3:g} mm, noise drawn with --seed)"
        ),
    )
    p.set_defaults(func=run)


def parse_per_section(text: str) -> bool | tuple[str, ...]:
    """``--per-section``: ``"psi"``, ``"E,psi"``, ``"all"`` (True) or ``"none"`` (False).

    Returns the ``per_section`` argument of :func:`softshape.calibration.calibrate`.

    Raises
    ------
    SoftshapeError
        An empty value or a name that is not a parameter kind.
    """
    key = text.strip().lower()
    if key == "all":
        return True
    if key == "none":
        return False
    canon = {k.lower(): k for k in PARAMETER_KINDS}
    tokens = [t.strip() for t in text.split(",") if t.strip()]
    if not tokens:
        raise SoftshapeError(
            f"--per-section = {text!r}: empty; expected comma-separated names among "
            f"{', '.join(PARAMETER_KINDS)}, or 'all' or 'none'"
        )
    out: list[str] = []
    for t in tokens:
        if t.lower() not in canon:
            raise SoftshapeError(
                f"--per-section = {text!r}: unknown parameter {t!r}; expected comma-separated "
                f"names among {', '.join(PARAMETER_KINDS)}, or 'all' or 'none'"
            )
        if canon[t.lower()] not in out:
            out.append(canon[t.lower()])
    return tuple(out)


def run(args: argparse.Namespace) -> int:
    if args.write_example is not None:
        return _run_write_example(args)
    missing = [opt for opt, v in (("--data", args.data), ("--out", args.out)) if v is None]
    if missing:
        raise SoftshapeError(
            f"{' and '.join(missing)} required: the data folder and the calibrated robot file "
            "(or --write-example FOLDER to write a synthetic example data set)"
        )
    per_section = parse_per_section(args.per_section)
    res = calibrate_from_folder(
        args.robot,
        args.data,
        params=args.params,
        holdout=args.holdout,
        seed=args.seed,
        per_section=per_section,
        noise_m=None if args.noise_mm is None else args.noise_mm * 1e-3,
        motive_types=None if args.motive_types is None else motive_types(args.motive_types),
        force=args.force,
    )
    con = console()
    rows = [
        [
            r["name"],
            r["unit"],
            fmt(r["initial"]),
            fmt(r["value"]),
            f"{r['scale']:.4g}",
            fmt(r["std_error"]),
            "yes" if r["identifiable"] else "NO",
        ]
        for r in res.table()
    ]
    con.print(
        table(
            "Calibration",
            ["parameter", "unit", "initial", "fitted", "factor", "std error", "identifiable"],
            rows,
        )
    )
    con.print(cli_message(res.message))
    path = write_calibrated_robot(res, output_file(args.out, option="--out"))
    con.print(f"wrote {path}")
    if args.plot:
        plot_calibration(res, output_file(args.plot, option="--plot"))
        con.print(f"wrote {args.plot}")
    return 0 if res.success else 1


# ---------------------------------------------------------------------------------------------
# --write-example
# ---------------------------------------------------------------------------------------------
def _run_write_example(args: argparse.Namespace) -> int:
    given = [o for o, v in (("--data", args.data), ("--out", args.out), ("--plot", args.plot)) if v]
    if given:
        raise SoftshapeError(
            f"--write-example writes a data set and stops: {', '.join(given)} not used; "
            "calibrate on the folder afterwards with --data"
        )
    folder = Path(args.write_example)
    taken = [n for n in ("experiments.csv", "markers.csv", "markers.toml") if (folder / n).exists()]
    if taken:
        raise SoftshapeError(
            f"--write-example = {args.write_example!r}: the folder already holds "
            f"{', '.join(taken)}: not overwritten (choose another folder or remove them)"
        )
    robot = load_robot(args.robot)
    exps, payloads = _example_experiments(robot, seed=args.seed)
    output_folder(folder, option="--write-example")
    write_experiments(folder, exps)
    header = _example_header(robot, payloads, seed=args.seed)
    csv_path = folder / "experiments.csv"
    csv_path.write_text(header + csv_path.read_text(encoding="utf-8"), encoding="utf-8")
    con = console()
    for line in header.splitlines():
        con.print(line.lstrip("# "))
    con.print(f"wrote {csv_path} and {folder / 'markers.csv'}")
    con.print(
        f"try: softshape calibrate --robot {args.robot} --data {args.write_example} "
        f"--params E,psi --out {robot.name}-calibrated.toml  (expect factors "
        f"E {EXAMPLE_E_FACTOR:g}, psi {EXAMPLE_PSI_FACTOR:g})"
    )
    return 0


def _example_payloads(robot: Robot) -> tuple[float, ...]:
    """Payload levels [kg] of the example: fractions of a mass the chambers can hold."""
    per_kg, _ = lift_ratio(robot, robot.loads(payload_kg=1.0, gravity=False))
    if per_kg <= 0.0:  # no gravity: a payload has no effect
        return (0.0,)
    top = float(f"{_EXAMPLE_LIFT / per_kg:.2g}")
    return tuple(round(f * top, 4) for f in _EXAMPLE_PAYLOAD_FRACTIONS)


def _example_experiments(robot: Robot, *, seed: int) -> tuple[list[Experiment], tuple[float, ...]]:
    """Synthetic experiments: the rod model of the scaled robot, markers with noise.

    Each experiment pressurises one chamber per section at 20-100 % of its range (random) under
    the next payload level; ``EXAMPLE_N_MARKERS`` markers are spread evenly up to the tip.
    """
    truth = robot.scaled(E=EXAMPLE_E_FACTOR, psi=EXAMPLE_PSI_FACTOR)
    rng = np.random.default_rng(seed)
    bounds = robot.pressure_bounds_pa
    s_m = np.linspace(robot.length_m / EXAMPLE_N_MARKERS, robot.length_m, EXAMPLE_N_MARKERS)
    payloads = _example_payloads(robot)
    names = [f"M{k + 1}" for k in range(EXAMPLE_N_MARKERS)]
    exps = []
    for i in range(EXAMPLE_N_EXPERIMENTS):
        p = bounds[:, 0].copy()
        for k in range(robot.n_sections):
            cham = robot.chambers_of_section(k)
            if len(cham):
                j = int(cham[rng.integers(0, len(cham))])
                p[j] = bounds[j, 0] + rng.uniform(0.2, 1.0) * (bounds[j, 1] - bounds[j, 0])
        m = payloads[i % len(payloads)]
        shape = truth.forward(p, loads=truth.loads(payload_kg=m), tol_m=1e-10)
        if not shape.success:
            raise SoftshapeError(
                f"--write-example: the rod solve of example experiment {i + 1} of robot "
                f"{robot.name!r} failed ({shape.message}); this robot cannot make the example"
            )
        x = shape.at(s_m) + rng.normal(0.0, EXAMPLE_NOISE_M, (EXAMPLE_N_MARKERS, 3))
        exps.append(
            Experiment(
                id=f"run{i + 1:02d}",
                pressures_pa=p,
                payload_kg=m,
                marker_s_m=s_m,
                marker_positions_m=x,
                marker_names=names,
            )
        )
    return exps, payloads


def _example_header(robot: Robot, payloads: tuple[float, ...], *, seed: int) -> str:
    grams = ", ".join(f"{m * 1e3:g}" for m in payloads)
    return (
        f"# SYNTHETIC example data, not measurements: {EXAMPLE_N_EXPERIMENTS} experiments made "
        f"by softshape's rod model of {robot.name}\n"
        f"# with E x{EXAMPLE_E_FACTOR:g} and psi x{EXAMPLE_PSI_FACTOR:g} (every section and "
        f"chamber) of the nominal robot, payloads {grams} g,\n"
        f"# {EXAMPLE_N_MARKERS} markers each with Gaussian noise {EXAMPLE_NOISE_M * 1e3:g} mm "
        f"per axis (seed {seed}). A calibration should recover these factors.\n"
    )
