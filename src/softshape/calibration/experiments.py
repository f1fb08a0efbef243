"""Calibration experiments: chamber pressures, payload and measured marker positions.

An *experiment* is one static pose of the robot: the chamber pressures, an optional payload at
the tip and the measured world-frame positions of markers that sit at known arc lengths along
the robot (NaN for a marker the cameras did not see). :func:`load_experiments` reads a folder
of them (the layout is in ``docs/calibration.md``)::

    runs/
      experiments.csv    id, p1_kpa, ..., pn_kpa [, payload_kg] [, markers_file] [, notes]
      markers.csv        id, marker, s_mm, x_mm, y_mm, z_mm        (plain marker positions)
      markers.toml       marker arc lengths and Motive-to-world transform (Motive takes)
      take_001.csv ...   OptiTrack Motive CSV exports named in ``markers_file``

Units are in the column names (``_pa`` / ``_kpa``, ``_m`` / ``_mm``); inside, everything is SI.
"""

from __future__ import annotations

import csv
import math
import re
import tomllib
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float, readonly
from ..io._csv import read_csv_table
from ..io.motive import Y_UP_TO_Z_UP, read_motive_csv, rotation_matrix
from ..models.robot import Robot

__all__ = [
    "CalibrationWarning",
    "Experiment",
    "ExperimentSet",
    "check_experiments",
    "load_experiments",
    "write_experiments",
]

_LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
_PRESSURE_UNITS = {"pa": 1.0, "kpa": 1e3}
_FRAME_REDUCTIONS = ("mean", "median", "first", "last")


class CalibrationWarning(UserWarning):
    """Data were skipped (occluded markers, rejected experiments) or a fit is doubtful."""


# ---------------------------------------------------------------------------------------------
# one experiment
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Experiment:
    """One measured static pose of a robot.

    Parameters
    ----------
    id : str
        Name of the experiment (unique within a data set).
    pressures_pa : array_like, shape (n_chambers,)
        Chamber gauge pressures [Pa], in the robot's chamber order.
    marker_s_m : array_like, shape (M,)
        Arc lengths of the markers along the robot, from the clamped base [m].
    marker_positions_m : array_like, shape (M, 3)
        Measured marker positions in the robot's world frame [m]; a row with a NaN is an
        occluded marker (the whole row is then set to NaN).
    payload_kg : float, optional
        Point mass hanging at the tip [kg], pulled by the robot's default gravity. Default 0.
    marker_names : sequence of str, optional
        Marker names (default ``M1, M2, ...``).
    source : str, optional
        Where the data came from (file and line), for messages.

    Attributes
    ----------
    visible : ndarray of bool, shape (M,)
        Markers with a measured position.
    """

    id: str
    pressures_pa: np.ndarray
    marker_s_m: np.ndarray
    marker_positions_m: np.ndarray
    payload_kg: float = 0.0
    marker_names: tuple[str, ...] = ()
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        eid = str(self.id)
        set_(self, "id", eid)
        what = f"experiment {eid!r}"
        p = as_array(self.pressures_pa, f"{what}: pressures_pa", unit="Pa").reshape(-1)
        set_(self, "pressures_pa", readonly(p))
        s = as_array(self.marker_s_m, f"{what}: marker_s_m", unit="m")
        if s.ndim != 1 or s.size == 0:
            raise SoftshapeError(
                f"{what}: marker_s_m [m] has shape {s.shape}: expected (M,) with M >= 1 "
                "marker arc lengths"
            )
        if np.any(s < 0):
            raise SoftshapeError(
                f"{what}: marker_s_m [m] = {s.tolist()}: arc lengths are measured from the "
                "clamped base and cannot be negative"
            )
        set_(self, "marker_s_m", readonly(s))
        try:
            x = np.array(self.marker_positions_m, dtype=np.float64)
        except (TypeError, ValueError):
            raise SoftshapeError(
                f"{what}: marker_positions_m [m] = {self.marker_positions_m!r}: expected numbers"
            ) from None
        if x.shape != (s.size, 3):
            raise SoftshapeError(
                f"{what}: marker_positions_m [m] has shape {x.shape}: expected ({s.size}, 3), "
                "one position per marker arc length"
            )
        if np.any(np.isinf(x)):
            raise SoftshapeError(
                f"{what}: marker_positions_m [m] contains infinite values (use NaN for an "
                "occluded marker)"
            )
        x[~np.all(np.isfinite(x), axis=1)] = np.nan
        set_(self, "marker_positions_m", readonly(x))
        set_(
            self,
            "payload_kg",
            as_finite_float(self.payload_kg, f"{what}: payload_kg", unit="kg", nonnegative=True),
        )
        names = tuple(str(n) for n in self.marker_names) or tuple(
            f"M{i + 1}" for i in range(s.size)
        )
        if len(names) != s.size:
            raise SoftshapeError(f"{what}: {len(names)} marker name(s) for {s.size} marker(s)")
        if len(set(names)) != len(names):
            raise SoftshapeError(f"{what}: marker names {list(names)} are not unique")
        set_(self, "marker_names", names)

    @property
    def n_markers(self) -> int:
        """Number of markers ``M`` (visible or not)."""
        return int(self.marker_s_m.size)

    @property
    def visible(self) -> np.ndarray:
        """Markers with a measured position, shape ``(M,)``."""
        return np.all(np.isfinite(self.marker_positions_m), axis=1)

    @property
    def n_visible(self) -> int:
        """Number of markers with a measured position."""
        return int(np.count_nonzero(self.visible))

    def describe(self) -> str:
        """``experiment 'id' (source)`` for messages."""
        return f"experiment {self.id!r}" + (f" ({self.source})" if self.source else "")


