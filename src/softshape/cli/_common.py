"""Options shared by the commands: robot, loads, pressures in kPa; defaults in --help."""

from __future__ import annotations

import argparse
import copy
import re
import textwrap
from collections.abc import Sequence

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

    def _split_lines(self, text: str, width: int) -> list[str]:
        # never break inside a hyphenated word ("ph-eb", "--allow-short")
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


#: a value that starts with a negative number: "-10,20", "-5", "-0.5e3"
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)")


def negative_numbers_as_values(argv: Sequence[str]) -> list[str]:
    """``--pressure-kpa -10,20`` -> ``--pressure-kpa=-10,20``: negative values of options.

    argparse reads ``-10,20`` as an unknown option (it takes only plain numbers such as
    ``-10`` for values); a long option followed by a negative number is joined to it with
    ``=``, which argparse reads as the option's value.
    """
    out: list[str] = []
    for a in argv:
        prev = out[-1] if out else ""
        if _NEGATIVE_VALUE.match(a) and prev.startswith("--") and "=" not in prev:
            out[-1] = f"{prev}={a}"
        else:
            out.append(a)
    return out


def int_at_least(minimum: int):
    """An argparse ``type``: an integer ``>= minimum``, else a usage error naming the minimum.

    ``--points 1`` -> ``argument --points: 1 is below the minimum, 2`` (exit 2).
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} is below the minimum, {minimum}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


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


def loads_line(loads, args: argparse.Namespace) -> str:
    """``"loads: gravity (0, -9.81, 0) m/s^2 (self weight)"``: the loads of the load options."""
    return "loads: " + describe_loads(loads, payload_kg=args.payload_kg, scenario=args.scenario)


def loads_from_args(robot, args: argparse.Namespace):
    """Loads from ``--payload-kg``, ``--scenario``, ``--no-gravity``/``--gravity``."""
    if hasattr(args, "no_gravity"):
        gravity = not args.no_gravity
    else:
        gravity = bool(getattr(args, "gravity", True))
    # a payload keeps its weight (under the robot's gravity) even without self weight
    return robot.loads(scenario=args.scenario, payload_kg=args.payload_kg, gravity=gravity)


def describe_loads(loads, *, payload_kg: float = 0.0, scenario: str | None = None) -> str:
    """The loads a command applied, in words: ``"gravity (0, -9.81, 0) m/s^2 (self weight),
    tip force (0, -1.962, 0) N (payload 0.2 kg)"``, or ``"none"``."""

    def vec(v) -> str:
        return "(" + ", ".join(f"{x:.4g}" if abs(x) > 1e-12 else "0" for x in v) + ")"

    parts = []
    g = np.zeros(3) if loads.gravity is None else np.asarray(loads.gravity)
    if np.any(g != 0.0):
        parts.append(f"gravity {vec(g)} m/s^2 (self weight)")
    else:
        parts.append("no self weight")
    if np.any(np.asarray(loads.tip_force) != 0.0):
        mass = f" (payload {payload_kg:g} kg)" if payload_kg > 0 else ""
        parts.append(f"tip force {vec(loads.tip_force)} N{mass}")
    if np.any(np.asarray(loads.tip_moment) != 0.0):
        parts.append(f"tip moment {vec(loads.tip_moment)} N m")
    if loads.point_loads:
        parts.append(f"{len(loads.point_loads)} point load(s)")
    if scenario is not None:
        parts.append(f"load case {scenario!r} of the robot file")
    if len(parts) == 1 and parts[0] == "no self weight":
        return "none"
    return ", ".join(parts)


def loads_json(loads) -> dict:
    """The loads in SI for ``--json``: gravity [m/s^2], tip force [N], tip moment [N m]."""
    g = np.zeros(3) if loads.gravity is None else np.asarray(loads.gravity)
    return {
        "gravity_m_s2": g,
        "tip_force_n": np.asarray(loads.tip_force),
        "tip_moment_nm": np.asarray(loads.tip_moment),
    }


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
