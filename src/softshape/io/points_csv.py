"""Point lists as CSV files with the unit in the column names (``x_mm,y_mm,z_mm`` or ``x_m,...``).

Reading accepts either unit (and 2D files with ``x,y`` columns only when asked); writing uses
millimetres by default, the unit of people. Extra columns (e.g. ``s_mm``) are allowed and
ignored unless requested.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError, as_int
from ._csv import read_csv_table

__all__ = ["PointsFileError", "read_points_csv", "write_points_csv"]

_SCALE = {"m": 1.0, "mm": 1e-3}


class PointsFileError(SoftshapeError):
    """A point-list CSV file is missing, unreadable or malformed."""


def read_points_csv(path: str | Path, *, dims: int = 3) -> np.ndarray:
    """Read points from a CSV file whose header names the unit.

    Parameters
    ----------
    path : path
        CSV file with a header row containing ``x_mm, y_mm[, z_mm]`` or ``x_m, y_m[, z_m]``.
    dims : {2, 3}
        Number of coordinates. A 3D read of a file with only ``x, y`` columns is an error.

    Returns
    -------
    ndarray, shape (N, dims)
        Points in metres.
    """
    dims = as_int(dims, "dims", minimum=2, maximum=3)
    table = read_csv_table(
        path, error=PointsFileError, expected_header="x_mm,y_mm,z_mm (or x_m,...)"
    )
    axes = "xyz"[:dims]
    unit = next((u for u in ("mm", "m") if all(f"{a}_{u}" in table.header for a in axes)), None)
    if unit is None:
        want = ",".join(f"{a}_mm" for a in axes)
        raise PointsFileError(
            f"{table.label}: header {list(table.header)} lacks the columns {want} (or the same "
            "with _m): the unit must be in the column names"
        )
    data = table.numbers([f"{a}_{unit}" for a in axes])
    if len(data) < 2:
        raise PointsFileError(f"{table.label}: {len(data)} point(s): expected at least 2")
    return data * _SCALE[unit]


def write_points_csv(
    path: str | Path,
    points_m: np.ndarray,
    *,
    unit: str = "mm",
    s_m: np.ndarray | None = None,
) -> None:
    """Write ``(N, 3)`` points [m] as CSV in ``unit`` ("mm" or "m"), optionally with arc length."""
    if unit not in _SCALE:
        raise SoftshapeError(f"unit = {unit!r}: expected 'mm' or 'm'")
    pts = np.asarray(points_m, dtype=float)
    k = 1.0 / _SCALE[unit]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        head = [f"x_{unit}", f"y_{unit}", f"z_{unit}"]
        if s_m is not None:
            head = [f"s_{unit}", *head]
        w.writerow(head)
        for i, q in enumerate(pts):
            row = [f"{v * k:.9g}" for v in q]
            if s_m is not None:
                row = [f"{float(s_m[i]) * k:.9g}", *row]
            w.writerow(row)
