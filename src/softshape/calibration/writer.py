"""Calibrated robot description files: the robot's file with the fitted values and a
``[calibration]`` table.

The calibrated robot's data is the original robot file (re-read from its source, so that its
keys and layout are kept) with the fitted values written in
(:func:`softshape.robots.scaled_robot_data`) and the ``[calibration]`` table added; it is
validated and written by :func:`softshape.robots.write_robot_file`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..robots.files import dumps_toml, robot_data, write_robot_file

if TYPE_CHECKING:  # pragma: no cover
    from .result import CalibrationResult

# dumps_toml and robot_data live in softshape.robots; softshape.calibration re-exports them
__all__ = ["dumps_toml", "robot_data", "write_calibrated_robot"]


def _header(data: dict) -> str:
    cal = data.get("calibration", {})
    return (
        f"{data.get('name', 'robot')}: calibrated by softshape {cal.get('softshape_version', '')}"
        f" on {cal.get('date', '')}\n"
        f"from {cal.get('n_experiments', '?')} experiment(s) in {cal.get('data', '?')!s}; "
        "see the [calibration] table"
    )


def write_calibrated_robot(result: CalibrationResult, path: str | Path) -> Path:
    """Write the calibrated robot description file of a calibration.

    Parameters
    ----------
    result : CalibrationResult
        The result of :func:`softshape.calibration.calibrate`.
    path : str or Path
        Output ``.toml`` file (parent folders are created).

    Returns
    -------
    Path
        The file written; ``softshape.load_robot(path)`` loads it back.

    Raises
    ------
    SoftshapeError
        ``path`` is a folder, or the data would not load back (nothing is written then).
    """
    data = result.robot_data
    return write_robot_file(data, path, header=_header(data))
