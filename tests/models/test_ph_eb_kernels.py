"""The PH-EB inverse's kernels against the numpy code they replace (tests/_support/ph_eb_np.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from _support.ph_eb_np import material_curvatures_np, ph_eb_pressures_np
from softshape import load_robot
from softshape.curves import CurveWarning, PHSpline
from softshape.mechanics import Loads
from softshape.models import ph_eb_step
from softshape.models._ph_eb_kernels import ph_eb_arrays, pressures_nb

NO = Loads(gravity=(0.0, 0.0, 0.0))


def _targets(robot, rng, n, *, scale=1.0, off=()):
    """PH-EB spline targets of random pressures (some chambers off: straight sections)."""
    lo, hi = robot.pressure_bounds_pa.T
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        for _ in range(n):
            P = rng.uniform(lo, lo + scale * (hi - lo))
            P[list(off)] = lo[list(off)]
            out.append(robot.forward(P, loads=NO, model="ph-eb").curve)
    return out


CASES = [
    ("cbha", 1.0, ()),
    ("cbha", 1.0, (3, 4, 5)),  # distal section straight
    ("fea-2", 1.0, ()),
    ("fea-2", 1.0, (1,)),  # straight distal section: the near-cusp bridge of docs/curves.md
    ("fea-1", 1.0, ()),
]


@pytest.mark.parametrize(("name", "scale", "off"), CASES)
@pytest.mark.parametrize("method", ["ph-eb", "ph-eb-paper"])
def test_kernels_agree_with_the_numpy_step(name, scale, off, method):
    robot = load_robot(name)
    rng = np.random.default_rng(7)
    for curve in _targets(robot, rng, 12, scale=scale, off=off):
        kappa_np, frames_np = material_curvatures_np(robot, curve)
        P_np, res_np, ok_np, msg_np = ph_eb_pressures_np(
            robot,
            kappa_np,
            np.zeros_like(kappa_np),
            coupled=method == "ph-eb-paper",
            start_frames=frames_np,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CurveWarning)
            r = robot.inverse(curve, loads=NO, method=method, evaluate=False)
        scale_k = max(1.0, float(np.abs(kappa_np).max()))
        np.testing.assert_allclose(r.section_curvatures, kappa_np, rtol=0, atol=1e-11 * scale_k)
        span = robot.pressure_bounds_pa[:, 1] - robot.pressure_bounds_pa[:, 0]
        np.testing.assert_allclose(r.pressures_pa, P_np, rtol=0, atol=1e-8 * span.max())
        assert r.success == ok_np
        if not ok_np:
            assert r.message == f"target not reachable ({msg_np})"
        np.testing.assert_allclose(r.section_residuals_nm, res_np, rtol=1e-6, atol=1e-12)


def test_unreachable_and_bounded_least_squares_agree():
    """Curvatures beyond reach: closed-form sections and the bounded least squares."""
    robot = load_robot("cbha")
    arrays = ph_eb_arrays(robot)
    rng = np.random.default_rng(3)
    n = robot.n_sections
    seen_fallback = seen_unreachable = 0
    for _ in range(40):
        kappa = rng.normal(scale=rng.choice([5.0, 40.0, 200.0]), size=(n, 3))
        kappa[:, 2] = 0.0
        frames = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        m_load = np.zeros((n, 3))
        P_np, res_np, ok_np, _ = ph_eb_pressures_np(
            robot, kappa, m_load, coupled=False, start_frames=frames
        )
        P, res, status = np.zeros(robot.n_chambers), np.empty(n), np.zeros(n)
        code = pressures_nb(
            arrays.section,
            arrays.chamber,
            arrays.offsets,
            arrays.order,
            kappa,
            m_load,
            frames,
            False,
            n - 1,
            P,
            res,
            status,
        )
        seen_fallback += code >= 0
        # the full step (kernel + numpy fallback) as the inverse runs it
        P2, res2, status2 = np.zeros(robot.n_chambers), np.empty(n), np.zeros(n)
        code2 = ph_eb_step.section_pressures(
            arrays, kappa, m_load, frames, False, n - 1, P2, res2, status2
        )
        ok = ph_eb_step.finish_pressures(
            robot, arrays, code2, kappa, m_load, frames, False, P2, res2, status2
        )
        seen_unreachable += not ok_np
        np.testing.assert_allclose(P2, P_np, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(res2, res_np, rtol=1e-6, atol=1e-12)
        assert ok == ok_np == (not status2.any())
    assert seen_fallback > 0 and seen_unreachable > 0  # both paths were exercised


def test_spline_of_other_lengths_takes_the_general_path():
    robot = load_robot("cbha")
    curve = _targets(robot, np.random.default_rng(1), 1)[0]
    other = PHSpline.from_quintics(curve.sections[:1])  # one section: not the robot's spline
    with pytest.raises(Exception, match="target"):
        robot.inverse(other, loads=NO, evaluate=False)


@pytest.mark.parametrize(
    ("p1_kpa", "p2_kpa"),
    [(20.0, 0.0), (20.0, 0.2), (20.0, 1.0), (20.0, 5.0), (5.0, 0.0), (0.0, 5.0), (1.0, 0.0)],
)
def test_near_cusp_fits_agree(p1_kpa, p2_kpa):
    """Fits of nearly straight sections have near-cusps (docs/curves.md, "The near-straight
    limit"): the kernel bridges the slow stretches as the numpy turning vector does (the speed
    quartic's roots real or complex)."""
    robot = load_robot("fea-2")
    pts = robot.forward(np.array([p1_kpa * 1e3, p2_kpa * 1e3]), loads=NO).points(400)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        r = robot.inverse(pts, loads=NO, evaluate=False)
        kappa_np, _ = material_curvatures_np(robot, r.target_fit)
    np.testing.assert_allclose(r.section_curvatures, kappa_np, rtol=0, atol=1e-10)
    assert r.success
