"""Reader of OptiTrack Motive CSV exports of marker positions.

Layout of a Motive CSV export (format versions 1.2x, Motive 2 and 3), as documented by
OptiTrack ("Data Export: CSV", docs.optitrack.com/motive/data-export/data-export-csv, and the
Motive 2.1 wiki page of the same name) and as found in real exports (for example the example
takes shipped by the rOpenSci package *pathviewr*, ``inst/extdata/*.csv``, format 1.23)::

    Format Version,1.23,Take Name,take_001,Take Notes,,Capture Frame Rate,120.000000,
        Export Frame Rate,120.000000,Capture Start Time,2020-03-17 12.49.24.387 PM,
        Total Frames in Take,2032,Total Exported Frames,2032,Rotation Type,Quaternion,
        Length Units,Millimeters,Coordinate Space,Global            <- one line of key,value
    (blank line)
    ,Type,Marker,Marker,Marker,Rigid Body,...
    ,Name,Finger:M1,Finger:M1,Finger:M1,Base,...
    ,ID,"8908D55B...","8908D55B...","8908D55B...",...
    ,Parent,...                                                 <- format 1.25 (Motive 3)
    ,,Position,Position,Position,Rotation,...,Mean Marker Error
    Frame,Time (Seconds),X,Y,Z,X,Y,Z,W,...
    0,0.000000,107.554214,208.315002,-3.679659,...

- The first line holds the export's metadata as alternating keys and values (which keys are
  present depends on the Motive version; ``Length Units`` gives the unit of every position and
  ``Export Frame Rate`` the rate of the rows).
- The header rows are labelled in their second cell (``Type``, ``Name``, ``ID``, and from
  format 1.25 ``Parent``); the component row (``Position``, ``Rotation``, ``Mean Marker
  Error``, ``Marker Quality``...) has two empty leading cells; the axis row starts with
  ``Frame,Time (Seconds)``. Motive 3 may add a ``TimeCode`` column after the time (empty in the
  rows above).
- Markers (type ``Marker``: labelled ``Asset:Name`` or ``Unlabeled N``) have three columns
  ``Position`` X, Y, Z. Rigid bodies, bones and their solved markers have their own types.
- An occluded marker is a row of blank cells (the OptiTrack page: "When there is an occlusion
  in a marker, the CSV file will contain blank cells"); it becomes NaN here.
- Motive (1.7 and later) uses a right-handed, **Y-up** coordinate system (OptiTrack wiki,
  "Coordinate System": "Motive (1.7+) uses a right-handed Y-up coordinate system"); the export
  dialog can change the axis convention, which the file does not record: pass ``up_axis`` if
  you exported with another one. :func:`motive_to_world` and :meth:`MotiveTake.transformed`
  bring the positions into a robot's world frame.
"""

from __future__ import annotations

import csv
import io
import math
import types as _types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from softshape._geometry import matrix_from_quaternion
from softshape._validation import SoftshapeError, readonly

__all__ = [
    "LENGTH_UNITS_M",
    "Y_UP_TO_Z_UP",
    "MotiveFormatError",
    "MotiveTake",
    "motive_to_world",
    "read_motive_csv",
    "rotation_matrix",
]

LENGTH_UNITS_M = _types.MappingProxyType({"Meters": 1.0, "Centimeters": 0.01, "Millimeters": 0.001})
"""Motive's ``Length Units`` values and their size in metres."""

Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Rotation from Motive's Y-up frame to a Z-up frame: ``(x, y, z) -> (x, -z, y)``.

