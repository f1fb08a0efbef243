"""The unloaded rod in closed form: the nodes of the rod solver's cold guess and of the start of
its load continuation (``u = u*`` on each section: circular arcs and helices).

Checked against the matrix exponential of the rod's twist (an independent closed form) and
against the solver's own Runge-Kutta integration of the unloaded rod on a fine grid.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from _support.rod_cases import cbha, fea2, unit_rod
from softshape.mechanics import Loads
from softshape.mechanics._grid import _build_grid, _load_setup, _segment_nodes
from softshape.mechanics._rod_kernels import NUMBA_KERNELS, integrate_nb
from softshape.mechanics._rod_setup_kernels import unloaded_nodes_nb
from softshape.mechanics._shooting import _Shooter
from softshape.mechanics._spec import _section_params


def _shooter(spec, P, *, steps=None):
    ls = _load_setup(spec, Loads(gravity=(0.0, 0.0, 0.0)))
    kinv, ustar, ch_a, ch_b = _section_params(spec, spec.check_pressures(P))
    grid = _build_grid(spec, ls, ustar, kinv, 1e-7 * spec.length_m, steps)
    seg = _segment_nodes(grid, spec, 1)
    return _Shooter(spec, grid, kinv, ustar, ch_a, ch_b, 0, seg, NUMBA_KERNELS)


def _quat_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


@pytest.mark.parametrize(
    "u",
    [(30.0, 0.0, 0.0), (0.0, -12.0, 0.0), (8.0, 5.0, 20.0), (0.0, 0.0, 7.0), (1e-5, 0.0, 0.0)],
)
def test_nodes_are_the_exponential_of_the_twist(u):
    # one section of length 0.2 m with a constant material curvature u [1/m]
    spec = unit_rod(length_m=0.2)
    u = np.array(u)
    shoot = _shooter(spec, np.zeros(0), steps=7)
    n = shoot.grid.n_nodes
    s, y = np.empty(n), np.empty((n, 10))
    ls = shoot.ls
    unloaded_nodes_nb(
        shoot.p0, shoot.q0, ls.iv_a, ls.iv_b, shoot.grid.iv_steps, ls.iv_sec, u[None, :], s, y
    )
    np.testing.assert_allclose(s, np.linspace(0.0, 0.2, n), rtol=0, atol=1e-16)
    twist = np.zeros((4, 4))
    twist[:3, :3] = [[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]]
    twist[2, 3] = 1.0  # p' = R e3
    for k in range(n):
        T = expm(s[k] * twist)
        np.testing.assert_allclose(y[k, 0:3], T[:3, 3], rtol=0, atol=1e-14)
        np.testing.assert_allclose(_quat_matrix(y[k, 3:7]), T[:3, :3], rtol=0, atol=1e-13)
        assert abs(np.linalg.norm(y[k, 3:7]) - 1.0) < 1e-15
    np.testing.assert_array_equal(y[:, 7:10], 0.0)


@pytest.mark.parametrize("make", [cbha, fea2], ids=["cbha", "fea-2"])
def test_nodes_equal_the_integrated_unloaded_rod(make):
    # the solver's RK4 integration of the rod without loads (m = 0), on a fine grid of the same
    # intervals (truncation ~ L (h |u|)^4 < 1e-15 L): the two agree to the rounding of some
    # 800 steps
    spec = make()
    rng = np.random.default_rng(11)
    for P in rng.uniform(0.0, 60e3, (3, spec.n_chambers)):
        shoot = _shooter(spec, P, steps=400)
        s_cf, p_cf, q_cf = (a.copy() for a in shoot.unloaded())
        n = shoot.grid.n_nodes
        s, y = np.empty(n), np.empty((n, 10))
        ls, z = shoot.ls, shoot.ls.iv_zero
        integrate_nb(
            shoot.p0,
            np.zeros(1, dtype=np.int64),
            spec._q0_row,
            np.zeros((1, 3)),
            3,
            0,
            ls.iv_a,
            ls.iv_b,
            shoot.grid.iv_steps,
            ls.iv_sec,
            z,
            z,
            z,
            shoot.ustar,
            shoot.kinv,
            spec._ch_sec,
            shoot.ch_a,
            shoot.ch_b,
            s,
            y,
            np.empty((n, 10, 0)),
            np.empty((1, 10)),
            np.empty((1, 10, 0)),
        )
        np.testing.assert_allclose(s_cf, s, rtol=0, atol=1e-15 * spec.length_m)
        np.testing.assert_allclose(p_cf, y[:, 0:3], rtol=0, atol=1e-11 * spec.length_m)
        np.testing.assert_allclose(q_cf, y[:, 3:7], rtol=0, atol=1e-11)
        np.testing.assert_array_equal(y[:, 7:10], 0.0)
        assert np.abs(p_cf[-1] - p_cf[0]).max() > 0.1 * spec.length_m  # a bent rod
