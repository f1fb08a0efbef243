"""Calibrated robot description files: the robot's TOML data edited, and a small TOML writer.

The calibrated robot is the original robot file (re-read from its source, so that its keys and
layout are kept) with the fitted values substituted and a ``[calibration]`` table added; it is
validated by :func:`softshape.robots.robot_from_dict` like any robot file and written with
:func:`dumps_toml` (no extra dependency).
"""

from __future__ import annotations

import copy
import datetime as _dt
import math
import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError

if TYPE_CHECKING:  # pragma: no cover
    from ..robots.robot import Robot
    from .fit import CalibrationResult

__all__ = ["dumps_toml", "robot_data", "write_calibrated_robot"]


# ---------------------------------------------------------------------------------------------
# TOML writer
# ---------------------------------------------------------------------------------------------
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else _string(k)


def _string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _value(v: Any) -> str:
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, _dt.datetime | _dt.date | _dt.time):
        return v.isoformat()
    if isinstance(v, np.ndarray):
        return _value(v.tolist())
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(str(k))} = {_value(x)}" for k, x in v.items()) + "}"
    raise SoftshapeError(f"cannot write {type(v).__name__} value {v!r} to TOML")


def _is_table(v: Any) -> bool:
    return isinstance(v, Mapping)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list | tuple) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _emit(data: Mapping[str, Any], prefix: str, lines: list[str]) -> None:
    for k, v in data.items():
        if not (_is_table(v) or _is_table_array(v)):
            lines.append(f"{_key(str(k))} = {_value(v)}")
    for k, v in data.items():
        name = f"{prefix}.{_key(str(k))}" if prefix else _key(str(k))
        if _is_table(v):
            scalars = [x for x in v.values() if not (_is_table(x) or _is_table_array(x))]
            if scalars or not v:  # a table of tables only needs no header of its own
                lines.append("")
                lines.append(f"[{name}]")
            _emit(v, name, lines)
        elif _is_table_array(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{name}]]")
                _emit(item, name, lines)


def dumps_toml(data: Mapping[str, Any], *, header: str = "") -> str:
    """Serialise a dict to TOML text (tables, arrays of tables, scalars, arrays).

    Parameters
    ----------
    data : mapping
        Values: str, bool, int, float (``nan``/``inf`` allowed), dates, lists, nested mappings.
    header : str, optional
        Comment lines written first (``# `` is prepended to each line).

    Returns
    -------
    str
        Text that :func:`tomllib.loads` parses back to ``data`` (tuples become lists).
    """
    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    body: list[str] = []
    _emit(data, "", body)
    while body and body[0] == "":
        body.pop(0)
    if lines and body:
        lines.append("")
    return "\n".join(lines + body) + "\n"


# ---------------------------------------------------------------------------------------------
# the robot's data
# ---------------------------------------------------------------------------------------------
def _robot_to_dict(robot: Robot) -> dict[str, Any]:
    """A robot file dict rebuilt from the Robot object (when its source cannot be re-read)."""
    base = robot.base_rotation
    d: dict[str, Any] = {
        "name": robot.name,
        "description": robot.description,
        "half_thickness_m": float(robot.half_thickness_m),
        "base": {
            "position_m": [float(x) for x in robot.base_position_m],
            "d1": [float(x) for x in base[:, 0]],
            "d3": [float(x) for x in base[:, 2]],
            "gravity_m_s2": [float(x) for x in robot.gravity_m_s2],
        },
        "section": [
            {
                "name": s.name,
                "length_m": float(s.length_m),
                "youngs_modulus_pa": float(s.youngs_modulus_pa),
                "poisson_ratio": float(s.poisson_ratio),
                "second_moment_m4": [float(s.second_moment_m4[0]), float(s.second_moment_m4[1])],
                "linear_density_kg_m": float(s.linear_density_kg_m),
                "pressure_stiffening": bool(s.pressure_stiffening),
            }
            for s in robot.sections
        ],
        "chamber": [
            {
                "name": c.name,
                "section": int(c.section) + 1,
                "angle_deg": float(math.degrees(c.angle_rad)),
                "psi_m3": float(c.psi_m3),
                "min_pressure_pa": float(c.min_pressure_pa),
                "max_pressure_pa": float(c.max_pressure_pa),
            }
            for c in robot.chambers
        ],
    }
    if robot.scenarios:
        d["scenario"] = [
            {
                "name": s.name,
                "description": s.description,
                "tip_mass_kg": float(s.tip_mass_kg),
                "tip_force_n": [float(x) for x in s.tip_force_n],
                "tip_moment_nm": [float(x) for x in s.tip_moment_nm],
            }
            for s in robot.scenarios
        ]
    if robot.calibration is not None:
        d["calibration"] = copy.deepcopy(dict(robot.calibration))
    return d


