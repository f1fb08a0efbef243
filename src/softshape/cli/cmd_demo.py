"""``softshape demo``: the main job on the built-in robots, with no argument."""

from __future__ import annotations

import argparse

from ._output import console


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="run the paper's pipeline on the built-in robots (no argument needed)"
    )
    p.add_argument("--out", default=None, help="folder for figures (default: none written)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..robots import builtin_robot_names, load_robot
    from .cmd_robots import show

    con = console()
    con.rule("softshape demo: the built-in robots")
    for name in builtin_robot_names():
        show(load_robot(name))
        con.print()
    return 0
