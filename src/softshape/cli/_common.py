"""Options shared by the commands: robot, loads, pressures in kPa; defaults in --help."""

from __future__ import annotations

import argparse
import copy

import numpy as np

from .._validation import SoftshapeError


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """``--help`` that names the default of every option that has one: ``(default rod)``.

    Options whose help already says its default (``"(default: the trajectory's)"``), flags
    (default off) and options without a default (``None``) are shown as written.
    """

    def add_argument(self, action: argparse.Action) -> None:
        default = action.default
        text = action.help or ""
        if (
            action.help is not argparse.SUPPRESS
            and default is not None
            and default is not argparse.SUPPRESS
            and not isinstance(default, bool)
            and "default" not in text.lower()
        ):
            action = copy.copy(action)
            action.help = f"{text} (default %(default)s)".lstrip()
        super().add_argument(action)


def add_robot_option(p: argparse.ArgumentParser, *, default: str | None = None) -> None:
    p.add_argument(
        "--robot",
        default=default,
        required=default is None,
        help="built-in robot (fea-1, fea-2, cbha) or path of a robot file (.toml)",
    )


def add_load_options(p: argparse.ArgumentParser, *, gravity_default: bool = True) -> None:
    g = p.add_argument_group("loads")
    g.add_argument("--payload-kg", type=float, default=0.0, help="point mass at the tip [kg]")
    g.add_argument("--scenario", default=None, help="a named load case of the robot file")
    if gravity_default:
        g.add_argument(
            "--no-gravity",
            action="store_true",
            help="ignore the robot's self weight (a payload keeps its weight)",
        )
    else:
        g.add_argument("--gravity", action="store_true", help="include the robot's self weight")


def loads_from_args(robot, args: argparse.Namespace):
    """Loads from ``--payload-kg``, ``--scenario``, ``--no-gravity``/``--gravity``."""
    if hasattr(args, "no_gravity"):
        gravity = not args.no_gravity
    else:
        gravity = bool(getattr(args, "gravity", True))
    # a payload keeps its weight (under the robot's gravity) even without self weight
    return robot.loads(scenario=args.scenario, payload_kg=args.payload_kg, gravity=gravity)


def parse_kpa_list(text: str, *, n: int, name: str = "--pressure-kpa") -> np.ndarray:
    """``"100,0,50"`` [kPa] -> pressures [Pa]; one value is repeated for every chamber."""
    try:
        vals = [float(v) for v in text.replace(";", ",").split(",") if v.strip()]
    except ValueError:
        raise SoftshapeError(
            f"{name} = {text!r}: expected comma-separated numbers in kPa"
        ) from None
    if len(vals) == 1 and n > 1:
        vals = vals * n
    if len(vals) != n:
        raise SoftshapeError(
            f"{name} = {text!r}: got {len(vals)} value(s), the robot has {n} chamber(s)"
        )
    return np.asarray(vals) * 1e3


def motive_types(text: str) -> tuple[str, ...]:
    """``--motive-types``: comma-separated Motive column types (``Marker``, ``Rigid Body``...).

    Raises
    ------
    SoftshapeError
        An empty list.
    """
    types = tuple(t.strip() for t in text.split(",") if t.strip())
    if not types:
        raise SoftshapeError(
            f"--motive-types = {text!r}: expected comma-separated Motive column types (e.g. "
            "Marker, 'Rigid Body Marker', 'Rigid Body')"
        )
    return types
