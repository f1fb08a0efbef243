"""matplotlib, imported on first use (the ``plot`` extra), with a non-interactive backend."""

from __future__ import annotations

from typing import Any

from .._validation import optional_import

__all__ = ["pyplot"]


def pyplot(purpose: str = "plots") -> Any:
    """``matplotlib.pyplot`` with a non-interactive backend unless one was chosen, or an
    ImportError naming the ``plot`` extra."""
    mpl = optional_import("matplotlib", extra="plot", purpose=purpose)
    mpl.use("Agg", force=False)
    return optional_import("matplotlib.pyplot", extra="plot", package="matplotlib", purpose=purpose)
