"""The sweeps' batched rod solves: the same solutions as ``solve_statics``, array for array.

:class:`RodBatch` keeps the load set-up and one shooter per grid for many pressure vectors;
:class:`RodStack` queries the stations of many solutions at once.
"""

from __future__ import annotations

import numpy as np
import pytest

from softshape import SoftshapeError, load_robot
from softshape.mechanics import Loads, PointLoad, RodSection, RodSpec, solve_statics
from softshape.mechanics._rod_batch import RodBatch, RodStack

_FIELDS = ("s_m", "p", "R", "n", "m", "u", "pressures_pa")
_SCALARS = (
    "success",
    "status",
    "message",
    "residual",
    "nit",
    "nfev",
    "error_estimate_m",
    "segments",
)


def _assert_same(a, b) -> None:
    for k in _FIELDS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    np.testing.assert_array_equal(a._cache["quat"], b._cache["quat"])
    for k in _SCALARS:
        assert getattr(a, k) == getattr(b, k), k
    assert a.loads is b.loads and a.spec is b.spec and a.jacobians is None


def _pressures(robot, n: int, top_pa: float, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, top_pa, (n, robot.n_chambers))


def _cases():
    cbha, fea2 = load_robot("cbha"), load_robot("fea-2")
    g_c, g_f = np.asarray(cbha.gravity_m_s2), np.asarray(fea2.gravity_m_s2)
    return {
        # one segment; a payload and a point load; the two load sets alternate
        "cbha": (
            cbha,
            [
                Loads(gravity=g_c),
                Loads(
                    gravity=g_c,
                    tip_force=(0.0, 0.0, -0.2 * 9.81),
                    point_loads=[PointLoad(0.12, force=(0.3, 0.0, 0.0))],
                ),
            ],
            120e3,
        ),
        # multiple shooting, and load continuation (the tension of the second load set)
        "fea-2": (
            fea2,
            [
                Loads(gravity=g_f, tip_force=(2.0, 0.0, 0.0)),
                Loads(gravity=g_f, tip_force=(10.0, 0, 0)),
            ],
            50e3,
        ),
    }


