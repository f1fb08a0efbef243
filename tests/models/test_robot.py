"""The model-layer Robot: a robot description with typed forward/inverse."""

from __future__ import annotations

import inspect
import warnings
from dataclasses import replace

import numpy as np
import pytest

import softshape
from softshape import InverseStatus, RodStatus
from softshape.mechanics.loads import Loads
from softshape.models.inverse import InverseResult
from softshape.models.robot import Robot, load_robot, robot_from_dict
from softshape.models.shape import Shape
from softshape.robots import load_robot_description, robot_to_dict

NO_G = Loads(gravity=(0.0, 0.0, 0.0))


@pytest.fixture(autouse=True)
def _quiet_curve_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", softshape.curves.CurveWarning)
        yield


def test_load_robot_returns_the_model_robot_and_copies_stay_one():
    r = softshape.load_robot("fea-2")
    assert softshape.Robot is Robot and softshape.load_robot is load_robot
    assert type(r) is Robot
    assert type(r.scaled(E=1.1)) is Robot and type(replace(r, name="x")) is Robot
    assert load_robot(r) is r
    d = load_robot_description("fea-2")
    assert type(d) is not Robot and not hasattr(d, "forward")
    rd = load_robot(d)
    assert type(rd) is Robot and rd.sections == d.sections and rd.source == d.source
    assert type(robot_from_dict(robot_to_dict(d))) is Robot


def test_forward_and_inverse_have_real_signatures():
    for meth, ret in ((Robot.forward, "Shape"), (Robot.inverse, "InverseResult")):
        sig = inspect.signature(meth)
        assert sig.return_annotation == ret
        kinds = {p.kind for p in sig.parameters.values()}
        assert inspect.Parameter.VAR_KEYWORD not in kinds
    inv = inspect.signature(Robot.inverse).parameters
    assert inv["max_nfev"].default == 50 and inv["evaluate"].default is True
    assert "n_fit_points" in Robot.inverse.__doc__


def test_the_methods_are_the_model_functions():
    r = softshape.load_robot("cbha")
    P = [120e3, 0, 30e3, 0, 90e3, 10e3]
    a = r.forward(P, loads=NO_G, model="ph-eb")
    b = softshape.models.forward.forward(r, P, loads=NO_G, model="ph-eb")
    np.testing.assert_array_equal(a.points(50), b.points(50))
    res = r.inverse(a.curve, loads=NO_G, evaluate=False)
    assert isinstance(res, InverseResult)
    np.testing.assert_allclose(res.pressures_pa, P, rtol=1e-6, atol=1.0)


def test_result_statuses_are_the_enums():
    r = softshape.load_robot("fea-2")
    shp = r.forward([20e3, 45e3])
    assert isinstance(shp, Shape) and shp.status is RodStatus.CONVERGED
    assert r.forward([20e3, 45e3], loads=NO_G, model="ph-eb").status is RodStatus.CONVERGED
    res = r.inverse(shp)
    assert res.status is InverseStatus.REACHED and res.success and res.shape is not None
    quick = r.inverse(shp, evaluate=False)
    assert quick.shape is None and quick.status is InverseStatus.REACHED
    assert np.isnan(quick.sme_m)


def test_optimal_out_of_evaluations_is_not_converged():
    """least_squares status 0 (evaluation budget spent) is not a success."""
    r = softshape.load_robot("fea-2")
    ld = r.loads(scenario="payload-200g") if r.scenarios else None
    target = r.forward([30e3, 10e3], loads=ld).points(400)
    done = r.inverse(target, loads=ld, method="optimal")
    assert done.success and done.status is InverseStatus.REACHED
    cut = r.inverse(target, loads=ld, method="optimal", max_nfev=1)
    assert cut.status is InverseStatus.NOT_CONVERGED and not cut.success
    assert "did not converge" in cut.message
    lo, hi = r.pressure_bounds_pa.T
    assert np.all(cut.pressures_pa >= lo) and np.all(cut.pressures_pa <= hi)


def test_batch_evaluator_takes_a_robot_or_a_name():
    pytest.importorskip("pyarrow")  # the sweep extra
    from softshape.sweeps.batch import BatchEvaluator
    from softshape.sweeps.spec import grid_spec

    spec = grid_spec("fea-2", "p1=0:40kPa:3,p2=0:40kPa:2", models="rod,ph-eb", n_points=8)
    chunk = spec.chunk(0)
    ev = BatchEvaluator(gravity=False)
    by_name = ev("fea-2", chunk, models=spec.models, n_points=8)
    by_robot = ev(softshape.load_robot("fea-2"), chunk, models=spec.models, n_points=8)
    cols = [c for c in by_name.column_names if not c.endswith("time_s")]
    assert by_name.select(cols).equals(by_robot.select(cols))
