"""Static Kirchhoff rod solver for pressurised multi-section soft robots.

The model (``shared/notes/robots.md``, "Rod physics"; the paper's Eqs. 7-15 without small-angle
shortcuts) is an inextensible, unshearable Kirchhoff rod of arc length ``s`` in ``[0, L]``,
clamped at ``s = 0``:

* kinematics: ``p' = d3``, ``R' = R [u]x`` with ``R = [d1 d2 d3]`` (columns, world frame);
* constitutive law of section ``k``: ``m = R K_k (u - u*_k)``,
  ``K_k = diag((E + P_k) Ix, (E + P_k) Iy, G (Ix + Iy))``, ``P_k`` the sum of the pressures
  of the section's chambers (pressure stiffening; ``P_k = 0`` when switched off) and
  ``u*_k = K_k^-1 sum_j Psi_j P_j (sin beta_j, -cos beta_j, 0)``;
* equilibrium: ``n' + mu g = 0``, ``m' + p' x n = 0``, concentrated wrenches at given arc lengths,
  ``n(L) = F_tip``, ``m(L) = M_tip``.

All loads are dead loads in the world frame, so the internal force is explicit,
``n(s) = F_tip + sum_{s_i > s} F_i + g int_s^L mu``, and only the three components of the base
moment ``m(0)`` are unknown. :func:`solve_statics` shoots for them with Newton's method: the
state ``(p, q, m)`` (quaternion ``q`` of ``R``) is integrated from the base with classical RK4 on
a fixed grid (compiled with numba), together with its forward sensitivities with respect to
``m(0)`` (the Newton matrix) and, on request, to the chamber pressures (the Jacobians of the
shape, by the implicit function theorem on the shooting residual). Large tension loads make
simple shooting ill-conditioned (perturbations grow like ``exp(k s)``, ``k^2 = |n| / EI``): the
rod is then cut into segments (multiple shooting, unknown frame and moment at each segment
start). Newton is damped (natural-level test, a rotation trust region); when it fails, or finds
an unstable equilibrium (a focal point of ``dm(s)/dm(0)``), the loads are applied by
continuation from the unloaded rod along the stable branch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float
from .loads import Loads

__all__ = [
    "RodChamber",
    "RodSection",
    "RodSolution",
    "RodSpec",
    "StationCurveMixin",
    "StationJacobians",
    "solve_statics",
]

# Auto step rule: steps of an interval = ceil(length * curvature bound / h_theta) with
# h_theta = _STEP_COEF * (tol_m / L) ** 0.25 (RK4: error ~ L (h kappa)^4), clipped below.
_STEP_COEF = 3.0
_STEP_ANGLE_MAX = 0.25  # [rad] never coarser than this
_MIN_STEPS = 2
_LOAD_SCALE_CURV = 1.0
_MAX_STEP_ROT = 1.0  # [rad] largest frame rotation of one Newton step
# multiple shooting: one segment while k L <= _KL_SINGLE (k^2 = |n| / EI), else k L / _KL_SEGMENT
_KL_SINGLE = 2.0
_KL_SEGMENT = 0.75
_MAX_STEPS_TOTAL = 200_000


# ----------------------------------------------------------------------------------------------
# quaternion / rotation helpers (numpy, batched)
# ----------------------------------------------------------------------------------------------
def _quat_from_rot(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of rotation matrices ``(..., 3, 3)`` (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    shp = R.shape[:-2]
    Rf = R.reshape(-1, 3, 3)
    q = np.empty((Rf.shape[0], 4))
    tr = Rf[:, 0, 0] + Rf[:, 1, 1] + Rf[:, 2, 2]
    diag = np.stack([tr, Rf[:, 0, 0], Rf[:, 1, 1], Rf[:, 2, 2]], axis=-1)
    sel = np.argmax(diag, axis=-1)
    for k in range(Rf.shape[0]):
        r = Rf[k]
        c = sel[k]
        if c == 0:
            t = math.sqrt(max(1.0 + tr[k], 0.0)) * 2.0
            q[k] = (
                0.25 * t,
                (r[2, 1] - r[1, 2]) / t,
                (r[0, 2] - r[2, 0]) / t,
                (r[1, 0] - r[0, 1]) / t,
            )
        elif c == 1:
            t = math.sqrt(max(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 0.0)) * 2.0
            q[k] = (
                (r[2, 1] - r[1, 2]) / t,
                0.25 * t,
                (r[0, 1] + r[1, 0]) / t,
                (r[0, 2] + r[2, 0]) / t,
            )
        elif c == 2:
            t = math.sqrt(max(1.0 - r[0, 0] + r[1, 1] - r[2, 2], 0.0)) * 2.0
            q[k] = (
                (r[0, 2] - r[2, 0]) / t,
                (r[0, 1] + r[1, 0]) / t,
                0.25 * t,
                (r[1, 2] + r[2, 1]) / t,
            )
        else:
            t = math.sqrt(max(1.0 - r[0, 0] - r[1, 1] + r[2, 2], 0.0)) * 2.0
            q[k] = (
                (r[1, 0] - r[0, 1]) / t,
                (r[0, 2] + r[2, 0]) / t,
                (r[1, 2] + r[2, 1]) / t,
                0.25 * t,
            )
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[q[:, 0] < 0] *= -1.0
    return q.reshape(*shp, 4)


def _rot_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` (normalised first)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _qmul_pure(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``q (x) (0, u)``: q ``(..., 4)``, u ``(..., 3)`` -> ``(..., 4)``."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    u0, u1, u2 = np.moveaxis(u, -1, 0)
    return np.stack(
        [
            -x * u0 - y * u1 - z * u2,
            w * u0 + y * u2 - z * u1,
            w * u1 + z * u0 - x * u2,
            w * u2 + x * u1 - y * u0,
        ],
        axis=-1,
    )


# ----------------------------------------------------------------------------------------------
# station interpolation (the single implementation shared by RodSolution and models.Shape)
# ----------------------------------------------------------------------------------------------
def _interval_index(s_nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Index ``i`` of the non-degenerate node interval ``[s_i, s_i+1]`` holding each ``s``."""
    i = np.searchsorted(s_nodes, s, side="right") - 1
    return np.clip(i, 0, len(s_nodes) - 2)


def _hermite(
    s_nodes: np.ndarray, f: np.ndarray, df: np.ndarray, ddf: np.ndarray | None, s: np.ndarray
) -> np.ndarray:
    """Cubic (``ddf`` None) or quintic Hermite interpolation of node data ``(N, ...)`` at ``s``."""
    i = _interval_index(s_nodes, s)
    h = s_nodes[i + 1] - s_nodes[i]
    t = (s - s_nodes[i]) / h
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
            u = self.u
            self._cache["d2p"] = u[:, 1, None] * self.R[:, :, 0] - u[:, 0, None] * self.R[:, :, 1]
        return self._cache["d2p"]

    def _quat(self) -> np.ndarray:
        if "quat" not in self._cache:
            q = _quat_from_rot(self.R)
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
        s = np.linspace(self.s_m[0], self.s_m[-1], int(n))
        out = _hermite(self.s_m, self.p, self.R[:, :, 2], self._d2p(), s)
        out[0] = self.p[0]
        out[-1] = self.p[-1]
        return out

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
            dq0 = 0.5 * _qmul_pure(q0, self.u[i]) * h
            dq1 = 0.5 * _qmul_pure(q1, self.u[i + 1]) * h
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
        return _rot_from_quat(qq).reshape(*shp, 3, 3)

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


