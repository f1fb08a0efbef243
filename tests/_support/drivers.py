"""A recording in-memory pressure driver for the controller tests (test support)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from softshape.control.drivers import Ack, NullDriver

__all__ = ["RecordingDriver"]


@dataclass
class _Event:
    kind: str
    time_s: float
    pressures_pa: np.ndarray | None = field(default=None)


class RecordingDriver(NullDriver):
    """A :class:`~softshape.control.drivers.NullDriver` that keeps every command and event it
    received.

    Attributes
    ----------
    events : list of (kind, time_s, pressures_pa or None)
        ``kind`` is ``"set"``, ``"vent"`` or ``"close"``; ``time_s`` on ``clock``.

    Parameters
    ----------
    n_channels, max_pressure_pa, residual_pa
        As :class:`~softshape.control.drivers.NullDriver`.
    clock : clock, optional
        Time base of the events (an object with ``now()``); default ``time.perf_counter``.
        A driver with a ``clock`` attribute lends it to the controller that drives it.
    """

    def __init__(
        self,
        n_channels: int,
        *,
        max_pressure_pa: object,
        residual_pa: object = 0.0,
        clock: object = None,
    ):
        self._events: list[_Event] = []
        if clock is not None:
            self.clock = clock
        self._now = time.perf_counter if clock is None else clock.now  # type: ignore[attr-defined]
        super().__init__(n_channels, max_pressure_pa=max_pressure_pa, residual_pa=residual_pa)

    def set_pressures(self, pressures_pa: object) -> Ack:
        ack = super().set_pressures(pressures_pa)
        self._events.append(_Event("set", self._now(), np.array(ack.measured_pa)))
        return ack

    def vent(self) -> bool:
        ok = super().vent()
        if ok:
            self._events.append(_Event("vent", self._now()))
        return ok

    def close(self) -> None:
        was_closed = self.closed
        super().close()
        if not was_closed:
            self._events.append(_Event("close", self._now()))

    @property
    def events(self) -> list[tuple[str, float, np.ndarray | None]]:
        """Every event as ``(kind, time_s, pressures_pa or None)``, oldest first."""
        return [(e.kind, e.time_s, e.pressures_pa) for e in self._events]

    @property
    def commands_pa(self) -> np.ndarray:
        """Every pressure command received, shape ``(n_commands, n_channels)`` [Pa]."""
        rows = [e.pressures_pa for e in self._events if e.kind == "set"]
        if not rows:
            return np.zeros((0, self.n_channels))
        return np.stack(rows)  # type: ignore[arg-type]

    @property
    def vented(self) -> bool:
        """Whether :meth:`vent` was called at least once."""
        return self.n_vents > 0
