"""Compiled kernels of the PH-EB inverse step: section curvatures and chamber pressures.

The same numerics as the numpy functions they replace on the inverse's hot path
(:func:`softshape.curves.PHSpline` mean curvatures with the near-cusp bridging of
``docs/curves.md``, the section start frames of the PH-EB transport, and the bounded
minimum-norm pressure solve of :mod:`softshape.models.pressures`), on arrays prepared once per
robot (:func:`ph_eb_arrays`). Inputs are trusted: the public :func:`softshape.models.inverse`
checks them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._geometry_nb import smallest_rotation as _smallest_rotation
from .._kernel_cache import njit
from .._roots_nb import unit_interval_roots
from .._sort_nb import sort_unique
from ..curves._ph_eval import _nb_darboux
from ..curves._ph_kernels import SPEED_WARN
from ..robots.robot import RobotDescription
from .pressures import BOUND_RTOL

__all__ = [
    "PHEBArrays",
    "ph_eb_arrays",
    "ph_eb_nb",
    "pressures_nb",
    "section_curvatures_nb",
    "section_system_nb",
]

#: relative tolerance on a spline's section lengths to be used as the fit directly
LENGTH_RTOL = 1e-9

_B4P = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [-4.0, 4.0, 0.0, 0.0, 0.0],
        [6.0, -12.0, 6.0, 0.0, 0.0],
        [-4.0, 12.0, -12.0, 4.0, 0.0],
        [1.0, -4.0, 6.0, -4.0, 1.0],
    ]
)


@dataclass(frozen=True, eq=False)
class PHEBArrays:
    """A robot's data for the PH-EB kernels (built once per robot by :func:`ph_eb_arrays`).

    Attributes
    ----------
    n_sections, n_chambers : int
    lengths_m : ndarray, shape (n_sections,)
        Section lengths [m].
    base_rotation : ndarray, shape (3, 3)
    section : ndarray, shape (n_sections, 4)
        Per section: Young's modulus [Pa], ``Ix``, ``Iy`` [m^4], pressure stiffening (0 or 1).
    chamber : ndarray, shape (n_chambers, 7)
        Per chamber: ``Psi`` [m^3], ``sin beta``, ``-cos beta``, lower and upper bound [Pa],
        moment direction ``d1``, ``d2`` components (with exact zeros, as
        :attr:`~softshape.robots.Chamber.moment_direction`).
    offsets : ndarray of int64, shape (n_sections + 1,)
        Section ``k``'s chambers are ``order[offsets[k]:offsets[k + 1]]``.
    order : ndarray of int64, shape (n_chambers,)
        Chamber indices grouped by section.
    zeros : ndarray, shape (n_sections, 3)
        Load moments of an unloaded robot (read-only zeros, for results).
    zeros_work : ndarray, shape (n_sections, 3)
        The same zeros, writable, for the kernels only (a read-only argument would compile a
        second variant of a kernel and take numba's slow dispatch path); never written.
    saturated_below, saturated_above : ndarray, shape (n_chambers,)
        A pressure at or below / at or above these [Pa] is at its bound (``1e-9`` of the
        chamber's range, at least 1 Pa, from it).
    packed : ndarray
        All of the above that :func:`ph_eb_nb` needs, in one array (one kernel argument):
        ``n, n_chambers, lengths_m, base_rotation, section, offsets, order, chamber``.
    n_out : int
        Size of :func:`ph_eb_nb`'s output array.
    pressures_in_out : slice
        Where the pressures are in that output (``3 n : 3 n + n_chambers``).
    block_size : int
        Size of a spline's kernel block with the robot's section count (``24 n``).
    """

    n_sections: int
    n_chambers: int
    lengths_m: np.ndarray
    base_rotation: np.ndarray
    section: np.ndarray
    chamber: np.ndarray
    offsets: np.ndarray
    order: np.ndarray
    zeros: np.ndarray
    zeros_work: np.ndarray
    saturated_below: np.ndarray
    saturated_above: np.ndarray
    packed: np.ndarray
    n_out: int
    pressures_in_out: slice
    block_size: int

    @property
    def robot_data(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(section, chamber, offsets, order)``: the robot's leading arguments of
        :func:`section_system_nb` and :func:`pressures_nb`."""
        return self.section, self.chamber, self.offsets, self.order


def ph_eb_arrays(robot: RobotDescription) -> PHEBArrays:
    """The robot's :class:`PHEBArrays`, built on the first call and kept with the robot."""
    hit = robot.__dict__.get("_ph_eb_arrays")
    if hit is None:
        # a frozen dataclass: the value goes into the instance dict, as robot.rod_spec() does
        hit = robot.__dict__.setdefault("_ph_eb_arrays", _build(robot))
    return hit


def _build(robot: RobotDescription) -> PHEBArrays:
    n = robot.n_sections
    sec = np.array(
        [
            [
                s.youngs_modulus_pa,
                s.second_moment_m4[0],
                s.second_moment_m4[1],
                1.0 if s.pressure_stiffening else 0.0,
            ]
            for s in robot.sections
        ],
        dtype=np.float64,
    ).reshape(n, 4)
    bounds = robot.pressure_bounds_pa
    ch = np.array(
        [
            [
                c.psi_m3,
                math.sin(c.angle_rad),
                -math.cos(c.angle_rad),
                bounds[i, 0],
                bounds[i, 1],
                c.moment_direction[0],
                c.moment_direction[1],
            ]
            for i, c in enumerate(robot.chambers)
        ],
        dtype=np.float64,
    ).reshape(-1, 7)
    groups = [robot.chambers_of_section(k) for k in range(n)]
    offsets = np.zeros(n + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(g) for g in groups])
    order = np.array([i for g in groups for i in g], dtype=np.int64)
    zeros = np.zeros((n, 3))
    span = np.maximum(bounds[:, 1] - bounds[:, 0], 1.0)
    below = bounds[:, 0] + 1e-9 * span
    above = bounds[:, 1] - 1e-9 * span
    for x in (zeros, below, above):
        x.flags.writeable = False
    lengths = np.array(robot.section_lengths_m, dtype=np.float64)
    rot = np.array(robot.base_rotation, dtype=np.float64)
    packed = np.concatenate(
        [[n, robot.n_chambers], lengths, rot.ravel(), sec.ravel(), offsets, order, ch.ravel()]
    ).astype(np.float64)
    return PHEBArrays(
        n_sections=n,
        n_chambers=robot.n_chambers,
        lengths_m=lengths,
        base_rotation=rot,
        section=sec,
        chamber=ch,
        offsets=offsets,
        order=order,
        zeros=zeros,
        zeros_work=np.zeros((n, 3)),
        saturated_below=below,
        saturated_above=above,
        packed=packed,
        n_out=14 * n + robot.n_chambers,
        pressures_in_out=slice(3 * n, 3 * n + robot.n_chambers),
        block_size=24 * n,
    )


# ------------------------------------------------------------------------------------------
# curvatures and frames
# ------------------------------------------------------------------------------------------
@njit(cache=True)
def _unit_tangent(H, t, out):  # pragma: no cover - compiled
    for d in range(3):
        out[d] = H[0, d] + t * (H[1, d] + t * (H[2, d] + t * (H[3, d] + t * H[4, d])))
    n = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    for d in range(3):
        out[d] /= n


@njit(cache=True)
def _turning(H, arc, slow, out):  # pragma: no cover - compiled
    """Turning vector over a whole section, slow stretches bridged (``_np_turning``)."""
    b = np.empty(5)
    bmin = np.inf
    for i in range(5):
        b[i] = 5.0 * (arc[i + 1] - arc[i])
        bmin = min(bmin, b[i])
    if bmin >= slow:
        _nb_darboux(H, 0.0, 1.0, out)
        return
    # the stretches where the speed (power coefficients c) is below slow
    c = np.zeros(5)
    for i in range(5):
        for j in range(5):
            c[i] += _B4P[i, j] * b[j]
    # where the speed crosses slow: the real roots in (0, 1) of c - slow
    shifted = np.empty(5)
    for i in range(5):
        shifted[i] = c[i]
    shifted[0] -= slow
    roots = np.empty(4)
    nr = unit_interval_roots(shifted, roots)
    knots = np.empty(nr + 2)
    knots[0] = 0.0
    knots[1] = 1.0
    for i in range(nr):
        knots[2 + i] = roots[i]
    nk = nr + 2
    # sorted distinct knots, as np.unique (which would compile a sort)
    knots = knots[: sort_unique(knots, nk)]
    v = np.empty(3)
    ta = np.empty(3)
    tb = np.empty(3)
    for d in range(3):
        out[d] = 0.0
    lo_run = knots[0]
    run_slow = np.bool_(False)  # not a literal: one compiled _add_stretch
    first = True
    for i in range(knots.size - 1):
        lo, hi = knots[i], knots[i + 1]
        m = 0.5 * (lo + hi)
        val = c[4]
        for j in range(3, -1, -1):
            val = val * m + c[j]
        is_slow = val < slow
        if first:
            lo_run, run_slow, first = lo, is_slow, False
        elif is_slow != run_slow:
            _add_stretch(H, lo_run, lo, run_slow, out, v, ta, tb)
            lo_run, run_slow = lo, is_slow
    _add_stretch(H, lo_run, knots[knots.size - 1], run_slow, out, v, ta, tb)


@njit(cache=True)
def _add_stretch(H, lo, hi, is_slow, out, v, a, b):  # pragma: no cover - compiled
    if not is_slow:
        _nb_darboux(H, lo, hi, v)
        for d in range(3):
            out[d] += v[d]
        return
    _unit_tangent(H, lo, a)
    _unit_tangent(H, hi, b)
    ax = a[1] * b[2] - a[2] * b[1]
    ay = a[2] * b[0] - a[0] * b[2]
    az = a[0] * b[1] - a[1] * b[0]
    sn = math.sqrt(ax * ax + ay * ay + az * az)
    angle = math.atan2(sn, a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
    if sn > 1e-300:
        out[0] += angle * ax / sn
        out[1] += angle * ay / sn
        out[2] += angle * az / sn
    elif angle > 0.5 * math.pi:  # a half turn: its axis from the exact integral
        _nb_darboux(H, lo, hi, v)
        va = v[0] * a[0] + v[1] * a[1] + v[2] * a[2]
        w0, w1, w2 = v[0] - va * a[0], v[1] - va * a[1], v[2] - va * a[2]
        nw = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if nw > 0.0:
            out[0] += angle * w0 / nw
            out[1] += angle * w1 / nw
            out[2] += angle * w2 / nw


@njit(cache=True)
def section_curvatures_nb(cp, arc, lengths, base_rotation, kappa, frames):  # pragma: no cover
    """Mean material curvature and start frame of each section of a PH spline, in place.

    Parameters
    ----------
    cp : ndarray, shape (6 n, 3)
        Control points, section after section [m].
    arc : ndarray, shape (6 n,)
        Bernstein coefficients of each section's arc length [m].
    lengths : ndarray, shape (n,)
        The robot's section lengths [m].
    base_rotation : ndarray, shape (3, 3)
    kappa : ndarray, shape (n, 3)
        Written: ``F_k^T (1/l_k) int kappa b ds`` [1/m].
    frames : ndarray, shape (n, 3, 3)
        Written: material frames ``F_k`` at the section starts (PH-EB transport).

    Returns
    -------
    bool
        The spline's section lengths are the robot's (relative :data:`LENGTH_RTOL`); nothing
        is written otherwise.
    """
    n = lengths.size
    for k in range(n):
        if abs(arc[6 * k + 5] - lengths[k]) / lengths[k] > LENGTH_RTOL:
            return False
    # element loops, not frames[0] = base_rotation: a slice assignment compiles numba's
    # shape-mismatch error message (string formatting, seconds of first-run compilation)
    for i in range(3):
        for j in range(3):
            frames[0, i, j] = base_rotation[i, j]
    ta = np.empty(3)
    tb = np.empty(3)
    R = np.empty((3, 3))
    for k in range(1, n):
        o = 6 * (k - 1)
        na = 0.0
        nb = 0.0
        for d in range(3):
            ta[d] = cp[o + 1, d] - cp[o, d]
            tb[d] = cp[o + 5, d] - cp[o + 4, d]
            na += ta[d] * ta[d]
            nb += tb[d] * tb[d]
        na = math.sqrt(na)
        nb = math.sqrt(nb)
        for d in range(3):
            ta[d] /= na
            tb[d] /= nb
        _smallest_rotation(ta, tb, R)
        for i in range(3):
            for j in range(3):
                s = 0.0
                for m in range(3):
                    s += R[i, m] * frames[k - 1, m, j]
                frames[k, i, j] = s
    H = np.empty((5, 3))
    D = np.empty((5, 3))
    W = np.empty(3)
    for k in range(n):
        o = 6 * k
        for i in range(5):
            for d in range(3):
                D[i, d] = 5.0 * (cp[o + i + 1, d] - cp[o + i, d])
        for i in range(5):
            for d in range(3):
                s = 0.0
                for j in range(5):
                    s += _B4P[i, j] * D[j, d]
                H[i, d] = s
        L = arc[o + 5]
        _turning(H, arc[o : o + 6], SPEED_WARN * L, W)
        for i in range(3):
            s = 0.0
            for j in range(3):
                s += frames[k, j, i] * (W[j] / L)
            kappa[k, i] = s
    return True


@njit(cache=True)
def ph_eb_nb(spline, out, packed):  # pragma: no cover - compiled
    """The unloaded PH-EB step in one call: :func:`section_curvatures_nb`, then
    :func:`pressures_nb` without load moments, uncoupled.

    Parameters
    ----------
    spline : ndarray, shape (24 n,)
        The spline's control points ``cp`` (18 n, the (6 n, 3) of
        :func:`section_curvatures_nb` row after row), then its arc-length coefficients
        ``arc`` (6 n) (``PHSpline._kernel_block``); read only.
    out : ndarray, shape (:attr:`PHEBArrays.n_out`,)
        Written: ``kappa`` (3 n), pressures (n_chambers), residuals (n), status (n), start
        frames (9 n), as in :func:`section_curvatures_nb` and :func:`pressures_nb`.
    packed : ndarray
        :attr:`PHEBArrays.packed` of the robot.

    Returns
    -------
    int
        ``-2`` when the spline's section lengths are not the robot's (nothing written), else
        the result of :func:`pressures_nb`.
    """
    n = int(packed[0])
    nc = int(packed[1])
    o = 2
    lengths = packed[o : o + n]
    o += n
    rot = packed[o : o + 9].reshape((3, 3))
    o += 9
    section = packed[o : o + 4 * n].reshape((n, 4))
    o += 4 * n
    offsets = np.empty(n + 1, dtype=np.int64)
    for k in range(n + 1):
        offsets[k] = int(packed[o + k])
    o += n + 1
    order = np.empty(nc, dtype=np.int64)
    for i in range(nc):
        order[i] = int(packed[o + i])
    o += nc
    chamber = packed[o : o + 7 * nc].reshape((nc, 7))
    if spline.shape[0] != 24 * n:
        return -2
    cp = spline[0 : 18 * n].reshape((6 * n, 3))
    arc = spline[18 * n : 24 * n]
    kappa = out[0 : 3 * n].reshape((n, 3))
    P = out[3 * n : 3 * n + nc]
    residuals = out[3 * n + nc : 4 * n + nc]
    status = out[4 * n + nc : 5 * n + nc]
    frames = out[5 * n + nc : 14 * n + nc].reshape((n, 3, 3))
    if not section_curvatures_nb(cp, arc, lengths, rot, kappa, frames):
        return -2
    m_load = np.zeros((n, 3))
    for i in range(nc):
        P[i] = 0.0
    return pressures_nb(
        section,
        chamber,
        offsets,
        order,
        kappa,
        m_load,
        frames,
        np.bool_(False),  # not a literal: one compiled pressures_nb for every caller
        n - 1,
        P,
        residuals,
        status,
    )


# ------------------------------------------------------------------------------------------
# pressures
# ------------------------------------------------------------------------------------------
@njit(cache=True)
def _min_norm(a, b, lo, hi, tol, p):  # pragma: no cover - compiled
    """Exact minimum-norm solution of ``A P = b`` in the box into p, for a clearly rank-2
    ``A`` (2, n). False when it is not found this way: then
    :func:`softshape.models.pressures.solve_section_pressures` decides (rank-deficient ``A``,
    no solution in the box, or a family of more than one dimension not met at its minimum).

    ``A^T = Q R`` (Gram-Schmidt on two columns): ``P0 = Q R^-T b`` is the minimum-norm
    solution and, for three chambers, ``Q``'s orthogonal complement ``q1 x q2`` the family's
    direction, as in ``pressures._min_norm_within_bounds``.
    """
    n = a.shape[1]
    r11 = 0.0
    for i in range(n):
        r11 += a[0, i] * a[0, i]
    r11 = math.sqrt(r11)
    if r11 == 0.0:
        return False
    q1 = np.empty(n)
    q2 = np.empty(n)
    r12 = 0.0
    for i in range(n):
        q1[i] = a[0, i] / r11
        r12 += q1[i] * a[1, i]
    r22 = 0.0
    for i in range(n):
        q2[i] = a[1, i] - r12 * q1[i]
        r22 += q2[i] * q2[i]
    r22 = math.sqrt(r22)
    # singular values of the triangle [[r11, 0], [r12, r22]]: s1 s2 = r11 r22
    s1 = math.sqrt(r11 * r11 + r12 * r12 + r22 * r22)  # >= the largest, <= sqrt(2) times it
    if not r11 * r22 > 1e-10 * s1 * s1:  # not clearly rank 2 (the numpy path decides)
        return False
    for i in range(n):
        q2[i] /= r22
    y0 = b[0] / r11
    y1 = (b[1] - r12 * y0) / r22
    for i in range(n):
        p[i] = q1[i] * y0 + q2[i] * y1
    if _residual(a, b, p) > tol:
        return False
    inside = True
    for i in range(n):
        if p[i] < lo[i] or p[i] > hi[i]:
            inside = False
    if inside:
        return True
    if n != 3:
        return False
    v = np.empty(3)
    v[0] = q1[1] * q2[2] - q1[2] * q2[1]
    v[1] = q1[2] * q2[0] - q1[0] * q2[2]
    v[2] = q1[0] * q2[1] - q1[1] * q2[0]
    t_lo = -np.inf
    t_hi = np.inf
    for i in range(n):
        if abs(v[i]) < 1e-15:
            if p[i] < lo[i] - 1e-12 * max(1.0, hi[i]) or p[i] > hi[i] * (1 + 1e-12):
                return False
            continue
        t1 = (lo[i] - p[i]) / v[i]
        t2 = (hi[i] - p[i]) / v[i]
        if t1 > t2:
            t1, t2 = t2, t1
        t_lo = max(t_lo, t1)
        t_hi = min(t_hi, t2)
    if t_lo > t_hi:
        return False
    # p is orthogonal to v: |p + t v|^2 = |p|^2 + t^2, the smallest |t| wins
    t = min(max(0.0, t_lo), t_hi)
    for i in range(n):
        p[i] = p[i] + t * v[i]
    return True


@njit(cache=True)
def _residual(a, b, p):  # pragma: no cover - compiled
    s0 = 0.0
    s1 = 0.0
    for i in range(a.shape[1]):
        s0 += a[0, i] * p[i]
        s1 += a[1, i] * p[i]
    r0 = s0 - b[0]
    r1 = s1 - b[1]
    return math.sqrt(r0 * r0 + r1 * r1)


@njit(cache=True)
def section_system_nb(
    section, chamber, offsets, order, kappa, m_load, frames, coupled, k, P, a, b
):  # pragma: no cover - compiled
    """The system ``A P = b`` of section ``k`` (``pressures.section_system``, with the
    coupling of ``"ph-eb-paper"`` to the distal pressures ``P``) into ``a`` (2, n_k), ``b`` (2,)."""
    ik0 = section[k, 1] * kappa[k, 0]
    ik1 = section[k, 2] * kappa[k, 1]
    st = section[k, 3]
    b[0] = section[k, 0] * ik0 - m_load[k, 0]
    b[1] = section[k, 0] * ik1 - m_load[k, 1]
    if coupled:
        for j in range(k + 1, offsets.size - 1):
            for q in range(offsets[j], offsets[j + 1]):
                i = order[q]
                f = chamber[i, 0] * P[i]
                m0 = f * chamber[i, 5]
                m1 = f * chamber[i, 6]
                # (F_k^T F_j) (m0, m1, 0), first two rows
                for r in range(2):
                    s = 0.0
                    for c in range(3):
                        s += frames[k, c, r] * (frames[j, c, 0] * m0 + frames[j, c, 1] * m1)
                    b[r] -= s
    q0 = offsets[k]
    for c in range(offsets[k + 1] - q0):
        i = order[q0 + c]
        a[0, c] = chamber[i, 0] * chamber[i, 1] - st * ik0
        a[1, c] = chamber[i, 0] * chamber[i, 2] - st * ik1


@njit(cache=True)
def pressures_nb(
    section, chamber, offsets, order, kappa, m_load, frames, coupled, start, P, residuals, status
):  # pragma: no cover - compiled
    """Chamber pressures of sections ``start, start - 1, ..., 0`` (distal first), in place.

    Parameters
    ----------
    section, chamber, offsets, order : ndarray
        The robot's :class:`PHEBArrays` fields.
    kappa, m_load : ndarray, shape (n, 3)
        Mean material curvatures [1/m] and load moments [N m] of the sections.
    frames : ndarray, shape (n, 3, 3)
        Section start frames (the coupling of ``"ph-eb-paper"``).
    coupled : bool
        The paper's Eq. 41 as printed (distal chambers' moments act in proximal sections).
    start : int
        First section to solve (``n - 1`` at first).
    P : ndarray, shape (n_chambers,)
        Pressures [Pa]; the distal sections' are read (coupling) and this call's written.
    residuals : ndarray, shape (n,)
        Moment residuals [N m], written.
    status : ndarray, shape (n,)
        Written (float): 0 reached, 1 not reachable (best bounded answer), 2 passive section that
        cannot carry its moment.

    Returns
    -------
    int
        ``-1`` when every section is reached, ``-3`` when every section is solved but some
        is not reachable (``status``), else the section ``k`` whose several chambers need
        :func:`softshape.models.pressures.solve_section_pressures` (its system from
        :func:`section_system_nb`; sections ``k - 1 ... 0`` are left to a later call).
    """
    rtol = 1e-9
    bound_rtol = BOUND_RTOL
    b = np.empty(2)
    nmax = 0
    for k in range(offsets.size - 1):
        nmax = max(nmax, offsets[k + 1] - offsets[k])
    abuf = np.empty((2, nmax))
    lo = np.empty(nmax)
    hi = np.empty(nmax)
    p = np.empty(nmax)
    out = -1
    for k in range(start, -1, -1):
        q0 = offsets[k]
        n = offsets[k + 1] - q0
        a = abuf[:, :n]
        section_system_nb(
            section, chamber, offsets, order, kappa, m_load, frames, coupled, k, P, a, b
        )
        if n == 0:
            res = math.sqrt(b[0] * b[0] + b[1] * b[1])
            residuals[k] = res
            status[k] = 0 if res <= 1e-12 else 2
            if status[k]:
                out = -3
            continue
        for c in range(n):
            i = order[q0 + c]
            lo[c] = chamber[i, 3]
            hi[c] = chamber[i, 4]
        if n == 1:
            a0, a1, b0, b1 = a[0, 0], a[1, 0], b[0], b[1]
            aa = a0 * a0 + a1 * a1
            p_ls = (a0 * b0 + a1 * b1) / aa if aa > 0 else lo[0]
            p1 = min(max(p_ls, lo[0]), hi[0])
            res = math.hypot(a0 * p1 - b0, a1 * p1 - b1)
            tol = 10 * rtol * (math.hypot(b0, b1) + math.sqrt(aa) * hi[0])
            ok = res <= tol
            if not ok:
                ptol = bound_rtol * max(hi[0] - lo[0], 1.0)
                pw = min(max(p_ls, lo[0] - ptol), hi[0] + ptol)
                ok = math.hypot(a0 * pw - b0, a1 * pw - b1) <= tol
            P[order[q0]] = p1
            residuals[k] = res
            status[k] = 0 if ok else 1
            if not ok:
                out = -3
            continue
        fro = 0.0
        hmax = -np.inf
        for c in range(n):
            fro += a[0, c] * a[0, c] + a[1, c] * a[1, c]
            hmax = max(hmax, hi[c])
        scale = math.sqrt(b[0] * b[0] + b[1] * b[1]) + math.sqrt(fro) * hmax
        if scale == 0.0:
            scale = 1.0
        if not _min_norm(a, b, lo[:n], hi[:n], rtol * scale, p):
            return k
        for c in range(n):
            p[c] = min(max(p[c], lo[c]), hi[c])
            P[order[q0 + c]] = p[c]
        residuals[k] = _residual(a, b, p)
        status[k] = 0
    return out
