"""The PH-EB inverse step on a PH spline: section curvatures, load moments, pressures.

The step of :func:`softshape.models.inverse` for the ``"ph-eb"`` and ``"ph-eb-paper"``
methods once the target is a PH spline of the robot's section lengths, on the robot's
:class:`~softshape.models._ph_eb_kernels.PHEBArrays`: the compiled kernels of
:mod:`softshape.models._ph_eb_kernels`, with the bounded least squares of
:func:`softshape.models.pressures.solve_section_pressures` for a section beyond the kernels'
closed form. Inputs are trusted (the public :func:`~softshape.models.inverse` checks them).
"""

from __future__ import annotations

import numpy as np

from .._geometry import smallest_rotations
from ..curves import PHSpline
from ..mechanics.loads import Loads
from ..robots.robot import RobotDescription
from ._ph_eb_kernels import (
    PHEBArrays,
    ph_eb_nb,
    pressures_nb,
    section_curvatures_nb,
    section_system_nb,
)
from .load_moments import internal_moments, section_mean
from .pressures import solve_section_pressures

__all__ = ["finish_pressures", "ph_eb_step", "section_pressures", "unloaded_spline_step"]


def _frames_along(curve: PHSpline, t: np.ndarray, start_frames: np.ndarray) -> np.ndarray:
    """Material frames at spline parameters ``t`` (n,), transported as in PH-EB (n, 3, 3).

    Within section ``k`` the start frame is turned by the smallest rotation from the start
    tangent to the local tangent (exact along a circular arc).
    """
    tan = np.asarray(curve.tangent(t))
    k = np.minimum(np.floor(t).astype(int), curve.n_sections - 1)
    t0 = np.array([np.asarray(q.tangent(0.0)) for q in curve.sections])[k]
    return smallest_rotations(t0, tan) @ start_frames[k]


def _load_moment_means(
    robot: RobotDescription, curve: PHSpline, loads: Loads, start_frames: np.ndarray
) -> np.ndarray:
    """Mean internal moment of the loads over each section, material frame (n_sections, 3)."""
    nsec = robot.n_sections
    per = 48
    br = robot.section_breaks_m
    s_parts, mu_parts = [], []
    for k, sec in enumerate(robot.sections):
        s_parts.append(np.linspace(br[k], br[k + 1], per))
        mu_parts.append(np.full(per, sec.linear_density_kg_m))
    s = np.concatenate(s_parts)
    mu = np.concatenate(mu_parts)
    t = curve.parameter_at(s)
    p = curve.evaluate(t)
    R = _frames_along(curve, t, start_frames)
    m = internal_moments(
        s,
        p,
        mu_kg_m=mu,
        gravity_m_s2=loads.gravity,
        tip_force_n=loads.tip_force,
        tip_moment_nm=loads.tip_moment,
        point_loads=loads.point_loads,
        position_at=curve.position_at,
    )
    m_mat = np.einsum("nji,nj->ni", R, m)
    out = np.zeros((nsec, 3))
    for k in range(nsec):
        sl = slice(k * per, (k + 1) * per)
        out[k] = section_mean(s[sl], m_mat[sl], br[k], br[k + 1])
    return out


def unloaded_spline_step(arrays: PHEBArrays, spline: PHSpline) -> tuple[int, np.ndarray] | None:
    """The unloaded, uncoupled PH-EB step on a spline in one kernel call (:func:`ph_eb_nb`).

    Returns
    -------
    (code, out) or None
        ``None`` when ``spline`` is not a single spline of the robot's section lengths; else
        :func:`ph_eb_nb`'s return code (``-1``: every section solved in closed form) and its
        output: ``kappa`` (3 n), pressures (n_chambers), residuals (n), status (n), start
        frames (9 n).
    """
    blk = spline._kernel_block()
    if blk is None or blk.shape[0] != arrays.block_size:
        return None
    out = np.empty(arrays.n_out)
    code = ph_eb_nb(blk, out, arrays.packed)
    return None if code == -2 else (code, out)


