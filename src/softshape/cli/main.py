"""The ``softshape`` command-line tool (argparse; each command in its own module)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from .._validation import SoftshapeError

# command name -> module in softshape.cli (each defines ``register(subparsers)``)
_COMMANDS = (
    "demo",
    "robots",
    "forward",
    "inverse",
    "grasp",
    "calibrate",
    "sweep",
    "validate",
    "bench",
    "run",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``softshape`` command."""
    from importlib import import_module

    parser = argparse.ArgumentParser(
        prog="softshape",
        description=(
            "Model-based shape control of soft continuum robots: PH curves of prescribed "
            "length + rod statics (the PH-EB method). SI inside; tables in mm and kPa."
        ),
    )
    parser.add_argument("--version", action="version", version=f"softshape {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        import_module(f"softshape.cli.cmd_{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 1 failed solve, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except SoftshapeError as exc:
        print(f"softshape {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"softshape {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
