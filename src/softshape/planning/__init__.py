"""Grasp-shape planning: object contours (built-ins, photographs, images, depth maps, CSV) and
plans."""

from .contour import Contour, ContourError, contour_from_points
from .contour_readers import contour_from_csv, contour_from_depth, contour_from_image
from .objects import BUILTIN_OBJECTS, builtin_object
from .photo import PhotoContour, contour_from_photo

__all__ = [
    "BUILTIN_OBJECTS",
    "Contour",
    "ContourError",
    "PhotoContour",
    "builtin_object",
    "contour_from_csv",
    "contour_from_depth",
    "contour_from_image",
    "contour_from_photo",
    "contour_from_points",
]
