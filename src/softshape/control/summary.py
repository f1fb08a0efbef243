"""What a control run reports: the live status, the run summary, the stop exception."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._status import RunStatus
from .._validation import readonly

__all__ = [
    "ControlStopped",
    "LiveStatus",
    "RunCounters",
    "RunStatus",
    "RunSummary",
    "held_message",
]


@dataclass(frozen=True)
class LiveStatus:
    """What a status line shows, passed to ``on_status`` a few times per second.

    Attributes
    ----------
    time_s : float
        Time since the run started [s].
    phase : str
        ``"rampdown"``, ``"control"``, ``"rampend"``.
    cycles : int
    rate_hz : float
        Achieved rate since the previous status [Hz].
    worst_latency_s : float
        Largest cycle latency since the previous status [s].
    latency_max_s : float
        Largest cycle latency of the run so far [s].
    missed_deadlines : int
    sme_m : float
        Latest shape mean error (plant truth if known, else the sensor's) [m]; NaN if unknown.
    saturations : int
        Cycles with a bound clamp so far.
    """

    time_s: float
    phase: str
    cycles: int
    rate_hz: float
    worst_latency_s: float
    latency_max_s: float
    missed_deadlines: int
    sme_m: float
    saturations: int


@dataclass(frozen=True, eq=False)
class RunSummary:
    """Result of :meth:`Controller.run` (or :meth:`Controller.finish`).

    All times are on the controller's clock (simulated time under a simulated clock).

    Attributes
    ----------
    rate_hz : float
        Achieved cycle rate [Hz] (cycles per second of the controller's clock).
    latency_p50_s, latency_p99_s, latency_max_s : float
        Cycle latency (cycle start to command sent) percentiles and maximum [s].
    missed_deadlines : int
        Periods that ended without a command sent in them.
    sme_m : float
        Final shape mean error [m] (the last value during control; NaN if unknown).
    saturations : int
        Cycles in which a bound clamped the command.
    vented : bool
        Whether the chambers were vented (end of run or emergency).
    n_cycles : int
        Cycles run: ``n_control_cycles + rampdown_cycles + rampend_cycles``.
    sme_times_s, sme_history_m : ndarray
        The SME over time (trajectory time [s], from 0; SME [m]). A plant state solved, or a
        frame captured, before control started is the shape at the start: it is reported at
        0 s.
    sme_source : str
        ``"plant"`` (simulated truth), ``"sensor"`` (marker error) or ``"none"``.
    sme_sensor_m : float
        Final marker-error SME from the sensor [m] (NaN without a sensor).
    n_control_cycles, rampdown_cycles, rampend_cycles : int
        Cycles in control (along the trajectory), in the ramp-down of a residual pressure at
        the start, and in the ramp-down at the end (``end="ramp"``).
    slew_limited, held_cycles, driver_timeouts, measurements : int
        Cycles limited by the slew rate, holding on an invalid target, with an unacknowledged
        command; sensor measurements used.
    duration_s : float
        Run time on the controller's clock [s].
    stop_reason : str
        ``"completed"``, ``"watchdog: ..."``, ``"driver: ..."``, ``"signal SIGINT"``,
        ``"signal SIGTERM"``, ``"stopped"`` (:meth:`Controller.request_stop`) or
        ``"exception: ..."``.
    success : bool
        Completed without an emergency and without holding on an invalid target
        (``status == RunStatus.COMPLETED``).
    messages : tuple of str
    log_path : str or None
    final_command_pa : ndarray, shape (n_chambers,)
    status : RunStatus
        How the run ended (the codes are in :class:`~softshape._status.RunStatus`).
    message : str
        Why, in words: the stop reason, and for ``TARGETS_HELD`` how many targets were held.
    """

    rate_hz: float
    latency_p50_s: float
    latency_p99_s: float
    latency_max_s: float
    missed_deadlines: int
    sme_m: float
    saturations: int
    vented: bool
    n_cycles: int
    sme_times_s: np.ndarray = field(repr=False)
    sme_history_m: np.ndarray = field(repr=False)
    sme_source: str = "none"
    sme_sensor_m: float = math.nan
    n_control_cycles: int = 0
    rampdown_cycles: int = 0
    rampend_cycles: int = 0
    slew_limited: int = 0
    held_cycles: int = 0
    driver_timeouts: int = 0
    measurements: int = 0
    duration_s: float = 0.0
    stop_reason: str = "completed"
    success: bool = True
    messages: tuple[str, ...] = ()
    log_path: str | None = None
    final_command_pa: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    status: RunStatus = RunStatus.COMPLETED
    message: str = "completed"

    def to_dict(self) -> dict[str, Any]:
        """The summary as JSON-ready values (SI units)."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "rate_hz": num(self.rate_hz),
            "latency_p50_s": num(self.latency_p50_s),
            "latency_p99_s": num(self.latency_p99_s),
            "latency_max_s": num(self.latency_max_s),
            "missed_deadlines": int(self.missed_deadlines),
            "sme_m": num(self.sme_m),
            "saturations": int(self.saturations),
            "vented": bool(self.vented),
            "n_cycles": int(self.n_cycles),
            "sme_source": self.sme_source,
            "sme_sensor_m": num(self.sme_sensor_m),
            "sme_over_time": {
                "time_s": [float(t) for t in self.sme_times_s],
                "sme_m": [num(v) for v in self.sme_history_m],
            },
            "n_control_cycles": int(self.n_control_cycles),
            "rampdown_cycles": int(self.rampdown_cycles),
            "rampend_cycles": int(self.rampend_cycles),
            "slew_limited": int(self.slew_limited),
            "held_cycles": int(self.held_cycles),
            "driver_timeouts": int(self.driver_timeouts),
            "measurements": int(self.measurements),
            "duration_s": float(self.duration_s),
            "stop_reason": self.stop_reason,
            "success": bool(self.success),
            "status": int(self.status),
            "status_name": self.status.name,
            "message": self.message,
            "messages": list(self.messages),
            "log_path": self.log_path,
            "final_command_pa": [float(v) for v in self.final_command_pa],
        }


@dataclass(eq=False)
class RunCounters:
    """What a session counts, cycle by cycle (mutable, owned by the controller's loop).

    Attributes
    ----------
    cycle, missed, saturations, slew_limited, held, timeouts, measurements : int
        Cycles run; missed deadlines; cycles clamped by a bound, limited by the slew rate,
        holding on an invalid target, with an unacknowledged command; measurements used.
    rampdown, control, rampend : int
        Cycles in the residual ramp-down, in control and in the end ramp.
    latency_s : list of float
        Latency of every cycle [s].
    sme_times_s, sme_m : list of float
        The SME over time (trajectory time [s], SME [m]).
    t_first_s, t_last_s : float or None
        Clock time of the first and of the latest cycle [s].
    """

    cycle: int = 0
    missed: int = 0
    saturations: int = 0
    slew_limited: int = 0
    held: int = 0
    timeouts: int = 0
    measurements: int = 0
    rampdown: int = 0
    control: int = 0
    rampend: int = 0
    latency_s: list[float] = field(default_factory=list)
    sme_times_s: list[float] = field(default_factory=list)
    sme_m: list[float] = field(default_factory=list)
    t_first_s: float | None = None
    t_last_s: float = math.nan

    def summary_fields(self) -> dict[str, Any]:
        """The :class:`RunSummary` fields that come from the counts: rate, latency
        statistics, cycle counts, SME history."""
        lat = np.asarray(self.latency_s, dtype=np.float64)
        n = max(len(lat), int(self.cycle))  # cycles started, for the rate
        t0, t1 = self.t_first_s, self.t_last_s
        span = math.nan if t0 is None else t1 - t0
        rate = (n - 1) / span if n > 1 and span > 0 else math.nan
        return {
            "rate_hz": float(rate),
            "latency_p50_s": float(np.percentile(lat, 50)) if lat.size else math.nan,
            "latency_p99_s": float(np.percentile(lat, 99)) if lat.size else math.nan,
            "latency_max_s": float(lat.max()) if lat.size else math.nan,
            "missed_deadlines": int(self.missed),
            "saturations": int(self.saturations),
            "n_cycles": int(self.control + self.rampdown + self.rampend),
            # a plant solved or a frame captured before control started shows the start shape
            "sme_times_s": readonly(np.maximum(np.asarray(self.sme_times_s, dtype=float), 0.0)),
            "sme_history_m": readonly(self.sme_m),
            "n_control_cycles": int(self.control),
            "rampdown_cycles": int(self.rampdown),
            "rampend_cycles": int(self.rampend),
            "slew_limited": int(self.slew_limited),
            "held_cycles": int(self.held),
            "driver_timeouts": int(self.timeouts),
            "measurements": int(self.measurements),
        }

    def outcome(self, status: RunStatus, reason: str, plan: Any) -> tuple[RunStatus, str]:
        """The run's status and message: a run that reached its end (``COMPLETED``) but held
        its command on invalid targets is ``TARGETS_HELD``, its message saying how many."""
        if status != RunStatus.COMPLETED or not self.held:
            return status, reason
        msg = held_message(plan, held_cycles=self.held, control_cycles=self.control)
        return RunStatus.TARGETS_HELD, msg


def held_message(plan: Any, *, held_cycles: int, control_cycles: int) -> str:
    """The message of a run that held its command on invalid targets (``TARGETS_HELD``).

    Parameters
    ----------
    plan : FeedForwardPlan
        The run's plan (its ``valid`` nodes, their ``keyframe`` and times).
    held_cycles, control_cycles : int
        Control cycles that held the last safe command, and all control cycles.

    Returns
    -------
    str
        ``"completed, but held the last safe command for 1000 of 1000 control cycles: 2 of 2
        keyframes are invalid targets (...)"``.
    """
    times = np.asarray(plan.times_s, dtype=np.float64)
    kf = np.asarray(plan.keyframe, dtype=int)
    bad = ~np.asarray(plan.valid, dtype=bool)
    at_key = times == np.asarray(plan.trajectory.times_s, dtype=np.float64)[kf]
    n_key = int(np.count_nonzero(bad & at_key))
    n_between = int(np.count_nonzero(bad & ~at_key))
    parts = [f"{n_key} of {plan.trajectory.n_keyframes} keyframe(s)"]
    if n_between:
        parts.append(f"{n_between} interpolated node(s) between keyframes")
    return (
        f"completed, but held the last safe command for {held_cycles} of {control_cycles} "
        f"control cycles: {' and '.join(parts)} of the plan are invalid targets (out of reach "
        "within the pressure bounds, non-finite or rejected by the inverse; the messages say "
        "which and why)"
    )


class ControlStopped(Exception):
    """Raised by :meth:`Controller.step` when the session ends (``reason`` says why, ``status``
    how); the chambers have been vented unless the run ended with ``end="hold"``."""

    def __init__(self, reason: str, status: RunStatus = RunStatus.COMPLETED) -> None:
        super().__init__(reason)
        self.reason = reason
        self.status = status


class StatusTicker:
    """Feeds ``on_status`` with a :class:`LiveStatus` every ``1 / status_hz`` of the clock.

    Parameters
    ----------
    on_status : callable or None
    status_hz : float
        Status rate [Hz].
    now : float
        Clock time at the start [s].
    """

    def __init__(self, on_status: Any, status_hz: float, now: float) -> None:
        self._cb = on_status
        self._every = 1.0 / status_hz
        self._next = now + self._every
        self._t = now
        self._cycles = 0
        self._worst = 0.0
        self.latency_max_s = 0.0

    def cycle(self, now: float, latency_s: float, state: Any) -> None:
        """Account for one cycle; call ``on_status`` when due (``state()`` -> the fields
        ``time_s, phase, cycles, missed_deadlines, sme_m, saturations`` as a dict)."""
        self._worst = max(self._worst, latency_s)
        self.latency_max_s = max(self.latency_max_s, latency_s)
        self._cycles += 1
        if self._cb is None or now < self._next:
            return
        dt = now - self._t
        self._cb(
            LiveStatus(
                rate_hz=self._cycles / dt if dt > 0 else math.nan,
                worst_latency_s=self._worst,
                latency_max_s=self.latency_max_s,
                **state(),
            )
        )
        self._next = now + self._every
        self._t, self._cycles, self._worst = now, 0, 0.0
