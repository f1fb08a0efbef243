"""softshape: model-based shape control of soft continuum robots.

Pythagorean-hodograph (PH) curves of prescribed arc length combined with Kirchhoff /
Euler-Bernoulli rod statics of pressurised soft robots (the PH-EB method of Mbakop et al.,
IEEE RA-L 2021): forward models (pressures and loads to shapes) and inverse models (shapes to
pressures).

Importing softshape is cheap: the heavier parts (numba kernels, scipy, plotting, hardware)
load on first use.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it (imported on first access)
_LAZY = {
    "SoftshapeError": "softshape._validation",
    "Robot": "softshape.models.robot",
    "RobotDescription": "softshape.robots.robot",
    "RobotFileError": "softshape.robots.robot",
    "load_robot": "softshape.models.robot",
    "builtin_robot_names": "softshape.robots.files",
    "RodStatus": "softshape._status",
    "InverseStatus": "softshape._status",
    "SweepStatus": "softshape._status",
    "CalibrationStatus": "softshape._status",
    "GraspStatus": "softshape._status",
    "RunStatus": "softshape._status",
    "ContactStatus": "softshape._status",
    "ContactGraspStatus": "softshape._status",
    "PHQuintic": "softshape.curves",
    "PHSpline": "softshape.curves",
    "fit_ph": "softshape.curves",
    "FitResult": "softshape.curves",
    "CurveWarning": "softshape.curves",
    "InputWarning": "softshape.models.checks",
    "PressureUnitsWarning": "softshape.models.checks",
    "Loads": "softshape.mechanics.loads",
    "PointLoad": "softshape.mechanics.loads",
    "Sphere": "softshape.mechanics.obstacles",
    "Cylinder": "softshape.mechanics.obstacles",
    "Plane": "softshape.mechanics.obstacles",
    "Prism": "softshape.mechanics.obstacles",
    "Contact": "softshape.mechanics.contact",
    "Shape": "softshape.models.shape",
    "InverseResult": "softshape.models.inverse",
    "calibrate": "softshape.calibration",
    "CalibrationResult": "softshape.calibration",
}

__all__ = ["__version__", *sorted(_LAZY)]


_SUBPACKAGES = (
    "calibration",
    "cli",
    "control",
    "curves",
    "io",
    "mechanics",
    "models",
    "planning",
    "plotting",
    "robots",
    "sweeps",
)


def __getattr__(name: str) -> Any:
    if name in _SUBPACKAGES:
        return import_module(f"softshape.{name}")
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'softshape' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    # the public names only (not this module's own imports such as ``Any``)
    return sorted({*__all__, *_SUBPACKAGES})
