"""Shared output helpers of the CLI: rich tables in human units, JSON."""

from __future__ import annotations

import json
import math
import shutil
import sys
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table
from rich.text import Text


def console() -> Console:
    # wide enough for the unit-carrying headers when the output is piped or logged
    width = None if sys.stdout.isatty() else max(120, shutil.get_terminal_size().columns)
    return Console(highlight=False, width=width)


def table(title: str, columns: list[str], rows: list[list[str]]) -> Table:
    # Text objects: square brackets in units ("[mm]") are not rich markup
    t = Table(title=Text(title), title_justify="left")
    for i, c in enumerate(columns):
        t.add_column(Text(c), justify="left" if i == 0 else "right")
    for r in rows:
        t.add_row(*(Text(x) for x in r))
    return t


def fmt(x: float, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, no scientific notation for ordinary sizes."""
    if abs(x) < 1e-9:
        return "0"  # round-off of exact zeros (e.g. out-of-plane coordinates)
    if not math.isfinite(x):
        return f"{x:g}"
    mag = abs(x)
    if 1e-3 <= mag < 1e6:
        decimals = max(0, digits - 1 - math.floor(math.log10(mag)))
        return f"{x:.{decimals}f}"
    return f"{x:.{digits - 1}e}"


def _default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dump_json(obj: Any) -> str:
    return json.dumps(obj, default=_default, indent=2)