A proper rotation (+90 degrees about X): Motive's up axis +Y becomes +Z.
"""
Y_UP_TO_Z_UP.setflags(write=False)


class MotiveFormatError(SoftshapeError):
    """A file is not a well-formed Motive CSV export (the message names file and line)."""


# --------------------------------------------------------------------------------------------
# rotations


def rotation_matrix(rotation: object, name: str = "rotation") -> np.ndarray:
    """A proper rotation matrix from a matrix or a scalar-first quaternion.

    Parameters
    ----------
    rotation : array_like, shape (3, 3) or (4,)
        Rotation matrix (orthonormal, determinant +1, within 1e-6) or quaternion
        ``(w, x, y, z)`` (normalised here).
    name : str, optional
        Parameter name for the messages.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    try:
        r = np.asarray(rotation, dtype=np.float64)
    except (TypeError, ValueError):
        raise SoftshapeError(
            f"{name} = {rotation!r}: expected a (3, 3) matrix or a (4,) quaternion (w, x, y, z)"
        ) from None
    if not np.all(np.isfinite(r)):
        raise SoftshapeError(f"{name} = {r}: contains non-finite values")
    if r.shape == (4,):
        n = float(np.linalg.norm(r))
        if n < 1e-12:
            raise SoftshapeError(f"{name} = {r}: a zero quaternion is not a rotation")
        return matrix_from_quaternion(r / n)
    if r.shape != (3, 3):
        raise SoftshapeError(
            f"{name} has shape {r.shape}: expected a (3, 3) matrix or a (4,) quaternion "
            "(w, x, y, z)"
        )
    err = float(np.max(np.abs(r.T @ r - np.eye(3))))
    if err > 1e-6:
        raise SoftshapeError(
            f"{name} is not orthonormal (max |R^T R - I| = {err:.3g}): expected a rotation matrix"
        )
    if np.linalg.det(r) < 0:
        raise SoftshapeError(
            f"{name} has determinant -1 (a reflection): expected a proper rotation; check "
            "the handedness of your axis mapping"
        )
    return r.copy()


def motive_to_world(
    positions_m: object, *, rotation: object, translation_m: object = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """Express Motive positions in another frame: ``p_world = R p_motive + t``.

    Parameters
    ----------
    positions_m : array_like, shape (..., 3)
        Positions in Motive's frame [m]; NaN (occluded) entries stay NaN.
    rotation : array_like, shape (3, 3) or (4,)
        Rotation from Motive's axes to the world's (see :func:`rotation_matrix`), e.g.
        :data:`Y_UP_TO_Z_UP`.
    translation_m : array_like, shape (3,), optional
        Motive's origin expressed in the world frame [m].

    Returns
    -------
    ndarray, shape (..., 3)
        Positions in the world frame [m].
    """
    p = np.asarray(positions_m, dtype=np.float64)
    if p.ndim < 1 or p.shape[-1] != 3:
        raise SoftshapeError(f"positions_m [m] has shape {p.shape}: expected (..., 3)")
    r = rotation_matrix(rotation)
    t = np.asarray(translation_m, dtype=np.float64)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise SoftshapeError(
            f"translation_m [m] = {translation_m!r}: expected three finite numbers"
        )
    return p @ r.T + t


_AXES = {"X": 0, "Y": 1, "Z": 2}


def _parse_up_axis(up_axis: str) -> str:
    if not isinstance(up_axis, str):
        raise SoftshapeError(f"up_axis = {up_axis!r}: expected 'X', 'Y' or 'Z' (optional sign)")
    s = up_axis.strip().upper()
    sign = "-" if s.startswith("-") else "+"
    s = s.lstrip("+-")
    if s not in _AXES:
        raise SoftshapeError(f"up_axis = {up_axis!r}: expected 'X', 'Y' or 'Z' (optional sign)")
    return sign + s


def _axis_vector(label: str) -> np.ndarray:
    v = np.zeros(3)
    v[_AXES[label[1]]] = -1.0 if label[0] == "-" else 1.0
    return v


def _axis_label(v: np.ndarray) -> str:
    i = int(np.argmax(np.abs(v)))
    if abs(abs(v[i]) - 1.0) < 1e-9 and np.sum(np.abs(v)) - abs(v[i]) < 1e-9:
        return ("-" if v[i] < 0 else "+") + "XYZ"[i]
    return "custom"


# --------------------------------------------------------------------------------------------
# result


@dataclass(frozen=True)
class MotiveTake:
    """Marker positions of one Motive take.

    Attributes
    ----------
    frame_rate_hz : float
        Rate of the exported rows (``Export Frame Rate``, else ``Capture Frame Rate``) [Hz].
    length_unit : str
        The file's ``Length Units`` (positions here are always in metres).
    times_s : ndarray, shape (F,)
        ``Time (Seconds)`` of every frame [s], strictly increasing.
    frames : ndarray of int, shape (F,)
        Motive frame numbers.
    marker_names : tuple of str, length M
        Marker names as in the file (``Asset:Marker`` or ``Unlabeled N``).
    positions_m : ndarray, shape (F, M, 3)
        Marker positions [m]; NaN where a marker was occluded.
    up_axis : str
        The up axis of the frame of ``positions_m`` (``"+Y"`` for Motive's default frame).
    metadata : Mapping[str, str]
        The metadata line of the export (key to value, as text).
    source : str
        File the take was read from.
    """

    frame_rate_hz: float
    length_unit: str
    times_s: np.ndarray
    frames: np.ndarray
    marker_names: tuple[str, ...]
    positions_m: np.ndarray
    up_axis: str = "+Y"
    metadata: Mapping[str, str] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "times_s", readonly(self.times_s))
        object.__setattr__(self, "frames", readonly(self.frames, np.int64))
        object.__setattr__(self, "positions_m", readonly(self.positions_m))
        object.__setattr__(self, "marker_names", tuple(self.marker_names))
        object.__setattr__(self, "metadata", _types.MappingProxyType(dict(self.metadata)))
        f, m = self.times_s.shape[0], len(self.marker_names)
        if self.positions_m.shape != (f, m, 3) or self.frames.shape != (f,):
            raise SoftshapeError(
                f"MotiveTake: positions_m has shape {self.positions_m.shape}, frames "
                f"{self.frames.shape}: expected ({f}, {m}, 3) and ({f},)"
            )

    @property
    def n_frames(self) -> int:
        """Number of frames ``F``."""
        return int(self.times_s.shape[0])

    @property
    def n_markers(self) -> int:
        """Number of markers ``M``."""
        return len(self.marker_names)

    @property
    def visible(self) -> np.ndarray:
        """Whether each marker was seen in each frame, shape ``(F, M)``."""
        return np.all(np.isfinite(self.positions_m), axis=-1)

    def frame_index_at(self, time_s: float) -> int:
        """Index of the latest frame at or before ``time_s`` (the first frame before it)."""
        t = float(time_s)
        if not math.isfinite(t):
            raise SoftshapeError(f"time_s = {time_s!r} s: expected a finite time")
        i = int(np.searchsorted(self.times_s, t, side="right")) - 1
        return min(max(i, 0), self.n_frames - 1)

    def positions_at(self, time_s: float) -> np.ndarray:
        """Marker positions of the latest frame at or before ``time_s``, shape ``(M, 3)`` [m].

        A zero-order hold, like a live motion-capture stream; ``time_s`` is on the take's own
        clock (``times_s``).
        """
        return self.positions_m[self.frame_index_at(time_s)]

    def select(self, markers: Sequence[str]) -> MotiveTake:
        """The take restricted to ``markers``, in that order (names as in
        :func:`read_motive_csv`)."""
        idx = _match_markers(list(self.marker_names), markers, where=self.source or "take")
        return replace(
            self,
            marker_names=tuple(self.marker_names[i] for i in idx),
            positions_m=self.positions_m[:, idx, :],
        )

    def transformed(self, rotation: object, translation_m: object = (0.0, 0.0, 0.0)) -> MotiveTake:
        """The take with positions in another frame, ``p' = R p + t`` (see
        :func:`motive_to_world`); ``up_axis`` follows the rotation."""
        r = rotation_matrix(rotation)
        p = motive_to_world(self.positions_m, rotation=r, translation_m=translation_m)
        up = _axis_label(r @ _axis_vector(self.up_axis)) if self.up_axis != "custom" else "custom"
        return replace(self, positions_m=p, up_axis=up)