@pytest.mark.parametrize("name", ["cbha", "fea-2"])
def test_batched_solves_equal_solve_statics_array_for_array(name):
    robot, load_sets, top = _cases()[name]
    spec = robot.rod_spec()
    P = _pressures(robot, 40, top, seed=3)
    P[7] = P[6]  # the same grid twice in a row
    batches = [RodBatch(spec, ld) for ld in load_sets]
    prev_ref = prev_bat = None
    seen = []
    for i, p in enumerate(P):
        k = (i // 3) % len(load_sets)  # runs of samples per load set: warm starts across both
        cold = i % 5 == 0  # and some cold starts
        ref = solve_statics(spec, p, load_sets[k], initial=None if cold else prev_ref)
        got = batches[k].solve(p, None if cold else prev_bat)
        _assert_same(got, ref)
        seen.append((got, {f: getattr(got, f).copy() for f in _FIELDS}))
        if ref.success:
            prev_ref = ref
        if got.success:
            prev_bat = got
    assert any("continuation" in s.message for s, _ in seen) == (name == "fea-2")
    assert any(s.segments > 1 for s, _ in seen) == (name == "fea-2")
    # later solves on a kept shooter never show in an earlier solution
    for sol, kept in seen:
        for f in _FIELDS:
            np.testing.assert_array_equal(getattr(sol, f), kept[f], err_msg=f)
    # the batch kept a shooter per grid and segment count: fewer than solves
    assert sum(len(b._shooters) for b in batches) < len(P)


@pytest.mark.parametrize("name", ["cbha", "fea-2"])
def test_rows_set_up_at_once_equal_solve_statics_array_for_array(name):
    # the set-up of all rows at once (section parameters, step and segment counts, residual
    # floors) is the same arithmetic as a single solve's
    robot, load_sets, top = _cases()[name]
    spec = robot.rod_spec()
    P = _pressures(robot, 30, top, seed=5)
    P[4] = P[3]
    P[9] = 0.0  # the straight rod
    for loads in load_sets:
        sols = RodBatch(spec, loads).solve_rows(P)
        assert len(sols) == len(P)
        for p, got in zip(P, sols, strict=True):
            _assert_same(got, solve_statics(spec, p, loads))
        assert len({s.s_m.size for s in sols}) > 1  # rows on different grids
    # a solution in a list never shares its arrays with another one
    assert not np.shares_memory(sols[3].p, sols[4].p)
    assert RodBatch(spec, load_sets[0]).solve_rows(np.empty((0, robot.n_chambers))) == []


@pytest.mark.parametrize("name", ["cbha", "fea-2"])
def test_station_rows_equal_the_stations_of_the_solutions(name):
    # the section ends taken from the solver's nodes (no solutions built) are the floats of
    # the solutions' stations; solves that need more than their first Newton run (the load
    # continuation of fea-2's second load set) and stations that are not nodes are made in full
    robot, load_sets, top = _cases()[name]
    spec = robot.rod_spec()
    P = _pressures(robot, 30, top, seed=7)
    P[4] = P[3]
    P[9] = 0.0
    br = robot.section_breaks_m
    off_node = np.array([0.0, 0.37 * robot.length_m, robot.length_m])
    n_full = 0
    for loads in load_sets:
        sols = RodBatch(spec, loads).solve_rows(P)
        n_full += sum("continuation" in s.message for s in sols)
        for s in (br, off_node):
            got = RodBatch(spec, loads).station_rows(P, s)
            pos, tan = RodStack(sols).at_stations(s)
            np.testing.assert_array_equal(got.positions_m, pos)
            np.testing.assert_array_equal(got.tangents, tan)
            np.testing.assert_array_equal(got.success, [s.success for s in sols])
            np.testing.assert_array_equal(got.nit, [s.nit for s in sols])
            np.testing.assert_array_equal(got.status, [int(s.status) for s in sols])
            np.testing.assert_array_equal(got.residual, [s.residual for s in sols])
            assert got.message == ["" if s.success else s.message for s in sols]
    assert (n_full > 0) == (name == "fea-2")
    empty = RodBatch(spec, load_sets[0]).station_rows(np.empty((0, robot.n_chambers)), br)
    assert empty.positions_m.shape == empty.tangents.shape == (0, br.size, 3)


def test_station_rows_of_failed_solves_are_those_of_their_solutions():
    # a compressive tip force of 50 N buckles the straight cbha: only an unstable equilibrium
    # (status 4, the fields hold the last iterate); bent rows converge with load continuation
    robot = load_robot("cbha")
    spec = robot.rod_spec()
    down = -50.0 * np.asarray(robot.base_tangent)
    loads = Loads(gravity=np.asarray(robot.gravity_m_s2), tip_force=tuple(down))
    P = np.zeros((4, robot.n_chambers))
    P[1, 0] = 0.3 * robot.pressure_bounds_pa[0, 1]
    P[2] = 0.2 * robot.pressure_bounds_pa[:, 1]
    P[3, 4] = 0.5 * robot.pressure_bounds_pa[4, 1]
    br = robot.section_breaks_m
    sols = RodBatch(spec, loads).solve_rows(P)
    got = RodBatch(spec, loads).station_rows(P, br)
    assert not all(s.success for s in sols) and any(s.success for s in sols)
    pos, tan = RodStack(sols).at_stations(br)
    np.testing.assert_array_equal(got.positions_m, pos)
    np.testing.assert_array_equal(got.tangents, tan)
    np.testing.assert_array_equal(got.success, [s.success for s in sols])
    np.testing.assert_array_equal(got.status, [int(s.status) for s in sols])
    np.testing.assert_array_equal(got.residual, [s.residual for s in sols])
    assert got.message == ["" if s.success else s.message for s in sols]
    assert any("unstable equilibrium" in m for m in got.message)


def test_station_rows_of_a_rod_without_chambers():
    sec = RodSection(
        length_m=0.1,
        youngs_modulus_pa=4e5,
        shear_modulus_pa=4e5 / 3,
        second_moment_m4=1.6e-8,
        linear_density_kg_m=0.2,
    )
    spec = RodSpec(sections=[sec, sec])
    loads = Loads(gravity=(0.0, -9.81, 0.0))
    got = RodBatch(spec, loads).station_rows(np.empty((2, 0)), [0.0, 0.1, 0.2])
    ref = solve_statics(spec, [], loads)
    pos, tan = RodStack([ref, ref]).at_stations(np.array([0.0, 0.1, 0.2]))
    np.testing.assert_array_equal(got.positions_m, pos)
    np.testing.assert_array_equal(got.tangents, tan)
    assert got.success.all() and pos[0, -1, 1] < -0.01  # it sags


def test_rows_check_their_arguments():
    robot = load_robot("cbha")
    spec = robot.rod_spec()
    batch = RodBatch(spec, Loads(gravity=(0, 0, 0)))
    with pytest.raises(SoftshapeError, match=r"shape \(6,\): expected \(m, 6\)"):
        batch.solve_rows(np.zeros(robot.n_chambers))
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        batch.solve_rows(np.zeros((2, robot.n_chambers + 1)))
    P = np.zeros((3, robot.n_chambers))
    P[1, 2] = np.nan
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        batch.solve_rows(P)
    # a vacuum beyond Young's modulus in one row: the error names the section, as solve's
    fea2 = load_robot("fea-2")
    P = np.zeros((3, fea2.n_chambers))
    P[1, -1] = -1e6
    batch = RodBatch(fea2.rod_spec(), Loads(gravity=(0, 0, 0)))
    with pytest.raises(SoftshapeError, match=r"section 1 has E \+ P = -600000 Pa <= 0"):
        batch.solve_rows(P)


def test_batch_checks_its_arguments():
    robot = load_robot("cbha")
    spec = robot.rod_spec()
    with pytest.raises(SoftshapeError, match="explicit gravity"):
        RodBatch(spec, Loads())
    with pytest.raises(SoftshapeError, match="RodSpec"):
        RodBatch("cbha", Loads(gravity=(0, 0, 0)))
    batch = RodBatch(spec, Loads(gravity=(0, 0, 0)))
    with pytest.raises(SoftshapeError, match="pressures_pa"):
        batch.solve(np.zeros(robot.n_chambers + 1))
    with pytest.raises(SoftshapeError, match="RodSolution"):
        batch.solve(np.zeros(robot.n_chambers), initial="warm")


@pytest.mark.parametrize("name", ["cbha", "fea-2"])
def test_stack_queries_equal_those_of_each_solution(name):
    robot, load_sets, top = _cases()[name]
    spec = robot.rod_spec()
    sols = []
    for k, ld in enumerate(load_sets):
        batch = RodBatch(spec, ld)
        for p in _pressures(robot, 12, top, seed=5 + k):
            sols.append(batch.solve(p, sols[-1] if sols else None))
    sols.append(sols[0])  # the same stations as an earlier one
    stack = RodStack(sols)
    assert len(stack.groups) < len(sols)
    for n in (2, 21, 8000):  # 8000 points: the station search in several blocks of grids
        pts = stack.points(n)
        for j, sol in enumerate(sols):
            np.testing.assert_array_equal(pts[j], sol.points(n))
    np.testing.assert_array_equal(stack.tip_positions, [s.tip_position for s in sols])
    np.testing.assert_array_equal(stack.tip_rotations, [s.tip_rotation for s in sols])
    # stations (the section ends): their values; elsewhere the interpolated ones
    br = robot.section_breaks_m
    pos, tan = stack.at_stations(br)
    for j, sol in enumerate(sols):
        idx = np.searchsorted(sol.s_m, br, side="left")
        np.testing.assert_array_equal(pos[j], sol.p[idx])
        np.testing.assert_array_equal(tan[j], sol.R[idx, :, 2])
    s = np.array([0.0, 0.37 * robot.length_m, robot.length_m])
    pos, tan = stack.at_stations(s)
    for j, sol in enumerate(sols):
        np.testing.assert_array_equal(pos[j], sol.at(s))
        np.testing.assert_array_equal(tan[j], sol.tangents(s))


def test_stack_of_no_solutions():
    stack = RodStack([])
    pos, tan = stack.at_stations(np.array([0.0, 0.1]))
    assert pos.shape == tan.shape == (0, 2, 3)
    assert stack.points(5).shape == (0, 5, 3)
    assert stack.tip_positions.shape == (0, 3) and stack.tip_rotations.shape == (0, 3, 3)
