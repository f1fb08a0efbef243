"""Reading CSV tables with a header row: the one CSV reader of softshape's input files.

A table file is UTF-8 text (a byte-order mark is allowed); blank lines and lines whose first
non-blank character is ``#`` are skipped; the first remaining line is the header naming the
columns. :func:`read_csv_table` returns the header and the data rows with their line numbers
in the file, so that every message can name the file, the line and the column;
:meth:`CsvTable.numbers` reads numeric columns.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError

__all__ = ["CsvTable", "read_csv_table", "read_text"]

_DELIMITERS = (",", ";", "\t")


def read_text(path: str | Path, *, label: str | None = None, error: type[Exception]) -> str:
    """The text of a UTF-8 file, or ``error`` naming it (not found, not text, unreadable).

    Parameters
    ----------
    path : str or Path
    label : str, optional
        How messages name the file (default: its path).
    error : type of Exception
        Raised with the message.
    """
    p = Path(path)
    what = str(p) if label is None else label
    try:
        return p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error(f"{what}: file not found") from None
    except UnicodeDecodeError:
        raise error(f"{what}: not a UTF-8 text file") from None
    except OSError as exc:
        raise error(f"{what}: cannot read ({exc.strerror or exc})") from None


@dataclass(frozen=True)
class CsvTable:
    """A CSV table: header and data rows, cells stripped of surrounding blanks.

    Attributes
    ----------
    label : str
        How messages name the file.
    header : tuple of str
        Column names (lower case unless read with ``lower=False``).
    header_line : int
        Line number of the header in the file (1-based).
    header_text : str
        The header line as written.
    lines : tuple of int
        Line number of each data row.
    rows : tuple of tuple of str
        The data rows (possibly shorter or longer than the header).
    error : type of Exception
        What :meth:`numbers` raises.
    """

    label: str
    header: tuple[str, ...]
    header_line: int
    header_text: str
    lines: tuple[int, ...]
    rows: tuple[tuple[str, ...], ...]
    error: type[Exception] = SoftshapeError

    @property
    def n_rows(self) -> int:
        return len(self.rows)

    def numbers(self, columns: Sequence[str], *, blank: float | None = None) -> np.ndarray:
        """Finite numbers of the named columns, shape ``(n_rows, len(columns))``.

        Parameters
        ----------
        columns : sequence of str
            Column names, as in :attr:`header`.
        blank : float, optional
            Value of an empty or missing cell (e.g. NaN for an occluded marker); by default
            such a cell is an error.

        Raises
        ------
        error
            A missing column, a missing cell, a non-number or a non-finite number: naming
            the file, the line and the column.
        """
        idx = []
        for c in columns:
            if c not in self.header:
                raise self.error(f"{self.label}: no column {c!r} (columns: {list(self.header)})")
            idx.append(self.header.index(c))
        out = np.empty((len(self.rows), len(idx)))
        for r, (line, row) in enumerate(zip(self.lines, self.rows, strict=True)):
            for k, (ci, cname) in enumerate(zip(idx, columns, strict=True)):
                cell = row[ci] if ci < len(row) else ""
                if cell == "":
                    if blank is None:
                        raise self.error(f"{self.label}: line {line}: no value for {cname}")
                    out[r, k] = blank
                    continue
                try:
                    v = float(cell)
                except ValueError:
                    raise self.error(
                        f"{self.label}: line {line}: {cname} = {cell!r} is not a number"
                    ) from None
                if not math.isfinite(v):
                    raise self.error(f"{self.label}: line {line}: {cname} = {cell!r} is not finite")
                out[r, k] = v
        return out


def read_csv_table(
    path: str | Path,
    *,
    label: str | None = None,
    error: type[Exception] = SoftshapeError,
    delimiter: str | None = ",",
    lower: bool = True,
    unique_columns: bool = False,
    expected_header: str = "row",
) -> CsvTable:
    """Read a CSV table with a header row.

    Parameters
    ----------
    path : str or Path
        The file.
    label : str, optional
        How messages name the file (default: its path).
    error : type of Exception, optional
        Exception class of every message (default :class:`SoftshapeError`).
    delimiter : str or None, optional
        Cell separator; ``None`` detects ``,``, ``;`` or a tab from the header line.
    lower : bool, optional
        Lower-case the column names (default True).
    unique_columns : bool, optional
        Refuse a header naming a column twice.
    expected_header : str, optional
        What the header should hold, for the message about an empty file.

    Raises
    ------
    error
        Unreadable file, no header, a repeated column (with ``unique_columns``).
    """
    what = str(Path(path)) if label is None else label
    text = read_text(path, label=what, error=error)
    kept = [
        (k, ln)
        for k, ln in enumerate(text.splitlines(), start=1)
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not kept:
        raise error(f"{what}: empty file (expected a header {expected_header})")
    head_line, head_text = kept[0]
    if delimiter is None:
        delimiter = next((d for d in _DELIMITERS if d in head_text), ",")
    parsed = [next(csv.reader([ln], delimiter=delimiter), []) for _, ln in kept]
    header = tuple((c.strip().lower() if lower else c.strip()) for c in parsed[0])
    if unique_columns:
        dup = sorted({h for h in header if header.count(h) > 1})
        if dup:
            raise error(f"{what}: column(s) {dup} appear more than once")
    body = [
        (k, tuple(c.strip() for c in row))
        for (k, _), row in zip(kept[1:], parsed[1:], strict=True)
        if any(c.strip() for c in row)
    ]
    return CsvTable(
        label=what,
        header=header,
        header_line=head_line,
        header_text=head_text,
        lines=tuple(k for k, _ in body),
        rows=tuple(r for _, r in body),
        error=error,
    )
