"""Results built without ``__init__`` carry every field of their dataclass."""

from __future__ import annotations

import dataclasses

import numpy as np

from softshape import load_robot
from softshape.mechanics import Loads, RodSolution, solve_statics
from softshape.models.inverse import InverseResult


def test_rod_solution_has_every_field():
    robot = load_robot("fea-1")
    sol = solve_statics(robot.rod_spec(), [20e3], Loads(gravity=(0.0, 0.0, -9.81)))
    names = {f.name for f in dataclasses.fields(RodSolution)}
    assert set(vars(sol)) >= names
    assert set(vars(sol)) - names == set()
    # and the frozen dataclass's machinery works on it
    again = dataclasses.replace(sol, message="x")
    assert again.message == "x" and np.array_equal(again.p, sol.p)


def test_pressures_only_inverse_result_has_every_field():
    robot = load_robot("cbha")
    no = Loads(gravity=(0.0, 0.0, 0.0))
    curve = robot.forward(np.array([30e3, 60e3, 0, 0, 0, 60e3]), loads=no, model="ph-eb").curve
    r = robot.inverse(curve, loads=no, evaluate=False)
    names = {f.name for f in dataclasses.fields(InverseResult)}
    # some fields are built on first access (docs/speed.md); once read, all are there
    values = {name: getattr(r, name) for name in names}
    assert set(vars(r)) == names and values.keys() == names
    assert r.success and r.shape is None and np.isnan(r.sme_m)
