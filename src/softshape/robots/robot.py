"""Robots as data: immutable :class:`Robot` objects loaded from TOML description files."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError, as_array

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..mechanics.rod import RodSpec

__all__ = [
    "Chamber",
    "Robot",
    "RobotFileError",
    "Scenario",
    "Section",
    "builtin_robot_names",
    "load_robot",
]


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


def _ro(a: Any) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Robot:
    """An immutable soft continuum robot: sections, chambers, base pose and gravity.

    Build one with :func:`load_robot`. Arrays are read-only float64.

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

    @cached_property
    def section_lengths_m(self) -> np.ndarray:
        """Section lengths [m], shape ``(n_sections,)``."""
        return _ro([s.length_m for s in self.sections])

    @cached_property
    def section_breaks_m(self) -> np.ndarray:
        """Arc lengths of the section ends, ``(0, l1, l1 + l2, ..., L)`` [m]."""
        return _ro(np.concatenate([[0.0], np.cumsum(self.section_lengths_m)]))

    @cached_property
    def length_m(self) -> float:
        """Total length ``L`` [m]."""
        return float(np.sum(self.section_lengths_m))

    @cached_property
    def pressure_bounds_pa(self) -> np.ndarray:
        """Pressure bounds [Pa], shape ``(n_chambers, 2)``: columns min, max."""
        return _ro(
            np.array(
                [[c.min_pressure_pa, c.max_pressure_pa] for c in self.chambers], dtype=float
            ).reshape(-1, 2)
        )

    @cached_property
    def base_tangent(self) -> np.ndarray:
        """Clamp tangent ``d3`` in the world frame, shape ``(3,)``."""
        return _ro(self.base_rotation[:, 2])

    @cached_property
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

    @cached_property
    def bending_plane_normal(self) -> np.ndarray | None:
        """World-frame normal of the bending plane of a planar robot, else ``None``."""
        if not self.is_planar:
            return None
        return _ro(self.base_rotation @ self.chambers[0].moment_direction)

    @cached_property
    def max_curvatures_1_m(self) -> np.ndarray:
        """Largest unloaded curvature of each section [1/m], shape ``(n_sections,)``.

        The curvature ``Psi P / ((E + P) I)`` of the section's strongest single chamber at its
        maximum pressure (one-sided bending), the reach of the section without loads.
        """
        out = np.zeros(self.n_sections)
        for k, sec in enumerate(self.sections):
            for i in self.chambers_of_section(k):
                c = self.chambers[i]
                p = c.max_pressure_pa
                e = sec.youngs_modulus_pa + (p if sec.pressure_stiffening else 0.0)
                d = c.moment_direction
                ei = e * (d[0] ** 2 * sec.second_moment_m4[0] + d[1] ** 2 * sec.second_moment_m4[1])
                out[k] = max(out[k], c.psi_m3 * p / ei)
        return _ro(out)

    @cached_property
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
        p = as_array(pressures_pa, name, unit="Pa").reshape(-1)
        if p.shape[0] != self.n_chambers:
            raise SoftshapeError(
                f"{name} has {p.shape[0]} value(s): robot {self.name!r} has "
                f"{self.n_chambers} chamber(s) ({', '.join(c.name for c in self.chambers)})"
            )
        tol = 1e-9
        for i, (c, v) in enumerate(zip(self.chambers, p, strict=True)):
            if v < c.min_pressure_pa - tol * max(1.0, c.max_pressure_pa) or (
                v > c.max_pressure_pa * (1 + tol)
            ):
                raise SoftshapeError(
                    f"{name}[{i}] = {v:.6g} Pa ({v / 1e3:.3f} kPa) for chamber {c.name}: "
                    f"outside its range [{c.min_pressure_pa / 1e3:g}, "
                    f"{c.max_pressure_pa / 1e3:g}] kPa"
                )
        return p

    # -- variants ------------------------------------------------------------------------
    def scaled(
        self,
        *,
        E: object = 1.0,
        psi: object = 1.0,
        I: object = 1.0,
        mu: object = 1.0,
        name: str | None = None,
    ) -> Robot:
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
        Robot
            Same type as ``self``; ``self`` when every factor is 1 and no name is given.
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
        """The rod-mechanics description of this robot (:class:`softshape.mechanics.RodSpec`)."""
        from ..mechanics.rod import RodChamber, RodSection, RodSpec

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
        from .._validation import as_finite_float
        from ..mechanics.loads import Loads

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
        """The robot's default scenario: its own weight under its default gravity."""
        return self.loads()

    # -- models (defined in softshape.models; imported lazily) ------------------------------
    def forward(
        self,
        pressures_pa: object,
        *,
        loads: Loads | None = None,
        model: str = "rod",
        **options: Any,
    ) -> Any:
        """Shape of the robot under pressures and loads.

        Parameters
        ----------
        pressures_pa : array_like, shape (n_chambers,)
            Chamber gauge pressures [Pa], within the chambers' bounds.
        loads : Loads, optional
            External loads; ``None`` is the robot's default scenario (its own weight).
        model : {"rod", "ph-eb"}
            ``"rod"``: the Kirchhoff rod solution; ``"ph-eb"``: the paper's PH-EB model.

        Returns
        -------
        Shape
        """
        from ..models.forward import forward

        return forward(self, pressures_pa, loads=loads, model=model, **options)

    def inverse(
        self, target: object, *, loads: Loads | None = None, method: str = "ph-eb", **options: Any
    ) -> Any:
        """Chamber pressures that give a target shape (see :func:`softshape.models.inverse`)."""
        from ..models.inverse import inverse

        return inverse(self, target, loads=loads, method=method, **options)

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


# ---------------------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------------------

_BUILTIN_PACKAGE = "softshape.robots"


