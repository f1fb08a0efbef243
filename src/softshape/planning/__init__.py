"""Grasp-shape planning: object contours (built-ins, images, depth maps, CSV) and plans."""

from .contour import Contour, ContourError, contour_from_points
from .contour_readers import contour_from_csv, contour_from_depth, contour_from_image
from .objects import BUILTIN_OBJECTS, builtin_object

__all__ = [
    "BUILTIN_OBJECTS",
    "Contour",
    "ContourError",
    "builtin_object",
    "contour_from_csv",
    "contour_from_depth",
    "contour_from_image",
    "contour_from_points",
]
