"""Input validation shared by every module: clear errors naming the parameter.

Every public function of softshape checks its inputs with these helpers so that bad input
gets a message naming the parameter, its value, its unit and what was expected.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "SoftshapeError",
    "as_array",
    "as_finite_float",
    "as_unit_vector",
]


class SoftshapeError(ValueError):
    """Base class of softshape's input errors (a ``ValueError``)."""


def _short(value: object) -> str:
    text = (
        np.array2string(np.asarray(value), precision=6, threshold=12)
        if isinstance(value, np.ndarray | list | tuple)
        else repr(value)
    )
    return text if len(text) <= 120 else text[:117] + "..."


def as_finite_float(
    value: object,
    name: str,
    *,
    unit: str = "",
    positive: bool = False,
    nonnegative: bool = False,
) -> float:
    """Return ``value`` as a finite float, or raise naming ``name`` and ``unit``.

    Parameters
    ----------
    value : object
        Scalar to check.
    name : str
        Name of the parameter, used in the message.
    unit : str, optional
        Unit of the parameter (e.g. ``"m"``), used in the message.
    positive, nonnegative : bool, optional
        Also require ``value > 0`` or ``value >= 0``.
    """
    u = f" {unit}" if unit else ""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SoftshapeError(f"{name} = {_short(value)}: expected a number{u}") from None
    if not np.isfinite(x):
        raise SoftshapeError(f"{name} = {x}{u}: expected a finite number")
    if positive and not x > 0:
        raise SoftshapeError(f"{name} = {x}{u}: expected a positive number")
    if nonnegative and not x >= 0:
        raise SoftshapeError(f"{name} = {x}{u}: expected a non-negative number")
    return x


def as_array(
    value: object,
    name: str,
    *,
    shape: tuple[int | None, ...] | None = None,
    min_ndim: int | None = None,
    trailing: tuple[int, ...] | None = None,
    unit: str = "",
) -> np.ndarray:
    """Return ``value`` as a finite float64 array, checking its shape.

    Parameters
    ----------
    value : array_like
        Array to check.
    name : str
        Parameter name for the message.
    shape : tuple of int or None, optional
        Exact shape; ``None`` entries match any length.
    min_ndim : int, optional
        Minimum number of dimensions.
    trailing : tuple of int, optional
        Required trailing dimensions, e.g. ``(3,)`` for ``(..., 3)`` arrays.
    unit : str, optional
        Unit, for the message.
    """
    u = f" [{unit}]" if unit else ""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SoftshapeError(f"{name}{u} = {_short(value)}: expected numbers") from None
    if shape is not None:
        ok = a.ndim == len(shape) and all(
            s is None or s == d for s, d in zip(shape, a.shape, strict=True)
        )
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise SoftshapeError(f"{name}{u} has shape {a.shape}: expected {want}")
    if min_ndim is not None and a.ndim < min_ndim:
        raise SoftshapeError(
            f"{name}{u} has shape {a.shape}: expected at least {min_ndim} dimension(s)"
        )
    if trailing is not None:
        k = len(trailing)
        if a.ndim < k or tuple(a.shape[a.ndim - k :]) != tuple(trailing):
            want = "(..., " + ", ".join(str(t) for t in trailing) + ")"
            raise SoftshapeError(f"{name}{u} has shape {a.shape}: expected {want}")
    if not np.all(np.isfinite(a)):
        raise SoftshapeError(f"{name}{u} = {_short(a)}: contains non-finite values (NaN or inf)")
    return a


def as_unit_vector(value: object, name: str, *, tol: float = 1e-6) -> np.ndarray:
    """Return a ``(..., 3)`` array of unit vectors, normalised.

    Raises if a vector is zero. Vectors whose norm differs from one by more than ``tol`` are
    still accepted and normalised; use this for directions (tangents), not for frames.
    """
    a = as_array(value, name, trailing=(3,))
    n = np.linalg.norm(a, axis=-1)
    if np.any(n < 1e-300):
        raise SoftshapeError(f"{name} = {_short(a)}: expected a non-zero direction vector")
    return a / n[..., None]
