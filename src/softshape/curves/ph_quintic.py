"""Spatial PH quintics: G1 Hermite data of prescribed arc length, C1 Hermite data.

:class:`PHQuintic` is an immutable (possibly batched) PH quintic ``r(t), t in [0, 1]``, given by
its quaternion coefficients ``A0, A1, A2`` (hodograph ``r' = A i A*``) and its Bezier control
points. Constructors:

- :meth:`PHQuintic.g1` -- end points, end tangents and an arc length (the shape model of
  Mbakop et al. 2021, Section III.A; Farouki 2019), with the free angles chosen as the global
  bending-energy minimum, the best planar candidate, or given;
- :meth:`PHQuintic.c1` -- end points and end derivative vectors (Farouki, Giannelli, Manni,
  Sestini 2008), phases by the "BV" rule or given;
- :meth:`PHQuintic.from_coefficients` -- any quaternion coefficients.

Inputs with leading batch axes (``(..., 3)`` points, ``(...)`` lengths) give a batch object whose
methods return arrays with the batch axes leading. Units: positions and lengths in metres (or
any consistent length unit), curvature in 1/m, energies ``int kappa^2 ds`` in 1/m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float, kernel_input
from ._ph_build import (
    _MODES,
    _ZERO3,
    CurveWarning,
    _g1_error,
    _warn_flags,
    c1_batch,
    from_coefficients,
    g1_batch,
)
from ._ph_eval import (
    _bernstein,
    _bezier,
    _nb_energy_batch,
    _nb_points,
    _nb_points_batch,
    _np_parameter_at,
    _np_turning,
    _speed_stretches,
)
from ._ph_kernels import _F_LOOP, _F_SLOW, _I_FLAGS, _nb_g1
from ._ph_kernels import LOOP_MIN_ARC as LOOP_MIN_ARC
from ._ph_kernels import LOOP_RATIO as LOOP_RATIO
from ._ph_kernels import PLANAR_TOL as PLANAR_TOL
from ._ph_kernels import SPEED_WARN as SPEED_WARN
from ._ph_kernels import STRAIGHT_ATOL as STRAIGHT_ATOL
from ._ph_kernels import STRAIGHT_RTOL as STRAIGHT_RTOL
from .quaternion import hodograph_from_coefficients, polynomial_from_coefficients, rotate

__all__ = ["CurveWarning", "PHQuintic"]

_X8, _W8 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(8))
_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------------------------
# the class
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, repr=False, slots=True)
class PHQuintic:
    """A spatial PH quintic (or a batch of them), immutable.

    Do not call the constructor directly; use :meth:`g1`, :meth:`c1` or
    :meth:`from_coefficients`.

    Attributes
    ----------
    coefficients : ndarray, shape (..., 3, 4)
        Quaternion coefficients ``A0, A1, A2`` (scalar first) of
        ``A(t) = A0 (1-t)^2 + 2 A1 (1-t) t + A2 t^2``; ``r'(t) = A(t) i A*(t)`` in the world frame.
    control_points : ndarray, shape (..., 6, 3)
        Bezier control points ``p0 .. p5`` [m].
    angles : ndarray, shape (..., 2)
        Free angles ``(psi0, psi2)`` [rad] of a G1 curve in its canonical frame (``nan`` for the
        straight segment), or the phases ``(phi0, phi2)`` of a C1 curve.
    kind : str
        ``"g1"``, ``"c1"`` or ``"coefficients"``.
    """

    coefficients: np.ndarray
    control_points: np.ndarray
    angles: np.ndarray
    kind: str
    _arc: np.ndarray
    # (block, k) when this single curve was written as section k into a spline's kernel block
    # (``PHSpline.g1_chain``): a spline of the same sections in order reuses the block
    _home: tuple | None = field(default=None, init=False, compare=False)

    def __post_init__(self) -> None:
        for a in (self.coefficients, self.control_points, self.angles, self._arc):
            a.flags.writeable = False

    # ---------------------------------------------------------------- constructors

    @classmethod
    def g1(
        cls,
        p0: object,
        t0: object,
        p1: object,
        t1: object,
        length: object,
        *,
        angles: object = "optimal",
        normal: object = None,
        start: object = None,
    ) -> PHQuintic:
        """PH quintic with G1 Hermite data and prescribed arc length.

        Parameters
        ----------
        p0, p1 : array_like, shape (..., 3)
            End points [m].
        t0, t1 : array_like, shape (..., 3)
            End tangent directions (normalised here).
        length : float or array_like, shape (...)
            Arc length [m], at least ``|p1 - p0|``. Equal to the chord (relative tolerance
            1e-12) only the straight segment is feasible (then ``t0 = t1 = (p1 - p0)/|p1 - p0|``
            is required and the curve has uniform speed).
        angles : {"optimal", "planar"} or array_like, shape (2,) or (..., 2)
            ``"optimal"``: the global minimum of the bending energy ``int kappa^2 ds`` over the
            free angles; ``"planar"``: the lowest-energy of the four planar members (error if the
            data are not planar); or the free angles ``(psi0, psi2)`` [rad] themselves.
        normal : array_like, shape (..., 3), optional
            Roll reference of the canonical frame: ``e3`` is the unit component of ``normal``
            orthogonal to the chord (for planar data, pass their plane normal to fix the plane
            even for straight data). Default: ``e3 = unit(e1 x t0)`` (``t1`` if ``t0`` is along
            the chord, else a fixed coordinate axis). Matters only for given angles, and for
            ``"planar"`` when the data define no plane.
        start : {"planar"} or array_like, shape (2,) or (..., 2), optional
            With ``angles="optimal"``: a warm start of the search, ``"planar"`` (the best planar
            member) or angles [rad] (e.g. of a neighbouring curve; the better of them and the
            planar member is used). Newton's method from there is kept when a coarse grid finds
            no lower energy, else the full search runs: the same optimum (to ~1e-6 rad),
            cheaper (``docs/curves.md``).

        Returns
        -------
        PHQuintic
            A single curve, or a batch with the broadcast batch shape of the inputs.

        Raises
        ------
        SoftshapeError
            Non-finite input, zero tangent, coincident end points, ``length < |p1 - p0|``,
            ``length == |p1 - p0|`` with tangents off the chord, non-planar data with
            ``angles="planar"``.

        Warns
        -----
        CurveWarning
            The parametric speed falls below 1e-2 of its mean (length barely above the chord
            with misaligned tangents, or a near cusp), or the curve loops.
        """
        return cls._g1(p0, t0, p1, t1, length, angles, normal, start)

    @classmethod
    def _g1(
        cls,
        p0: object,
        t0: object,
        p1: object,
        t1: object,
        length: object,
        angles: object,
        normal: object,
        start: object = None,
        out: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> PHQuintic:
        """:meth:`g1`, with the control points and arc-length coefficients of a single curve
        written into ``out = (cp (6, 3), arc (6,))`` when given (C-contiguous float64 views
        of one spline's kernel block, see ``PHSpline._kernel_block``); a batch ignores it."""
        # lean single-curve path (the batch path is g1_batch)
        if start is not None:
            mode = -3
        elif isinstance(angles, str):
            mode = _MODES.get(angles, -1)
            psi0 = psi2 = 0.0
        else:
            mode = -2
        p0a = kernel_input(np.asarray(p0, dtype=np.float64))
        t0a = kernel_input(np.asarray(t0, dtype=np.float64))
        p1a = kernel_input(np.asarray(p1, dtype=np.float64))
        t1a = kernel_input(np.asarray(t1, dtype=np.float64))
        single = (
            p0a.shape == (3,)
            and t0a.shape == (3,)
            and p1a.shape == (3,)
            and t1a.shape == (3,)
            and np.ndim(length) == 0
            and (normal is None or np.shape(normal) == (3,))
        )
        if single and mode == -2:
            a = np.asarray(angles, dtype=np.float64)
            if a.shape == (2,):
                mode = 0
                psi0 = float(a[0])
                psi2 = float(a[1])
        if single and mode >= 0:
            try:
                L = float(length)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise SoftshapeError(f"length = {length!r}: expected a number [m]") from None
            nref = _ZERO3 if normal is None else kernel_input(np.asarray(normal, dtype=np.float64))
            A = np.empty((3, 4))
            cp, arc = (np.empty((6, 3)), np.empty(6)) if out is None else out
            info = np.empty(8)
            st = _nb_g1(p0a, t0a, p1a, t1a, L, mode, psi0, psi2, nref, A, cp, arc, info, True)
            if st:
                args = {
                    "p0": p0a,
                    "t0": t0a,
                    "p1": p1a,
                    "t1": t1a,
                    "length": L,
                    "angles": None if mode else np.array([psi0, psi2]),
                    "normal": None if normal is None else nref,
                }
                raise _g1_error(st, info, args, None)
            fl = int(info[_I_FLAGS])
            if fl & (_F_SLOW | _F_LOOP):
                _warn_flags(np.array(fl), info, stacklevel=4)
            return cls(A, cp, info[:2].copy(), "g1", arc)
        A, cp, ang, arc = g1_batch(p0, t0, p1, t1, length, angles, normal, start)
        return cls(A, cp, ang, "g1", arc)

    @classmethod
    def c1(
        cls,
        p0: object,
        d0: object,
        p1: object,
        d1: object,
        *,
        phases: object = "bv",
    ) -> PHQuintic:
        """C1 Hermite PH quintic (Farouki, Giannelli, Manni, Sestini 2008).

        ``A0 = sqrt|d0| n0 exp(i phi0)``, ``A2 = sqrt|d1| n1 exp(i phi2)`` with
        ``n = (0, dhat + e_x)/|dhat + e_x|`` (``k`` where ``dhat = -e_x``), and
        ``A1 = -3/4 (A0 + A2) + 1/4 sqrt|d| n_d`` with
        ``d = 120 (p1 - p0) - 15 (d0 + d1) + 5 (A0 i A2* + A2 i A0*)``.

        Parameters
        ----------
        p0, p1 : array_like, shape (..., 3)
            End points [m].
        d0, d1 : array_like, shape (..., 3)
            End derivative vectors ``r'(0), r'(1)`` [m] (not unit tangents).
        phases : "bv" or array_like, shape (2,) or (..., 2)
            ``"bv"``: the phases minimising ``|A1 - (A0 + A2)/2|^2`` (the choice of the published
            table); or ``(phi0, phi2)`` [rad].

        Returns
        -------
        PHQuintic
            ``angles`` holds the phases. The arc length depends on ``phi2 - phi0`` only.
        """
        A, cp, ang, arc = c1_batch(p0, d0, p1, d1, phases)
        return cls(A, cp, ang, "c1", arc)

    @classmethod
    def from_coefficients(
        cls, p0: object, coefficients: object, *, angles: object = None
    ) -> PHQuintic:
        """PH quintic from its start point and quaternion coefficients.

        Parameters
        ----------
        p0 : array_like, shape (..., 3)
            Start point [m].
        coefficients : array_like, shape (..., 3, 4)
            ``A0, A1, A2``, scalar first [sqrt(m)].
        angles : array_like, shape (..., 2), optional
            Stored as :attr:`angles` (default ``nan``).
        """
        A, cp, ang, arc = from_coefficients(p0, coefficients, angles)
        return cls(A, cp, ang, "coefficients", arc)

    # ---------------------------------------------------------------- basic properties

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape (``()`` for a single curve)."""
        return self._arc.shape[:-1]

    @property
    def ndim(self) -> int:
        """Number of batch axes."""
        return self._arc.ndim - 1

    @property
    def size(self) -> int:
        """Number of curves."""
        return int(np.prod(self.shape, dtype=np.int64))

    def __len__(self) -> int:
        if self.ndim == 0:
            raise TypeError("a single PHQuintic has no len(); it is not a batch")
        return self.shape[0]

    def __getitem__(self, index: object) -> PHQuintic:
        if self.ndim == 0:
            raise TypeError("a single PHQuintic is not subscriptable")
        idx = index if isinstance(index, tuple) else (index,)
        if any(i is Ellipsis for i in idx) or len(idx) > self.ndim:
            raise IndexError(f"index {index!r} does not address the batch axes {self.shape}")
        return PHQuintic(
            self.coefficients[idx],
            self.control_points[idx],
            self.angles[idx],
            self.kind,
            self._arc[idx],
        )

    def __iter__(self):
        for k in range(len(self)):
            yield self[k]

    def __repr__(self) -> str:
        if self.ndim == 0:
            return (
                f"PHQuintic(kind={self.kind!r}, length={float(self.length):.6g}, "
                f"start={self.control_points[0].tolist()}, end={self.control_points[5].tolist()})"
            )
        return f"PHQuintic(kind={self.kind!r}, batch shape={self.shape})"

    @property
    def length(self) -> np.ndarray:
        """Exact arc length [m] from the coefficients, shape (...) (a 0-d value if single)."""
        return self._arc[..., 5][()]

    @property
    def arc_coefficients(self) -> np.ndarray:
        """Bernstein coefficients (..., 6) of the arc-length function ``s(t)`` [m]."""
        return self._arc

    @property
    def start(self) -> np.ndarray:
        """Start point (..., 3) [m]."""
        return self.control_points[..., 0, :]

    @property
    def end(self) -> np.ndarray:
        """End point (..., 3) [m]."""
        return self.control_points[..., 5, :]

    # ---------------------------------------------------------------- evaluation

    @staticmethod
    def _samples(v: object, name: str) -> tuple[np.ndarray, bool]:
        """Finite samples as (n,) and whether the input was a scalar."""
        a = np.asarray(v, dtype=np.float64)
        scalar = a.ndim == 0
        a = a.reshape(-1) if scalar else a
        if a.ndim != 1:
            raise SoftshapeError(f"{name} has shape {a.shape}: expected a scalar or (n,)")
        if not np.all(np.isfinite(a)):
            raise SoftshapeError(f"{name} = {a.tolist()[:6]}: contains non-finite values")
        return a, scalar

    @staticmethod
    def _t(t: object, name: str = "t") -> tuple[np.ndarray, bool]:
        ta, scalar = PHQuintic._samples(t, name)
        if ta.size and (ta.min() < -1e-12 or ta.max() > 1 + 1e-12):
            raise SoftshapeError(
                f"{name} in [{ta.min()}, {ta.max()}]: the curve parameter must lie in [0, 1]"
            )
        return np.clip(ta, 0.0, 1.0), scalar

    @staticmethod
    def _out(a: np.ndarray, scalar: bool, trailing: int) -> np.ndarray:
        """Drop the parameter axis (at -1 - trailing) for scalar input."""
        if not scalar:
            return a
        return np.take(a, 0, axis=a.ndim - 1 - trailing)

    def evaluate(self, t: object) -> np.ndarray:
        """Points ``r(t)`` [m].

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Parameters in ``[0, 1]`` (the same for every curve of a batch).

        Returns
        -------
        ndarray, shape (..., 3) for scalar ``t``, else (..., n, 3)
        """
        ta, sc = self._t(t)
        return self._out(_bezier(self.control_points, ta), sc, 1)

    __call__ = evaluate

    def hodograph(self, t: object) -> np.ndarray:
        """First derivative ``r'(t) = A(t) i A*(t)`` [m], shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        return self._out(hodograph_from_coefficients(self.coefficients, ta), sc, 1)

    def second_derivative(self, t: object) -> np.ndarray:
        """``r''(t)`` [m], shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        d2 = 20.0 * np.diff(self.control_points, n=2, axis=-2)
        return self._out(_bezier(d2, ta), sc, 1)

    def third_derivative(self, t: object) -> np.ndarray:
        """``r'''(t)`` [m], shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        d3 = 60.0 * np.diff(self.control_points, n=3, axis=-2)
        return self._out(_bezier(d3, ta), sc, 1)

    def speed(self, t: object) -> np.ndarray:
        """Parametric speed ``sigma(t) = |r'(t)| = |A(t)|^2`` [m], shape (..., [n])."""
        ta, sc = self._t(t)
        A = polynomial_from_coefficients(self.coefficients, ta)
        return self._out(np.einsum("...q,...q->...", A, A), sc, 0)

    def arc_length(self, t: object) -> np.ndarray:
        """Arc length ``s(t)`` [m] from ``r(0)``, shape (..., [n])."""
        ta, sc = self._t(t)
        return self._out(np.einsum("nk,...k->...n", _bernstein(5, ta), self._arc), sc, 0)

    def tangent(self, t: object) -> np.ndarray:
        """Unit tangent ``r'/|r'|``, shape (..., [n,] 3)."""
        ta, sc = self._t(t)
        A = polynomial_from_coefficients(self.coefficients, ta)
        h = rotate(A, _EX)
        return self._out(h / np.einsum("...q,...q->...", A, A)[..., None], sc, 1)

    def curvature(self, t: object) -> np.ndarray:
        """Curvature vector ``kappa b = (r' x r'') / |r'|^3`` [1/m], shape (..., [n,] 3).

        This is ``t x dt/ds``, the bending part of the Darboux vector (the bending strain of a
        Kirchhoff rod); its norm is the curvature ``kappa`` and ``kappa n = kappa b x t``.
        """
        ta, sc = self._t(t)
        r1 = hodograph_from_coefficients(self.coefficients, ta)
        r2 = _bezier(20.0 * np.diff(self.control_points, n=2, axis=-2), ta)
        s = np.linalg.norm(r1, axis=-1)
        return self._out(np.cross(r1, r2) / (s**3)[..., None], sc, 1)

    def torsion(self, t: object) -> np.ndarray:
        """Torsion ``(r' x r'') . r''' / |r' x r''|^2`` [1/m], shape (..., [n]).

        ``nan`` where ``r' x r''`` vanishes to rounding (inflections, straight pieces).
        """
        ta, sc = self._t(t)
        r1 = hodograph_from_coefficients(self.coefficients, ta)
        r2 = _bezier(20.0 * np.diff(self.control_points, n=2, axis=-2), ta)
        r3 = _bezier(60.0 * np.diff(self.control_points, n=3, axis=-2), ta)
        c = np.cross(r1, r2)
        cc = np.einsum("...d,...d->...", c, c)
        ref = np.linalg.norm(r1, axis=-1) * np.linalg.norm(r2, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.einsum("...d,...d->...", c, r3) / cc
        tau = np.where(np.sqrt(cc) > 1e-10 * ref, tau, np.nan)
        return self._out(tau, sc, 0)

    def frames(self, t: object, *, normal0: object = None) -> np.ndarray:
        """Rotation-minimising frames (exact: the Euler-Rodrigues frame of the PH curve rotated
        about the tangent by the integrated twist).

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Parameters in ``[0, 1]``.
        normal0 : array_like, shape (3,) or (..., 3), optional
            First normal at ``t = 0`` (its component orthogonal to the start tangent is used).
            Default: the coordinate axis least aligned with the start tangent, orthogonalised.

        Returns
        -------
        ndarray, shape (..., [n,] 3, 3)
            Rotation matrices whose columns are ``(tangent, d1, d2)``: ``d1, d2`` are the
            rotation-minimising normals (``d1' . d2 = 0``), ``d2 = tangent x d1``.
        """
        ta, sc = self._t(t)
        A = self.coefficients
        batch = self.shape
        t0 = self.tangent(0.0)
        if normal0 is None:
            ax = np.argmin(np.abs(t0), axis=-1)
            n0 = np.eye(3)[ax]
        else:
            n0 = np.broadcast_to(as_array(normal0, "normal0", trailing=(3,)), (*batch, 3))
        n0 = n0 - np.sum(n0 * t0, axis=-1, keepdims=True) * t0
        nn = np.linalg.norm(n0, axis=-1, keepdims=True)
        if np.any(nn <= 1e-12):
            raise SoftshapeError("normal0 is parallel to the start tangent")
        n0 = n0 / nn
        A0 = A[..., 0, :]
        s0 = np.sum(A0 * A0, axis=-1, keepdims=True)
        e2 = rotate(A0, _EY) / s0
        e3 = rotate(A0, _EZ) / s0
        theta0 = np.arctan2(np.sum(n0 * e3, -1), np.sum(n0 * e2, -1))
        theta = theta0[..., None] + self._twist(ta)
        At = polynomial_from_coefficients(A, ta)  # (..., n, 4)
        st = np.einsum("...q,...q->...", At, At)[..., None]
        E1 = rotate(At, _EX) / st
        E2 = rotate(At, _EY) / st
        E3 = rotate(At, _EZ) / st
        c = np.cos(theta)[..., None]
        s = np.sin(theta)[..., None]
        d1 = c * E2 + s * E3
        d2 = -s * E2 + c * E3
        F = np.stack([E1, d1, d2], axis=-1)
        return self._out(F, sc, 2)

    def _twist(self, ta: np.ndarray) -> np.ndarray:
        """theta(t) = -int_0^t 2 (u v' - u' v - p q' + p' q) / sigma, shape (..., n)."""
        A = self.coefficients
        npan = 32
        edges = np.linspace(0.0, 1.0, npan + 1)

        def g(tt: np.ndarray) -> np.ndarray:
            # tt (..., m) broadcast against batch
            Aq = polynomial_from_coefficients(A, tt.reshape(-1))  # (..., m, 4)
            d = (
                2.0 * (A[..., 1, :] - A[..., 0, :])[..., None, :] * (1.0 - tt.reshape(-1))[:, None]
                + 2.0 * (A[..., 2, :] - A[..., 1, :])[..., None, :] * tt.reshape(-1)[:, None]
            )
            u, v, p, q = np.moveaxis(Aq, -1, 0)
            du, dv, dp, dq = np.moveaxis(d, -1, 0)
            num = u * dv - du * v - p * dq + dp * q
            return -2.0 * num / (u * u + v * v + p * p + q * q)

        # cumulative integral at panel edges
        nodes = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * _X8).reshape(-1)
        vals = g(nodes).reshape((*self.shape, npan, 8))
        panel = vals @ _W8 / npan
        cum = np.concatenate([np.zeros((*self.shape, 1)), np.cumsum(panel, axis=-1)], axis=-1)
        k = np.minimum((ta * npan).astype(np.int64), npan - 1)
        a = edges[k]
        h = ta - a
        sub = (a[:, None] + h[:, None] * _X8).reshape(-1)
        sv = g(sub).reshape((*self.shape, ta.size, 8))
        part = (sv @ _W8) * h
        return cum[..., k] + part

    def parameter_at(self, s: object) -> np.ndarray:
        """Parameters ``t`` with ``s(t) = s`` (safeguarded Newton on the quintic ``s(t)``).

        Parameters
        ----------
        s : float or array_like, shape (n,)
            Arc lengths [m] in ``[0, length]`` (for a batch: the same values for every curve,
            each within every curve's length).

        Returns
        -------
        ndarray, shape (..., [n])
        """
        sa, sc = self._samples(s, "s")
        L = self._arc[..., 5]
        if sa.size and (sa.min() < -1e-12 * np.max(L) or np.any(sa.max() > L * (1 + 1e-12))):
            raise SoftshapeError(
                f"s in [{sa.min()}, {sa.max()}] m: arc lengths must lie in [0, length] with "
                f"length = {np.min(L):.12g} m"
            )
        out = _np_parameter_at(self._arc, sa)
        return self._out(out, sc, 0)

    def position_at(self, s: object) -> np.ndarray:
        """Points at arc lengths ``s`` [m] from the start, shape (..., [n,] 3)."""
        t = np.asarray(self.parameter_at(s))
        B = _bernstein(5, t.reshape(-1)).reshape((*t.shape, 6))
        if t.ndim == self.ndim:  # scalar s
            return np.einsum("...k,...kd->...d", B, self.control_points)
        return np.einsum("...nk,...kd->...nd", B, self.control_points)

    def points(self, n: int) -> np.ndarray:
        """``n`` points uniformly spaced in arc length, from start to end, (..., n, 3) [m]."""
        n = int(n)
        if n < 2:
            raise SoftshapeError(f"n = {n}: expected at least 2 points")
        if self.ndim == 0:
            out = np.empty((n, 3))
            _nb_points(self.control_points, self._arc, n, out)
            return out
        cp = np.ascontiguousarray(self.control_points.reshape(-1, 6, 3))
        arc = np.ascontiguousarray(self._arc.reshape(-1, 6))
        out = np.empty((cp.shape[0], n, 3))
        _nb_points_batch(cp, arc, n, out)
        return out.reshape((*self.shape, n, 3))

    def bending_energy(self) -> np.ndarray:
        """``int kappa^2 ds`` [1/m] (multiply by ``EI / 2`` for the elastic energy), (...)."""
        A = kernel_input(self.coefficients.reshape(-1, 3, 4))
        out = np.empty(A.shape[0])
        _nb_energy_batch(A, out)
        return out.reshape(self.shape)[()]

    def mean_curvature(self, s0: object = 0.0, s1: object = None) -> np.ndarray:
        """Mean curvature vector over an arc-length interval (corrected Eq. 40).

        ``kappa_eq = 1/(s1 - s0) int_{s0}^{s1} kappa b ds
        = 1/(s1 - s0) int_{t(s0)}^{t(s1)} (r' x r'') / |r'|^2 dt`` in the world frame [1/m].
        For a planar curve it is the turning angle over ``s1 - s0`` times the plane normal.
        Where the parametric speed falls below ``SPEED_WARN`` (1e-2) of its mean (a near-cusp,
        e.g. a length barely above the chord; a :class:`CurveWarning` says so at construction)
        the tangent may turn a full circle within a vanishing arc length: each such stretch
        contributes the smallest rotation between the tangents at its ends instead.

        Parameters
        ----------
        s0, s1 : float
            Arc lengths [m], ``0 <= s0 < s1 <= length`` (default: the whole curve).

        Returns
        -------
        ndarray, shape (..., 3)
        """
        L = self._arc[..., 5]
        Lmin = float(np.min(L))
        a = as_finite_float(s0, "s0", unit="m")
        b = None if s1 is None else as_finite_float(s1, "s1", unit="m")
        if b is None and not 0.0 <= a < Lmin:
            raise SoftshapeError(f"s0 = {a} m: expected 0 <= s0 < length = {Lmin:.12g} m")
        if b is not None and not (0.0 <= a < b <= Lmin * (1 + 1e-12)):
            raise SoftshapeError(
                f"s0 = {a} m, s1 = {b} m: expected 0 <= s0 < s1 <= length = {Lmin:.12g} m"
            )
        return self._integral_darboux(a, b, mean=True)

    def _near_cusp(self) -> np.ndarray:
        """Whether the parametric speed falls below ``SPEED_WARN`` of its mean, bool (...)."""
        arcf = self._arc.reshape(-1, 6)
        out = np.array(
            [any(sl for _, _, sl in _speed_stretches(a, 0.0, 1.0, SPEED_WARN * a[5])) for a in arcf]
        )
        return out.reshape(self.shape)

    def _integral_darboux(self, a: float, b: float | None, *, mean: bool) -> np.ndarray:
        cpf = self.control_points.reshape(-1, 6, 3)
        arcf = self._arc.reshape(-1, 6)
        out = np.empty((cpf.shape[0], 3))
        for k in range(cpf.shape[0]):
            bk = arcf[k, 5] if b is None else min(b, arcf[k, 5])
            ta = 0.0 if a <= 0 else _np_parameter_at(arcf[k], np.array([a]))[0]
            tb = 1.0 if bk >= arcf[k, 5] else _np_parameter_at(arcf[k], np.array([bk]))[0]
            v = _np_turning(cpf[k], arcf[k], ta, tb, SPEED_WARN * float(arcf[k, 5]))
            out[k] = v / (bk - a) if mean else v
        return out.reshape((*self.shape, 3))
