"""Object contours read from files: a CSV of points, a silhouette image, a depth map.

* :func:`contour_from_csv`: ordered points, columns ``x_mm,y_mm`` or ``x_m,y_m``;
* :func:`contour_from_image`: a silhouette image (Otsu threshold, object lighter or darker
  than the background);
* :func:`contour_from_depth`: a depth map from a 3D camera (16-bit PNG in millimetres or
  ``.npy``; the object is what lies in a depth window).

Each gives a validated :class:`softshape.planning.contour.Contour`. The image functions need
scikit-image (the ``vision`` extra: ``pip install 'softshape[vision]'``); it is imported only
when they are called.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from softshape._validation import SoftshapeError, as_array, optional_import
from softshape.io._csv import read_csv_table

from .contour import (
    Contour,
    ContourError,
    as_contour_float,
    check_size,
    contour_from_points,
    normalise_polygon,
    signed_area,
)

__all__ = ["MIN_OBJECT_PX", "contour_from_csv", "contour_from_depth", "contour_from_image"]

#: Fewest pixels an object may span in an image (largest side of its bounding box).
MIN_OBJECT_PX = 3


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------
_CSV_COLUMNS = {"mm": ("x_mm", "y_mm"), "m": ("x_m", "y_m")}


def contour_from_csv(
    path: str | Path, *, name: str | None = None, spacing_m: float | None = None
) -> Contour:
    """Contour from a CSV file of ordered points.

    The first non-blank line not starting with ``#`` is a header naming the columns: either
    ``x_mm`` and ``y_mm`` or ``x_m`` and ``y_m`` (case-insensitive; other columns are
    ignored). Separator ``,`` (or ``;`` or a tab, detected from the header).

    Parameters
    ----------
    path : str or Path
        CSV file.
    name : str, optional
        Object name; default: the file's stem.
    spacing_m : float, optional
        Resample uniformly at this spacing [m]; default: keep the points.

    Raises
    ------
    ContourError
        Unreadable file, no header, missing or ambiguous columns, a non-numeric value, or any
        error of :func:`contour_from_points`; the message names the file (and the line).
    """
    path = Path(path)
    table = read_csv_table(
        path,
        label=f"contour CSV {path}",
        error=ContourError,
        delimiter=None,
        expected_header="x_mm,y_mm or x_m,y_m",
    )
    header = list(table.header)
    if all(_is_number(h) for h in header):
        raise ContourError(
            f"contour CSV {path}: line {table.header_line} is not a header "
            f"({table.header_text.strip()!r}); the first line must name the columns: "
            "x_mm,y_mm or x_m,y_m"
        )
    found = [u for u, cols in _CSV_COLUMNS.items() if all(c in header for c in cols)]
    if len(found) != 1:
        what = "both x_mm,y_mm and x_m,y_m" if found else f"columns {header}"
        raise ContourError(
            f"contour CSV {path}: header has {what}; expected exactly one of the column pairs "
            "x_mm,y_mm or x_m,y_m"
        )
    units = found[0]
    pts = table.numbers(_CSV_COLUMNS[units])
    if len(pts) < 3:
        raise ContourError(
            f"contour CSV {path}: {len(pts)} point row(s): a contour needs at least 3"
        )
    _check_closed(np.asarray(pts, dtype=float), path, units)
    try:
        return contour_from_points(
            pts,
            units=units,
            name=path.stem if name is None else name,
            source=f"csv:{path}",
            spacing_m=spacing_m,
        )
    except ContourError as exc:
        raise ContourError(f"contour CSV {path}: {exc}") from None


def _check_closed(pts: np.ndarray, path: Path, units: str) -> None:
    """An outline whose closing gap dwarfs its spacing is an open curve: say so."""
    if len(pts) < 4 or np.array_equal(pts[0], pts[-1]):
        return  # a repeated first point closes the outline explicitly
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    gap = float(np.linalg.norm(pts[-1] - pts[0]))
    med = float(np.median(seg[seg > 0])) if np.any(seg > 0) else 0.0
    if med > 0 and gap > 3 * med and gap > 0.25 * (seg.sum() + gap):
        raise ContourError(
            f"contour CSV {path}: the points do not come back to the start: the gap from the "
            f"last point to the first is {gap:.4g} {units}, {gap / med:.0f} times the median "
            "spacing, so this looks like an open curve; give the object's closed outline (or "
            "repeat the first point at the end to close it with a straight edge)"
        )


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


# --------------------------------------------------------------------------------------------
# images and depth maps (scikit-image, imported lazily)
# --------------------------------------------------------------------------------------------


def _skimage() -> Any:
    """scikit-image with the submodules used here, or an ImportError naming the extra."""
    for sub in ("color", "filters", "io", "measure"):
        optional_import(
            f"skimage.{sub}",
            extra="vision",
            package="scikit-image",
            purpose="contours from images and depth maps",
        )
    return optional_import("skimage", extra="vision", package="scikit-image")


def _read_array(path_or_array: Any, what: str) -> tuple[np.ndarray, str]:
    """Load an image/depth file (or take an array); return it and a label for messages."""
    if isinstance(path_or_array, str | Path):
        path = Path(path_or_array)
        label = str(path)
        if path.is_dir():
            raise ContourError(f"{what} {label}: is a directory, expected an image file")
        if not path.is_file():
            raise ContourError(f"{what} {label}: file not found")
        if path.suffix.lower() == ".npy":
            try:
                arr = np.load(path, allow_pickle=False)
            except (OSError, ValueError) as exc:
                raise ContourError(f"{what} {label}: cannot read as .npy ({exc})") from None
        else:
            sk = _skimage()
            try:
                with warnings.catch_warnings():  # imageio's legacy plugins, tried on junk files
                    warnings.simplefilter("ignore", DeprecationWarning)
                    arr = sk.io.imread(str(path))
            except Exception:  # imageio raises many types for corrupt/unknown files
                head = path.read_bytes()[:8]
                raise ContourError(
                    f"{what} {label}: cannot read as an image ({path.stat().st_size} bytes, "
                    f"starting {head!r}): expected a PNG, JPEG, TIFF or BMP file, or a .npy "
                    "array"
                ) from None
        return np.asarray(arr), label
    return np.asarray(path_or_array), "the array"


def _to_gray(arr: np.ndarray, label: str) -> np.ndarray:
    if arr.dtype == bool:
        arr = arr.astype(np.float64)
    if not (np.issubdtype(arr.dtype, np.number)):
        raise ContourError(f"image {label}: dtype {arr.dtype} is not numeric")
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        sk = _skimage()
        a = arr.astype(np.float64)
        if np.issubdtype(arr.dtype, np.integer):
            a = a / float(np.iinfo(arr.dtype).max)
        if arr.shape[2] == 4:
            a = sk.color.rgba2rgb(a)  # composited on a white background
        arr = sk.color.rgb2gray(a)
    elif arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise ContourError(
            f"image {label} has shape {arr.shape}: expected (H, W) gray or (H, W, 3|4) colour"
        )
    return np.asarray(arr, dtype=np.float64)


def _border_message(comp: np.ndarray, label: str) -> str:
    h, w = comp.shape
    parts = []
    for side, line, across in (
        ("top", comp[0, :], "row 0, columns"),
        ("bottom", comp[h - 1, :], f"row {h - 1}, columns"),
        ("left", comp[:, 0], "column 0, rows"),
        ("right", comp[:, w - 1], f"column {w - 1}, rows"),
    ):
        idx = np.flatnonzero(line)
        if len(idx):
            parts.append(f"the {side} edge ({across} {idx[0]}-{idx[-1]})")
    return (
        f"object in {label} touches the image border at {' and '.join(parts)}; the contour "
        "would be cut: frame the whole object with a margin of background"
    )


def _largest_component(mask: np.ndarray, label: str, none_msg: str) -> np.ndarray:
    if not mask.any():
        raise ContourError(none_msg)
    lab, nlab = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(lab.ravel(), minlength=nlab + 1)
    sizes[0] = 0
    comp = lab == int(np.argmax(sizes))
    if comp[0, :].any() or comp[-1, :].any() or comp[:, 0].any() or comp[:, -1].any():
        raise ContourError(_border_message(comp, label))
    return comp


def _contour_of_component(
    comp: np.ndarray,
    field: np.ndarray,
    level: float | None,
    *,
    mm_per_px: float,
    label: str,
    name: str,
    source: str,
    spacing_m: float | None,
) -> Contour:
    """Sub-pixel outer contour of the pixel component ``comp`` (not touching the border).

    ``field`` is high inside the object, ``level`` the iso-value (``None``: halfway between
    the median field values just inside and just outside the component); holes are filled,
    other objects are masked out, and the closed marching-squares contour of largest area is
    kept.
    """
    sk = _skimage()
    rows = np.flatnonzero(comp.any(axis=1))
    cols = np.flatnonzero(comp.any(axis=0))
    span_px = int(max(rows[-1] - rows[0], cols[-1] - cols[0])) + 1
    scale_txt = f"{mm_per_px:g} mm/px"
    if span_px < MIN_OBJECT_PX:
        raise ContourError(
            f"object in {label} is only {span_px} px across: too small to extract a contour "
            f"(at least {MIN_OBJECT_PX} px needed; at {scale_txt} that is "
            f"{span_px * mm_per_px:.4g} mm)"
        )
    filled = ndimage.binary_fill_holes(comp)
    eight = np.ones((3, 3), dtype=bool)
    near = ndimage.binary_dilation(filled, structure=eight)
    if level is None:  # edge of a blurred step: halfway between the two sides' gray levels
        ring_out = ndimage.binary_dilation(filled, structure=eight, iterations=3) & ~filled
        ring_in = comp & ~ndimage.binary_erosion(filled, structure=eight, iterations=3)
        if not ring_in.any():
            ring_in = comp
        level = 0.5 * (float(np.median(field[ring_in])) + float(np.median(field[ring_out])))
    lo = float(min(field.min(), level)) - 1.0
    hi = float(max(field.max(), level)) + 1.0
    f = np.where(near, field, lo)
    f[filled & ~comp] = hi  # holes
    f = np.pad(f, 1, constant_values=lo)
    found = sk.measure.find_contours(f, level, fully_connected="high")
    closed = [c for c in found if len(c) >= 4 and np.array_equal(c[0], c[-1])]
    if not closed:  # pragma: no cover - a component away from the border always gives one
        raise ContourError(f"no closed contour found in {label}")
    areas = [abs(signed_area(c[:-1])) for c in closed]
    rc = closed[int(np.argmax(areas))][:-1] - 1.0  # (row, col) in the unpadded image
    h = comp.shape[0]
    s = mm_per_px * 1e-3
    xy = np.column_stack([rc[:, 1] * s, (h - 1 - rc[:, 0]) * s])
    size = float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1])))
    check_size(size, f"the object in {label}", f" ({span_px} px at {scale_txt})")
    try:
        p = normalise_polygon(xy)
    except ContourError as exc:
        raise ContourError(f"{label}: {exc}") from None
    c = Contour(p, name=name, source=source)
    return c.resample(spacing_m=s if spacing_m is None else spacing_m)


def _source_and_name(path_or_array: Any, kind: str, name: str | None) -> tuple[str, str]:
    if isinstance(path_or_array, str | Path):
        p = Path(path_or_array)
        return f"{kind}:{p}", p.stem if name is None else name
    return f"{kind}:array", kind if name is None else name


def contour_from_image(
    path_or_array: str | Path | np.ndarray,
    *,
    mm_per_px: float,
    threshold: float | None = None,
    invert: bool | None = None,
    name: str | None = None,
    spacing_m: float | None = None,
) -> Contour:
    """Contour of the object in a silhouette image.

    The image (gray or colour, any dtype) is thresholded (Otsu by default); the object is the
    largest 8-connected region of its phase; holes are filled and its outer contour is
    traced with sub-pixel accuracy by marching squares on the gray values, converted to
    metres and resampled uniformly. The iso-level is the edge of a blurred step: halfway
    between the median gray values of the 3-px bands just inside and just outside the
    object (or ``threshold`` itself when it is given).

    Parameters
    ----------
    path_or_array : str, Path or ndarray
        Image file (PNG, JPEG, ... or ``.npy``) or array ``(H, W)`` / ``(H, W, 3|4)``.
    mm_per_px : float
        Scale in the object's plane [mm/px], positive.
    threshold : float, optional
        Gray level separating object and background, in the units of the gray image the
        threshold is applied to: the image's own values for a gray image (0-255 for 8-bit,
        0-65535 for 16-bit), but 0-1 for a colour image (converted to gray luminance in
        0-1 first); default: Otsu's threshold. For photographs use
        :func:`softshape.planning.photo.contour_from_photo` (a colour distance in Delta E).
    invert : bool, optional
        ``False``: the object is lighter than the threshold; ``True``: darker. Default
        (``None``): the background is the phase covering most of the image border, the object
        the other one (so dark-on-light and light-on-dark both work).
    name : str, optional
        Object name; default: the file's stem (``"image"`` for arrays).
    spacing_m : float, optional
        Arc-length spacing of the result [m]; default: one pixel (``mm_per_px`` / 1000).

    Returns
    -------
    Contour
        Counter-clockwise, in metres, ``x`` along the columns and ``y`` up (image rows flipped),
        origin at the centre of the bottom-left pixel.

    Raises
    ------
    ContourError
        Unreadable file, empty/uniform image or no object ("no object found ..."), object
        touching the border, object under 3 px, non-positive or non-finite ``mm_per_px``, an
        object size outside 1 mm to 5 m at that scale.
    ImportError
        scikit-image is not installed (the ``vision`` extra).
    """
    scale = as_contour_float(mm_per_px, "mm_per_px", unit="mm/px", positive=True)
    if invert is not None and not isinstance(invert, bool | np.bool_):
        raise ContourError(f"invert = {invert!r}: expected None, True or False")
    sk = _skimage()
    source, name = _source_and_name(path_or_array, "image", name)
    arr, label = _read_array(path_or_array, "image")
    gray = _to_gray(arr, label)
    if gray.size == 0 or min(gray.shape) < MIN_OBJECT_PX:
        raise ContourError(f"no object found in {label}: the image is {gray.shape} px")
    if not np.all(np.isfinite(gray)):
        raise ContourError(f"image {label} contains non-finite values (NaN or inf)")
    g_lo, g_hi = float(gray.min()), float(gray.max())
    if g_lo == g_hi:
        raise ContourError(
            f"no object found in {label}: the image is uniform (every pixel = {g_lo:g})"
        )
    if threshold is None:
        t = float(sk.filters.threshold_otsu(gray))
    else:
        t = as_contour_float(threshold, "threshold")
        if not g_lo <= t < g_hi:
            raise ContourError(
                f"no object found in {label}: threshold = {t:g} is outside the image's gray "
                f"range [{g_lo:g}, {g_hi:g}) so every pixel falls on one side"
            )
    bright = gray > t
    if invert is None:
        border = np.concatenate([bright[0, :], bright[-1, :], bright[:, 0], bright[:, -1]])
        object_bright = bool(border.mean() <= 0.5)
    else:
        object_bright = not bool(invert)
    obj = bright if object_bright else ~bright
    phase = "lighter" if object_bright else "darker"
    comp = _largest_component(
        obj,
        label,
        f"no object found in {label}: no pixel is {phase} than the threshold {t:g}",
    )
    field = gray if object_bright else -gray
    if threshold is None:
        level = None
    else:
        level = t if object_bright else -t
    return _contour_of_component(
        comp,
        field,
        level,
        mm_per_px=scale,
        label=label,
        name=name,
        source=source,
        spacing_m=spacing_m,
    )


def contour_from_depth(
    path_or_array: str | Path | np.ndarray,
    *,
    mm_per_px: float,
    depth_window_mm: tuple[float, float],
    name: str | None = None,
    spacing_m: float | None = None,
) -> Contour:
    """Contour of the object in a depth map from a 3D camera.

    The object is the largest 8-connected region of pixels whose depth lies in
    ``depth_window_mm``; depths ``<= 0`` or non-finite are "no reading" and never part of the
    object. Holes are filled and the outer boundary of the region is traced (marching squares
    on the region mask, level 1/2), converted to metres and resampled uniformly.

    Parameters
    ----------
    path_or_array : str, Path or ndarray
        Depth map [mm]: a 16-bit PNG (any single-channel image file) or a ``.npy`` file, or
        an ``(H, W)`` array.
    mm_per_px : float
        Scale at the object's depth [mm/px], positive.
    depth_window_mm : (float, float)
        ``(near, far)`` [mm], ``0 <= near < far``; inclusive.
    name : str, optional
        Object name; default: the file's stem (``"depth"`` for arrays).
    spacing_m : float, optional
        Arc-length spacing of the result [m]; default: one pixel.

    Returns
    -------
    Contour
        As :func:`contour_from_image`.

    Raises
    ------
    ContourError
        As :func:`contour_from_image`; "no object found" when no depth lies in the window.
    ImportError
        scikit-image is not installed (the ``vision`` extra).
    """
    scale = as_contour_float(mm_per_px, "mm_per_px", unit="mm/px", positive=True)
    try:
        win = as_array(depth_window_mm, "depth_window_mm", shape=(2,), unit="mm")
    except SoftshapeError as exc:
        raise ContourError(str(exc)) from None
    near, far = float(win[0]), float(win[1])
    if not 0 <= near < far:
        raise ContourError(
            f"depth_window_mm = ({near:g}, {far:g}) mm: expected (near, far) with 0 <= near < far"
        )
    _skimage()
    source, name = _source_and_name(path_or_array, "depth", name)
    arr, label = _read_array(path_or_array, "depth map")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number) or arr.dtype == bool:
        raise ContourError(
            f"depth map {label} has shape {arr.shape} and dtype {arr.dtype}: expected a "
            "single-channel (H, W) depth map in mm (16-bit PNG or .npy)"
        )
    d = arr.astype(np.float64)
    if d.size == 0 or min(d.shape) < MIN_OBJECT_PX:
        raise ContourError(f"no object found in {label}: the depth map is {d.shape} px")
    valid = np.isfinite(d) & (d > 0)
    inside = valid & (d >= near) & (d <= far)
    if valid.any():
        rng = f"valid depths span {d[valid].min():g}-{d[valid].max():g} mm"
    else:
        rng = "the map has no valid depth (all <= 0 or non-finite)"
    comp = _largest_component(
        inside,
        label,
        f"no object found in {label}: no depth lies in the window [{near:g}, {far:g}] mm ({rng})",
    )
    return _contour_of_component(
        comp,
        comp.astype(np.float64),
        0.5,
        mm_per_px=scale,
        label=label,
        name=name,
        source=source,
        spacing_m=spacing_m,
    )
