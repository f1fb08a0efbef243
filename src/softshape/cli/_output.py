"""Shared output helpers of the CLI: output paths, rich tables in human units, JSON."""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table
from rich.text import Text

from .._validation import SoftshapeError


def output_file(path: str | Path, *, option: str) -> Path:
    """The path of an output file, its missing parent folders created.

    Every output option of every command (``--out``, ``--plot``, ``--log``) goes through
    this: a file in a folder that does not exist yet is written there, the folders made.

    Parameters
    ----------
    path : str or Path
        The file to write.
    option : str
        The option that named it (``"--out"``), for the message.

    Raises
    ------
    SoftshapeError
        ``path`` is an existing folder, or a parent folder cannot be made (a file of that
        name, no permission).
    """
    p = Path(path)
    if p.is_dir():
        raise SoftshapeError(f"{option} = {str(path)!r}: is a folder, expected a file name")
    _make_folder(p.parent, option=option, given=path)
    return p


def output_folder(path: str | Path, *, option: str) -> Path:
    """An output folder (``demo --out``, ``validate --out``), made with its parents."""
    p = Path(path)
    _make_folder(p, option=option, given=path)
    return p


def _make_folder(folder: Path, *, option: str, given: str | Path) -> None:
    # the nearest existing ancestor must be a folder: say which file is in the way
    existing = next((q for q in (folder, *folder.parents) if q.exists()), None)
    if existing is not None and not existing.is_dir():
        raise SoftshapeError(
            f"{option} = {str(given)!r}: cannot make folder {str(folder)!r}: "
            f"{str(existing)!r} is a file"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SoftshapeError(
            f"{option} = {str(given)!r}: cannot make folder {str(folder)!r}: {exc.strerror or exc}"
        ) from None


#: the library's keyword wording -> the command line's options (messages the CLI prints)
_CLI_WORDING = (
    ("overwrite=True", "--overwrite"),
    ("method='optimal'", "--method optimal"),
    ("allow_short=True", "--allow-short"),
    ("scheduler='tcp://host:8786'", "--scheduler tcp://host:8786"),
)


def cli_message(text: object) -> str:
    """A library message in the words of the command line.

    The library speaks to Python callers (``"method='optimal' may do better"``); every
    message the CLI prints (errors, warnings, result messages, notes) goes through this, so
    that it names the option instead (``"--method optimal may do better"``).
    """
    out = str(text)
    for python, option in _CLI_WORDING:
        out = out.replace(python, option)
    return out


def print_warning(command: str, text: object) -> None:
    """One clean line on stderr: ``softshape forward: warning: ...`` (no source path)."""
    print(f"softshape {command}: warning: {cli_message(text)}", file=sys.stderr)


def console() -> Console:
    # wide enough for the unit-carrying headers when the output is piped or logged
    width = None if sys.stdout.isatty() else max(120, shutil.get_terminal_size().columns)
    return Console(highlight=False, width=width)


def table(title: str, columns: list[str], rows: list[list[str]]) -> Table:
    """A table of ``rows`` under ``columns``: every column but the first (row labels) is named.

    Raises
    ------
    ValueError
        A column after the first has an empty header (a status column must say it is one).
    """
    unnamed = [i + 1 for i, c in enumerate(columns) if i > 0 and not c.strip()]
    if unnamed:
        raise ValueError(f"table {title!r}: column(s) {unnamed} have no header")
    # Text objects: square brackets in units ("[mm]") are not rich markup
    t = Table(title=Text(title), title_justify="left")
    for i, c in enumerate(columns):
        t.add_column(Text(c), justify="left" if i == 0 else "right")
    for r in rows:
        t.add_row(*(Text(x) for x in r))
    return t


def fmt(x: float, digits: int = 4, *, flush_below: float = 1e-9) -> str:
    """A number with ``digits`` significant digits, no scientific notation for ordinary sizes.

    Magnitudes below ``flush_below`` print as ``"0"``: the round-off of exact zeros (e.g.
    out-of-plane coordinates in mm). Pass ``0.0`` for values that are small by nature
    (relative errors, residuals), which then keep their digits.
    """
    if abs(x) < flush_below or x == 0:
        return "0"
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


def direction_deg(a) -> float:
    """The direction of a planar vector ``a`` (2+,) as an angle in [0, 360) degrees."""
    return math.degrees(math.atan2(float(a[1]), float(a[0]))) % 360.0
