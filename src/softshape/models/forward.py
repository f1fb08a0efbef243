"""Forward models: chamber pressures and loads to the robot's shape.

- ``model="rod"``: the Kirchhoff rod statics (:func:`softshape.mechanics.solve_statics`).
- ``model="ph-eb"``: the paper's PH-EB model (Section III.A). The pose at the end of every
  section comes from the rod model under the loads (without loads in closed form: circular arcs,
  Eq. 16); one PH quintic of prescribed length per section interpolates those poses (planar
  candidates for planar robots, bending-energy-optimal angles otherwise). The shape's ``curve``
  is that :class:`~softshape.curves.PHSpline`; its control points are the paper's virtual
  control points.
"""

from __future__ import annotations

from math import comb
from typing import Any

import numpy as np

from .._status import RodStatus
from .._validation import SoftshapeError, as_array, as_finite_float, kernel_input
from ..curves import PHSpline
from ..mechanics._solver import DEFAULT_TOL_M, _solve_statics
from ..mechanics.loads import Loads
from ..mechanics.rod import RodSolution
from ..robots.robot import RobotDescription
from ._shape_kernels import curve_stations_nb
from .arcs import section_end_poses
from .checks import check_loads, check_pressure_units
from .shape import Shape

__all__ = ["MODELS", "curve_shape", "forward", "resolve_loads"]

MODELS = ("rod", "ph-eb")

#: stations per section of a PH-EB shape (positions there are exact; between them the
#: quintic Hermite interpolation of the Shape is used only for ``frames``)
_STATIONS_PER_SECTION = 9


def _bernstein_matrix(degree: int, t: np.ndarray) -> np.ndarray:
    j = np.arange(degree + 1)
    c = np.array([comb(degree, i) for i in j], dtype=float)
    return c * t[:, None] ** j * (1.0 - t[:, None]) ** (degree - j)


_T_STATIONS = np.linspace(0.0, 1.0, _STATIONS_PER_SECTION)
_B5 = _bernstein_matrix(5, _T_STATIONS)  # positions and arc length (quintics)
_B4 = _bernstein_matrix(4, _T_STATIONS)  # hodograph
_B3 = _bernstein_matrix(3, _T_STATIONS)  # second derivative


def resolve_loads(robot: RobotDescription, loads: Loads | None) -> Loads:
    """``None`` -> the robot's default scenario; a ``gravity=None`` -> the robot's gravity."""
    if loads is None:
        return robot.default_loads()
    if not isinstance(loads, Loads):
        raise SoftshapeError(f"loads = {type(loads).__name__}: expected softshape.Loads or None")
    return loads.resolved(np.asarray(robot.gravity_m_s2))


def _is_unloaded(robot: RobotDescription, loads: Loads) -> bool:
    """True when nothing loads the robot (no weight, no wrench): closed-form shapes apply."""
    if loads.tip_force.any() or loads.tip_moment.any():
        return False
    if any(p.force.any() or p.moment.any() for p in loads.point_loads):
        return False
    return not (loads.gravity.any() and any(s.linear_density_kg_m > 0 for s in robot.sections))


