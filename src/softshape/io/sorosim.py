"""Reader of the published SoRoSim reference statics (CSV), and the rods they belong to.

SoRoSim (a geometric-variable-strain Cosserat code) static equilibrium shapes of straight rods,
clamped at the base, under a gravity vector, a mid-span wrench and a tip wrench, as published by
the Continuum Robotics Lab (``opencr-mujoco``, ``data/reference/sorosim/sorosim_statics/``, MIT
licence). A public subset of 100 shapes per rod ships with softshape
(:func:`sorosim_data_dir`), with its README and LICENSE.

File layout (one file per rod):

- row 1: labels ``rowLabel, gravity, mid_wrench, tip_wrench, seg1_s01..seg1_s07,
  seg2_s01..seg2_s07``;
- row 2 (``arclength``): for the station columns, the station's position inside its segment as a
  fraction of the segment; the rod is two equal segments, so ``s = (seg - 1 + frac) / 2 * L``;
- then 6 rows per shape, labelled ``EulX_sNNN, EulY_sNNN, EulZ_sNNN, Px_sNNN, Py_sNNN,
  Pz_sNNN``: the ``gravity`` column holds the gravity vector [m/s^2] in its ``P`` rows; the
  ``mid_wrench`` / ``tip_wrench`` columns hold a moment [N m] in the ``Eul`` rows and a force
  [N] in the ``P`` rows (world frame, dead loads, at ``s = L/2`` and ``s = L``); the station
  columns hold positions [m] (``P``) and orientations as Euler angles [rad] (``Eul``).

The base is at the origin and the unloaded rod lies along ``+x``.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softshape._validation import SoftshapeError, as_finite_float, readonly
from softshape.mechanics.loads import Loads, PointLoad
from softshape.mechanics.rod import RodSection, RodSpec

__all__ = [
    "SOROSIM_RODS",
    "SorosimCase",
    "SorosimRod",
    "load_sorosim_statics",
    "sorosim_data_dir",
    "sorosim_loads",
    "sorosim_rod_spec",
]

N_SEGMENTS = 2
STATIONS_PER_SEGMENT = 7
N_STATIONS = N_SEGMENTS * STATIONS_PER_SEGMENT
_QUANTITIES = ("EulX", "EulY", "EulZ", "Px", "Py", "Pz")
HEADER = (
    "rowLabel",
    "gravity",
    "mid_wrench",
    "tip_wrench",
    *(f"seg{g}_s{j:02d}" for g in range(1, N_SEGMENTS + 1) for j in range(1, 8)),
)
_LABEL = re.compile(r"^(EulX|EulY|EulZ|Px|Py|Pz)_s(\d+)$")


@dataclass(frozen=True)
class SorosimRod:
    """A solid circular rod of the SoRoSim reference set.

    Attributes
    ----------
    name : str
        Key in :data:`SOROSIM_RODS` and prefix of its data file.
    length_m : float
        Length ``L`` [m].
    radius_m : float
        Radius of the solid circular cross-section [m].
    youngs_modulus_pa : float
        Young's modulus ``E`` [Pa].
    poisson_ratio : float
        Poisson ratio ``nu`` [-].
    density_kg_m3 : float
        Density [kg/m^3].
    file : str
        Name of the data file inside :func:`sorosim_data_dir`.
    """

    name: str
    length_m: float
    radius_m: float
    youngs_modulus_pa: float
    poisson_ratio: float
    density_kg_m3: float
    file: str

    @property
    def area_m2(self) -> float:
        """Cross-section area ``pi r^2`` [m^2]."""
        return float(np.pi * self.radius_m**2)

    @property
    def second_moment_m4(self) -> float:
        """Second moment of area of the circle about either axis, ``pi r^4 / 4`` [m^4]."""
        return float(np.pi * self.radius_m**4 / 4.0)

    @property
    def shear_modulus_pa(self) -> float:
        """``G = E / (2 (1 + nu))`` [Pa]."""
        return float(self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio)))

    @property
    def linear_density_kg_m(self) -> float:
        """Mass per length ``rho pi r^2`` [kg/m]."""
        return float(self.density_kg_m3 * self.area_m2)

    @property
    def bending_stiffness_nm2(self) -> float:
        """``E I`` [N m^2]."""
        return float(self.youngs_modulus_pa * self.second_moment_m4)

    @property
    def path(self) -> Path:
        """Path of the shipped data file."""
        return sorosim_data_dir() / self.file


#: The rods of the shipped files (opencr-mujoco ``configs/evaluation/*_statics.json``).
SOROSIM_RODS: dict[str, SorosimRod] = {
    "TPURod": SorosimRod(
        name="TPURod",
        length_m=0.4,
        radius_m=5e-3,
        youngs_modulus_pa=70e6,
        poisson_ratio=0.40,
        density_kg_m3=1200.0,
        file="TPURod_public100.csv",
    ),
    "SpringSteelRod": SorosimRod(
        name="SpringSteelRod",
        length_m=0.6,
        radius_m=0.8e-3,
        youngs_modulus_pa=200e9,
        poisson_ratio=0.33,
        density_kg_m3=7870.0,
        file="SpringSteelRod_public100.csv",
    ),
}


@dataclass(frozen=True)
class SorosimCase:
    """One reference shape: the loads and the stations of the equilibrium.

    Attributes
    ----------
    index : int
        Shape number as in the file's row labels (``EulX_s001`` is shape 1).
    gravity_m_s2 : ndarray, shape (3,)
        Gravity vector [m/s^2].
    mid_force_n, mid_moment_nm : ndarray, shape (3,)
        Dead wrench at ``s = L/2`` [N], [N m], world frame.
    tip_force_n, tip_moment_nm : ndarray, shape (3,)
        Dead wrench at the tip ``s = L`` [N], [N m], world frame.
    s_m : ndarray, shape (14,)
        Arc length of the stations [m] (the two segment ends at ``L/2`` both appear).
    positions_m : ndarray, shape (14, 3)
        Station positions [m].
    euler_rad : ndarray, shape (14, 3)
        Station orientations as the file's Euler angles ``(EulX, EulY, EulZ)`` [rad].
    length_m : float, optional
        Rod length ``L`` [m]; defaults to the last station's arc length.
    """

    index: int
    gravity_m_s2: np.ndarray
    mid_force_n: np.ndarray
    mid_moment_nm: np.ndarray
    tip_force_n: np.ndarray
    tip_moment_nm: np.ndarray
    s_m: np.ndarray
    positions_m: np.ndarray
    euler_rad: np.ndarray
    length_m: float | None = None

    def __post_init__(self) -> None:
        for name, shape in (
            ("gravity_m_s2", (3,)),
            ("mid_force_n", (3,)),
            ("mid_moment_nm", (3,)),
            ("tip_force_n", (3,)),
            ("tip_moment_nm", (3,)),
            ("s_m", (N_STATIONS,)),
            ("positions_m", (N_STATIONS, 3)),
            ("euler_rad", (N_STATIONS, 3)),
        ):
            a = readonly(getattr(self, name))
            if a.shape != shape:
                raise SoftshapeError(f"SorosimCase.{name} has shape {a.shape}: expected {shape}")
            object.__setattr__(self, name, a)
        if self.length_m is None:
            object.__setattr__(self, "length_m", float(self.s_m[-1]))

    def frames(self) -> np.ndarray:
        """Station frames in softshape's convention, columns ``d1, d2, d3``.

        The file's angles are read as intrinsic ``X-Y-Z`` Euler angles,
        ``Q = Rx(EulX) Ry(EulY) Rz(EulZ)``, whose first column is the rod tangent (SoRoSim's
        local ``x`` is the rod axis); softshape's ``d3, d1, d2`` are ``Q``'s columns 1, 2, 3.
        This reading is inferred from the data (the tangents agree with the directions of
        the chords between stations to the position rounding), not stated by the publisher.

        Returns
        -------
        ndarray, shape (14, 3, 3)
            Rotation matrices ``[d1 d2 d3]`` (world coordinates) at the stations.
        """
        q = _euler_xyz_intrinsic(self.euler_rad)
        return q[..., [1, 2, 0]]


def _euler_xyz_intrinsic(angles: np.ndarray) -> np.ndarray:
    """``Rx(a) Ry(b) Rz(c)`` for ``(..., 3)`` angles ``(a, b, c)`` [rad] -> ``(..., 3, 3)``."""
    a, b, c = np.moveaxis(np.asarray(angles, dtype=np.float64), -1, 0)
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    one, zero = np.ones_like(a), np.zeros_like(a)
    rx = np.stack([one, zero, zero, zero, ca, -sa, zero, sa, ca], -1).reshape(*a.shape, 3, 3)
    ry = np.stack([cb, zero, sb, zero, one, zero, -sb, zero, cb], -1).reshape(*a.shape, 3, 3)
    rz = np.stack([cc, -sc, zero, sc, cc, zero, zero, zero, one], -1).reshape(*a.shape, 3, 3)
    return rx @ ry @ rz


def sorosim_data_dir() -> Path:
    """Folder of the SoRoSim statics shipped with softshape (CSV files, README, LICENSE)."""
    return Path(__file__).resolve().parent.parent / "data" / "sorosim-statics"


def _rod_for_file(path: Path) -> SorosimRod:
    prefix = path.name.split("_", 1)[0]
    rod = SOROSIM_RODS.get(prefix)
    if rod is None:
        raise SoftshapeError(
            f"{path}: cannot tell the rod length from the file name (prefix {prefix!r} is not "
            f"one of {sorted(SOROSIM_RODS)}); pass length_m [m]"
        )
    return rod


def _number(text: str, *, path: Path, row: int, column: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise SoftshapeError(
            f"{path}, row {row}, column {column!r}: {text!r} is not a number"
        ) from None
    if not np.isfinite(x):
        raise SoftshapeError(f"{path}, row {row}, column {column!r}: {text!r} is not finite")
    return x


def load_sorosim_statics(
    path: str | Path, *, length_m: float | None = None
) -> tuple[SorosimCase, ...]:
    """Read a SoRoSim reference statics CSV file.

    Parameters
    ----------
    path : str or Path
        The CSV file (layout in the module docstring).
    length_m : float, optional
        Rod length ``L`` [m], used for the stations' arc lengths. By default taken from
        :data:`SOROSIM_RODS` by the file name's prefix (``TPURod_...`` -> ``TPURod``).

    Returns
    -------
    tuple of SorosimCase
        The shapes, in file order.

    Raises
    ------
    SoftshapeError
        If the file is missing, its header or labels are not the published layout, its row count
        is not ``2 + 6 n``, or a value is not a finite number; the message names the file, the
        row (1-based line number) and the column.
    """
    path = Path(path)
    if length_m is None:
        length = _rod_for_file(path).length_m
    else:
        length = as_finite_float(length_m, "length_m", unit="m", positive=True)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise SoftshapeError(f"{path}: cannot read the SoRoSim statics file ({exc})") from None
    while rows and not any(cell.strip() for cell in rows[-1]):
        rows.pop()  # trailing blank lines
    if not rows:
        raise SoftshapeError(f"{path}: empty file, expected the SoRoSim statics layout")
    header = tuple(cell.strip() for cell in rows[0])
    if header != HEADER:
        raise SoftshapeError(
            f"{path}, row 1: header {','.join(header)[:200]!r} is not the SoRoSim statics "
            f"header {','.join(HEADER)!r}"
        )
    ncol = len(HEADER)
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != ncol:
            raise SoftshapeError(f"{path}, row {r}: {len(row)} columns, expected {ncol}")
    if len(rows) < 2 or rows[1][0].strip() != "arclength":
        raise SoftshapeError(f"{path}, row 2: expected the 'arclength' row of station fractions")
    n_data = len(rows) - 2
    if n_data == 0 or n_data % len(_QUANTITIES):
        raise SoftshapeError(
            f"{path}: {len(rows)} rows; expected 2 header rows and 6 rows "
            f"({', '.join(_QUANTITIES)}) per shape, i.e. 2 + 6 n"
        )
    frac = np.array(
        [_number(t, path=path, row=2, column=HEADER[4 + j]) for j, t in enumerate(rows[1][4:])]
    )
    if np.any(frac < 0) or np.any(frac > 1):
        raise SoftshapeError(f"{path}, row 2: station fractions outside [0, 1]: {frac}")
    seg = np.repeat(np.arange(N_SEGMENTS), STATIONS_PER_SEGMENT)
    s = (seg + frac) / N_SEGMENTS * length

    cases = []
    for c in range(n_data // len(_QUANTITIES)):
        first = 2 + len(_QUANTITIES) * c  # 0-based index of the block's first row
        index = None
        block = np.empty((len(_QUANTITIES), ncol - 1))
        for q, quantity in enumerate(_QUANTITIES):
            r = first + q
            label = rows[r][0].strip()
            match = _LABEL.match(label)
            if match is None or match.group(1) != quantity:
                raise SoftshapeError(
                    f"{path}, row {r + 1}: label {label!r}, expected {quantity}_sNNN"
                )
            number = int(match.group(2))
            if index is None:
                index = number
            elif number != index:
                raise SoftshapeError(
                    f"{path}, row {r + 1}: label {label!r} does not belong to shape {index} "
                    f"of rows {first + 1}-{first + 6}"
                )
            block[q] = [
                _number(t, path=path, row=r + 1, column=HEADER[1 + j])
                for j, t in enumerate(rows[r][1:])
            ]
        assert index is not None
        eul, pos = block[:3], block[3:]
        cases.append(
            SorosimCase(
                index=index,
                gravity_m_s2=pos[:, 0],
                mid_force_n=pos[:, 1],
                mid_moment_nm=eul[:, 1],
                tip_force_n=pos[:, 2],
                tip_moment_nm=eul[:, 2],
                s_m=s,
                positions_m=pos[:, 3:].T,
                euler_rad=eul[:, 3:].T,
                length_m=length,
            )
        )
    return tuple(cases)


def sorosim_rod_spec(rod: SorosimRod) -> RodSpec:
    """The rod of a SoRoSim file as a :class:`softshape.mechanics.rod.RodSpec`.

    One section of the rod's length, solid circle (``Ix = Iy = pi r^4 / 4``,
    ``mu = rho pi r^2``, ``G = E / (2 (1 + nu))``), no chambers, base at the origin with
    ``d3 = +x``, ``d1 = +y``, ``d2 = +z``.
    """
    if not isinstance(rod, SorosimRod):
        raise SoftshapeError(f"rod = {rod!r}: expected a SorosimRod (see SOROSIM_RODS)")
    section = RodSection(
        length_m=rod.length_m,
        youngs_modulus_pa=rod.youngs_modulus_pa,
        shear_modulus_pa=rod.shear_modulus_pa,
        second_moment_m4=(rod.second_moment_m4, rod.second_moment_m4),
        linear_density_kg_m=rod.linear_density_kg_m,
        pressure_stiffening=False,
    )
    base_rotation = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return RodSpec(
        sections=(section,),
        chambers=(),
        base_position_m=np.zeros(3),
        base_rotation=base_rotation,
    )


def sorosim_loads(case: SorosimCase) -> Loads:
    """The loads of a SoRoSim shape as :class:`softshape.mechanics.loads.Loads`.

    Gravity, the tip wrench, and the mid-span wrench as a :class:`PointLoad` at ``s = L/2``.
    """
    if not isinstance(case, SorosimCase):
        raise SoftshapeError(f"case = {case!r}: expected a SorosimCase")
    return Loads(
        gravity=case.gravity_m_s2,
        tip_force=case.tip_force_n,
        tip_moment=case.tip_moment_nm,
        point_loads=(
            PointLoad(0.5 * case.length_m, force=case.mid_force_n, moment=case.mid_moment_nm),
        ),
    )
