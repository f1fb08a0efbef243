"""The SoRoSim statics reader against the raw CSV text, its errors, and data sanity checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from softshape._validation import SoftshapeError
from softshape.io.sorosim import (
    SOROSIM_RODS,
    SorosimCase,
    load_sorosim_statics,
    sorosim_data_dir,
    sorosim_loads,
    sorosim_rod_spec,
)

RODS = sorted(SOROSIM_RODS)
SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "sorosim-statics"


def _raw(path: Path) -> list[list[str]]:
    """The file as a table of strings, split by hand (no csv module)."""
    return [line.split(",") for line in path.read_text().splitlines() if line.strip()]


@pytest.fixture(scope="module", params=RODS)
def rod_and_cases(request):
    rod = SOROSIM_RODS[request.param]
    return rod, load_sorosim_statics(rod.path)


def test_shipped_files_present_and_unchanged() -> None:
    d = sorosim_data_dir()
    for name in ("README.md", "LICENSE", *(r.file for r in SOROSIM_RODS.values())):
        assert (d / name).is_file(), name
        if SHARED.is_dir():
            assert (d / name).read_bytes() == (SHARED / name).read_bytes(), name


def test_rod_table_matches_readme() -> None:
    # The rod table of the shipped README, parsed independently of the module's constants.
    rows = [
        [c.strip() for c in line.strip("|").split("|")]
        for line in (sorosim_data_dir() / "README.md").read_text().splitlines()
        if line.startswith("| ") and "_public100.csv" in line
    ]
    assert len(rows) == 2
    units = {"m": 1.0, "mm": 1e-3, "MPa": 1e6, "GPa": 1e9}
    for file, length, radius, e, nu, rho in rows:
        rod = SOROSIM_RODS[file.split("_")[0]]
        assert rod.file == file

        def val(text: str) -> float:
            num, unit = text.replace("(solid)", "").split()[:2]
            return float(num) * units.get(unit, 1.0)

        assert rod.length_m == pytest.approx(val(length), rel=1e-15)
        assert rod.radius_m == pytest.approx(val(radius), rel=1e-15)
        assert rod.youngs_modulus_pa == pytest.approx(val(e), rel=1e-15)
        assert rod.poisson_ratio == float(nu)
        assert rod.density_kg_m3 == float(rho.split()[0])


def test_shapes_and_indices(rod_and_cases) -> None:
    rod, cases = rod_and_cases
    assert len(cases) == 100
    assert [c.index for c in cases] == list(range(1, 101))
    c = cases[0]
    assert isinstance(c, SorosimCase)
    for name in ("gravity_m_s2", "mid_force_n", "mid_moment_nm", "tip_force_n", "tip_moment_nm"):
        assert getattr(c, name).shape == (3,)
        assert getattr(c, name).dtype == np.float64
    assert c.s_m.shape == (14,)
    assert c.positions_m.shape == (14, 3)
    assert c.euler_rad.shape == (14, 3)
    assert c.length_m == rod.length_m
    with pytest.raises(ValueError):
        c.positions_m[0, 0] = 1.0  # read-only


@pytest.mark.parametrize("which", [0, 57, 99])
def test_values_match_raw_text(rod_and_cases, which: int) -> None:
    rod, cases = rod_and_cases
    raw = _raw(rod.path)
    header = raw[0]
    block = raw[2 + 6 * which : 8 + 6 * which]
    assert [r[0] for r in block] == [
        f"{q}_s{which + 1:03d}" for q in ("EulX", "EulY", "EulZ", "Px", "Py", "Pz")
    ]
    col = {name: i for i, name in enumerate(header)}
    case = cases[which]

    def column(name: str, rows: slice) -> np.ndarray:
        return np.array([float(r[col[name]]) for r in block[rows]])

    np.testing.assert_array_equal(case.gravity_m_s2, column("gravity", slice(3, 6)))
    np.testing.assert_array_equal(case.mid_force_n, column("mid_wrench", slice(3, 6)))
    np.testing.assert_array_equal(case.mid_moment_nm, column("mid_wrench", slice(0, 3)))
    np.testing.assert_array_equal(case.tip_force_n, column("tip_wrench", slice(3, 6)))
    np.testing.assert_array_equal(case.tip_moment_nm, column("tip_wrench", slice(0, 3)))
    stations = [h for h in header if h.startswith("seg")]
    assert len(stations) == 14
    for i, name in enumerate(stations):
        np.testing.assert_array_equal(case.positions_m[i], column(name, slice(3, 6)))
        np.testing.assert_array_equal(case.euler_rad[i], column(name, slice(0, 3)))


def test_station_arc_lengths(rod_and_cases) -> None:
    rod, cases = rod_and_cases
    raw = _raw(rod.path)
    expected = []
    for name, frac in zip(raw[0], raw[1], strict=True):
        if name.startswith("seg"):
            seg = int(name[3])
            expected.append((seg - 1 + float(frac)) / 2 * rod.length_m)
    for c in (cases[0], cases[-1]):
        np.testing.assert_allclose(c.s_m, expected, rtol=1e-15, atol=0)
    s = cases[0].s_m
    assert s[0] == 0.0 and s[-1] == pytest.approx(rod.length_m, rel=1e-15)
    assert s[6] == s[7] == pytest.approx(rod.length_m / 2, rel=1e-15)
    assert np.all(np.diff(s) >= 0)


def test_explicit_length_and_unknown_name(tmp_path: Path) -> None:
    rod = SOROSIM_RODS["TPURod"]
    cases = load_sorosim_statics(rod.path, length_m=2.0)
    assert cases[0].s_m[-1] == pytest.approx(2.0) and cases[0].length_m == 2.0
    other = tmp_path / "Mystery_rod.csv"
    other.write_bytes(rod.path.read_bytes())
    with pytest.raises(SoftshapeError, match=r"Mystery_rod\.csv.*length_m"):
        load_sorosim_statics(other)
    assert len(load_sorosim_statics(other, length_m=0.4)) == 100
    with pytest.raises(SoftshapeError, match="length_m"):
        load_sorosim_statics(rod.path, length_m=-0.4)


def _write(tmp_path: Path, lines: list[str], name: str = "TPURod_bad.csv") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _good_lines(n_cases: int = 2) -> list[str]:
    return SOROSIM_RODS["TPURod"].path.read_text().splitlines()[: 2 + 6 * n_cases]


def test_small_file_and_crlf(tmp_path: Path) -> None:
    p = tmp_path / "TPURod_crlf.csv"
    p.write_bytes(("\r\n".join(_good_lines(3)) + "\r\n\r\n").encode())
    cases = load_sorosim_statics(p)
    ref = load_sorosim_statics(SOROSIM_RODS["TPURod"].path)
    assert len(cases) == 3
    np.testing.assert_array_equal(cases[2].positions_m, ref[2].positions_m)


def test_malformed_files(tmp_path: Path) -> None:
    lines = _good_lines()
    bad = [lines[0].replace("mid_wrench", "middle"), *lines[1:]]
    with pytest.raises(SoftshapeError, match=r"TPURod_bad\.csv, row 1: header"):
        load_sorosim_statics(_write(tmp_path, bad))
    with pytest.raises(SoftshapeError, match=r"TPURod_bad\.csv: 13 rows"):
        load_sorosim_statics(_write(tmp_path, lines[:-1]))
    with pytest.raises(SoftshapeError, match=r"TPURod_bad\.csv: 2 rows"):
        load_sorosim_statics(_write(tmp_path, lines[:2]))
    bad = list(lines)
    cells = bad[9].split(",")
    cells[5] = "0.1x"
    bad[9] = ",".join(cells)
    with pytest.raises(SoftshapeError, match=r"row 10, column 'seg1_s02': '0.1x' is not a number"):
        load_sorosim_statics(_write(tmp_path, bad))
    cells[5] = "nan"
    bad[9] = ",".join(cells)
    with pytest.raises(SoftshapeError, match=r"row 10, column 'seg1_s02': 'nan' is not finite"):
        load_sorosim_statics(_write(tmp_path, bad))
    bad = list(lines)
    bad[4] = bad[4] + ",0"
    with pytest.raises(SoftshapeError, match=r"row 5: 19 columns, expected 18"):
        load_sorosim_statics(_write(tmp_path, bad))
    bad = list(lines)
    bad[3] = bad[3].replace("EulY_s001", "EulZ_s001")
    with pytest.raises(SoftshapeError, match=r"row 4: label 'EulZ_s001', expected EulY_sNNN"):
        load_sorosim_statics(_write(tmp_path, bad))
    bad = list(lines)
    bad[4] = bad[4].replace("EulZ_s001", "EulZ_s002")
    with pytest.raises(SoftshapeError, match=r"row 5: label 'EulZ_s002' does not belong"):
        load_sorosim_statics(_write(tmp_path, bad))
    bad = [lines[0], lines[1].replace("arclength", "fractions"), *lines[2:]]
    with pytest.raises(SoftshapeError, match=r"row 2: expected the 'arclength' row"):
        load_sorosim_statics(_write(tmp_path, bad))
    with pytest.raises(SoftshapeError, match="empty file"):
        load_sorosim_statics(_write(tmp_path, [""]))
    with pytest.raises(SoftshapeError, match="cannot read"):
        load_sorosim_statics(tmp_path / "TPURod_missing.csv")


def test_loads_of_a_case(rod_and_cases) -> None:
    rod, cases = rod_and_cases
    c = cases[3]
    loads = sorosim_loads(c)
    np.testing.assert_array_equal(loads.gravity, c.gravity_m_s2)
    np.testing.assert_array_equal(loads.tip_force, c.tip_force_n)
    np.testing.assert_array_equal(loads.tip_moment, c.tip_moment_nm)
    assert len(loads.point_loads) == 1
    pl = loads.point_loads[0]
    assert pl.s_m == pytest.approx(rod.length_m / 2, rel=1e-15)
    np.testing.assert_array_equal(pl.force, c.mid_force_n)
    np.testing.assert_array_equal(pl.moment, c.mid_moment_nm)
    with pytest.raises(SoftshapeError, match="SorosimCase"):
        sorosim_loads("case 3")


def test_rod_spec() -> None:
    rod = SOROSIM_RODS["SpringSteelRod"]
    spec = sorosim_rod_spec(rod)
    (sec,) = spec.sections
    assert sec.length_m == rod.length_m
    r = rod.radius_m
    np.testing.assert_allclose(np.ravel(sec.second_moment_m4), [np.pi * r**4 / 4] * 2, rtol=1e-15)
    assert sec.linear_density_kg_m == pytest.approx(rod.density_kg_m3 * np.pi * r**2, rel=1e-15)
    assert sec.shear_modulus_pa == pytest.approx(200e9 / 2.66, rel=1e-15)
    assert len(spec.chambers) == 0
    np.testing.assert_array_equal(spec.base_position_m, [0, 0, 0])
    np.testing.assert_array_equal(np.asarray(spec.base_rotation), [[0, 0, 1], [1, 0, 0], [0, 1, 0]])
    with pytest.raises(SoftshapeError, match="SorosimRod"):
        sorosim_rod_spec("TPURod")


# -- data sanity: the published stations are those of an (almost) inextensible rod ----------

# Positions are rounded to 0.1 mm, station fractions to 1e-4 of a segment.
_POS_ROUND = 0.5e-4 * np.sqrt(3.0)


def test_data_inextensible(rod_and_cases) -> None:
    rod, cases = rod_and_cases
    for c in cases:
        chord = np.linalg.norm(np.diff(c.positions_m, axis=0), axis=1)
        ds = np.diff(c.s_m)
        slack = 2 * _POS_ROUND + 2 * 0.5e-4 * rod.length_m / 2
        assert np.all(chord <= ds + slack), c.index  # a chord is never longer than its arc
        poly = chord.sum()
        assert 0.995 * rod.length_m < poly < rod.length_m + 13 * slack, c.index
        np.testing.assert_array_equal(c.positions_m[0], 0.0)
        np.testing.assert_array_equal(c.positions_m[6], c.positions_m[7])  # both at L/2


def test_data_base_and_gravity(rod_and_cases) -> None:
    _, cases = rod_and_cases
    for c in cases:
        assert abs(np.linalg.norm(c.gravity_m_s2) - 9.81) < 1e-3
        np.testing.assert_array_equal(np.abs(c.euler_rad[0]), 0.0)


def test_data_orientations_continuous_and_tangent(rod_and_cases) -> None:
    _, cases = rod_and_cases
    for c in cases:
        assert np.abs(np.diff(c.euler_rad, axis=0)).max() < 1.0, c.index  # no 2 pi wraps
        frames = c.frames()
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", frames, frames),
            np.broadcast_to(np.eye(3), (14, 3, 3)),
            atol=1e-12,
        )
        np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)
        np.testing.assert_array_equal(frames[0], [[0, 0, 1], [1, 0, 0], [0, 1, 0]])
        # d3 at the two ends of a chord, averaged, points along the chord (to rounding).
        ds = np.diff(c.s_m)
        ok = ds > 0
        chord = np.diff(c.positions_m, axis=0)[ok]
        chord /= np.linalg.norm(chord, axis=1)[:, None]
        t = 0.5 * (frames[:-1, :, 2] + frames[1:, :, 2])[ok]
        t /= np.linalg.norm(t, axis=1)[:, None]
        angle = np.arccos(np.clip(np.sum(t * chord, axis=1), -1, 1))
        assert angle.max() < 0.02, c.index
