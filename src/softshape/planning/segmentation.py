"""The object in a camera photograph: colour segmentation, clean-up, choice of the object.

:func:`segment_photo` finds the object's pixels in a photograph of an object on a table (or
any background that is not the object's colour):

1. The image (gray, colour, 8- or 16-bit, float, with or without alpha) is cropped to the
   region of interest and block-averaged down to a working size (speed; the outline is traced
   with sub-pixel accuracy at that size).
2. The background's colours are estimated from a band along the image border (up to four
   clusters of CIE L*a*b* colours, one per side to start with), and every pixel gets its
   colour distance to the nearest of them, in CIE 1976 Delta E units with the lightness
   difference weighted by 0.5 for colour images (shading, highlights and soft shadows change
   mostly the lightness, so they count less than a change of hue or chroma); gray images use
   the lightness difference alone. When the object found has the background's colour
   (a white, gray or black object on a gray table: its a*, b* within
   :data:`MIN_THRESHOLD`), the segmentation is repeated with the lightness fully weighted.
3. Pixels farther than the threshold (default: Otsu's on the distances, at least
   :data:`MIN_THRESHOLD`) are the foreground; it is opened (thin stems, speckle), its holes
   filled (highlights inside the object) and split into 8-connected components.
4. The object is the component under ``seed_px``, else the largest component not touching the
   image border; several components of similar size, only components cut by the border, or
   none at all are errors saying so. When the seed's component fails (cut by the border in a
   cluttered scene, or the seed not on any), the object is taken as the pixels close to the
   seed's own colour instead (same threshold rule) before giving up.

An alpha channel with transparent pixels is taken as the segmentation itself (opaque = object),
and ``mask`` gives one directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from softshape._validation import as_finite_float, as_int

from .contour import ContourError

__all__ = ["MIN_THRESHOLD", "Segmentation", "segment_photo", "to_rgb"]

#: Smallest automatic threshold [Delta E]: below it colour differences are noise and JPEG.
MIN_THRESHOLD = 8.0
#: Weight of the lightness difference in the colour distance of colour images.
LIGHTNESS_WEIGHT = 0.5
#: Components at least this fraction of the largest one's area are "of similar size".
SIMILAR_SIZE = 0.5
#: Fewest pixels an object may span in a photograph (largest side of its bounding box).
MIN_PHOTO_OBJECT_PX = 16


@dataclass(frozen=True, eq=False)
class Segmentation:
    """The object's pixels in a photograph, at the working resolution.

    Attributes
    ----------
    mask : ndarray of bool, shape (h, w)
        The object (holes filled), in the working image.
    field : ndarray of float, shape (h, w)
        What was thresholded: the colour distance to the background [Delta E], smoothed by one
        working pixel (or the alpha / mask values, level 0.5).
    level : float
        The threshold on ``field`` (the outline is its iso-line).
    factor : int
        Block size of the downscaling: one working pixel is ``factor x factor`` pixels.
    offset_px : tuple of int
        ``(column, row)`` of the region of interest's corner in the original image [px].
    shape_px : tuple of int
        ``(height, width)`` of the original image [px].
    kind : str
        ``"colour distance"``, ``"alpha"`` or ``"mask"``.
    notes : tuple of str
        What was decided, in words (threshold, background, components set aside).
    image : ndarray of float32, shape (h, w, C), or None
        The working image the colour distance came from (RGB in [0, 1], ``C = 3``; one
        channel for a gray image), for locating the edge (``None`` for alpha and masks).
    """

    mask: np.ndarray
    field: np.ndarray
    level: float
    factor: int
    offset_px: tuple[int, int]
    shape_px: tuple[int, int]
    kind: str
    notes: tuple[str, ...] = field(default=())
    image: np.ndarray | None = None

    def to_original_px(self, rc: np.ndarray) -> np.ndarray:
        """Working-image ``(row, col)`` positions to original-image ``(x, y)`` pixels, ``(M, 2)``.

        The centre of working pixel ``(r, c)`` is the centre of its block of original pixels.
        """
        f = self.factor
        col = self.offset_px[0] + (rc[:, 1] + 0.5) * f - 0.5
        row = self.offset_px[1] + (rc[:, 0] + 0.5) * f - 0.5
        return np.column_stack([col, row])


def to_rgb(
    arr: np.ndarray, label: str, *, dtype: Any = None
) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """An image array as float RGB in [0, 1], its alpha (or None) and whether it is gray.

    Accepts ``(H, W)``, ``(H, W, 1|2|3|4)`` of bool, unsigned/signed integers (scaled by the
    dtype's range: 8- and 16-bit images alike) or floats (taken as 0-1 when within it, else
    scaled by their maximum). ``dtype``: the original image's dtype when ``arr`` is its block
    average (float), for the scaling of integer images.
    """
    a = np.asarray(arr)
    src = a.dtype if dtype is None else np.dtype(dtype)
    if a.dtype == bool:
        a = a.astype(np.float64)
    if not np.issubdtype(a.dtype, np.number):
        raise ContourError(f"image {label}: dtype {a.dtype} is not numeric")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4):
        raise ContourError(
            f"image {label} has shape {np.shape(arr)}: expected (H, W) gray, (H, W, 2) gray + "
            "alpha, (H, W, 3) colour or (H, W, 4) colour + alpha"
        )
    if np.issubdtype(src, np.integer):
        info = np.iinfo(src)
        x = (a.astype(np.float32) - info.min) / float(info.max - info.min)
    else:
        x = a.astype(np.float32)
        if not np.all(np.isfinite(x)):
            raise ContourError(f"image {label} contains non-finite values (NaN or inf)")
        lo, hi = float(x.min()), float(x.max())
        if lo < 0 or hi > 1:
            x = (x - min(lo, 0.0)) / max(hi - min(lo, 0.0), 1e-30)
    alpha = None
    if x.shape[2] in (2, 4):
        alpha = x[:, :, -1]
        x = x[:, :, :-1]
    gray = x.shape[2] == 1 or bool(
        np.array_equal(x[:, :, 0], x[:, :, 1]) and np.array_equal(x[:, :, 1], x[:, :, 2])
    )
    if x.shape[2] == 1:
        x = np.repeat(x, 3, axis=2)
    return x, alpha, gray


def _block_mean(x: np.ndarray, f: int) -> np.ndarray:
    """Mean over ``f x f`` blocks (the last partial rows/columns dropped), float32.

    Integer images are summed as integers.
    """
    x = np.asarray(x)
    if f == 1:
        return x
    h, w = (x.shape[0] // f) * f, (x.shape[1] // f) * f
    x = x[:h, :w]
    if x.dtype in (np.uint8, np.bool_) and f <= 16:
        acc = np.uint16  # 16 x 16 x 255 < 65536
    elif np.issubdtype(x.dtype, np.integer) or x.dtype == bool:
        acc = np.uint32 if f <= 256 else np.float64
    else:
        acc = np.float32
    s = np.zeros((h // f, w // f, *x.shape[2:]), dtype=acc)
    for i in range(f):  # f^2 strided additions: much faster than a reshaped reduction
        for j in range(f):
            s += x[i::f, j::f]
    return (s / np.float32(f * f)).astype(np.float32)


def _band_width(h: int, w: int) -> int:
    return max(2, round(0.02 * min(h, w)))


def _background_colours(lab: np.ndarray, b: int) -> np.ndarray:
    """Cluster centres (Lab) of the colours of the border band ``b`` pixels wide.

    Started from the median colour of each of the four sides (a table lit from one side, or
    two surfaces meeting in the picture, give different sides), merged when closer than
    half of :data:`MIN_THRESHOLD`, then a few k-median steps; clusters of under 2 % of the
    band are dropped (noise, a stray object at the border), so that a single odd pixel never
    becomes "background".
    """
    sides = [lab[:b, :], lab[-b:, :], lab[:, :b], lab[:, -b:]]
    px = np.concatenate([s.reshape(-1, 3) for s in sides])
    if len(px) > 20000:
        px = px[:: len(px) // 20000]
    centres: list[np.ndarray] = []
    for s in sides:
        c = np.median(s.reshape(-1, 3), axis=0)
        if all(np.linalg.norm(c - q) >= 0.5 * MIN_THRESHOLD for q in centres):
            centres.append(c)
    cen = np.array(centres)
    for _ in range(6):
        lab_of = np.argmin(np.linalg.norm(px[:, None, :] - cen[None], axis=2), axis=1)
        share = np.bincount(lab_of, minlength=len(cen)) / len(px)
        keep = [j for j in range(len(cen)) if share[j] >= 0.02] or [int(np.argmax(share))]
        cen = np.array([np.median(px[lab_of == j], axis=0) for j in keep])
    return cen


def _distance_to_background(
    lab: np.ndarray, centres: np.ndarray, gray: bool, wl: float
) -> np.ndarray:
    wl = 1.0 if gray else wl
    d = None
    for c in centres:
        dl = wl * (lab[:, :, 0] - c[0])
        di = dl * dl
        if not gray:
            di = di + (lab[:, :, 1] - c[1]) ** 2 + (lab[:, :, 2] - c[2]) ** 2
        d = di if d is None else np.minimum(d, di)
    return np.sqrt(d)


def _otsu(values: np.ndarray) -> float:
    hist, edges = np.histogram(values, bins=256)
    mids = 0.5 * (edges[:-1] + edges[1:])
    w0 = np.cumsum(hist).astype(float)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * mids)
    mu0 = m0 / np.where(w0 > 0, w0, 1)
    mu1 = (m0[-1] - m0) / np.where(w1 > 0, w1, 1)
    var = w0 * w1 * (mu0 - mu1) ** 2
    return float(mids[int(np.argmax(var))])


def _disk(r: int) -> np.ndarray:
    y, x = np.mgrid[-r : r + 1, -r : r + 1]
    return x * x + y * y <= r * r + r


def segment_photo(
    image: np.ndarray,
    *,
    label: str = "the image",
    threshold: float | None = None,
    seed_px: tuple[float, float] | None = None,
    roi_px: tuple[int, int, int, int] | None = None,
    mask: np.ndarray | None = None,
    max_side_px: int = 1000,
    exclude_px: list[np.ndarray] | None = None,
) -> Segmentation:
    """Segment the object in a photograph (see the module notes for the method).

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 1|2|3|4)
        The photograph, any numeric dtype (see :func:`to_rgb`).
    label : str
        How messages name the image (its path).
    threshold : float, optional
        Colour distance separating object and background [Delta E: CIE 1976 L*a*b*,
        lightness weighted by 0.5 in colour images]; typical values 10 (faint) to 40
        (strong contrast). Default: Otsu's threshold of the distances, at least
        :data:`MIN_THRESHOLD`.
    seed_px : (x, y), optional
        A pixel of the object (column, row of the original image): its component is the
        object, whatever its size.
    roi_px : (x0, y0, x1, y1), optional
        Region of interest in original pixels (half-open); the border rules apply to it.
    mask : ndarray of bool, shape (H, W), optional
        A segmentation given directly (true on the object); the colour steps are skipped.
    max_side_px : int
        Working size: the image is block-averaged by the smallest integer factor that brings
        its longer side to at most this.
    exclude_px : list of ndarray (4, 2), optional
        Quadrilaterals (x, y original pixels) to set aside, e.g. fiducial markers.

    Raises
    ------
    ContourError
        No object, several objects of similar size (named, with a hint to ``seed_px``), the
        object cut by the border, a seed outside any object, an object under
        :data:`MIN_PHOTO_OBJECT_PX` px, a bad ROI or mask.
    """
    h0, w0 = np.shape(image)[:2]
    x0, y0, x1, y1 = 0, 0, w0, h0
    if roi_px is not None:
        x0, y0, x1, y1 = _check_roi(roi_px, w0, h0)
    max_side_px = as_int(max_side_px, "max_side_px", minimum=16, error=ContourError)
    f = max(1, math.ceil(max(x1 - x0, y1 - y0) / max_side_px))
    notes: list[str] = []
    if mask is not None:
        m = np.asarray(mask)
        if m.shape[:2] != (h0, w0):
            raise ContourError(
                f"mask has shape {m.shape[:2]}: expected the image's {(h0, w0)} (rows, columns)"
            )
        m = m[..., 0] if m.ndim == 3 else m
        on = m > (0.5 * m.max() if m.dtype != bool and m.max() > 0 else 0)
        fld = _block_mean(on[y0:y1, x0:x1].astype(np.uint8), f)
        kind = "mask"
    else:
        raw = np.asarray(image)
        if raw.dtype == bool:
            raw = raw.astype(np.uint8)
        if not np.issubdtype(raw.dtype, np.number):
            raise ContourError(f"image {label}: dtype {raw.dtype} is not numeric")
        small = _block_mean(raw[y0:y1, x0:x1], f)
        work, alpha, gray = to_rgb(small, label, dtype=raw.dtype)
        if alpha is not None and np.any(alpha < 0.5) and np.any(alpha >= 0.5):
            fld = alpha.astype(np.float32)
            kind = "alpha"
        else:
            kind = "colour distance"
    if kind != "colour distance":
        notes.append(f"object from the {kind} (opaque / true pixels)")
        seg = _segment_field(fld, 0.5, kind, f, (x0, y0), (h0, w0), tuple(notes))
        return _pick(seg, label, seed_px, exclude_px, threshold_given=True)
    if min(work.shape[:2]) < 8:
        raise ContourError(
            f"no object found in {label}: the image (or region) is only {y1 - y0} x {x1 - x0} px"
        )
    from skimage.color import rgb2lab  # the vision extra (checked by the caller)

    lab = rgb2lab(work)
    centres = _background_colours(lab, _band_width(*work.shape[:2]))
    notes.append(
        f"background: {len(centres)} colour(s) from the image border"
        + ("" if not gray else " (gray image: lightness only)")
    )
    kw = dict(
        centres=centres,
        gray=gray,
        label=label,
        threshold=threshold,
        seed_px=seed_px,
        exclude_px=exclude_px,
        f=f,
        offset=(x0, y0),
        shape=(h0, w0),
    )
    seg, by_seed = _segment_colour(lab, wl=LIGHTNESS_WEIGHT, notes=notes, **kw)
    image = work[:, :, :1] if gray else work
    if gray or by_seed or not _lightness_only(lab, seg.mask, centres):
        return replace(seg, image=image)
    # a white, gray or black object on a gray table: lightness is the only cue, and
    # weighting it down loses the object's shaded rim
    notes2 = [*notes, "object and background differ in lightness only: lightness weighted fully"]
    try:
        return replace(_segment_colour(lab, wl=1.0, notes=notes2, **kw)[0], image=image)
    except ContourError:  # pragma: no cover - the object was found with less contrast
        return replace(seg, image=image)


def _lightness_only(lab: np.ndarray, mask: np.ndarray, centres: np.ndarray) -> bool:
    """Whether the object's colour (a*, b*: its median) is within
    :data:`MIN_THRESHOLD` of the nearest background colour's."""
    ab = np.median(lab[mask][:, 1:], axis=0)
    return bool(np.min(np.linalg.norm(centres[:, 1:] - ab, axis=1)) < MIN_THRESHOLD)


