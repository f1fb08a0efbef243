"""Lazy package exports: a package's public names imported on first access.

Packages whose modules load heavy dependencies (numba, scipy.optimize, the models) use
:func:`lazy_exports` so that importing the package itself stays cheap.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, names: Mapping[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of a package with lazily imported names.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : mapping
        Public name -> module defining it: a full module name (``"softshape.x.y"``) or one
        relative to the package (``"fit"``).
    namespace : dict
        The package's ``globals()``: a name, once imported, is stored there.

    Returns
    -------
    (__getattr__, __dir__)
    """

    def __getattr__(name: str) -> Any:
        try:
            module = names[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        full = module if module.startswith("softshape") else f"{package}.{module}"
        value = getattr(import_module(full), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
