"""The parameters a calibration fits: names, robot-file quantities and scale factors.

Each fitted parameter is a log-scale factor ``theta`` on one robot-file quantity of one or more
sections (``E``, ``I``, ``mu``) or chambers (``psi``): the value is ``initial * exp(theta)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import SoftshapeError
from ..robots.robot import Robot

__all__ = ["PARAMETER_KINDS", "Param", "build_params", "factors", "parse_params", "scaled_robot"]

#: Parameter kinds that can be calibrated: the robot-file quantity each one scales.
PARAMETER_KINDS = {
    "E": ("youngs_modulus_pa", "Pa", "Young's modulus"),
    "psi": ("psi_m3", "m^3", "pressure-to-moment gain Psi"),
    "I": ("second_moment_m4", "m^4", "second moments of area (Ix and Iy scaled together)"),
    "mu": ("linear_density_kg_m", "kg/m", "linear density"),
}


@dataclass(frozen=True)
class Param:
    """One fitted parameter: a factor on a quantity of some sections or chambers."""

    name: str  # "E_1", "psi_2", "psi_P3", "E"
    kind: str  # "E", "psi", "I", "mu"
    members: tuple[int, ...]  # section indices (E, I, mu) or chamber indices (psi)
    initial: float  # value of the first member
    unit: str
    label: str


def parse_params(params: object) -> list[str]:
    """Parameter kinds from ``"E,psi"`` or a sequence; ``psi_chamber`` for one per chamber."""
    if isinstance(params, str):
        tokens = [t.strip() for t in params.split(",")]
    else:
        try:
            tokens = [str(t).strip() for t in params]  # type: ignore[union-attr]
        except TypeError:
            raise SoftshapeError(
                f"params = {params!r}: expected names among E, psi, I, mu (a sequence or a "
                "comma-separated string)"
            ) from None
    tokens = [t for t in tokens if t]
    if not tokens:
        raise SoftshapeError("params is empty: expected at least one of E, psi, I, mu")
    allowed = {"e": "E", "psi": "psi", "i": "I", "mu": "mu", "psi_chamber": "psi_chamber"}
    out = []
    for t in tokens:
        key = allowed.get(t.lower())
        if key is None:
            raise SoftshapeError(
                f"params: unknown parameter {t!r}; expected E (Young's modulus), psi "
                "(pressure-to-moment gain, per section; psi_chamber: per chamber), I (second "
                "moments) or mu (linear density)"
            )
        if key in out or (key.startswith("psi") and any(o.startswith("psi") for o in out)):
            raise SoftshapeError(f"params: {t!r} given twice")
        out.append(key)
    return out


def _per_section_kinds(per_section: object) -> set[str]:
    if isinstance(per_section, bool | np.bool_):
        return set(PARAMETER_KINDS) if per_section else set()
    if isinstance(per_section, str):
        per_section = [k.strip() for k in per_section.split(",") if k.strip()]
    try:
        kinds = [str(k) for k in per_section]  # type: ignore[union-attr]
    except TypeError:
        raise SoftshapeError(
            f"per_section = {per_section!r}: expected True, False or a sequence of parameter "
            "kinds (e.g. ['psi'])"
        ) from None
    canon = {k.lower(): k for k in PARAMETER_KINDS}
    out = set()
    for k in kinds:
        if k.lower() not in canon:
            raise SoftshapeError(
                f"per_section: unknown parameter kind {k!r}; expected among "
                f"{', '.join(PARAMETER_KINDS)}"
            )
        out.add(canon[k.lower()])
    return out


def build_params(robot: Robot, kinds: list[str], per_section: object) -> list[Param]:
    """The parameters of ``kinds`` on ``robot``: per section or one factor for the robot."""
    out: list[Param] = []
    ns = robot.n_sections
    sec_kinds = _per_section_kinds(per_section)
    for kind in kinds:
        per = (kind if kind != "psi_chamber" else "psi") in sec_kinds
        if kind in ("E", "I", "mu"):
            attr, unit, label = PARAMETER_KINDS[kind]

            def first(k: int, attr: str = attr) -> float:
                v = getattr(robot.sections[k], attr)
                return float(v[0]) if isinstance(v, tuple) else float(v)

            if kind == "mu" and all(s.linear_density_kg_m == 0 for s in robot.sections):
                raise SoftshapeError(
                    f"params: mu cannot be calibrated: robot {robot.name!r} is weightless "
                    "(linear_density_kg_m = 0 in every section; a scale factor of 0 stays 0)"
                )
            if per and ns > 1:
                for k in range(ns):
                    if kind == "mu" and robot.sections[k].linear_density_kg_m == 0:
                        continue
                    out.append(
                        Param(
                            f"{kind}_{k + 1}",
                            kind,
                            (k,),
                            first(k),
                            unit,
                            f"{label} of section {k + 1}",
                        )
                    )
            else:
                members = (
                    tuple(range(ns))
                    if kind != "mu"
                    else tuple(k for k in range(ns) if robot.sections[k].linear_density_kg_m > 0)
                )
                out.append(
                    Param(
                        kind,
                        kind,
                        members,
                        first(members[0]),
                        unit,
                        f"{label} (all sections, one factor)",
                    )
                )
        else:  # psi
            if robot.n_chambers == 0:
                raise SoftshapeError(
                    f"params: psi cannot be calibrated: robot {robot.name!r} has no chambers"
                )
            unit = "m^3"
            label = PARAMETER_KINDS["psi"][2]
            if kind == "psi_chamber":
                for j, c in enumerate(robot.chambers):
                    out.append(
                        Param(
                            f"psi_{c.name}",
                            "psi",
                            (j,),
                            c.psi_m3,
                            unit,
                            f"{label} of chamber {c.name}",
                        )
                    )
            elif per and ns > 1:
                for k in range(ns):
                    members = robot.chambers_of_section(k)
                    if members:
                        out.append(
                            Param(
                                f"psi_{k + 1}",
                                "psi",
                                members,
                                robot.chambers[members[0]].psi_m3,
                                unit,
                                f"{label} of the chambers of section {k + 1}",
                            )
                        )
            else:
                members = tuple(range(robot.n_chambers))
                out.append(
                    Param(
                        "psi",
                        "psi",
                        members,
                        robot.chambers[0].psi_m3,
                        unit,
                        f"{label} (all chambers, one factor)",
                    )
                )
    return out


def factors(robot: Robot, params: list[Param], theta: np.ndarray) -> dict[str, np.ndarray]:
    """Per-item scale factors of the log-scale parameters ``theta``.

    Returns
    -------
    dict
        ``"E"``, ``"I"``, ``"mu"``: arrays ``(n_sections,)``; ``"psi"``: ``(n_chambers,)``.
    """
    f = {k: np.ones(robot.n_sections) for k in ("E", "I", "mu")}
    f["psi"] = np.ones(robot.n_chambers)
    for p, t in zip(params, theta, strict=True):
        f[p.kind][list(p.members)] *= math.exp(float(t))
    return f


def scaled_robot(robot: Robot, f: dict[str, np.ndarray]) -> Robot:
    """``robot`` with the factors ``f`` of :func:`factors` applied (shear modulus follows E)."""
    return robot.scaled(E=f["E"], psi=f["psi"], I=f["I"], mu=f["mu"])
