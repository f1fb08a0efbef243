"""softshape.mechanics: rod statics of pressurised soft robots (Kirchhoff rod, dead loads)."""

from .contact import Contact, ContactSolution, solve_contact_statics
from .loads import Loads, PointLoad
from .obstacles import Cylinder, Obstacle, Plane, Prism, Sphere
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
    "Contact",
    "ContactSolution",
    "Cylinder",
    "Loads",
    "Obstacle",
    "Plane",
    "PointLoad",
    "Prism",
    "RodChamber",
    "RodSection",
    "RodSolution",
    "RodSpec",
    "Sphere",
    "StationJacobians",
    "intrinsic_curvature",
    "solve_contact_statics",
    "solve_statics",
]
