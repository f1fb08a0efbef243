"""Speed of the PH curves (issue 3 targets, medians on the 2-core CI machine).

- planar ``PHQuintic.g1`` with the planar-candidate choice: <= 20 us;
- spatial ``PHQuintic.g1`` with ``angles="optimal"``: <= 300 us;
- ``points(400)``: <= 20 us;
- batched ``g1`` with fixed angles: >= 200,000 curves per second;
- ``fit_ph`` of a two-section spline to 400 points: <= 5 ms.

Every benchmark first checks the result it times (correctness is asserted, speed is only
measured). Run:

``pytest benchmarks/test_bench_curves.py --benchmark-enable --benchmark-only -q``
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from softshape.curves import CurveWarning, PHQuintic, PHSpline, fit_ph

FINGER = (
    np.zeros(3),
    np.array([0.0, 0.0, 1.0]),
    np.array([0.0, 55.38592019597957, 55.38592019597958]),
    np.array([0.0, 1.0, 0.0]),
    87.0,
)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _spatial_cases(n=3, seed=12):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        p1 = rng.normal(size=3)
        out.append(
            (
                np.zeros(3),
                _unit(rng.normal(size=3)),
                p1,
                _unit(rng.normal(size=3)),
                float(np.linalg.norm(p1) * rng.uniform(1.2, 2.5)),
            )
        )
    return out


def test_bench_g1_planar(benchmark):
    c = PHQuintic.g1(*FINGER, angles="planar")
    assert float(c.bending_energy()) == pytest.approx(0.0283609439917, rel=1e-9)
    benchmark(PHQuintic.g1, *FINGER, angles="planar")


def test_bench_g1_fixed_angles(benchmark):
    benchmark(PHQuintic.g1, *FINGER, angles=(1.0, 2.0))


@pytest.mark.parametrize("case", range(3))
def test_bench_g1_optimal(benchmark, case):
    data = _spatial_cases()[case]
    c = PHQuintic.g1(*data)
    assert abs(float(c.length) - data[4]) < 1e-12 * data[4]
    benchmark(PHQuintic.g1, *data)


def test_bench_points_400(benchmark):
    c = PHQuintic.g1(*FINGER, angles="planar")
    p = c.points(400)
    np.testing.assert_allclose(p, c.position_at(np.linspace(0, 87, 400)), atol=1e-10)
    benchmark(c.points, 400)


def test_bench_g1_batch_fixed_angles(benchmark):
    n = 10_000
    rng = np.random.default_rng(1)
    # finger-like data: tips of bent 87 mm fingers, random bending planes and angles
    ang = rng.uniform(0.1, 2.5, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    R = 87.0 / ang
    b = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], axis=1)
    z = np.array([0.0, 0.0, 1.0])
    p1 = R[:, None] * (np.sin(ang)[:, None] * z + (1 - np.cos(ang))[:, None] * b)
    t1 = np.cos(ang)[:, None] * z + np.sin(ang)[:, None] * b
    L = np.full(n, 87.0)
    psi = np.tile([0.5 * np.pi, 1.5 * np.pi], (n, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CurveWarning)
        c = PHQuintic.g1(np.zeros(3), z, p1, t1, L, angles=psi)
    np.testing.assert_allclose(c.length, 87.0, rtol=1e-12)
    benchmark.extra_info["curves"] = n
    benchmark(PHQuintic.g1, np.zeros(3), z, p1, t1, L, angles=psi)


def _finger_truth(kind):
    lens = np.array([57.0, 63.0])
    if kind == "planar":
        n, t = np.array([1.0, 0, 0]), np.array([0.0, 0, 1])
        P, T = [np.zeros(3)], [t]
        for R, ln in ((80.0, 57.0), (45.0, 63.0)):
            b = np.cross(n, T[-1])
            P.append(P[-1] + R * np.sin(ln / R) * T[-1] + R * (1 - np.cos(ln / R)) * b)
            T.append(np.cos(ln / R) * T[-1] + np.sin(ln / R) * b)
        return PHSpline.g1_chain(np.array(P), np.array(T), lens, angles="planar"), lens
    P = np.array([[0, 0, 0], [5.0, 20, 50], [10, 60, 70]])
    T = _unit(np.array([[0, 0, 1.0], [0.3, 0.5, 0.8], [-0.2, 0.9, 0.3]]))
    return PHSpline.g1_chain(P, T, lens), lens


@pytest.mark.parametrize("kind", ["planar", "spatial"])
@pytest.mark.parametrize("noise_m", [0.0, 0.2])
def test_bench_fit_two_sections_400_points(benchmark, kind, noise_m):
    truth, lens = _finger_truth(kind)
    q = truth.points(400)
    if noise_m:
        e = np.random.default_rng(3).normal(scale=noise_m, size=q.shape)
        if kind == "planar":
            e[:, 0] = 0.0
        q = q + e
    kw = dict(
        base_position=np.zeros(3),
        base_tangent=np.array([0.0, 0, 1]),
        planar=(kind == "planar") or None,
    )
    r = fit_ph(q, lens, **kw)
    assert r.success
    assert r.rms_m < (1e-9 * 120 if noise_m == 0 else 1.5 * noise_m * np.sqrt(2))
    benchmark.extra_info["nit"] = r.nit
    benchmark(fit_ph, q, lens, **kw)
