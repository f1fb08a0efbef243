"""Robot description files: built-in names and paths, TOML <-> dict <-> :class:`RobotDescription`.

One home for reading and writing robots as data:

- :func:`read_robot_text` resolves a built-in name or a file path (the one resolution rule);
- :func:`robot_from_dict` validates a parsed file (:mod:`softshape.robots.schema`) and builds
  the description, :func:`load_robot_description` does both;
- :func:`robot_to_dict` is the way back (optionally keeping the keys of an original file, e.g.
  ``radius_m`` for an unchanged section), :func:`robot_data` the file dict of a robot,
  :func:`dumps_toml` / :func:`write_robot_file` the TOML text and file (``tomli-w``).

The file format is described in ``docs/robot-files.md``.
"""

from __future__ import annotations

import copy
import datetime as _dt
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from pydantic import ValidationError

from .._validation import SoftshapeError, readonly
from .robot import Chamber, RobotDescription, RobotFileError, Scenario, Section
from .schema import RobotFile

__all__ = [
    "RobotText",
    "builtin_robot_names",
    "dumps_toml",
    "load_robot_description",
    "read_robot_text",
    "robot_data",
    "robot_from_dict",
    "robot_to_dict",
    "scaled_robot_data",
    "write_robot_file",
]

_BUILTIN_PACKAGE = "softshape.robots"
_BUILTIN_SUFFIX = " (built-in)"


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


# ---------------------------------------------------------------------------------------------
# resolution: a built-in name or a path
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobotText:
    """The text of a robot description file and where it came from.

    Attributes
    ----------
    text : str
        The TOML text.
    name : str
        The built-in robot's name, or the file's path as given.
    builtin : bool
        Whether it is a built-in robot.
    """

    text: str
    name: str
    builtin: bool

    @property
    def source(self) -> str:
        """``"<name> (built-in)"`` or the path: the ``source`` of the robot built from it."""
        return self.name + _BUILTIN_SUFFIX if self.builtin else self.name


def read_robot_text(name_or_path: str | Path) -> RobotText:
    """The description text of a built-in robot (by name) or of a robot file (by path).

    A built-in name wins unless a file of that name exists in the working folder (a folder of
    that name, say the data of runs with the robot, does not hide the built-in robot).

    Raises
    ------
    RobotFileError
        Unknown name (the message lists the built-in names), a folder, or an unreadable file.
    """
    text_name = str(name_or_path)
    path = Path(text_name)
    builtin = builtin_robot_names()
    if text_name in builtin and not path.is_file():
        raw = _data_dir().joinpath(f"{text_name}.toml").read_text(encoding="utf-8")
        return RobotText(raw, text_name, True)
    if not path.exists():
        raise RobotFileError(
            f"no robot named {text_name!r}: not a built-in robot "
            f"({', '.join(builtin)}) and no such file"
        )
    if path.is_dir():
        raise RobotFileError(f"{path}: is a directory, expected a robot file (.toml)")
    try:
        return RobotText(path.read_text(encoding="utf-8"), str(path), False)
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"{path}: cannot read robot file: {exc}") from None


def _source_text(source: str) -> str | None:
    """The text behind a robot's ``source`` (built-in or file), ``None`` if it is gone."""
    if source.endswith(_BUILTIN_SUFFIX):
        name = source[: -len(_BUILTIN_SUFFIX)]
        if name not in builtin_robot_names():
            return None
    elif not (source and Path(source).is_file()):
        return None
    else:
        name = source
    try:
        return read_robot_text(name).text
    except RobotFileError:
        return None


