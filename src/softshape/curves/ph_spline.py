"""PH splines: consecutive PH quintics, one per robot section, G1 at the joints.

A :class:`PHSpline` of ``n`` sections is parametrised globally by ``t in [0, n]`` (section ``k``
on ``[k, k + 1]`` with its own local parameter ``t - k``) and by arc length ``s in [0, L]``.
Section ``k`` spans ``breaks_m[k] <= s <= breaks_m[k + 1]``; each section has its own
prescribed length. Evaluation methods mirror :class:`PHQuintic`; derivatives are with respect
to the local parameter of the section containing ``t`` (at a joint, ``t = k`` belongs to
section ``k``, i.e. the section that starts there).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._kernel_cache import njit
from .._validation import SoftshapeError, as_array, as_finite_float
from ._ph_eval import _bernstein, _nb_params_uniform, _nb_power5, _np_parameter_at
from .ph_quintic import PHQuintic

__all__ = ["PHSpline"]

_JOIN_RTOL = 1e-9
_X8, _W8 = (lambda x, w: (0.5 * (x + 1.0), 0.5 * w))(*np.polynomial.legendre.leggauss(8))


@njit(cache=True)
def _nb_spline_points(cp, arc, n, out):  # pragma: no cover - compiled
    """n points uniform in arc length over consecutive sections cp (m, 6, 3), arc (m, 6)."""
    m = cp.shape[0]
    L = 0.0
    for k in range(m):
        L += arc[k, 5]
    s = np.empty(n)
    for j in range(n):
        s[j] = L * j / (n - 1.0)
    s[n - 1] = L
    C = np.empty((6, 3))
    j = 0
    b = 0.0
    for k in range(m):
        lk = arc[k, 5]
        j0 = j
        last = k == m - 1
        while j < n and (last or s[j] < b + lk):
            j += 1
        cnt = j - j0
        if cnt > 0:
            loc = np.empty(cnt)
            for i in range(cnt):
                v = s[j0 + i] - b
                loc[i] = min(max(v, 0.0), lk)
            tt = np.empty(cnt)
            _nb_params_uniform(arc[k], loc, tt)
            _nb_power5(cp[k], C)
            for i in range(cnt):
                t = tt[i]
                for d in range(3):
                    out[j0 + i, d] = C[0, d] + t * (
                        C[1, d] + t * (C[2, d] + t * (C[3, d] + t * (C[4, d] + t * C[5, d])))
                    )
        b += lk
    for d in range(3):
        out[0, d] = cp[0, 0, d]
        out[n - 1, d] = cp[m - 1, 5, d]


@njit(cache=True)
def _nb_spline_points_batch(cp, arc, n, out):  # pragma: no cover - compiled
    for b in range(cp.shape[0]):
        _nb_spline_points(cp[b], arc[b], n, out[b])


@dataclass(frozen=True, eq=False, repr=False, slots=True)
class PHSpline:
    """Consecutive PH quintics with G1 joints (a single spline or a batch of splines).

    Build with :meth:`g1_chain` (section end poses and lengths) or :meth:`from_quintics`.

    Attributes
    ----------
    sections : tuple of PHQuintic
        The sections, base first; all have the same batch shape.
    """

    sections: tuple[PHQuintic, ...]
    # the sections in one array for compiled callers, built on first use (_kernel_block)
    _block: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    # ---------------------------------------------------------------- constructors

    @classmethod
    def from_quintics(cls, quintics: object, *, check: bool = True) -> PHSpline:
        """Spline from consecutive quintics.

        Parameters
        ----------
        quintics : sequence of PHQuintic
            At least one; equal batch shapes.
        check : bool
            Require each section to start where the previous ends (relative tolerance 1e-9 of
            the total length) with the same unit tangent (1e-9 rad).
        """
        qs = tuple(quintics)  # type: ignore[arg-type]
        if not qs:
            raise SoftshapeError("quintics: expected at least one PHQuintic")
        for k, q in enumerate(qs):
            if not isinstance(q, PHQuintic):
                raise SoftshapeError(f"quintics[{k}] is {type(q).__name__}: expected PHQuintic")
            if q.shape != qs[0].shape:
                raise SoftshapeError(
                    f"quintics[{k}] has batch shape {q.shape}: expected {qs[0].shape}"
                )
        if check and len(qs) > 1:
            total = sum(np.asarray(q.length) for q in qs)
            for k in range(len(qs) - 1):
                gap = np.linalg.norm(qs[k].end - qs[k + 1].start, axis=-1)
                if np.any(gap > _JOIN_RTOL * np.maximum(total, 1e-300)):
                    raise SoftshapeError(
                        f"quintics[{k + 1}] starts {float(np.max(gap)):.3g} m from the end of "
                        f"quintics[{k}]: sections must be consecutive"
                    )
                ta = qs[k].tangent(1.0)
                tb = qs[k + 1].tangent(0.0)
                ang = np.arctan2(
                    np.linalg.norm(np.cross(ta, tb), axis=-1), np.sum(ta * tb, axis=-1)
                )
                if np.any(ang > 1e-9):
                    raise SoftshapeError(
                        f"joint {k + 1}: tangents differ by {float(np.max(ang)):.3g} rad; the "
                        "spline must be G1"
                    )
        return cls(qs)

    @classmethod
    def g1_chain(
        cls,
        positions: object,
        tangents: object,
        lengths: object,
        *,
        angles: object = "optimal",
        normal: object = None,
        start: object = None,
    ) -> PHSpline:
        """Spline through given section end poses with prescribed section lengths.

        Parameters
        ----------
        positions : array_like, shape (..., n + 1, 3)
            Base point and the end point of each section [m].
        tangents : array_like, shape (..., n + 1, 3)
            Unit tangents at those points (normalised here); section ``k`` runs from pose ``k``
            to pose ``k + 1``.
        lengths : array_like, shape (..., n)
            Arc length of each section [m].
        angles : {"optimal", "planar"} or array_like, shape (..., n, 2)
            Free-angle rule of every section (see :meth:`PHQuintic.g1`): ``"planar"`` for
            planar robots (error if a section's data are not planar), ``"optimal"`` otherwise,
            or the angles ``(psi0, psi2)`` of each section [rad].
        normal : array_like, shape (3,) or (..., n, 3), optional
            Roll reference(s) of the sections' canonical frames (the plane normal of a planar
            robot), see :meth:`PHQuintic.g1`.
        start : {"planar"} or array_like, shape (..., n, 2), optional
            Warm start of the ``"optimal"`` angle search of every section (see
            :meth:`PHQuintic.g1`): the same optimum, cheaper.

        Returns
        -------
        PHSpline
        """
        P = as_array(positions, "positions", min_ndim=2, trailing=(3,), unit="m")
        T = as_array(tangents, "tangents", min_ndim=2, trailing=(3,))
        lens = as_array(lengths, "lengths", min_ndim=1, unit="m")
        n = lens.shape[-1]
        if n < 1:
            raise SoftshapeError("lengths: expected at least one section")
        if P.shape[-2] != n + 1:
            raise SoftshapeError(
                f"positions has shape {P.shape}: expected (..., {n + 1}, 3) for {n} sections"
            )
        if T.shape[-2] != n + 1:
            raise SoftshapeError(
                f"tangents has shape {T.shape}: expected (..., {n + 1}, 3) for {n} sections"
            )
        ang = _per_section(angles, "angles", n)
        st = [None] * n if start is None else _per_section(start, "start", n)
        if normal is None:
            nrm = [None] * n
        else:
            nv = as_array(normal, "normal", trailing=(3,))
            nrm = [nv] * n if nv.ndim == 1 else [nv[..., k, :] for k in range(n)]
        # a single spline's sections are written straight into its kernel block (no copy
        # when a compiled step reads it, see _kernel_block); a batch ignores the views
        blk = np.empty(24 * n) if P.ndim == 2 else None
        secs = []
        for k in range(n):
            out = (
                None
                if blk is None
                else (
                    blk[18 * k : 18 * k + 18].reshape(6, 3),
                    blk[18 * n + 6 * k : 18 * n + 6 * k + 6],
                )
            )
            try:
                secs.append(
                    PHQuintic._g1(
                        P[..., k, :],
                        T[..., k, :],
                        P[..., k + 1, :],
                        T[..., k + 1, :],
                        lens[..., k],
                        ang[k],
                        nrm[k],
                        st[k],
                        out,
                    )
                )
            except SoftshapeError as e:
                raise SoftshapeError(f"section {k}: {e}") from None
        spline = cls(tuple(secs))
        if blk is not None and all(q._arc.base is blk for q in secs):
            object.__setattr__(spline, "_block", blk)
            for k, q in enumerate(secs):
                object.__setattr__(q, "_home", (blk, k))
        return spline

    # ---------------------------------------------------------------- properties

    @property
    def n_sections(self) -> int:
        """Number of sections."""
        return len(self.sections)

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape (``()`` for a single spline)."""
        return self.sections[0].shape

    @property
    def ndim(self) -> int:
        """Number of batch axes."""
        return self.sections[0].ndim

    @property
    def lengths(self) -> np.ndarray:
        """Section arc lengths (..., n) [m] (exact, from the coefficients)."""
        return np.stack([np.asarray(q.length) for q in self.sections], axis=-1)

    @property
    def length(self) -> np.ndarray:
        """Total arc length (...) [m]."""
        return np.sum(self.lengths, axis=-1)[()]

    @property
    def breaks_m(self) -> np.ndarray:
        """Arc lengths of the section ends (..., n + 1) [m], starting at 0."""
        lens = self.lengths
        return np.concatenate([np.zeros((*lens.shape[:-1], 1)), np.cumsum(lens, -1)], -1)

    @property
    def control_points(self) -> np.ndarray:
        """Control points per section (..., n, 6, 3) [m]."""
        return np.stack([q.control_points for q in self.sections], axis=-3)

    @property
    def coefficients(self) -> np.ndarray:
        """Quaternion coefficients per section (..., n, 3, 4)."""
        return np.stack([q.coefficients for q in self.sections], axis=-3)

    @property
    def angles(self) -> np.ndarray:
        """Free angles per section (..., n, 2) [rad]."""
        return np.stack([q.angles for q in self.sections], axis=-2)

    @property
    def start(self) -> np.ndarray:
        """Base point (..., 3) [m]."""
        return self.sections[0].start

    @property
    def end(self) -> np.ndarray:
        """Tip point (..., 3) [m]."""
        return self.sections[-1].end

    def _kernel_block(self) -> np.ndarray | None:
        """A single spline's sections in one C-contiguous float64 array (24 n,): the
        control points (6 n, 3) row after row, then the arc-length coefficients (6 n,).

        Built on the first call and kept with the spline (which is immutable), so that a
        spline given to a compiled step again costs no copy. ``None`` for a batch. Private:
        the array is writable (one compiled variant per kernel) and must not be written.
        """
        blk = self._block
        if blk is None:
            secs = self.sections
            if secs[0].control_points.ndim != 2:
                return None
            blk = _home_block(secs)
            if blk is None:
                blk = np.concatenate(
                    [q.control_points.ravel() for q in secs] + [q._arc for q in secs]
                )
            object.__setattr__(self, "_block", blk)
        return blk

    def take(self, index: object) -> PHSpline:
        """The spline(s) at a batch index (``index`` addresses the batch axes only)."""
        if self.ndim == 0:
            raise TypeError("a single PHSpline has no batch axes")
        return PHSpline(tuple(q[index] for q in self.sections))

    def __repr__(self) -> str:
        if self.ndim == 0:
            return (
                f"PHSpline(n_sections={self.n_sections}, lengths={self.lengths.tolist()}, "
                f"start={self.start.tolist()}, end={self.end.tolist()})"
            )
        return f"PHSpline(n_sections={self.n_sections}, batch shape={self.shape})"

    # ---------------------------------------------------------------- evaluation

    def _split(self, t: object) -> tuple[np.ndarray, np.ndarray, bool]:
        ta = np.asarray(t, dtype=np.float64)
        sc = ta.ndim == 0
        ta = ta.reshape(-1) if sc else ta
        if ta.ndim != 1:
            raise SoftshapeError(f"t has shape {ta.shape}: expected a scalar or (n,)")
        if not np.all(np.isfinite(ta)):
            raise SoftshapeError("t contains non-finite values")
        n = self.n_sections
        if ta.size and (ta.min() < -1e-12 or ta.max() > n + 1e-12):
            raise SoftshapeError(
                f"t in [{ta.min()}, {ta.max()}]: the spline parameter must lie in [0, {n}]"
            )
        ta = np.clip(ta, 0.0, n)
        k = np.minimum(np.floor(ta).astype(np.int64), n - 1)
        return k, ta - k, sc

    def _gather(self, t: object, method: str, trailing: tuple[int, ...], **kw) -> np.ndarray:
        k, u, sc = self._split(t)
        out = np.empty((*self.shape, u.size, *trailing))
        for j, q in enumerate(self.sections):
            m = k == j
            if np.any(m):
                out[..., m, *(slice(None),) * len(trailing)] = getattr(q, method)(u[m], **kw)
        return np.take(out, 0, axis=self.ndim) if sc else out

    def evaluate(self, t: object) -> np.ndarray:
        """Points (..., [n,] 3) [m] at global parameters ``t in [0, n_sections]``."""
        return self._gather(t, "evaluate", (3,))

    __call__ = evaluate

    def hodograph(self, t: object) -> np.ndarray:
        """``dr/du`` w.r.t. the local parameter of each section (..., [n,] 3) [m]."""
        return self._gather(t, "hodograph", (3,))

    def tangent(self, t: object) -> np.ndarray:
        """Unit tangents (..., [n,] 3)."""
        return self._gather(t, "tangent", (3,))

    def curvature(self, t: object) -> np.ndarray:
        """Curvature vectors ``kappa b`` (..., [n,] 3) [1/m]."""
        return self._gather(t, "curvature", (3,))

    def torsion(self, t: object) -> np.ndarray:
        """Torsion (..., [n]) [1/m] (``nan`` at inflections)."""
        return self._gather(t, "torsion", ())

    def speed(self, t: object) -> np.ndarray:
        """Parametric speed w.r.t. the local parameter (..., [n]) [m]."""
        return self._gather(t, "speed", ())

    def arc_length(self, t: object) -> np.ndarray:
        """Arc length from the base (..., [n]) [m]."""
        k, u, sc = self._split(t)
        br = self.breaks_m
        out = np.empty((*self.shape, u.size))
        for j, q in enumerate(self.sections):
            m = k == j
            if np.any(m):
                out[..., m] = br[..., j : j + 1] + q.arc_length(u[m])
        return np.take(out, 0, axis=self.ndim) if sc else out

    def parameter_at(self, s: object) -> np.ndarray:
        """Global parameters (..., [n]) at arc lengths ``s`` [m] from the base."""
        sa = np.asarray(s, dtype=np.float64)
        sc = sa.ndim == 0
        sa = sa.reshape(-1) if sc else sa
        if sa.ndim != 1 or not np.all(np.isfinite(sa)):
            raise SoftshapeError("s: expected finite arc lengths, a scalar or shape (n,)")
        L = np.asarray(self.length)
        if sa.size and (sa.min() < -1e-12 * np.max(L) or sa.max() > np.min(L) * (1 + 1e-12)):
            raise SoftshapeError(
                f"s in [{sa.min()}, {sa.max()}] m: arc lengths must lie in [0, {np.min(L):.12g}] m"
            )
        br = self.breaks_m
        out = np.zeros((*self.shape, sa.size))
        for j, q in enumerate(self.sections):
            lo = br[..., j : j + 1]
            hi = br[..., j + 1 : j + 2]
            m = (sa >= lo) & ((sa < hi) | (j == self.n_sections - 1))
            loc = np.clip(sa - lo, 0.0, hi - lo)
            tj = _np_parameter_at(q._arc, loc)
            out = np.where(m, j + tj, out)
        return np.take(out, 0, axis=self.ndim) if sc else out

    def position_at(self, s: object) -> np.ndarray:
        """Points (..., [n,] 3) [m] at arc lengths ``s`` from the base."""
        t = np.asarray(self.parameter_at(s))
        sc = t.ndim == self.ndim
        tt = t[..., None] if sc else t
        k = np.minimum(np.floor(tt).astype(np.int64), self.n_sections - 1)
        u = tt - k
        B = _bernstein(5, u.reshape(-1)).reshape((*u.shape, 6))
        out = np.zeros((*tt.shape, 3))
        for j, q in enumerate(self.sections):
            v = np.einsum("...nk,...kd->...nd", B, q.control_points)
            out = np.where((k == j)[..., None], v, out)
        return out[..., 0, :] if sc else out

    @property
    def size(self) -> int:
        """Number of splines in the batch."""
        return int(np.prod(self.shape, dtype=np.int64))

    def points(self, n: int) -> np.ndarray:
        """``n`` points uniformly spaced in arc length over the whole spline (..., n, 3) [m]."""
        n = int(n)
        if n < 2:
            raise SoftshapeError(f"n = {n}: expected at least 2 points")
        cp = np.ascontiguousarray(self.control_points.reshape((-1, self.n_sections, 6, 3)))
        arc = np.ascontiguousarray(
            np.stack([q._arc for q in self.sections], axis=-2).reshape((-1, self.n_sections, 6))
        )
        if self.ndim == 0:
            out = np.empty((n, 3))
            _nb_spline_points(cp[0], arc[0], n, out)
            return out
        out = np.empty((cp.shape[0], n, 3))
        _nb_spline_points_batch(cp, arc, n, out)
        return out.reshape((*self.shape, n, 3))

    def bending_energy(self) -> np.ndarray:
        """``int kappa^2 ds`` over the whole spline (...) [1/m]."""
        return np.sum(np.stack([np.asarray(q.bending_energy()) for q in self.sections], -1), -1)[()]

    def section_bending_energies(self) -> np.ndarray:
        """``int kappa^2 ds`` per section (..., n) [1/m]."""
        return np.stack([np.asarray(q.bending_energy()) for q in self.sections], -1)

    def mean_curvature(self, s0: object = 0.0, s1: object = None) -> np.ndarray:
        """Mean curvature vector ``1/(s1 - s0) int kappa b ds`` over ``[s0, s1]`` (..., 3) [1/m].

        The interval may span joints; default: the whole spline.
        """
        L = float(np.min(self.length))
        a = as_finite_float(s0, "s0", unit="m")
        b = L if s1 is None else as_finite_float(s1, "s1", unit="m")
        if not (0.0 <= a < b <= L * (1 + 1e-12)):
            raise SoftshapeError(
                f"s0 = {a} m, s1 = {b} m: expected 0 <= s0 < s1 <= length = {L:.12g} m"
            )
        if self.ndim and s1 is None and not np.allclose(self.length, L, rtol=1e-12, atol=0):
            raise SoftshapeError("s1: give it explicitly for a batch of splines of unequal lengths")
        br = self.breaks_m
        total = np.zeros((*self.shape, 3))
        for j, q in enumerate(self.sections):
            lo = br[..., j]
            hi = br[..., j + 1]
            if self.ndim == 0:
                x0 = max(a - float(lo), 0.0)
                x1 = min(b - float(lo), float(hi - lo))
                if x1 > x0:
                    total = total + q._integral_darboux(x0, x1, mean=False)
            else:
                for idx in np.ndindex(self.shape):
                    x0 = max(a - float(lo[idx]), 0.0)
                    x1 = min(b - float(lo[idx]), float(hi[idx] - lo[idx]))
                    if x1 > x0:
                        total[idx] += q[idx]._integral_darboux(x0, x1, mean=False)
        return total / (b - a)

    def section_mean_curvatures(
        self, *, frame: str = "world", normal0: object = None
    ) -> np.ndarray:
        """Mean curvature of each section (corrected Eq. 40), (..., n, 3) [1/m].

        Parameters
        ----------
        frame : {"world", "start", "material"}
            ``"world"``: ``kappa_eq,k = (1/l_k) int_section kappa b ds`` in world coordinates.
            ``"start"``: the same vector in the rotation-minimising frame at the section start,
            components ``(tangent, d1, d2)`` (see :meth:`section_frames`).
            ``"material"``: ``(1/l_k) int F(s)^T kappa b ds`` with ``F`` the rotation-minimising
            (zero-twist) frame along the section: the mean bending strain of an untwisted rod
            in its own material frame; the tangential component is zero. For planar curves all
            three agree up to the frame rotation.
        normal0 : array_like, shape (3,) or (..., 3), optional
            First normal ``d1`` at the base for ``"start"`` and ``"material"``.
        """
        W = np.stack([q.mean_curvature() for q in self.sections], axis=-2)
        if frame == "world":
            return W
        F = self.section_frames(normal0=normal0)[..., :-1, :, :]
        start = np.einsum("...kji,...kj->...ki", F, W)
        if frame == "start":
            return start
        if frame != "material":
            raise SoftshapeError(f"frame = {frame!r}: expected 'world', 'start' or 'material'")
        out = []
        npan = 16
        edges = np.linspace(0.0, 1.0, npan + 1)
        nodes = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * _X8).reshape(-1)
        weights = np.tile(_W8 / npan, npan)
        for k, q in enumerate(self.sections):
            Fk = q.frames(nodes, normal0=F[..., k, :, 1])  # (..., m, 3, 3)
            r1 = q.hodograph(nodes)
            r2 = q.second_derivative(nodes)
            w = np.cross(r1, r2) / np.sum(r1 * r1, axis=-1, keepdims=True)
            loc = np.einsum("...mji,...mj->...mi", Fk, w)
            mean = np.einsum("...mi,m->...i", loc, weights) / np.asarray(q.length)[..., None]
            # through a near-cusp the moving frame follows the tangent's loop: such a section
            # takes its start-frame value (exact for planar curves)
            cusp = q._near_cusp()
            out.append(np.where(cusp[..., None], start[..., k, :], mean))
        return np.stack(out, axis=-2)

    def section_frames(self, *, normal0: object = None) -> np.ndarray:
        """Rotation-minimising frames at the section ends (..., n + 1, 3, 3).

        Columns ``(tangent, d1, d2)``; the frame is carried continuously across the joints
        (the frame of an untwisted rod). ``normal0`` is ``d1`` at the base (default: the
        coordinate axis least aligned with the base tangent, orthogonalised).
        """
        frames = []
        n0 = normal0
        for q in self.sections:
            F = q.frames(np.array([0.0, 1.0]), normal0=n0)
            frames.append(F[..., 0, :, :])
            n0 = F[..., 1, :, 1]
        frames.append(F[..., 1, :, :])
        return np.stack(frames, axis=-3)

    def frames(self, t: object, *, normal0: object = None) -> np.ndarray:
        """Rotation-minimising frames (..., [n,] 3, 3) along the spline (columns
        ``(tangent, d1, d2)``), continuous across the joints."""
        k, u, sc = self._split(t)
        starts = self.section_frames(normal0=normal0)
        out = np.empty((*self.shape, u.size, 3, 3))
        for j, q in enumerate(self.sections):
            m = k == j
            if np.any(m):
                out[..., m, :, :] = q.frames(u[m], normal0=starts[..., j, :, 1])
        return np.take(out, 0, axis=self.ndim) if sc else out


def _home_block(secs: tuple[PHQuintic, ...]) -> np.ndarray | None:
    """The kernel block the sections were written into, in this order and all of it
    (``PHSpline.g1_chain``), else ``None``."""
    home = secs[0]._home
    if home is None:
        return None
    blk = home[0]
    if blk.shape[0] != 24 * len(secs):
        return None
    for k, q in enumerate(secs):
        h = q._home
        if h is None or h[0] is not blk or h[1] != k:
            return None
    return blk


def _per_section(value: object, name: str, n: int) -> list:
    """``value`` for each of ``n`` sections: a rule name for all of them, else angle pairs
    ``(..., n, 2)`` [rad] split by section."""
    if isinstance(value, str):
        return [value] * n
    a = as_array(value, name, min_ndim=2, trailing=(2,), unit="rad")
    if a.shape[-2] != n:
        raise SoftshapeError(f"{name} has shape {a.shape}: expected (..., {n}, 2) for {n} sections")
    return [a[..., k, :] for k in range(n)]
