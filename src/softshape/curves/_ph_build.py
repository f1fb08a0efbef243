"""Building PH quintics for :class:`softshape.curves.PHQuintic`: input parsing, the calls of the
construction kernels for batches, error messages and warnings (the lean single-curve path of
``PHQuintic.g1`` is in the class).

Each builder returns ``(coefficients, control_points, angles, arc)``, the arrays of a
:class:`~softshape.curves.PHQuintic`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._validation import SoftshapeError, as_array, kernel_input
from ._ph_kernels import (
    _E_LENGTH,
    _E_NONFINITE,
    _E_NORMAL,
    _E_NOT_PLANAR,
    _E_SAME_POINTS,
    _E_SHORT,
    _E_STRAIGHT,
    _E_ZERO_TANGENT,
    _F_LOOP,
    _F_SLOW,
    _I_AUX,
    _I_FLAGS,
    _I_LAM,
    PLANAR_TOL,
    SPEED_WARN,
    _nb_c1_batch,
    _nb_g1_batch,
)
from .quaternion import i_product

_MODES = {"fixed": 0, "planar": 1, "optimal": 2}
_ZERO3 = np.zeros(3)

Parts = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class CurveWarning(UserWarning):
    """A curve was built but is nearly degenerate (vanishing speed) or loops."""


def _warn_flags(
    flags: np.ndarray, info: np.ndarray, what: str = "curve", stacklevel: int = 4
) -> None:
    """CurveWarnings for the flags of built curves (stacklevel: the caller of the constructor)."""
    flags = np.asarray(flags).astype(np.int64)
    nslow = int(np.count_nonzero(flags & _F_SLOW))
    nloop = int(np.count_nonzero(flags & _F_LOOP))
    if nslow:
        lam = info[..., _I_LAM][(flags & _F_SLOW) != 0]
        where = "" if flags.ndim == 0 else f" ({nslow} of {flags.size} curves)"
        warnings.warn(
            f"near-degenerate {what}{where}: length / chord = {float(np.min(lam)):.12g} gives a "
            f"parametric speed below {SPEED_WARN:g} of its mean (end speeds vanish as the "
            "length approaches the chord, or a near cusp); curvature spikes there",
            CurveWarning,
            stacklevel=stacklevel,
        )
    if nloop:
        lam = info[..., _I_LAM][(flags & _F_LOOP) != 0]
        where = "" if flags.ndim == 0 else f" ({nloop} of {flags.size} curves)"
        warnings.warn(
            f"looping {what}{where}: length / chord = {float(np.max(lam)):.6g} makes the curve "
            "loop or nearly touch itself",
            CurveWarning,
            stacklevel=stacklevel,
        )


def _vec(value: object, name: str) -> np.ndarray:
    return as_array(value, name, trailing=(3,), unit="m" if name.startswith("p") else "")


def _g1_error(status: int, info: np.ndarray, args: dict, index: tuple | None) -> SoftshapeError:
    at = "" if not index else f" (batch index {index})"
    p0, t0, p1, t1, L = (args[k] for k in ("p0", "t0", "p1", "t1", "length"))
    if status == _E_NONFINITE:
        units = {"p0": " m", "p1": " m", "length": " m", "angles": " rad"}
        for k, v in args.items():
            if v is not None and not np.all(np.isfinite(v)):
                return SoftshapeError(
                    f"{k}{at} = {np.asarray(v).tolist()}{units.get(k, '')}: expected finite "
                    "numbers (no NaN or inf)"
                )
        return SoftshapeError(f"non-finite input{at}")
    if status == _E_LENGTH:
        return SoftshapeError(f"length{at} = {float(L)} m: expected a positive arc length")
    if status == _E_ZERO_TANGENT:
        name = "t0" if not np.linalg.norm(t0) > 0 else "t1"
        v = t0 if name == "t0" else t1
        return SoftshapeError(f"{name}{at} = {np.asarray(v).tolist()}: expected a non-zero vector")
    if status == _E_SAME_POINTS:
        return SoftshapeError(
            f"p0 = p1 = {np.asarray(p0).tolist()} m{at}: the end points must differ"
        )
    if status == _E_NORMAL:
        return SoftshapeError(
            f"normal{at} = {np.asarray(args['normal']).tolist()}: must not be parallel to the "
            "chord p1 - p0"
        )
    D = float(np.linalg.norm(np.asarray(p1) - np.asarray(p0)))
    if status == _E_SHORT:
        return SoftshapeError(
            f"length{at} = {float(L)} m is shorter than the chord |p1 - p0| = {D} m: no curve "
            "of that arc length joins the end points"
        )
    if status == _E_STRAIGHT:
        return SoftshapeError(
            f"length{at} = {float(L)} m equals the chord |p1 - p0| = {D} m: only the straight "
            "segment is feasible, but t0 and t1 are not both along p1 - p0"
        )
    if status == _E_NOT_PLANAR:
        return SoftshapeError(
            f"angles='planar'{at}: the data are not planar (out-of-plane tangent component "
            f"{float(info[_I_AUX]):.3g} in the canonical frame, tolerance {PLANAR_TOL:g}); use "
            "angles='optimal' or a pair (psi0, psi2)"
        )
    return SoftshapeError(f"no root of the length equation{at} (status {status})")


def _parse_angles(angles: object, batch: tuple[int, ...]) -> tuple[int, np.ndarray]:
    if isinstance(angles, str):
        if angles not in ("optimal", "planar"):
            raise SoftshapeError(
                f"angles = {angles!r}: expected 'optimal', 'planar' or a pair (psi0, psi2) [rad]"
            )
        return _MODES[angles], np.zeros((*batch, 2))
    return 0, _angle_pairs(angles, "angles", batch)


def _angle_pairs(value: object, name: str, batch: tuple[int, ...]) -> np.ndarray:
    """Angle pairs [rad] broadcast to (*batch, 2)."""
    a = as_array(value, name, trailing=(2,), unit="rad")
    try:
        return np.broadcast_to(a, (*batch, 2))
    except ValueError:
        raise SoftshapeError(
            f"{name} has shape {a.shape}: expected (2,) or broadcastable to {(*batch, 2)}"
        ) from None


def _flat(a: np.ndarray, batch: tuple[int, ...], trailing: tuple[int, ...]) -> np.ndarray:
    """a broadcast to batch + trailing, flattened to (n, *trailing), as a kernel input."""
    n = int(np.prod(batch, dtype=np.int64))
    return kernel_input(np.broadcast_to(a, batch + trailing).reshape((n, *trailing)))


def _work(n: int) -> tuple[np.ndarray, ...]:
    """Output arrays of n curves: coefficients, control points, arc, info, status."""
    return (
        np.empty((n, 3, 4)),
        np.empty((n, 6, 3)),
        np.empty((n, 6)),
        np.empty((n, 8)),
        np.zeros(n, np.int64),
    )


def _parts(batch, A, cp, arc, info) -> Parts:
    return (
        A.reshape((*batch, 3, 4)),
        cp.reshape((*batch, 6, 3)),
        info[:, :2].reshape((*batch, 2)).copy(),
        arc.reshape((*batch, 6)),
    )


def g1_batch(p0, t0, p1, t1, length, angles, normal, start=None) -> Parts:
    """G1 curves of broadcast batch inputs (``start``: see :meth:`PHQuintic.g1`)."""
    p0 = _vec(p0, "p0")
    t0 = _vec(t0, "t0")
    p1 = _vec(p1, "p1")
    t1 = _vec(t1, "t1")
    L = as_array(length, "length", unit="m")
    nref = np.zeros(3) if normal is None else as_array(normal, "normal", trailing=(3,))
    try:
        batch = np.broadcast_shapes(
            p0.shape[:-1],
            t0.shape[:-1],
            p1.shape[:-1],
            t1.shape[:-1],
            L.shape,
            nref.shape[:-1],
        )
    except ValueError:
        raise SoftshapeError(
            f"p0 {p0.shape}, t0 {t0.shape}, p1 {p1.shape}, t1 {t1.shape}, length {L.shape}: "
            "batch shapes do not broadcast"
        ) from None
    mode, psi = _parse_angles(angles, batch)
    if start is not None:
        if mode != _MODES["optimal"]:
            raise SoftshapeError(f"start = {start!r}: only for angles='optimal'")
        mode = 3
        if isinstance(start, str):
            if start != "planar":
                raise SoftshapeError(f"start = {start!r}: expected 'planar' or (psi0, psi2) [rad]")
            psi = np.full((*batch, 2), np.nan)
        else:
            psi = _angle_pairs(start, "start", batch)
    P0, T0, P1, T1 = (_flat(a, batch, (3,)) for a in (p0, t0, p1, t1))
    Lf = _flat(L, batch, ())
    Nf = _flat(nref, batch, (3,))
    Pf = _flat(psi, batch, (2,))
    A, cp, arc, info, status = _work(Lf.shape[0])
    if Lf.shape[0]:
        _nb_g1_batch(P0, T0, P1, T1, Lf, mode, Pf, Nf, A, cp, arc, info, status)
    bad = np.flatnonzero(status)
    if bad.size:
        k = int(bad[0])
        idx = np.unravel_index(k, batch) if batch else ()
        args = {
            "p0": P0[k],
            "t0": T0[k],
            "p1": P1[k],
            "t1": T1[k],
            "length": Lf[k],
            "angles": Pf[k],
            "normal": Nf[k] if normal is not None else None,
        }
        raise _g1_error(int(status[k]), info[k], args, tuple(int(i) for i in idx))
    flags = info[:, _I_FLAGS].astype(np.int64)
    if np.any(flags & (_F_SLOW | _F_LOOP)):
        _warn_flags(flags.reshape(batch), info.reshape((*batch, 8)))
    return _parts(batch, A, cp, arc, info)


def c1_batch(p0, d0, p1, d1, phases) -> Parts:
    """C1 Hermite curves of broadcast batch inputs (see :meth:`PHQuintic.c1`)."""
    p0 = _vec(p0, "p0")
    d0 = as_array(d0, "d0", trailing=(3,), unit="m")
    p1 = _vec(p1, "p1")
    d1 = as_array(d1, "d1", trailing=(3,), unit="m")
    try:
        batch = np.broadcast_shapes(p0.shape[:-1], d0.shape[:-1], p1.shape[:-1], d1.shape[:-1])
    except ValueError:
        raise SoftshapeError(
            f"p0 {p0.shape}, d0 {d0.shape}, p1 {p1.shape}, d1 {d1.shape}: batch shapes do "
            "not broadcast"
        ) from None
    if isinstance(phases, str):
        if phases != "bv":
            raise SoftshapeError(f"phases = {phases!r}: expected 'bv' or (phi0, phi2) [rad]")
        mode, phi = 1, np.zeros((*batch, 2))
    else:
        mode, phi = 0, _angle_pairs(phases, "phases", batch)
    P0, D0, P1, D1 = (_flat(a, batch, (3,)) for a in (p0, d0, p1, d1))
    F = _flat(phi, batch, (2,))
    A, cp, arc, info, status = _work(P0.shape[0])
    if P0.shape[0]:
        _nb_c1_batch(P0, D0, P1, D1, mode, F, A, cp, arc, info, status)
    bad = np.flatnonzero(status)
    if bad.size:
        k = int(bad[0])
        name = "d0" if not np.linalg.norm(D0[k]) > 0 else "d1"
        v = D0[k] if name == "d0" else D1[k]
        raise SoftshapeError(f"{name} = {v.tolist()} m: expected a non-zero derivative vector")
    return _parts(batch, A, cp, arc, info)


def from_coefficients(p0, coefficients, angles) -> Parts:
    """Curves of given start points and quaternion coefficients (see
    :meth:`PHQuintic.from_coefficients`)."""
    p0 = _vec(p0, "p0")
    A = as_array(coefficients, "coefficients", trailing=(3, 4))
    try:
        batch = np.broadcast_shapes(p0.shape[:-1], A.shape[:-2])
    except ValueError:
        raise SoftshapeError(
            f"p0 {p0.shape} and coefficients {A.shape}: batch shapes do not broadcast"
        ) from None
    A = np.ascontiguousarray(np.broadcast_to(A, (*batch, 3, 4)))
    p0 = np.broadcast_to(p0, (*batch, 3))
    a0, a1, a2 = A[..., 0, :], A[..., 1, :], A[..., 2, :]
    d1 = i_product(a0, a0) / 5
    d2 = (i_product(a0, a1) + i_product(a1, a0)) / 10
    d3 = (i_product(a0, a2) + 4 * i_product(a1, a1) + i_product(a2, a0)) / 30
    d4 = (i_product(a1, a2) + i_product(a2, a1)) / 10
    d5 = i_product(a2, a2) / 5
    cp = p0[..., None, :] + np.cumsum(
        np.stack([np.zeros_like(d1), d1, d2, d3, d4, d5], axis=-2), axis=-2
    )
    s = [
        np.sum(a0 * a0, -1),
        np.sum(a0 * a1, -1),
        (2 * np.sum(a0 * a2, -1) + 4 * np.sum(a1 * a1, -1)) / 6,
        np.sum(a1 * a2, -1),
        np.sum(a2 * a2, -1),
    ]
    arc = np.cumsum(np.stack([np.zeros_like(s[0]), *s], axis=-1) / 5.0, axis=-1)
    if angles is None:
        ang = np.full((*batch, 2), np.nan)
    else:
        ang = np.broadcast_to(as_array(angles, "angles", trailing=(2,)), (*batch, 2)).copy()
    return A, np.ascontiguousarray(cp), ang, np.ascontiguousarray(arc)