def _parse(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{source}: not valid TOML: {exc}") from None


def load_robot_description(name_or_path: str | Path) -> RobotDescription:
    """Read and validate a built-in robot (by name) or a robot description file (by path).

    Parameters
    ----------
    name_or_path : str or path
        ``"fea-1"``, ``"fea-2"``, ``"cbha"`` (see :func:`builtin_robot_names`) or the path of
        a ``.toml`` file.

    Returns
    -------
    RobotDescription
        The robot as data; :func:`softshape.load_robot` returns it with its models.

    Raises
    ------
    RobotFileError
        Unknown name, unreadable file, TOML syntax error, or invalid contents (the message
        names the file, the key and what was expected).
    """
    rt = read_robot_text(name_or_path)
    return robot_from_dict(_parse(rt.text, rt.source), source=rt.source)


# ---------------------------------------------------------------------------------------------
# dict -> description
# ---------------------------------------------------------------------------------------------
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


def robot_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> RobotDescription:
    """Validate a parsed robot description file and build the :class:`RobotDescription`.

    Parameters
    ----------
    data : mapping
        The parsed file (``tomllib.loads`` of its text), see ``docs/robot-files.md``.
    source : str
        Where it came from, for messages and :attr:`RobotDescription.source`.

    Raises
    ------
    RobotFileError
        Naming ``source``, each offending key and what was expected.
    """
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
    return RobotDescription(
        name=f.name,
        description=f.description,
        sections=tuple(sections),
        chambers=chambers,
        base_position_m=readonly(f.base.position_m),
        base_rotation=readonly(rot),
        gravity_m_s2=readonly(f.base.gravity_m_s2),
        scenarios=scenarios,
        half_thickness_m=f.half_thickness_m,
        calibration=f.calibration,
        source=source,
    )


# ---------------------------------------------------------------------------------------------
# description -> dict
# ---------------------------------------------------------------------------------------------
def _floats(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v).reshape(-1)]


def _degrees(angle_rad: float) -> float:
    """``angle_rad`` in degrees, the float nearest ``math.degrees`` that reads back exactly."""
    d = math.degrees(angle_rad)
    for _ in range(4):
        if math.radians(d) == angle_rad:
            return d
        d = math.nextafter(d, math.inf if math.radians(d) < angle_rad else -math.inf)
    return math.degrees(angle_rad)


def _section_dict(s: Section) -> dict[str, Any]:
    return {
        "name": s.name,
        "length_m": float(s.length_m),
        "youngs_modulus_pa": float(s.youngs_modulus_pa),
        "poisson_ratio": float(s.poisson_ratio),
        "second_moment_m4": _floats(s.second_moment_m4),
        "linear_density_kg_m": float(s.linear_density_kg_m),
        "pressure_stiffening": bool(s.pressure_stiffening),
    }


def _chamber_dict(c: Chamber) -> dict[str, Any]:
    return {
        "name": c.name,
        "section": int(c.section) + 1,
        "angle_deg": _degrees(c.angle_rad),
        "psi_m3": float(c.psi_m3),
        "min_pressure_pa": float(c.min_pressure_pa),
        "max_pressure_pa": float(c.max_pressure_pa),
    }


def _scenario_dict(s: Scenario) -> dict[str, Any]:
    return {
        "name": s.name,
        "description": s.description,
        "tip_mass_kg": float(s.tip_mass_kg),
        "tip_force_n": _floats(s.tip_force_n),
        "tip_moment_nm": _floats(s.tip_moment_nm),
    }


def _base_dict(robot: RobotDescription) -> dict[str, Any]:
    return {
        "position_m": _floats(robot.base_position_m),
        "d1": _floats(robot.base_rotation[:, 0]),
        "d3": _floats(robot.base_rotation[:, 2]),
        "gravity_m_s2": _floats(robot.gravity_m_s2),
    }


def _explicit_dict(robot: RobotDescription) -> dict[str, Any]:
    d: dict[str, Any] = {
        "name": robot.name,
        "description": robot.description,
        "half_thickness_m": float(robot.half_thickness_m),
        "base": _base_dict(robot),
        "section": [_section_dict(s) for s in robot.sections],
        "chamber": [_chamber_dict(c) for c in robot.chambers],
    }
    if robot.scenarios:
        d["scenario"] = [_scenario_dict(s) for s in robot.scenarios]
    if robot.calibration is not None:
        d["calibration"] = copy.deepcopy(dict(robot.calibration))
    return d