def _data_dir():
    return resources.files(_BUILTIN_PACKAGE).joinpath("data")


def builtin_robot_names() -> tuple[str, ...]:
    """Names of the robots shipped with softshape (``fea-1``, ``fea-2``, ``cbha``)."""
    files = _data_dir()
    return tuple(
        sorted(
            (p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml")),
            key=lambda n: (n != "fea-1", n != "fea-2", n),
        )
    )


def _format_loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part + 1}]"  # people count sections and chambers from 1
        else:
            out += ("." if out else "") + str(part)
    return out


def _validation_message(source: str, exc: Any) -> str:
    lines = [f"{source}: invalid robot description ({exc.error_count()} problem(s)):"]
    for err in exc.errors():
        loc = _format_loc(tuple(err["loc"]))
        kind = err["type"]
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if kind == "missing":
            text = "missing required key"
        elif kind == "extra_forbidden":
            text = f"unknown key (value {err.get('input')!r}); check its spelling"
        else:
            text = msg
            if "input" in err and kind not in ("value_error", "assertion_error"):
                text += f" (got {err['input']!r})"
        lines.append(f"  - {loc or '<top level>'}: {text}" if loc else f"  - {text}")
    return "\n".join(lines)


def robot_from_dict(data: dict[str, Any], *, source: str = "<dict>") -> Robot:
    """Validate a parsed robot description and build the :class:`Robot`.

    Raises
    ------
    RobotFileError
        Naming ``source``, each offending key and what was expected.
    """
    from pydantic import ValidationError

    from .schema import RobotFile

    try:
        f = RobotFile.model_validate(data)
    except ValidationError as exc:
        raise RobotFileError(_validation_message(source, exc)) from None

    sections = []
    for s in f.section:
        if s.radius_m is not None:
            i = math.pi * s.radius_m**4 / 4.0
            second = (i, i)
        else:
            assert s.second_moment_m4 is not None
            second = (float(s.second_moment_m4[0]), float(s.second_moment_m4[1]))
        if s.linear_density_kg_m is not None:
            mu = s.linear_density_kg_m
        elif s.density_kg_m3 is not None:
            assert s.radius_m is not None
            mu = s.density_kg_m3 * math.pi * s.radius_m**2
        else:
            mu = 0.0
        sections.append(
            Section(
                length_m=s.length_m,
                youngs_modulus_pa=s.youngs_modulus_pa,
                poisson_ratio=s.poisson_ratio,
                second_moment_m4=second,
                linear_density_kg_m=mu,
                pressure_stiffening=s.pressure_stiffening,
                name=s.name or f"section {len(sections) + 1}",
                radius_m=s.radius_m,
            )
        )
    chambers = tuple(
        Chamber(
            section=c.section - 1,
            angle_rad=math.radians(c.angle_deg),
            psi_m3=c.psi,
            min_pressure_pa=c.min_pressure_pa,
            max_pressure_pa=c.max_pressure_pa,
            name=c.name or f"P{i + 1}",
        )
        for i, c in enumerate(f.chamber)
    )
    d1 = np.asarray(f.base.d1, dtype=float)
    d3 = np.asarray(f.base.d3, dtype=float)
    d1 = d1 / np.linalg.norm(d1)
    d3 = d3 - (d3 @ d1) * d1
    d3 = d3 / np.linalg.norm(d3)
    d2 = np.cross(d3, d1)
    rot = np.column_stack([d1, d2, d3]) + 0.0  # no negative zeros
    scenarios = tuple(
        Scenario(
            name=s.name,
            description=s.description,
            tip_mass_kg=s.tip_mass_kg,
            tip_force_n=tuple(s.tip_force_n),  # type: ignore[arg-type]
            tip_moment_nm=tuple(s.tip_moment_nm),  # type: ignore[arg-type]
        )
        for s in f.scenario
    )
    return Robot(
        name=f.name,
        description=f.description,
        sections=tuple(sections),
        chambers=chambers,
        base_position_m=_ro(f.base.position_m),
        base_rotation=_ro(rot),
        gravity_m_s2=_ro(f.base.gravity_m_s2),
        scenarios=scenarios,
        half_thickness_m=f.half_thickness_m,
        calibration=f.calibration,
        source=source,
    )


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a built-in robot by name or a robot description file (TOML) by path.

    Parameters
    ----------
    name_or_path : str or path
        ``"fea-1"``, ``"fea-2"``, ``"cbha"`` (see :func:`builtin_robot_names`) or the path of
        a ``.toml`` file.

    Returns
    -------
    Robot

    Raises
    ------
    RobotFileError
        Unknown name, unreadable file, TOML syntax error, or invalid contents (the message
        names the file, the key and what was expected).

    Examples
    --------
    >>> import softshape
    >>> robot = softshape.load_robot("fea-2")
    >>> round(robot.length_m, 3)
    0.12
    """
    if isinstance(name_or_path, Robot):
        return name_or_path
    text_name = str(name_or_path)
    path = Path(text_name)
    builtin = builtin_robot_names()
    if text_name in builtin and not path.exists():
        res = _data_dir().joinpath(f"{text_name}.toml")
        raw = res.read_text(encoding="utf-8")
        source = f"{text_name} (built-in)"
    else:
        if not path.exists():
            raise RobotFileError(
                f"no robot named {text_name!r}: not a built-in robot "
                f"({', '.join(builtin)}) and no such file"
            )
        if path.is_dir():
            raise RobotFileError(f"{path}: is a directory, expected a robot file (.toml)")
        try:
            raw = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise RobotFileError(f"{path}: cannot read robot file: {exc}") from None
        source = str(path)
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{source}: not valid TOML: {exc}") from None
    return robot_from_dict(data, source=source)
