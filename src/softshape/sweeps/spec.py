"""Sweep specifications: which samples (pressures and payloads) a sweep evaluates.

A :class:`SweepSpec` is an immutable, self-contained description of a sweep: the robot
description (its TOML text, so that workers on other machines need no file), the design (a
full-factorial grid or a seeded random design), the payloads, the models, the number of shape
points and the chunk size. It splits the samples into :class:`SampleChunk` objects with stable ids
``0 .. n_chunks - 1``; chunk ``k`` holds samples ``k * chunk_size`` up to the next chunk.

The design syntax (``"p1=0:150kPa:16,p4=0:150kPa:16"``) is parsed by
:mod:`softshape.sweeps.design`; chambers not named are at 0 Pa.

Sample order: a grid is enumerated in C order over the axes as written (the last axis fastest)
with the payload fastest of all; a random design draws its pressure vectors in blocks of
:data:`RANDOM_BLOCK` samples, block ``b`` from ``numpy.random.SeedSequence(seed,
spawn_key=(b,))``, so every sample depends only on ``(seed, sample index)``: the same whatever the
backend, the chunk size or the order the chunks run in. Each pressure vector is evaluated at
every payload (payload fastest).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w

from .._validation import as_int

if TYPE_CHECKING:  # pragma: no cover
    from ..models.robot import Robot
from .design import (
    GridAxis,
    PressureRange,
    SweepSpecError,
    _fmt_kpa,
    parse_grid,
    parse_models,
    parse_payloads,
    parse_ranges,
)

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_N_POINTS",
    "KNOWN_MODELS",
    "RANDOM_BLOCK",
    "GridAxis",
    "PressureRange",
    "SampleChunk",
    "SweepSpec",
    "SweepSpecError",
    "grid_spec",
    "parse_cli_options",
    "parse_grid",
    "parse_models",
    "parse_payloads",
    "parse_ranges",
    "random_spec",
    "robot_toml_text",
]

#: Samples per chunk (one task, one Parquet row group) unless given.
DEFAULT_CHUNK_SIZE = 512
#: Shape points recorded per model and sample unless given.
DEFAULT_N_POINTS = 21
#: Samples per random draw block (fixed: changing it changes every random design).
RANDOM_BLOCK = 1024
#: Models of ``Robot.forward``; the CLI accepts only these.
KNOWN_MODELS = ("rod", "ph-eb")
#: Version of the sweep description; part of the spec hash.
SPEC_VERSION = 1


@dataclass(frozen=True, eq=False)
class SampleChunk:
    """A chunk of consecutive samples of a sweep (one task, one Parquet row group).

    Attributes
    ----------
    chunk_id : int
        Stable id, ``0 .. n_chunks - 1``.
    start : int
        Index of the chunk's first sample in the sweep.
    pressures_pa : ndarray, shape (m, n_chambers)
        Chamber pressures [Pa], read-only.
    payload_kg : ndarray, shape (m,)
        Tip payload [kg], read-only.
    """

    chunk_id: int
    start: int
    pressures_pa: np.ndarray
    payload_kg: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.payload_kg.shape[0])

    @property
    def sample_index(self) -> np.ndarray:
        """Indices of the chunk's samples in the sweep, shape ``(m,)`` (int64)."""
        return np.arange(self.start, self.start + self.n_samples, dtype=np.int64)

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        return (
            f"SampleChunk(chunk_id={self.chunk_id}, start={self.start}, n_samples={self.n_samples})"
        )


def robot_toml_text(robot: str | Path) -> tuple[str, str]:
    """The description text of a robot and a display name.

    Parameters
    ----------
    robot : str or path
        A built-in robot name or the path of a robot description file (TOML).

    Returns
    -------
    (toml_text, name) : (str, str)
    """
    # robots and models import the mechanics (numba): loaded on first use, so that importing
    # the sweep machinery stays light
    from ..robots import builtin_robot_names, read_robot_text

    if not isinstance(robot, str | Path):
        raise SweepSpecError(
            f"robot = {type(robot).__name__}: expected a built-in robot name "
            f"({', '.join(builtin_robot_names())}) or the path of a robot file (.toml)"
        )
    rt = read_robot_text(robot)
    return rt.text, rt.name


_ROBOT_CACHE: dict[tuple[str, str], Any] = {}


def robot_from_toml(text: str, name: str = "<sweep>"):
    """Build (and cache per process) the :class:`~softshape.Robot` of a description text."""
    key = (text, name)
    robot = _ROBOT_CACHE.get(key)
    if robot is None:
        from ..models.robot import robot_from_dict
        from ..robots import RobotFileError

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise RobotFileError(f"{name}: not valid TOML: {exc}") from None
        robot = robot_from_dict(data, source=name)
        if len(_ROBOT_CACHE) > 16:
            _ROBOT_CACHE.clear()
        _ROBOT_CACHE[key] = robot
    return robot


