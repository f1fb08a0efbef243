"""The contact Newton's lean rod solves (``_contact_rod.ContactRod``) against the rod solver:
the same loads as point forces give the same solution, array for array."""

from __future__ import annotations

import numpy as np
import pytest

import softshape
from softshape.mechanics import Loads
from softshape.mechanics._contact_newton import Problem, _with_base_moment
from softshape.mechanics._contact_rod import ContactRod
from softshape.mechanics._solver import _solve_statics


def _cases():
    fea1 = softshape.load_robot("fea-1").rod_spec()
    fea2 = softshape.load_robot("fea-2")
    cbha = softshape.load_robot("cbha").rod_spec()
    no_g = Loads(gravity=(0.0, 0.0, 0.0))
    g2 = Loads(gravity=tuple(fea2.gravity_m_s2), tip_force=(0.01, 0.0, 0.0))
    L1, L2, L3 = fea1.length_m, fea2.rod_spec().length_m, cbha.length_m
    b2 = float(fea2.rod_spec().section_breaks_m[1])
    b3 = float(cbha.section_breaks_m[1])
    return [
        # a tip force (C-clip)
        (fea1, [40e3], no_g, [L1], [[0.9, -0.3, 0.0]]),
        # a stretch of stations, two forces at one station (two obstacles), one on the clamp
        (
            fea1,
            [55e3],
            no_g,
            [0.0, 0.2 * L1, 0.25 * L1, 0.25 * L1, 0.6 * L1, L1],
            [[1, 0, 0], [0.1, 0.2, 0], [0.05, 0.1, 0], [0.02, -0.01, 0], [0, 0.3, 0], [0.2, 0, 0]],
        ),
        # gravity, a tip force of its own, a force on the section break and within 1e-13 L of it
        (
            fea2.rod_spec(),
            [30e3, 30e3],
            g2,
            [b2, b2 + 1e-13 * L2, 0.7 * L2, L2],
            [[0.0, 0.05, 0], [0.01, 0.0, 0], [-0.1, 0.2, 0], [-0.12, 0.28, 0]],
        ),
        # 3D, several sections
        (
            cbha,
            [0.0, 60e3, 0.0, 0.0, 60e3, 0.0],
            no_g,
            [0.5 * b3, b3, 0.9 * L3, L3],
            [[0.0, 0.0, 0.1], [0.05, 0.0, 0.0], [-0.1, -0.1, 0.05], [-0.48, -0.28, 0.05]],
        ),
    ]


@pytest.mark.parametrize("case", range(4))
def test_lean_rod_solve_equals_the_rod_solver_with_the_same_point_forces(case):
    spec, P, loads, s, F = _cases()[case]
    P = np.asarray(P, dtype=float)
    F = np.asarray(F, dtype=float)
    tol = 1e-7 * spec.length_m
    ld = loads._with_point_forces(s, F)
    plain = _solve_statics(spec, P, loads, tol_m=tol)
    rod = ContactRod(spec, P, loads, tol)
    for scale in (1.0, 1.01, 0.5):  # the intervals reused with other forces
        ref = _solve_statics(spec, P, loads._with_point_forces(s, scale * F), tol_m=tol)
        # the warm start of the reference's first Newton: the plain rod's base moment (its own
        # moment balance of the changed loads differs; give both the same start)
        m0 = ref.m[0] + 1e-4 * np.array([1.0, -1.0, 0.5]) * np.abs(ref.m[0]).max()
        warm = _with_m0(plain, m0, loads._with_point_forces(s, scale * F))
        ref = _solve_statics(spec, P, warm.loads, tol_m=tol, initial=warm)
        got = rod.solve(tuple(s), scale * F, m0, warm.loads)
        assert got is not None and got.success and ref.success
        for name in ("s_m", "p", "R", "n", "m", "u"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
        assert (got.nit, got.nfev, got.message) == (ref.nit, ref.nfev, ref.message)
        assert got.residual == ref.residual and got.error_estimate_m == ref.error_estimate_m
    assert ld.point_loads and not ContactRod.applies(ld) and ContactRod.applies(loads)


def _with_m0(sol, m0, loads):
    return _with_base_moment(sol, m0, loads)


@pytest.mark.parametrize("case", [0, 3])
def test_free_rod_of_the_contact_problem_equals_the_rod_solver(case):
    """Without loads the contact solve's first rod solve (``Problem.solve_free``, the lean
    path from the zero base moment) is the rod solver's solution, array for array."""
    spec, P, loads, _s, _F = _cases()[case]
    P = np.asarray(P, dtype=float)
    tol = 1e-7 * spec.length_m
    ref = _solve_statics(spec, P, loads, tol_m=tol)
    prob = Problem(spec, P, loads, (), 0.0, 10 * tol, tol, 200)
    got = prob.solve_free()
    assert prob._rod is not None  # the lean path was taken
    for name in ("s_m", "p", "R", "n", "m", "u"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    assert (got.nit, got.nfev, got.message, got.status) == (
        ref.nit,
        ref.nfev,
        ref.message,
        ref.status,
    )
    assert got.residual == ref.residual and got.error_estimate_m == ref.error_estimate_m
