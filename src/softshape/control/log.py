"""The controller's per-cycle CSV log: columns, crash-proof writer, reader."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError
from ..io._csv import CsvTable, read_csv_table

__all__ = ["LOG_FLAGS", "CsvLog", "log_columns", "read_log"]

LOG_FLAGS = (
    "meas",
    "reject",
    "sat",
    "slew",
    "hold",
    "timeout",
    "miss",
    "vent",
    "stop",
    "error",
)
"""Flags of the log's ``flags`` column."""


def log_columns(chamber_names: list[str]) -> list[str]:
    """Column names of a log for chambers named ``chamber_names``."""
    return (
        ["cycle", "time_s", "traj_s", "phase"]
        + [f"cmd_{nm}_pa" for nm in chamber_names]
        + [f"meas_{nm}_pa" for nm in chamber_names]
        + ["latency_s", "rtt_s", "sme_m", "sme_true_m", "flags"]
    )


class CsvLog:
    """Incremental CSV writer: every row is flushed to the OS when written (a crash of the
    process, even ``kill -9``, loses no written row).

    Parameters
    ----------
    path : str or Path
    chamber_names : list of str
        One per chamber (the ``cmd_*`` and ``meas_*`` columns).
    """

    def __init__(self, path: str | Path, chamber_names: list[str]) -> None:
        self.path = Path(path)
        n = len(chamber_names)
        self._fh = open(self.path, "w", encoding="utf-8", newline="")
        self._fh.write(",".join(log_columns(chamber_names)) + "\n")
        self._fh.flush()
        self._fmt = "%d,%.6f,%.6f,%s," + ",".join(["%.1f"] * (2 * n)) + ",%.4e,%.4e,%.5e,%.5e,%s\n"

    def row(self, values: tuple) -> None:
        """Write one row: cycle, time, trajectory time, phase, commands, measurements,
        latency, round-trip time, SME (sensor), SME (plant), flags."""
        self._fh.write(self._fmt % values)
        self._fh.flush()

    def close(self) -> None:
        """Flush, sync to disk and close (idempotent)."""
        if self._fh.closed:
            return
        try:
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except (OSError, ValueError):
            pass
        self._fh.close()


_TEXT_COLUMNS = ("phase", "flags")


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a controller log CSV into columns.

    Returns
    -------
    dict of str to ndarray
        One array per column, shape ``(n_rows,)``: text for ``phase`` and ``flags``, floats
        for the others (``nan`` as written, an empty or missing cell is NaN).

    Raises
    ------
    SoftshapeError
        A missing, unreadable or empty file; a numeric cell that is no number (naming the line
        and the column).
    """
    tab = read_csv_table(path, label=f"log {path}", lower=False, expected_header="row")
    out: dict[str, np.ndarray] = {}
    for j, h in enumerate(tab.header):
        col = [r[j] if j < len(r) else "" for r in tab.rows]
        out[h] = np.array(col, dtype=str) if h in _TEXT_COLUMNS else _log_numbers(tab, h, col)
    return out


def _log_numbers(tab: CsvTable, name: str, cells: list[str]) -> np.ndarray:
    try:
        return np.array([float(v) if v else math.nan for v in cells])
    except ValueError:
        k, v = next((k, v) for k, v in enumerate(cells) if v and not _is_float(v))
        raise SoftshapeError(
            f"{tab.label}: line {tab.lines[k]}: {name} = {v!r} is not a number"
        ) from None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
