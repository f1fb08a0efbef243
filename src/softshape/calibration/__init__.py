"""softshape.calibration: identify a robot's parameters from measured marker shapes.

Read experiments (chamber pressures, payload, marker positions at known arc lengths) with
:func:`load_experiments`, fit the robot file's parameters (Young's modulus, chamber gains,
second moments, linear density) to them with :func:`calibrate` (bounded least squares on the
rod model, held-out split, standard errors and identifiability), write the calibrated robot
file with :func:`write_calibrated_robot` and look at the fit with :func:`plot_calibration`.
See ``docs/calibration.md``.

Importing this package is light: its modules (scipy, the rod solver, matplotlib) load on the
first access to one of the names below.
"""

from __future__ import annotations

from .._lazy import lazy_exports

# public name -> module of softshape.calibration that defines it (imported on first access)
_LAZY = {
    "CalibrationWarning": "experiments",
    "Experiment": "experiments",
    "ExperimentSet": "experiments",
    "check_experiments": "experiments",
    "load_experiments": "experiments",
    "write_experiments": "experiments",
    "PARAMETER_KINDS": "params",
    "CalibrationRefused": "plausible",
    "CalibrationResult": "result",
    "calibrate": "fit",
    "calibrate_from_folder": "fit",
    "model_marker_positions": "model",
    "noise_floor_m": "fit",
    "model_shapes": "report",
    "plot_calibration": "report",
    "reconstruct_shapes": "report",
    "dumps_toml": "writer",
    "robot_data": "writer",
    "write_calibrated_robot": "writer",
}

__all__ = sorted(_LAZY)


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
