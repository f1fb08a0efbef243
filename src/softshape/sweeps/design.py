"""The design syntax of a sweep: grid axes, random ranges, payloads and model lists.

Grid syntax (:func:`parse_grid`)::

    "p1=0:150kPa:16,p4=0:150kPa:16"   # chambers P1 and P4 over 16 values each (inclusive)
    "1=0:55kPa:12"                    # chamber 1 (1-based index)
    "p1=0:150kPa:16,p2=50kPa"         # P2 fixed at 50 kPa

``start:stop:count`` is inclusive (``numpy.linspace``); every value needs a unit (``Pa``,
``kPa``, ``MPa``): one after ``stop`` applies to ``start`` too unless ``start`` has its own, and
only ``0`` may go without one. A random design takes ranges ``start:stop`` without a count.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._validation import SoftshapeError

__all__ = [
    "GridAxis",
    "PressureRange",
    "SweepSpecError",
    "parse_grid",
    "parse_models",
    "parse_payloads",
    "parse_ranges",
]

_UNITS = {"pa": 1.0, "kpa": 1e3, "mpa": 1e6}
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_VALUE_RE = re.compile(rf"^\s*({_NUMBER})\s*([A-Za-z]*)\s*$")
_MODEL_RE = re.compile(r"^[a-z0-9][a-z0-9_-]*$")


class SweepSpecError(SoftshapeError):
    """A sweep specification is malformed or does not fit the robot."""


# ----------------------------------------------------------------------------------------------
# small value types
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GridAxis:
    """One grid axis: the values of one chamber's pressure.

    Attributes
    ----------
    chamber : int
        Chamber index, 0-based.
    values_pa : tuple of float
        Pressures [Pa], in order.
    """

    chamber: int
    values_pa: tuple[float, ...]


@dataclass(frozen=True)
class PressureRange:
    """Range of one chamber's pressure in a random design (uniform in ``[low_pa, high_pa)``)."""

    chamber: int
    low_pa: float
    high_pa: float


# ----------------------------------------------------------------------------------------------
# parsing helpers
# ----------------------------------------------------------------------------------------------
def _parse_value(text: str, item: str, default_unit: str | None) -> tuple[float, str | None]:
    m = _VALUE_RE.match(text)
    if not m:
        raise SweepSpecError(
            f"grid item {item!r}: {text.strip()!r} is not a pressure: expected a number with an "
            "unit Pa, kPa or MPa (e.g. 150kPa)"
        )
    number, unit = m.group(1), m.group(2)
    if unit:
        key = unit.lower()
        if key not in _UNITS:
            raise SweepSpecError(
                f"grid item {item!r}: unknown pressure unit {unit!r}: expected Pa, kPa or MPa"
            )
    else:
        key = default_unit
    if key is None and float(number) != 0.0:
        # Pa by default would read 'p1=0:150:4' as 0-150 Pa where every other option is in kPa
        raise SweepSpecError(
            f"grid item {item!r}: pressure {text.strip()!r} has no unit: write it with Pa, kPa "
            f"or MPa (e.g. {number}kPa); a unit after STOP also applies to START"
        )
    value = float(number) * _UNITS[key or "pa"]
    if not math.isfinite(value):
        raise SweepSpecError(f"grid item {item!r}: pressure {text.strip()!r} is not finite")
    return value, (key if unit else None)


def _fmt_kpa(v: float) -> str:
    return f"{v / 1e3:g} kPa"


def _resolve_chamber(key: str, names: Sequence[str], item: str) -> int:
    k = key.strip()
    lowered = [n.lower() for n in names]
    if k.lower() in lowered:
        return lowered.index(k.lower())
    if re.fullmatch(r"\d+", k):
        i = int(k)
        if 1 <= i <= len(names):
            return i - 1
        raise SweepSpecError(
            f"grid item {item!r}: chamber index {i} out of range: the robot has "
            f"{len(names)} chamber(s), numbered 1..{len(names)} ({', '.join(names)})"
        )
    raise SweepSpecError(
        f"grid item {item!r}: unknown chamber {k!r}: expected one of {', '.join(names)} "
        f"(case-insensitive) or a 1-based index 1..{len(names)}"
    )


def _split_items(text: str, what: str) -> list[str]:
    if not isinstance(text, str):
        raise SweepSpecError(f"{what} = {text!r}: expected a string")
    items = [s.strip() for s in text.split(",")]
    if not text.strip() or any(not s for s in items):
        raise SweepSpecError(
            f"{what} = {text!r}: empty item; expected comma-separated items such as "
            "'p1=0:150kPa:16,p4=0:150kPa:16'"
        )
    return items


