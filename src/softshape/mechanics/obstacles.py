"""Rigid obstacles for contact statics: sphere, cylinder, plane and a polygonal prism.

Every obstacle lives in the world frame, in SI units, and answers one question: the signed
distance of points to its surface (positive outside) and the outward unit normal at the
closest surface point. The contact solver (:mod:`softshape.mechanics.contact`) uses nothing
else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float

__all__ = ["Cylinder", "Obstacle", "Plane", "Prism", "Sphere"]

_TINY = 1e-300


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


def _outward(d: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Length and direction of the rows of ``d``; ``fallback`` where a row is zero."""
    r = np.linalg.norm(d, axis=-1)
    safe = r > 1e-15
    n = np.where(safe[..., None], d / np.maximum(r, _TINY)[..., None], fallback)
    return r, n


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
        r, n = _outward(p - self.center_m, np.array([0.0, 0.0, 1.0]))
        return r - self.radius_m, n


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
        d = p - self.center_m
        radial = d - (d @ self.axis)[..., None] * self.axis
        r, n = _outward(radial, self._side)
        return r - self.radius_m, n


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
        Vertices [m] of a simple closed polygon in the x-y plane (either orientation; the
        closing edge is implied), ``M >= 3``.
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
        poly.flags.writeable = False
        object.__setattr__(self, "polygon_m", poly)

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shape = p.shape[:-1]
        q = p.reshape(-1, 3)[:, :2]
        a = self.polygon_m
        b = np.roll(a, -1, axis=0)
        e = b - a  # (M, 2)
        w = q[:, None, :] - a[None, :, :]  # (N, M, 2)
        t = np.clip(np.einsum("nmk,mk->nm", w, e) / np.einsum("mk,mk->m", e, e), 0.0, 1.0)
        closest = a[None] + t[..., None] * e[None]  # (N, M, 2)
        dist2 = np.sum((q[:, None, :] - closest) ** 2, axis=-1)
        k = np.argmin(dist2, axis=1)
        rows = np.arange(q.shape[0])
        dist = np.sqrt(dist2[rows, k])
        # even-odd rule: inside when a ray towards +x crosses an odd number of edges
        ya, yb = a[:, 1], b[:, 1]
        straddles = (ya[None] > q[:, 1:2]) != (yb[None] > q[:, 1:2])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[None, :, 0] + (q[:, 1:2] - ya[None]) * e[None, :, 0] / (yb - ya)[None]
        inside = np.sum(straddles & (x_cross > q[:, 0:1]), axis=1) % 2 == 1
        # outward normals: of each edge, and at each vertex the mean of its two edges'; along
        # an edge the normal is blended linearly between its vertices' (continuous along the
        # outline, so that a contact sliding over a fine polygon does not see it faceted)
        edge_n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
        area = np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
        edge_n = edge_n if area > 0 else -edge_n  # outward for either orientation
        vert_n = edge_n + np.roll(edge_n, 1, axis=0)
        vert_n /= np.linalg.norm(vert_n, axis=1)[:, None]
        tk = t[rows, k][:, None]
        blend = (1.0 - tk) * vert_n[k] + tk * np.roll(vert_n, -1, axis=0)[k]
        _r, n2 = _outward(blend, edge_n[k])
        normal = np.zeros((q.shape[0], 3))
        normal[:, :2] = n2
        signed = np.where(inside, -dist, dist)
        return signed.reshape(shape), normal.reshape((*shape, 3))