def _segment_colour(
    lab: np.ndarray,
    *,
    centres: np.ndarray,
    gray: bool,
    wl: float,
    label: str,
    threshold: Any,
    seed_px: Any,
    exclude_px: list[np.ndarray] | None,
    f: int,
    offset: tuple[int, int],
    shape: tuple[int, int],
    notes: list[str],
) -> tuple[Segmentation, bool]:
    """The colour-distance segmentation with lightness weight ``wl`` (see the module notes),
    and whether the object was found from the seed's colour."""
    notes = list(notes)
    x0, y0 = offset
    dist = ndimage.gaussian_filter(_distance_to_background(lab, centres, gray, wl), 0.7)
    t = _threshold(dist, threshold, notes, "")
    if t > float(dist.max()):
        raise ContourError(
            f"no object found in {label}: no pixel differs from the background by more "
            f"than the threshold {t:.1f} Delta E (largest difference "
            f"{float(dist.max()):.1f}); lower --threshold or check the photo"
        )
    kind = "colour distance"
    seg = _segment_field(dist, t, kind, f, offset, shape, tuple(notes))
    given = threshold is not None
    if seed_px is None or gray:
        return _pick(seg, label, seed_px, exclude_px, threshold_given=given), False
    try:
        return _pick(seg, label, seed_px, exclude_px, threshold_given=given), False
    except ContourError as first:
        # a cluttered scene (the seed's region runs into other things, or the seed is on
        # something the background colours cover): the object is what has the seed's colour
        r, c = _seed_rc(seed_px, x0, y0, f, lab.shape[:2])
        patch = lab[max(r - 2, 0) : r + 3, max(c - 2, 0) : c + 3].reshape(-1, 3)
        near = _distance_to_background(lab, np.median(patch, axis=0)[None], gray, wl)
        near = -ndimage.gaussian_filter(near, 0.7)
        notes2 = [*notes[:1], f"background colours failed ({first}); using the seed's colour"]
        t2 = -_threshold(-near, threshold, notes2, " from the seed's colour")
        seg2 = _segment_field(near, t2, kind, f, offset, shape, tuple(notes2))
        try:
            return _pick(seg2, label, seed_px, exclude_px, threshold_given=given), True
        except ContourError:
            # the seed's colour finds nothing better (a seed on the table takes the table,
            # cut by the border): the first reason stands, e.g. the nearest object pixel
            raise first from None