def _same_robot(a: Robot, b: Robot) -> bool:
    if (a.name, a.n_sections, a.n_chambers) != (b.name, b.n_sections, b.n_chambers):
        return False
    for sa, sb in zip(a.sections, b.sections, strict=True):
        va = (
            sa.length_m,
            sa.youngs_modulus_pa,
            sa.poisson_ratio,
            *sa.second_moment_m4,
            sa.linear_density_kg_m,
            float(sa.pressure_stiffening),
        )
        vb = (
            sb.length_m,
            sb.youngs_modulus_pa,
            sb.poisson_ratio,
            *sb.second_moment_m4,
            sb.linear_density_kg_m,
            float(sb.pressure_stiffening),
        )
        if not np.allclose(va, vb, rtol=1e-12, atol=0.0):
            return False
    for ca, cb in zip(a.chambers, b.chambers, strict=True):
        va = (ca.section, ca.angle_rad, ca.psi_m3, ca.min_pressure_pa, ca.max_pressure_pa)
        vb = (cb.section, cb.angle_rad, cb.psi_m3, cb.min_pressure_pa, cb.max_pressure_pa)
        if not np.allclose(va, vb, rtol=1e-12, atol=0.0):
            return False
    return bool(
        np.allclose(a.base_rotation, b.base_rotation, atol=1e-12)
        and np.allclose(a.base_position_m, b.base_position_m, atol=1e-15)
        and np.allclose(a.gravity_m_s2, b.gravity_m_s2, atol=1e-15)
    )


def robot_data(robot: Robot) -> dict[str, Any]:
    """The parsed robot description (TOML dict) of a robot.

    Re-reads the robot's source file (built-in or path) when it still describes this robot,
    so that the keys of the original file are kept; otherwise rebuilds the dict from the
    object (explicit ``second_moment_m4``, ``linear_density_kg_m`` and ``psi_m3``).
    """
    from ..robots.robot import builtin_robot_names, robot_from_dict

    src = robot.source or ""
    raw = None
    builtin = src[: -len(" (built-in)")] if src.endswith(" (built-in)") else None
    try:
        if builtin is not None and builtin in builtin_robot_names():
            files = resources.files("softshape.robots").joinpath("data")
            raw = files.joinpath(f"{builtin}.toml").read_text(encoding="utf-8")
        elif src and Path(src).is_file():
            raw = Path(src).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        raw = None
    if raw is not None:
        try:
            data = tomllib.loads(raw)
            if _same_robot(robot_from_dict(data, source=src), robot):
                return data
        except (tomllib.TOMLDecodeError, SoftshapeError):
            pass
    return _robot_to_dict(robot)


def apply_scales(
    data: dict[str, Any], robot: Robot, factors: Mapping[str, np.ndarray]
) -> dict[str, Any]:
    """Copy of robot file ``data`` with parameters multiplied by per-item factors.

    Parameters
    ----------
    data : dict
        Parsed robot file of ``robot``.
    robot : Robot
        The robot (its resolved values: second moments, densities, psi).
    factors : mapping
        ``"E"``, ``"I"``, ``"mu"``: arrays ``(n_sections,)``; ``"psi"``: ``(n_chambers,)``.
        Missing kinds are left unchanged.
    """
    out = copy.deepcopy(data)
    secs = out["section"]
    for k, s in enumerate(robot.sections):
        d = secs[k]
        if "E" in factors and factors["E"][k] != 1.0:
            d["youngs_modulus_pa"] = float(s.youngs_modulus_pa * factors["E"][k])
        if "I" in factors and factors["I"][k] != 1.0:
            f = float(factors["I"][k])
            d.pop("radius_m", None)
            if "density_kg_m3" in d:  # a density needs the radius: keep the same mass
                d.pop("density_kg_m3")
                d["linear_density_kg_m"] = float(s.linear_density_kg_m)
            d["second_moment_m4"] = [
                float(s.second_moment_m4[0] * f),
                float(s.second_moment_m4[1] * f),
            ]
        if "mu" in factors and factors["mu"][k] != 1.0:
            d.pop("density_kg_m3", None)
            d["linear_density_kg_m"] = float(s.linear_density_kg_m * factors["mu"][k])
    chs = out.get("chamber", [])
    for j, c in enumerate(robot.chambers):
        if "psi" in factors and factors["psi"][j] != 1.0:
            d = chs[j]
            d.pop("area_m2", None)
            d.pop("centroid_distance_m", None)
            d["psi_m3"] = float(c.psi_m3 * factors["psi"][j])
    return out


def write_calibrated_robot(result: CalibrationResult, path: str | Path) -> Path:
    """Write the calibrated robot description file of a calibration.

    Parameters
    ----------
    result : CalibrationResult
        The result of :func:`softshape.calibration.calibrate`.
    path : str or Path
        Output ``.toml`` file (parent folders are created).

    Returns
    -------
    Path
        The file written; ``softshape.load_robot(path)`` loads it back.
    """
    from ..robots.robot import load_robot

    data = result.robot_data
    cal = data.get("calibration", {})
    header = (
        f"{data.get('name', 'robot')}: calibrated by softshape {cal.get('softshape_version', '')}"
        f" on {cal.get('date', '')}\n"
        f"from {cal.get('n_experiments', '?')} experiment(s) in {cal.get('data', '?')!s}; "
        "see the [calibration] table"
    )
    text = dumps_toml(data, header=header)
    p = Path(path)
    if p.exists() and p.is_dir():
        raise SoftshapeError(f"path = {str(p)!r}: is a directory, expected a .toml file name")
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")
    load_robot(p)  # fail loudly if the file would not load back
    return p
