"""Tests of the OptiTrack Motive CSV reader against the synthetic exports of tests/data/motive.

The expected positions come from the closed-form motion documented in
tests/data/motive/README.md (recomputed here, independently of the generator script).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from softshape._validation import SoftshapeError
from softshape.io.motive import (
    LENGTH_UNITS_M,
    Y_UP_TO_Z_UP,
    MotiveFormatError,
    MotiveTake,
    motive_to_world,
    read_motive_csv,
    rotation_matrix,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "motive"
MM = DATA / "finger_mm_v123.csv"
M = DATA / "finger_m_v125.csv"
CM = DATA / "finger_cm_v124_timecode.csv"
FINGER = ("Finger:M1", "Finger:M2", "Finger:M3", "Finger:M4")


def expected_positions_m() -> np.ndarray:
    """README geometry: planar arc in Motive's XY plane, shape (12, 4, 3) [m], NaN occluded."""
    base = np.array([0.120, 0.035, -0.080])
    s = np.array([0.0, 0.030, 0.060, 0.090])
    out = np.empty((12, 4, 3))
    for k in range(12):
        kappa = 20.0 * k / 11.0
        for m in range(4):
            if kappa == 0.0:
                d = (0.0, s[m], 0.0)
            else:
                d = ((1 - math.cos(kappa * s[m])) / kappa, math.sin(kappa * s[m]) / kappa, 0.0)
            out[k, m] = base + d
    out[5, 2] = out[6, 2] = np.nan
    return out


@pytest.mark.parametrize(
    ("path", "unit", "tol_m", "first_frame"),
    [(MM, "Millimeters", 1e-9, 0), (M, "Meters", 1e-6, 0), (CM, "Centimeters", 1e-8, 1000)],
)
def test_reads_the_closed_form_motion_in_metres(path, unit, tol_m, first_frame):
    take = read_motive_csv(path, markers=FINGER)
    assert isinstance(take, MotiveTake)
    assert take.length_unit == unit
    assert take.frame_rate_hz == 120.0
    assert take.up_axis == "+Y"
    assert take.marker_names == FINGER
    np.testing.assert_array_equal(take.frames, np.arange(first_frame, first_frame + 12))
    np.testing.assert_allclose(take.times_s, take.frames / 120.0, atol=1e-6)
    want = expected_positions_m()
    assert take.positions_m.shape == (12, 4, 3)
    np.testing.assert_array_equal(np.isnan(take.positions_m), np.isnan(want))
    np.testing.assert_allclose(take.positions_m, want, atol=tol_m, equal_nan=True)
    assert take.metadata["Take Notes"].startswith("SYNTHETIC")


def test_marker_spacing_is_the_arc_chord():
    # independent invariant: consecutive markers 30 mm apart along an arc of curvature kappa
    # are a chord 2 sin(kappa s / 2) / kappa apart
    take = read_motive_csv(MM, markers=FINGER)
    d = np.linalg.norm(np.diff(take.positions_m[:, [0, 1], :], axis=1)[:, 0], axis=-1)
    kappa = 20.0 * np.arange(12) / 11.0
    chord = np.where(kappa > 0, 2 * np.sin(kappa * 0.015) / np.where(kappa > 0, kappa, 1), 0.03)
    np.testing.assert_allclose(d, chord, atol=1e-8)


def test_default_selection_is_every_marker_in_file_order():
    take = read_motive_csv(M)
    assert take.marker_names == (*FINGER, "Unlabeled 1021")
    unl = take.positions_m[:, 4]
    assert np.all(np.isnan(unl[1::2])) and np.all(np.isfinite(unl[0::2]))
    np.testing.assert_allclose(unl[0::2], [[0.3, 0.01, 0.005]] * 6, atol=1e-6)
    # the rigid body's position is not a marker, but can be asked for
    rb = read_motive_csv(M, types=["Rigid Body"])
    assert rb.marker_names == ("Base",)
    np.testing.assert_allclose(rb.positions_m[:, 0], [[0.12, 0.035, -0.08]] * 12, atol=1e-6)