def _update_section(d: dict[str, Any], new: Section, old: Section) -> None:
    """Write into file table ``d`` (of section ``old``) the values of ``new`` that differ."""
    for key in ("name", "length_m", "youngs_modulus_pa", "poisson_ratio", "pressure_stiffening"):
        if getattr(new, key) != getattr(old, key):
            d[key] = getattr(new, key)
    if new.second_moment_m4 != old.second_moment_m4:
        d.pop("radius_m", None)
        if "density_kg_m3" in d:  # a density needs the radius: keep the mass explicit
            d.pop("density_kg_m3")
            d["linear_density_kg_m"] = float(old.linear_density_kg_m)
        d["second_moment_m4"] = _floats(new.second_moment_m4)
    if new.linear_density_kg_m != old.linear_density_kg_m:
        d.pop("density_kg_m3", None)
        d["linear_density_kg_m"] = float(new.linear_density_kg_m)


def _update_chamber(d: dict[str, Any], new: Chamber, old: Chamber) -> None:
    """Write into file table ``d`` (of chamber ``old``) the values of ``new`` that differ."""
    if new.psi_m3 != old.psi_m3:
        d.pop("area_m2", None)
        d.pop("centroid_distance_m", None)
        d["psi_m3"] = float(new.psi_m3)
    if new.angle_rad != old.angle_rad:
        d["angle_deg"] = _degrees(new.angle_rad)
    for key in ("name", "min_pressure_pa", "max_pressure_pa"):
        if getattr(new, key) != getattr(old, key):
            d[key] = getattr(new, key)
    if new.section != old.section:
        d["section"] = int(new.section) + 1


def _updated_dict(robot: RobotDescription, template: Mapping[str, Any]) -> dict[str, Any] | None:
    """``template`` (a file of a robot with the same sections and chambers) with the values of
    ``robot`` that differ written in; ``None`` if the template does not fit the robot."""
    try:
        old = robot_from_dict(template, source="<template>")
    except SoftshapeError:
        return None
    if (old.n_sections, old.n_chambers) != (robot.n_sections, robot.n_chambers):
        return None
    out = copy.deepcopy(dict(template))
    for key in ("name", "description", "half_thickness_m"):
        if getattr(robot, key) != getattr(old, key):
            out[key] = getattr(robot, key)
    same_base = all(
        np.array_equal(getattr(robot, k), getattr(old, k))
        for k in ("base_position_m", "base_rotation", "gravity_m_s2")
    )
    if not same_base:
        out["base"] = _base_dict(robot)
    for d, new, prev in zip(out["section"], robot.sections, old.sections, strict=True):
        _update_section(d, new, prev)
    for d, new, prev in zip(out.get("chamber", []), robot.chambers, old.chambers, strict=True):
        _update_chamber(d, new, prev)
    if robot.scenarios != old.scenarios:
        out.pop("scenario", None)
        if robot.scenarios:
            out["scenario"] = [_scenario_dict(s) for s in robot.scenarios]
    if robot.calibration != old.calibration:
        out.pop("calibration", None)
        if robot.calibration is not None:
            out["calibration"] = copy.deepcopy(dict(robot.calibration))
    return out


