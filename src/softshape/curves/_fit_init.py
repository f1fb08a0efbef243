"""Stages of :func:`softshape.curves.fit_ph` before the solve: the data's arc lengths, the
plane, the initial guess (section end poses and free angles) and the data layout of the solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._geometry import polyline_arc_lengths, resample_at
from .._validation import SoftshapeError, as_array
from ._angle_kernels import _nb_canonical, _nb_prep
from ._angle_search_kernels import _nb_minimise
from ._fit_kernels import _nb_angle_search
from .ph_spline import PHSpline

_ZMAX = 1.0 - 1e-6  # largest initial chord / length
_SEARCH_LAM = 1.05  # nearly straight sections (length / chord below this) start energy-optimal
_PLANAR_RTOL = 1e-9  # data within this fraction of their extent of a plane count as planar


@dataclass(frozen=True)
class FitSetup:
    """The fixed data of a fit.

    Attributes
    ----------
    pb, tb : ndarray, shape (3,)
        Base position [m] and unit base tangent.
    lens : ndarray, shape (nsec,)
        Section lengths [m].
    planar : bool
        Planar fit (3 parameters a section) or spatial (7).
    nplane : ndarray, shape (3,)
        Unit normal of the plane through the base containing ``tb``.
    E : ndarray, shape (3, 3)
        Rows ``e_a = tb``, ``e_b = nplane x tb``, ``n = nplane``.
    breaks : ndarray, shape (nsec + 1,)
        Arc lengths of the section ends, 0 first [m].
    total : float
        Length of the spline [m].
    """

    pb: np.ndarray
    tb: np.ndarray
    lens: np.ndarray
    planar: bool
    nplane: np.ndarray
    E: np.ndarray
    breaks: np.ndarray = field(init=False, repr=False)
    total: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "breaks", np.concatenate([[0.0], np.cumsum(self.lens)]))
        object.__setattr__(self, "total", float(np.sum(self.lens)))

    @property
    def nsec(self) -> int:
        return self.lens.shape[0]


@dataclass(frozen=True)
class FitPoints:
    """Data points sorted by arc length, so that each section's points are contiguous.

    Attributes
    ----------
    q : ndarray, shape (M, 3)
        The points [m].
    sec : ndarray of int64, shape (M,)
        Section of each point.
    sloc : ndarray, shape (M,)
        Arc length of each point within its section [m].
    tloc : ndarray, shape (M,)
        Local curve parameter of each point (work array, written by the residual kernels).
    starts : ndarray of int64, shape (nsec + 1,)
        Section ``k`` owns rows ``starts[k]:starts[k + 1]``.
    m : int
        Number of arc-length residuals (2 or 3 a point).
    """

    q: np.ndarray
    sec: np.ndarray
    sloc: np.ndarray
    tloc: np.ndarray
    starts: np.ndarray
    m: int

    def subset(self, rows: np.ndarray, nsec: int, planar: bool) -> FitPoints:
        """The points of the given (sorted) rows."""
        sec = self.sec[rows]
        return FitPoints(
            q=np.ascontiguousarray(self.q[rows]),
            sec=sec,
            sloc=np.ascontiguousarray(self.sloc[rows]),
            tloc=np.ascontiguousarray(self.tloc[rows]),
            starts=np.searchsorted(sec, np.arange(nsec + 1)).astype(np.int64),
            m=(2 if planar else 3) * rows.size,
        )


def _chord_arc_lengths(q: np.ndarray, pb: np.ndarray, Ltot: float) -> np.ndarray:
    """Cumulative chord length from the base, scaled to Ltot.

    Chords are taken on a decimated polyline (about 32 segments; every point if there are
    fewer) so that noise on dense data does not inflate them; points between the decimated
    ones get arc lengths interpolated in their index.
    """
    N = q.shape[0]
    stride = max(1, N // 32)
    idx = np.unique(np.concatenate([np.arange(0, N, stride), [N - 1]]))
    c = polyline_arc_lengths(np.vstack([pb, q[idx]]))
    if not c[-1] > 0:
        raise SoftshapeError("points: all data coincide with the base position")
    # index of the base is -1 (one step before the first point)
    s_idx = np.interp(np.arange(N), idx, c[1:])
    return s_idx * (Ltot / c[-1])


def data_arc_lengths(q: np.ndarray, pb: np.ndarray, Ltot: float, arc_lengths: object) -> np.ndarray:
    """Arc length of each data point along the spline [m], shape (N,): the given ones
    (validated, clipped to ``[0, Ltot]``) or the scaled chord lengths from the base."""
    if arc_lengths is None:
        return _chord_arc_lengths(q, pb, Ltot)
    sd = as_array(arc_lengths, "arc_lengths", shape=(q.shape[0],), unit="m")
    if np.any(sd < 0) or np.any(sd > Ltot * (1 + 1e-12)):
        raise SoftshapeError(
            f"arc_lengths in [{sd.min()}, {sd.max()}] m: expected values in [0, {Ltot}] m"
        )
    return np.clip(sd, 0.0, Ltot)


def _orthonormal(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.eye(3)[int(np.argmin(np.abs(r)))]
    u = a - (a @ r) * r
    u /= np.linalg.norm(u)
    return u, np.cross(r, u)


def _best_plane(q: np.ndarray, pb: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit normal (orthogonal to tb) of the plane through pb containing tb that best fits q,
    and the largest distance of the points from it."""
    u, v = _orthonormal(tb)
    d = q - pb
    M = np.stack([d @ u, d @ v], axis=1)
    _w, V = np.linalg.eigh(M.T @ M)
    n = V[0, 0] * u + V[1, 0] * v
    n /= np.linalg.norm(n)
    return n, float(np.max(np.abs(d @ n))) if len(d) else 0.0