# ---------------------------------------------------------------------------------------------
# a set of experiments
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ExperimentSet(Sequence):
    """The valid experiments of a data set, with what was left out and why.

    Behaves as a sequence of :class:`Experiment`.

    Attributes
    ----------
    experiments : tuple of Experiment
        The experiments kept.
    rejected : tuple of str
        One message per experiment left out (pressures outside the bounds, no visible marker,
        marker beyond the tip...).
    folder : str
        Folder the data were read from (``""`` for data built in Python).
    """

    experiments: tuple[Experiment, ...]
    rejected: tuple[str, ...] = ()
    folder: str = ""

    def __len__(self) -> int:
        return len(self.experiments)

    def __iter__(self) -> Iterator[Experiment]:
        return iter(self.experiments)

    def __getitem__(self, i):  # type: ignore[override]
        return self.experiments[i]

    @property
    def n_markers(self) -> int:
        """Number of marker observations (visible or not)."""
        return sum(e.n_markers for e in self.experiments)

    @property
    def n_occluded(self) -> int:
        """Number of occluded marker observations (skipped by the fit)."""
        return sum(e.n_markers - e.n_visible for e in self.experiments)


def check_experiments(
    robot: Robot, experiments: Sequence[Experiment], *, skip_invalid: bool = False
) -> ExperimentSet:
    """Check experiments against a robot: pressures in bounds, markers on the robot.

    Parameters
    ----------
    robot : Robot
    experiments : sequence of Experiment
    skip_invalid : bool, optional
        ``False`` (default): raise on the first invalid experiment. ``True``: leave invalid
        experiments out, with one :class:`CalibrationWarning` and one ``rejected`` message each.

    Returns
    -------
    ExperimentSet
        Carries over the ``rejected`` messages and ``folder`` of an :class:`ExperimentSet`.

    Raises
    ------
    SoftshapeError
        An invalid experiment (``skip_invalid=False``), duplicate ids, or not an Experiment.
    """
    prior: tuple[str, ...] = ()
    folder = ""
    if isinstance(experiments, ExperimentSet):
        prior, folder = experiments.rejected, experiments.folder
        experiments = experiments.experiments
    kept: list[Experiment] = []
    rejected: list[str] = list(prior)
    seen: set[str] = set()
    L = robot.length_m
    for i, e in enumerate(experiments):
        if not isinstance(e, Experiment):
            raise SoftshapeError(
                f"experiments[{i}] = {type(e).__name__}: expected a "
                "softshape.calibration.Experiment"
            )
        if e.id in seen:
            raise SoftshapeError(f"experiment id {e.id!r} appears more than once")
        seen.add(e.id)
        problem = None
        try:
            robot.check_pressures(e.pressures_pa, name="pressures_pa")
        except SoftshapeError as exc:
            problem = f"pressures out of range: {exc}"
        if problem is None and np.any(e.marker_s_m > L * (1 + 1e-9)):
            j = int(np.argmax(e.marker_s_m))
            problem = (
                f"marker {e.marker_names[j]!r} at s = {e.marker_s_m[j] * 1e3:.6g} mm lies "
                f"beyond the tip of robot {robot.name!r} (L = {L * 1e3:.6g} mm)"
            )
        if problem is None and e.n_visible == 0:
            problem = "no visible marker (every marker occluded)"
        if problem is None:
            kept.append(e)
            continue
        msg = f"{e.describe()}: {problem}"
        if not skip_invalid:
            raise SoftshapeError(msg)
        warnings.warn(f"{msg}; experiment skipped", CalibrationWarning, stacklevel=2)
        rejected.append(msg)
    return ExperimentSet(experiments=tuple(kept), rejected=tuple(rejected), folder=folder)


