"""Curves given at stations: Hermite interpolation of positions, frames and Jacobians.

:class:`StationCurveMixin` is the one interpolator of a centreline known at stations, shared
by :class:`softshape.mechanics.RodSolution` and :class:`softshape.models.Shape`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._geometry import matrix_from_quaternion, quaternion_from_matrix, quaternion_multiply
from .._validation import SoftshapeError, as_array

__all__ = ["StationCurveMixin", "StationJacobians"]


# ----------------------------------------------------------------------------------------------
# station interpolation (the single implementation shared by RodSolution and models.Shape)
# ----------------------------------------------------------------------------------------------
def _pure(u: np.ndarray) -> np.ndarray:
    """Pure quaternions ``(0, u)`` of vectors ``(..., 3)``."""
    return np.concatenate([np.zeros((*u.shape[:-1], 1)), u], axis=-1)


def _interval_index(s_nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Index ``i`` of the non-degenerate node interval ``[s_i, s_i+1]`` holding each ``s``."""
    i = np.searchsorted(s_nodes, s, side="right") - 1
    return np.clip(i, 0, len(s_nodes) - 2)


def _hermite(
    s_nodes: np.ndarray, f: np.ndarray, df: np.ndarray, ddf: np.ndarray | None, s: np.ndarray
) -> np.ndarray:
    """Cubic (``ddf`` None) or quintic Hermite interpolation of node data ``(N, ...)`` at ``s``."""
    return _hermite_at(f, df, ddf, *_hermite_nodes(s_nodes, s))


def _hermite_nodes(s_nodes: np.ndarray, s: np.ndarray):
    """The node intervals ``i`` of :func:`_hermite` at ``s``, their lengths ``h`` and the
    local coordinates ``t`` in ``[0, 1]``."""
    i = _interval_index(s_nodes, s)
    h = s_nodes[i + 1] - s_nodes[i]
    return i, h, (s - s_nodes[i]) / h


def _hermite_at(
    f: np.ndarray,
    df: np.ndarray,
    ddf: np.ndarray | None,
    i: np.ndarray,
    h: np.ndarray,
    t: np.ndarray,
) -> np.ndarray:
    """:func:`_hermite` on the node intervals ``i`` (``i + 1`` the next node of ``f``), lengths
    ``h`` and local coordinates ``t`` of :func:`_hermite_nodes`."""
    extra = (1,) * (f.ndim - 1)
    t = t.reshape(-1, *extra)
    h = h.reshape(-1, *extra)
    f0, f1, d0, d1 = f[i], f[i + 1], df[i] * h, df[i + 1] * h
    t2 = t * t
    t3 = t2 * t
    if ddf is None:
        h00 = 2 * t3 - 3 * t2 + 1
        h10 = t3 - 2 * t2 + t
        h01 = -2 * t3 + 3 * t2
        h11 = t3 - t2
        return h00 * f0 + h10 * d0 + h01 * f1 + h11 * d1
    e0, e1 = ddf[i] * h * h, ddf[i + 1] * h * h
    t4 = t3 * t
    t5 = t4 * t
    H0 = 1 - 10 * t3 + 15 * t4 - 6 * t5
    H1 = t - 6 * t3 + 8 * t4 - 3 * t5
    H2 = 0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5
    H3 = 10 * t3 - 15 * t4 + 6 * t5
    H4 = -4 * t3 + 7 * t4 - 3 * t5
    H5 = 0.5 * t3 - t4 + 0.5 * t5
    return H0 * f0 + H1 * d0 + H2 * e0 + H3 * f1 + H4 * d1 + H5 * e1


