"""Input validation shared by every module: clear errors naming the parameter.

Every public function of softshape checks its inputs with these helpers so that bad input
gets a message naming the parameter, its value, its unit and what was expected.
"""

from __future__ import annotations

from importlib import import_module
from types import ModuleType

import numpy as np

__all__ = [
    "SoftshapeError",
    "as_array",
    "as_finite_float",
    "as_int",
    "as_unit_vector",
    "kernel_input",
    "optional_import",
    "readonly",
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


def as_int(
    value: object,
    name: str,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
    unit: str = "",
    error: type[Exception] = SoftshapeError,
) -> int:
    """Return ``value`` as an ``int``, or raise naming ``name``.

    Accepts Python and numpy integers, not ``bool`` and not floats (``2.0`` is refused: a
    count given as a float is usually a mistake upstream).

    Parameters
    ----------
    value : object
        Integer to check.
    name : str
        Name of the parameter, used in the message.
    minimum, maximum : int, optional
        Inclusive bounds.
    unit : str, optional
        Unit, for the message.
    error : type of Exception, optional
        Exception class raised (default :class:`SoftshapeError`; a module may pass its own
        subclass).
    """
    u = f" {unit}" if unit else ""
    if minimum is not None and maximum is not None:
        want = f"an integer in [{minimum}, {maximum}]{u}"
    elif minimum is not None:
        want = f"an integer >= {minimum}{u}"
    elif maximum is not None:
        want = f"an integer <= {maximum}{u}"
    else:
        want = f"an integer{u}"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise error(f"{name} = {_short(value)}: expected {want}")
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise error(f"{name} = {int(value)}{u}: expected {want}")
    return int(value)


def readonly(a: object, dtype: object = np.float64, *, copy: bool = True) -> np.ndarray:
    """A read-only array of ``a``: the immutable arrays of frozen results and parameters.

    Parameters
    ----------
    a : array_like
        Values.
    dtype : data-type, optional
        Data type of the result (default float64; ``None`` keeps ``a``'s).
    copy : bool, optional
        Copy (default), so that later changes of ``a`` cannot show through; with ``False``
        an ndarray ``a`` of the right dtype is returned as a read-only view.
    """
    out = np.array(a, dtype=dtype) if copy else np.asarray(a, dtype=dtype).view()
    out.setflags(write=False)
    return out


def kernel_input(a: np.ndarray) -> np.ndarray:
    """``a`` as the one argument layout softshape's numba kernels are compiled for.

    numba compiles a separate machine-code variant of a kernel (and of every kernel it calls)
    for each combination of argument layouts it meets: read-only, non-contiguous or
    non-float64 arrays each add one, and every variant costs seconds of compilation on a first
    run. Input arrays therefore reach a kernel as C-contiguous, writable float64: ``a`` itself
    when it is one already, else a copy.

    Parameters
    ----------
    a : ndarray
        An array already checked at the public edge.

    Returns
    -------
    ndarray
        ``a`` or a C-contiguous, writable float64 copy of it.
    """
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def optional_import(
    module: str, *, extra: str, package: str | None = None, purpose: str = ""
) -> ModuleType:
    """Import an optional dependency, or raise an ImportError naming the extra to install.

    Parameters
    ----------
    module : str
        Module to import (e.g. ``"skimage.measure"``).
    extra : str
        softshape's extra that installs it (``vision``, ``plot``, ``hardware``, ``sweep``...).
    package : str, optional
        Distribution name when it differs from the module's (``scikit-image`` for
        ``skimage``); default: the module's top-level name.
    purpose : str, optional
        What needs it, for the message (e.g. ``"contours from images"``).

    Returns
    -------
    module

    Raises
    ------
    ImportError
        Naming the package, what needs it and the extra:
        ``pip install 'softshape[<extra>]'``.
    """
    try:
        return import_module(module)
    except ImportError as exc:
        pkg = package or module.split(".")[0]
        why = f" (needed for {purpose})" if purpose else ""
        raise ImportError(
            f"{pkg}{why} is an optional dependency of softshape and is not installed: install "
            f"the '{extra}' extra (pip install 'softshape[{extra}]') or {pkg} itself "
            f"(pip install {pkg})"
        ) from exc
