"""softshape.calibration: identify a robot's parameters from measured marker shapes.

Read experiments (chamber pressures, payload, marker positions at known arc lengths) with
:func:`load_experiments`, fit the robot file's parameters (Young's modulus, chamber gains,
second moments, linear density) to them with :func:`calibrate` (bounded least squares on the
rod model, held-out split, standard errors and identifiability), write the calibrated robot
file with :func:`write_calibrated_robot` and look at the fit with :func:`plot_calibration`.
See ``docs/calibration.md``.

Importing this package is light: scipy, the rod solver and matplotlib load on first use.
"""

from .experiments import (
    CalibrationWarning,
    Experiment,
    ExperimentSet,
    check_experiments,
    load_experiments,
    write_experiments,
)
from .fit import (
    PARAMETER_KINDS,
    CalibrationResult,
    calibrate,
    calibrate_from_folder,
    model_marker_positions,
    noise_floor_m,
)
from .report import model_shapes, plot_calibration, reconstruct_shapes
from .writer import dumps_toml, robot_data, write_calibrated_robot

__all__ = [
    "PARAMETER_KINDS",
    "CalibrationResult",
    "CalibrationWarning",
    "Experiment",
    "ExperimentSet",
    "calibrate",
    "calibrate_from_folder",
    "check_experiments",
    "dumps_toml",
    "load_experiments",
    "model_marker_positions",
    "model_shapes",
    "noise_floor_m",
    "plot_calibration",
    "reconstruct_shapes",
    "robot_data",
    "write_calibrated_robot",
    "write_experiments",
]