def _threshold(dist: np.ndarray, threshold: Any, notes: list[str], what: str) -> float:
    if threshold is None:
        t = max(_otsu(dist), MIN_THRESHOLD)
        notes.append(f"threshold {t:.1f} Delta E{what} (Otsu)")
    else:
        t = as_finite_float(threshold, "threshold", unit="Delta E", positive=True)
        notes.append(f"threshold {t:.1f} Delta E{what} (given)")
    return t


def _segment_field(
    fld: np.ndarray,
    t: float,
    kind: str,
    f: int,
    offset: tuple[int, int],
    shape: tuple[int, int],
    notes: tuple[str, ...],
) -> Segmentation:
    if f > 1:
        notes = (*notes, f"worked at 1/{f} of the resolution ({fld.shape[1]} x {fld.shape[0]} px)")
    return Segmentation(
        mask=np.zeros(fld.shape, bool),
        field=fld,
        level=t,
        factor=f,
        offset_px=offset,
        shape_px=shape,
        kind=kind,
        notes=notes,
    )


def _pick(
    seg: Segmentation,
    label: str,
    seed_px: Any,
    exclude_px: list[np.ndarray] | None,
    *,
    threshold_given: bool,
) -> Segmentation:
    """Foreground of ``seg.field > seg.level``, cleaned; the object's component in ``mask``."""
    fg = seg.field > seg.level
    r_open = max(1, round(0.004 * min(fg.shape)))
    fg = ndimage.binary_opening(fg, structure=_disk(r_open))
    fg = ndimage.binary_fill_holes(fg)
    if exclude_px:
        fg &= ~_quads_mask(exclude_px, seg, fg.shape)
    comp, split = _choose_component(fg, seg, label, seed_px, threshold_given=threshold_given)
    if not split:
        return replace(seg, mask=comp)
    note = "the object touches another round object of its colour: split from it"
    return replace(seg, mask=comp, notes=(*seg.notes, note))


