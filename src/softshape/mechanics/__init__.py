"""softshape.mechanics: rod statics of pressurised soft robots (Kirchhoff rod, dead loads)."""

from .loads import Loads, PointLoad
from .rod import (
    RodChamber,
    RodSection,
    RodSolution,
    RodSpec,
    StationJacobians,
    intrinsic_curvature,
    solve_statics,
)

__all__ = [
    "Loads",
    "PointLoad",
    "RodChamber",
    "RodSection",
    "RodSolution",
    "RodSpec",
    "StationJacobians",
    "intrinsic_curvature",
    "solve_statics",
]
