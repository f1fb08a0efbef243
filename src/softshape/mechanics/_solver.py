"""The rod statics solver: Newton shooting on the base moment, load continuation.

The method is described in ``docs/rod.md`` ("Method"). Stages of :func:`solve_statics`:
argument checks, the problem on its grid (:class:`_Shooter`, in ``_shooting.py``), an
initial guess, damped Newton, load continuation when Newton fails or finds an unstable
equilibrium, the outcome message, and the stations (with the pressure Jacobians on request).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from operator import truediv

import numpy as np

from .._geometry import quaternion_from_matrix
from .._status import RodStatus
from .._validation import SoftshapeError, as_finite_float, as_int
from ._grid import (
    _build_grid,
    _distal_moments,
    _Grid,
    _grid_node_s,
    _kept_segment_nodes,
    _load_setup,
    _LoadSetup,
    _n_segments,
)
from ._rod_kernels import NUMBA_KERNELS, RodKernels
from ._rod_setup_kernels import cold_guess_nb
from ._shooting import _newton, _Shooter
from ._spec import RodSpec, _section_params
from ._stations import StationCurveMixin, StationJacobians
from .loads import Loads

__all__ = ["RodSolution", "solve_statics"]

DEFAULT_TOL_M = 1e-7  # [m] default accuracy of a solve


@dataclass(frozen=True, eq=False)
class RodSolution(StationCurveMixin):
    """Result of :func:`solve_statics` (scipy-style).

    Attributes
    ----------
    s_m : ndarray, shape (N,)
        Arc lengths of the stations [m], non-decreasing from 0 to ``L``; at a section boundary
        or a point load the station appears twice (proximal then distal limit).
    p : ndarray, shape (N, 3)
        Centreline positions [m] (world frame).
    R : ndarray, shape (N, 3, 3)
        Material frames ``[d1 d2 d3]`` (columns, world frame).
    n : ndarray, shape (N, 3)
        Internal force [N] (world frame).
    m : ndarray, shape (N, 3)
        Internal moment [N m] (world frame).
    u : ndarray, shape (N, 3)
        Curvature/twist in the material frame [1/m].
    success : bool
        Whether the tip boundary condition was met to the tolerance.
    status : RodStatus
        ``CONVERGED`` (0) to a stable equilibrium; ``ITERATION_LIMIT`` (1); ``STALLED`` (2,
        Newton or continuation); ``NUMERICAL_FAILURE`` (3, non-finite values or a singular
        Jacobian); ``UNSTABLE`` (4, only an unstable equilibrium was found).
    message : str
        Human-readable outcome.
    residual : float
        Norm of the shooting residual: the tip condition ``|m(L) - M_tip|`` [N m] (with
        multiple shooting also the frame [rad] and moment [N m] matching at segment starts).
    nit : int
        Newton iterations (all continuation stages included).
    nfev : int
        Number of shooting integrations.
    pressures_pa : ndarray, shape (n_chambers,)
        The pressures of the solve [Pa].
    loads : Loads
        The (resolved) loads of the solve.
    spec : RodSpec
        The rod.
    jacobians : StationJacobians or None
        Pressure derivatives (``jacobian=True``).
    error_estimate_m : float
        Predicted position change of the next Newton correction (solver error estimate) [m].
    segments : int
        Number of shooting segments used (1: simple shooting).
    """

    s_m: np.ndarray
    p: np.ndarray
    R: np.ndarray
    n: np.ndarray
    m: np.ndarray
    u: np.ndarray
    success: bool
    status: RodStatus
    message: str
    residual: float
    nit: int
    nfev: int
    pressures_pa: np.ndarray
    loads: Loads = field(repr=False)
    spec: RodSpec = field(repr=False)
    jacobians: StationJacobians | None = field(default=None, repr=False)
    error_estimate_m: float = 0.0
    segments: int = 1
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def base_moment(self) -> np.ndarray:
        """Reaction moment ``m(0)`` at the clamp [N m] (world frame)."""
        return self.m[0].copy()

    @classmethod
    def _trusted(cls, values: dict) -> RodSolution:
        """A solution from values the solver built itself, every field given: no ``__init__``
        (a frozen dataclass sets each field through ``object.__setattr__``)."""
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj


def _kernel_set(backend: object) -> RodKernels:
    if isinstance(backend, RodKernels):
        return backend
    if backend == "numba":
        return NUMBA_KERNELS
    raise SoftshapeError(
        f"backend = {backend!r}: expected 'numba' or a RodKernels kernel set "
        "(the pure-numpy reference kernels are part of the test suite)"
    )


def _check_arguments(spec, loads, tol_m, max_iter, steps, segments, initial) -> float:
    """Validate the arguments of :func:`solve_statics`; return ``tol_m`` as a float."""
    if not isinstance(spec, RodSpec):
        raise SoftshapeError(f"spec = {spec!r}: expected a RodSpec")
    if not isinstance(loads, Loads):
        raise SoftshapeError(f"loads = {loads!r}: expected a softshape.Loads")
    if loads.gravity is None:
        raise SoftshapeError(
            "loads.gravity is None ('the robot's default'): the rod solver needs an explicit "
            "gravity [m/s^2]; call loads.resolved(default_gravity) first, or pass "
            "gravity=(0, 0, 0) for none"
        )
    # the common case first: a positive finite float and a non-negative int
    tol = tol_m if type(tol_m) is float and 0.0 < tol_m < math.inf else None
    if tol is None:
        tol = as_finite_float(tol_m, "tol_m", unit="m", positive=True)
    if not (type(max_iter) is int and max_iter >= 0):
        as_int(max_iter, "max_iter", minimum=0)
    for name, v in (("steps", steps), ("segments", segments)):
        if v is not None:
            as_int(v, name, minimum=1)
    if initial is not None and not isinstance(initial, RodSolution):
        raise SoftshapeError(f"initial = {type(initial).__name__}: expected a RodSolution")
    return tol


def _residual_floor(spec: RodSpec, loads: Loads, ls: _LoadSetup, kinv, ustar) -> float:
    """Round-off floor of the shooting residual [N m], from a moment scale of the problem."""
    return 1e-13 * max(ls.load_moment_scale + _pressure_moment_sum(ustar, kinv), 1e-300)


def _residual_floor_rows(ls: _LoadSetup, kinv: np.ndarray, ustar: np.ndarray) -> np.ndarray:
    """:func:`_residual_floor` of many pressure sets, ``kinv``, ``ustar`` (m, nsec, 3): the same
    sums. Returns (m,)."""
    m = kinv.shape[0]
    ratios = np.abs(ustar.reshape(m, -1) / kinv.reshape(m, -1)).tolist()
    acc = np.array([math.fsum(row) for row in ratios])
    return 1e-13 * np.maximum(ls.load_moment_scale + acc, 1e-300)


def _pressure_moment_sum(ustar: np.ndarray, kinv: np.ndarray) -> float:
    """``sum |u*_k / K_k^-1|`` [N m] over sections and components (``math.fsum``: the same
    value however the terms are ordered or batched)."""
    return math.fsum(map(abs, map(truediv, ustar.ravel().tolist(), kinv.ravel().tolist())))


#: Newton iterations of a solve's first run, from its guess (then the load continuation)
_FIRST_NEWTON = 25


class _Unloaded:
    """The unloaded rod (``m = 0``) of a shooter on its nodes: computed on first use or by
    :meth:`cold_guess`, then kept (the load continuation starts from it)."""

    __slots__ = ("_filled", "_shoot", "_value")

    def __init__(self, shoot: _Shooter):
        self._shoot = shoot
        self._value = None
        self._filled = False  # the shooter's unloaded-node buffers hold it (cold_guess)

    def __call__(self):
        if self._value is None:
            shoot = self._shoot
            if self._filled:
                y = shoot._un_y
                self._value = (shoot._un_s, y[:, 0:3], y[:, 3:7])
            else:
                self._value = shoot.unloaded()
        return self._value

    def cold_guess(self, loads: Loads) -> tuple[np.ndarray, np.ndarray]:
        """Frames and moments at the segment starts (new arrays): the unloaded shape's frames
        and the moments balancing ``loads`` (those of the shooter's grid) on that shape."""
        shoot = self._shoot
        K = shoot.K
        seg_q = np.empty((K, 4))
        seg_m = np.empty((K, 3))
        cold_guess_nb(
            shoot.ustar,
            loads.gravity,
            shoot.seg_node,
            shoot._un_s,
            shoot._un_y,
            seg_q,
            seg_m,
            *_guess_args(shoot),
        )
        self._filled = True
        return seg_q, seg_m

    def distal_moments(self, loads: Loads) -> np.ndarray:
        """Moments at the segment starts balancing the loads on the unloaded shape."""
        return self.cold_guess(loads)[1]


def _guess_args(shoot: _Shooter) -> tuple:
    """The arguments of :func:`cold_guess_nb` after the per-solve ones: those of the shooter's
    grid and rod, kept on the grid."""
    grid, spec = shoot.grid, shoot.spec
    hit = grid.guess_args
    if hit is not None and hit[0] is spec:
        return hit[1]
    ls = grid.ls
    pt_node = grid.pt_node
    if pt_node is None:
        pt_node = grid.pt_node = grid.iv_first[ls.pt_iv]
    args = (
        spec._p0,
        spec._q0,
        ls.iv_a,
        ls.iv_b,
        grid.iv_steps,
        ls.iv_sec,
        spec._breaks,
        spec._sec_mu,
        ls.has_weight,
        ls.pt_s,
        pt_node,
        ls.pt_force,
        ls.iv_jump,
        ls.m_tip,
        ls.moment_sum,
        1e-15 * spec._length,
    )
    grid.guess_args = (spec, args)
    return args


def _warm_guess(shoot: _Shooter, loads: Loads, P: np.ndarray, initial: RodSolution):
    """Segment frames and moments from a previous solution (of this rod or another one)."""
    spec, grid, ls, seg_node, K = shoot.spec, shoot.grid, shoot.ls, shoot.seg_node, shoot.K
    L = spec.length_m
    nc = spec.n_chambers
    # a previous solution is only a guess: another rod (e.g. a calibration step with other
    # parameters) is fine, its arc lengths are scaled to this rod
    same_rod = abs(initial.length_m - L) <= 1e-9 * L and len(initial.pressures_pa) == nc
    if K == 1:
        seg_q = shoot.q0[None, :].copy()
        seg_m = initial.m[0:1].copy()
    else:
        s_k = _grid_node_s(grid)[seg_node] * (initial.length_m / L)
        seg_q = quaternion_from_matrix(initial.frames(s_k))
        seg_q[0] = shoot.q0
        seg_m = initial.internal_moment(s_k)
        seg_m[0] = initial.m[0]
    if same_rod and initial.loads is not loads and initial.loads != loads:
        # moment balance of the changed loads on the previous shape
        ls_old = _load_setup(spec, initial.loads)
        idx = (
            np.searchsorted(initial.s_m, _grid_node_s(grid)[seg_node])
            if K > 1
            else np.zeros(1, dtype=np.int64)
        )
        idx = np.minimum(idx, len(initial.s_m) - 1)
        seg_m = seg_m + (
            _distal_moments(
                ls, spec, loads.gravity, initial.s_m, initial.p, initial.at(ls.pt_s), idx
            )
            - _distal_moments(
                ls_old,
                spec,
                initial.loads.gravity,
                initial.s_m,
                initial.p,
                initial.at(ls_old.pt_s),
                idx,
            )
        )
    jb = initial.jacobians
    if (
        same_rod
        and K == 1
        and jb is not None
        and jb.base_moment is not None
        and jb.base_moment.shape[1] == nc
    ):
        seg_m[0] += jb.base_moment @ (P - initial.pressures_pa)
    return seg_q, seg_m


def _continuation(shoot: _Shooter, unloaded: _Unloaded, m_guess, tol, rfloor, budget, total_it):
    """Load continuation from the unloaded state (``m = 0`` exactly at load factor 0), keeping
    to the stable branch.

    Returns ``(reached, seg_q, seg_m, out, total_it, lam_ok, fail_kind)``; when not reached,
    ``seg_q, seg_m`` are ``None`` and the caller re-evaluates its own last iterate.
    """
    K = shoot.K
    _, _, q_un = unloaded()
    q_ok, m_ok, lam_ok = q_un[shoot.seg_node].copy(), np.zeros((K, 3)), 0.0
    prev = None
    dlam = 0.25
    fail_kind = ""
    out = None
    while total_it < budget:
        lam = min(1.0, lam_ok + dlam)
        if prev is None:
            gq, gm = q_ok, m_guess * lam
        else:  # secant predictor
            lam_p, q_p, m_p = prev
            t = (lam - lam_ok) / (lam_ok - lam_p)
            sgn = np.where(np.sum(q_p * q_ok, axis=1) < 0, -1.0, 1.0)[:, None]
            gq = q_ok + t * (q_ok - sgn * q_p)
            gq /= np.linalg.norm(gq, axis=1, keepdims=True)
            gm = m_ok + t * (m_ok - m_p)
        gq[0] = shoot.q0
        shoot.set_lambda(lam)
        st, q_new, m_new, out, it = _newton(
            shoot, gq, gm, tol, min(12, budget - total_it), rfloor * max(lam, 1e-3)
        )
        total_it += it
        if st == RodStatus.CONVERGED and shoot.unstable_at() is None:
            prev = (lam_ok, q_ok, m_ok)
            lam_ok, q_ok, m_ok = lam, q_new, m_new
            if lam_ok >= 1.0:
                return True, q_new, m_new, out, total_it, lam_ok, fail_kind
            if it <= 4:
                dlam = min(2.0 * dlam, 1.0)
        else:
            fail_kind = "unstable" if st == RodStatus.CONVERGED else "newton"
            dlam *= 0.5
            if dlam < 1e-4:
                break
    return False, None, None, out, total_it, lam_ok, fail_kind


def _solve(shoot: _Shooter, loads, seg_q, seg_m, m_guess, unloaded, tol, rfloor, max_iter):
    """Newton from the guess, then load continuation if needed.

    Returns ``(status, seg_q, seg_m, out, total_it, message, focal)``; ``message`` is empty
    unless the continuation wrote one.
    """
    budget = int(max_iter)
    status, seg_q, seg_m, out, nit = _newton(
        shoot, seg_q, seg_m, tol, min(budget, _FIRST_NEWTON), rfloor
    )
    total_it = nit
    message = ""
    focal = shoot.unstable_at() if status == RodStatus.CONVERGED else None
    if focal is not None:
        status = RodStatus.UNSTABLE  # an equilibrium, but an unstable one
    if status == RodStatus.CONVERGED or total_it >= budget:
        return status, seg_q, seg_m, out, total_it, message, focal
    if m_guess is None:
        m_guess = unloaded.distal_moments(loads)
    reached, q_new, m_new, out, total_it, lam_ok, fail_kind = _continuation(
        shoot, unloaded, m_guess, tol, rfloor, budget, total_it
    )
    if reached:
        message = f"converged with load continuation ({total_it} Newton iterations)"
        return RodStatus.CONVERGED, q_new, m_new, out, total_it, message, focal
    shoot.set_lambda(1.0)
    out, _ = shoot(seg_q, seg_m)
    stop = (
        f"load continuation stopped at load factor {lam_ok:.4g} after {total_it} Newton iterations"
    )
    if fail_kind == "unstable" and total_it < budget:
        stop += " (the stable branch ends there: buckling or a limit point)"
    if status == RodStatus.UNSTABLE:
        message = (
            f"only an unstable equilibrium was found (focal point at s = {focal:.4g} m); {stop}"
        )
    else:
        status = RodStatus.ITERATION_LIMIT if total_it >= budget else RodStatus.STALLED
        message = stop
    return status, seg_q, seg_m, out, total_it, message, focal


def _outcome_message(status, message, total_it, max_iter, focal, out) -> str:
    """The human-readable outcome of a solve."""
    if status == RodStatus.CONVERGED and not message:
        message = f"converged in {total_it} Newton iterations"
    elif status == RodStatus.ITERATION_LIMIT and not message:
        message = f"iteration limit max_iter = {max_iter} reached"
    elif status == RodStatus.STALLED and not message:
        message = "Newton's method stalled (no decrease of its corrections)"
    elif status == RodStatus.NUMERICAL_FAILURE:
        message = "non-finite values or singular shooting Jacobian"
    elif status == RodStatus.UNSTABLE and not message:
        message = f"only an unstable equilibrium was found (focal point at s = {focal:.4g} m)"
    if status != RodStatus.CONVERGED:
        message = (
            "not converged: "
            + message
            + f"; residual {out[0]:.3g}, predicted error {out[1]:.3g} m "
            "(fields hold the last iterate, not a stable equilibrium)"
        )
    return message


def _station_fields(shoot: _Shooter):
    """Frames, internal forces and curvatures at the stations of the last evaluation."""
    grid, ls = shoot.grid, shoot.ls
    N = grid.n_nodes
    Rn = np.empty((N, 3, 3))
    nn = np.empty((N, 3))
    un = np.empty((N, 3))
    shoot.post(
        shoot.node_s,
        shoot.node_y,
        grid.node_iv,
        ls.iv_b,
        shoot.nb,
        shoot.f,
        ls.iv_sec,
        shoot.ustar,
        shoot.kinv,
        Rn,
        nn,
        un,
    )
    return Rn, nn, un


def _no_chamber_jacobians(n_nodes: int) -> StationJacobians:
    N0 = np.zeros((n_nodes, 3, 0))
    return StationJacobians(
        tip=np.zeros((6, 0)),
        position=N0,
        tangent=N0,
        tangent_rate=N0,
        rotation=N0,
        base_moment=np.zeros((3, 0)),
    )


def solve_statics(
    spec: RodSpec,
    pressures_pa: object,
    loads: Loads,
    *,
    tol_m: float = DEFAULT_TOL_M,
    initial: RodSolution | None = None,
    max_iter: int = 100,
    jacobian: bool = False,
    steps: int | None = None,
    segments: int | None = None,
    backend: str | RodKernels = "numba",
) -> RodSolution:
    """Static equilibrium of a pressurised, loaded, clamped Kirchhoff rod.

    Parameters
    ----------
    spec : RodSpec
        The rod (sections, chambers, clamp pose).
    pressures_pa : array_like, shape (n_chambers,)
        Chamber gauge pressures [Pa] (``[]`` for a rod without chambers).
    loads : Loads
        External dead loads with an explicit gravity (use ``loads.resolved(g)``).
    tol_m : float, optional
        Target accuracy of the station positions [m]: Newton stops when its next correction
        would move the rod by less than this, and (unless ``steps`` is given) the integration
        steps are chosen for a discretisation error below it. Default 1e-7 m.
    initial : RodSolution, optional
        A previous solution to warm-start from (other pressures or loads; a solution of
        another rod is used as a rough guess only).
    max_iter : int, optional
        Budget of Newton iterations, continuation stages included. Default 100.
    jacobian : bool, optional
        Also compute the derivatives with respect to the pressures (``tip_jacobian``,
        ``shape_jacobian``). Default False.
    steps : int, optional
        Fixed number of RK4 steps per section instead of the automatic rule.
    segments : int, optional
        Number of multiple-shooting segments; default automatic (one unless large tension
        loads make simple shooting ill-conditioned).
    backend : "numba" or RodKernels
        The compiled kernels (default) or another implementation of the same kernel set
        (:class:`softshape.mechanics.rod.RodKernels`).

    Returns
    -------
    RodSolution
        With ``success=False`` and a message when no stable equilibrium was found (the fields
        then hold the last iterate).

    Examples
    --------
    >>> import numpy as np
    >>> from softshape.mechanics import Loads, RodChamber, RodSection, RodSpec, solve_statics
    >>> sec = RodSection(length_m=0.087, youngs_modulus_pa=4e5, shear_modulus_pa=4e5 / 2.9,
    ...                  second_moment_m4=1.6e-8, linear_density_kg_m=0.23)
    >>> spec = RodSpec(sections=[sec], chambers=[RodChamber(section=0, angle_rad=np.pi / 2,
    ...                psi_m3=4.8e-6)])
    >>> sol = solve_statics(spec, [30e3], Loads(gravity=(0, 0, 0)))
    >>> bool(sol.success)
    True
    """
    tol = _check_arguments(spec, loads, tol_m, max_iter, steps, segments, initial)
    kernels = _kernel_set(backend)
    P = spec.check_pressures(pressures_pa)
    return _solve_statics(
        spec,
        P,
        loads,
        tol_m=tol,
        initial=initial,
        max_iter=int(max_iter),
        jacobian=bool(jacobian),
        steps=steps,
        segments=segments,
        kernels=kernels,
    )


def _solve_statics(
    spec: RodSpec,
    P: np.ndarray,
    loads: Loads,
    *,
    tol_m: float,
    initial: RodSolution | None = None,
    max_iter: int = 100,
    jacobian: bool = False,
    steps: int | None = None,
    segments: int | None = None,
    kernels: RodKernels = NUMBA_KERNELS,
) -> RodSolution:
    """:func:`solve_statics` on checked arguments (``P`` a float64 (n_chambers,) array, ``loads``
    resolved, ``tol_m`` a positive float): the entry of callers that validated their input."""
    tol = tol_m
    # ---- the problem on its grid
    kinv, ustar, ch_a, ch_b = _section_params(spec, P)
    ls = _load_setup(spec, loads)
    grid = _build_grid(spec, ls, ustar, kinv, tol, steps)
    nc = spec.n_chambers
    K = segments if segments is not None else _n_segments(spec, ls, kinv)
    seg_node = _kept_segment_nodes(grid, spec, int(K))
    shoot = _Shooter(spec, grid, kinv, ustar, ch_a, ch_b, nc if jacobian else 0, seg_node, kernels)
    rfloor = _residual_floor(spec, loads, ls, kinv, ustar)
    sol = _solve_shooter(shoot, P, loads, initial, tol, rfloor, max_iter, jacobian)
    shoot.release()
    return sol


def _solve_shooter(
    shoot: _Shooter,
    P: np.ndarray,
    loads: Loads,
    initial: RodSolution | None,
    tol: float,
    rfloor: float,
    max_iter: int,
    jacobian: bool,
) -> RodSolution:
    """The solve of :func:`_solve_statics` on its shooter (set up for ``P`` and ``loads``, no
    evaluations yet; its buffers hold the last iterate afterwards), from the guess onwards."""
    spec, grid = shoot.spec, shoot.grid
    kinv, ch_a, ch_b = shoot.kinv, shoot.ch_a, shoot.ch_b
    nc = spec.n_chambers
    # ---- initial guess: moment balance of the distal loads on a nearby shape
    unloaded = _Unloaded(shoot)
    if initial is not None:
        seg_q, seg_m = _warm_guess(shoot, loads, P, initial)
        m_guess = None
    else:
        # node 0 of the unloaded rod holds the clamp frame itself
        seg_q, seg_m = unloaded.cold_guess(loads)
        m_guess = seg_m  # never written: Newton and the continuation make new arrays
    # ---- Newton, then load continuation
    status, seg_q, seg_m, out, total_it, message, focal = _solve(
        shoot, loads, seg_q, seg_m, m_guess, unloaded, tol, rfloor, max_iter
    )
    message = _outcome_message(status, message, total_it, max_iter, focal, out)
    success = status == RodStatus.CONVERGED
    # ---- stations
    Rn, nn, un = _station_fields(shoot)
    jac = None
    if jacobian and success:
        jac = (
            _jacobians(shoot, grid, Rn, un, kinv, ch_a, ch_b, spec, nc)
            if nc
            else _no_chamber_jacobians(grid.n_nodes)
        )
    return _shot_solution(
        shoot,
        (Rn, nn, un),
        status=status,
        message=message,
        out=out,
        nit=int(total_it),
        pressures_pa=P,
        loads=loads,
        jacobians=jac,
    )


def _shot_solution(
    shoot: _Shooter,
    fields: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    status: int,
    message: str,
    out: np.ndarray,
    nit: int,
    pressures_pa: np.ndarray,
    loads: Loads,
    jacobians: np.ndarray | None,
) -> RodSolution:
    """The :class:`RodSolution` of the shooter's last evaluation: its nodes, the station
    ``fields`` ``(R, n, u)`` (:func:`_station_fields`), the residual and error estimate
    ``out`` of the shooting kernel, and the given outcome."""
    Rn, nn, un = fields
    node_y = shoot.node_y
    return RodSolution._trusted(
        {
            "s_m": shoot.node_s.copy(),
            "p": node_y[:, 0:3].copy(),
            "R": Rn,
            "n": nn,
            "m": node_y[:, 7:10].copy(),
            "u": un,
            "success": status == RodStatus.CONVERGED,
            "status": _STATUS[int(status)],
            "message": message,
            "residual": float(out[0]),
            "nit": nit,
            "nfev": int(shoot.nfev),
            "pressures_pa": pressures_pa.copy(),
            "loads": loads,
            "spec": shoot.spec,
            "jacobians": jacobians,
            "error_estimate_m": float(out[1]),
            "segments": shoot.K,
            "_cache": {"quat": node_y[:, 3:7].copy()},  # continuous along the rod
        }
    )


#: the status members by value (``RodStatus(v)`` is an enum look-up of a few microseconds)
_STATUS = {int(v): v for v in RodStatus}


def _jacobians(
    shoot: _Shooter, grid: _Grid, Rn, un, kinv, ch_a, ch_b, spec, nc
) -> StationJacobians:
    """Total pressure derivatives by the implicit function theorem on the shooting residual."""
    K, nloc = shoot.K, shoot.nloc
    dz = -np.linalg.solve(shoot.Jz, shoot.Jp)  # (nz, nc)
    D = np.zeros((K, nloc, nc))  # per segment: derivatives of its local unknowns
    D[0, nloc - 3 :] = dz[0:3]
    for k in range(1, K):
        D[k] = dz[3 + 6 * (k - 1) : 3 + 6 * k]
    N = grid.n_nodes
    dpos, dtan, dpp, rot = (np.empty((N, 3, nc)) for _ in range(4))
    node_sec = grid.ls.iv_sec[grid.node_iv]
    shoot.station_jac(
        shoot.node_y,
        shoot.node_dy,
        shoot.seg_node,
        nloc,
        D,
        shoot.end_dy,
        Rn,
        un,
        node_sec,
        kinv,
        spec._ch_sec,
        ch_a,
        ch_b,
        dpos,
        dtan,
        dpp,
        rot,
    )
    tip = np.concatenate([dpos[-1], rot[-1]], axis=0)
    return StationJacobians(
        tip=tip,
        position=dpos,
        tangent=dtan,
        tangent_rate=dpp,
        rotation=rot,
        base_moment=dz[0:3] if K == 1 else None,
    )
