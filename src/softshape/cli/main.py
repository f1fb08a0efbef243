"""The ``softshape`` command-line tool (argparse; each command in its own module)."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from importlib import import_module

from .. import __version__
from .._jit_notice import watch_compiles
from .._validation import SoftshapeError
from ._common import DefaultsHelpFormatter, negative_numbers_as_values
from ._output import cli_message, print_warning

# command name -> module in softshape.cli, ``cmd_`` + the name with ``_`` for ``-`` (each
# defines ``register(subparsers)``)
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
    "view-log",
    "app",
)


def build_parser(commands: Sequence[str] = _COMMANDS) -> argparse.ArgumentParser:
    """The argument parser of the ``softshape`` command.

    Parameters
    ----------
    commands : sequence of str, optional
        The commands to register (default: all). Each command's module imports what it
        needs (the models, scipy, numba...), so :func:`main` registers only the command
        being run.
    """
    parser = argparse.ArgumentParser(
        prog="softshape",
        description=(
            "Model-based shape control of soft continuum robots: PH curves of prescribed "
            "length + rod statics (the PH-EB method). SI inside; tables in mm and kPa."
        ),
    )
    parser.add_argument("--version", action="version", version=f"softshape {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in commands:
        import_module(f"softshape.cli.cmd_{name.replace('-', '_')}").register(sub)
    for p in sub.choices.values():
        p.formatter_class = DefaultsHelpFormatter  # --help names every option's default
    return parser


def describe_os_error(exc: OSError) -> str:
    """``"'out/a.csv': Permission denied"``: the path and the reason of a failed file access."""
    reason = exc.strerror or str(exc)
    paths = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
    if not paths:
        return reason
    return f"{' -> '.join(repr(f) for f in paths)}: {reason}"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 success, 1 failed solve, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # the command is the first argument not an option (the tool's own options take no value)
    first = next((a for a in argv if not a.startswith("-")), None)
    if first in _COMMANDS:
        commands: Sequence[str] = (first,)
    elif first is None and "--version" in argv:
        commands = ()
    else:
        commands = _COMMANDS
    parser = build_parser(commands)
    args = parser.parse_args(negative_numbers_as_values(argv))
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    watch_compiles()  # one line on stderr if numba compiles (an empty or stale cache)
    try:
        with warnings.catch_warnings():
            # every warning of a command: one line, no source path
            warnings.showwarning = lambda message, *_, **__: print_warning(args.command, message)
            return int(args.func(args) or 0)
    except SoftshapeError as exc:
        print(f"softshape {args.command}: error: {cli_message(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file the command reads or writes: never a traceback
        print(f"softshape {args.command}: error: {describe_os_error(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"softshape {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