# ----------------------------------------------------------------------------------------------
# the spec
# ----------------------------------------------------------------------------------------------
def _check_in_bounds(value: float, ch: int, names, bounds, what: str) -> None:
    lo, hi = bounds[ch]
    tol = 1e-9 * max(1.0, abs(hi))
    if value < lo - tol or value > hi + tol:
        raise SweepSpecError(
            f"{what}: pressure {_fmt_kpa(value)} for chamber {names[ch]} is outside its range "
            f"[{lo / 1e3:g}, {hi / 1e3:g}] kPa"
        )


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """What a sweep evaluates (immutable, self-contained, JSON-serialisable).

    Build one with :func:`grid_spec`, :func:`random_spec` or :func:`parse_cli_options`.

    Attributes
    ----------
    robot_name : str
        Built-in robot name or file path the robot came from (for messages and metadata).
    robot_toml : str
        The robot description text (workers rebuild the robot from it).
    chamber_names : tuple of str
        Chamber names, in the robot's order.
    bounds_pa : tuple of (float, float)
        Chamber pressure bounds [Pa].
    design : {"grid", "random"}
    axes : tuple of GridAxis
        Grid axes (grid design), in enumeration order (last fastest).
    ranges : tuple of PressureRange
        Pressure ranges of a random design; chambers not listed are at 0 Pa. Empty: every
        chamber over its full range.
    n_random : int
        Number of random pressure vectors (random design).
    seed : int
        Seed of the random design.
    payloads_kg : tuple of float
        Tip payloads [kg]; every pressure vector is evaluated at each.
    models : tuple of str
        Models to evaluate (``"rod"``, ``"ph-eb"``, ...).
    n_points : int
        Shape points recorded per model and sample (uniform in arc length, base to tip).
    chunk_size : int
        Samples per chunk.
    """

    robot_name: str
    robot_toml: str = field(repr=False)
    chamber_names: tuple[str, ...]
    bounds_pa: tuple[tuple[float, float], ...]
    design: str
    axes: tuple[GridAxis, ...] = ()
    ranges: tuple[PressureRange, ...] = ()
    n_random: int = 0
    seed: int = 0
    payloads_kg: tuple[float, ...] = (0.0,)
    models: tuple[str, ...] = ("rod",)
    n_points: int = DEFAULT_N_POINTS
    chunk_size: int = DEFAULT_CHUNK_SIZE

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        names = tuple(str(n) for n in self.chamber_names)
        set_(self, "chamber_names", names)
        nc = len(names)
        bounds = tuple((float(lo), float(hi)) for lo, hi in self.bounds_pa)
        if len(bounds) != nc:
            raise SweepSpecError(f"bounds_pa has {len(bounds)} entries for {nc} chamber(s)")
        set_(self, "bounds_pa", bounds)
        if self.design not in ("grid", "random"):
            raise SweepSpecError(f"design = {self.design!r}: expected 'grid' or 'random'")
        set_(self, "n_points", as_int(self.n_points, "n_points", minimum=2, error=SweepSpecError))
        set_(
            self,
            "chunk_size",
            as_int(self.chunk_size, "chunk_size", minimum=1, error=SweepSpecError),
        )
        set_(self, "payloads_kg", parse_payloads(tuple(self.payloads_kg)))
        set_(self, "models", parse_models(tuple(self.models)))
        axes = tuple(
            GridAxis(int(a.chamber), tuple(float(v) for v in a.values_pa)) for a in self.axes
        )
        ranges = tuple(
            PressureRange(int(r.chamber), float(r.low_pa), float(r.high_pa)) for r in self.ranges
        )
        set_(self, "axes", axes)
        set_(self, "ranges", ranges)
        if self.design == "grid":
            if ranges or self.n_random:
                raise SweepSpecError("a grid design takes axes, not ranges or n_random")
            if not axes:
                raise SweepSpecError("a grid design needs at least one axis (e.g. p1=0:150kPa:16)")
            used = [a.chamber for a in axes]
            if len(set(used)) != len(used):
                raise SweepSpecError("a chamber appears on two grid axes")
            for a in axes:
                if not 0 <= a.chamber < nc:
                    raise SweepSpecError(f"grid axis chamber index {a.chamber}: out of range")
                if not a.values_pa:
                    raise SweepSpecError(f"grid axis of chamber {names[a.chamber]} has no values")
                for v in a.values_pa:
                    _check_in_bounds(v, a.chamber, names, bounds, "grid")
            fixed = set(used)
        else:
            if axes:
                raise SweepSpecError("a random design takes ranges, not grid axes")
            set_(
                self,
                "n_random",
                as_int(self.n_random, "random", minimum=1, error=SweepSpecError),
            )
            set_(self, "seed", as_int(self.seed, "seed", minimum=0, error=SweepSpecError))
            used = [r.chamber for r in ranges]
            if len(set(used)) != len(used):
                raise SweepSpecError("a chamber appears in two random ranges")
            for r in ranges:
                if not 0 <= r.chamber < nc:
                    raise SweepSpecError(f"random range chamber index {r.chamber}: out of range")
                if r.high_pa < r.low_pa:
                    raise SweepSpecError(
                        f"random range of chamber {names[r.chamber]}: high {_fmt_kpa(r.high_pa)} "
                        f"below low {_fmt_kpa(r.low_pa)}"
                    )
                for v in (r.low_pa, r.high_pa):
                    _check_in_bounds(v, r.chamber, names, bounds, "random range")
            fixed = set(used) if ranges else set(range(nc))
        for ch in range(nc):
            if ch not in fixed:
                lo, hi = bounds[ch]
                if not lo <= 0.0 <= hi:
                    raise SweepSpecError(
                        f"chamber {names[ch]} is not in the sweep and its default 0 kPa is "
                        f"outside its range [{lo / 1e3:g}, {hi / 1e3:g}] kPa: give it a value "
                        f"(e.g. {names[ch].lower()}={lo / 1e3:g}kPa)"
                    )

    # -- sizes --------------------------------------------------------------------------------
    @property
    def n_chambers(self) -> int:
        return len(self.chamber_names)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Lengths of the grid axes (grid design; ``()`` for a random design)."""
        return tuple(len(a.values_pa) for a in self.axes)

    @property
    def n_pressures(self) -> int:
        """Number of distinct pressure vectors."""
        if self.design == "grid":
            return int(math.prod(self.grid_shape))
        return self.n_random

    @property
    def n_samples(self) -> int:
        """Number of samples: pressure vectors times payloads."""
        return self.n_pressures * len(self.payloads_kg)

    @property
    def n_chunks(self) -> int:
        return -(-self.n_samples // self.chunk_size)

    # -- samples ------------------------------------------------------------------------------
    def _random_pressures(self, j0: int, j1: int) -> np.ndarray:
        """Random pressure vectors ``j0 .. j1 - 1``, shape ``(j1 - j0, n_chambers)``."""
        nc = self.n_chambers
        if self.ranges:
            chans = [r.chamber for r in self.ranges]
            lo = np.array([r.low_pa for r in self.ranges])
            hi = np.array([r.high_pa for r in self.ranges])
        else:
            chans = list(range(nc))
            lo = np.array([b[0] for b in self.bounds_pa])
            hi = np.array([b[1] for b in self.bounds_pa])
        out = np.zeros((j1 - j0, nc))
        b0, b1 = j0 // RANDOM_BLOCK, (j1 - 1) // RANDOM_BLOCK
        for b in range(b0, b1 + 1):
            rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(b,)))
            u = rng.random((RANDOM_BLOCK, len(chans)))
            s0 = max(j0, b * RANDOM_BLOCK)
            s1 = min(j1, (b + 1) * RANDOM_BLOCK)
            rows = u[s0 - b * RANDOM_BLOCK : s1 - b * RANDOM_BLOCK]
            out[s0 - j0 : s1 - j0][:, chans] = lo + (hi - lo) * rows
        return out

    def samples(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        """Samples ``start .. stop - 1``.

        Returns
        -------
        pressures_pa : ndarray, shape (m, n_chambers)
            Chamber pressures [Pa].
        payload_kg : ndarray, shape (m,)
            Tip payloads [kg].
        """
        if not 0 <= start <= stop <= self.n_samples:
            raise SweepSpecError(
                f"samples {start}..{stop}: expected 0 <= start <= stop <= {self.n_samples}"
            )
        npay = len(self.payloads_kg)
        idx = np.arange(start, stop, dtype=np.int64)
        j = idx // npay
        payload = np.asarray(self.payloads_kg, dtype=float)[idx % npay]
        if stop == start:
            return np.zeros((0, self.n_chambers)), payload
        if self.design == "grid":
            out = np.zeros((stop - start, self.n_chambers))
            sub = np.unravel_index(j, self.grid_shape)
            for a, k in zip(self.axes, sub, strict=True):
                out[:, a.chamber] = np.asarray(a.values_pa)[k]
        else:
            j0, j1 = int(j[0]), int(j[-1]) + 1
            out = self._random_pressures(j0, j1)[j - j0]
        return out, payload

    def chunk(self, chunk_id: int) -> SampleChunk:
        """Chunk ``chunk_id`` (``0 <= chunk_id < n_chunks``)."""
        chunk_id = as_int(
            chunk_id, "chunk_id", minimum=0, maximum=self.n_chunks - 1, error=SweepSpecError
        )
        start = int(chunk_id) * self.chunk_size
        stop = min(start + self.chunk_size, self.n_samples)
        p, m = self.samples(start, stop)
        p.setflags(write=False)
        m.setflags(write=False)
        return SampleChunk(chunk_id=int(chunk_id), start=start, pressures_pa=p, payload_kg=m)

    def chunks(self, ids: Sequence[int] | None = None) -> Iterator[SampleChunk]:
        """The chunks ``ids`` (default all), lazily."""
        for k in range(self.n_chunks) if ids is None else ids:
            yield self.chunk(k)

    # -- serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible description (floats exact)."""
        return {
            "spec_version": SPEC_VERSION,
            "robot_name": self.robot_name,
            "robot_toml": self.robot_toml,
            "chamber_names": list(self.chamber_names),
            "bounds_pa": [list(b) for b in self.bounds_pa],
            "design": self.design,
            "axes": [{"chamber": a.chamber, "values_pa": list(a.values_pa)} for a in self.axes],
            "ranges": [
                {"chamber": r.chamber, "low_pa": r.low_pa, "high_pa": r.high_pa}
                for r in self.ranges
            ],
            "n_random": self.n_random,
            "seed": self.seed,
            "payloads_kg": list(self.payloads_kg),
            "models": list(self.models),
            "n_points": self.n_points,
            "chunk_size": self.chunk_size,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SweepSpec:
        """Inverse of :meth:`to_dict`."""
        if d.get("spec_version") != SPEC_VERSION:
            raise SweepSpecError(
                f"sweep spec version {d.get('spec_version')!r}: this softshape reads version "
                f"{SPEC_VERSION}"
            )
        return cls(
            robot_name=d["robot_name"],
            robot_toml=d["robot_toml"],
            chamber_names=tuple(d["chamber_names"]),
            bounds_pa=tuple(tuple(b) for b in d["bounds_pa"]),
            design=d["design"],
            axes=tuple(GridAxis(a["chamber"], tuple(a["values_pa"])) for a in d["axes"]),
            ranges=tuple(
                PressureRange(r["chamber"], r["low_pa"], r["high_pa"]) for r in d["ranges"]
            ),
            n_random=d["n_random"],
            seed=d["seed"],
            payloads_kg=tuple(d["payloads_kg"]),
            models=tuple(d["models"]),
            n_points=d["n_points"],
            chunk_size=d["chunk_size"],
        )

    def spec_hash(self, extra: Mapping[str, Any] | None = None) -> str:
        """SHA-256 (hex) of the canonical JSON of the spec (and ``extra``, e.g. the evaluator)."""
        d = self.to_dict()
        if extra:
            d = {**d, "extra": dict(extra)}
        text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def robot(self):
        """The :class:`~softshape.Robot` (built from :attr:`robot_toml`, cached)."""
        return robot_from_toml(self.robot_toml, self.robot_name)

    def describe(self) -> str:
        """One line for people, e.g. ``grid 16 x 16 x 3 payloads = 768 samples (2 chunks)``."""
        if self.design == "grid":
            d = "grid " + " x ".join(
                f"{self.chamber_names[a.chamber]}[{len(a.values_pa)}]" for a in self.axes
            )
        else:
            d = f"random {self.n_random} (seed {self.seed})"
        return (
            f"{self.robot_name}: {d} x {len(self.payloads_kg)} payload(s) = "
            f"{self.n_samples} samples in {self.n_chunks} chunk(s); models "
            f"{', '.join(self.models)}"
        )


# ----------------------------------------------------------------------------------------------
# constructors
# ----------------------------------------------------------------------------------------------
def _robot_description(robot: str | Path | Robot) -> tuple[str, str]:
    """``(toml_text, name)`` of a robot given by name, file or object."""
    from ..robots import RobotDescription, robot_data

    if isinstance(robot, RobotDescription):
        return tomli_w.dumps(robot_data(robot)), robot.name
    return robot_toml_text(robot)


def _spec(
    robot: str | Path | Robot,
    *,
    design: str,
    design_fields: Callable[[tuple[str, ...]], dict[str, Any]],
    payloads_kg: str | Sequence[float] | None,
    models: str | Sequence[str],
    n_points: int,
    chunk_size: int,
) -> SweepSpec:
    """The spec of ``robot``; ``design_fields(chamber_names)`` parses the design's fields."""
    text, name = _robot_description(robot)
    r = robot_from_toml(text, name)
    names = tuple(c.name for c in r.chambers)
    if not names:
        raise SweepSpecError(f"robot {name!r} has no chambers: nothing to sweep")
    return SweepSpec(
        robot_name=name,
        robot_toml=text,
        chamber_names=names,
        bounds_pa=tuple((float(lo), float(hi)) for lo, hi in r.pressure_bounds_pa),
        design=design,
        **design_fields(names),
        payloads_kg=parse_payloads(payloads_kg),
        models=parse_models(models),
        n_points=n_points,
        chunk_size=chunk_size,
    )


def grid_spec(
    robot: str | Path | Robot,
    grid: str,
    *,
    payloads_kg: str | Sequence[float] | None = None,
    models: str | Sequence[str] = ("rod",),
    n_points: int = DEFAULT_N_POINTS,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> SweepSpec:
    """A full-factorial grid sweep.

    Parameters
    ----------
    robot : str, path or Robot
        Built-in robot name, robot file, or a :class:`~softshape.Robot` (e.g. a
        ``robot.scaled(...)`` copy; its description is stored in the spec).
    grid : str
        Grid specification (see :func:`parse_grid`), e.g. ``"p1=0:150kPa:16,p4=0:150kPa:16"``.
    payloads_kg : str or sequence of float, optional
        Tip payloads [kg], e.g. ``"0,0.1,0.2"``; default ``(0,)``.
    models : str or sequence of str
        Models, e.g. ``"rod,ph-eb"``.
    n_points, chunk_size : int
        Shape points per model and sample; samples per chunk.
    """
    return _spec(
        robot,
        design="grid",
        design_fields=lambda names: {"axes": parse_grid(grid, names)},
        payloads_kg=payloads_kg,
        models=models,
        n_points=n_points,
        chunk_size=chunk_size,
    )


def random_spec(
    robot: str | Path | Robot,
    n: int,
    *,
    seed: int = 0,
    ranges: str | None = None,
    payloads_kg: str | Sequence[float] | None = None,
    models: str | Sequence[str] = ("rod",),
    n_points: int = DEFAULT_N_POINTS,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> SweepSpec:
    """A seeded random design: ``n`` pressure vectors uniform within the chambers' bounds.

    Parameters
    ----------
    robot : str, path or Robot
        As for :func:`grid_spec`.
    n : int
        Number of pressure vectors (each evaluated at every payload).
    seed : int
        Seed (>= 0); the samples depend only on the seed and their index.
    ranges : str, optional
        Restrict the design to some chambers and ranges, ``"p1=0:100kPa,p4=0:150kPa"`` (other
        chambers at 0 Pa). Default: every chamber over its full range.
    payloads_kg, models, n_points, chunk_size :
        As for :func:`grid_spec`.
    """
    return _spec(
        robot,
        design="random",
        design_fields=lambda names: {
            "ranges": parse_ranges(ranges, names) if ranges is not None else (),
            "n_random": n,
            "seed": seed,
        },
        payloads_kg=payloads_kg,
        models=models,
        n_points=n_points,
        chunk_size=chunk_size,
    )


def parse_cli_options(
    robot: str | Path | Robot,
    *,
    grid: str | None = None,
    random: int | None = None,
    seed: int = 0,
    payload_kg: str | None = None,
    models: str = "rod",
    n_points: int = DEFAULT_N_POINTS,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> SweepSpec:
    """The :class:`SweepSpec` of the ``softshape sweep`` options (the CLI is a thin layer).

    ``--grid`` alone: a grid. ``--random N`` (with ``--seed``): a random design over every
    chamber's range, or, with ``--grid "p1=0:100kPa,..."`` (ranges without counts), over those
    ranges only. Models must be among :data:`KNOWN_MODELS`.
    """
    mods = parse_models(models, known=KNOWN_MODELS)
    if random is None:
        if grid is None:
            raise SweepSpecError(
                "no design: give --grid (e.g. 'p1=0:150kPa:16,p4=0:150kPa:16') or --random N"
            )
        return grid_spec(
            robot,
            grid,
            payloads_kg=payload_kg,
            models=mods,
            n_points=n_points,
            chunk_size=chunk_size,
        )
    return random_spec(
        robot,
        random,
        seed=seed,
        ranges=grid,
        payloads_kg=payload_kg,
        models=mods,
        n_points=n_points,
        chunk_size=chunk_size,
    )
