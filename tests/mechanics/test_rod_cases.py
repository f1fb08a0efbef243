"""The rods of the project written out from the physics spec agree with the robot files."""

from __future__ import annotations

import numpy as np
import pytest

from _support.rod_cases import FEA_BASE, cbha, fea1, fea2
from softshape.robots import load_robot


def test_builders_match_robots_md_tables():
    f2 = fea2()
    assert f2.length_m == pytest.approx(0.120)
    assert f2.n_chambers == 2
    c = cbha()
    assert c.length_m == pytest.approx(0.300)
    assert [ch.section for ch in c.chambers] == [0, 0, 0, 1, 1, 1]
    # the chamber at 90 deg bends away from itself: moment direction (1, 0, 0)
    np.testing.assert_allclose(c.chambers[0].moment_per_pa, [3.6e-5, 0.0, 0.0], atol=1e-20)
    np.testing.assert_allclose(FEA_BASE[:, 2], [1.0, 0.0, 0.0])
    assert np.linalg.det(FEA_BASE) == pytest.approx(1.0)


def test_builders_agree_with_the_robot_files():
    for name, mine in (("fea-1", fea1()), ("fea-2", fea2()), ("cbha", cbha())):
        theirs = load_robot(name).rod_spec()
        assert theirs.sections == mine.sections
        assert len(theirs.chambers) == len(mine.chambers)
        for a, b in zip(theirs.chambers, mine.chambers, strict=True):
            assert a.section == b.section
            assert a.angle_rad == pytest.approx(b.angle_rad, abs=1e-12)
            assert a.psi_m3 == pytest.approx(b.psi_m3)
        np.testing.assert_allclose(theirs.base_rotation, mine.base_rotation, atol=1e-12)
        np.testing.assert_allclose(theirs.base_position_m, mine.base_position_m, atol=1e-15)
