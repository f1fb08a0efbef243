"""Reference rod statics with :func:`scipy.integrate.solve_bvp`: an independent implementation.

The same Kirchhoff rod as :mod:`softshape.mechanics.rod` (``docs/rod.md``, "Model"), written
independently and solved by collocation, as the reference of the benchmarks
("ratio to ``solve_bvp`` at the same accuracy") and a cross-check of the main solver:

- ``p' = d3``, ``R' = R [u]x``, ``u = u*_k + K_k^-1 R^T m``,
- ``n' + mu_k g = 0``, ``m' + d3 x n = 0`` between point loads,
- ``p(0), R(0)`` given (clamp), ``n(L) = F_tip``, ``m(L) = M_tip``,
- across a point wrench ``(F, M)`` at ``s_j``: ``n(s_j-) = n(s_j+) + F``,
  ``m(s_j-) = m(s_j+) + M``.

The discretisation is described in ``docs/rod.md`` ("Reference solver").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_bvp

from .._geometry import skew
from .._validation import SoftshapeError, as_array, as_finite_float
from ._spec import RodSpec
from .loads import Loads

__all__ = ["BvpStaticsResult", "solve_statics_bvp"]

_CAP_NODES = 500  # mesh cap of the attempts that may not converge
_NS = 18  # states per piece: p (3), R (9), n (3), m (3)
_P = slice(0, 3)
_R = slice(3, 12)
_N = slice(12, 15)
_M = slice(15, 18)

# Generators [e_k]x of so(3): _GEN[k] @ v = e_k x v.
_GEN = np.zeros((3, 3, 3))
for _k in range(3):
    _GEN[_k] = np.array([np.cross(np.eye(3)[_k], np.eye(3)[i]) for i in range(3)]).T


@dataclass(frozen=True)
class BvpStaticsResult:
    """Static equilibrium of a rod from :func:`solve_statics_bvp`.

    Attributes
    ----------
    s_m : ndarray, shape (N,)
        Arc lengths of the output nodes [m], base first (a piece boundary appears twice: the
        left and right limits, which differ in ``n`` and ``m`` at a point load).
    p : ndarray, shape (N, 3)
        Centreline positions [m], world frame.
    R : ndarray, shape (N, 3, 3)
        Frames ``[d1 d2 d3]`` (columns, world coordinates).
    n, m : ndarray, shape (N, 3)
        Internal force [N] and moment [N m] (world frame).
    success : bool
        ``solve_bvp`` converged to ``tol`` (and, with continuation, every step did).
    status : int
        ``solve_bvp``'s status of the last solve (0 converged, 1 too many nodes, 2 singular
        Jacobian, 3 tolerance not met); -1 if no solve was attempted.
    message : str
        Human-readable outcome.
    nit : int
        Total ``solve_bvp`` iterations (summed over continuation steps).
    max_rms_residual : float
        Largest relative collocation residual of the final mesh (``solve_bvp``'s measure,
        dimensionless, compare with ``tol``).
    bc_residual : float
        Largest boundary-condition residual (dimensionless).
    n_nodes : int
        Mesh nodes per piece of the final solve.
    continuation_steps : int
        Load-continuation steps used (1 = direct solve).
    """

    s_m: np.ndarray
    p: np.ndarray
    R: np.ndarray
    n: np.ndarray
    m: np.ndarray
    success: bool
    status: int
    message: str
    nit: int
    max_rms_residual: float
    bc_residual: float
    n_nodes: int
    continuation_steps: int
    _model: Any = field(default=None, repr=False, compare=False)
    _sol: Any = field(default=None, repr=False, compare=False)

    @property
    def tip_position(self) -> np.ndarray:
        """Tip position ``p(L)`` [m], shape ``(3,)``."""
        return self.p[-1]

    @property
    def tip_rotation(self) -> np.ndarray:
        """Tip frame ``R(L)``, shape ``(3, 3)``."""
        return self.R[-1]

    def at(self, s_m: object) -> np.ndarray:
        """Positions at arc lengths ``s_m`` [m] from the collocation interpolant.

        Parameters
        ----------
        s_m : array_like, shape (K,)
            Arc lengths in ``[0, L]`` [m].

        Returns
        -------
        ndarray, shape (K, 3)
            Positions [m].
        """
        return self._fields(s_m)[0]

    def frames(self, s_m: object) -> np.ndarray:
        """Frames ``[d1 d2 d3]`` at arc lengths ``s_m`` [m], shape ``(K, 3, 3)``."""
        return self._fields(s_m)[1]

    def _fields(self, s_m: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        if self._sol is None:
            raise SoftshapeError("this BvpStaticsResult holds no solution (the solve failed)")
        mod: _Model = self._model
        s = as_array(s_m, "s_m", shape=(None,), unit="m")
        length = mod.bounds[-1]
        if np.any(s < 0) or np.any(s > length * (1 + 1e-12)):
            raise SoftshapeError(f"s_m [m] has values outside [0, {length}]: {s.min()}..{s.max()}")
        piece = np.clip(np.searchsorted(mod.bounds, s, side="right") - 1, 0, mod.J - 1)
        h = mod.bounds[1:] - mod.bounds[:-1]
        tau = np.clip((s - mod.bounds[piece]) / h[piece], 0.0, 1.0)
        y = mod.dimensional(self._sol(tau))  # (J, 18, K)
        k = np.arange(s.size)
        sel = y[piece, :, k]  # (K, 18)
        return sel[:, _P], sel[:, _R].reshape(-1, 3, 3), sel[:, _N], sel[:, _M]


class _Model:
    """Dimensionless stacked multipoint problem of one rod, one set of pressures and loads."""

    def __init__(self, spec: Any, pressures: np.ndarray, loads: Any) -> None:
        sections = tuple(spec.sections)
        if not sections:
            raise SoftshapeError("spec.sections is empty: expected at least one RodSection")
        chambers = tuple(spec.chambers)
        if pressures.shape != (len(chambers),):
            raise SoftshapeError(
                f"pressures_pa [Pa] has shape {pressures.shape}: expected ({len(chambers)},), "
                "one gauge pressure per chamber"
            )
        if loads.gravity is None:
            raise SoftshapeError(
                "loads.gravity is None (the robot's default): resolve it first with "
                "loads.resolved(default_gravity)"
            )
        n_sec = len(sections)
        lengths = np.array([float(sec.length_m) for sec in sections])
        stiff = np.empty((n_sec, 3))
        moment = np.zeros((n_sec, 3))
        psum = np.zeros(n_sec)
        for i, ch in enumerate(chambers):
            k = int(ch.section)
            if not 0 <= k < n_sec:
                raise SoftshapeError(f"spec.chambers[{i}].section = {k}: expected 0..{n_sec - 1}")
            beta, psi = float(ch.angle_rad), float(ch.psi_m3)
            moment[k] += psi * pressures[i] * np.array([np.sin(beta), -np.cos(beta), 0.0])
            psum[k] += pressures[i]
        mu = np.empty(n_sec)
        for k, sec in enumerate(sections):
            ix, iy = np.broadcast_to(np.ravel(np.asarray(sec.second_moment_m4, float)), (2,))
            e = float(sec.youngs_modulus_pa)
            e_eff = e + psum[k] if bool(sec.pressure_stiffening) else e
            stiff[k] = [e_eff * ix, e_eff * iy, float(sec.shear_modulus_pa) * (ix + iy)]
            mu[k] = float(sec.linear_density_kg_m)
        if np.any(stiff <= 0):
            raise SoftshapeError(
                f"section stiffnesses K = {stiff.tolist()} [N m^2] must be positive "
                "(a negative pressure below -E?)"
            )
        ustar = moment / stiff
        length = float(lengths.sum())
        sec_bounds = np.concatenate([[0.0], np.cumsum(lengths)])
        sec_bounds[-1] = length

        # Point loads: on the clamp (s = 0) they do not deform the rod; at the tip they add to
        # the tip wrench; loads at equal s are summed.
        tip_f = np.array(loads.tip_force, float)
        tip_m = np.array(loads.tip_moment, float)
        jumps: dict[float, np.ndarray] = {}
        eps = 1e-12 * length
        for i, pl in enumerate(loads.point_loads):
            s = float(pl.s_m)
            if s > length + eps or s < 0:
                raise SoftshapeError(
                    f"loads.point_loads[{i}].s_m = {s} m: outside the rod [0, {length}] m"
                )
            w = np.concatenate([np.asarray(pl.force, float), np.asarray(pl.moment, float)])
            if s >= length - eps:
                tip_f += w[:3]
                tip_m += w[3:]
            elif s > eps:
                # snap onto a section boundary within rounding
                near = np.abs(sec_bounds - s) <= eps
                if np.any(near):
                    s = float(sec_bounds[np.argmax(near)])
                jumps[s] = jumps.get(s, np.zeros(6)) + w
        bounds = np.unique(np.concatenate([sec_bounds, list(jumps)]))
        self.J = bounds.size - 1
        self.bounds = bounds
        mids = 0.5 * (bounds[:-1] + bounds[1:])
        piece_sec = np.clip(np.searchsorted(sec_bounds, mids, side="right") - 1, 0, n_sec - 1)

        # Scales: length L, bending stiffness B, moment B / L, force B / L^2.
        self.L = length
        self.B = float(max(stiff[0, 0], stiff[0, 1]))
        self.m_scale = self.B / length
        self.n_scale = self.B / length**2
        self.h = (bounds[1:] - bounds[:-1]) / length  # (J,)
        self.kinv = self.B / stiff[piece_sec]  # (J, 3) dimensionless K^-1
        self.ustar = ustar[piece_sec] * length  # (J, 3)
        g = np.array(loads.gravity, float)
        self.fdist = -(mu[piece_sec, None] * g[None, :]) * length**3 / self.B  # dn~/ds~
        self.p0 = np.asarray(spec.base_position_m, float) / length
        r0 = np.asarray(spec.base_rotation, float)
        self.r0 = r0
        self.tip = np.concatenate([tip_f / self.n_scale, tip_m / self.m_scale])
        self.jump = np.array([jumps.get(float(b), np.zeros(6)) for b in bounds[1:-1]]).reshape(
            -1, 6
        )
        self.jump[:, :3] /= self.n_scale
        self.jump[:, 3:] /= self.m_scale
        self._build_bc_jac()

    # -- scaling -------------------------------------------------------------------------------
    def scaled(self, lam: float) -> _Model:
        """This problem with intrinsic curvatures and all loads multiplied by ``lam``."""
        new = object.__new__(_Model)
        new.__dict__.update(self.__dict__)
        new.ustar = self.ustar * lam
        new.fdist = self.fdist * lam
        new.tip = self.tip * lam
        new.jump = self.jump * lam
        return new

    def dimensional(self, y: np.ndarray) -> np.ndarray:
        """``(18 J, K)`` dimensionless states -> ``(J, 18, K)`` in SI."""
        z = y.reshape(self.J, _NS, -1).copy()
        z[:, _P] *= self.L
        z[:, _N] *= self.n_scale
        z[:, _M] *= self.m_scale
        return z

    # -- ODE -----------------------------------------------------------------------------------
    def fun(self, _x: np.ndarray, y: np.ndarray) -> np.ndarray:
        z = y.reshape(self.J, _NS, -1)
        R = z[:, _R].reshape(self.J, 3, 3, -1)  # R[j, a, b, node]
        n = z[:, _N]
        m = z[:, _M]
        h = self.h[:, None, None]
        rtm = np.einsum("jabk,jak->jbk", R, m)  # R^T m
        u = self.ustar[:, :, None] + self.kinv[:, :, None] * rtm  # (J, 3, K)
        d3 = R[:, :, 2]  # (J, 3, K)
        dp = h * d3
        # R' = R [u]x
        ux = _skew(u)  # (J, 3, 3, K)
        dR = np.einsum("jack,jcbk->jabk", R, ux) * self.h[:, None, None, None]
        dn = np.broadcast_to((self.h[:, None] * self.fdist)[:, :, None], n.shape)
        dm = -h * np.cross(d3, n, axis=1)
        out = np.concatenate([dp, dR.reshape(self.J, 9, -1), dn, dm], axis=1)
        return out.reshape(self.J * _NS, -1)

    def fun_jac(self, _x: np.ndarray, y: np.ndarray) -> np.ndarray:
        J = self.J
        k = y.shape[1]
        z = y.reshape(J, _NS, -1)
        R = z[:, _R].reshape(J, 3, 3, -1)
        n = z[:, _N]
        m = z[:, _M]
        h = self.h
        rtm = np.einsum("jabk,jak->jbk", R, m)
        u = self.ustar[:, :, None] + self.kinv[:, :, None] * rtm
        ux = _skew(u)
        blk = np.zeros((J, _NS, _NS, k))
        eye3 = np.eye(3)
        # dp/dR: dp_a / dR_{a2} = h
        for a in range(3):
            blk[:, a, 3 + 3 * a + 2] = h[:, None]
        # dR_ab / dR_kl = h (delta_ak ux_lb + (R G_l)_ab kinv_l m_k)
        rg = np.einsum("jack,lcb->jlabk", R, _GEN)  # (R G_l)_ab, (J, l, a, b, K)
        d_rr = np.einsum("ak,jlbn->jabkln", eye3, ux)
        d_rr = d_rr + np.einsum("jlabn,jl,jkn->jabkln", rg, self.kinv, m)
        blk[:, 3:12, 3:12] = (d_rr * h[:, None, None, None, None, None]).reshape(J, 9, 9, k)
        # dR_ab / dm_k = h sum_e (R G_e)_ab kinv_e R_ke
        d_rm = np.einsum("jeabn,je,jken->jabkn", rg, self.kinv, R)
        blk[:, 3:12, 15:18] = (d_rm * h[:, None, None, None, None]).reshape(J, 9, 3, k)
        # dm/dn = -h [d3]x ; dm/dd3 = h [n]x, d3_a = R_{a2}
        d3 = R[:, :, 2]
        blk[:, 15:18, 12:15] = -h[:, None, None, None] * _skew(d3)
        nx = h[:, None, None, None] * _skew(n)
        for a in range(3):
            blk[:, 15:18, 3 + 3 * a + 2] = nx[:, :, a]
        out = np.zeros((J * _NS, J * _NS, k))
        for j in range(J):
            sl = slice(j * _NS, (j + 1) * _NS)
            out[sl, sl] = blk[j]
        return out

    # -- boundary conditions ------------------------------------------------------------------
    def bc(self, ya: np.ndarray, yb: np.ndarray) -> np.ndarray:
        a = ya.reshape(self.J, _NS)
        b = yb.reshape(self.J, _NS)
        res = [a[0, _P] - self.p0, a[0, _R] - self.r0.ravel()]
        for j in range(self.J - 1):
            res.append(b[j, :12] - a[j + 1, :12])
            res.append(b[j, 12:] - a[j + 1, 12:] - self.jump[j])
        res.append(b[-1, 12:] - self.tip)
        return np.concatenate(res)

    def _build_bc_jac(self) -> None:
        n = self.J * _NS
        ja = np.zeros((n, n))
        jb = np.zeros((n, n))
        ja[:12, :12] = np.eye(12)
        row = 12
        for j in range(self.J - 1):
            jb[row : row + _NS, j * _NS : (j + 1) * _NS] = np.eye(_NS)
            ja[row : row + _NS, (j + 1) * _NS : (j + 2) * _NS] = -np.eye(_NS)
            row += _NS
        jb[row : row + 6, (self.J - 1) * _NS + 12 : self.J * _NS] = np.eye(6)
        self._bc_jac = (ja, jb)

    def bc_jac(self, _ya: np.ndarray, _yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._bc_jac

    # -- initial guess ------------------------------------------------------------------------
    def straight_guess(self, tau: np.ndarray) -> np.ndarray:
        """Straight rod along the base tangent with its exact statics (dimensionless)."""
        J, k = self.J, tau.size
        d30 = self.r0[:, 2]
        s = self.bounds[:-1, None] / self.L + self.h[:, None] * tau[None, :]  # (J, K) in L
        y = np.zeros((J, _NS, k))
        y[:, _P] = self.p0[None, :, None] + d30[None, :, None] * s[:, None, :]
        y[:, _R] = self.r0.reshape(9)[None, :, None]
        # n(s) = tip + sum of jumps beyond s + int_s^1 f dt; m(s) likewise with lever arms
        # (p(t) - p(s)) = (t - s) d30 on the straight rod.
        edges = self.bounds / self.L
        for j in range(J):
            sj = s[j]
            nn = np.broadcast_to(self.tip[:3, None], (3, k)).copy()
            mm = np.broadcast_to(self.tip[3:, None], (3, k)).copy()
            mm += np.cross(d30, self.tip[:3])[:, None] * (1.0 - sj)[None, :]
            for i in range(j, J):
                lo = np.maximum(edges[i], sj) if i == j else np.full(k, edges[i])
                hi = edges[i + 1]
                f = -self.fdist[i]  # distributed force per length (dimensionless)
                nn += f[:, None] * (hi - lo)[None, :]
                arm = 0.5 * ((hi - sj) ** 2 - (lo - sj) ** 2)  # int_lo^hi (t - s) dt
                mm += np.cross(d30, f)[:, None] * arm[None, :]
                if i < J - 1:  # jump at edges[i + 1]
                    w = self.jump[i]
                    nn += w[:3, None]
                    mm += w[3:, None] + np.cross(d30, w[:3])[:, None] * (hi - sj)[None, :]
            y[j, _N] = nn
            y[j, _M] = mm
        return y.reshape(J * _NS, k)


def _skew(v: np.ndarray) -> np.ndarray:
    """``(..., 3, K)`` vectors -> ``(..., 3, 3, K)`` cross-product matrices."""
    return np.moveaxis(skew(np.moveaxis(v, -1, -2)), -3, -1)


def solve_statics_bvp(
    spec: Any,
    pressures_pa: object,
    loads: Any,
    *,
    tol: float = 1e-8,
    n_nodes: int = 11,
    max_nodes: int = 20000,
    max_continuation_steps: int = 64,
) -> BvpStaticsResult:
    """Solve the rod statics with :func:`scipy.integrate.solve_bvp` (reference implementation).

    Parameters
    ----------
    spec : RodSpec
        The rod (:class:`softshape.mechanics.rod.RodSpec`: sections, chambers, base pose).
    pressures_pa : array_like, shape (n_chambers,)
        Gauge pressure of every chamber [Pa], in ``spec.chambers`` order (``[]`` for none).
    loads : Loads
        Dead loads, world frame, with the gravity given (not ``None``).
    tol : float, optional
        ``solve_bvp``'s relative collocation tolerance of the dimensionless problem. On the
        elastica and the SoRoSim rods ``1e-8`` gives positions to about ``1e-11 L``, ``1e-5``
        to about ``1e-7 L`` and ``1e-4`` to about ``1e-6 L``.
    n_nodes : int, optional
        Initial mesh nodes per piece (``solve_bvp`` refines the mesh itself).
    max_nodes : int, optional
        Mesh size limit of ``solve_bvp``.
    max_continuation_steps : int, optional
        Most load-continuation steps tried when the direct solve fails.

    Returns
    -------
    BvpStaticsResult
        Nodes, positions, frames, internal force and moment, and the solver report. A failed
        solve returns ``success=False`` with a message (and the last iterate).
    """
    if not isinstance(spec, RodSpec):
        raise SoftshapeError(f"spec = {spec!r}: expected a softshape RodSpec")
    if not isinstance(loads, Loads):
        raise SoftshapeError(f"loads = {loads!r}: expected a softshape Loads")
    pressures = as_array(pressures_pa, "pressures_pa", unit="Pa").reshape(-1)
    tol = as_finite_float(tol, "tol", positive=True)
    if not 1e-13 <= tol < 1.0:
        raise SoftshapeError(f"tol = {tol}: expected a relative tolerance in [1e-13, 1)")
    n_nodes = int(n_nodes)
    if n_nodes < 3:
        raise SoftshapeError(f"n_nodes = {n_nodes}: expected at least 3 nodes per piece")
    model = _Model(spec, pressures, loads)
    tau = np.linspace(0.0, 1.0, n_nodes)

    def run(mod: _Model, x: np.ndarray, y: np.ndarray, t: float, nodes: int) -> Any:
        # A diverging Newton iterate overflows; solve_bvp then reports the failure itself.
        with np.errstate(all="ignore"):
            return solve_bvp(
                mod.fun,
                mod.bc,
                x,
                y,
                fun_jac=mod.fun_jac,
                bc_jac=mod.bc_jac,
                tol=t,
                max_nodes=nodes,
            )

    # A Newton iteration that does not converge makes solve_bvp refine the mesh without end,
    # which is slow; so every attempt first runs at a loose tolerance on a capped mesh, and
    # only a converged loose solution is refined to ``tol`` (on up to ``max_nodes`` nodes).
    loose = max(tol, 1e-3)
    cap = min(max_nodes, _CAP_NODES)
    nit = 0

    def attempt(mod: _Model, x: np.ndarray, y: np.ndarray, final: bool) -> Any:
        nonlocal nit
        sol = run(mod, x, y, loose, cap)
        nit += sol.niter
        if sol.status == 0 and final and loose > tol:
            sol = run(mod, sol.x, sol.y, tol, max_nodes)
            nit += sol.niter
        return sol

    guess = model.straight_guess(tau)
    sol = run(model, tau, guess, tol, cap)  # the direct solve, enough for moderate loads
    nit += sol.niter
    if sol.status != 0 and loose > tol:
        sol = attempt(model, tau, guess, True)
    steps = 1
    if sol.status != 0:
        # Load continuation: lambda = 1/k, 2/k, ..., 1 with k doubling.
        k = 2
        while k <= max_continuation_steps:
            x, y = tau, model.scaled(1.0 / k).straight_guess(tau)
            for i in range(1, k + 1):
                sol = attempt(model.scaled(i / k), x, y, i == k)
                if sol.status != 0:
                    break
                x, y = sol.x, sol.y
            steps = k
            if sol.status == 0:
                break
            k *= 2
    success = sol.status == 0
    msg = sol.message if success else f"solve_bvp failed: {sol.message}"
    if steps > 1:
        msg += f" (load continuation, {steps} steps)"
    y = model.dimensional(sol.y)  # (J, 18, K)
    s = model.bounds[:-1, None] + (model.bounds[1:] - model.bounds[:-1])[:, None] * sol.x
    flat = np.concatenate(list(np.moveaxis(y, 2, 1)), axis=0)  # (J K, 18)
    rms = float(np.max(sol.rms_residuals)) if sol.rms_residuals is not None else np.inf
    bc_res = float(np.max(np.abs(model.bc(sol.y[:, 0], sol.y[:, -1]))))
    return BvpStaticsResult(
        s_m=s.reshape(-1),
        p=flat[:, _P],
        R=flat[:, _R].reshape(-1, 3, 3),
        n=flat[:, _N],
        m=flat[:, _M],
        success=bool(success),
        status=int(sol.status),
        message=msg,
        nit=int(nit),
        max_rms_residual=rms,
        bc_residual=bc_res,
        n_nodes=int(sol.x.size),
        continuation_steps=steps,
        _model=model,
        _sol=sol.sol if success else None,
    )
