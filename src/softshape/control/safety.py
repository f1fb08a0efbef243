"""Safety machinery of the control loop: the watchdog, signal handlers, real-time priority.

The :class:`Watchdog` is clock-agnostic: it holds the time of the loop's last heartbeat on the
controller's clock and trips once the heartbeat is older than its deadline. On a simulated
clock (:class:`~softshape.control.clock.SimClock`) it is one of the clock's timers: it trips
exactly at ``heartbeat + timeout_s`` of simulated time, on the thread that moves the clock. On
the wall clock a thread polls it (:func:`arm_watchdog`).
"""

from __future__ import annotations

import math
import os
import signal
import threading
from collections.abc import Callable
from typing import Any

from .._validation import as_finite_float, as_int

__all__ = [
    "Watchdog",
    "arm_watchdog",
    "install_stop_signals",
    "restore_scheduler",
    "restore_signals",
    "set_realtime_priority",
]


class Watchdog:
    """A deadline on a heartbeat, on any clock.

    Parameters
    ----------
    timeout_s : float
        Largest heartbeat age [s].
    on_trip : callable
        Called once, with the heartbeat's age [s], when the deadline passes.
    """

    def __init__(self, timeout_s: float, on_trip: Callable[[float], None]) -> None:
        self.timeout_s = as_finite_float(timeout_s, "timeout_s", unit="s", positive=True)
        self._on_trip = on_trip
        self._beat: float | None = None
        self._tripped = False

    @property
    def tripped(self) -> bool:
        """Whether the deadline passed (then the watchdog stays tripped)."""
        return self._tripped

    def feed(self, now: float) -> None:
        """Record a heartbeat at ``now`` [s] (the clock's time)."""
        self._beat = now

    def due(self) -> float:
        """Time [s] at which the watchdog trips without a new heartbeat (``inf``: never)."""
        if self._tripped or self._beat is None:
            return math.inf
        return self._beat + self.timeout_s

    def check(self, now: float) -> bool:
        """Trip if the heartbeat is older than the deadline at ``now``; return :attr:`tripped`."""
        if not self._tripped and self._beat is not None and now - self._beat > self.timeout_s:
            self._trip(now)
        return self._tripped

    def fire(self, now: float) -> None:
        """Timer callback of a simulated clock: ``now`` is :meth:`due`, trip."""
        if not self._tripped and self._beat is not None:
            self._trip(now)

    def _trip(self, now: float) -> None:
        self._tripped = True
        assert self._beat is not None
        self._on_trip(now - self._beat)


class _WatchdogThread:
    """Polls a watchdog on the clock's time from a daemon thread."""

    def __init__(self, watchdog: Watchdog, clock: Any, priority: int | None) -> None:
        self._wd = watchdog
        self._clock = clock
        self._priority = priority
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="softshape-watchdog", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        if self._priority is not None:
            # same real-time policy as the loop: a watchdog preempted while it holds the GIL
            # would block the loop (priority inversion)
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self._priority))
            except (AttributeError, OSError):  # pragma: no cover
                pass
        poll = min(self._wd.timeout_s / 4.0, 0.025)
        while not self._stop.wait(poll):
            if self._wd.check(self._clock.now()):
                return

    def disarm(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)


class _WatchdogTimer:
    """A watchdog registered as a timer of a simulated clock."""

    def __init__(self, watchdog: Watchdog, clock: Any) -> None:
        self._wd = watchdog
        self._clock = clock
        clock.add_timer(watchdog)

    def disarm(self) -> None:
        self._clock.remove_timer(self._wd)


def arm_watchdog(watchdog: Watchdog, clock: Any, *, priority: int | None = None) -> Any:
    """Start watching: a timer of a simulated clock that has timers, else a polling thread.

    Parameters
    ----------
    watchdog : Watchdog
    clock : clock
        The controller's clock.
    priority : int, optional
        ``SCHED_FIFO`` priority of the polling thread (the loop's, when it runs real-time).

    Returns
    -------
    object
        Has ``disarm()``, to call when the loop ends.
    """
    if getattr(clock, "simulated", False) and hasattr(clock, "add_timer"):
        return _WatchdogTimer(watchdog, clock)
    return _WatchdogThread(watchdog, clock, priority)


def install_stop_signals(handler: Callable[[int], None]) -> dict[int, Any]:
    """Route SIGINT and SIGTERM to ``handler(signum)`` (main thread only).

    Returns the previous handlers for :func:`restore_signals` (empty off the main thread).
    """
    old: dict[int, Any] = {}
    if threading.current_thread() is not threading.main_thread():
        return old

    def on_signal(signum: int, frame: Any) -> None:
        handler(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            old[sig] = signal.signal(sig, on_signal)
        except (ValueError, OSError):  # pragma: no cover
            pass
    return old


def restore_signals(old: dict[int, Any]) -> None:
    """Put back the handlers returned by :func:`install_stop_signals`."""
    for sig, h in old.items():
        try:
            signal.signal(sig, h)
        except (ValueError, OSError, TypeError):  # pragma: no cover
            pass


def set_realtime_priority(priority: int | None) -> tuple[Any, str | None]:
    """Run the calling thread with ``SCHED_FIFO`` at ``priority`` (1-99; Linux).

    Returns
    -------
    old : object or None
        The previous policy for :func:`restore_scheduler` (``None``: nothing changed).
    message : str or None
        What happened, for the run's messages.

    Raises
    ------
    SoftshapeError
        ``priority`` is not an integer in 1..99.
    """
    if priority is None:
        return None, None
    priority = as_int(priority, "realtime_priority", minimum=1, maximum=99)
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return None, (
            f"real-time priority {priority} refused ({exc}); ran with the ordinary "
            "scheduling policy"
        )
    return old, f"loop thread ran with SCHED_FIFO priority {priority}"


def restore_scheduler(old: Any) -> None:
    """Put back the policy returned by :func:`set_realtime_priority`."""
    if old is None:
        return
    try:
        os.sched_setscheduler(0, old[0], old[1])
    except (AttributeError, OSError):  # pragma: no cover
        pass
