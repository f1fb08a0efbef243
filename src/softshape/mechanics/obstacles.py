"""Rigid obstacles for contact statics: sphere, cylinder, plane and a polygonal prism.

Every obstacle lives in the world frame, in SI units, and answers one question: the signed
distance of points to its surface (positive outside) and the outward unit normal at the
closest surface point. The contact solver (:mod:`softshape.mechanics.contact`) uses nothing
else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._kernel_cache import njit
from .._validation import SoftshapeError, as_array, as_finite_float

__all__ = ["Cylinder", "Obstacle", "Plane", "Prism", "Sphere"]

_TINY = 1e-300
_Z = np.array([0.0, 0.0, 1.0])
_NO_AXIS = np.zeros(3)  # a sphere: the whole of p - center is radial
_FD_STEP = 1e-6  # [m] of the normals' central differences: far below any grasped feature


def _vec3(value: object, name: str, unit: str) -> np.ndarray:
    a = as_array(value, name, shape=(3,), unit=unit).copy()
    a.flags.writeable = False
    return a


def _unit3(value: object, name: str) -> np.ndarray:
    a = as_array(value, name, shape=(3,), unit="1").copy()
    norm = float(np.linalg.norm(a))
    if not norm > 1e-12:
        raise SoftshapeError(f"{name} = {a.tolist()}: expected a non-zero direction vector")
    a /= norm
    a.flags.writeable = False
    return a


def _positive(value: object, name: str) -> float:
    r = as_finite_float(value, name, unit="m")
    if not r > 0.0:
        raise SoftshapeError(f"{name} = {r!r} m: expected a positive radius")
    return r


def _radial_into(p, center, radius, axis, fallback, d_out, n_out) -> None:
    """:func:`_radial_query` of points ``p`` (N, 3) into ``d_out`` (N,), ``n_out`` (N, 3)
    (float64, C-contiguous)."""
    _radial_nb(np.ascontiguousarray(p, dtype=float), center, radius, axis, fallback, d_out, n_out)


def _radial_query(p, center, radius, axis, fallback):
    """Distance ``|radial| - radius`` and direction of ``radial`` (the rows of ``p - center``
    (..., 3), without their component along ``axis``; ``fallback`` where it vanishes)."""
    q = np.ascontiguousarray(p, dtype=float)
    shape = q.shape[:-1]
    q = q.reshape(-1, 3)
    d = np.empty(q.shape[0])
    n = np.empty((q.shape[0], 3))
    _radial_nb(q, center, radius, axis, fallback, d, n)
    return d.reshape(shape), n.reshape((*shape, 3))


@njit(cache=True)
def _radial_nb(p, c, radius, axis, fallback, d_out, n_out):  # pragma: no cover - compiled
    """The loop of :func:`_radial_query` (fills ``d_out`` (N,), ``n_out`` (N, 3))."""
    for i in range(p.shape[0]):
        x, y, z = p[i, 0] - c[0], p[i, 1] - c[1], p[i, 2] - c[2]
        a = x * axis[0] + y * axis[1] + z * axis[2]
        x, y, z = x - a * axis[0], y - a * axis[1], z - a * axis[2]
        r = np.sqrt(x * x + y * y + z * z)
        d_out[i] = r - radius
        if r > 1e-15:
            n_out[i, 0], n_out[i, 1], n_out[i, 2] = x / r, y / r, z / r
        else:
            n_out[i, 0], n_out[i, 1], n_out[i, 2] = fallback[0], fallback[1], fallback[2]


def _radial_derivative(p, center, axis, fallback) -> np.ndarray:
    """``d normal / d point`` (N, 3, 3) [1/m] of the radial normal of :func:`_radial_query` at
    the points ``p`` (N, 3): ``(I - axis axis^T - n n^T) / r``."""
    q = np.ascontiguousarray(np.asarray(p, dtype=float).reshape(-1, 3))
    out = np.empty((q.shape[0], 3, 3))
    _radial_derivative_nb(q, center, axis, fallback, out)
    return out


@njit(cache=True)
def _radial_derivative_nb(p, c, axis, fallback, out):  # pragma: no cover - compiled
    """The loop of :func:`_radial_derivative` (fills ``out`` (N, 3, 3))."""
    n = np.empty(3)
    for i in range(p.shape[0]):
        x, y, z = p[i, 0] - c[0], p[i, 1] - c[1], p[i, 2] - c[2]
        a = x * axis[0] + y * axis[1] + z * axis[2]
        x, y, z = x - a * axis[0], y - a * axis[1], z - a * axis[2]
        r = np.sqrt(x * x + y * y + z * z)
        if r > 1e-15:
            n[0], n[1], n[2] = x / r, y / r, z / r
        else:
            n[0], n[1], n[2] = fallback[0], fallback[1], fallback[2]
        inv = 1.0 / max(r, _TINY)
        for e in range(3):
            for f in range(3):
                eye = 1.0 if e == f else 0.0
                out[i, e, f] = (eye - axis[e] * axis[f] - n[e] * n[f]) * inv


class Obstacle:
    """Base of the rigid obstacles (see :meth:`signed_distance`)."""

    def signed_distance(self, points_m: object) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance to the surface and outward normal at the closest surface point.

        Parameters
        ----------
        points_m : array_like, shape (..., 3)
            Points [m], world frame.

        Returns
        -------
        distance_m : ndarray, shape (...)
            Positive outside the obstacle, negative inside [m].
        normal : ndarray, shape (..., 3)
            Outward unit normal of the surface at the closest point.
        """
        p = np.asarray(points_m, dtype=float)
        if p.shape[-1:] != (3,):
            raise SoftshapeError(f"points_m has shape {p.shape}: expected (..., 3) in m")
        return self._distance(p)

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _distance_into(self, p: np.ndarray, d_out: np.ndarray, n_out: np.ndarray) -> None:
        """:meth:`_distance` of points ``p`` (N, 3) written into ``d_out`` (N,) and ``n_out``
        (N, 3); the radial obstacles fill them without new arrays."""
        d, n = self._distance(p)
        d_out[...] = d
        n_out[...] = n

    def normal_derivative(self, points_m: np.ndarray) -> np.ndarray:
        """Derivative ``d normal / d point`` [1/m] of the outward normal at ``points_m``.

        Parameters
        ----------
        points_m : ndarray, shape (N, 3)
            Points [m], world frame.

        Returns
        -------
        ndarray, shape (N, 3, 3)
            ``D[i, a, b] = d normal_a / d x_b`` (the curvature of the surface seen from the
            point; zero for a plane). Central differences of :meth:`signed_distance` unless the
            obstacle knows it in closed form.
        """
        p = np.asarray(points_m, dtype=float).reshape(-1, 3)
        h = _FD_STEP
        probe = p[:, None, None, :] + h * np.array([1.0, -1.0])[None, :, None, None] * np.eye(3)
        _d, n = self._distance(probe.reshape(-1, 3))
        n = n.reshape(p.shape[0], 2, 3, 3)  # (point, sign, axis b, component a)
        return np.swapaxes((n[:, 0] - n[:, 1]) / (2 * h), 1, 2)