def fit_setup(
    q: np.ndarray,
    *,
    pb: np.ndarray,
    tb: np.ndarray,
    lens: np.ndarray,
    normal: object,
    planar: bool | None,
) -> FitSetup:
    """The plane through the base containing the base tangent (the given normal or the best
    fit), and whether the fit is planar (``planar``, or by default whether the data lie in that
    plane to ``_PLANAR_RTOL`` of their extent)."""
    extent = max(float(np.max(np.linalg.norm(q - pb, axis=1))), 1e-300)
    if normal is not None:
        nv = as_array(normal, "normal", shape=(3,))
        nv = nv - (nv @ tb) * tb
        if not np.linalg.norm(nv) > 1e-9 * max(np.linalg.norm(normal), 1e-300):
            raise SoftshapeError(f"normal = {list(normal)}: must not be parallel to base_tangent")
        nplane = nv / np.linalg.norm(nv)
        dev = float(np.max(np.abs((q - pb) @ nplane)))
    else:
        nplane, dev = _best_plane(q, pb, tb)
    if planar is None:
        planar = dev <= _PLANAR_RTOL * extent
    E = np.stack([tb, np.cross(nplane, tb), nplane])
    return FitSetup(pb=pb, tb=tb, lens=lens, planar=bool(planar), nplane=nplane, E=E)