# ----------------------------------------------------------------------------------------------
# rod description
# ----------------------------------------------------------------------------------------------
def _pos(value: object, name: str, unit: str) -> float:
    return as_finite_float(value, name, unit=unit, positive=True)


@dataclass(frozen=True, kw_only=True)
class RodSection:
    """One section of constant cross-section and material.

    Parameters
    ----------
    length_m : float
        Section length [m], > 0.
    youngs_modulus_pa : float
        Young's modulus ``E`` [Pa], > 0.
    shear_modulus_pa : float
        Shear modulus ``G`` [Pa], > 0 (``E / (2 (1 + nu))`` for an isotropic material).
    second_moment_m4 : float or (float, float)
        Second moments of area ``(Ix, Iy)`` about ``d1`` and ``d2`` [m^4]; a scalar means
        ``Ix = Iy``. The torsional stiffness is ``G (Ix + Iy)``.
    linear_density_kg_m : float
        Mass per unit length ``mu`` [kg/m], >= 0.
    pressure_stiffening : bool
        Use ``E + P_k`` for the bending stiffness (the paper's Eq. 6); default True.
    """

    length_m: float
    youngs_modulus_pa: float
    shear_modulus_pa: float
    second_moment_m4: tuple[float, float]
    linear_density_kg_m: float
    pressure_stiffening: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "length_m", _pos(self.length_m, "RodSection.length_m", "m"))
        set_(
            self,
            "youngs_modulus_pa",
            _pos(self.youngs_modulus_pa, "RodSection.youngs_modulus_pa", "Pa"),
        )
        set_(
            self,
            "shear_modulus_pa",
            _pos(self.shear_modulus_pa, "RodSection.shear_modulus_pa", "Pa"),
        )
        I = np.atleast_1d(
            as_array(self.second_moment_m4, "RodSection.second_moment_m4", unit="m^4")
        )
        if I.shape == (1,):
            I = np.array([I[0], I[0]])
        if I.shape != (2,) or not np.all(I > 0):
            raise SoftshapeError(
                f"RodSection.second_moment_m4 = {I.tolist()} m^4: expected a positive number "
                "or a pair (Ix, Iy) of positive numbers"
            )
        set_(self, "second_moment_m4", (float(I[0]), float(I[1])))
        set_(
            self,
            "linear_density_kg_m",
            as_finite_float(
                self.linear_density_kg_m,
                "RodSection.linear_density_kg_m",
                unit="kg/m",
                nonnegative=True,
            ),
        )
        if not isinstance(self.pressure_stiffening, bool | np.bool_):
            raise SoftshapeError(
                f"RodSection.pressure_stiffening = {self.pressure_stiffening!r}: expected a bool"
            )
        set_(self, "pressure_stiffening", bool(self.pressure_stiffening))

    @classmethod
    def solid_circle(
        cls,
        *,
        length_m: float,
        radius_m: float,
        youngs_modulus_pa: float,
        poisson_ratio: float,
        density_kg_m3: float,
        pressure_stiffening: bool = False,
    ) -> RodSection:
        """A solid circular rod: ``I = pi r^4 / 4``, ``mu = rho pi r^2``, ``G = E/(2(1+nu))``."""
        r = _pos(radius_m, "radius_m", "m")
        nu = as_finite_float(poisson_ratio, "poisson_ratio")
        if not -1.0 < nu < 0.5 + 1e-12:
            raise SoftshapeError(f"poisson_ratio = {nu}: expected a value in (-1, 0.5]")
        E = _pos(youngs_modulus_pa, "youngs_modulus_pa", "Pa")
        rho = as_finite_float(density_kg_m3, "density_kg_m3", unit="kg/m^3", nonnegative=True)
        I = math.pi * r**4 / 4.0
        return cls(
            length_m=length_m,
            youngs_modulus_pa=E,
            shear_modulus_pa=E / (2 * (1 + nu)),
            second_moment_m4=(I, I),
            linear_density_kg_m=rho * math.pi * r * r,
            pressure_stiffening=pressure_stiffening,
        )


@dataclass(frozen=True, kw_only=True)
class RodChamber:
    """A pressure chamber acting on one section.

    Parameters
    ----------
    section : int
        Index (0-based) of the section it bends.
    angle_rad : float
        Angle ``beta`` of the chamber in the cross-section, from ``d1`` towards ``d2`` [rad].
    psi_m3 : float
        Pressure-to-moment gain ``Psi`` [m^3], >= 0: pressure ``P`` gives the material-frame
        moment ``Psi P (sin beta, -cos beta, 0)`` (the section bends away from the chamber).
    """

    section: int
    angle_rad: float
    psi_m3: float

    def __post_init__(self) -> None:
        if (
            isinstance(self.section, bool)
            or not isinstance(self.section, int | np.integer)
            or self.section < 0
        ):
            raise SoftshapeError(
                f"RodChamber.section = {self.section!r}: expected a 0-based section index (int)"
            )
        object.__setattr__(self, "section", int(self.section))
        object.__setattr__(
            self, "angle_rad", as_finite_float(self.angle_rad, "RodChamber.angle_rad", unit="rad")
        )
        object.__setattr__(
            self,
            "psi_m3",
            as_finite_float(self.psi_m3, "RodChamber.psi_m3", unit="m^3", nonnegative=True),
        )

    @property
    def moment_per_pa(self) -> np.ndarray:
        """Material-frame moment per unit pressure ``Psi (sin beta, -cos beta, 0)`` [m^3]."""
        return self.psi_m3 * np.array([math.sin(self.angle_rad), -math.cos(self.angle_rad), 0.0])