def _seed_rc(seed: Any, x0: int, y0: int, f: int, shape: tuple[int, int]) -> tuple[int, int]:
    try:
        sx, sy = (float(v) for v in seed)
    except (TypeError, ValueError):
        raise ContourError(f"seed_px = {seed!r}: expected two pixel numbers X,Y") from None
    r = int((sy - y0 + 0.5) / f)
    c = int((sx - x0 + 0.5) / f)
    if not (0 <= r < shape[0] and 0 <= c < shape[1]):
        raise ContourError(
            f"seed_px = ({sx:g}, {sy:g}): outside the image or its region of interest "
            "(x is the column, y the row from the top)"
        )
    return r, c


def _check_roi(roi: Any, w: int, h: int) -> tuple[int, int, int, int]:
    try:
        x0, y0, x1, y1 = (round(float(v)) for v in roi)
    except (TypeError, ValueError):
        raise ContourError(f"roi = {roi!r}: expected four pixel numbers x0,y0,x1,y1") from None
    if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
        raise ContourError(
            f"roi = ({x0}, {y0}, {x1}, {y1}) px: expected 0 <= x0 < x1 <= {w} and "
            f"0 <= y0 < y1 <= {h} (the image is {w} x {h} px)"
        )
    return x0, y0, x1, y1


