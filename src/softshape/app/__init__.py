"""The browser app (``softshape app``): forward and inverse shapes, grasps, in a web page.

The page is served by viser (the optional ``app`` extra); :class:`AppModel` holds what it
shows and computes it, without any user interface.
"""

from __future__ import annotations

from .._lazy import lazy_exports

_LAZY = {"AppModel": "model", "AppServer": "server", "serve": "server"}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())

__all__ = [*_LAZY]
