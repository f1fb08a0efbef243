"""The controller's per-cycle CSV log: columns, crash-proof writer, reader."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError

__all__ = ["LOG_FLAGS", "CsvLog", "log_columns", "read_log"]

LOG_FLAGS = ("meas", "sat", "slew", "hold", "timeout", "miss", "vent", "stop", "error")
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


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a controller log CSV into columns (numbers as float arrays, text as str arrays)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise SoftshapeError(f"{path}: empty log")
    head, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, h in enumerate(head):
        col = [r[j] if j < len(r) else "" for r in body]
        if h in ("phase", "flags"):
            out[h] = np.array(col, dtype=str)
        else:
            out[h] = np.array([float(v) if v else math.nan for v in col])
    return out