def robot_to_dict(
    robot: RobotDescription, *, template: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The robot description file of a robot, as a dict (:func:`robot_from_dict` reads it back).

    Parameters
    ----------
    robot : RobotDescription
    template : mapping, optional
        A parsed file of a robot with the same sections and chambers (e.g. the file the robot
        was read from, before scaling): its keys are kept wherever ``robot`` has the same
        values (``radius_m``, ``density_kg_m3``, ``area_m2``, comments aside), and replaced by
        explicit values (``second_moment_m4``, ``linear_density_kg_m``, ``psi_m3``) where it
        differs. Without one (or when it does not fit), every value is explicit.

    Returns
    -------
    dict
        Plain Python values (str, float, bool, lists, dicts).
    """
    if template is not None:
        out = _updated_dict(robot, template)
        if out is not None:
            return out
    return _explicit_dict(robot)


def robot_data(robot: RobotDescription) -> dict[str, Any]:
    """The parsed robot description file of a robot, keeping its original file's keys.

    Re-reads the robot's :attr:`~RobotDescription.source` (built-in or path) when it can and
    writes in the values that differ (:func:`robot_to_dict` with that file as template);
    otherwise every value is explicit.
    """
    text = _source_text(robot.source or "")
    template = None
    if text is not None:
        try:
            template = tomllib.loads(text)
        except tomllib.TOMLDecodeError:
            template = None
    return robot_to_dict(robot, template=template)


def scaled_robot_data(
    data: Mapping[str, Any], robot: RobotDescription, factors: Mapping[str, Any]
) -> dict[str, Any]:
    """Robot file ``data`` of ``robot`` with parameters multiplied by factors.

    Parameters
    ----------
    data : mapping
        Parsed robot file of ``robot`` (e.g. :func:`robot_data`).
    robot : RobotDescription
        The robot (its resolved values: second moments, densities, psi).
    factors : mapping
        Keyword arguments of :meth:`RobotDescription.scaled`: ``"E"``, ``"I"``, ``"mu"``
        (scalars or ``(n_sections,)``), ``"psi"`` (scalar or ``(n_chambers,)``); missing
        kinds are left unchanged.

    Returns
    -------
    dict
        The file of ``robot.scaled(**factors)``, keeping the keys of ``data`` where the values
        are unchanged (:func:`robot_to_dict`).
    """
    return robot_to_dict(robot.scaled(**dict(factors)), template=data)


# ---------------------------------------------------------------------------------------------
# TOML text and files
# ---------------------------------------------------------------------------------------------
def _plain(v: Any) -> Any:
    """``v`` with numpy scalars and arrays, tuples and mappings made plain Python for TOML."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v)
    if isinstance(v, str | _dt.datetime | _dt.date | _dt.time):
        return v
    raise SoftshapeError(f"cannot write {type(v).__name__} value {v!r} to TOML")


def dumps_toml(data: Mapping[str, Any], *, header: str = "") -> str:
    """TOML text of a dict (``tomli-w``), numpy values allowed.

    Parameters
    ----------
    data : mapping
        Values: str, bool, int, float (``nan``/``inf`` allowed), dates, lists, nested mappings,
        numpy scalars and arrays.
    header : str, optional
        Comment lines written first (``# `` is prepended to each line).

    Returns
    -------
    str
        Text that :func:`tomllib.loads` parses back to ``data`` (tuples and arrays become lists).
    """
    body = tomli_w.dumps(_plain(data))
    if not header:
        return body
    comments = "\n".join(f"# {h}".rstrip() for h in header.splitlines())
    return comments + "\n\n" + body


def write_robot_file(
    robot: RobotDescription | Mapping[str, Any], path: str | Path, *, header: str = ""
) -> Path:
    """Write a robot description file (TOML) that :func:`load_robot_description` reads back.

    Parameters
    ----------
    robot : RobotDescription or mapping
        The robot (written with :func:`robot_data`: its source file's keys where unchanged)
        or an already built file dict.
    path : str or Path
        Output ``.toml`` file (parent folders are created).
    header : str, optional
        Comment lines at the top of the file.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    SoftshapeError
        ``path`` is a folder, or the data is not a valid robot description (nothing is
        written then).
    """
    data = robot_data(robot) if isinstance(robot, RobotDescription) else dict(robot)
    p = Path(path)
    if p.is_dir():
        raise SoftshapeError(f"path = {str(p)!r}: is a directory, expected a .toml file name")
    text = dumps_toml(data, header=header)
    robot_from_dict(tomllib.loads(text), source=str(p))  # fail before writing a bad file
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")
    return p
