"""Time bases of the control loop: the wall clock and a simulated clock.

A clock has ``now()`` [s] and ``sleep_until(deadline_s)``; ``simulated`` says whether its time
is simulated. :class:`SimClock` moves only when told (:meth:`SimClock.sleep_until`,
:meth:`SimClock.advance`) and fires its *timers* (objects with ``due()`` and ``fire(now)``,
e.g. the controller's :class:`~softshape.control.safety.Watchdog`) at their due times while it
moves, so that everything timed in a simulated run happens at a simulated time, whatever the
load of the machine.
"""

from __future__ import annotations

import time
from typing import Any, Protocol

from .._validation import SoftshapeError, as_finite_float

__all__ = ["SPIN_S", "RealClock", "SimClock", "Timer", "make_clock"]

#: default spin margin of :meth:`RealClock.sleep_until` [s]
SPIN_S = 0.3e-3


class Timer(Protocol):
    """What :meth:`SimClock.add_timer` accepts."""

    def due(self) -> float:
        """Next time [s] the timer wants to fire (``inf``: never)."""
        ...

    def fire(self, now: float) -> None:
        """Called with the clock at ``now = due()``; must move ``due()`` past ``now``."""
        ...


class RealClock:
    """Wall-clock time from ``time.perf_counter`` with a hybrid sleep.

    Parameters
    ----------
    spin_s : float
        :meth:`sleep_until` sleeps (``time.sleep``) until ``spin_s`` before the deadline, then
        spins on ``perf_counter`` (default 0.3 ms): the OS wakes a sleeping thread late by tens
        to hundreds of microseconds, the spin absorbs that.
    """

    simulated = False

    def __init__(self, spin_s: float = SPIN_S) -> None:
        self.spin_s = as_finite_float(spin_s, "spin_s", unit="s", nonnegative=True)

    def now(self) -> float:
        """Current time [s] (``time.perf_counter``)."""
        return time.perf_counter()

    def sleep_until(self, deadline_s: float) -> None:
        """Return at ``deadline_s`` (on this clock), or at once if it has passed."""
        remaining = deadline_s - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < deadline_s:
            pass

    def __repr__(self) -> str:
        return f"RealClock(spin_s={self.spin_s:g})"


class SimClock:
    """A simulated clock: time moves only by :meth:`sleep_until` and :meth:`advance`.

    Timers registered with :meth:`add_timer` fire, in the order of their due times, when the
    clock passes them: the clock stops at each due time, calls ``fire(now)`` (on the thread
    that moves the clock), then goes on.

    Parameters
    ----------
    start_s : float
        Initial time [s].
    """

    simulated = True

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = as_finite_float(start_s, "start_s", unit="s")
        self._timers: list[Any] = []

    def now(self) -> float:
        """Current simulated time [s]."""
        return self._t

    def add_timer(self, timer: Timer) -> None:
        """Fire ``timer`` whenever the clock passes its ``due()`` time."""
        if timer not in self._timers:
            self._timers.append(timer)

    def remove_timer(self, timer: Timer) -> None:
        """Stop firing ``timer`` (no error if it was not registered)."""
        if timer in self._timers:
            self._timers.remove(timer)

    def _move_to(self, target: float) -> None:
        while self._timers:
            due, timer = min(((tm.due(), tm) for tm in self._timers), key=lambda x: x[0])
            if not due <= target:
                break
            self._t = max(self._t, float(due))
            timer.fire(self._t)
            if timer.due() <= self._t:  # a timer that does not move on fires only once
                self.remove_timer(timer)
        if target > self._t:
            self._t = float(target)

    def sleep_until(self, deadline_s: float) -> None:
        """Jump to ``deadline_s`` if it is in the future (no real waiting), firing timers."""
        if deadline_s > self._t:
            self._move_to(deadline_s)

    def advance(self, dt_s: float) -> None:
        """Move the time forward by ``dt_s`` >= 0 [s], firing timers."""
        dt = as_finite_float(dt_s, "dt_s", unit="s", nonnegative=True)
        self._move_to(self._t + dt)

    def __repr__(self) -> str:
        return f"SimClock(now={self._t:g})"


def make_clock(clock: object) -> Any:
    """``None``/``"real"`` -> :class:`RealClock`, ``"sim"`` -> :class:`SimClock`, or a clock."""
    if clock is None or clock == "real":
        return RealClock()
    if clock == "sim":
        return SimClock()
    if hasattr(clock, "now") and hasattr(clock, "sleep_until"):
        return clock
    raise SoftshapeError(
        f"clock = {clock!r}: expected 'real', 'sim' or an object with now() and sleep_until()"
    )