@dataclass(frozen=True, init=False)
class Sphere(Obstacle):
    """A rigid ball.

    Parameters
    ----------
    center_m : array_like, shape (3,)
        Centre [m], world frame.
    radius_m : float
        Radius [m], positive.
    """

    center_m: np.ndarray
    radius_m: float

    def __init__(self, center_m: object, radius_m: float) -> None:
        object.__setattr__(self, "center_m", _vec3(center_m, "Sphere.center_m", "m"))
        object.__setattr__(self, "radius_m", _positive(radius_m, "Sphere.radius_m"))

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _radial_query(p, self.center_m, self.radius_m, _NO_AXIS, _Z)

    def _distance_into(self, p: np.ndarray, d_out: np.ndarray, n_out: np.ndarray) -> None:
        _radial_into(p, self.center_m, self.radius_m, _NO_AXIS, _Z, d_out, n_out)

    def normal_derivative(self, points_m: np.ndarray) -> np.ndarray:
        return _radial_derivative(points_m, self.center_m, _NO_AXIS, _Z)


@dataclass(frozen=True, init=False)
class Cylinder(Obstacle):
    """A rigid circular cylinder of infinite length.

    Parameters
    ----------
    center_m : array_like, shape (3,)
        A point of the cylinder's axis [m], world frame.
    radius_m : float
        Radius [m], positive.
    axis : array_like, shape (3,)
        Direction of the axis (normalised here). Default ``(0, 0, 1)``: the planar fingers bend
        in the x-y plane, so a cylinder along z is the round object they grasp.
    """

    center_m: np.ndarray
    radius_m: float
    axis: np.ndarray

    def __init__(self, center_m: object, radius_m: float, axis: object = (0.0, 0.0, 1.0)) -> None:
        object.__setattr__(self, "center_m", _vec3(center_m, "Cylinder.center_m", "m"))
        object.__setattr__(self, "radius_m", _positive(radius_m, "Cylinder.radius_m"))
        object.__setattr__(self, "axis", _unit3(axis, "Cylinder.axis"))
        side = np.cross(self.axis, [1.0, 0.0, 0.0])
        if np.linalg.norm(side) < 1e-6:
            side = np.cross(self.axis, [0.0, 1.0, 0.0])
        # normal used on the axis itself, where any radial direction is as good
        object.__setattr__(self, "_side", side / np.linalg.norm(side))

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _radial_query(p, self.center_m, self.radius_m, self.axis, self._side)

    def _distance_into(self, p: np.ndarray, d_out: np.ndarray, n_out: np.ndarray) -> None:
        _radial_into(p, self.center_m, self.radius_m, self.axis, self._side, d_out, n_out)

    def normal_derivative(self, points_m: np.ndarray) -> np.ndarray:
        return _radial_derivative(points_m, self.center_m, self.axis, self._side)