def initial_poses(
    q: np.ndarray, sd: np.ndarray, setup: FitSetup, initial: PHSpline | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Section end poses of the initial guess: from the data polyline (base prepended) at the
    section breaks, or from the ``initial`` spline (with its free angles).

    Returns
    -------
    P0, T0 : ndarray, shape (nsec + 1, 3)
        End points [m] and unit tangents, base first.
    angles : ndarray, shape (nsec, 2) or None
        The initial spline's free angles [rad].
    """
    pb, tb, lens, E = setup.pb, setup.tb, setup.lens, setup.E
    nsec = setup.nsec
    breaks = setup.breaks
    Ltot = setup.total
    spoly = np.concatenate([[0.0], sd])
    ppoly = np.vstack([pb, q])
    order = np.argsort(spoly, kind="stable")
    spoly, ppoly = spoly[order], ppoly[order]
    keep = np.concatenate([[True], np.diff(spoly) > 0])
    spoly, ppoly = spoly[keep], ppoly[keep]
    if setup.planar:
        ppoly = pb + ((ppoly - pb) @ E[:2].T) @ E[:2]
    P0 = resample_at(ppoly, breaks, arc_lengths=spoly)
    P0[0] = pb
    w = 0.1 * float(np.min(lens))
    T0 = np.empty((nsec + 1, 3))
    T0[0] = tb
    for k in range(1, nsec + 1):
        a = resample_at(ppoly, np.array([max(breaks[k] - w, 0.0)]), arc_lengths=spoly)[0]
        b = resample_at(ppoly, np.array([min(breaks[k] + w, Ltot)]), arc_lengths=spoly)[0]
        d = b - a
        T0[k] = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else T0[k - 1]
    if initial is None:
        return P0, T0, None
    if not isinstance(initial, PHSpline) or initial.ndim != 0:
        raise SoftshapeError("initial: expected a single PHSpline")
    if initial.n_sections != nsec:
        raise SoftshapeError(
            f"initial has {initial.n_sections} sections: expected {nsec} (lengths)"
        )
    P0 = np.asarray(initial.evaluate(np.arange(nsec + 1.0)))
    T0 = np.asarray(initial.tangent(np.arange(nsec + 1.0)))
    P0[0] = pb
    T0[0] = tb
    return P0, T0, np.asarray(initial.angles)


def _chord_parameters(z: np.ndarray) -> np.ndarray:
    """Parameters ``y`` with ``g(y) = z`` (the chord over the length, shortened below 1)."""
    zn = np.linalg.norm(z)
    if zn >= _ZMAX:  # the chord must stay shorter than the section
        z *= _ZMAX / zn
        zn = _ZMAX
    return z / math.sqrt(1.0 - zn * zn)


def _searched_angles(
    q: np.ndarray,
    sd: np.ndarray,
    *,
    k: int,
    pose0: tuple[np.ndarray, np.ndarray],
    pose1: tuple[np.ndarray, np.ndarray],
    breaks: np.ndarray,
    lens: np.ndarray,
    R: np.ndarray,
) -> tuple[float, float]:
    """Free angles of section k: the member closest to this section's data among a coarse grid
    and the energy-optimal member (which arcs and rod shapes are close to); nearly straight
    sections start from the energy-optimal member (the others are folded)."""
    pprev, tprev = pose0
    pnext, t1 = pose1
    D = float(np.linalg.norm(pnext - pprev))
    td = np.empty(16)
    _nb_prep(R @ tprev, R @ t1, lens[k] / D, td)
    po0, po2, _, _ = _nb_minimise(
        0, td, 16, 4, np.empty((3, 4)), np.empty(6, np.complex128), np.nan, np.nan, False
    )
    m = np.flatnonzero((sd >= breaks[k]) & (sd <= breaks[k + 1]))
    if not (m.size and lens[k] / D > _SEARCH_LAM):
        return po0, po2
    m = m[np.unique(np.linspace(0, m.size - 1, min(m.size, 12)).astype(np.int64))]
    return _nb_angle_search(
        pprev,
        tprev,
        pnext,
        t1,
        float(lens[k]),
        R[2],
        np.ascontiguousarray(q[m]),
        np.clip(sd[m] - breaks[k], 0.0, lens[k]),
        8,
        np.array([[po0, po2]]),
    )


def initial_parameters(
    q: np.ndarray,
    sd: np.ndarray,
    setup: FitSetup,
    *,
    P0: np.ndarray,
    T0: np.ndarray,
    angles0: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit parameters of the initial poses, and the fixed reference frames of the spatial
    parameterisation.

    Returns
    -------
    x0 : ndarray, shape (3 nsec,) planar or (7 nsec,) spatial
    refs : ndarray, shape (nsec, 3, 3)
        Rows: the initial end tangent and two unit normals (the tangent's exponential map).
    nref : ndarray, shape (nsec, 3)
        Roll references of the canonical frames (their ``e3`` at the initial poses).
    """
    lens, E, planar = setup.lens, setup.E, setup.planar
    nsec = setup.nsec
    breaks = setup.breaks
    x0 = np.zeros((3 if planar else 7) * nsec)
    refs = np.zeros((nsec, 3, 3))
    nref = np.zeros((nsec, 3))
    pprev = setup.pb.copy()
    tprev = setup.tb.copy()
    for k in range(nsec):
        z = (P0[k + 1] - pprev) / lens[k]
        y = _chord_parameters(E[:2] @ z if planar else z)
        pnext = pprev + lens[k] * (y / math.sqrt(1 + y @ y)) @ (E[:2] if planar else np.eye(3))
        t1 = T0[k + 1]
        if planar:
            x0[3 * k : 3 * k + 2] = y
            x0[3 * k + 2] = math.atan2(t1 @ E[1], t1 @ E[0])
        else:
            u, v = _orthonormal(t1)
            refs[k] = np.stack([t1, u, v])
            x0[7 * k : 7 * k + 3] = y
            R = np.empty((3, 3))
            _nb_canonical(pprev, tprev, pnext, t1, np.zeros(3), R)
            nref[k] = R[2]
            if angles0 is not None and np.all(np.isfinite(angles0[k])):
                # the initial spline's angles, in the default canonical frame = this one
                x0[7 * k + 5 : 7 * k + 7] = angles0[k]
            else:
                x0[7 * k + 5 : 7 * k + 7] = _searched_angles(
                    q,
                    sd,
                    k=k,
                    pose0=(pprev, tprev),
                    pose1=(pnext, t1),
                    breaks=breaks,
                    lens=lens,
                    R=R,
                )
        pprev, tprev = pnext, t1
    return x0, refs, nref


def sort_points(q: np.ndarray, sd: np.ndarray, setup: FitSetup) -> tuple[np.ndarray, FitPoints]:
    """The data sorted by arc length (stable): the permutation and the sorted points."""
    lens = setup.lens
    nsec = setup.nsec
    breaks = setup.breaks
    perm = np.argsort(sd, kind="stable")
    ss = sd[perm]
    sec = np.minimum(np.searchsorted(breaks, ss, side="right") - 1, nsec - 1).astype(np.int64)
    sloc = np.clip(ss - breaks[sec], 0.0, lens[sec])
    pts = FitPoints(
        q=np.ascontiguousarray(q[perm]),
        sec=sec,
        sloc=sloc,
        tloc=np.clip(sloc / lens[sec], 0.0, 1.0),
        starts=np.searchsorted(sec, np.arange(nsec + 1)).astype(np.int64),
        m=(2 if setup.planar else 3) * q.shape[0],
    )
    return perm, pts