@dataclass(frozen=True, kw_only=True, eq=False)
class RodSpec:
    """A multi-section rod clamped at its base: the input of :func:`solve_statics`.

    Parameters
    ----------
    sections : sequence of RodSection
        Sections from base to tip (at least one).
    chambers : sequence of RodChamber
        Chambers; the pressure vector of a solve is ordered like this sequence.
    base_position_m : array_like, shape (3,)
        Clamp position ``p(0)`` [m] (world frame). Default origin.
    base_rotation : array_like, shape (3, 3)
        Clamp frame ``R(0) = [d1 d2 d3]`` (columns in world coordinates), a rotation matrix.
        Default identity (``d3 = +z``).
    """

    sections: tuple[RodSection, ...]
    chambers: tuple[RodChamber, ...] = ()
    base_position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        secs = (
            tuple(self.sections) if not isinstance(self.sections, RodSection) else (self.sections,)
        )
        if not secs or not all(isinstance(s, RodSection) for s in secs):
            raise SoftshapeError(
                f"RodSpec.sections = {self.sections!r}: expected a non-empty sequence of RodSection"
            )
        chs = (
            tuple(self.chambers) if not isinstance(self.chambers, RodChamber) else (self.chambers,)
        )
        for j, c in enumerate(chs):
            if not isinstance(c, RodChamber):
                raise SoftshapeError(f"RodSpec.chambers[{j}] = {c!r}: expected a RodChamber")
            if c.section >= len(secs):
                raise SoftshapeError(
                    f"RodSpec.chambers[{j}].section = {c.section}: the rod has only "
                    f"{len(secs)} section(s) (0-based index)"
                )
        set_(self, "sections", secs)
        set_(self, "chambers", chs)
        p0 = as_array(self.base_position_m, "RodSpec.base_position_m", shape=(3,), unit="m").copy()
        R0 = as_array(self.base_rotation, "RodSpec.base_rotation", shape=(3, 3)).copy()
        err = np.abs(R0.T @ R0 - np.eye(3)).max()
        if err > 1e-6 or np.linalg.det(R0) <= 0:
            raise SoftshapeError(
                f"RodSpec.base_rotation = {R0.tolist()}: expected a rotation matrix "
                f"(orthonormal columns d1 d2 d3, det +1; |R^T R - I| = {err:.2e})"
            )
        U, _, Vt = np.linalg.svd(R0)
        R0 = U @ Vt
        p0.flags.writeable = False
        R0.flags.writeable = False
        set_(self, "base_position_m", p0)
        set_(self, "base_rotation", R0)
        # cached arrays for the solver
        lens = np.array([s.length_m for s in secs])
        set_(self, "_sec_len", lens)
        set_(self, "_breaks", np.concatenate([[0.0], np.cumsum(lens)]))
        set_(self, "_sec_E", np.array([s.youngs_modulus_pa for s in secs]))
        set_(self, "_sec_G", np.array([s.shear_modulus_pa for s in secs]))
        set_(self, "_sec_I", np.array([s.second_moment_m4 for s in secs]))
        set_(self, "_sec_mu", np.array([s.linear_density_kg_m for s in secs]))
        set_(self, "_sec_stiff", np.array([float(s.pressure_stiffening) for s in secs]))
        set_(self, "_ch_sec", np.array([c.section for c in chs], dtype=np.int64))
        set_(self, "_ch_dir", np.array([c.moment_per_pa for c in chs]).reshape(-1, 3))
        set_(self, "_q0", _quat_from_rot(R0))
        I2 = self._sec_I
        nsec = len(secs)
        set_(self, "_sec_I3", np.stack([I2[:, 0], I2[:, 1], np.zeros(nsec)], axis=-1))
        set_(
            self,
            "_sec_GJ3",
            np.stack(
                [np.zeros(nsec), np.zeros(nsec), self._sec_G * (I2[:, 0] + I2[:, 1])], axis=-1
            ),
        )
        set_(self, "_sec_S", self._sec_I3 * self._sec_stiff[:, None])
        inc = np.zeros((nsec, len(chs)))
        for j, c in enumerate(chs):
            inc[c.section, j] = 1.0
        set_(self, "_incidence", inc)

    # -- derived ------------------------------------------------------------------------------
    @property
    def n_sections(self) -> int:
        """Number of sections."""
        return len(self.sections)

    @property
    def n_chambers(self) -> int:
        """Number of chambers (length of the pressure vector)."""
        return len(self.chambers)

    @property
    def length_m(self) -> float:
        """Total length ``L`` [m]."""
        return float(self._breaks[-1])

    @property
    def section_breaks_m(self) -> np.ndarray:
        """Arc lengths of the section ends ``[0, L1, L1 + L2, ..., L]`` [m]."""
        return self._breaks.copy()

    def check_pressures(self, pressures_pa: object) -> np.ndarray:
        """Validate a pressure vector ``(n_chambers,)`` [Pa] and return it as float64."""
        P = (
            np.asarray(pressures_pa, dtype=float)
            if not isinstance(pressures_pa, np.ndarray)
            else pressures_pa.astype(float, copy=False)
        )
        if P.ndim == 0 or P.shape != (self.n_chambers,):
            P = as_array(pressures_pa, "pressures_pa", unit="Pa").reshape(-1)
            if P.shape != (self.n_chambers,):
                raise SoftshapeError(
                    f"pressures_pa has shape {np.shape(pressures_pa)}: expected "
                    f"({self.n_chambers},), one gauge pressure [Pa] per chamber"
                )
        if not np.all(np.isfinite(P)):
            raise SoftshapeError(f"pressures_pa [Pa] = {P.tolist()}: contains non-finite values")
        return P

    def section_stiffness(self, pressures_pa: object) -> tuple[np.ndarray, np.ndarray]:
        """Diagonal stiffness ``K_k`` [N m^2] and intrinsic curvature ``u*_k`` [1/m].

        Returns
        -------
        K : ndarray, shape (n_sections, 3)
        ustar : ndarray, shape (n_sections, 3)
        """
        P = self.check_pressures(pressures_pa)
        K, ustar, _, _ = _section_params(self, P)
        return 1.0 / K, ustar


def _section_params(spec: RodSpec, P: np.ndarray):
    """Inverse stiffness, intrinsic curvature and explicit pressure-sensitivity terms."""
    inc = spec._incidence  # (nsec, nc)
    Pk = inc @ P
    Msum = inc @ (spec._ch_dir * P[:, None])
    Eeff = spec._sec_E + Pk * spec._sec_stiff
    if not np.all(Eeff > 0):
        k = int(np.argmax(~(Eeff > 0)))
        raise SoftshapeError(
            f"pressures_pa: section {k} has E + P = {Eeff[k]:.6g} Pa <= 0 "
            "(pressure stiffening with a vacuum larger than Young's modulus)"
        )
    kinv = 1.0 / (Eeff[:, None] * spec._sec_I3 + spec._sec_GJ3)
    ustar = kinv * Msum
    cs = spec._ch_sec
    ch_a = kinv[cs] * spec._ch_dir
    ch_b = kinv[cs] * spec._sec_S[cs]
    return kinv, ustar, ch_a, ch_b


# ----------------------------------------------------------------------------------------------
# the loaded problem on its grid
# ----------------------------------------------------------------------------------------------
def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@dataclass
class _LoadSetup:
    """Everything of a (spec, loads) pair that does not depend on the pressures."""

    iv_a: np.ndarray  # (nI,) interval starts [m]
    iv_b: np.ndarray  # (nI,) interval ends [m]
    iv_len: np.ndarray
    iv_sec: np.ndarray  # (nI,) section of each interval
    iv_nb: np.ndarray  # (nI, 3) n(b^-) [N]
    iv_f: np.ndarray  # (nI, 3) mu g [N/m]
    iv_jump: np.ndarray  # (nI, 3) concentrated moment at b (interior) [N m]
    m_tip: np.ndarray  # (3,) tip moment incl. point moments at L
    m_bound: np.ndarray  # (nI,) bound of |m| on each interval [N m]
    pt_iv: np.ndarray  # (k,) interval whose start holds point force k (nI for the tip)
    pt_force: np.ndarray  # (k, 3) point forces incl. the tip force
    pt_s: np.ndarray  # (k,) their arc lengths [m]
    moment_sum: np.ndarray  # (3,) all concentrated moments incl. the tip moment
    has_weight: bool
    n_bound0: float  # bound of |n| at the base [N]


