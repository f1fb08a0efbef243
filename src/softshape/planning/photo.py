"""An object's contour from a camera photograph: read, scale, segment, trace, check.

:func:`contour_from_photo` reads the image (PNG, JPEG, TIFF, ... or ``.npy``), finds the scale
(``mm_per_px`` given, or a fiducial marker of ``marker_mm``), segments the object
(:func:`softshape.planning.segmentation.segment_photo`; again round the object at a finer
resolution when the downscaled working image holds it at under :data:`MIN_ACCURATE_PX` px),
traces its outline (marching squares
on the colour-distance field at the threshold), places every outline point on the edge fitted
to the image's colours across it (sub-pixel) and checks that the edge is sharp. The result
carries the contour (metres, ``x`` along the columns, ``y`` up, origin at the centre of the
bottom-left pixel, as :func:`contour_from_image`), the scale and notes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage, special

from softshape._validation import as_finite_float

from .contour import (
    Contour,
    ContourError,
    check_size,
    normalise_polygon,
    remove_small_loops,
    signed_area,
)
from .contour_readers import _read_array, _skimage, _source_and_name
from .fiducial import Marker, find_marker
from .segmentation import Segmentation, segment_photo, to_rgb

__all__ = [
    "MAX_EDGE_WIDTH_PX",
    "MIN_ACCURATE_PX",
    "PhotoContour",
    "contour_from_photo",
    "resolution_note",
]

#: Widest edge accepted, in working pixels (10-90 % rise of the colour distance); wider
#: means a blurred photo whose outline cannot be placed to a pixel.
MAX_EDGE_WIDTH_PX = 12.0
#: Smallest object (the longer side of its bounding box, in the pixels it is traced at)
#: whose outline's stretches are within 0.2 % of their true length on photo-like renders
#: (shading, texture, noise, JPEG 90), with margin (docs/grasp.md has the measured table).
#: A smaller object in a downscaled photo is traced again at a finer resolution; one
#: smaller in the photo itself gets a warning (:func:`resolution_note`).
MIN_ACCURATE_PX = 120


@dataclass(frozen=True, eq=False)
class PhotoContour:
    """The object's contour from a photograph, with how it was found.

    Attributes
    ----------
    contour : Contour
        The traced outline [m], one vertex per working pixel of arc length.
    mm_per_px : float
        Scale of the original image [mm/px].
    scale_note : str
        Where the scale came from (given, or the marker and its size in pixels).
    marker : Marker or None
    segmentation : Segmentation
    outline_px : ndarray, shape (M, 2)
        The outline in original-image pixels ``(x, y)`` (x the column, y the row from the top).
    edge_width_px : float
        Median width of the object's edge (10-90 % rise), in original pixels.
    notes : tuple of str
    """

    contour: Contour
    mm_per_px: float
    scale_note: str
    marker: Marker | None
    segmentation: Segmentation
    outline_px: np.ndarray
    edge_width_px: float
    notes: tuple[str, ...]


def resolution_note(contour: Contour) -> str | None:
    """The warning for a contour traced from a photo at under :data:`MIN_ACCURATE_PX` px
    (its size over its ``pixel_m``), or ``None``.

    The accuracy it states is the 0.2 % bound scaled as the size ``n`` to the power -1.5
    (``0.2 % * (MIN_ACCURATE_PX / n)**1.5``): the edge's error is random along the outline
    (texture, noise, JPEG), correlated over a few pixels, so its mean over a stretch falls
    as the square root of the stretch's length, and the length error it makes (curvature
    times offset) as the size once more. The same margin as at the limit: 80 px gave up to
    0.23 % (0.37 % stated), 60 px 0.30 % (0.55 %), docs/grasp.md.
    """
    if contour.pixel_m is None:
        return None
    n = contour.size_m / contour.pixel_m
    if n >= MIN_ACCURATE_PX:
        return None
    err = 0.2 * (MIN_ACCURATE_PX / n) ** 1.5
    return (
        f"object is {n:.0f} px across: stretch lengths are accurate to about {err:.2g} % "
        f"below {MIN_ACCURATE_PX} px (0.2 % from {MIN_ACCURATE_PX} px on): photograph it "
        "closer or at a higher resolution"
    )


def _finer(
    arr: np.ndarray, seg: Segmentation, *, label: str, **kw: Any
) -> tuple[Segmentation, str] | None:
    """The object segmented again around itself at a finer resolution, when the working
    image holds it at under :data:`MIN_ACCURATE_PX` px and the photo at more, with a note;
    ``None`` when there is nothing to gain or the finer segmentation finds another object.
    ``kw``: :func:`segment_photo`'s ``threshold``, ``seed_px``, ``roi_px``, ``exclude_px``."""
    f = seg.factor
    if f == 1 or seg.kind != "colour distance":
        return None
    rows = np.flatnonzero(seg.mask.any(axis=1))
    cols = np.flatnonzero(seg.mask.any(axis=0))
    ox, oy = seg.offset_px
    box = [ox + cols[0] * f, oy + rows[0] * f, ox + (cols[-1] + 1) * f, oy + (rows[-1] + 1) * f]
    span = max(box[2] - box[0], box[3] - box[1])
    f2 = max(1, span // MIN_ACCURATE_PX)
    if span >= MIN_ACCURATE_PX * f or f2 >= f:
        return None
    h0, w0 = seg.shape_px
    given = kw.pop("roi_px", None)
    lim = (0, 0, w0, h0) if given is None else tuple(round(float(v)) for v in given)
    pad = max(span // 2, 8 * f)  # background enough round it for its colours
    roi = (
        max(box[0] - pad, lim[0]),
        max(box[1] - pad, lim[1]),
        min(box[2] + pad, lim[2]),
        min(box[3] + pad, lim[3]),
    )
    seed = kw.pop("seed_px", None)
    if seed is None:  # the object's innermost pixel
        r, c = np.unravel_index(np.argmax(ndimage.distance_transform_edt(seg.mask)), seg.mask.shape)
        seed = (ox + (c + 0.5) * f - 0.5, oy + (r + 0.5) * f - 0.5)
    side = max(roi[2] - roi[0], roi[3] - roi[1])
    try:
        fine = segment_photo(
            arr, label=label, seed_px=seed, roi_px=roi, max_side_px=-(-side // f2), **kw
        )
    except ContourError:
        return None
    area = np.count_nonzero(fine.mask) * fine.factor**2
    if fine.kind != seg.kind or abs(area / (np.count_nonzero(seg.mask) * f * f) - 1) > 0.15:
        return None
    note = (
        f"the object, {span / f:.0f} px across at 1/{f} of the resolution, traced again "
        f"round itself at 1/{fine.factor}"
    )
    return fine, note


def _trace(seg: Segmentation) -> np.ndarray:
    """Sub-pixel outer outline of ``seg.mask`` as working-image ``(row, col)``, shape (M, 2)."""
    sk = _skimage()
    rows = np.flatnonzero(seg.mask.any(axis=1))
    cols = np.flatnonzero(seg.mask.any(axis=0))
    r0, c0 = max(rows[0] - 4, 0), max(cols[0] - 4, 0)
    box = (slice(r0, rows[-1] + 5), slice(c0, cols[-1] + 5))
    comp = seg.mask[box]
    eight = np.ones((3, 3), dtype=bool)
    near = ndimage.binary_dilation(comp, structure=eight)
    fld = np.asarray(seg.field[box], dtype=float)
    lo = float(min(fld.min(), seg.level)) - 1.0
    hi = float(max(fld.max(), seg.level)) + 1.0
    f = np.where(near, fld, lo)
    inner = ndimage.binary_erosion(comp, structure=eight, iterations=2)
    f[inner] = hi  # inside the object (highlights, texture) the outline does not enter
    f = np.pad(f, 1, constant_values=lo)
    found = sk.measure.find_contours(f, seg.level, fully_connected="high")
    closed = [c for c in found if len(c) >= 4 and np.array_equal(c[0], c[-1])]
    if not closed:  # pragma: no cover - a component away from the border always gives one
        raise ContourError("no closed outline found")
    areas = [abs(signed_area(c[:-1])) for c in closed]
    return closed[int(np.argmax(areas))][:-1] - 1.0 + np.array([r0, c0], dtype=float)


def _normals(rc: np.ndarray) -> np.ndarray:
    """Unit normals (row, col) of a closed polyline, from its tangent over +-3 points."""
    d = np.roll(rc, -3, axis=0) - np.roll(rc, 3, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return np.column_stack([d[:, 1], -d[:, 0]])


def _refine(seg: Segmentation, rc: np.ndarray) -> tuple[np.ndarray, float]:
    """Move each outline point onto the object's edge, and measure the edge's width.

    First to the steepest rise of the colour-distance field along its normal (sampled over
    +-10 working pixels in quarter-pixel steps, the point moving at most 3 px), which is
    near the edge whatever its contrast; then onto the edge fitted to the image's colours
    there (:func:`_fit_edges`). Returns the refined outline and the median 10-90 % edge
    width of the field [working px].
    """
    fld = np.asarray(seg.field, dtype=float)
    nrm = _normals(rc)
    off = np.arange(-10.0, 10.0001, 0.25)
    q = rc[:, None, :] + off[None, :, None] * nrm[:, None, :]
    prof = ndimage.map_coordinates(fld, q.reshape(-1, 2).T, order=1, mode="nearest")
    prof = prof.reshape(len(rc), len(off))
    slope = np.abs(np.gradient(prof, off, axis=1))
    peak = np.max(slope, axis=1)
    slope[:, (off < -3) | (off > 3)] = 0.0  # look for the edge within +-3 px only
    k = np.clip(np.argmax(slope, axis=1), 1, len(off) - 2)
    i = np.arange(len(rc))
    y0, y1, y2 = slope[i, k - 1], slope[i, k], slope[i, k + 1]
    den = y0 - 2 * y1 + y2
    frac = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    shift = off[k] + np.clip(frac, -0.5, 0.5) * 0.25
    # one bad profile (texture, a highlight at the rim) must not kink the outline
    shift = ndimage.median_filter(shift, size=5, mode="wrap")
    contrast = np.abs(prof[:, -1] - prof[:, 0])
    # a Gaussian-blurred step: 10-90 % width = 2.563 sigma, peak slope C / (sqrt(2 pi) sigma)
    sigma = float(np.median(contrast / np.maximum(peak, 1e-12)) / np.sqrt(2 * np.pi))
    out = rc + shift[:, None] * nrm
    if seg.image is not None:
        inward = 1.0 if np.median(prof[:, -1] - prof[:, 0]) >= 0 else -1.0
        extent = float(np.min(np.ptp(out, axis=0)))
        out = _fit_edges(
            seg.image,
            out,
            _normals(ndimage.gaussian_filter1d(out, 2.0, axis=0, mode="wrap")) * inward,
            half_px=min(EDGE_WINDOW_PX, max(2.5, 0.2 * extent)),
        )
    return out, 2.563 * sigma


#: Half-width of the window along the normal over which an edge is fitted, on the
#: background's side [working px].
EDGE_WINDOW_PX = 6.0
#: Reach of that window into the object, as a fraction of its reach onto the background: an
#: object's shading changes fastest at its rim (a rounded object's brightness rises as the
#: square root of the distance from its outline, its shadowed side is flat), which the fit's
#: linear shading does not follow over 6 px; the table's shading and a cast shadow vary
#: slowly.
EDGE_INNER = 0.5
#: Farthest the edge fit moves a point from the steepest rise of the colour distance
#: [working px].
MAX_EDGE_MOVE_PX = 1.0
#: Longest fold of the refined outline that is cut out (a longer loop keeps the
#: threshold's iso-line instead) [outline points].
MAX_FOLD_POINTS = 10
#: Most outline points fitted: a longer outline is fitted at every ``n // MAX_EDGE_FITS``-th
#: point and the offsets interpolated (an object over about 200 working px across; its
#: offsets vary over several points anyway) [count].
MAX_EDGE_FITS = 600
#: Blurs tried for the edge fit (Gaussian sigma) [working px].
_SIGMAS_PX = np.arange(0.3, 2.51, 0.2)


def _fit_edges(
    img: np.ndarray, rc: np.ndarray, nrm: np.ndarray, *, half_px: float, passes: int = 2
) -> np.ndarray:
    """Each point of ``rc`` moved along ``nrm`` (unit, into the object) to the edge fitted
    to the image ``img`` (h, w, C) there.

    The model of the profile across an edge at ``e`` (``t`` = distance along the normal from
    ``e``): the background, a quadratic in ``t``, plus a step whose height is linear in ``t``
    (the object's own shading), blurred by a Gaussian of ``sigma``:
    ``b0 + b1 t + b2 t^2 + d0 Phi(t / sigma) + d1 (t Phi(t / sigma) + sigma phi(t / sigma))``,
    per colour channel, ``e`` and ``sigma`` shared. The edge is the half-way point of the
    blurred coverage, wherever the shading, a cast shadow or a highlight put the steepest
    rise. ``sigma`` is one for the image: the grid value of :data:`_SIGMAS_PX` whose fits
    leave the least median residual (on up to 100 profiles); ``e`` by Gauss-Newton steps
    (the linear coefficients eliminated) over ``half_px`` on the background's side of the
    point and ``EDGE_INNER * half_px`` on the object's (:data:`EDGE_INNER`), in
    ``passes`` passes, each centred on the edge the one before found. Points whose fit fails
    stay; the offsets are median-filtered over 5 points and smoothed over 1. Outlines of over
    :data:`MAX_EDGE_FITS` points are fitted at every few points.
    """
    full = len(rc)
    stride = max(1, full // MAX_EDGE_FITS)  # long outlines: every stride-th point fitted
    at0, nrm_all = rc, nrm
    rc, nrm = rc[::stride], nrm[::stride]
    m = len(rc)
    # the window reaches half as far into the object as onto the background (see EDGE_INNER)
    off = np.arange(-half_px, EDGE_INNER * half_px + 1e-9, 0.5)

    def profiles(at: np.ndarray) -> np.ndarray:
        q = (at[:, None, :] + off[None, :, None] * nrm[:, None, :]).reshape(-1, 2).T
        return np.stack(
            [
                ndimage.map_coordinates(img[:, :, c], q, order=1, mode="nearest")
                for c in range(img.shape[2])
            ],
            axis=-1,
        ).reshape(m, len(off), img.shape[2])

    prof = profiles(rc)
    sub = slice(None, None, max(1, m // 100))
    e0 = _edge_newton(off, prof[sub], np.zeros(len(prof[sub])), 1.0, steps=3)
    res = []
    for sig in _SIGMAS_PX:
        e = _edge_newton(off, prof[sub], e0, sig, steps=2)
        res.append(np.median(_edge_step(off, prof[sub], e, sig)[1]))
    j = int(np.clip(np.argmin(res), 1, len(res) - 2))
    r0, r1, r2 = res[j - 1], res[j], res[j + 1]
    den = r0 - 2 * r1 + r2
    h = _SIGMAS_PX[1] - _SIGMAS_PX[0]
    sig = float(_SIGMAS_PX[j] + (0.5 * h * (r0 - r2) / den if den > 0 else 0.0))
    total = np.zeros(m)
    for _ in range(passes):  # each pass centres the window on the edge found before
        e = _edge_newton(off, prof, np.zeros(m), sig, steps=3)
        total = np.where(np.isfinite(e), total + e, 0.0)
        # farther than that from the steepest rise, the fit took another edge (a face of a
        # box, a shadow's rim): the point stays
        total = np.where(np.abs(total) <= MAX_EDGE_MOVE_PX, total, 0.0)
        prof = profiles(rc + total[:, None] * nrm)
    if stride > 1:  # the offsets in between, interpolated round the closed outline
        k = np.arange(full, dtype=float)
        total = np.interp(k, np.arange(0, full, stride, dtype=float), total, period=full)
    total = ndimage.median_filter(total, size=5, mode="wrap")
    total = ndimage.gaussian_filter1d(total, 1.0, mode="wrap")
    return at0 + total[:, None] * nrm_all


def _edge_newton(
    off: np.ndarray, prof: np.ndarray, e: np.ndarray, sig: float, *, steps: int
) -> np.ndarray:
    """``steps`` Gauss-Newton steps of the edge positions ``e`` (M,) (each at most 0.5 px)."""
    for _ in range(steps):
        de = _edge_step(off, prof, e, sig)[0]
        e = np.clip(e + np.clip(de, -0.5, 0.5), -4.0, 4.0)
    return e


def _edge_step(
    off: np.ndarray, prof: np.ndarray, e: np.ndarray, sig: float
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton step of ``e`` and residual sum of squares of the edge model (see
    :func:`_fit_edges`) for profiles ``prof`` (M, K, C) sampled at ``off`` (K,)."""
    t = off[None, :] - e[:, None]
    z = t / sig
    cdf = special.ndtr(z)
    pdf = np.exp(-0.5 * z * z) * (1.0 / np.sqrt(2.0 * np.pi))
    basis = np.empty((*t.shape, 5))
    basis[..., 0] = 1.0
    basis[..., 1] = t
    basis[..., 2] = t * t
    basis[..., 3] = cdf
    basis[..., 4] = t * cdf + sig * pdf
    bt = basis.transpose(0, 2, 1)
    gram = bt @ basis
    gram += 1e-9 * np.trace(gram, axis1=1, axis2=2)[:, None, None] * np.eye(5)
    inv = np.linalg.inv(gram)
    coef = inv @ (bt @ prof)  # (M, 5, C)
    r = prof - basis @ coef
    # derivative of the model with respect to e; the part of it the linear coefficients
    # take up (variable projection) drops out of the step
    jac = -(coef[:, None, 3, :] * (pdf / sig)[..., None] + coef[:, None, 4, :] * cdf[..., None])
    bj = bt @ jac  # (M, 5, C)
    num = np.sum(r * jac, axis=(1, 2))
    den = np.sum(jac * jac, axis=(1, 2)) - np.sum(bj * (inv @ bj), axis=(1, 2))
    return num / np.maximum(den, 1e-30), np.sum(r * r, axis=(1, 2))


def contour_from_photo(
    path_or_array: str | Path | np.ndarray,
    *,
    mm_per_px: float | None = None,
    marker_mm: float | None = None,
    threshold: float | None = None,
    seed_px: tuple[float, float] | None = None,
    roi_px: tuple[int, int, int, int] | None = None,
    mask: Any = None,
    name: str | None = None,
    max_side_px: int = 1000,
) -> PhotoContour:
    """The object's contour in a camera photograph.

    Parameters
    ----------
    path_or_array : str, Path or ndarray
        Image file (PNG, JPEG, TIFF, BMP... or ``.npy``) or array (see
        :func:`softshape.planning.segmentation.to_rgb` for the accepted shapes and dtypes).
    mm_per_px : float, optional
        Scale in the object's plane [mm/px]. Give this or ``marker_mm``.
    marker_mm : float, optional
        Side of a printed ArUco/AprilTag marker lying in the object's plane [mm]: the scale
        is measured from it (needs OpenCV, the ``fiducial`` extra).
    threshold : float, optional
        Colour distance to the background [Delta E] separating the object (see
        :func:`~softshape.planning.segmentation.segment_photo`); default: Otsu's.
    seed_px : (x, y), optional
        A pixel of the object (column, row from the top) when several objects are in view.
    roi_px : (x0, y0, x1, y1), optional
        Region of interest [px].
    mask : str, Path or ndarray, optional
        A segmentation given directly: an image file or array, non-zero on the object.
    name : str, optional
        Object name; default: the file's stem (``"photo"`` for arrays).
    max_side_px : int
        Working size (see :func:`~softshape.planning.segmentation.segment_photo`); an object
        under :data:`MIN_ACCURATE_PX` working px across but larger in the photo is segmented
        again round itself at a finer block size (a note says so). An object under
        :data:`MIN_ACCURATE_PX` px as traced gets a warning among the notes
        (:func:`resolution_note`), and so does a grasp plan's message on its contour.

    Raises
    ------
    ContourError
        Unreadable file, no object, several similar objects, the object cut by the border,
        a blurred edge, a tiny object, no marker found, a scale missing or given twice, an
        object size outside 1 mm to 5 m at the scale.
    ImportError
        scikit-image (``vision``) or, for ``marker_mm``, OpenCV (``fiducial``) is missing.
    """
    if (mm_per_px is None) == (marker_mm is None):
        raise ContourError(
            "a photo needs its scale: give exactly one of mm_per_px (--mm-per-px) or "
            "marker_mm (--marker-mm, the side of a printed fiducial marker in view)"
        )
    _skimage()
    source, name = _source_and_name(path_or_array, "photo", name)
    arr, label = _read_array(path_or_array, "image")
    if np.size(arr) == 0:
        raise ContourError(f"no object found in {label}: the image is empty")
    m = None
    if mask is not None:
        m, _ = _read_array(mask, "mask")
        m = np.asarray(m)
        if m.ndim == 3:
            m = m[..., :3].max(axis=2) if m.shape[2] >= 3 else m[..., 0]
    marker = None
    if marker_mm is not None:
        rgb, _, _ = to_rgb(arr, label)
        marker = find_marker(rgb, marker_mm=marker_mm, label=label)
        scale = marker.mm_per_px
        scale_note = marker.describe(float(marker_mm))
    else:
        scale = as_finite_float(mm_per_px, "mm_per_px", unit="mm/px", positive=True)
        scale_note = f"scale {scale:g} mm/px (given)"
    seg = segment_photo(
        arr,
        label=label,
        threshold=threshold,
        seed_px=seed_px,
        roi_px=roi_px,
        mask=m,
        max_side_px=max_side_px,
        exclude_px=None if marker is None else [marker.corners_px],
    )
    notes: tuple[str, ...] = ()
    if mask is None:
        finer = _finer(
            arr,
            seg,
            label=label,
            threshold=threshold,
            seed_px=seed_px,
            roi_px=roi_px,
            exclude_px=None if marker is None else [marker.corners_px],
        )
        if finer is not None:
            seg, note = finer
            notes = (note,)
    rc = rc_iso = _trace(seg)
    if seg.kind == "colour distance":
        rc, width = _refine(seg, rc)
    else:
        width = 0.0
    if width > MAX_EDGE_WIDTH_PX:
        raise ContourError(
            f"the object's edge in {label} is blurred over {width * seg.factor:.0f} px "
            f"(10-90 % rise; at most {MAX_EDGE_WIDTH_PX * seg.factor:.0f} px at this image "
            "size): the outline cannot be placed to a pixel; focus on the object and hold "
            "the camera still"
        )
    h0 = seg.shape_px[0]
    s = scale * 1e-3

    def to_m(xy_px: np.ndarray) -> np.ndarray:
        return np.column_stack([xy_px[:, 0] * s, (h0 - 1 - xy_px[:, 1]) * s])

    xy_px = seg.to_original_px(rc)
    xy = to_m(xy_px)
    span = float(max(np.ptp(xy_px[:, 0]), np.ptp(xy_px[:, 1])))
    check_size(
        float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]))),
        f"the object in {label}",
        f" ({span:.0f} px at {scale:.4g} mm/px)",
    )
    notes = (*seg.notes, *notes)
    try:
        p = normalise_polygon(xy)
    except ContourError:
        # the edge refinement folded the outline somewhere (texture, a leaf at the rim, two
        # neighbours moved past each other): the folds are cut out; a larger loop (not a
        # fold) keeps the iso-line of the threshold, which never self-intersects
        try:
            xy_px, cut = remove_small_loops(xy_px, max_points=MAX_FOLD_POINTS)
            p = normalise_polygon(to_m(xy_px))
            notes = (*notes, f"{cut} fold(s) of the refined outline cut out")
        except ContourError:
            xy_px = seg.to_original_px(rc_iso)
            notes = (*notes, "the refined outline loops: the threshold's iso-line is kept")
            try:
                p = normalise_polygon(to_m(xy_px))
            except ContourError as exc:
                raise ContourError(f"{label}: {exc}") from None
    c = Contour(p, name=name, source=source, pixel_m=s * seg.factor)
    c = c.resample(spacing_m=s * seg.factor)
    warn = resolution_note(c)
    if warn is not None:
        notes = (*notes, f"warning: {warn}")
    return PhotoContour(
        contour=c,
        mm_per_px=scale,
        scale_note=scale_note,
        marker=marker,
        segmentation=seg,
        outline_px=xy_px,
        edge_width_px=width * seg.factor,
        notes=notes,
    )