def _quads_mask(quads: list[np.ndarray], seg: Segmentation, shape: tuple[int, int]) -> np.ndarray:
    """Working-image mask of the quadrilaterals (original x, y px), each grown by 40 %."""
    from skimage.draw import polygon

    out = np.zeros(shape, dtype=bool)
    for q in quads:
        q = np.asarray(q, dtype=float).reshape(4, 2)
        c = q.mean(axis=0)
        q = c + 1.4 * (q - c)
        col = (q[:, 0] - seg.offset_px[0] + 0.5) / seg.factor - 0.5
        row = (q[:, 1] - seg.offset_px[1] + 0.5) / seg.factor - 0.5
        rr, cc = polygon(row, col, shape=shape)
        out[rr, cc] = True
    return out


def _choose_component(
    fg: np.ndarray,
    seg: Segmentation,
    label: str,
    seed_px: tuple[float, float] | None,
    *,
    threshold_given: bool,
) -> tuple[np.ndarray, bool]:
    """The object's component (seed or largest inner one) and whether it was split from a
    touching round object (:func:`_split_touching`); raises for no, several or cut objects."""
    lab_img, n = ndimage.label(fg, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(lab_img.ravel(), minlength=n + 1)
    sizes[0] = 0
    # specks (under 0.1 % of the image and under a 16 px square) are not objects
    tiny = (sizes < 1e-3 * fg.size) & (sizes * seg.factor**2 < MIN_PHOTO_OBJECT_PX**2)
    tiny[0] = False
    if tiny.any():
        lab_img[tiny[lab_img]] = 0
        sizes[tiny] = 0
        if not np.any(sizes):
            raise ContourError(
                f"object in {label} is too small: only specks under {MIN_PHOTO_OBJECT_PX} px "
                "across stand out from the background; take the photo closer (or lower "
                "--threshold if the object is faint)"
            )
    before = lab_img
    lab_img, n, sizes = _split_touching(lab_img, n=n, sizes=sizes)
    where = seg.to_original_px

    def name(j: int) -> str:
        rows, cols = np.nonzero(lab_img == j)
        c = where(np.array([[rows.mean(), cols.mean()]]))[0]
        hpx = (rows.max() - rows.min() + 1) * seg.factor
        wpx = (cols.max() - cols.min() + 1) * seg.factor
        return f"at ({c[0]:.0f}, {c[1]:.0f}) px, {wpx} x {hpx} px"

    if n == 0:
        raise ContourError(
            f"no object found in {label}: nothing stands out from the background after "
            "clean-up" + ("" if threshold_given else "; try a lower --threshold")
        )
    edge = np.zeros(n + 1, dtype=bool)
    for line in (lab_img[0, :], lab_img[-1, :], lab_img[:, 0], lab_img[:, -1]):
        edge[np.unique(line)] = True
    edge[0] = False
    if seed_px is not None:
        j = _seed_component(lab_img, seg, seed_px, label)
    else:
        inner = [j for j in range(1, n + 1) if not edge[j] and sizes[j] > 0]
        if not inner:
            j = int(np.argmax(sizes))
            raise ContourError(
                f"object in {label} is cut by the image border: the only object found "
                f"({name(j)}) touches the border; frame the whole object with a margin of "
                "background, or give --roi"
            )
        inner.sort(key=lambda j: -sizes[j])
        big = sizes[inner[0]]
        similar = [j for j in inner if sizes[j] >= SIMILAR_SIZE * big]
        if len(similar) > 1:
            listed = "; ".join(f"#{i + 1} {name(j)}" for i, j in enumerate(similar[:5]))
            more = f" (and {len(similar) - 5} more)" if len(similar) > 5 else ""
            raise ContourError(
                f"{len(similar)} objects of similar size in {label}: {listed}{more}; give "
                "--seed-px X,Y (a pixel of the object to grasp) to choose one"
            )
        j = inner[0]
    comp = lab_img == j
    rows = np.flatnonzero(comp.any(axis=1))
    cols = np.flatnonzero(comp.any(axis=0))
    span = (max(rows[-1] - rows[0], cols[-1] - cols[0]) + 1) * seg.factor
    if span < MIN_PHOTO_OBJECT_PX:
        raise ContourError(
            f"object in {label} is only {span} px across ({name(j)}): too small to trace an "
            f"outline (at least {MIN_PHOTO_OBJECT_PX} px); take the photo closer"
        )
    if edge[j]:
        raise ContourError(
            f"object in {label} is cut by the image border ({name(j)}): frame the whole "
            "object with a margin of background, or give --roi"
        )
    whole = before == before[comp].max()  # the component before touching objects were split
    return comp, bool(np.count_nonzero(whole) > np.count_nonzero(comp))


#: Two touching blobs of a component are split where the distance transform's largest value
#: on the line between them is under this fraction of the smaller blob's inscribed radius.
NECK = 0.5


#: ... and only into parts this solid (area over the convex hull's): round objects.
SOLID = 0.9


def _solidity(m: np.ndarray) -> float:
    rc = np.argwhere(m)
    if len(rc) < 8:
        return 0.0
    try:
        hull = ConvexHull(rc)
    except QhullError:  # collinear pixels
        return 0.0
    return float(len(rc) / max(hull.volume + 0.5 * hull.area + 1.0, 1.0))


def _split_touching(
    lab_img: np.ndarray, *, n: int, sizes: np.ndarray
) -> tuple[np.ndarray, int, np.ndarray]:
    """Split components that are touching round objects (a watershed of the distance
    transform, kept only across narrow necks: :data:`NECK`); the parts get new labels."""
    from skimage.feature import peak_local_max
    from skimage.segmentation import watershed

    out = lab_img.copy()
    nxt = n + 1
    for j, sl in enumerate(ndimage.find_objects(lab_img), start=1):
        if sl is None or sizes[j] == 0:
            continue
        sl = tuple(slice(max(a.start - 1, 0), a.stop + 1) for a in sl)
        comp = lab_img[sl] == j
        d = ndimage.distance_transform_edt(comp)
        top = float(d.max())
        if top < 3:
            continue
        peaks = peak_local_max(
            d, min_distance=max(2, round(0.5 * top)), threshold_abs=0.5 * top, labels=comp
        )
        if len(peaks) < 2:
            continue
        markers = np.zeros(comp.shape, dtype=int)
        markers[tuple(peaks.T)] = np.arange(1, len(peaks) + 1)
        parts = watershed(-d, markers, mask=comp)
        height = ndimage.maximum(d, parts, index=np.arange(1, len(peaks) + 1))
        # merge the parts whose shared boundary is not a narrow neck
        merged = np.arange(len(peaks) + 1)
        for axis in (0, 1):
            a = np.moveaxis(parts, axis, 0)
            da = np.moveaxis(d, axis, 0)
            p0, p1 = a[:-1], a[1:]
            cross = (p0 != p1) & (p0 > 0) & (p1 > 0)
            for q0, q1, dd in zip(
                p0[cross], p1[cross], np.minimum(da[:-1], da[1:])[cross], strict=True
            ):
                neck = NECK * min(height[q0 - 1], height[q1 - 1])
                if dd >= neck:
                    r0, r1 = merged[q0], merged[q1]
                    merged[merged == max(r0, r1)] = min(r0, r1)
        roots = np.unique(merged[1:])
        if len(roots) < 2 or min(_solidity(merged[parts] == r) for r in roots) < SOLID:
            continue  # one object with a waist, or an irregular region: not round objects
        for r in roots[1:]:
            out[sl][(parts > 0) & (merged[parts] == r)] = nxt
            nxt += 1
    if nxt == n + 1:
        return lab_img, n, sizes
    sizes = np.bincount(out.ravel(), minlength=nxt)
    sizes[0] = 0
    return out, nxt - 1, sizes


def _seed_component(lab_img: np.ndarray, seg: Segmentation, seed_px: Any, label: str) -> int:
    try:
        sx, sy = (float(v) for v in seed_px)
    except (TypeError, ValueError):
        raise ContourError(f"seed_px = {seed_px!r}: expected two pixel numbers X,Y") from None
    h, w = seg.shape_px
    if not (0 <= sx < w and 0 <= sy < h):
        raise ContourError(
            f"seed_px = ({sx:g}, {sy:g}): outside the image ({w} x {h} px; x is the column, "
            "y the row from the top)"
        )
    c = int((sx - seg.offset_px[0] + 0.5) / seg.factor)
    r = int((sy - seg.offset_px[1] + 0.5) / seg.factor)
    if not (0 <= r < lab_img.shape[0] and 0 <= c < lab_img.shape[1]):
        raise ContourError(f"seed_px = ({sx:g}, {sy:g}): outside the region of interest")
    j = int(lab_img[r, c])
    if j == 0:
        dist, near = ndimage.distance_transform_edt(lab_img == 0, return_indices=True)
        rr, cc = near[0][r, c], near[1][r, c]
        if dist[r, c] <= 5:  # a seed on a dark detail at the rim or inside: its object
            return int(lab_img[rr, cc])
        q = seg.to_original_px(np.array([[rr, cc]], dtype=float))[0]
        raise ContourError(
            f"seed_px = ({sx:g}, {sy:g}) in {label} is not on an object (its colour is within "
            f"the threshold {seg.level:.1f} of the background); the nearest object pixel is "
            f"({q[0]:.0f}, {q[1]:.0f}) px"
        )
    return j
