"""The controller's CSV log: written row by row, read back into columns, clear read errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softshape._validation import SoftshapeError
from softshape.control.log import CsvLog, log_columns, read_log


def test_rows_read_back_with_text_columns_and_nan(tmp_path):
    p = tmp_path / "run.csv"
    log = CsvLog(p, ["P1", "P2"])
    log.row((0, 0.0, math.nan, "rampdown", 1.0, 2.0, 3.0, 4.0, 1e-4, math.nan, 0.5, 0.25, ""))
    log.row((1, 0.002, 0.0, "control", 5.0, 6.0, 7.0, 8.0, 2e-4, 1e-5, 0.4, 0.2, "meas|sat"))
    log.close()
    lg = read_log(p)
    assert list(lg) == log_columns(["P1", "P2"])
    np.testing.assert_array_equal(lg["cycle"], [0, 1])
    np.testing.assert_array_equal(lg["cmd_P2_pa"], [2.0, 6.0])
    assert math.isnan(lg["traj_s"][0]) and lg["traj_s"][1] == 0.0
    assert lg["phase"].tolist() == ["rampdown", "control"]
    assert lg["flags"].tolist() == ["", "meas|sat"]


def test_a_log_with_only_its_header_has_empty_columns(tmp_path):
    p = tmp_path / "empty_run.csv"
    CsvLog(p, ["a"]).close()
    lg = read_log(p)
    assert lg["cycle"].shape == (0,) and lg["flags"].shape == (0,)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (None, r"log .*nope.csv: file not found"),
        ("", r"log .*bad.csv: empty file"),
        ("cycle,time_s,phase\n0,0.0,control\n1,x,control\n", r"line 3: time_s = 'x' is not a"),
    ],
)
def test_read_errors_name_the_file_and_the_line(tmp_path, text, match):
    p = tmp_path / ("nope.csv" if text is None else "bad.csv")
    if text is not None:
        p.write_text(text)
    with pytest.raises(SoftshapeError, match=match):
        read_log(p)
