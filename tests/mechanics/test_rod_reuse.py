"""Set-up the rod solver keeps from solve to solve: grids per load set, reused work arrays.

A solve on a load set that has seen other solves must give the same bits as the first solve on
a fresh, equal load set, and the work arrays handed from one solve to the next must never show
in an earlier solution.
"""

from __future__ import annotations

import numpy as np
import pytest

from _support.rod_cases import CBHA_G, cbha
from softshape import SoftshapeError, load_robot
from softshape.mechanics import Loads, PointLoad, solve_statics
from softshape.mechanics._grid import _load_setup

_FIELDS = ("s_m", "p", "R", "n", "m", "u", "pressures_pa")
_SCALARS = ("success", "status", "message", "residual", "nit", "nfev", "error_estimate_m")


def _loads() -> Loads:
    return Loads(
        gravity=CBHA_G,
        tip_force=(0.0, 0.0, -0.2 * 9.81),
        point_loads=[PointLoad(0.05, force=(0.1, 0.0, 0.0))],
    )


def _snapshot(sol) -> dict:
    out = {k: getattr(sol, k).copy() for k in _FIELDS}
    out.update({k: getattr(sol, k) for k in _SCALARS})
    out["frames_mid"] = sol.frames(np.array([0.5 * sol.spec.length_m]))
    if sol.jacobians is not None:
        out["tip_jacobian"] = sol.jacobians.tip.copy()
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k, v in a.items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(v, b[k], err_msg=k)
        else:
            assert v == b[k], k


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"jacobian": True}, {"segments": 3, "jacobian": True}, {"tol_m": 1e-5}],
    ids=["cold", "jacobian", "three-segments", "loose"],
)
def test_a_solve_after_others_on_the_same_loads_is_bit_identical_to_a_fresh_one(kwargs):
    spec = cbha()
    P1 = np.array([150e3, 0.0, 20e3, 0.0, 0.0, 10e3])
    P2 = P1 + np.array([100.0, 0.0, -50.0, 0.0, 80.0, 0.0])  # the same step counts
    shared = _loads()
    first = solve_statics(spec, P1, shared, **kwargs)
    kept = _snapshot(first)
    # other solves on the same grid (same step counts): they reuse the first solve's arrays
    ls = _load_setup(spec, shared)
    assert len(ls.grids) == 1
    (grid,) = ls.grids.values()
    assert any(grid.spare.values())
    solve_statics(spec, P2, shared, **kwargs)
    solve_statics(spec, P2, shared, max_iter=0, **kwargs)  # stops early: buffers half done
    # the first solution still holds its own values
    _assert_same(kept, _snapshot(first))
    warm = solve_statics(spec, P1, shared, initial=first, **kwargs)
    assert len(ls.grids) == 1
    # and the same solve again, or on a fresh equal load set, gives the same bits
    _assert_same(kept, _snapshot(solve_statics(spec, P1, shared, **kwargs)))
    _assert_same(kept, _snapshot(solve_statics(spec, P1, _loads(), **kwargs)))
    fresh_warm = solve_statics(spec, P1, _loads(), initial=first, **kwargs)
    _assert_same(_snapshot(fresh_warm), _snapshot(warm))


def test_grids_per_load_set_are_bounded():
    spec = cbha()
    loads = _loads()
    P = np.array([150e3, 0.0, 0.0, 0.0, 0.0, 0.0])
    for tol in np.geomspace(1e-3, 1e-9, 40):
        assert solve_statics(spec, P, loads, tol_m=float(tol)).success
    assert 0 < len(_load_setup(spec, loads).grids) <= 16


def test_the_default_loads_are_one_object_and_forward_without_loads_uses_them():
    robot = load_robot("fea-2")
    assert robot.default_loads() is robot.default_loads()
    P = np.array([20e3, 10e3])
    a = robot.forward(P)
    b = robot.forward(P, loads=robot.loads())
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.pressures_pa, P)


def test_pressure_bounds_hold_to_one_part_in_a_billion():
    robot = load_robot("fea-2")  # chambers 0 .. 55 kPa
    hi = 55e3
    robot.check_pressures([0.0, hi * (1 + 0.5e-9)])
    robot.check_pressures([-0.5e-9 * hi, hi])
    with pytest.raises(SoftshapeError, match=r"pressures_pa\[1\] = 55000 Pa .*\[0, 55\] kPa"):
        robot.check_pressures([0.0, hi * (1 + 2e-9)])
    with pytest.raises(SoftshapeError, match=r"pressures_pa\[0\] = -0.00011 Pa"):
        robot.check_pressures([-2e-9 * hi, 0.0])