@dataclass(frozen=True, init=False)
class Plane(Obstacle):
    """A rigid half-space bounded by a plane (the table, a wall).

    Parameters
    ----------
    point_m : array_like, shape (3,)
        A point of the plane [m], world frame.
    normal : array_like, shape (3,)
        Outward normal (normalised here): the free side is where ``(x - point) . normal > 0``.
    """

    point_m: np.ndarray
    normal: np.ndarray

    def __init__(self, point_m: object, normal: object) -> None:
        object.__setattr__(self, "point_m", _vec3(point_m, "Plane.point_m", "m"))
        object.__setattr__(self, "normal", _unit3(normal, "Plane.normal"))

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = (p - self.point_m) @ self.normal
        return d, np.broadcast_to(self.normal, p.shape).copy()

    def normal_derivative(self, points_m: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(points_m).reshape(-1, 3).shape[0], 3, 3))


@dataclass(frozen=True, init=False)
class Prism(Obstacle):
    """A rigid prism: a closed planar polygon in the world x-y plane extruded along z.

    The shape of a grasped object seen from above (a grasp contour) as an obstacle for the
    planar fingers, which bend in the x-y plane.

    The distance is to the polygon itself; the normal is blended along each edge between the
    mean normals of its end vertices, so that it turns continuously along a finely sampled
    smooth outline (the sampled object it approximates).

    Parameters
    ----------
    polygon_m : array_like, shape (M, 2)
        Vertices [m] of a simple closed polygon in the x-y plane (either orientation, kept
        counter-clockwise; the closing edge is implied), ``M >= 3``.
    """

    polygon_m: np.ndarray

    def __init__(self, polygon_m: object) -> None:
        poly = as_array(polygon_m, "Prism.polygon_m", unit="m").copy()
        if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
            raise SoftshapeError(
                f"Prism.polygon_m has shape {poly.shape}: expected (M, 2) vertices in m, M >= 3"
            )
        if np.allclose(poly[0], poly[-1]):
            poly = poly[:-1]
        nxt = np.roll(poly, -1, axis=0)
        area = 0.5 * float(np.sum(poly[:, 0] * nxt[:, 1] - nxt[:, 0] * poly[:, 1]))
        if not abs(area) > 1e-300:
            raise SoftshapeError("Prism.polygon_m encloses no area: expected a closed outline")
        if area < 0:  # counter-clockwise: the edge normals (e_y, -e_x) point outwards
            poly = poly[::-1].copy()
        poly = np.ascontiguousarray(poly)
        poly.flags.writeable = False
        object.__setattr__(self, "polygon_m", poly)
        e = np.roll(poly, -1, axis=0) - poly
        edge_n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
        vert_n = edge_n + np.roll(edge_n, 1, axis=0)
        vert_n /= np.maximum(np.linalg.norm(vert_n, axis=1), 1e-300)[:, None]
        object.__setattr__(self, "_vertex_normals", np.ascontiguousarray(vert_n))
        object.__setattr__(self, "_chunk_boxes", _chunk_boxes(poly, _CHUNK))

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shape = p.shape[:-1]
        q = np.ascontiguousarray(p.reshape(-1, 3)[:, :2])
        signed, n2 = _polygon_query(q, self.polygon_m, self._vertex_normals, self._chunk_boxes)
        normal = np.zeros((q.shape[0], 3))
        normal[:, :2] = n2
        return signed.reshape(shape), normal.reshape((*shape, 3))

    def normal_derivative(self, points_m: np.ndarray) -> np.ndarray:
        """The central differences of :meth:`Obstacle.normal_derivative` in x and y only (the
        normal does not change along z): the same values."""
        p = np.asarray(points_m, dtype=float).reshape(-1, 3)
        h = _FD_STEP
        probe = p[:, None, None, :2] + h * np.array([1.0, -1.0])[None, :, None, None] * np.eye(2)
        q = np.ascontiguousarray(probe.reshape(-1, 2))
        _d, n2 = _polygon_query(q, self.polygon_m, self._vertex_normals, self._chunk_boxes)
        n2 = n2.reshape(p.shape[0], 2, 2, 2)  # (point, sign, axis b, component a)
        D = np.zeros((p.shape[0], 3, 3))
        D[:, :2, :2] = np.swapaxes((n2[:, 0] - n2[:, 1]) / (2 * h), 1, 2)
        return D


