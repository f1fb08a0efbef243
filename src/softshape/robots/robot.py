"""Robots as data: the immutable :class:`RobotDescription` (sections, chambers, base, loads).

A description knows its geometry, its pressure bounds, its loads and its rod-mechanics
:class:`~softshape.mechanics.RodSpec`; the models (``forward``, ``inverse``) are added on top of
it by :class:`softshape.models.robot.Robot`, which is what :func:`softshape.load_robot`
returns. Files are read and written by :mod:`softshape.robots.files`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Self

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float, readonly
from ..mechanics.loads import Loads
from ..mechanics.rod import RodChamber, RodSection, RodSpec, intrinsic_curvature

__all__ = ["Chamber", "RobotDescription", "RobotFileError", "Scenario", "Section"]


class RobotFileError(SoftshapeError):
    """A robot description file is missing, unreadable or invalid."""


@dataclass(frozen=True)
class Section:
    """One section of a robot, from the base towards the tip.

    Attributes
    ----------
    length_m : float
        Arc length of the section [m].
    youngs_modulus_pa : float
        Young's modulus E [Pa].
    poisson_ratio : float
        Poisson ratio nu [-].
    second_moment_m4 : tuple of float
        Second moments of area ``(Ix, Iy)`` about the material axes ``d1``, ``d2`` [m^4].
    linear_density_kg_m : float
        Mass per unit length mu [kg/m].
    pressure_stiffening : bool
        Whether the bending stiffness is ``(E + P) I`` (paper's Eq. 6) with ``P`` the sum of
        the section's chamber pressures, or ``E I``.
    name : str
        Human name of the section.
    radius_m : float or None
        Radius of a solid circular section, when the file gave one [m].
    """

    length_m: float
    youngs_modulus_pa: float
    poisson_ratio: float
    second_moment_m4: tuple[float, float]
    linear_density_kg_m: float
    pressure_stiffening: bool = True
    name: str = ""
    radius_m: float | None = None

    @property
    def shear_modulus_pa(self) -> float:
        """Shear modulus ``G = E / (2 (1 + nu))`` [Pa]."""
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def bending_stiffness_nm2(self) -> tuple[float, float]:
        """Unpressurised bending stiffnesses ``(E Ix, E Iy)`` [N m^2]."""
        e = self.youngs_modulus_pa
        return (e * self.second_moment_m4[0], e * self.second_moment_m4[1])

    @property
    def torsional_stiffness_nm2(self) -> float:
        """Torsional stiffness ``G (Ix + Iy)`` [N m^2]."""
        return self.shear_modulus_pa * (self.second_moment_m4[0] + self.second_moment_m4[1])


@dataclass(frozen=True)
class Chamber:
    """A pressure chamber.

    Attributes
    ----------
    section : int
        Index of the chamber's section, **0-based** (files count from 1).
    angle_rad : float
        Angle ``beta`` of the chamber in the cross-section, from ``d1`` towards ``d2`` [rad].
        Pressure ``P`` makes the material-frame moment ``Psi P (sin beta, -cos beta, 0)``:
        the section bends away from the chamber.
    psi_m3 : float
        Moment per unit pressure ``Psi`` (paper's Eq. 2) [m^3].
    min_pressure_pa, max_pressure_pa : float
        Gauge pressure bounds [Pa].
    name : str
        Human name (``P1``, ``P2``, ... by default).
    """

    section: int
    angle_rad: float
    psi_m3: float
    min_pressure_pa: float
    max_pressure_pa: float
    name: str = ""

    @property
    def angle_deg(self) -> float:
        """Chamber angle ``beta`` [deg]."""
        return math.degrees(self.angle_rad)

    @property
    def moment_direction(self) -> np.ndarray:
        """Unit material-frame moment direction ``(sin beta, -cos beta, 0)``, shape ``(3,)``."""
        d = np.array([math.sin(self.angle_rad), -math.cos(self.angle_rad), 0.0])
        d[np.abs(d) < 1e-15] = 0.0  # exact zeros at multiples of 90 degrees
        return d


@dataclass(frozen=True)
class Scenario:
    """A named load case of a robot file (world frame, SI)."""

    name: str
    description: str
    tip_mass_kg: float
    tip_force_n: tuple[float, float, float]
    tip_moment_nm: tuple[float, float, float]


def _factors(value: object, name: str, n: int) -> np.ndarray:
    f = as_array(value, name)
    f = np.full(n, float(f)) if f.ndim == 0 else np.array(f, dtype=np.float64)
    if f.shape != (n,) or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise SoftshapeError(
            f"{name} = {value!r}: expected a positive factor, scalar or one per item ({n})"
        )
    return f


def _within(v: float, lo: float, hi: float) -> bool:
    return lo <= v <= hi


class _cached_once(cached_property):
    """A :class:`functools.cached_property` whose first stored value wins.

    Concurrent first accesses may each compute the value, but all of them return the one
    object stored first (``dict.setdefault`` is atomic), so a robot hands out one value per
    attribute for its whole life. Frozen dataclasses allow it: the value goes into the
    instance ``__dict__`` directly, not through ``__setattr__``; ``dataclasses.replace`` makes
    a new object with an empty cache.
    """

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        cache = instance.__dict__
        try:
            return cache[self.attrname]
        except KeyError:
            return cache.setdefault(self.attrname, self.func(instance))


@dataclass(frozen=True)
class RobotDescription:
    """An immutable soft continuum robot as data: sections, chambers, base pose and gravity.

    Read one with :func:`softshape.robots.load_robot_description` (or
    :func:`softshape.load_robot`, which adds the models). Arrays are read-only float64.

    Attributes
    ----------
    name, description : str
    sections : tuple of Section
        From the base to the tip.
    chambers : tuple of Chamber
        In file order; pressure vectors follow this order.
    base_position_m : ndarray, shape (3,)
        Clamp position, world frame [m].
    base_rotation : ndarray, shape (3, 3)
        Material frame at the clamp: columns ``d1, d2, d3`` in world coordinates.
    gravity_m_s2 : ndarray, shape (3,)
        Default gravity [m/s^2], world frame.
    scenarios : tuple of Scenario
        Named load cases (e.g. a payload).
    half_thickness_m : float
        Half thickness of the body across the bending plane [m] (used by grasp planning).
    calibration : dict or None
        The file's ``[calibration]`` table, verbatim.
    source : str
        Where the robot came from (built-in name or file path).
    """

    name: str
    description: str
    sections: tuple[Section, ...]
    chambers: tuple[Chamber, ...]
    base_position_m: np.ndarray
    base_rotation: np.ndarray
    gravity_m_s2: np.ndarray
    scenarios: tuple[Scenario, ...] = ()
    half_thickness_m: float = 0.0
    calibration: dict[str, Any] | None = field(default=None, compare=False)
    source: str = ""

    # -- geometry -------------------------------------------------------------------------
    @property
    def n_sections(self) -> int:
        return len(self.sections)

    @property
    def n_chambers(self) -> int:
        return len(self.chambers)

    @_cached_once
    def section_lengths_m(self) -> np.ndarray:
        """Section lengths [m], shape ``(n_sections,)``."""
        return readonly([s.length_m for s in self.sections])

    @_cached_once
    def section_breaks_m(self) -> np.ndarray:
        """Arc lengths of the section ends, ``(0, l1, l1 + l2, ..., L)`` [m]."""
        return readonly(np.concatenate([[0.0], np.cumsum(self.section_lengths_m)]))

    @_cached_once
    def length_m(self) -> float:
        """Total length ``L`` [m]."""
        return float(np.sum(self.section_lengths_m))

    @_cached_once
    def pressure_bounds_pa(self) -> np.ndarray:
        """Pressure bounds [Pa], shape ``(n_chambers, 2)``: columns min, max."""
        return readonly(
            np.array(
                [[c.min_pressure_pa, c.max_pressure_pa] for c in self.chambers], dtype=float
            ).reshape(-1, 2)
        )

    @_cached_once
    def base_tangent(self) -> np.ndarray:
        """Clamp tangent ``d3`` in the world frame, shape ``(3,)``."""
        return readonly(self.base_rotation[:, 2])

    @_cached_once
    def is_planar(self) -> bool:
        """True when every chamber bends about one material axis and gravity stays in the plane.

        Such a robot (the fingers) keeps its shape in the plane through the base spanned by
        ``d3`` and the bending direction, so planar PH curves describe it.
        """
        if not self.chambers:
            return False
        axes = np.array([c.moment_direction for c in self.chambers])
        a0 = axes[0]
        if not np.all(np.abs(np.cross(axes, a0)) < 1e-9):
            return False
        normal = self.base_rotation @ a0
        return bool(abs(float(normal @ self.gravity_m_s2)) < 1e-9)

    @_cached_once
    def bending_plane_normal(self) -> np.ndarray | None:
        """World-frame normal of the bending plane of a planar robot, else ``None``."""
        if not self.is_planar:
            return None
        return readonly(self.base_rotation @ self.chambers[0].moment_direction)

    @_cached_once
    def max_curvatures_1_m(self) -> np.ndarray:
        """Largest unloaded curvature of each section [1/m], shape ``(n_sections,)``.

        The curvature ``|u*|`` (:func:`softshape.mechanics.rod.intrinsic_curvature`) that the
        section's strongest single chamber makes at its maximum pressure (one-sided bending),
        the reach of the section without loads.
        """
        out = np.zeros(self.n_sections)
        if not self.chambers:
            return readonly(out)
        ustar = intrinsic_curvature(self.rod_spec(), np.diag(self.pressure_bounds_pa[:, 1]))
        for i, c in enumerate(self.chambers):
            out[c.section] = max(out[c.section], float(np.linalg.norm(ustar[i, c.section])))
        return readonly(out)

    @_cached_once
    def _section_chambers(self) -> tuple[tuple[int, ...], ...]:
        return tuple(
            tuple(i for i, c in enumerate(self.chambers) if c.section == k)
            for k in range(self.n_sections)
        )

    def chambers_of_section(self, k: int) -> tuple[int, ...]:
        """Indices (0-based) of the chambers of section ``k`` (0-based)."""
        return self._section_chambers[k]

    def scenario(self, name: str) -> Scenario:
        """The named load case; raises listing the known names."""
        for sc in self.scenarios:
            if sc.name == name:
                return sc
        known = ", ".join(s.name for s in self.scenarios) or "none"
        raise SoftshapeError(f"robot {self.name!r} has no scenario {name!r} (known: {known})")

    # -- pressures ------------------------------------------------------------------------
    def check_pressures(self, pressures_pa: object, *, name: str = "pressures_pa") -> np.ndarray:
        """Validate a pressure vector against the chambers' bounds.

        Parameters
        ----------
        pressures_pa : array_like, shape (n_chambers,)
            Gauge pressures [Pa], in chamber order.

        Returns
        -------
        ndarray, shape (n_chambers,)

        Raises
        ------
        SoftshapeError
            Wrong length, non-finite values, or a pressure outside its chamber's range.
        """
        if (
            type(pressures_pa) is np.ndarray
            and pressures_pa.dtype == np.float64
            and pressures_pa.shape == (self.n_chambers,)
        ):
            # the common case, on plain floats (a handful of chambers): finite and within bounds
            # (NaN fails the comparisons and takes the checks below)
            lo_l, hi_l = self._pressure_limit_lists
            if all(map(_within, pressures_pa.tolist(), lo_l, hi_l)):
                return pressures_pa
        p = as_array(pressures_pa, name, unit="Pa").reshape(-1)
        if p.shape[0] != self.n_chambers:
            raise SoftshapeError(
                f"{name} has {p.shape[0]} value(s): robot {self.name!r} has "
                f"{self.n_chambers} chamber(s) ({', '.join(c.name for c in self.chambers)})"
            )
        lo, hi = self._pressure_limits_pa
        if not np.logical_or.reduce((p < lo) | (p > hi)):
            return p
        for i, (c, v) in enumerate(zip(self.chambers, p, strict=True)):
            if v < lo[i] or v > hi[i]:
                raise SoftshapeError(
                    f"{name}[{i}] = {v:.6g} Pa ({v / 1e3:.3f} kPa) for chamber {c.name}: "
                    f"outside its range [{c.min_pressure_pa / 1e3:g}, "
                    f"{c.max_pressure_pa / 1e3:g}] kPa"
                )
        return p

    @_cached_once
    def _pressure_limits_pa(self) -> tuple[np.ndarray, np.ndarray]:
        """The bounds :meth:`check_pressures` holds each chamber to [Pa]: its range widened by
        1e-9 relative (a pressure computed at a bound may round past it)."""
        tol = 1e-9
        lo = [c.min_pressure_pa - tol * max(1.0, c.max_pressure_pa) for c in self.chambers]
        hi = [c.max_pressure_pa * (1 + tol) for c in self.chambers]
        return readonly(lo), readonly(hi)

    @_cached_once
    def _pressure_limit_lists(self) -> tuple[list[float], list[float]]:
        """:attr:`_pressure_limits_pa` as lists of floats."""
        lo, hi = self._pressure_limits_pa
        return lo.tolist(), hi.tolist()

    # -- variants ------------------------------------------------------------------------
    def scaled(
        self,
        *,
        E: object = 1.0,
        psi: object = 1.0,
        I: object = 1.0,
        mu: object = 1.0,
        name: str | None = None,
    ) -> Self:
        """A copy with parameters multiplied by factors (a plant that differs, a calibration).

        Parameters
        ----------
        E, I, mu : float or array_like, shape (n_sections,)
            Factors on every section's Young's modulus (the shear modulus follows, the
            Poisson ratio is kept), second moments of area and linear density.
        psi : float or array_like, shape (n_chambers,)
            Factors on every chamber's moment per unit pressure ``Psi``.
        name : str, optional
            Name of the copy (default: the robot's).

        Returns
        -------
        RobotDescription
            Of the same type as ``self`` (a :class:`softshape.Robot` stays one); ``self``
            when every factor is 1 and no name is given.
        """
        ns, nc = self.n_sections, self.n_chambers
        fE = _factors(E, "E", ns)
        fI = _factors(I, "I", ns)
        fmu = _factors(mu, "mu", ns)
        fpsi = _factors(psi, "psi", nc)
        if name is None and all(np.all(f == 1.0) for f in (fE, fI, fmu, fpsi)):
            return self
        sections = tuple(
            replace(
                s,
                youngs_modulus_pa=s.youngs_modulus_pa * float(fE[k]),
                second_moment_m4=(
                    s.second_moment_m4[0] * float(fI[k]),
                    s.second_moment_m4[1] * float(fI[k]),
                ),
                linear_density_kg_m=s.linear_density_kg_m * float(fmu[k]),
                radius_m=s.radius_m if fI[k] == 1.0 else None,
            )
            for k, s in enumerate(self.sections)
        )
        chambers = tuple(
            replace(c, psi_m3=c.psi_m3 * float(fpsi[j])) for j, c in enumerate(self.chambers)
        )
        return replace(
            self, sections=sections, chambers=chambers, name=self.name if name is None else name
        )

    # -- bridges to the mechanics -----------------------------------------------------------
    def rod_spec(self) -> RodSpec:
        """The rod-mechanics description of this robot (:class:`softshape.mechanics.RodSpec`).

        Built on the first call; every later call returns the same object.
        """
        return self._rod_spec

    @_cached_once
    def _rod_spec(self) -> RodSpec:
        return RodSpec(
            sections=tuple(
                RodSection(
                    length_m=s.length_m,
                    youngs_modulus_pa=s.youngs_modulus_pa,
                    shear_modulus_pa=s.shear_modulus_pa,
                    second_moment_m4=s.second_moment_m4,
                    linear_density_kg_m=s.linear_density_kg_m,
                    pressure_stiffening=s.pressure_stiffening,
                )
                for s in self.sections
            ),
            chambers=tuple(
                RodChamber(section=c.section, angle_rad=c.angle_rad, psi_m3=c.psi_m3)
                for c in self.chambers
            ),
            base_position_m=np.array(self.base_position_m),
            base_rotation=np.array(self.base_rotation),
        )

    def loads(
        self,
        *,
        scenario: str | None = None,
        payload_kg: float = 0.0,
        gravity: bool | object = True,
    ) -> Loads:
        """Build a :class:`softshape.mechanics.Loads` for this robot.

        Parameters
        ----------
        scenario : str, optional
            Name of a load case of the robot file (e.g. ``"payload-200g"``).
        payload_kg : float, optional
            Extra point mass at the tip [kg], pulled by the robot's gravity.
        gravity : bool or array_like, optional
            ``True``: the robot's default gravity; ``False``: none; or a vector [m/s^2].
        """
        if gravity is True:
            g = np.array(self.gravity_m_s2)
        elif gravity is False or gravity is None:
            g = np.zeros(3)
        else:
            g = as_array(gravity, "gravity", shape=(3,), unit="m/s^2")
        m = as_finite_float(payload_kg, "payload_kg", unit="kg", nonnegative=True)
        f = np.zeros(3)
        mom = np.zeros(3)
        if scenario is not None:
            sc = self.scenario(scenario)
            m += sc.tip_mass_kg
            f += np.asarray(sc.tip_force_n)
            mom += np.asarray(sc.tip_moment_nm)
        # a payload's weight follows the robot's gravity even when self weight is switched off
        f = f + m * np.array(self.gravity_m_s2)
        return Loads(gravity=g, tip_force=f, tip_moment=mom)

    def default_loads(self) -> Loads:
        """The robot's default scenario: its own weight under its default gravity.

        The same (immutable) object on every call, so that the solver set-up cached on it is
        reused by every ``forward`` without loads.
        """
        return self._default_loads

    @_cached_once
    def _default_loads(self) -> Loads:
        return self.loads()

    def summary(self) -> dict[str, Any]:
        """Key figures in SI units (for tables and JSON)."""
        return {
            "name": self.name,
            "description": self.description,
            "n_sections": self.n_sections,
            "n_chambers": self.n_chambers,
            "length_m": self.length_m,
            "section_lengths_m": self.section_lengths_m.tolist(),
            "max_pressure_pa": self.pressure_bounds_pa[:, 1].tolist(),
            "planar": self.is_planar,
        }