def _load_setup(spec: RodSpec, loads: Loads) -> _LoadSetup:
    cache = loads._cache
    hit = cache.get("rod_setup")
    if hit is not None and hit[0] is spec:
        return hit[1]
    L = spec.length_m
    eps = 1e-12 * L
    g = loads.gravity
    F_tip = loads.tip_force.copy()
    M_tip = loads.tip_moment.copy()
    moment_sum = M_tip.copy()
    pts: dict[float, list[np.ndarray]] = {}
    for i, pl in enumerate(loads.point_loads):
        if pl.s_m > L + eps:
            raise SoftshapeError(
                f"loads.point_loads[{i}].s_m = {pl.s_m:.6g} m: beyond the rod's length "
                f"L = {L:.6g} m"
            )
        if pl.s_m <= eps:
            continue  # acts on the clamp
        moment_sum = moment_sum + pl.moment
        if pl.s_m >= L - eps:
            F_tip = F_tip + pl.force
            M_tip = M_tip + pl.moment
            continue
        s = float(pl.s_m)
        for bk in spec._breaks[1:-1]:
            if abs(bk - s) <= eps:
                s = float(bk)
        for s_old in pts:
            if abs(s_old - s) <= eps:
                s = s_old
        acc = pts.setdefault(s, [np.zeros(3), np.zeros(3)])
        acc[0] = acc[0] + pl.force
        acc[1] = acc[1] + pl.moment
    if pts:
        bps = np.unique(np.concatenate([spec._breaks, np.fromiter(pts.keys(), dtype=float)]))
    else:
        bps = spec._breaks
    n_iv = len(bps) - 1
    iv_a = bps[:-1].copy()
    iv_b = bps[1:].copy()
    lens = iv_b - iv_a
    mid = 0.5 * (iv_a + iv_b)
    iv_sec = np.clip(
        np.searchsorted(spec._breaks, mid, side="right") - 1, 0, spec.n_sections - 1
    ).astype(np.int64)
    mu = spec._sec_mu[iv_sec]
    iv_f = mu[:, None] * g[None, :]
    iv_nb = np.empty((n_iv, 3))
    iv_jump = np.zeros((n_iv, 3))
    m_bound = np.empty(n_iv)
    gn = float(np.linalg.norm(g))
    n_here = F_tip.copy()
    nbound = float(np.linalg.norm(F_tip))
    mbound = float(np.linalg.norm(M_tip))
    pt_iv = [n_iv]
    pt_force = [F_tip]
    for i in range(n_iv - 1, -1, -1):
        iv_nb[i] = n_here
        h = float(lens[i])
        n_a = nbound + gn * float(mu[i]) * h
        mbound += 0.5 * (nbound + n_a) * h
        m_bound[i] = mbound
        n_here = n_here + iv_f[i] * h
        nbound = n_a
        a = float(iv_a[i])
        if i > 0 and a in pts:
            F, M = pts[a]
            n_here = n_here + F
            nbound += float(np.linalg.norm(F))
            mbound += float(np.linalg.norm(M))
            iv_jump[i - 1] = M
            pt_iv.append(i)
            pt_force.append(F)
    setup = _LoadSetup(
        iv_a=iv_a,
        iv_b=iv_b,
        iv_len=lens,
        iv_sec=iv_sec,
        iv_nb=iv_nb,
        iv_f=iv_f,
        iv_jump=iv_jump,
        m_tip=M_tip,
        m_bound=m_bound,
        pt_iv=np.array(pt_iv, dtype=np.int64),
        pt_force=np.array(pt_force).reshape(-1, 3),
        pt_s=np.array([L if k == n_iv else float(iv_a[k]) for k in pt_iv]),
        moment_sum=moment_sum,
        has_weight=bool(gn > 0 and np.any(mu > 0)),
        n_bound0=float(nbound),
    )
    cache["rod_setup"] = (spec, setup)
    return setup


@dataclass
class _Grid:
    ls: _LoadSetup
    iv_steps: np.ndarray
    iv_first: np.ndarray  # (nI + 1,) node index of each interval start; last = N - 1 (tip)
    node_iv: np.ndarray
    n_nodes: int


def _build_grid(
    spec: RodSpec,
    ls: _LoadSetup,
    ustar: np.ndarray,
    kinv: np.ndarray,
    tol_m: float,
    steps: int | None,
) -> _Grid:
    L = spec.length_m
    sec = ls.iv_sec
    if steps is None:
        us = ustar[sec]
        ub = np.sqrt((us * us).sum(axis=-1)) + ls.m_bound * kinv[sec].max(axis=-1)
        ub += _LOAD_SCALE_CURV / L  # the loads vary on the scale of L
        h_theta = min(_STEP_ANGLE_MAX, _STEP_COEF * (tol_m / L) ** 0.25)
        iv_steps = np.maximum(_MIN_STEPS, np.ceil(ls.iv_len * ub / h_theta)).astype(np.int64)
    else:
        frac = ls.iv_len / spec._sec_len[sec]
        iv_steps = np.maximum(1, np.round(frac * steps)).astype(np.int64)
    total = int(iv_steps.sum())
    if total > _MAX_STEPS_TOTAL:
        raise SoftshapeError(
            f"tol_m = {tol_m:.3g} m asks for {total} integration steps "
            f"(more than {_MAX_STEPS_TOTAL}); use a looser tolerance or give steps"
        )
    first = np.zeros(len(iv_steps) + 1, dtype=np.int64)
    np.cumsum(iv_steps + 1, out=first[1:])
    n_nodes = int(first[-1])
    first[-1] = n_nodes - 1
    node_iv = np.repeat(np.arange(len(iv_steps), dtype=np.int64), iv_steps + 1)
    return _Grid(ls=ls, iv_steps=iv_steps, iv_first=first, node_iv=node_iv, n_nodes=n_nodes)