# ---------------------------------------------------------------------------------------------
# reading a folder
# ---------------------------------------------------------------------------------------------
def _read_csv(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header (stripped, lower case) and data rows with their line numbers; skips blank and
    ``#`` comment lines."""
    t = read_csv_table(path, unique_columns=True)
    return list(t.header), [(k, list(r)) for k, r in zip(t.lines, t.rows, strict=True)]


def _number(text: str, *, where: str, column: str, unit: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise SoftshapeError(
            f"{where}: column {column!r} = {text!r}: expected a number ({unit})"
        ) from None
    if not math.isfinite(v):
        raise SoftshapeError(f"{where}: column {column!r} = {text!r}: expected a finite number")
    return v


def _length_column(header: list[str], stem: str, path: Path) -> tuple[int, float, str]:
    hits = [(i, h) for i, h in enumerate(header) if h in (f"{stem}_m", f"{stem}_mm")]
    if len(hits) != 1:
        raise SoftshapeError(
            f"{path}: expected exactly one column {stem}_mm or {stem}_m (found "
            f"{[h for _, h in hits] or 'none'}; columns: {header})"
        )
    i, h = hits[0]
    return i, _LENGTH_UNITS[h.rsplit("_", 1)[1]], h


def _parse_experiments_csv(path: Path, robot: Robot) -> list[dict[str, Any]]:
    header, rows = _read_csv(path)
    nc = robot.n_chambers
    if "id" not in header:
        raise SoftshapeError(f"{path}: missing column 'id' (columns: {header})")
    pcols: dict[int, tuple[int, float, str]] = {}
    other = {"id", "payload_kg", "markers_file", "notes"}
    for i, h in enumerate(header):
        m = re.fullmatch(r"p(\d+)_(pa|kpa)", h)
        if m:
            k = int(m.group(1))
            if k in pcols:
                raise SoftshapeError(
                    f"{path}: pressure of chamber {k} given twice ({pcols[k][2]!r}, {h!r})"
                )
            pcols[k] = (i, _PRESSURE_UNITS[m.group(2)], h)
        elif h not in other:
            raise SoftshapeError(
                f"{path}: unknown column {h!r}; expected id, p1_kpa ... p{nc}_kpa (or _pa), "
                "payload_kg, markers_file, notes"
            )
    want = set(range(1, nc + 1))
    if set(pcols) != want:
        missing = sorted(want - set(pcols))
        extra = sorted(set(pcols) - want)
        raise SoftshapeError(
            f"{path}: robot {robot.name!r} has {nc} chamber(s): expected columns p1_kpa ... "
            f"p{nc}_kpa (or _pa); missing {[f'p{k}' for k in missing]}, extra "
            f"{[f'p{k}' for k in extra]}"
        )
    out = []
    ids: set[str] = set()
    for line, row in rows:
        where = f"{path}, line {line}"
        if len(row) > len(header) and any(c for c in row[len(header) :]):
            raise SoftshapeError(f"{where}: {len(row)} cells, the header has {len(header)}")
        row = row + [""] * (len(header) - len(row))
        rec = dict(zip(header, row, strict=False))
        eid = rec["id"]
        if not eid:
            raise SoftshapeError(f"{where}: empty experiment id")
        if eid in ids:
            raise SoftshapeError(f"{where}: experiment id {eid!r} appears more than once")
        ids.add(eid)
        p = np.empty(nc)
        for k in range(1, nc + 1):
            i, scale, h = pcols[k]
            unit = "kPa" if scale == 1e3 else "Pa"
            p[k - 1] = (
                _number(row[i], where=f"{where} (experiment {eid!r})", column=h, unit=unit) * scale
            )
        payload = 0.0
        if rec.get("payload_kg", ""):
            payload = _number(
                rec["payload_kg"],
                where=f"{where} (experiment {eid!r})",
                column="payload_kg",
                unit="kg",
            )
            if payload < 0:
                raise SoftshapeError(
                    f"{where} (experiment {eid!r}): payload_kg = {payload} kg: expected a "
                    "non-negative mass"
                )
        out.append(
            {
                "id": eid,
                "pressures_pa": p,
                "payload_kg": payload,
                "markers_file": rec.get("markers_file", ""),
                "source": where,
            }
        )
    if not out:
        raise SoftshapeError(f"{path}: no experiments (only a header)")
    return out


def _parse_markers_csv(path: Path, ids: set[str]) -> dict[str, list[tuple[str, float, list]]]:
    header, rows = _read_csv(path)
    for req in ("id", "marker"):
        if req not in header:
            raise SoftshapeError(f"{path}: missing column {req!r} (columns: {header})")
    cols = {stem: _length_column(header, stem, path) for stem in ("s", "x", "y", "z")}
    known = {"id", "marker", "notes"} | {c[2] for c in cols.values()}
    for h in header:
        if h not in known:
            raise SoftshapeError(
                f"{path}: unknown column {h!r}; expected id, marker, s_mm, x_mm, y_mm, z_mm "
                "(or _m), notes"
            )
    i_id, i_mk = header.index("id"), header.index("marker")
    out: dict[str, list[tuple[str, float, list]]] = {}
    for line, row in rows:
        where = f"{path}, line {line}"
        row = row + [""] * (len(header) - len(row))
        eid, mk = row[i_id], row[i_mk]
        if eid not in ids:
            raise SoftshapeError(f"{where}: experiment id {eid!r} is not in experiments.csv")
        if not mk:
            raise SoftshapeError(f"{where}: empty marker name")
        i, scale, h = cols["s"]
        if row[i] == "":
            raise SoftshapeError(
                f"{where}: marker {mk!r} has no arc length {h!r} (only positions may be blank)"
            )
        s = _number(row[i], where=where, column=h, unit=h.rsplit("_", 1)[1]) * scale
        xyz = []
        for stem in ("x", "y", "z"):
            i, scale, h = cols[stem]
            xyz.append(
                math.nan
                if row[i] == ""
                else _number(row[i], where=where, column=h, unit=h.rsplit("_", 1)[1]) * scale
            )
        lst = out.setdefault(eid, [])
        if any(m == mk for m, _, _ in lst):
            raise SoftshapeError(f"{where}: marker {mk!r} of experiment {eid!r} given twice")
        lst.append((mk, s, xyz))
    return out


@dataclass(frozen=True)
class _MotiveSetup:
    names: tuple[str, ...]
    s_m: np.ndarray
    rotation: np.ndarray
    translation_m: np.ndarray
    up_axis: str
    frames: str
    types: tuple[str, ...] = ("Marker",)


def _parse_markers_toml(path: Path) -> _MotiveSetup:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise SoftshapeError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SoftshapeError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"motive", "marker"}
    if unknown:
        raise SoftshapeError(
            f"{path}: unknown key(s) {sorted(unknown)}; expected [motive] and [[marker]]"
        )
    mot = data.get("motive", {})
    if not isinstance(mot, dict):
        raise SoftshapeError(f"{path}: 'motive' must be a table [motive]")
    unknown = set(mot) - {
        "rotation",
        "rotation_wxyz",
        "translation_m",
        "translation_mm",
        "up_axis",
        "frames",
        "types",
    }
    if unknown:
        raise SoftshapeError(
            f"{path}: unknown key(s) {sorted(unknown)} in [motive]; expected rotation (or "
            "rotation_wxyz), translation_m (or translation_mm), up_axis, frames, types"
        )
    if "rotation" in mot and "rotation_wxyz" in mot:
        raise SoftshapeError(f"{path}: [motive] gives both rotation and rotation_wxyz")
    rot_spec: Any = mot.get("rotation", mot.get("rotation_wxyz", "identity"))
    if isinstance(rot_spec, str):
        named = {"identity": np.eye(3), "y-up-to-z-up": Y_UP_TO_Z_UP}
        if rot_spec.lower() not in named:
            raise SoftshapeError(
                f"{path}: [motive] rotation = {rot_spec!r}: expected 'identity', 'y-up-to-z-up', "
                "a 3x3 matrix (rows) or rotation_wxyz = [w, x, y, z]"
            )
        rot = np.array(named[rot_spec.lower()], dtype=float)
    else:
        key = "rotation" if "rotation" in mot else "rotation_wxyz"
        rot = rotation_matrix(rot_spec, name=f"{path}: [motive] {key}")
    if "translation_m" in mot and "translation_mm" in mot:
        raise SoftshapeError(f"{path}: [motive] gives both translation_m and translation_mm")
    if "translation_mm" in mot:
        t = (
            as_array(
                mot["translation_mm"], f"{path}: [motive] translation_mm", shape=(3,), unit="mm"
            )
            * 1e-3
        )
    else:
        t = as_array(
            mot.get("translation_m", [0.0, 0.0, 0.0]),
            f"{path}: [motive] translation_m",
            shape=(3,),
            unit="m",
        )
    frames = str(mot.get("frames", "mean")).lower()
    if frames not in _FRAME_REDUCTIONS:
        raise SoftshapeError(
            f"{path}: [motive] frames = {frames!r}: expected one of {list(_FRAME_REDUCTIONS)}"
        )
    up = str(mot.get("up_axis", "Y"))
    types = mot.get("types", ["Marker"])
    if isinstance(types, str):
        types = [types]
    if (
        not isinstance(types, list)
        or not types
        or not all(isinstance(t, str) and t.strip() for t in types)
    ):
        raise SoftshapeError(
            f"{path}: [motive] types = {types!r}: expected Motive column types, e.g. "
            '["Marker"] or ["Rigid Body Marker"]'
        )
    markers = data.get("marker", [])
    if not isinstance(markers, list) or not markers:
        raise SoftshapeError(
            f"{path}: no [[marker]] entries: give each marker's name and arc length, e.g. "
            '[[marker]] name = "M1", s_mm = 30'
        )
    names, s_vals = [], []
    for j, m in enumerate(markers, start=1):
        if not isinstance(m, dict) or "name" not in m:
            raise SoftshapeError(f"{path}: marker[{j}] needs a name")
        unknown = set(m) - {"name", "s_m", "s_mm"}
        if unknown:
            raise SoftshapeError(
                f"{path}: marker[{j}] has unknown key(s) {sorted(unknown)}; expected name and "
                "s_mm (or s_m)"
            )
        if ("s_m" in m) == ("s_mm" in m):
            raise SoftshapeError(
                f"{path}: marker[{j}] ({m['name']!r}) needs exactly one of s_mm, s_m"
            )
        s = (
            as_finite_float(m["s_m"], f"{path}: marker[{j}].s_m", unit="m")
            if "s_m" in m
            else as_finite_float(m["s_mm"], f"{path}: marker[{j}].s_mm", unit="mm") * 1e-3
        )
        names.append(str(m["name"]))
        s_vals.append(s)
    if len(set(names)) != len(names):
        raise SoftshapeError(f"{path}: marker names {names} are not unique")
    return _MotiveSetup(
        names=tuple(names),
        s_m=np.array(s_vals),
        rotation=rot,
        translation_m=t,
        up_axis=up,
        frames=frames,
        types=tuple(t.strip() for t in types),
    )


def _reduce_frames(p: np.ndarray, how: str) -> np.ndarray:
    """One position per marker from a take ``(F, M, 3)``: NaN where never visible."""
    vis = np.all(np.isfinite(p), axis=-1)
    out = np.full(p.shape[1:], np.nan)
    for j in range(p.shape[1]):
        rows = p[vis[:, j], j]
        if rows.shape[0] == 0:
            continue
        if how == "mean":
            out[j] = rows.mean(axis=0)
        elif how == "median":
            out[j] = np.median(rows, axis=0)
        elif how == "first":
            out[j] = rows[0]
        else:
            out[j] = rows[-1]
    return out


def load_experiments(
    folder: str | Path,
    robot: Robot,
    *,
    skip_invalid: bool = False,
    motive_types: tuple[str, ...] | None = None,
) -> ExperimentSet:
    """Read a folder of calibration experiments (layout in ``docs/calibration.md``).

    Parameters
    ----------
    folder : str or Path
        Folder holding ``experiments.csv`` and ``markers.csv`` and/or ``markers.toml`` with
        the Motive takes named in the ``markers_file`` column.
    robot : Robot
        The robot measured (its chamber count and bounds, its length).
    skip_invalid : bool, optional
        Leave out experiments with pressures outside the chambers' bounds, markers beyond the
        tip or no visible marker (reported in ``rejected`` and as
        :class:`CalibrationWarning`) instead of raising. Default False.
    motive_types : tuple of str, optional
        Motive column types read from the takes (e.g. ``("Rigid Body Marker",)``); default
        the ``types`` of ``markers.toml``'s ``[motive]`` table, else ``("Marker",)``.

    Returns
    -------
    ExperimentSet
        The experiments in file order. Occluded markers (blank cells) are NaN rows.

    Raises
    ------
    SoftshapeError
        Missing files or columns, bad numbers (the message names the file, line and column),
        unknown experiment ids or markers; an invalid experiment unless ``skip_invalid``.
    """
    if not isinstance(robot, Robot):
        raise SoftshapeError(f"robot = {type(robot).__name__}: expected a softshape Robot")
    root = Path(folder)
    if not root.is_dir():
        raise SoftshapeError(f"data folder {str(root)!r}: no such directory")
    exp_path = root / "experiments.csv"
    if not exp_path.is_file():
        raise SoftshapeError(
            f"data folder {str(root)!r}: missing experiments.csv (one row per experiment: id, "
            "p1_kpa ... pn_kpa, payload_kg, markers_file)"
        )
    recs = _parse_experiments_csv(exp_path, robot)
    ids = {r["id"] for r in recs}
    plain: dict[str, list] = {}
    mk_csv = root / "markers.csv"
    if mk_csv.is_file():
        plain = _parse_markers_csv(mk_csv, ids)
    motive: _MotiveSetup | None = None
    mk_toml = root / "markers.toml"
    if any(r["markers_file"] for r in recs):
        if not mk_toml.is_file():
            raise SoftshapeError(
                f"{exp_path}: experiments name Motive files (markers_file) but "
                f"{mk_toml} is missing (marker arc lengths and the Motive-to-world rotation)"
            )
        motive = _parse_markers_toml(mk_toml)
    experiments = []
    for r in recs:
        eid = r["id"]
        if r["markers_file"] and eid in plain:
            raise SoftshapeError(
                f"{r['source']}: experiment {eid!r} has both a markers_file and rows in "
                f"{mk_csv}: give one"
            )
        if r["markers_file"]:
            assert motive is not None
            take_path = root / r["markers_file"]
            if not take_path.is_file():
                raise SoftshapeError(
                    f"{r['source']}: markers_file {r['markers_file']!r} of experiment {eid!r}: "
                    f"no such file in {str(root)!r}"
                )
            take = read_motive_csv(
                take_path,
                markers=motive.names,
                up_axis=motive.up_axis,
                types=motive.types if motive_types is None else motive_types,
            )
            take = take.transformed(motive.rotation, motive.translation_m)
            pos = _reduce_frames(take.positions_m, motive.frames)
            experiments.append(
                Experiment(
                    id=eid,
                    pressures_pa=r["pressures_pa"],
                    payload_kg=r["payload_kg"],
                    marker_s_m=motive.s_m,
                    marker_positions_m=pos,
                    marker_names=motive.names,
                    source=f"{r['source']}; {take_path}",
                )
            )
        elif eid in plain:
            rows = plain[eid]
            experiments.append(
                Experiment(
                    id=eid,
                    pressures_pa=r["pressures_pa"],
                    payload_kg=r["payload_kg"],
                    marker_s_m=[s for _, s, _ in rows],
                    marker_positions_m=[xyz for _, _, xyz in rows],
                    marker_names=[m for m, _, _ in rows],
                    source=r["source"],
                )
            )
        else:
            where = str(mk_csv) if mk_csv.is_file() else "markers.csv (missing)"
            raise SoftshapeError(
                f"{r['source']}: experiment {eid!r} has no markers: no rows in {where} and no "
                "markers_file"
            )
    checked = check_experiments(robot, experiments, skip_invalid=skip_invalid)
    return ExperimentSet(
        experiments=checked.experiments, rejected=checked.rejected, folder=str(root)
    )


def write_experiments(
    folder: str | Path, experiments: Sequence[Experiment], *, unit: str = "mm"
) -> Path:
    """Write experiments as ``experiments.csv`` + ``markers.csv`` (the plain layout).

    Parameters
    ----------
    folder : str or Path
        Created if needed; existing files of these names are replaced.
    experiments : sequence of Experiment
    unit : {"mm", "m"}
        Length unit of ``markers.csv`` (pressures are written in kPa).

    Returns
    -------
    Path
        The folder.
    """
    if unit not in _LENGTH_UNITS:
        raise SoftshapeError(f"unit = {unit!r}: expected 'mm' or 'm'")
    exps = list(experiments)
    if not exps:
        raise SoftshapeError("experiments: nothing to write (empty)")
    nc = exps[0].pressures_pa.size
    for e in exps:
        if e.pressures_pa.size != nc:
            raise SoftshapeError(
                f"{e.describe()}: {e.pressures_pa.size} pressures, the first experiment has {nc}"
            )
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    scale = 1.0 / _LENGTH_UNITS[unit]
    with open(root / "experiments.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["id", *[f"p{k + 1}_kpa" for k in range(nc)], "payload_kg"])
        for e in exps:
            w.writerow([e.id, *[repr(float(p) / 1e3) for p in e.pressures_pa], repr(e.payload_kg)])
    with open(root / "markers.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["id", "marker", f"s_{unit}", f"x_{unit}", f"y_{unit}", f"z_{unit}"])
        for e in exps:
            for name, s, x in zip(e.marker_names, e.marker_s_m, e.marker_positions_m, strict=True):
                xyz = ["" if not np.isfinite(v) else repr(float(v) * scale) for v in x]
                w.writerow([e.id, name, repr(float(s) * scale), *xyz])
    return root
