"""Photo-like test images of objects with known outlines: shading, a specular highlight, a
soft cast shadow, a textured table, camera blur, sensor noise and JPEG compression.

Pixel ``(row r, column c)`` has its centre at ``(x, y) = (c, r)``; the true outline is the
ellipse of semi-axes ``a, b`` centred at ``(cx, cy)``, its ``a`` axis tilted by ``tilt_rad``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Ellipse:
    cx: float
    cy: float
    a: float
    b: float
    tilt_rad: float = 0.0

    def local(self, x, y):
        c, s = np.cos(self.tilt_rad), np.sin(self.tilt_rad)
        dx, dy = x - self.cx, y - self.cy
        return (dx * c + dy * s) / self.a, (-dx * s + dy * c) / self.b

    def points(self, n: int = 20000) -> np.ndarray:
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        c, s = np.cos(self.tilt_rad), np.sin(self.tilt_rad)
        u, v = self.a * np.cos(t), self.b * np.sin(t)
        return np.column_stack([self.cx + u * c - v * s, self.cy + u * s + v * c])

    def perimeter(self) -> float:
        p = self.points(200000)
        return float(np.sum(np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1)))


def distance_to(e: Ellipse, xy: np.ndarray) -> np.ndarray:
    """Distance of points ``xy`` (M, 2) to the ellipse [px] (nearest of a dense sampling,
    refined on the segment)."""
    from scipy.spatial import cKDTree

    p = e.points(40000)
    _, i = cKDTree(p).query(xy)
    best = np.full(len(xy), np.inf)
    for j in (i - 1, i):
        a, b = p[j % len(p)], p[(j + 1) % len(p)]
        d = b - a
        t = np.clip(np.einsum("ij,ij->i", xy - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        best = np.minimum(best, np.linalg.norm(xy - a - t[:, None] * d, axis=1))
    return best


def render(
    shape: tuple[int, int],
    obj: Ellipse,
    *,
    colour=(0.85, 0.35, 0.10),
    table=(0.78, 0.72, 0.62),
    seed: int = 0,
    ss: int = 4,
    blur_px: float = 0.7,
    noise: float = 0.01,
    jpeg_quality: int | None = 90,
    shadow: bool = True,
    highlight: bool = True,
    texture: bool = True,
) -> np.ndarray:
    """An 8-bit RGB photo-like image ``(H, W, 3)`` of the object on a table."""
    rng = np.random.default_rng(seed)
    h, w = shape
    # table: colour with a low-frequency shading gradient and wood-like grain
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    img = np.empty((h, w, 3))
    light = 1.0 - 0.12 * (xx / w) - 0.06 * (yy / h)
    grain = np.zeros((h, w))
    if texture:
        grain = 0.04 * np.sin(2 * np.pi * (yy / 23.0 + 0.3 * np.sin(xx / 97.0)))
        grain += ndimage.gaussian_filter(rng.normal(0, 0.25, (h, w)), 2.0)
    for k in range(3):
        img[:, :, k] = table[k] * (light + grain)
    if shadow:  # soft cast shadow: the ellipse offset towards +x,+y and blurred
        sh = Ellipse(obj.cx + 0.18 * obj.a, obj.cy + 0.22 * obj.b, obj.a, obj.b, obj.tilt_rad)
        u, v = sh.local(xx, yy)
        s = ndimage.gaussian_filter((u * u + v * v <= 1).astype(float), 0.12 * obj.b)
        img *= (1 - 0.45 * s)[:, :, None]
    # the object, supersampled coverage with shading and a highlight
    off = (np.arange(ss) + 0.5) / ss - 0.5
    cov = np.zeros((h, w))
    shade = np.zeros((h, w))
    for oy in off:
        for ox in off:
            u, v = obj.local(xx + ox, yy + oy)
            r2 = u * u + v * v
            inside = r2 <= 1
            nz = np.sqrt(np.clip(1 - r2, 0, 1))
            lam = np.clip(0.35 + 0.65 * (-0.45 * u - 0.45 * v + 0.77 * nz), 0.15, 1.0)
            cov += inside
            shade += inside * lam
    cov /= ss * ss
    lam = np.where(cov > 0, shade / np.maximum(cov * ss * ss, 1e-9), 0)
    objimg = np.stack([colour[k] * lam for k in range(3)], axis=2)
    if highlight:
        u, v = obj.local(xx, yy)
        spec = np.exp(-((u + 0.35) ** 2 + (v + 0.35) ** 2) / (2 * 0.08**2))
        objimg = objimg + 0.9 * spec[:, :, None] * (1 - objimg)
    if texture:
        objimg *= (1 + ndimage.gaussian_filter(rng.normal(0, 0.15, (h, w)), 1.0))[:, :, None]
    img = img * (1 - cov[:, :, None]) + objimg * cov[:, :, None]
    if blur_px > 0:
        img = ndimage.gaussian_filter(img, (blur_px, blur_px, 0))
    img += rng.normal(0, noise, img.shape)
    out = np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)
    if jpeg_quality is not None:
        import imageio.v3 as iio

        buf = iio.imwrite("<bytes>", out, extension=".jpg", quality=jpeg_quality)
        out = iio.imread(io.BytesIO(buf), extension=".jpg")
    return out


def paste_marker(img: np.ndarray, *, marker_id: int, side_px: int, x0: int, y0: int) -> None:
    """Paste an ArUco 4x4 marker (OpenCV's own drawing) with a white margin, in place."""
    import cv2

    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    m = cv2.aruco.generateImageMarker(d, marker_id, side_px)
    q = side_px // 4
    img[y0 - q : y0 + side_px + q, x0 - q : x0 + side_px + q] = 250
    img[y0 : y0 + side_px, x0 : x0 + side_px] = m[:, :, None]