def _tangent_rate(u: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``p'' = u2 d1 - u1 d2`` from curvatures ``u`` (..., 3) and frames ``R`` (..., 3, 3)."""
    return u[..., 1, None] * R[..., :, 0] - u[..., 0, None] * R[..., :, 1]


def _uniform_points(
    s_nodes: np.ndarray, p: np.ndarray, d3: np.ndarray, d2p: np.ndarray | None, n: int
) -> np.ndarray:
    """``n`` points uniform in arc length of a centreline at stations ``s_nodes`` (N,), from its
    positions ``p``, tangents ``d3`` and (quintic; cubic when None) ``d2p``, (N, 3) each ->
    (n, 3); the end points exactly."""
    s = np.linspace(s_nodes[0], s_nodes[-1], n)
    out = _hermite(s_nodes, p, d3, d2p, s)
    out[0] = p[0]
    out[-1] = p[-1]
    return out


def _uniform_points_flat(
    s_nodes: np.ndarray,
    p: np.ndarray,
    d3: np.ndarray,
    d2p: np.ndarray,
    offsets: np.ndarray,
    groups: list[list[int]],
    n: int,
) -> np.ndarray:
    """:func:`_uniform_points` of many centrelines at once (the same points, computed as one
    interpolation): centreline ``j`` has the stations ``s_nodes[offsets[j]:offsets[j + 1]]``
    (and the rows of ``p``, ``d3``, ``d2p`` (sum N, 3) there); ``groups`` lists the
    centrelines with the same stations. Returns (m, n, 3)."""
    m = len(offsets) - 1
    if m == 0:
        return np.empty((0, n, 3))
    # every group's stations at once, padded with +inf
    first = np.array([members[0] for members in groups], dtype=np.int64)
    start, size = offsets[first], offsets[first + 1] - offsets[first]
    cols = np.arange(int(size.max()))
    valid = cols < size[:, None]
    own = np.full(valid.shape, np.inf)
    own[valid] = s_nodes[(start[:, None] + cols)[valid]]
    G = len(first)
    sq = np.linspace(own[:, 0], own[np.arange(G), size - 1], n, axis=-1)  # each group's linspace
    # the node intervals of :func:`_hermite_nodes`: searchsorted right = the count of stations
    # <= s (in blocks of groups: a bounded comparison array), minus one, clipped
    i = np.empty((G, n), dtype=np.int64)
    block = max(1, 4_000_000 // max(n * cols.size, 1))
    for a in range(0, G, block):
        i[a : a + block] = (own[a : a + block, None, :] <= sq[a : a + block, :, None]).sum(-1)
    i = np.clip(i - 1, 0, (size - 2)[:, None])
    g = np.arange(G)[:, None]
    hg = own[g, i + 1] - own[g, i]
    tg = (sq - own[g, i]) / hg
    gid = np.empty(m, dtype=np.int64)
    for k, members in enumerate(groups):
        gid[members] = k
    node = offsets[:-1, None] + i[gid]
    out = _hermite_at(p, d3, d2p, node.ravel(), hg[gid].ravel(), tg[gid].ravel()).reshape(m, n, 3)
    out[:, 0] = p[offsets[:-1]]
    out[:, -1] = p[offsets[1:] - 1]
    return out


@dataclass(frozen=True, eq=False)
class StationJacobians:
    """Derivatives of a shape with respect to the chamber pressures.

    Attributes
    ----------
    tip : ndarray, shape (6, n_chambers)
        Rows 0-2: ``d p(L) / dP`` [m/Pa]; rows 3-5: ``d theta(L) / dP`` [rad/Pa], the tip
        orientation change as a world-frame rotation vector (``dR(L) = [dtheta]x R(L)``).
    position : ndarray, shape (N, 3, n_chambers)
        ``dp / dP`` at the stations [m/Pa].
    tangent : ndarray, shape (N, 3, n_chambers)
        ``d d3 / dP`` at the stations [1/Pa] (derivative of ``p'``).
    tangent_rate : ndarray, shape (N, 3, n_chambers), or None
        ``d p'' / dP`` at the stations [1/(m Pa)]; enables quintic interpolation.
    rotation : ndarray, shape (N, 3, n_chambers), or None
        Frame change at the stations as world-frame rotation vectors [rad/Pa].
    base_moment : ndarray, shape (3, n_chambers), or None
        ``d m(0) / dP`` [N m / Pa] (rod model), used to warm-start nearby solves.
    """

    tip: np.ndarray
    position: np.ndarray
    tangent: np.ndarray
    tangent_rate: np.ndarray | None = None
    rotation: np.ndarray | None = None
    base_moment: np.ndarray | None = None


class StationCurveMixin:
    """Interpolation and queries on a centreline given at stations.

    Used by :class:`RodSolution` and :class:`softshape.models.Shape` (one implementation).
    The host defines the attributes ``s_m`` (N,), ``p`` (N, 3), ``R`` (N, 3, 3), ``u``
    ((N, 3) or None), ``n``, ``m`` ((N, 3) or None), ``jacobians`` (:class:`StationJacobians`
    or None) and a mutable dict ``_cache``. ``s_m`` is non-decreasing; a station may be repeated
    (at a section boundary or a point load) to hold the one-sided limits of ``n``, ``m``, ``u``.

    Positions are interpolated with quintic Hermite polynomials in arc length (using
    ``p' = d3`` and ``p'' = u2 d1 - u1 d2``; cubic when ``u`` is unknown), frames with cubic
    Hermite quaternions (``q' = q (0, u) / 2``; geodesic when ``u`` is unknown).
    """

    s_m: np.ndarray
    p: np.ndarray
    R: np.ndarray
    u: np.ndarray | None
    n: np.ndarray | None
    m: np.ndarray | None
    jacobians: StationJacobians | None
    _cache: dict

    # -- basic queries ------------------------------------------------------------------------
    @property
    def length_m(self) -> float:
        """Arc length ``L`` of the centreline [m]."""
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def tip_position(self) -> np.ndarray:
        """Tip position ``p(L)`` [m], shape (3,)."""
        return self.p[-1].copy()

    @property
    def tip_rotation(self) -> np.ndarray:
        """Tip frame ``R(L) = [d1 d2 d3]`` (columns, world frame), shape (3, 3)."""
        return self.R[-1].copy()

    def _s_query(self, s: object) -> tuple[np.ndarray, tuple[int, ...]]:
        a = as_array(s, "s", unit="m")
        shp = a.shape
        a = a.reshape(-1)
        lo, hi = self.s_m[0], self.s_m[-1]
        tol = 1e-9 * max(hi - lo, 1e-300)
        if a.size and (a.min() < lo - tol or a.max() > hi + tol):
            raise SoftshapeError(
                f"s [m] = {a.min():.6g}..{a.max():.6g}: expected arc lengths within "
                f"[{lo:.6g}, {hi:.6g}] m"
            )
        return np.clip(a, lo, hi), shp

    def _d2p(self) -> np.ndarray | None:
        if self.u is None:
            return None
        if "d2p" not in self._cache:
            self._cache["d2p"] = _tangent_rate(self.u, self.R)
        return self._cache["d2p"]

    def _quat(self) -> np.ndarray:
        if "quat" not in self._cache:
            q = quaternion_from_matrix(self.R)
            # continuous sign along the rod
            for k in range(1, len(q)):
                if np.dot(q[k], q[k - 1]) < 0:
                    q[k] = -q[k]
            self._cache["quat"] = q
        return self._cache["quat"]

    def at(self, s: object) -> np.ndarray:
        """Positions at arc lengths ``s`` [m] -> ``(*s.shape, 3)`` [m]."""
        sq, shp = self._s_query(s)
        d3 = self.R[:, :, 2]
        out = _hermite(self.s_m, self.p, d3, self._d2p(), sq)
        return out.reshape(*shp, 3)

    def points(self, n: int = 100) -> np.ndarray:
        """``n`` points uniform in arc length, base first and tip last -> ``(n, 3)`` [m]."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise SoftshapeError(f"n = {n!r}: expected an integer number of points >= 2")
        return _uniform_points(self.s_m, self.p, self.R[:, :, 2], self._d2p(), int(n))

    def tangents(self, s: object) -> np.ndarray:
        """Unit tangents ``d3`` at arc lengths ``s`` -> ``(*s.shape, 3)``."""
        return self.frames(s)[..., :, 2]

    def frames(self, s: object) -> np.ndarray:
        """Material frames ``R = [d1 d2 d3]`` at arc lengths ``s`` -> ``(*s.shape, 3, 3)``."""
        sq, shp = self._s_query(s)
        q = self._quat()
        i = _interval_index(self.s_m, sq)
        h = (self.s_m[i + 1] - self.s_m[i])[:, None]
        t = ((sq - self.s_m[i]) / h[:, 0])[:, None]
        q0, q1 = q[i], q[i + 1]
        if self.u is not None:
            dq0 = 0.5 * quaternion_multiply(q0, _pure(self.u[i])) * h
            dq1 = 0.5 * quaternion_multiply(q1, _pure(self.u[i + 1])) * h
            t2 = t * t
            t3 = t2 * t
            qq = (
                (2 * t3 - 3 * t2 + 1) * q0
                + (t3 - 2 * t2 + t) * dq0
                + (-2 * t3 + 3 * t2) * q1
                + (t3 - t2) * dq1
            )
        else:  # normalised linear blend of neighbouring quaternions (geodesic up to O(h^2))
            qq = (1 - t) * q0 + t * q1
        return matrix_from_quaternion(qq).reshape(*shp, 3, 3)

    # -- internal wrench (rod model) ----------------------------------------------------------
    def internal_force(self, s: object | None = None) -> np.ndarray:
        """Internal force ``n`` [N] (world frame): at the stations, or at arc lengths ``s``.

        Between stations ``n`` is linear in ``s`` (exact for piecewise constant ``mu``). At a
        repeated station (a point load) the value of the distal side is returned.
        """
        if self.n is None:
            raise SoftshapeError(
                "internal_force: this shape carries no internal forces "
                "(only the rod model computes them)"
            )
        if s is None:
            return self.n.copy()
        sq, shp = self._s_query(s)
        i = _interval_index(self.s_m, sq)
        t = ((sq - self.s_m[i]) / (self.s_m[i + 1] - self.s_m[i]))[:, None]
        return ((1 - t) * self.n[i] + t * self.n[i + 1]).reshape(*shp, 3)

    def internal_moment(self, s: object | None = None) -> np.ndarray:
        """Internal moment ``m`` [N m] (world frame): at the stations, or at arc lengths ``s``.

        Cubic Hermite between stations with ``m' = n x d3``.
        """
        if self.m is None or self.n is None:
            raise SoftshapeError(
                "internal_moment: this shape carries no internal moments "
                "(only the rod model computes them)"
            )
        if s is None:
            return self.m.copy()
        sq, shp = self._s_query(s)
        dm = np.cross(self.n, self.R[:, :, 2])
        return _hermite(self.s_m, self.m, dm, None, sq).reshape(*shp, 3)

    # -- Jacobians ----------------------------------------------------------------------------
    def _require_jac(self) -> StationJacobians:
        if self.jacobians is None:
            raise SoftshapeError(
                "no Jacobian available: solve with jacobian=True "
                "(e.g. solve_statics(..., jacobian=True))"
            )
        return self.jacobians

    @property
    def tip_jacobian(self) -> np.ndarray:
        """``(6, n_chambers)``: ``dp(L)/dP`` [m/Pa] (rows 0-2), ``dtheta(L)/dP`` [rad/Pa] (3-5).

        The orientation rows are the world-frame rotation vector of the tip frame change.
        """
        return self._require_jac().tip.copy()

    def shape_jacobian(self, s: object) -> np.ndarray:
        """Derivative of the positions at arc lengths ``s`` with respect to the pressures.

        Returns
        -------
        ndarray, shape (len(s), 3, n_chambers)
            ``dp(s)/dP`` [m/Pa]; interpolated between stations with the same Hermite scheme as
            :meth:`at`, so it is the derivative of :meth:`at`.
        """
        jac = self._require_jac()
        sq, shp = self._s_query(s)
        out = _hermite(self.s_m, jac.position, jac.tangent, jac.tangent_rate, sq)
        return out.reshape(*shp, 3, jac.position.shape[-1])