# ----------------------------------------------------------------------------------------------
# result
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RodSolution(StationCurveMixin):
    """Result of :func:`solve_statics` (scipy-style).

    Attributes
    ----------
    s_m : ndarray, shape (N,)
        Arc lengths of the stations [m], non-decreasing from 0 to ``L``; at a section boundary
        or a point load the station appears twice (proximal then distal limit).
    p : ndarray, shape (N, 3)
        Centreline positions [m] (world frame).
    R : ndarray, shape (N, 3, 3)
        Material frames ``[d1 d2 d3]`` (columns, world frame).
    n : ndarray, shape (N, 3)
        Internal force [N] (world frame).
    m : ndarray, shape (N, 3)
        Internal moment [N m] (world frame).
    u : ndarray, shape (N, 3)
        Curvature/twist in the material frame [1/m].
    success : bool
        Whether the tip boundary condition was met to the tolerance.
    status : int
        0 converged to a stable equilibrium; 1 iteration limit; 2 Newton/continuation stalled;
        3 non-finite values or singular Jacobian; 4 only an unstable equilibrium was found.
    message : str
        Human-readable outcome.
    residual : float
        Norm of the shooting residual: the tip condition ``|m(L) - M_tip|`` [N m] (with
        multiple shooting also the frame [rad] and moment [N m] matching at segment starts).
    nit : int
        Newton iterations (all continuation stages included).
    nfev : int
        Number of shooting integrations.
    pressures_pa : ndarray, shape (n_chambers,)
        The pressures of the solve [Pa].
    loads : Loads
        The (resolved) loads of the solve.
    spec : RodSpec
        The rod.
    jacobians : StationJacobians or None
        Pressure derivatives (``jacobian=True``).
    error_estimate_m : float
        Predicted position change of the next Newton correction (solver error estimate) [m].
    segments : int
        Number of shooting segments used (1: simple shooting).
    """

    s_m: np.ndarray
    p: np.ndarray
    R: np.ndarray
    n: np.ndarray
    m: np.ndarray
    u: np.ndarray
    success: bool
    status: int
    message: str
    residual: float
    nit: int
    nfev: int
    pressures_pa: np.ndarray
    loads: Loads = field(repr=False)
    spec: RodSpec = field(repr=False)
    jacobians: StationJacobians | None = field(default=None, repr=False)
    error_estimate_m: float = 0.0
    segments: int = 1
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def base_moment(self) -> np.ndarray:
        """Reaction moment ``m(0)`` at the clamp [N m] (world frame)."""
        return self.m[0].copy()


# ----------------------------------------------------------------------------------------------
# solver
# ----------------------------------------------------------------------------------------------
_BACKENDS: dict[str, Any] = {}


def _kernels(backend: str):
    if backend not in ("numba", "numpy"):
        raise SoftshapeError(f"backend = {backend!r}: expected 'numba' or 'numpy'")
    if backend not in _BACKENDS:
        from . import _rod_kernels as k

        sfx = "nb" if backend == "numba" else "np"
        _BACKENDS[backend] = tuple(
            getattr(k, f"{name}_{sfx}")
            for name in (
                "shoot_eval",
                "integrate",
                "postprocess",
                "unstable_node",
                "station_jacobians",
            )
        )
    return _BACKENDS[backend]