def arc_plane_normals(ustar: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """World normals of the planes of circular-arc sections, shape (..., n_sections, 3).

    ``ustar`` (..., n, 3) material curvatures, ``rotations`` (..., n + 1, 3, 3) section-end
    frames: the normal is the bending axis ``R_k u*_k / |u*_k|`` (``d1`` of a straight section).
    """
    u = np.asarray(ustar)
    r = np.asarray(rotations)[..., :-1, :, :]
    axis = np.einsum("...ij,...j->...i", r, u)
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    straight = norm < 1e-12
    return np.where(straight, r[..., :, 0], axis / np.where(straight, 1.0, norm))


def curve_shape(
    curve: PHSpline,
    *,
    base_rotation: np.ndarray,
    model: str = "ph-eb",
    pressures_pa: np.ndarray | None = None,
    success: bool = True,
    status: int = RodStatus.CONVERGED,
    message: str = "",
    residual: float = 0.0,
    nit: int = 0,
    nfev: int = 0,
    solution: Any = None,
) -> Shape:
    """A :class:`Shape` whose stations lie on a PH spline.

    The frames start from ``base_rotation`` and are carried along each section by the
    smallest rotation between tangents (exact for circular-arc sections, the PH-EB
    assumption); the material curvature ``u = R^T (r' x r'') / |r'|^3`` is stored, so that the
    Shape's quintic Hermite interpolation reproduces the curve closely between stations. ``points``
    and ``at`` of the returned shape are evaluated on the curve itself.
    """
    n = curve.n_sections
    blk = curve._kernel_block()  # the sections' control points (n, 6, 3), then arcs (n, 6)
    cps = blk[: 18 * n].reshape(n, 6, 3)
    arcs = blk[18 * n :].reshape(n, 6)
    breaks = np.zeros(n + 1)
    np.cumsum(arcs[:, -1], out=breaks[1:])
    m = n * _STATIONS_PER_SECTION
    s, p, R, u = np.empty(m), np.empty((m, 3)), np.empty((m, 3, 3)), np.empty((m, 3))
    curve_stations_nb(
        cps,
        arcs,
        breaks,
        kernel_input(np.asarray(base_rotation, dtype=np.float64)),
        _B5,
        _B4,
        _B3,
        s,
        p,
        R,
        u,
    )
    # every array is built here (float64, the documented shapes): no checks needed
    return PHShape._trusted(
        s_m=s,
        p=p,
        R=R,
        u=u,
        curve=curve,
        model=str(model),
        pressures_pa=(
            np.zeros(0)
            if pressures_pa is None
            else as_array(pressures_pa, "pressures_pa", unit="Pa").reshape(-1)
        ),
        success=bool(success),
        status=RodStatus(int(status)),
        message=str(message),
        residual=float(residual),
        nit=int(nit),
        nfev=int(nfev),
        solution=solution,
    )


class PHShape(Shape):
    """A :class:`Shape` carried by a PH spline: positions are evaluated on the curve."""

    def at(self, s: object) -> np.ndarray:
        """Positions at arc lengths ``s`` (..., 3) [m], exact on the PH spline."""
        sa = as_array(s, "s", unit="m")
        lo, hi = 0.0, float(self.curve.length)
        if np.any(sa < lo - 1e-12) or np.any(sa > hi * (1 + 1e-12)):
            raise SoftshapeError(f"s [m] must lie in [0, {hi:.6g}] (the robot's length)")
        return self.curve.position_at(np.clip(sa, lo, hi))

    def points(self, n: int = 100) -> np.ndarray:
        """``n`` points uniformly spaced in arc length, base first, shape (n, 3) [m]."""
        return self.curve.points(int(n))

    @property
    def control_points(self) -> np.ndarray:
        """The virtual control points, shape (n_sections, 6, 3) [m] (paper's Fig. 4)."""
        return self.curve.control_points


def forward(
    robot: RobotDescription,
    pressures_pa: object,
    *,
    loads: Loads | None = None,
    model: str = "rod",
    tol_m: float | None = None,
    initial: Shape | RodSolution | None = None,
    jacobian: bool = False,
) -> Shape:
    """Shape of ``robot`` under chamber pressures and loads.

    The function behind :meth:`softshape.Robot.forward` (``robot.forward(...)``): the
    parameters, defaults and result are documented there; ``robot`` may be any
    :class:`~softshape.robots.RobotDescription`.
    """
    if model not in MODELS:
        raise SoftshapeError(f"model = {model!r}: expected one of {', '.join(MODELS)}")
    p = robot.check_pressures(pressures_pa)
    check_pressure_units(robot, p)
    ld = resolve_loads(robot, loads)
    check_loads(robot, ld)
    spec = robot.rod_spec()
    # checked here once; the solver trusts them
    tol = (
        DEFAULT_TOL_M if tol_m is None else as_finite_float(tol_m, "tol_m", unit="m", positive=True)
    )
    warm = getattr(initial, "solution", initial)
    if warm is not None and not isinstance(warm, RodSolution):
        raise SoftshapeError(
            f"initial = {type(initial).__name__}: expected a Shape or a RodSolution"
        )
    if model == "rod":
        sol = _solve_statics(spec, p, ld, tol_m=tol, initial=warm, jacobian=bool(jacobian))
        return Shape.from_rod_solution(sol)  # the solve's own copy of the checked pressures

    # PH-EB
    lengths = robot.section_lengths_m
    sol = None
    planar = robot.is_planar
    angles: str = "planar" if planar else "optimal"
    normal = robot.bending_plane_normal if planar else None
    if _is_unloaded(robot, ld):
        _, ustar = spec.section_stiffness(p)
        pos, rots = section_end_poses(
            ustar,
            lengths,
            base_position_m=robot.base_position_m,
            base_rotation=robot.base_rotation,
        )
        tangents = rots[:, :, 2]
        success, status, message = True, RodStatus.CONVERGED, "closed form (no loads)"
        residual, nit, nfev = 0.0, 0, 0
        if not planar:
            # every section is an exact circular arc, whose energy-optimal PH quintic is its
            # best planar candidate (tests/models/test_forward.py): a closed form instead of the
            # angle search, in each arc's own plane
            angles, normal = "planar", arc_plane_normals(ustar, rots)
    else:
        sol = _solve_statics(spec, p, ld, tol_m=tol, initial=warm)
        # the section ends are stations of the rod solution: take them exactly
        idx = np.searchsorted(sol.s_m, robot.section_breaks_m, side="left")
        idx = np.minimum(idx, sol.s_m.shape[0] - 1)
        if np.allclose(sol.s_m[idx], robot.section_breaks_m, rtol=0, atol=1e-12):
            pos = sol.p[idx]
            tangents = sol.R[idx][:, :, 2]
        else:  # pragma: no cover - the solver always places stations at the section ends
            br = robot.section_breaks_m
            pos, tangents = sol.at(br), sol.tangents(br)
        success, status, message = sol.success, sol.status, sol.message
        residual, nit, nfev = sol.residual, sol.nit, sol.nfev
    curve = PHSpline.g1_chain(pos, tangents, lengths, angles=angles, normal=normal)
    return curve_shape(
        curve,
        base_rotation=robot.base_rotation,
        pressures_pa=p,
        success=success,
        status=status,
        message=message,
        residual=residual,
        nit=nit,
        nfev=nfev,
        solution=sol,
    )
