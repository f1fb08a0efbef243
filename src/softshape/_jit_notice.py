"""A one-line notice on stderr while numba compiles softshape's kernels.

The kernels are compiled on their first call and cached on disk (``cache=True``); a later
process loads them from the cache. numba announces every real compilation (a cache miss: an
empty cache, or one made stale by changed sources or another numba version) with a
``numba:compile`` event, and loading from the cache announces nothing. The command line
installs :func:`watch_compiles`, which prints :data:`NOTICE` once, at the first such event, and
counts them, so that a timing can say whether it includes compilation.
"""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["NOTICE", "CompileWatch", "watch_compiles"]

NOTICE = "softshape: compiling numerical kernels, first run only (cached for later runs)"

_WATCH: CompileWatch | None = None


class CompileWatch:
    """Counts numba compilations and prints :data:`NOTICE` at the first one.

    Attributes
    ----------
    count : int
        Compilations started since the watch was installed (nested ones included).
    """

    def __init__(self, stream: TextIO | None = None, notice: str = NOTICE) -> None:
        self.count = 0
        self.notice = notice
        self._stream = stream
        self._shown = False
        self._listener = None

    def started(self) -> None:
        """One compilation starts: count it, and print the notice the first time."""
        self.count += 1
        if not self._shown:
            self._shown = True
            stream = self._stream if self._stream is not None else sys.stderr
            print(self.notice, file=stream, flush=True)

    def install(self) -> CompileWatch:
        """Listen to numba's compile events (idempotent); returns ``self``."""
        if self._listener is None:
            from numba.core import event  # numba is imported by every command anyway

            watch = self

            class _Listener(event.Listener):
                def on_start(self, ev: event.Event) -> None:
                    watch.started()

                def on_end(self, ev: event.Event) -> None:
                    pass

            self._listener = _Listener()
            event.register("numba:compile", self._listener)
        return self

    def uninstall(self) -> None:
        """Stop listening."""
        if self._listener is not None:
            from numba.core import event

            event.unregister("numba:compile", self._listener)
            self._listener = None


def watch_compiles(stream: TextIO | None = None) -> CompileWatch:
    """The process-wide :class:`CompileWatch`, installed on first call.

    Parameters
    ----------
    stream : file, optional
        Where the notice goes (default ``sys.stderr`` at the time of printing); only used by
        the call that creates the watch.
    """
    global _WATCH
    if _WATCH is None:
        _WATCH = CompileWatch(stream).install()
    return _WATCH