def _qexp(theta: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``theta`` [rad]."""
    a = math.sqrt(float(theta @ theta))
    if a < 1e-12:
        q = np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
        return q / np.linalg.norm(q)
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * theta[0], s * theta[1], s * theta[2]])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


class _Shooter:
    """(Multiple) shooting evaluations for one rod, pressure set and load set.

    The unknowns are the frames ``seg_q`` (K, 4) and moments ``seg_m`` (K, 3) at the segment
    starts (``seg_q[0]`` is the clamp frame, fixed). Buffers hold the last evaluation.
    """

    def __init__(self, spec, grid, kinv, ustar, ch_a, ch_b, n_pcols, seg_node, backend):
        self.spec = spec
        self.grid = grid
        self.ls = grid.ls
        self.kinv = kinv
        self.ustar = ustar
        self.ch_a = ch_a
        self.ch_b = ch_b
        self.seg_node = seg_node
        self.K = K = len(seg_node)
        self.nloc = 3 if K == 1 else 6
        self.ncol = self.nloc + n_pcols
        self.nz = 3 + 6 * (K - 1)
        (self.eval, self.integrate, self.post, self._unstable, self.station_jac) = _kernels(backend)
        N = grid.n_nodes
        self.node_s = np.empty(N)
        self.node_y = np.empty((N, 10))
        self.node_dy = np.empty((N, 10, self.ncol))
        self.end_y = np.empty((K, 10))
        self.end_dy = np.empty((K, 10, self.ncol))
        self.F = np.empty(self.nz)
        self.Jz = np.empty((self.nz, self.nz))
        self.Jp = np.empty((self.nz, n_pcols))
        self.step = np.zeros(self.nz)
        self.nfev = 0
        self.lam = None
        self.set_lambda(1.0)
        self.L = spec.length_m
        self.p0 = np.ascontiguousarray(spec.base_position_m, dtype=float)
        self.q0 = np.ascontiguousarray(spec._q0, dtype=float)

    def set_lambda(self, lam: float) -> None:
        if lam == self.lam:
            return
        ls = self.ls
        self.lam = lam
        if lam == 1.0:
            self.nb, self.f, self.jump, self.mtip = ls.iv_nb, ls.iv_f, ls.iv_jump, ls.m_tip
        else:
            self.nb = ls.iv_nb * lam
            self.f = ls.iv_f * lam
            self.jump = ls.iv_jump * lam
            self.mtip = ls.m_tip * lam

    def __call__(self, seg_q: np.ndarray, seg_m: np.ndarray):
        self.nfev += 1
        ls = self.ls
        out = self.eval(
            self.p0,
            self.seg_node,
            seg_q,
            seg_m,
            self.nloc,
            self.ncol,
            ls.iv_a,
            ls.iv_b,
            self.grid.iv_steps,
            ls.iv_sec,
            self.nb,
            self.f,
            self.jump,
            self.ustar,
            self.kinv,
            self.spec._ch_sec,
            self.ch_a,
            self.ch_b,
            self.mtip,
            self.L,
            self.node_s,
            self.node_y,
            self.node_dy,
            self.end_y,
            self.end_dy,
            self.F,
            self.Jz,
            self.Jp,
            self.step,
        )
        return out, self.step.copy()

    def update(self, seg_q: np.ndarray, seg_m: np.ndarray, dz: np.ndarray):
        q = seg_q.copy()
        m = seg_m.copy()
        m[0] += dz[0:3]
        for k in range(1, self.K):
            o = 3 + 6 * (k - 1)
            q[k] = _qmul(_qexp(dz[o : o + 3]), q[k])
            m[k] += dz[o + 3 : o + 6]
        return q, m

    def unstable_at(self) -> float | None:
        """Arc length of the first focal point of the last evaluation, or None if stable."""
        k = self._unstable(self.node_dy, self.seg_node, self.nloc, self.end_y, self.end_dy)
        return None if k < 0 else float(self.node_s[k])

    def unloaded(self) -> tuple[np.ndarray, np.ndarray]:
        """Node arc lengths, positions and quaternions of the unloaded rod (``m = 0``)."""
        ls = self.ls
        N = self.grid.n_nodes
        node_s = np.empty(N)
        node_y = np.empty((N, 10))
        one = np.zeros(1, dtype=np.int64)
        z = np.zeros((ls.iv_a.shape[0], 3))
        self.integrate(
            self.p0,
            one,
            self.q0[None, :],
            np.zeros((1, 3)),
            3,
            0,
            ls.iv_a,
            ls.iv_b,
            self.grid.iv_steps,
            ls.iv_sec,
            z,
            z,
            z,
            self.ustar,
            self.kinv,
            self.spec._ch_sec,
            self.ch_a,
            self.ch_b,
            node_s,
            node_y,
            np.empty((N, 10, 0)),
            np.empty((1, 10)),
            np.empty((1, 10, 0)),
        )
        return node_s, node_y[:, 0:3], node_y[:, 3:7]


def _newton(shoot: _Shooter, seg_q, seg_m, tol: float, max_iter: int, rfloor: float):
    """Damped Newton (natural-level test, rotation trust region).

    Returns ``(status, seg_q, seg_m, out, nit)`` with status 0 converged, 1 iteration limit,
    2 stalled, 3 non-finite/singular; the shooter's buffers hold the returned iterate.
    """
    out, step = shoot(seg_q, seg_m)
    nit = 0
    while True:
        if out[2] == 0.0:
            return 3, seg_q, seg_m, out, nit
        if out[1] <= tol or out[0] <= rfloor:
            return 0, seg_q, seg_m, out, nit
        if nit >= max_iter:
            return 1, seg_q, seg_m, out, nit
        # trust region: one step may turn a frame by at most _MAX_STEP_ROT (keeps Newton on the
        # branch it starts on instead of jumping to a looped one)
        alpha = min(1.0, _MAX_STEP_ROT / out[3]) if out[3] > 0 else 1.0
        accepted = False
        for _ in range(8):
            q_try, m_try = shoot.update(seg_q, seg_m, alpha * step)
            o2, s2 = shoot(q_try, m_try)
            # natural monotonicity test: the next Newton correction must shrink
            if o2[2] != 0.0 and o2[1] <= (1.0 - 0.25 * alpha) * out[1]:
                accepted = True
                break
            alpha *= 0.5
        nit += 1
        if not accepted:
            out, step = shoot(seg_q, seg_m)  # restore the buffers of the last iterate
            return 2, seg_q, seg_m, out, nit
        seg_q, seg_m, out, step = q_try, m_try, o2, s2


def _segment_nodes(grid: _Grid, spec: RodSpec, K: int) -> np.ndarray:
    """Node indices of the segment starts: node 0, then nodes inside intervals near j L / K."""
    if K <= 1:
        return np.zeros(1, dtype=np.int64)
    ls = grid.ls
    steps = grid.iv_steps
    first = grid.iv_first[:-1]
    frac = np.concatenate([np.arange(1, n) / n for n in steps]) if steps.size else np.zeros(0)
    idx = np.concatenate([f + np.arange(1, n) for f, n in zip(first, steps, strict=True)])
    iv = np.repeat(np.arange(len(steps)), steps - 1)
    s = ls.iv_a[iv] + frac * ls.iv_len[iv]
    chosen = [0]
    L = spec.length_m
    for j in range(1, K):
        ok = idx > chosen[-1] + 1
        if not np.any(ok):
            break
        cand = np.flatnonzero(ok)
        c = cand[np.argmin(np.abs(s[cand] - j * L / K))]
        if idx[c] >= grid.n_nodes - 2:
            break
        chosen.append(int(idx[c]))
    return np.array(chosen, dtype=np.int64)


def _distal_moments(
    ls: _LoadSetup,
    spec: RodSpec,
    gravity: np.ndarray,
    s_nodes: np.ndarray,
    p_nodes: np.ndarray,
    p_points: np.ndarray,
    idx: np.ndarray,
) -> np.ndarray:
    """Moments ``m(s_j)`` at nodes ``idx`` from the balance of the distal loads on a shape.

    ``m(s) = M_tip + sum_{s_i > s} M_i + sum_{s_i > s} (p_i - p(s)) x F_i
    + int_s^L (p - p(s)) x mu g``; ``p_points`` are the positions of ``ls.pt_force``
    (weight integrated with the trapezoid rule on the nodes). Returns ``(len(idx), 3)``.
    """
    if len(idx) == 1 and idx[0] == 0:  # the base moment: every load counts
        p0 = p_nodes[0]
        r = p_points - p0
        F = ls.pt_force
        M = ls.moment_sum + np.stack(
            [
                r[:, 1] * F[:, 2] - r[:, 2] * F[:, 1],
                r[:, 2] * F[:, 0] - r[:, 0] * F[:, 2],
                r[:, 0] * F[:, 1] - r[:, 1] * F[:, 0],
            ],
            axis=-1,
        ).sum(axis=0)
        if ls.has_weight:
            ds = s_nodes[1:] - s_nodes[:-1]
            sec = (
                np.searchsorted(spec._breaks, 0.5 * (s_nodes[1:] + s_nodes[:-1]), side="right") - 1
            )
            np.clip(sec, 0, spec.n_sections - 1, out=sec)
            w = spec._sec_mu[sec] * ds
            rc = w @ (0.5 * (p_nodes[1:] + p_nodes[:-1])) - w.sum() * p0
            M = M + _cross3(rc, gravity)
        return M[None, :]
    out = np.empty((len(idx), 3))
    has_w = ls.has_weight
    if has_w:
        ds = s_nodes[1:] - s_nodes[:-1]
        mid = 0.5 * (s_nodes[1:] + s_nodes[:-1])
        sec = np.searchsorted(spec._breaks, mid, side="right") - 1
        np.clip(sec, 0, spec.n_sections - 1, out=sec)
        w = spec._sec_mu[sec] * ds
        wp = w[:, None] * (0.5 * (p_nodes[1:] + p_nodes[:-1]))
        # suffix sums over node intervals
        W = np.concatenate([np.cumsum(w[::-1])[::-1], [0.0]])
        WP = np.concatenate([np.cumsum(wp[::-1], axis=0)[::-1], np.zeros((1, 3))])
    for r, j in enumerate(idx):
        sj = s_nodes[j]
        pj = p_nodes[j]
        sel = ls.pt_s > sj + 1e-15 * spec.length_m
        rr = p_points[sel] - pj
        F = ls.pt_force[sel]
        M = ls.m_tip + ls.iv_jump[ls.iv_b > sj].sum(axis=0) if j > 0 else ls.moment_sum.copy()
        M = M + np.stack(
            [
                rr[:, 1] * F[:, 2] - rr[:, 2] * F[:, 1],
                rr[:, 2] * F[:, 0] - rr[:, 0] * F[:, 2],
                rr[:, 0] * F[:, 1] - rr[:, 1] * F[:, 0],
            ],
            axis=-1,
        ).sum(axis=0)
        if has_w:
            M = M + _cross3(WP[j] - W[j] * pj, gravity)
        out[r] = M
    return out


def _n_segments(spec: RodSpec, ls: _LoadSetup, kinv: np.ndarray) -> int:
    """Segments for multiple shooting: perturbations grow like ``exp(k s)``, ``k^2 = |n|/EI``."""
    bend = 1.0 / kinv[:, 0:2].max()
    kL = spec.length_m * math.sqrt(ls.n_bound0 / bend)
    if kL <= _KL_SINGLE:
        return 1
    return math.ceil(kL / _KL_SEGMENT)


def solve_statics(
    spec: RodSpec,
    pressures_pa: object,
    loads: Loads,
    *,
    tol_m: float = 1e-7,
    initial: RodSolution | None = None,
    max_iter: int = 100,
    jacobian: bool = False,
    steps: int | None = None,
    segments: int | None = None,
    backend: str = "numba",
) -> RodSolution:
    """Static equilibrium of a pressurised, loaded, clamped Kirchhoff rod.

    Parameters
    ----------
    spec : RodSpec
        The rod (sections, chambers, clamp pose).
    pressures_pa : array_like, shape (n_chambers,)
        Chamber gauge pressures [Pa] (``[]`` for a rod without chambers).
    loads : Loads
        External dead loads with an explicit gravity (use ``loads.resolved(g)``).
    tol_m : float, optional
        Target accuracy of the station positions [m]: Newton stops when its next correction
        would move the rod by less than this, and (unless ``steps`` is given) the integration
        steps are chosen for a discretisation error below it. Default 1e-7 m.
    initial : RodSolution, optional
        A previous solution to warm-start from (other pressures or loads; a solution of
        another rod is used as a rough guess only).
    max_iter : int, optional
        Budget of Newton iterations, continuation stages included. Default 100.
    jacobian : bool, optional
        Also compute the derivatives with respect to the pressures (``tip_jacobian``,
        ``shape_jacobian``). Default False.
    steps : int, optional
        Fixed number of RK4 steps per section instead of the automatic rule.
    segments : int, optional
        Number of multiple-shooting segments; default automatic (one unless large tension
        loads make simple shooting ill-conditioned).
    backend : {"numba", "numpy"}
        Compiled kernels (default) or the pure-numpy reference implementation.

    Returns
    -------
    RodSolution
        With ``success=False`` and a message when no stable equilibrium was found (the fields
        then hold the last iterate).

    Examples
    --------
    >>> import numpy as np
    >>> from softshape.mechanics import Loads, RodChamber, RodSection, RodSpec, solve_statics
    >>> sec = RodSection(length_m=0.087, youngs_modulus_pa=4e5, shear_modulus_pa=4e5 / 2.9,
    ...                  second_moment_m4=1.6e-8, linear_density_kg_m=0.23)
    >>> spec = RodSpec(sections=[sec], chambers=[RodChamber(section=0, angle_rad=np.pi / 2,
    ...                psi_m3=4.8e-6)])
    >>> sol = solve_statics(spec, [30e3], Loads(gravity=(0, 0, 0)))
    >>> bool(sol.success)
    True
    """
    if not isinstance(spec, RodSpec):
        raise SoftshapeError(f"spec = {spec!r}: expected a RodSpec")
    if not isinstance(loads, Loads):
        raise SoftshapeError(f"loads = {loads!r}: expected a softshape.Loads")
    if loads.gravity is None:
        raise SoftshapeError(
            "loads.gravity is None ('the robot's default'): the rod solver needs an explicit "
            "gravity [m/s^2]; call loads.resolved(default_gravity) first, or pass "
            "gravity=(0, 0, 0) for none"
        )
    tol = as_finite_float(tol_m, "tol_m", unit="m", positive=True)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise SoftshapeError(f"max_iter = {max_iter!r}: expected a non-negative integer")
    for name, v in (("steps", steps), ("segments", segments)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1):
            raise SoftshapeError(f"{name} = {v!r}: expected a positive integer or None")
    if initial is not None and not isinstance(initial, RodSolution):
        raise SoftshapeError(f"initial = {type(initial).__name__}: expected a RodSolution")
    P = spec.check_pressures(pressures_pa)
    kinv, ustar, ch_a, ch_b = _section_params(spec, P)
    ls = _load_setup(spec, loads)
    grid = _build_grid(spec, ls, ustar, kinv, tol, steps)
    nc = spec.n_chambers
    K = segments if segments is not None else _n_segments(spec, ls, kinv)
    seg_node = _segment_nodes(grid, spec, int(K))
    K = len(seg_node)
    shoot = _Shooter(spec, grid, kinv, ustar, ch_a, ch_b, nc if jacobian else 0, seg_node, backend)
    L = spec.length_m
    # moment scale for a round-off floor on the residual
    mscale = float(
        np.abs(ls.moment_sum).sum()
        + np.abs(ls.pt_force).sum() * L
        + np.abs(loads.gravity).sum() * float(spec._sec_mu @ spec._sec_len) * L
        + np.abs(ustar / kinv).sum()
    )
    rfloor = 1e-13 * max(mscale, 1e-300)

    # ---- initial guess: moment balance of the distal loads on a nearby shape
    s_un = p_un = q_un = None
    if initial is not None:
        # a previous solution is only a guess: another rod (e.g. a calibration step with other
        # parameters) is fine, its arc lengths are scaled to this rod
        same_rod = abs(initial.length_m - L) <= 1e-9 * L and len(initial.pressures_pa) == nc
        if K == 1:
            seg_q = shoot.q0[None, :].copy()
            seg_m = initial.m[0:1].copy()
        else:
            s_k = _grid_node_s(grid)[seg_node] * (initial.length_m / L)
            seg_q = _quat_from_rot(initial.frames(s_k))
            seg_q[0] = shoot.q0
            seg_m = initial.internal_moment(s_k)
            seg_m[0] = initial.m[0]
        if same_rod and initial.loads != loads:
            ls_old = _load_setup(spec, initial.loads)
            idx = (
                np.searchsorted(initial.s_m, _grid_node_s(grid)[seg_node])
                if K > 1
                else np.zeros(1, dtype=np.int64)
            )
            idx = np.minimum(idx, len(initial.s_m) - 1)
            seg_m = seg_m + (
                _distal_moments(
                    ls, spec, loads.gravity, initial.s_m, initial.p, initial.at(ls.pt_s), idx
                )
                - _distal_moments(
                    ls_old,
                    spec,
                    initial.loads.gravity,
                    initial.s_m,
                    initial.p,
                    initial.at(ls_old.pt_s),
                    idx,
                )
            )
        jb = initial.jacobians
        if (
            same_rod
            and K == 1
            and jb is not None
            and jb.base_moment is not None
            and jb.base_moment.shape[1] == nc
        ):
            seg_m[0] += jb.base_moment @ (P - initial.pressures_pa)
    else:
        s_un, p_un, q_un = shoot.unloaded()
        seg_q = q_un[seg_node].copy()
        seg_m = _distal_moments(
            ls, spec, loads.gravity, s_un, p_un, p_un[grid.iv_first[ls.pt_iv]], seg_node
        )
    m_guess = seg_m.copy()

    # ---- Newton, then load continuation
    budget = int(max_iter)
    status, seg_q, seg_m, out, nit = _newton(shoot, seg_q, seg_m, tol, min(budget, 25), rfloor)
    total_it = nit
    message = ""
    focal = shoot.unstable_at() if status == 0 else None
    if focal is not None:
        status = 4  # an equilibrium, but an unstable one
    if status != 0 and total_it < budget:
        # load continuation from the unloaded state (m = 0 exactly at lambda = 0), keeping to
        # the stable branch
        if q_un is None:
            s_un, p_un, q_un = shoot.unloaded()
            m_guess = _distal_moments(
                ls, spec, loads.gravity, s_un, p_un, p_un[grid.iv_first[ls.pt_iv]], seg_node
            )
        q_ok, m_ok, lam_ok = q_un[seg_node].copy(), np.zeros((K, 3)), 0.0
        prev = None
        dlam = 0.25
        reached = False
        fail_kind = ""
        while total_it < budget:
            lam = min(1.0, lam_ok + dlam)
            if prev is None:
                gq, gm = q_ok, m_guess * lam
            else:
                lam_p, q_p, m_p = prev
                t = (lam - lam_ok) / (lam_ok - lam_p)
                sgn = np.where(np.sum(q_p * q_ok, axis=1) < 0, -1.0, 1.0)[:, None]
                gq = q_ok + t * (q_ok - sgn * q_p)
                gq /= np.linalg.norm(gq, axis=1, keepdims=True)
                gm = m_ok + t * (m_ok - m_p)
            gq[0] = shoot.q0
            shoot.set_lambda(lam)
            st, q_new, m_new, out, it = _newton(
                shoot, gq, gm, tol, min(12, budget - total_it), rfloor * max(lam, 1e-3)
            )
            total_it += it
            if st == 0 and shoot.unstable_at() is None:
                prev = (lam_ok, q_ok, m_ok)
                lam_ok, q_ok, m_ok = lam, q_new, m_new
                if lam_ok >= 1.0:
                    reached = True
                    seg_q, seg_m = q_new, m_new
                    break
                if it <= 4:
                    dlam = min(2.0 * dlam, 1.0)
            else:
                fail_kind = "unstable" if st == 0 else "newton"
                dlam *= 0.5
                if dlam < 1e-4:
                    break
        if reached:
            status = 0
            message = f"converged with load continuation ({total_it} Newton iterations)"
        else:
            shoot.set_lambda(1.0)
            out, _ = shoot(seg_q, seg_m)
            stop = (
                f"load continuation stopped at load factor {lam_ok:.4g} after {total_it} "
                "Newton iterations"
            )
            if fail_kind == "unstable" and total_it < budget:
                stop += " (the stable branch ends there: buckling or a limit point)"
            if status == 4:
                message = (
                    f"only an unstable equilibrium was found (focal point at s = "
                    f"{focal:.4g} m); {stop}"
                )
            else:
                status = 1 if total_it >= budget else 2
                message = stop
    if status == 0 and not message:
        message = f"converged in {total_it} Newton iterations"
    elif status == 1 and not message:
        message = f"iteration limit max_iter = {max_iter} reached"
    elif status == 2 and not message:
        message = "Newton's method stalled (no decrease of its corrections)"
    elif status == 3:
        message = "non-finite values or singular shooting Jacobian"
    elif status == 4 and not message:
        message = f"only an unstable equilibrium was found (focal point at s = {focal:.4g} m)"
    if status != 0:
        message = (
            "not converged: "
            + message
            + f"; residual {out[0]:.3g}, predicted error {out[1]:.3g} m "
            "(fields hold the last iterate, not a stable equilibrium)"
        )
    success = status == 0

    # ---- stations
    N = grid.n_nodes
    Rn = np.empty((N, 3, 3))
    nn = np.empty((N, 3))
    un = np.empty((N, 3))
    shoot.post(
        shoot.node_s,
        shoot.node_y,
        grid.node_iv,
        ls.iv_b,
        shoot.nb,
        shoot.f,
        ls.iv_sec,
        ustar,
        kinv,
        Rn,
        nn,
        un,
    )
    jac = None
    if jacobian and success and nc:
        jac = _jacobians(shoot, grid, Rn, un, kinv, ch_a, ch_b, spec, nc)
    elif jacobian and success:
        N0 = np.zeros((N, 3, 0))
        jac = StationJacobians(
            tip=np.zeros((6, 0)),
            position=N0,
            tangent=N0,
            tangent_rate=N0,
            rotation=N0,
            base_moment=np.zeros((3, 0)),
        )
    return RodSolution(
        s_m=shoot.node_s.copy(),
        p=shoot.node_y[:, 0:3].copy(),
        R=Rn,
        n=nn,
        m=shoot.node_y[:, 7:10].copy(),
        u=un,
        success=success,
        status=status,
        message=message,
        residual=float(out[0]),
        nit=int(total_it),
        nfev=int(shoot.nfev),
        pressures_pa=P.copy(),
        loads=loads,
        spec=spec,
        jacobians=jac,
        error_estimate_m=float(out[1]),
        segments=K,
        _cache={"quat": shoot.node_y[:, 3:7].copy()},  # continuous along the rod
    )


def _grid_node_s(grid: _Grid) -> np.ndarray:
    """Arc lengths of the grid nodes [m]."""
    ls = grid.ls
    parts = [ls.iv_a[i] + ls.iv_len[i] * np.arange(n + 1) / n for i, n in enumerate(grid.iv_steps)]
    return np.concatenate(parts)


def _jacobians(
    shoot: _Shooter, grid: _Grid, Rn, un, kinv, ch_a, ch_b, spec, nc
) -> StationJacobians:
    """Total pressure derivatives by the implicit function theorem on the shooting residual."""
    K, nloc = shoot.K, shoot.nloc
    dz = -np.linalg.solve(shoot.Jz, shoot.Jp)  # (nz, nc)
    D = np.zeros((K, nloc, nc))  # per segment: derivatives of its local unknowns
    D[0, nloc - 3 :] = dz[0:3]
    for k in range(1, K):
        D[k] = dz[3 + 6 * (k - 1) : 3 + 6 * k]
    N = grid.n_nodes
    dpos, dtan, dpp, rot = (np.empty((N, 3, nc)) for _ in range(4))
    node_sec = grid.ls.iv_sec[grid.node_iv]
    shoot.station_jac(
        shoot.node_y,
        shoot.node_dy,
        shoot.seg_node,
        nloc,
        D,
        shoot.end_dy,
        Rn,
        un,
        node_sec,
        kinv,
        spec._ch_sec,
        ch_a,
        ch_b,
        dpos,
        dtan,
        dpp,
        rot,
    )
    tip = np.concatenate([dpos[-1], rot[-1]], axis=0)
    return StationJacobians(
        tip=tip,
        position=dpos,
        tangent=dtan,
        tangent_rate=dpp,
        rotation=rot,
        base_moment=dz[0:3] if K == 1 else None,
    )
