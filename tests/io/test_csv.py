"""The shared CSV table reader (softshape.io._csv) and the point-list reader built on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softshape import SoftshapeError
from softshape.io._csv import read_csv_table
from softshape.io.points_csv import PointsFileError, read_points_csv, write_points_csv


class _Custom(SoftshapeError):
    pass


def test_header_rows_and_line_numbers(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("\ufeff# a comment\n\n  X_mm , y_mm,Note\n1, 2,a\n  # another\n,,\n3,4.5e0,b\n")
    t = read_csv_table(f)
    assert t.header == ("x_mm", "y_mm", "note") and t.header_line == 3
    assert t.lines == (4, 7) and t.rows == (("1", "2", "a"), ("3", "4.5e0", "b"))
    np.testing.assert_array_equal(t.numbers(["y_mm", "x_mm"]), [[2.0, 1.0], [4.5, 3.0]])
    assert read_csv_table(f, lower=False).header[0] == "X_mm"


@pytest.mark.parametrize(("sep", "text"), [(";", "a;b\n1;2\n"), ("\t", "a\tb\n1\t2\n")])
def test_delimiter_detected_from_the_header(tmp_path, sep, text):
    f = tmp_path / "t.csv"
    f.write_text(text)
    t = read_csv_table(f, delimiter=None)
    assert t.header == ("a", "b") and t.numbers(["a", "b"]).tolist() == [[1.0, 2.0]]
    assert read_csv_table(f).header == (text.split("\n")[0],)  # "," only by default


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("a,b\n1,2\n3\n", r"t\.csv: line 3: no value for b"),
        ("a,b\n1,2\n3,\n", r"line 3: no value for b"),
        ("a,b\n1,x\n", r"line 2: b = 'x' is not a number"),
        ("a,b\n1,inf\n", r"line 2: b = 'inf' is not finite"),
    ],
)
def test_number_errors_name_the_line_and_column(tmp_path, body, match):
    f = tmp_path / "t.csv"
    f.write_text(body)
    with pytest.raises(_Custom, match=match):
        read_csv_table(f, error=_Custom).numbers(["a", "b"])


def test_blank_cells_and_missing_columns(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("a,b\n1,\n2,3\n")
    v = read_csv_table(f).numbers(["a", "b"], blank=math.nan)
    assert v[0, 0] == 1.0 and math.isnan(v[0, 1]) and v[1, 1] == 3.0
    with pytest.raises(SoftshapeError, match=r"no column 'c' \(columns: \['a', 'b'\]\)"):
        read_csv_table(f).numbers(["c"])


def test_file_errors(tmp_path):
    with pytest.raises(SoftshapeError, match=r"nope\.csv: file not found"):
        read_csv_table(tmp_path / "nope.csv")
    b = tmp_path / "b.csv"
    b.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(SoftshapeError, match="not a UTF-8 text file"):
        read_csv_table(b)
    with pytest.raises(SoftshapeError, match="cannot read"):
        read_csv_table(tmp_path)
    e = tmp_path / "e.csv"
    e.write_text("# nothing\n\n")
    with pytest.raises(SoftshapeError, match=r"empty file \(expected a header x,y\)"):
        read_csv_table(e, expected_header="x,y")
    d = tmp_path / "d.csv"
    d.write_text("id,a,A\n1,2,3\n")
    with pytest.raises(SoftshapeError, match=r"column\(s\) \['a'\] appear more than once"):
        read_csv_table(d, unique_columns=True)
    assert read_csv_table(d).header == ("id", "a", "a")


def test_points_csv_round_trip_and_errors(tmp_path):
    pts = np.array([[0.0, 0.001, 0.002], [0.01, 0.02, -0.03], [0.1, 0.2, 0.3]])
    f = tmp_path / "p.csv"
    write_points_csv(f, pts, s_m=np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(read_points_csv(f), pts, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(read_points_csv(f, dims=2), pts[:, :2], rtol=1e-9, atol=1e-15)
    with pytest.raises(SoftshapeError, match=r"dims = 4: expected an integer in \[2, 3\]"):
        read_points_csv(f, dims=4)
    g = tmp_path / "g.csv"
    g.write_text("x_mm,y_mm\n1,2\n3,4\n")
    with pytest.raises(PointsFileError, match="lacks the columns x_mm,y_mm,z_mm"):
        read_points_csv(g)
    g.write_text("x_m,y_m,z_m\n# one point\n1,2,3\n")
    with pytest.raises(PointsFileError, match=r"1 point\(s\): expected at least 2"):
        read_points_csv(g)
    g.write_text("x_m,y_m,z_m\n1,2,3\n1,nan,3\n")
    with pytest.raises(PointsFileError, match=r"line 3: y_m = 'nan' is not finite"):
        read_points_csv(g)
