"""softshape.curves: PH quintics of prescribed arc length, PH splines and fitting."""

from . import quaternion
from .angles import (
    PLANAR_CANDIDATES,
    canonical_frame,
    family_coefficients,
    family_energy,
    optimal_angles,
    planar_candidates,
)
from .fit import FitResult, FitStatus, fit_ph
from .ph_quintic import CurveWarning, PHQuintic
from .ph_spline import PHSpline
from .quaternion import (
    conjugate,
    exp_i,
    from_hopf,
    hodograph_from_coefficients,
    i_product,
    matrix_from_quaternion,
    multiply,
    polynomial_from_coefficients,
    quaternion_from_matrix,
    rotate,
    to_hopf,
)

__all__ = [
    "PLANAR_CANDIDATES",
    "CurveWarning",
    "FitResult",
    "FitStatus",
    "PHQuintic",
    "PHSpline",
    "canonical_frame",
    "conjugate",
    "exp_i",
    "family_coefficients",
    "family_energy",
    "fit_ph",
    "from_hopf",
    "hodograph_from_coefficients",
    "i_product",
    "matrix_from_quaternion",
    "multiply",
    "optimal_angles",
    "planar_candidates",
    "polynomial_from_coefficients",
    "quaternion",
    "quaternion_from_matrix",
    "rotate",
    "to_hopf",
]