def test_marker_selection_by_short_name_and_order():
    take = read_motive_csv(CM, markers=["M4", "Finger:M1"])
    assert take.marker_names == ("Finger:M4", "Finger:M1")
    np.testing.assert_allclose(
        take.positions_m, expected_positions_m()[:, [3, 0]], atol=1e-8, equal_nan=True
    )
    sub = read_motive_csv(CM).select(["M2"])
    assert sub.marker_names == ("Finger:M2",)
    with pytest.raises(SoftshapeError, match=r"no marker 'M9'.*'Finger:M1'"):
        read_motive_csv(CM, markers=["M9"])
    with pytest.raises(SoftshapeError, match="selected twice"):
        read_motive_csv(CM, markers=["M1", "Finger:M1"])


def test_result_is_immutable():
    take = read_motive_csv(MM)
    with pytest.raises(ValueError):
        take.positions_m[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        take.frame_rate_hz = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        take.metadata["Take Name"] = "x"  # type: ignore[index]


def test_zero_order_hold_lookup():
    take = read_motive_csv(CM)
    t = take.times_s
    assert take.frame_index_at(t[3]) == 3
    assert take.frame_index_at(t[3] + 0.5 / 120) == 3
    assert take.frame_index_at(t[0] - 1.0) == 0
    assert take.frame_index_at(t[-1] + 10.0) == 11
    np.testing.assert_array_equal(take.positions_at(t[7] + 1e-4), take.positions_m[7])
    assert take.visible.shape == (12, 5)
    assert not take.visible[5, 2] and take.visible[4, 2]


# ---------------------------------------------------------------------------------- frames


def test_y_up_to_z_up_is_a_proper_rotation_taking_y_to_z():
    r = rotation_matrix(Y_UP_TO_Z_UP)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1])


def test_transformed_take_preserves_distances_and_moves_up_axis():
    take = read_motive_csv(MM, markers=FINGER)
    t = np.array([0.1, -0.2, 0.3])
    w = take.transformed(Y_UP_TO_Z_UP, translation_m=t)
    assert w.up_axis == "+Z"
    np.testing.assert_allclose(
        w.positions_m, take.positions_m @ Y_UP_TO_Z_UP.T + t, atol=1e-15, equal_nan=True
    )
    d0 = np.linalg.norm(take.positions_m[:, 3] - take.positions_m[:, 0], axis=-1)
    d1 = np.linalg.norm(w.positions_m[:, 3] - w.positions_m[:, 0], axis=-1)
    np.testing.assert_allclose(d0, d1, atol=1e-12)
    # the planar arc of Motive's XY plane lies in the world XZ plane at y = 0.080 - 0.2
    np.testing.assert_allclose(w.positions_m[..., 1][np.isfinite(w.positions_m[..., 1])], -0.12)


def test_quaternion_and_matrix_agree():
    # 90 degrees about X, scalar first
    q = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])
    np.testing.assert_allclose(rotation_matrix(q), Y_UP_TO_Z_UP, atol=1e-15)
    p = np.array([[1.0, 2.0, 3.0], [np.nan, np.nan, np.nan]])
    out = motive_to_world(p, rotation=q)
    np.testing.assert_allclose(out[0], [1.0, -3.0, 2.0], atol=1e-15)
    assert np.all(np.isnan(out[1]))


@pytest.mark.parametrize(
    ("rot", "match"),
    [
        (np.diag([1.0, 1.0, -1.0]), "determinant -1"),
        (np.eye(3) * 2.0, "not orthonormal"),
        (np.zeros(4), "zero quaternion"),
        (np.eye(2), r"shape \(2, 2\)"),
    ],
)
def test_bad_rotations_are_refused(rot, match):
    with pytest.raises(SoftshapeError, match=match):
        rotation_matrix(rot)


# ---------------------------------------------------------------------------------- errors