def ph_eb_step(
    robot: RobotDescription,
    arrays: PHEBArrays,
    curve: PHSpline,
    lengths: np.ndarray,
    loads: Loads,
    *,
    unloaded: bool,
    coupled: bool,
    kernel: tuple[int, np.ndarray] | None = None,
) -> tuple | None:
    """The PH-EB step on a single spline: curvatures, load moments and pressures (kernels).

    ``kernel`` is the result of :func:`unloaded_spline_step` on ``curve`` when the caller
    has it already (unloaded, uncoupled, the robot's lengths).

    Returns ``None`` when the spline's section lengths are not ``lengths`` (or it is a batch),
    else the mean material curvatures (n, 3) [1/m], load moments (n, 3) [N m], pressures [Pa],
    moment residuals (n,) [N m], whether every section is reachable and why not.
    """
    n, nc = arrays.n_sections, arrays.n_chambers
    # the kernels get writable zeros (one compiled variant), the result the read-only ones
    m_load, m_work = arrays.zeros, arrays.zeros_work
    if unloaded and not coupled and lengths is arrays.lengths_m:
        # the control loop's case in one kernel call
        if kernel is None:
            kernel = unloaded_spline_step(arrays, curve)
            if kernel is None:
                return None
        code, out = kernel
        kappa = out[: 3 * n].reshape(n, 3)
        P, res, status = out[3 * n : 3 * n + nc], out[3 * n + nc : 4 * n + nc], out[4 * n + nc :]
        if code == -1:
            return kappa, m_load, P, res, True, ""
        frames = status[n:].reshape(n, 3, 3)
        status = status[:n]
    else:
        blk = curve._kernel_block()
        if blk is None or blk.shape[0] != arrays.block_size:
            return None
        cp, arc = blk[: 18 * n].reshape(6 * n, 3), blk[18 * n :]
        kappa, frames = np.empty((n, 3)), np.empty((n, 3, 3))
        P, res, status = np.zeros(nc), np.empty(n), np.zeros(n)
        if not section_curvatures_nb(cp, arc, lengths, arrays.base_rotation, kappa, frames):
            return None
        if not unloaded:
            m_load = m_work = _load_moment_means(robot, curve, loads, frames)
        code = section_pressures(arrays, kappa, m_work, frames, coupled, n - 1, P, res, status)
    if finish_pressures(robot, arrays, code, kappa, m_work, frames, coupled, P, res, status):
        return kappa, m_load, P, res, True, ""
    msgs = [
        f"section {k + 1}: "
        + (
            "passive section cannot carry the required moment"
            if status[k] == 2
            else "curvature not reachable within the pressure bounds: best bounded answer "
            f"leaves a moment residual of {res[k]:.3g} N m"
        )
        for k in range(n)
        if status[k]
    ]
    return kappa, m_load, P, res, False, "; ".join(msgs)


def finish_pressures(
    robot: RobotDescription,
    arrays: PHEBArrays,
    code: int,
    kappa: np.ndarray,
    m_load: np.ndarray,
    frames: np.ndarray,
    coupled: bool,
    P: np.ndarray,
    res: np.ndarray,
    status: np.ndarray,
) -> bool:
    """Complete a :func:`pressures_nb` result ``code``; whether every section is reachable.

    A section whose several chambers are beyond the kernel's closed form (``code >= 0``) gets
    the bounded least squares of :func:`solve_section_pressures`, then the kernel goes on
    with the next sections; ``P``, ``res`` and ``status`` are completed in place.
    """
    if code == -1:
        return True
    if code == -3:
        return False
    while code >= 0:
        idx = list(robot.chambers_of_section(code))
        # a strided view, as the kernel's own calls pass (one compiled section_system_nb)
        a, b = np.empty((2, len(idx) + 1))[:, : len(idx)], np.empty(2)
        section_system_nb(
            *arrays.robot_data,
            kappa,
            m_load,
            frames,
            coupled,
            code,
            P,
            a,
            b,
        )
        r = solve_section_pressures(a, b, robot.pressure_bounds_pa[idx])
        P[idx] = r.pressures_pa
        res[code] = r.residual_nm
        status[code] = 0 if r.success else 1
        code = section_pressures(arrays, kappa, m_load, frames, coupled, code - 1, P, res, status)
    return not status.any()


def section_pressures(
    arrays: PHEBArrays,
    kappa: np.ndarray,
    m_load: np.ndarray,
    frames: np.ndarray,
    coupled: bool,
    start: int,
    P: np.ndarray,
    res: np.ndarray,
    status: np.ndarray,
) -> int:
    """:func:`pressures_nb` of sections ``start ... 0`` (``-1`` at once when ``start < 0``)."""
    if start < 0:
        return -1
    return pressures_nb(
        *arrays.robot_data,
        kappa,
        m_load,
        frames,
        coupled,
        start,
        P,
        res,
        status,
    )
