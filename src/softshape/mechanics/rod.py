"""Static Kirchhoff rod solver for pressurised multi-section soft robots (public module).

An inextensible, unshearable Kirchhoff rod clamped at its base, with pressure chambers and dead
loads; the model and the method are described in ``docs/rod.md``. The implementation is split
into the rod description (:mod:`._spec`), the station interpolator (:mod:`._stations`), the
loaded grid (:mod:`._grid`), the solver (:mod:`._solver`) and its compiled kernels
(:mod:`._rod_kernels`); this module re-exports the public names.
"""

from __future__ import annotations

from ._rod_kernels import RodKernels
from ._solver import RodSolution, solve_statics
from ._spec import RodChamber, RodSection, RodSpec, intrinsic_curvature
from ._stations import StationCurveMixin, StationJacobians

__all__ = [
    "RodChamber",
    "RodKernels",
    "RodSection",
    "RodSolution",
    "RodSpec",
    "StationCurveMixin",
    "StationJacobians",
    "intrinsic_curvature",
    "solve_statics",
]
