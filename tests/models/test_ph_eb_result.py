"""The pressures-only PH-EB inverse from a spline target: one kernel call, a lazy result."""

from __future__ import annotations

import copy
import dataclasses
import pickle
import warnings

import numpy as np
import pytest

from softshape import InverseStatus, load_robot
from softshape.curves import CurveWarning
from softshape.mechanics import Loads
from softshape.models.inverse import InverseResult

NO = Loads(gravity=(0.0, 0.0, 0.0))
LAZY = ("saturated", "section_curvatures", "section_residuals_nm")


def _target(robot, P):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        return robot.forward(np.asarray(P, dtype=float), loads=NO, model="ph-eb").curve


@pytest.mark.parametrize("name", ["cbha", "fea-2", "fea-1"])
def test_lazy_fields_equal_those_of_the_evaluated_inverse(name):
    robot = load_robot(name)
    lo, hi = robot.pressure_bounds_pa.T
    rng = np.random.default_rng(7)
    for P in (rng.uniform(lo, hi), rng.uniform(lo, hi), rng.uniform(lo, hi)):
        curve = _target(robot, P)
        fast = robot.inverse(curve, loads=NO, evaluate=False)
        full = robot.inverse(curve, loads=NO)
        assert "_lazy" in vars(fast)  # the fast path was taken
        assert fast.success and fast.status == InverseStatus.REACHED
        assert fast.message == "target reached" and fast.method == "ph-eb"
        np.testing.assert_array_equal(fast.pressures_pa, full.pressures_pa)
        for f in (*LAZY, "load_moments_nm"):
            np.testing.assert_array_equal(getattr(fast, f), getattr(full, f))
        assert fast.saturated.dtype == bool and fast.saturated.shape == (robot.n_chambers,)
        assert fast.section_curvatures.shape == (robot.n_sections, 3)
        assert "_lazy" not in vars(fast)  # built once, on first access


def test_lazy_result_copies_pickles_and_prints():
    robot = load_robot("cbha")
    curve = _target(robot, [30e3, 60e3, 0, 0, 0, 60e3])
    r = robot.inverse(curve, loads=NO, evaluate=False)
    for other in (
        copy.copy(r),
        copy.deepcopy(r),
        pickle.loads(pickle.dumps(r)),
        dataclasses.replace(r, message="x"),
    ):
        assert isinstance(other, InverseResult)
        np.testing.assert_array_equal(other.saturated, r.saturated)
        np.testing.assert_array_equal(other.section_curvatures, r.section_curvatures)
    assert "saturated=array([" in repr(r)
    assert dataclasses.asdict(r).keys() == {f.name for f in dataclasses.fields(InverseResult)}
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        _ = r.nonexistent
    assert not hasattr(r, "__setstate__") or callable(r.__setstate__)


def test_unreachable_and_loaded_targets_take_the_general_path():
    robot = load_robot("cbha")
    lo, hi = robot.pressure_bounds_pa.T
    curve = _target(robot, [30e3, 60e3, 0, 0, 0, 60e3])
    # the robot's own weight: the load moments along the target come between the kernels
    loaded = robot.inverse(curve, evaluate=False)
    assert "_lazy" not in vars(loaded) and loaded.load_moments_nm.any()
    # the paper's coupled equations: not the one-kernel case
    paper = robot.inverse(curve, loads=NO, method="ph-eb-paper", evaluate=False)
    assert "_lazy" not in vars(paper)
    # a curvature beyond the bounds (a robot with a quarter of the pressure range)
    weak = dataclasses.replace(
        robot,
        chambers=tuple(
            dataclasses.replace(c, max_pressure_pa=c.max_pressure_pa / 4) for c in robot.chambers
        ),
    )
    P = lo.copy()
    P[[0, 3]] = hi[[0, 3]]
    far = weak.inverse(_target(robot, P), loads=NO, evaluate=False)
    assert "_lazy" not in vars(far)
    assert not far.success and far.status == InverseStatus.UNREACHABLE
    assert "section 1: curvature not reachable" in far.message and far.saturated.any()