def _variant(tmp_path: Path, src: Path, old: str, new: str, count: int = 1) -> Path:
    text = src.read_bytes().decode("utf-8")
    assert old in text
    out = tmp_path / src.name
    out.write_text(text.replace(old, new, count), encoding="utf-8", newline="")
    return out


def test_units_table():
    assert dict(LENGTH_UNITS_M) == {"Meters": 1.0, "Centimeters": 0.01, "Millimeters": 0.001}


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("Format Version", "Format", r"line 1: not a Motive CSV export"),
        ("Length Units,Millimeters", "Length Units,Furlongs", r"line 1: Length Units 'Furlongs'"),
        (
            "Capture Frame Rate,120.000000,Export Frame Rate,120.000000",
            "Capture Frame Rate,x,Export Frame Rate,-1",
            "line 1: frame rate '-1'",
        ),
        ("\r\n,Name,", "\r\n,Nome,", r"line 4: unknown header row 'Nome'"),
        ("Frame,Time (Seconds)", "Frame,Time", r"line 7: second column is \['Time'\]"),
        ("Frame,Time (Seconds)", "Frames,Time (Seconds)", r"line 7: unexpected header row"),
        ("\r\n3,0.025000,", "\r\n3,0.025000,abc", r"line 11: marker 'Finger:M1' .*'abc"),
        ("\r\n3,0.025000,", "\r\n3,0.025000,1,", r"line 11: 15 cells, the header has 14"),
        ("\r\n4,0.033333,", "\r\n4,0.003333,", r"line 12: time 0.003333 s does not increase"),
        ("\r\n4,0.033333,", "\r\nfour,0.033333,", r"line 12: frame number 'four'"),
        (
            "Position,Position,Position,Position",
            "Position,Rotation,Position,Position",
            r"line 7: column 3 \(Marker 'Finger:M1' Position\): expected three columns",
        ),
    ],
)
def test_malformed_files_name_file_and_line(tmp_path, old, new, match):
    bad = _variant(tmp_path, MM, old, new)
    with pytest.raises(MotiveFormatError, match=match) as info:
        read_motive_csv(bad)
    assert str(bad) in str(info.value)


def test_short_row_names_its_line(tmp_path):
    text = MM.read_bytes().decode("utf-8").split("\r\n")
    text[10] = ",".join(text[10].split(",")[:-2])  # drop two cells of frame 3
    bad = tmp_path / "short.csv"
    bad.write_text("\r\n".join(text), encoding="utf-8", newline="")
    with pytest.raises(MotiveFormatError, match=r"short.csv, line 11: 12 cells, the header has 14"):
        read_motive_csv(bad)


def test_missing_length_units_needs_an_explicit_unit(tmp_path):
    bad = _variant(tmp_path, MM, ",Length Units,Millimeters", "")
    with pytest.raises(MotiveFormatError, match=r"no 'Length Units'.*length_unit="):
        read_motive_csv(bad)
    take = read_motive_csv(bad, length_unit="Millimeters", markers=FINGER)
    np.testing.assert_allclose(take.positions_m, expected_positions_m(), atol=1e-9, equal_nan=True)


def test_header_only_file_and_missing_types(tmp_path):
    lines = MM.read_bytes().decode("utf-8").split("\r\n")
    empty = tmp_path / "empty.csv"
    empty.write_text("\r\n".join(lines[:7]) + "\r\n", encoding="utf-8", newline="")
    with pytest.raises(MotiveFormatError, match="line 7: no data rows"):
        read_motive_csv(empty)
    with pytest.raises(MotiveFormatError, match=r"no Position columns of type \['Bone'\]"):
        read_motive_csv(MM, types=["Bone"])


def test_other_up_axis_is_recorded_and_checked():
    assert read_motive_csv(MM, up_axis="z").up_axis == "+Z"
    assert read_motive_csv(MM, up_axis="-Y").up_axis == "-Y"
    with pytest.raises(SoftshapeError, match="up_axis = 'W'"):
        read_motive_csv(MM, up_axis="W")


def test_missing_file():
    with pytest.raises(FileNotFoundError):
        read_motive_csv(DATA / "no_such_take.csv")
