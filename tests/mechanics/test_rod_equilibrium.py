"""The returned fields satisfy the rod equations; robots.md's reference values; Jacobians;
the numba kernels against their numpy twins; warm starts."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from _support.rod_cases import CBHA_G, FEA_G, cbha, cbha_payload_loads, fea1, fea2
from _support.rod_kernels_np import NUMPY_KERNELS, distal_moments_np
from softshape.mechanics import Loads, PointLoad, solve_statics
from softshape.mechanics._grid import _distal_moments, _load_setup, _segment_nodes
from softshape.mechanics._spec import _section_params, _stiffness


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _loaded_cbha():
    loads = Loads(
        gravity=CBHA_G,
        tip_force=(0.4, -0.2, -1.962),
        tip_moment=(0.02, 0.0, -0.01),
        point_loads=[
            PointLoad(0.1, force=(0.5, 0.3, 0.0), moment=(0.0, 0.05, 0.0)),
            PointLoad(0.17, force=(0.0, -0.4, 0.2)),
        ],
    )
    return cbha(), np.array([150e3, 20e3, 0.0, 10e3, 0.0, 60e3]), loads


def test_fields_satisfy_the_rod_equations():
    spec, P, loads = _loaded_cbha()
    sol = solve_statics(spec, P, loads, steps=2000, tol_m=1e-12)
    assert sol.success, sol.message
    s, p, R, n, m, u = sol.s_m, sol.p, sol.R, sol.n, sol.m, sol.u
    L = spec.length_m
    # boundary conditions
    np.testing.assert_allclose(p[0], spec.base_position_m, atol=0)
    np.testing.assert_allclose(R[0], spec.base_rotation, atol=1e-15)
    np.testing.assert_allclose(n[-1], loads.tip_force, atol=1e-14)
    assert np.abs(m[-1] - loads.tip_moment).max() <= 1e-10
    # frames are rotations
    np.testing.assert_allclose(
        np.einsum("kji,kjl->kil", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-13
    )
    # constitutive law R^T m = K (u - u*) at every station
    Kd, ustar = spec.section_stiffness(P)
    sec = np.clip(np.searchsorted(spec.section_breaks_m, s, side="right") - 1, 0, 1)
    # at a duplicated station the proximal copy belongs to the proximal section
    dup = np.flatnonzero(np.diff(s) == 0)
    sec[dup] = np.clip(np.searchsorted(spec.section_breaks_m, s[dup], side="left") - 1, 0, 1)
    lhs = np.einsum("kji,kj->ki", R, m)
    np.testing.assert_allclose(lhs, Kd[sec] * (u - ustar[sec]), atol=1e-10 * np.abs(lhs).max())
    # n' + mu g = 0 and m' + p' x n = 0, p' = d3, R' = R [u] (central differences, O(h^2))
    mu = np.array([sc.linear_density_kg_m for sc in spec.sections])
    interior = [k for k in range(1, len(s) - 1) if s[k + 1] > s[k] and s[k] > s[k - 1]]
    k = np.array(interior)
    h1, h2 = s[k + 1] - s[k], s[k] - s[k - 1]
    assert np.allclose(h1, h2)
    dn = (n[k + 1] - n[k - 1]) / (h1 + h2)[:, None]
    np.testing.assert_allclose(dn, -mu[sec[k]][:, None] * np.asarray(CBHA_G), atol=1e-9)
    dm = (m[k + 1] - m[k - 1]) / (h1 + h2)[:, None]
    scale_m = np.abs(n).max()
    assert np.abs(dm + np.cross(R[k, :, 2], n[k])).max() <= 1e-6 * scale_m
    dp = (p[k + 1] - p[k - 1]) / (h1 + h2)[:, None]
    assert np.abs(dp - R[k, :, 2]).max() <= 1e-6
    dR = (R[k + 1] - R[k - 1]) / (h1 + h2)[:, None, None]
    RU = np.einsum("kij,kjl->kil", R[k], np.array([_skew(x) for x in u[k]]))
    assert np.abs(dR - RU).max() <= 1e-6 * np.abs(u).max()
    # jumps at the point loads (the station appears twice: proximal, then distal limit)
    for pl in loads.point_loads:
        i = np.flatnonzero(np.isclose(s, pl.s_m, atol=1e-15, rtol=0))
        assert len(i) == 2
        np.testing.assert_allclose(n[i[0]] - n[i[1]], pl.force, atol=1e-13)
        np.testing.assert_allclose(m[i[0]] - m[i[1]], pl.moment, atol=1e-13)
        np.testing.assert_allclose(p[i[0]], p[i[1]], atol=0)
    # global balance: the base reaction holds all loads
    w_total = np.asarray(CBHA_G) * float(mu @ [sc.length_m for sc in spec.sections])
    F_all = loads.tip_force + sum(pl.force for pl in loads.point_loads) + w_total
    np.testing.assert_allclose(n[0], F_all, atol=1e-12)
    assert L == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("spec_fn", "pressures", "loads", "tip_mm", "digits"),
    [
        (fea1, [30e3], Loads(gravity=(0, 0, 0)), (46.29, -59.60, 0.0), 2),
        (fea1, [30e3], Loads(gravity=FEA_G), (45.19, -60.21, 0.0), 2),
        (fea2, [30e3, 30e3], Loads(gravity=(0, 0, 0)), (28.15, -86.38, 0.0), 2),
        (cbha, [150e3, 0, 0, 0, 0, 0], Loads(gravity=CBHA_G), (0.0, -195.4, 203.5), 1),
        (cbha, [150e3, 0, 0, 0, 0, 0], cbha_payload_loads(), (0.0, -204.9, 189.6), 1),
    ],
)
def test_robots_md_reference_solves(spec_fn, pressures, loads, tip_mm, digits):
    sol = solve_statics(spec_fn(), pressures, loads)
    assert sol.success, sol.message
    got = np.round(sol.tip_position * 1e3, digits) + 0.0
    np.testing.assert_allclose(got, tip_mm, atol=1e-9)


def _fd_jacobians(spec, P, loads, s_query, h, **kw):
    sol = solve_statics(spec, P, loads, jacobian=True, **kw)
    J = np.zeros((6, len(P)))
    S = np.zeros((len(s_query), 3, len(P)))
    for j in range(len(P)):
        e = np.zeros(len(P))
        e[j] = h
        a = solve_statics(spec, P + e, loads, **kw)
        b = solve_statics(spec, P - e, loads, **kw)
        J[:3, j] = (a.tip_position - b.tip_position) / (2 * h)
        rv = Rotation.from_matrix(a.tip_rotation @ b.tip_rotation.T).as_rotvec()
        J[3:, j] = rv / (2 * h)
        S[:, :, j] = (a.at(s_query) - b.at(s_query)) / (2 * h)
    return sol, J, S


@pytest.mark.parametrize("segments", [1, 3])
def test_jacobians_against_finite_differences(segments):
    spec, P, loads = _loaded_cbha()
    s_query = np.array([0.0, 0.031, 0.1, 0.17, 0.2345, 0.3])
    kw = dict(steps=20, tol_m=1e-13, segments=segments)
    sol, J_fd, S_fd = _fd_jacobians(spec, P, loads, s_query, 10.0, **kw)
    assert sol.segments == segments
    J = sol.tip_jacobian
    assert J.shape == (6, 6)
    np.testing.assert_allclose(J, J_fd, atol=1e-6 * np.abs(J).max())
    S = sol.shape_jacobian(s_query)
    assert S.shape == (6, 3, 6)
    np.testing.assert_allclose(S, S_fd, atol=1e-6 * np.abs(S).max())
    np.testing.assert_allclose(S[0], 0.0, atol=0)  # the clamp does not move
    np.testing.assert_allclose(S[-1], J[:3], atol=1e-15)


def test_planar_jacobian_of_fea2_and_default_steps():
    spec = fea2()
    P = np.array([30e3, 45e3])
    loads = Loads(gravity=FEA_G, tip_force=(0.0, -0.5, 0.0))
    sol, J_fd, _ = _fd_jacobians(spec, P, loads, np.array([0.06]), 5.0, tol_m=1e-12, steps=60)
    np.testing.assert_allclose(sol.tip_jacobian, J_fd, atol=1e-6 * np.abs(J_fd).max())
    # in-plane: no out-of-plane motion, rotation about the plane normal only
    np.testing.assert_allclose(sol.tip_jacobian[[2, 3, 4]], 0.0, atol=1e-15)
    # the default (automatic) grid gives the same Jacobian to its accuracy
    auto = solve_statics(spec, P, loads, jacobian=True)
    np.testing.assert_allclose(auto.tip_jacobian, sol.tip_jacobian, atol=1e-4 * np.abs(J_fd).max())


@pytest.mark.parametrize("segments", [1, 2])
def test_numba_kernels_agree_with_the_numpy_reference(segments):
    spec, P, loads = _loaded_cbha()
    kw = dict(steps=12, jacobian=True, segments=segments)
    a = solve_statics(spec, P, loads, backend="numba", **kw)
    b = solve_statics(spec, P, loads, backend=NUMPY_KERNELS, **kw)
    assert a.success and b.success
    assert a.nit == b.nit and a.nfev == b.nfev
    for name in ("s_m", "p", "R", "n", "m", "u"):
        np.testing.assert_allclose(
            getattr(a, name),
            getattr(b, name),
            rtol=1e-12,
            atol=1e-13 * np.abs(getattr(b, name)).max(),
        )
    for name in ("tip", "position", "tangent", "tangent_rate", "rotation"):
        ja, jb = getattr(a.jacobians, name), getattr(b.jacobians, name)
        np.testing.assert_allclose(ja, jb, rtol=1e-10, atol=1e-12 * np.abs(jb).max())


def test_distal_moment_kernel_agrees_with_the_numpy_reference():
    spec, P, loads = _loaded_cbha()
    sol = solve_statics(spec, P, loads)
    ls = _load_setup(spec, loads)
    pts = sol.at(ls.pt_s)
    for idx in ([0], [0, 5, 17, len(sol.s_m) - 2], [3]):
        idx = np.array(idx, dtype=np.int64)
        a = _distal_moments(ls, spec, loads.gravity, sol.s_m, sol.p, pts, idx)
        b = distal_moments_np(ls, spec, loads.gravity, sol.s_m, sol.p, pts, idx)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14 * np.abs(b).max())
    # on the equilibrium, the balance of the distal loads is the internal moment itself (to
    # the trapezoid rule of the weight on the solver's grid)
    np.testing.assert_allclose(
        _distal_moments(ls, spec, loads.gravity, sol.s_m, sol.p, pts, np.array([0]))[0],
        sol.m[0],
        atol=1e-4 * np.abs(sol.m[0]).max(),
    )


def test_section_parameter_kernel_agrees_with_the_batched_numpy_stiffness():
    spec, _, _ = _loaded_cbha()
    rng = np.random.default_rng(3)
    P = rng.uniform(-20e3, 150e3, size=(4, spec.n_chambers))
    kinv_b, ustar_b = _stiffness(spec, P)
    for i in range(len(P)):
        kinv, ustar, ch_a, ch_b = _section_params(spec, P[i])
        np.testing.assert_allclose(kinv, kinv_b[i], rtol=1e-14)
        np.testing.assert_allclose(ustar, ustar_b[i], rtol=1e-13, atol=1e-15)
        cs = spec._ch_sec
        np.testing.assert_allclose(ch_a, kinv_b[i][cs] * spec._ch_dir, rtol=1e-14)
        np.testing.assert_allclose(ch_b, kinv_b[i][cs] * spec._sec_S[cs], rtol=1e-14)


def test_warm_start_gives_the_same_solution_in_fewer_iterations():
    spec = cbha()
    loads = cbha_payload_loads()
    P0 = np.array([150e3, 0.0, 0.0, 0.0, 0.0, 0.0])
    P1 = P0 + np.array([2e3, 1e3, 0.0, 0.0, 3e3, 0.0])
    first = solve_statics(spec, P0, loads, jacobian=True)
    cold = solve_statics(spec, P1, loads, tol_m=1e-10)
    warm = solve_statics(spec, P1, loads, initial=first, tol_m=1e-10)
    assert cold.success and warm.success
    assert warm.nit <= cold.nit
    np.testing.assert_allclose(warm.p, cold.p, atol=1e-9)
    # a warm start from other loads also converges to the same shape
    other = solve_statics(spec, P1, Loads(gravity=CBHA_G), initial=first, tol_m=1e-10)
    ref = solve_statics(spec, P1, Loads(gravity=CBHA_G), tol_m=1e-10)
    np.testing.assert_allclose(other.p, ref.p, atol=1e-9)


def test_accuracy_follows_tol_m():
    """Station error against a very fine solve stays below tol_m (default step rule)."""
    spec, P, loads = _loaded_cbha()
    fine = solve_statics(spec, P, loads, steps=1500, tol_m=1e-13)
    s = np.linspace(0, spec.length_m, 301)
    for tol in (1e-5, 1e-6, 1e-7, 1e-8):
        sol = solve_statics(spec, P, loads, tol_m=tol)
        err = np.linalg.norm(sol.at(s) - fine.at(s), axis=1).max()
        assert err <= tol, (tol, err)


def _segment_nodes_by_scan(grid, length_m, K):
    """Segment starts by a full scan: for each target j L / K the nearest interior node (the
    first of equally near ones) at least two nodes after the previous start."""
    ls = grid.ls
    cand = [
        (int(first) + i, float(a) + i / int(n) * float(length))
        for first, n, a, length in zip(
            grid.iv_first[:-1], grid.iv_steps, ls.iv_a, ls.iv_len, strict=True
        )
        for i in range(1, int(n))
    ]
    chosen = [0]
    for j in range(1, K):
        target = j * length_m / K
        ok = [(abs(s - target), c) for c, (node, s) in enumerate(cand) if node > chosen[-1] + 1]
        if not ok:
            break
        node = cand[min(ok)[1]][0]  # smallest distance, then the first candidate
        if node >= grid.n_nodes - 2:
            break
        chosen.append(node)
    return chosen


def test_segment_starts_are_the_nearest_grid_nodes():
    rng = np.random.default_rng(7)
    for _ in range(300):
        steps = rng.integers(1, 12, rng.integers(1, 5))
        lens = rng.uniform(0.01, 0.2, len(steps))
        first = np.concatenate([[0], np.cumsum(steps + 1)])
        n_nodes = int(first[-1])
        first[-1] = n_nodes - 1
        ls = SimpleNamespace(iv_a=np.concatenate([[0.0], np.cumsum(lens)[:-1]]), iv_len=lens)
        grid = SimpleNamespace(ls=ls, iv_first=first, iv_steps=steps, n_nodes=n_nodes)
        L = float(lens.sum())
        K = int(rng.integers(2, 12))
        got = _segment_nodes(grid, SimpleNamespace(length_m=L), K).tolist()
        assert got == _segment_nodes_by_scan(grid, L, K)
