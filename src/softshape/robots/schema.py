"""Validated schema of robot description files (TOML).

The schema is strict: unknown keys are rejected, numbers must be finite, and every physical
check (positive lengths and moduli, Poisson ratio in (-1, 0.5], an orthonormal base frame,
chambers in existing sections, ...) is done here, so that a
:class:`~softshape.robots.RobotDescription` built from a file is always physically meaningful.
See ``docs/robot-files.md``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = [
    "FRAME_TOLERANCE",
    "BaseFile",
    "ChamberFile",
    "RobotFile",
    "ScenarioFile",
    "SectionFile",
]

#: Tolerance on ``|d1| = |d3| = 1`` and ``d1 . d3 = 0`` in robot files.
FRAME_TOLERANCE = 1e-6


def _finite(v: float, unit: str) -> float:
    if not math.isfinite(v):
        raise ValueError(f"got {v} {unit}: expected a finite number".replace("  ", " "))
    return v


def _positive(v: float, unit: str) -> float:
    _finite(v, unit)
    if not v > 0:
        raise ValueError(f"got {v} {unit}: expected a positive number".replace("  ", " "))
    return v


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class BaseFile(_Strict):
    """``[base]``: clamp pose and default gravity (world frame)."""

    position_m: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    d1: Vec3
    d3: Vec3
    gravity_m_s2: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])

    @field_validator("position_m", "gravity_m_s2", "d1", "d3")
    @classmethod
    def _vec_finite(cls, v: list[float]) -> list[float]:
        for x in v:
            if not math.isfinite(x):
                raise ValueError(f"got {v}: expected three finite numbers")
        return v

    @model_validator(mode="after")
    def _frame(self) -> BaseFile:
        d1 = np.asarray(self.d1, dtype=float)
        d3 = np.asarray(self.d3, dtype=float)
        n1, n3 = float(np.linalg.norm(d1)), float(np.linalg.norm(d3))
        if abs(n1 - 1.0) > FRAME_TOLERANCE:
            raise ValueError(
                f"d1 = {self.d1} has norm {n1:.9g}: expected a unit vector "
                f"(tolerance {FRAME_TOLERANCE:g})"
            )
        if abs(n3 - 1.0) > FRAME_TOLERANCE:
            raise ValueError(
                f"d3 = {self.d3} has norm {n3:.9g}: expected a unit vector "
                f"(tolerance {FRAME_TOLERANCE:g})"
            )
        dot = float(d1 @ d3)
        if abs(dot) > FRAME_TOLERANCE:
            raise ValueError(
                f"d1 = {self.d1} and d3 = {self.d3} are not perpendicular (d1 . d3 = {dot:.3g}, "
                f"tolerance {FRAME_TOLERANCE:g})"
            )
        return self


class SectionFile(_Strict):
    """``[[section]]``: one section of the rod, from the base towards the tip."""

    name: str | None = None
    length_m: float
    youngs_modulus_pa: float
    poisson_ratio: float
    radius_m: float | None = None
    second_moment_m4: list[float] | None = Field(default=None, min_length=2, max_length=2)
    density_kg_m3: float | None = None
    linear_density_kg_m: float | None = None
    pressure_stiffening: bool = True

    @field_validator("length_m")
    @classmethod
    def _len(cls, v: float) -> float:
        return _positive(v, "m")

    @field_validator("youngs_modulus_pa")
    @classmethod
    def _e(cls, v: float) -> float:
        return _positive(v, "Pa")

    @field_validator("radius_m")
    @classmethod
    def _r(cls, v: float | None) -> float | None:
        return None if v is None else _positive(v, "m")

    @field_validator("density_kg_m3")
    @classmethod
    def _rho(cls, v: float | None) -> float | None:
        return None if v is None else _positive(v, "kg/m^3")

    @field_validator("linear_density_kg_m")
    @classmethod
    def _mu(cls, v: float | None) -> float | None:
        if v is None:
            return None
        _finite(v, "kg/m")
        if v < 0:
            raise ValueError(f"got {v} kg/m: expected a non-negative number")
        return v

    @field_validator("second_moment_m4")
    @classmethod
    def _i(cls, v: list[float] | None) -> list[float] | None:
        if v is None:
            return None
        for x in v:
            _positive(x, "m^4")
        return v

    @field_validator("poisson_ratio")
    @classmethod
    def _nu(cls, v: float) -> float:
        _finite(v, "")
        if not (-1.0 < v <= 0.5):
            raise ValueError(f"got {v}: expected a Poisson ratio in (-1, 0.5]")
        return v

    @model_validator(mode="after")
    def _geometry(self) -> SectionFile:
        if self.radius_m is not None and self.second_moment_m4 is not None:
            raise ValueError(
                "both radius_m and second_moment_m4 are given: give one (radius_m for a solid "
                "circle, second_moment_m4 = [Ix, Iy] otherwise)"
            )
        if self.radius_m is None and self.second_moment_m4 is None:
            raise ValueError("missing geometry: give radius_m or second_moment_m4 = [Ix, Iy]")
        if self.density_kg_m3 is not None and self.linear_density_kg_m is not None:
            raise ValueError("both density_kg_m3 and linear_density_kg_m are given: give one")
        if self.density_kg_m3 is not None and self.radius_m is None:
            raise ValueError(
                "density_kg_m3 needs radius_m (a solid circle); with second_moment_m4 give "
                "linear_density_kg_m"
            )
        return self


class ChamberFile(_Strict):
    """``[[chamber]]``: a pressure chamber of a section."""

    name: str | None = None
    section: int = Field(strict=True)
    angle_deg: float
    psi_m3: float | None = None
    area_m2: float | None = None
    centroid_distance_m: float | None = None
    min_pressure_pa: float = 0.0
    max_pressure_pa: float

    @field_validator("angle_deg")
    @classmethod
    def _ang(cls, v: float) -> float:
        return _finite(v, "deg")

    @field_validator("psi_m3")
    @classmethod
    def _psi(cls, v: float | None) -> float | None:
        return None if v is None else _positive(v, "m^3")

    @field_validator("area_m2")
    @classmethod
    def _area(cls, v: float | None) -> float | None:
        return None if v is None else _positive(v, "m^2")

    @field_validator("centroid_distance_m")
    @classmethod
    def _dist(cls, v: float | None) -> float | None:
        return None if v is None else _positive(v, "m")

    @field_validator("min_pressure_pa", "max_pressure_pa")
    @classmethod
    def _p(cls, v: float) -> float:
        _finite(v, "Pa")
        if v < 0:
            raise ValueError(
                f"got {v} Pa: expected a non-negative gauge pressure (chambers push, they "
                "do not pull)"
            )
        return v

    @model_validator(mode="after")
    def _check(self) -> ChamberFile:
        geom = self.area_m2 is not None or self.centroid_distance_m is not None
        if self.psi_m3 is not None and geom:
            raise ValueError(
                "both psi_m3 and area_m2/centroid_distance_m are given: give one "
                "(psi = area * centroid distance)"
            )
        if self.psi_m3 is None and not (
            self.area_m2 is not None and self.centroid_distance_m is not None
        ):
            raise ValueError(
                "missing psi_m3 (moment per unit pressure, m^3), or area_m2 and "
                "centroid_distance_m to compute it"
            )
        if not self.max_pressure_pa > self.min_pressure_pa:
            raise ValueError(
                f"max_pressure_pa = {self.max_pressure_pa} Pa must exceed min_pressure_pa = "
                f"{self.min_pressure_pa} Pa"
            )
        return self

    @property
    def psi(self) -> float:
        if self.psi_m3 is not None:
            return self.psi_m3
        assert self.area_m2 is not None and self.centroid_distance_m is not None
        return self.area_m2 * self.centroid_distance_m


class ScenarioFile(_Strict):
    """``[[scenario]]``: a named load case (e.g. a payload at the tip)."""

    name: str
    description: str = ""
    tip_mass_kg: float = 0.0
    tip_force_n: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    tip_moment_nm: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])

    @field_validator("tip_mass_kg")
    @classmethod
    def _m(cls, v: float) -> float:
        _finite(v, "kg")
        if v < 0:
            raise ValueError(f"got {v} kg: expected a non-negative mass")
        return v

    @field_validator("tip_force_n", "tip_moment_nm")
    @classmethod
    def _vf(cls, v: list[float]) -> list[float]:
        for x in v:
            if not math.isfinite(x):
                raise ValueError(f"got {v}: expected three finite numbers")
        return v


class RobotFile(_Strict):
    """A whole robot description file."""

    name: str = Field(min_length=1)
    description: str = ""
    half_thickness_m: float = 0.0
    base: BaseFile
    section: list[SectionFile] = Field(min_length=1)
    chamber: list[ChamberFile] = Field(default_factory=list)
    scenario: list[ScenarioFile] = Field(default_factory=list)
    calibration: dict[str, Any] | None = None

    @field_validator("half_thickness_m")
    @classmethod
    def _ht(cls, v: float) -> float:
        _finite(v, "m")
        if v < 0:
            raise ValueError(f"got {v} m: expected a non-negative half thickness")
        return v

    @model_validator(mode="after")
    def _chambers(self) -> RobotFile:
        n = len(self.section)
        for i, c in enumerate(self.chamber):
            if not 1 <= c.section <= n:
                raise ValueError(
                    f"chamber[{i + 1}].section = {c.section}: the robot has {n} section(s); "
                    f"expected 1..{n} (sections are counted from 1 at the base)"
                )
        names = [s.name for s in self.scenario]
        if len(set(names)) != len(names):
            raise ValueError(f"scenario names must be unique, got {names}")
        return self