_CHUNK = 8  # edges per bounding box of the polygon query


def _chunk_boxes(poly: np.ndarray, size: int) -> np.ndarray:
    """Bounding boxes ``(x_min, x_max, y_min, y_max)`` (n_chunks, 4) [m] of the runs of
    ``size`` consecutive edges of the closed polygon ``poly`` (M, 2) (the last run shorter)."""
    m = poly.shape[0]
    boxes = np.empty(((m + size - 1) // size, 4))
    for c in range(boxes.shape[0]):
        k = np.arange(c * size, min((c + 1) * size, m) + 1) % m  # the runs' end vertices
        boxes[c] = (poly[k, 0].min(), poly[k, 0].max(), poly[k, 1].min(), poly[k, 1].max())
    return boxes


@njit(cache=True)
def _edge_d2(qx, qy, a, k, m):  # pragma: no cover - compiled
    """Squared distance of ``(qx, qy)`` to edge ``k`` of the polygon ``a`` and the edge
    parameter ``t`` of the closest point."""
    k1 = k + 1 if k + 1 < m else 0
    ax, ay = a[k, 0], a[k, 1]
    ex, ey = a[k1, 0] - ax, a[k1, 1] - ay
    t = ((qx - ax) * ex + (qy - ay) * ey) / (ex * ex + ey * ey)
    t = min(max(t, 0.0), 1.0)
    dx, dy = qx - (ax + t * ex), qy - (ay + t * ey)
    return dx * dx + dy * dy, t


@njit(cache=True)
def _polygon_query(q, a, vert_n, boxes):  # pragma: no cover - compiled
    """Signed distance to a closed polygon and the blended outward normal, per point.

    The closest point over all edges; inside by the even-odd rule (a ray towards +x); the
    normal blended along the closest edge between its end vertices' mean normals. The edges
    are visited in runs of ``_CHUNK`` with bounding boxes ``boxes`` (from
    :func:`_chunk_boxes`): a run whose box lies farther than a known edge (the previous
    point's closest) is skipped, and so is a run the ray cannot cross; the result is that of
    the plain loop over every edge.
    """
    n, m = q.shape[0], a.shape[0]
    size = _CHUNK
    signed = np.empty(n)
    normal = np.empty((n, 2))
    k_seed = 0
    for i in range(n):
        qx, qy = q[i, 0], q[i, 1]
        bound, _t = _edge_d2(qx, qy, a, k_seed, m)  # no closer edge lies in a farther box
        best, k_best, t_best = np.inf, 0, 0.0
        crossings = 0
        for c in range(boxes.shape[0]):
            x0, x1, y0, y1 = boxes[c, 0], boxes[c, 1], boxes[c, 2], boxes[c, 3]
            bx = x0 - qx if qx < x0 else (qx - x1 if qx > x1 else 0.0)
            by = y0 - qy if qy < y0 else (qy - y1 if qy > y1 else 0.0)
            near = bx * bx + by * by <= bound * (1.0 + 1e-9)  # (a margin for rounding)
            # the ray y = qy, x > qx can cross an edge of the run only within its box (the
            # crossing's x rounded: a margin of 1e-9 of the box)
            ray = y0 <= qy < y1 and qx <= x1 + 1e-9 * (abs(x1) + abs(x0))
            if not (near or ray):
                continue
            for k in range(c * size, min((c + 1) * size, m)):
                k1 = k + 1 if k + 1 < m else 0
                ax, ay = a[k, 0], a[k, 1]
                if near:
                    d2, t = _edge_d2(qx, qy, a, k, m)
                    if d2 < best:
                        best, k_best, t_best = d2, k, t
                if ray and (ay > qy) != (a[k1, 1] > qy):
                    ex, ey = a[k1, 0] - ax, a[k1, 1] - ay
                    if ax + (qy - ay) * ex / ey > qx:
                        crossings += 1
        k_seed = k_best
        k1 = k_best + 1 if k_best + 1 < m else 0
        nx = (1.0 - t_best) * vert_n[k_best, 0] + t_best * vert_n[k1, 0]
        ny = (1.0 - t_best) * vert_n[k_best, 1] + t_best * vert_n[k1, 1]
        r = np.sqrt(nx * nx + ny * ny)
        if r > 1e-15:
            nx, ny = nx / r, ny / r
        else:  # opposite vertex normals (a needle): the edge's own normal
            ex, ey = a[k1, 0] - a[k_best, 0], a[k1, 1] - a[k_best, 1]
            r = np.sqrt(ex * ex + ey * ey)
            nx, ny = ey / r, -ex / r
        normal[i, 0], normal[i, 1] = nx, ny
        d = np.sqrt(best)
        signed[i] = -d if crossings % 2 == 1 else d
    return signed, normal
