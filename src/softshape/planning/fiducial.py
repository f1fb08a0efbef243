"""Image scale from a printed fiducial marker of known size (ArUco / AprilTag, OpenCV).

OpenCV (``opencv-python-headless``, the ``fiducial`` extra) is imported only when a marker is
looked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softshape._validation import as_finite_float, optional_import

from .contour import ContourError

__all__ = ["MARKER_DICTIONARIES", "Marker", "find_marker"]

#: Marker families tried, in this order (OpenCV's predefined dictionary names).
MARKER_DICTIONARIES = (
    "DICT_4X4_50",
    "DICT_5X5_100",
    "DICT_6X6_250",
    "DICT_APRILTAG_36h11",
)


@dataclass(frozen=True)
class Marker:
    """A detected fiducial marker and the scale it gives.

    Attributes
    ----------
    dictionary : str
        OpenCV dictionary name (e.g. ``"DICT_4X4_50"``).
    marker_id : int
    corners_px : ndarray, shape (4, 2)
        Outer corners ``(x, y)`` in original-image pixels (x the column, y the row).
    side_px : float
        Mean side length [px].
    mm_per_px : float
        ``marker_mm / side_px`` [mm/px].
    """

    dictionary: str
    marker_id: int
    corners_px: np.ndarray
    side_px: float
    mm_per_px: float

    def describe(self, marker_mm: float) -> str:
        return (
            f"scale {self.mm_per_px:.4g} mm/px from marker {self.marker_id} "
            f"({self.dictionary.removeprefix('DICT_')}): {marker_mm:g} mm = {self.side_px:.1f} px"
        )


def _gray_u8(rgb: np.ndarray) -> np.ndarray:
    g = 0.299 * rgb[:, :, 0] + 0.587 * rgb[:, :, 1] + 0.114 * rgb[:, :, 2]
    return np.clip(np.rint(g * 255.0), 0, 255).astype(np.uint8)


def find_marker(rgb: np.ndarray, *, marker_mm: float, label: str = "the image") -> Marker:
    """Detect one fiducial marker and return the scale it gives.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3)
        The photograph, float RGB in [0, 1].
    marker_mm : float
        The printed marker's side (outer black square) [mm], positive.
    label : str
        How messages name the image.

    Raises
    ------
    ContourError
        No marker of the families in :data:`MARKER_DICTIONARIES` found, or several markers
        whose sizes disagree by more than 2 %.
    ImportError
        OpenCV is not installed (``pip install 'softshape[fiducial]'``).
    """
    side_mm = as_finite_float(marker_mm, "marker_mm", unit="mm", positive=True)
    cv2 = optional_import(
        "cv2", extra="fiducial", package="opencv-python-headless", purpose="fiducial markers"
    )
    gray = _gray_u8(rgb)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    for name in MARKER_DICTIONARIES:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        corners, ids, _ = cv2.aruco.ArucoDetector(d, params).detectMarkers(gray)
        if ids is None or len(ids) == 0:
            continue
        sides = []
        for c in corners:
            q = np.asarray(c, dtype=float).reshape(4, 2)
            sides.append(float(np.mean(np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1))))
        if max(sides) > 1.02 * min(sides):
            raise ContourError(
                f"{len(sides)} {name.removeprefix('DICT_')} markers in {label} with sides "
                f"{', '.join(f'{s:.1f}' for s in sides)} px: they disagree by more than 2 %; "
                "keep one marker in view (or markers of one size, in the object's plane)"
            )
        side = float(np.mean(sides))
        q = np.asarray(corners[0], dtype=float).reshape(4, 2)
        return Marker(name, int(np.asarray(ids).ravel()[0]), q, side, side_mm / side)
    raise ContourError(
        f"no fiducial marker found in {label} (looked for ArUco 4x4, 5x5, 6x6 and AprilTag "
        "36h11): print one with a white margin, keep it flat in the object's plane and in "
        "focus, or give --mm-per-px"
    )