# --------------------------------------------------------------------------------------------
# reader


def _match_markers(names: list[str], wanted: Sequence[str], *, where: str) -> list[int]:
    if isinstance(wanted, str):
        wanted = [wanted]
    out: list[int] = []
    short = [n.rsplit(":", 1)[-1] for n in names]
    for w in wanted:
        if w in names:
            out.append(names.index(w))
            continue
        hits = [i for i, s in enumerate(short) if s == w]
        if len(hits) == 1:
            out.append(hits[0])
            continue
        listing = ", ".join(repr(n) for n in names[:20]) + (" ..." if len(names) > 20 else "")
        if len(hits) > 1:
            raise SoftshapeError(
                f"markers: {w!r} matches several markers of {where} "
                f"({', '.join(repr(names[i]) for i in hits)}): give the full name"
            )
        raise SoftshapeError(f"markers: no marker {w!r} in {where}; it has {listing}")
    if len(set(out)) != len(out):
        raise SoftshapeError(f"markers = {list(wanted)!r}: a marker is selected twice")
    return out


def _fail(path: str, line: int | None, msg: str) -> MotiveFormatError:
    where = f"{path}, line {line}" if line is not None else path
    return MotiveFormatError(f"{where}: {msg}")


def read_motive_csv(
    path: str | Path,
    *,
    markers: Sequence[str] | None = None,
    types: Sequence[str] = ("Marker",),
    up_axis: str = "Y",
    length_unit: str | None = None,
) -> MotiveTake:
    """Read the marker positions of a Motive CSV export.

    Parameters
    ----------
    path : str or Path
        The ``.csv`` file exported by Motive (with its header, the default export option).
    markers : sequence of str, optional
        Markers to keep, in this order (for example base to tip). A name is matched exactly,
        else by its part after the last ``:`` (``"M1"`` for ``"Finger:M1"``) if that is
        unique. Default: every marker of the selected ``types``, in file order.
    types : sequence of str, optional
        Column types whose ``Position`` X/Y/Z triples are read (default ``("Marker",)``;
        ``"Rigid Body Marker"``, ``"Bone Marker"``, ``"Rigid Body"``... are possible).
    up_axis : str, optional
        Up axis of the exported frame (default ``"Y"``, Motive's convention); give another
        one if the export's axis convention was changed.
    length_unit : str, optional
        Unit to assume when the file has no ``Length Units`` entry (one of
        :data:`LENGTH_UNITS_M`); an entry in the file always wins.

    Returns
    -------
    MotiveTake

    Raises
    ------
    MotiveFormatError
        The file is not a well-formed export; the message names the file and line.
    SoftshapeError
        A requested marker is missing or ambiguous; a bad argument.
    FileNotFoundError
        ``path`` does not exist.
    """
    p = Path(path)
    name = str(p)
    up = _parse_up_axis(up_axis)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _fail(name, None, f"not a text (UTF-8) file: {exc}") from None
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows or not rows[0] or rows[0][0].strip() != "Format Version":
        raise _fail(
            name,
            1,
            "not a Motive CSV export: the first line must start with 'Format Version' "
            "(export with the header option enabled)",
        )

    # metadata: key, value pairs (a trailing empty cell may follow)
    meta_cells = [c.strip() for c in rows[0]]
    while meta_cells and meta_cells[-1] == "" and len(meta_cells) % 2:
        meta_cells.pop()
    metadata: dict[str, str] = {}
    for k in range(0, len(meta_cells) - 1, 2):
        if meta_cells[k]:
            metadata[meta_cells[k]] = meta_cells[k + 1]

    rate_text = metadata.get("Export Frame Rate") or metadata.get("Capture Frame Rate")
    if rate_text is None:
        raise _fail(name, 1, "no 'Export Frame Rate' or 'Capture Frame Rate' in the metadata")
    try:
        rate = float(rate_text)
    except ValueError:
        rate = float("nan")
    if not (math.isfinite(rate) and rate > 0):
        raise _fail(name, 1, f"frame rate {rate_text!r}: expected a positive number of Hz")

    unit = metadata.get("Length Units", length_unit)
    if unit is None:
        raise _fail(
            name,
            1,
            "no 'Length Units' in the metadata: pass length_unit= (one of "
            f"{', '.join(LENGTH_UNITS_M)})",
        )
    if unit not in LENGTH_UNITS_M:
        raise _fail(name, 1, f"Length Units {unit!r}: expected one of {', '.join(LENGTH_UNITS_M)}")
    scale = LENGTH_UNITS_M[unit]

    # header rows up to the axis row "Frame,Time (Seconds),..."
    labelled: dict[str, list[str]] = {}
    component: list[str] | None = None
    axis_row: list[str] | None = None
    axis_line = 0
    for i in range(1, len(rows)):
        row = rows[i]
        if not row or all(c.strip() == "" for c in row):
            if labelled or component is not None:
                raise _fail(name, i + 1, "blank line inside the header rows")
            continue
        first = row[0].strip()
        if first == "Frame":
            axis_row, axis_line = [c.strip() for c in row], i + 1
            break
        if first != "":
            raise _fail(
                name,
                i + 1,
                f"unexpected header row starting with {first!r} (expected ',Type', ',Name', "
                "',ID', ',Parent', the component row ',,Position,...' or 'Frame,Time "
                "(Seconds),...')",
            )
        label = row[1].strip() if len(row) > 1 else ""
        if label == "":
            if component is not None:
                raise _fail(name, i + 1, "two component rows (',,Position,...')")
            component = [c.strip() for c in row]
        elif label in ("Type", "Name", "ID", "Parent"):
            if label in labelled:
                raise _fail(name, i + 1, f"two {label!r} header rows")
            labelled[label] = [c.strip() for c in row]
        else:
            raise _fail(name, i + 1, f"unknown header row {label!r}")
    if axis_row is None:
        raise _fail(name, None, "no 'Frame,Time (Seconds),...' header row")
    for req in ("Type", "Name"):
        if req not in labelled:
            raise _fail(name, axis_line, f"no ',{req},...' header row above the axis row")
    if component is None:
        raise _fail(name, axis_line, "no component row (',,Position,...') above the axis row")
    if len(axis_row) < 2 or axis_row[1] != "Time (Seconds)":
        raise _fail(
            name, axis_line, f"second column is {axis_row[1:2]!r}: expected 'Time (Seconds)'"
        )
    ncol = len(axis_row)

    def cell(r: list[str], j: int) -> str:
        return r[j] if j < len(r) else ""

    # position triples of the selected types
    want_types = {types} if isinstance(types, str) else set(types)
    found: list[tuple[str, int]] = []  # (name, first column)
    j = 2
    while j < ncol:
        typ = cell(labelled["Type"], j)
        comp = cell(component, j)
        if typ in want_types and comp == "Position":
            ident = (typ, cell(labelled["Name"], j), cell(labelled.get("ID", []), j))
            cols = [j, j + 1, j + 2]
            ok = all(
                (
                    cell(labelled["Type"], c),
                    cell(labelled["Name"], c),
                    cell(labelled.get("ID", []), c),
                )
                == ident
                and cell(component, c) == "Position"
                and c < ncol
                and axis_row[c] == ax
                for c, ax in zip(cols, "XYZ", strict=True)
            )
            if not ok:
                raise _fail(
                    name,
                    axis_line,
                    f"column {j + 1} ({typ} {ident[1]!r} Position): expected three columns "
                    "X, Y, Z of the same marker",
                )
            found.append((ident[1], j))
            j += 3
        else:
            j += 1
    all_names = [n for n, _ in found]
    if len(set(all_names)) != len(all_names):
        dup = sorted({n for n in all_names if all_names.count(n) > 1})
        raise _fail(name, axis_line, f"marker name(s) {dup} appear more than once")
    if not found:
        raise _fail(
            name,
            axis_line,
            f"no Position columns of type {sorted(want_types)} (types in the file: "
            f"{sorted({c for c in labelled['Type'][2:] if c})})",
        )
    if markers is not None:
        idx = _match_markers(all_names, markers, where=name)
        found = [found[i] for i in idx]

    # data rows
    first_data = axis_line  # 0-based index of the first data row
    nm = len(found)
    col_idx = np.array([[c, c + 1, c + 2] for _, c in found], dtype=np.int64)
    times: list[float] = []
    frames: list[int] = []
    pos_rows: list[list[float]] = []
    last_t = -math.inf
    for i in range(first_data, len(rows)):
        row = rows[i]
        line = i + 1
        if not row or all(c.strip() == "" for c in row):
            continue
        if len(row) != ncol and not (len(row) > ncol and all(c.strip() == "" for c in row[ncol:])):
            raise _fail(name, line, f"{len(row)} cells, the header has {ncol}")
        try:
            fr = int(row[0])
        except ValueError:
            raise _fail(name, line, f"frame number {row[0]!r} is not an integer") from None
        try:
            t = float(row[1])
        except ValueError:
            raise _fail(name, line, f"time {row[1]!r} is not a number") from None
        if not math.isfinite(t) or t <= last_t:
            raise _fail(name, line, f"time {row[1]} s does not increase (previous {last_t} s)")
        last_t = t
        vals = []
        for m, (mname, c0) in enumerate(found):
            triple = row[c0 : c0 + 3]
            if any(v.strip() == "" for v in triple):
                vals.extend((math.nan, math.nan, math.nan))  # occluded
                continue
            try:
                xyz = [float(v) for v in triple]
            except ValueError:
                bad = next(v for v in triple if not _is_float(v))
                raise _fail(
                    name,
                    line,
                    f"marker {mname!r} (column {col_idx[m][0] + 1}): {bad!r} is not a number",
                ) from None
            if not all(math.isfinite(v) for v in xyz):
                raise _fail(name, line, f"marker {mname!r}: non-finite position {triple}")
            vals.extend(xyz)
        times.append(t)
        frames.append(fr)
        pos_rows.append(vals)
    if not times:
        raise _fail(name, axis_line, "no data rows after the header")
    positions = np.asarray(pos_rows, dtype=np.float64).reshape(len(times), nm, 3) * scale
    return MotiveTake(
        frame_rate_hz=rate,
        length_unit=unit,
        times_s=np.asarray(times),
        frames=np.asarray(frames),
        marker_names=tuple(n for n, _ in found),
        positions_m=positions,
        up_axis=up,
        metadata=metadata,
        source=name,
    )


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