def _parse_items(
    text: str, names: Sequence[str], *, with_count: bool
) -> list[tuple[int, str, float, float, int | None]]:
    """(chamber, item text, start_pa, stop_pa, count or None) of each item."""
    out: list[tuple[int, str, float, float, int | None]] = []
    seen: dict[int, str] = {}
    for item in _split_items(text, "grid"):
        if item.count("=") != 1:
            raise SweepSpecError(
                f"grid item {item!r}: expected CHAMBER=START:STOP:COUNT (e.g. p1=0:150kPa:16)"
            )
        key, rhs = item.split("=")
        ch = _resolve_chamber(key, names, item)
        if ch in seen:
            raise SweepSpecError(
                f"grid item {item!r}: chamber {names[ch]} already given by {seen[ch]!r}"
            )
        seen[ch] = item
        parts = rhs.split(":")
        if len(parts) == 1:  # a fixed value
            v, _ = _parse_value(parts[0], item, None)
            out.append((ch, item, v, v, 1))
            continue
        if len(parts) not in (2, 3):
            raise SweepSpecError(
                f"grid item {item!r}: expected START:STOP:COUNT, START:STOP (random design) "
                "or a single VALUE"
            )
        # the unit of stop applies to start unless start has its own
        stop, stop_unit = _parse_value(parts[1], item, None)
        start, _ = _parse_value(parts[0], item, stop_unit)
        count: int | None = None
        if len(parts) == 3:
            c = parts[2].strip()
            if not re.fullmatch(r"\d+", c) or int(c) < 1:
                raise SweepSpecError(f"grid item {item!r}: count {c!r} is not a positive integer")
            count = int(c)
            if count == 1 and start != stop:
                raise SweepSpecError(
                    f"grid item {item!r}: count 1 with start != stop: give a single value "
                    f"(e.g. {key.strip()}={parts[0].strip()}) or a count >= 2"
                )
        if stop < start:
            raise SweepSpecError(
                f"grid item {item!r}: stop {_fmt_kpa(stop)} is below start {_fmt_kpa(start)}"
            )
        if with_count and count is None:
            raise SweepSpecError(
                f"grid item {item!r}: missing count: expected START:STOP:COUNT "
                "(e.g. p1=0:150kPa:16)"
            )
        if not with_count and count is not None:
            raise SweepSpecError(
                f"grid item {item!r}: a random design takes ranges START:STOP without a count"
            )
        out.append((ch, item, start, stop, count))
    return out


def parse_grid(text: str, chamber_names: Sequence[str]) -> tuple[GridAxis, ...]:
    """Parse a grid specification into axes.

    Parameters
    ----------
    text : str
        Comma-separated items ``CHAMBER=START:STOP:COUNT`` or ``CHAMBER=VALUE``; ``CHAMBER`` is
        a chamber name (case-insensitive) or a 1-based index; values carry a unit
        ``Pa``/``kPa``/``MPa`` (the unit of ``STOP`` also applies to ``START``; only ``0`` may
        go without a unit).
    chamber_names : sequence of str
        The robot's chamber names, in order.

    Returns
    -------
    tuple of GridAxis
        In the order written. Bounds are not checked here (see :class:`SweepSpec`).
    """
    axes = []
    for ch, _item, start, stop, count in _parse_items(text, chamber_names, with_count=True):
        assert count is not None
        values = np.linspace(start, stop, count) if count > 1 else np.array([start])
        axes.append(GridAxis(chamber=ch, values_pa=tuple(float(v) for v in values)))
    return tuple(axes)


def parse_ranges(text: str, chamber_names: Sequence[str]) -> tuple[PressureRange, ...]:
    """Parse the ranges of a random design, ``"p1=0:100kPa,p4=0:150kPa"`` (no counts)."""
    return tuple(
        PressureRange(chamber=ch, low_pa=start, high_pa=stop)
        for ch, _item, start, stop, _count in _parse_items(text, chamber_names, with_count=False)
    )


def parse_payloads(text: str | Sequence[float] | None) -> tuple[float, ...]:
    """Parse a payload list ``"0,0.1,0.2"`` [kg] (``None``: no payload, ``(0.0,)``)."""
    if text is None:
        return (0.0,)
    if isinstance(text, str):
        items = [s.strip() for s in text.split(",")]
        if not text.strip() or any(not s for s in items):
            raise SweepSpecError(
                f"payload_kg = {text!r}: expected comma-separated masses in kg, e.g. '0,0.1,0.2'"
            )
    else:
        items = list(text)
    out = []
    for s in items:
        try:
            v = float(s)
        except (TypeError, ValueError):
            raise SweepSpecError(
                f"payload_kg: {s!r} is not a mass: expected a number of kg (e.g. 0.1)"
            ) from None
        if not math.isfinite(v) or v < 0:
            raise SweepSpecError(f"payload_kg: {s!r} kg: expected a finite mass >= 0 kg")
        out.append(v)
    if len(set(out)) != len(out):
        raise SweepSpecError(f"payload_kg = {text!r}: a payload is repeated")
    return tuple(out)


def parse_models(
    text: str | Sequence[str], *, known: Sequence[str] | None = None
) -> tuple[str, ...]:
    """Parse a model list ``"rod,ph-eb"``; with ``known``, every name must be one of them."""
    items = (
        [s.strip().lower() for s in text.split(",")]
        if isinstance(text, str)
        else [str(s).strip().lower() for s in text]
    )
    if not items or any(not s for s in items):
        raise SweepSpecError(f"models = {text!r}: expected comma-separated names, e.g. 'rod,ph-eb'")
    for s in items:
        if not _MODEL_RE.match(s):
            raise SweepSpecError(
                f"models: {s!r} is not a model name (letters, digits, '-' and '_')"
            )
        if known is not None and s not in known:
            raise SweepSpecError(f"models: unknown model {s!r}: expected {', '.join(known)}")
    if len(set(items)) != len(items):
        raise SweepSpecError(f"models = {text!r}: a model is repeated")
    return tuple(items)
