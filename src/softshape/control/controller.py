"""The real-time shape controller: feed-forward from the inverse model, integral correction
from a shape sensor, pressure limits, and the safety machinery around the loop.

Design
------
**Feed-forward, precomputed.** The inverse of a new target given as points costs 0.2 ms
(fea-2) to 0.5 ms (cbha) through the section end poses (the default ``target_fit="poses"``:
building the PH spline, then ``robot.inverse(spline, evaluate=False)``) and 2-5 ms with a PH
fit of the points, measured warm on the project's machine; a cycle that only interpolates
takes about 0.04 ms. An inverse per cycle would multiply the latency by 5 to 10 and put
its p99 near the 1 ms budget of a 2 ms cycle (code woken from a sleep runs about twice as slow
as in a warm benchmark). So the inverse is never computed in the cycle:
:meth:`Controller.plan` computes the feed-forward pressures at every keyframe of the trajectory
and at ``ff_substeps`` intermediate times between two keyframes (targets interpolated there,
as the trajectory interpolates them), before the loop starts. Each cycle interpolates those
pressures linearly in time. With the default 4 substeps, along the demonstration trajectories,
the interpolated pressures differ from the exact inverse of the interpolated target by at most
0.03 % of the maximum pressure (fea-2); for the CBHA by 2.5 %, almost all of it along the
pressure combinations that make no moment (the section moments differ by 0.03 % of their
maximum). The integral action removes the rest
when a sensor is present.

**Integral action through the rod Jacobian.** With a sensor, every new measurement (markers at
known arc lengths ``s_j``) updates a pressure offset ``z``::

    z <- z + ki * dt * G (x_target(s_j) - x_measured(s_j))

with ``dt`` the time since the previous measurement and ``G`` a damped, range-scaled
pseudo-inverse of the rod model's shape Jacobian ``J = d x(s_j) / d P`` at the feed-forward
pressures of the nearest plan node (computed in :meth:`Controller.plan`; recomputed on the fly
for the visible subset when markers are occluded). The command is ``P_ff(t) + z``. For sections
whose chambers can cancel each other (the CBHA's three bellows at 120 degrees: pressures
``(1, 1, 1)`` make no moment), a negative request on one chamber is shifted along that
null-space direction until every chamber is at or above its lower bound (the moment is
unchanged). Anti-windup: after each update the part of ``z`` that would push the command beyond
a bound is removed (a clamping integrator), so ``z`` never winds up while saturated.

**Limits.** Every command is clamped to ``[min, max]`` of each chamber (the robot's and the
driver's bounds) and then slew-limited: no channel changes by more than ``slew_pa_s / rate_hz``
from one command to the next. A target that is not finite, that the inverse rejects (far from
the base, wrong shape...) or whose curvature is out of reach within the bounds makes the plan
node invalid: while the trajectory is at or next to an invalid node the controller **holds its
last command** (flag ``hold``) and freezes the integral; :attr:`FeedForwardPlan.messages` and
:attr:`RunSummary.messages` say why.

**Safety.**

- *Watchdog* (``watchdog_s``, default 0.1 s): a thread checks that the loop's heartbeat (set at
  every cycle start and after every driver call) is younger than ``watchdog_s``; otherwise it
  takes the driver (a lock shared with the loop) and vents every chamber; the loop then stops
  without sending another command. The driver stops acknowledging: a ``DriverTimeout`` is
  tolerated (the next cycle sends again) as long as the last acknowledgement is younger than
  ``watchdog_s``, then the controller vents and stops; any other ``DriverError`` (fault,
  protocol error, closed) vents and stops at once.
  A stall inside native code that holds the GIL cannot be seen by a thread: the device's own
  watchdog (``docs/hardware.md``, section 1.7) covers that case.
- *Signals and exceptions*: during :meth:`Controller.run` (in the main thread) SIGINT and
  SIGTERM stop the loop at the next cycle, vent, and :meth:`~Controller.run` returns a summary
  whose ``stop_reason`` names the signal; an exception in the loop vents, logs and is
  re-raised.
- *Residual pressure*: at start the controller reads the chambers; above
  ``residual_tolerance_pa`` it ramps every chamber down to 0 at the slew limit (phase
  ``rampdown``) before control starts.
- *End of run* (``end=``): ``"ramp"`` (default) ramps down at the slew limit and vents,
  ``"vent"`` vents at once, ``"hold"`` keeps the last command.

**Log.** One CSV row per cycle, written and flushed to the operating system after the command
was sent (so it survives a crash of the process, even ``kill -9``): ``cycle, time_s (since the
run started), traj_s (trajectory time), phase, cmd_<chamber>_pa..., meas_<chamber>_pa...,
latency_s, rtt_s, sme_m (from the sensor), sme_true_m (from a simulated plant), flags``
(``|``-separated: ``meas`` new measurement, ``sat`` bound clamp, ``slew`` slew limit,
``hold`` invalid target, ``timeout`` unacknowledged command, ``miss`` missed deadline,
``vent``, ``stop``, ``error``).

**Timing.** 500 Hz is a 2 ms period: the loop sleeps until 0.3 ms before the deadline and spins
on ``time.perf_counter`` (:class:`~softshape.control.simulated.RealClock`). The cycle latency is
the time from the cycle start to the return of ``driver.set_pressures`` (for the serial driver
that includes the acknowledgement). A deadline is missed when a period ends without a command
sent in it; the loop then resynchronises on the next period (no burst of catch-up cycles).
"""

from __future__ import annotations

import gc
import math
import os
import signal
import threading
import time
import warnings
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float
from .clock import make_clock
from .drivers import DriverError, DriverTimeout
from .safety import (
    Watchdog,
    arm_watchdog,
    install_stop_signals,
    restore_scheduler,
    restore_signals,
    set_realtime_priority,
)
from .simulated import SimulatedRobot
from .trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..robots.robot import Robot

__all__ = [
    "LOG_FLAGS",
    "ControlStopped",
    "Controller",
    "FeedForwardPlan",
    "LiveStatus",
    "RunSummary",
    "read_log",
]

LOG_FLAGS = ("meas", "sat", "slew", "hold", "timeout", "miss", "vent", "stop", "error")
"""Flags of the log's ``flags`` column."""

_N_SME = 21  # points of the SME evaluation (uniform in arc length)
_SME_TRUE_EVERY_S = 0.05  # interval of the plant-truth SME (simulated drivers) [s]
_DT_MEAS_MAX = 0.1  # largest integration step of one measurement [s]


# ------------------------------------------------------------------------------------------
# results
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FeedForwardPlan:
    """Feed-forward pressures of a trajectory on a grid of times (:meth:`Controller.plan`).

    Attributes
    ----------
    trajectory : Trajectory
    times_s : ndarray, shape (G,)
        Node times [s] (keyframes and intermediate times), non-decreasing.
    pressures_pa : ndarray, shape (G, n_chambers)
        Feed-forward pressures [Pa]; NaN at invalid nodes.
    valid : ndarray of bool, shape (G,)
        Whether a node's target was accepted.
    saturated : ndarray of bool, shape (G, n_chambers)
        Chambers at a bound in the feed-forward.
    keyframe : ndarray of int, shape (G,)
        Keyframe index of the segment each node belongs to (0-based).
    messages : tuple of str
        Why nodes were rejected (and other remarks).
    method : str
        Inverse method.
    sensor_arc_lengths_m : ndarray, shape (m,)
        Marker arc lengths the Jacobians are for (empty without a sensor).
    sensor_targets_m : ndarray, shape (G, m, 3)
        Target at the marker arc lengths at every node [m].
    jacobians : ndarray, shape (G, 3 m, n_chambers) or None
        Rod-model shape Jacobians at the markers [m/Pa] (NaN where unavailable).
    gains : ndarray, shape (G, n_chambers, 3 m) or None
        Their damped, range-scaled pseudo-inverses [Pa/m].
    sme_arc_lengths_m : ndarray, shape (21,)
        Arc lengths of the SME evaluation [m].
    sme_targets_m : ndarray, shape (G, 21, 3)
        Target at those arc lengths at every node [m].
    inverse_times_s : ndarray, shape (G,)
        Wall time of each node's inverse [s].
    setup_time_s : float
        Wall time of the whole plan [s].
    """

    trajectory: Trajectory
    times_s: np.ndarray
    pressures_pa: np.ndarray
    valid: np.ndarray
    saturated: np.ndarray
    keyframe: np.ndarray
    messages: tuple[str, ...]
    method: str
    sensor_arc_lengths_m: np.ndarray
    sensor_targets_m: np.ndarray
    jacobians: np.ndarray | None
    gains: np.ndarray | None
    sme_arc_lengths_m: np.ndarray
    sme_targets_m: np.ndarray
    inverse_times_s: np.ndarray
    setup_time_s: float
    _times_list: list = field(default_factory=list, repr=False)

    @property
    def n_nodes(self) -> int:
        """Number of nodes ``G``."""
        return int(self.times_s.size)

    @property
    def n_invalid(self) -> int:
        """Number of rejected nodes."""
        return int(np.count_nonzero(~self.valid))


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
        Cycles run (every phase).
    sme_times_s, sme_history_m : ndarray
        The SME over time (trajectory time [s], SME [m]).
    sme_source : str
        ``"plant"`` (simulated truth), ``"sensor"`` (marker error) or ``"none"``.
    sme_sensor_m : float
        Final marker-error SME from the sensor [m] (NaN without a sensor).
    n_control_cycles, rampdown_cycles : int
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
        Completed without an emergency.
    messages : tuple of str
    log_path : str or None
    final_command_pa : ndarray, shape (n_chambers,)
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
            "slew_limited": int(self.slew_limited),
            "held_cycles": int(self.held_cycles),
            "driver_timeouts": int(self.driver_timeouts),
            "measurements": int(self.measurements),
            "duration_s": float(self.duration_s),
            "stop_reason": self.stop_reason,
            "success": bool(self.success),
            "messages": list(self.messages),
            "log_path": self.log_path,
            "final_command_pa": [float(v) for v in self.final_command_pa],
        }


class ControlStopped(Exception):
    """Raised by :meth:`Controller.step` when the session ends (``reason`` says why); the
    chambers have been vented unless the run ended with ``end="hold"``."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------
def _index_weights(s: np.ndarray, L: float, M: int) -> np.ndarray:
    """Matrix ``W (len(s), M)``: target(s) = W @ points, with point i at s = L i / (M - 1)."""
    x = np.clip(np.asarray(s, dtype=np.float64) / L, 0.0, 1.0) * (M - 1)
    i0 = np.minimum(np.floor(x).astype(int), M - 2)
    f = x - i0
    W = np.zeros((x.size, M))
    W[np.arange(x.size), i0] = 1.0 - f
    W[np.arange(x.size), i0 + 1] += f
    return W


def _quadratic_at(p: np.ndarray, u: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and derivative at local index ``u`` of the quadratic through ``p[0..2]``
    (points at indices 0, 1, 2, spacing ``h``)."""
    a0, a1, a2 = p
    b1 = a1 - a0
    b2 = a2 - 2.0 * a1 + a0
    pos = a0 + u * b1 + 0.5 * u * (u - 1.0) * b2
    der = (b1 + (u - 0.5) * b2) / h
    return pos, der


def _damped_pinv(J: np.ndarray, span: np.ndarray, damping: float) -> np.ndarray:
    """``S (J S)^+`` with Tikhonov damping ``damping * sigma_max`` (``S = diag(span)``)."""
    Js = J * span[None, :]
    U, S, Vt = np.linalg.svd(Js, full_matrices=False)
    if S.size == 0 or not S[0] > 0:
        return np.zeros((J.shape[1], J.shape[0]))
    lam = damping * S[0]
    sinv = S / (S * S + lam * lam)
    return span[:, None] * ((Vt.T * sinv) @ U.T)


def _null_directions(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per section: (chamber indices, positive null-space direction) when the chambers'
    moments can cancel (e.g. three bellows at 120 degrees)."""
    out = []
    for k in range(robot.n_sections):
        idx = np.array(robot.chambers_of_section(k), dtype=int)
        if idx.size < 2:
            continue
        D = np.array(
            [robot.chambers[i].psi_m3 * robot.chambers[i].moment_direction[:2] for i in idx]
        ).T  # (2, n)
        _, sv, vt = np.linalg.svd(D, full_matrices=True)
        rank = int(np.sum(sv > 1e-12 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
        null = vt[rank:]
        if null.shape[0] != 1:
            continue
        v = null[0]
        if np.all(v < 0):
            v = -v
        if np.all(v > 1e-9):
            out.append((idx, v / np.max(v)))
    return out


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a controller log CSV into columns (numbers as float arrays, text as str arrays)."""
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise SoftshapeError(f"{path}: empty log")
    head, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, h in enumerate(head):
        col = [r[j] if j < len(r) else "" for r in body]
        if h in ("phase", "flags"):
            out[h] = np.array(col, dtype=str)
        else:
            out[h] = np.array([float(v) if v else math.nan for v in col])
    return out


class _CsvLog:
    """Incremental CSV writer: every row is flushed to the OS when written."""

    def __init__(self, path: str | Path, columns: list[str], n: int) -> None:
        self.path = Path(path)
        self._fh = open(self.path, "w", encoding="utf-8", newline="")
        self._fh.write(",".join(columns) + "\n")
        self._fh.flush()
        self._fmt = "%d,%.6f,%.6f,%s," + ",".join(["%.1f"] * (2 * n)) + ",%.4e,%.4e,%.5e,%.5e,%s\n"

    def row(self, values: tuple) -> None:
        self._fh.write(self._fmt % values)
        self._fh.flush()

    def close(self) -> None:
        if self._fh.closed:
            return
        try:
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except (OSError, ValueError):
            pass
        self._fh.close()


# ------------------------------------------------------------------------------------------
# controller
# ------------------------------------------------------------------------------------------
class Controller:
    """Shape controller of a pressure-driven soft robot (module docstring for the design).

    Parameters
    ----------
    robot : Robot
        The model.
    driver : PressureDriver
        The regulators (:class:`~softshape.control.simulated.SimulatedRobot`,
        :class:`~softshape.control.serial_driver.SerialDriver`, ...); one channel per chamber.
    rate_hz : float
        Control rate [Hz] (default 500).
    method : {"ph-eb", "ph-eb-paper", "optimal"}
        Inverse method of the feed-forward (``"optimal"`` evaluates the rod model: slow plan).
    loads : Loads, optional
        Loads of the model; ``None``: the robot's own weight (as :func:`softshape.inverse`).
    sensor : ShapeSensor, optional
        Shape sensor for the integral action; ``None``: open loop.
    slew_pa_s : float or array_like, shape (n_chambers,)
        Largest pressure rate of change per chamber [Pa/s] (default 500 kPa/s).
    ki : float
        Integral gain [1/s] (default 10; 0 disables the correction).
    watchdog_s : float
        Stall / no-acknowledgement deadline [s] (default 0.1 s, at least two periods).
    ff_substeps : int
        Intermediate feed-forward nodes between two keyframes (default 4).
    damping : float
        Relative Tikhonov damping of the Jacobian pseudo-inverse (default 0.02).
    residual_tolerance_pa : float
        Residual pressure above which the start ramps down first [Pa] (default 1 kPa).
    target_fit : {"poses", "fit"}
        How a target given as points becomes the PH spline of the inverse: ``"poses"``
        (default) joins the target's section end poses with PH quintics of the section lengths
        (:meth:`PHSpline.g1_chain`, as the PH-EB forward model does: the section mean
        curvatures the inverse needs depend on the end tangents only, for planar robots
        exactly); ``"fit"`` lets :func:`softshape.inverse` fit all the points (``fit_ph``):
        slower to plan, less sensitive to noisy target points.
    clock : clock, optional
        Time base; default the driver's ``clock`` attribute if it has one (a simulated robot),
        else :class:`~softshape.control.simulated.RealClock`.
    """

    def __init__(
        self,
        robot: Robot,
        driver: Any,
        *,
        rate_hz: float = 500.0,
        method: str = "ph-eb",
        loads: Loads | None = None,
        sensor: Any = None,
        slew_pa_s: object = 500e3,
        ki: float = 10.0,
        watchdog_s: float = 0.1,
        ff_substeps: int = 4,
        damping: float = 0.02,
        residual_tolerance_pa: float = 1e3,
        target_fit: str = "poses",
        clock: Any = None,
    ) -> None:
        from ..models.forward import resolve_loads, rod_spec
        from ..models.inverse import METHODS

        self.robot = robot
        self.driver = driver
        for attr in ("set_pressures", "read_pressures", "vent", "n_channels", "max_pressure_pa"):
            if not hasattr(driver, attr):
                raise SoftshapeError(
                    f"driver = {type(driver).__name__}: not a PressureDriver (no {attr!r})"
                )
        nc = robot.n_chambers
        if int(driver.n_channels) != nc:
            raise SoftshapeError(
                f"driver has {driver.n_channels} channel(s), robot {robot.name!r} has {nc} "
                "chamber(s): expected one channel per chamber"
            )
        self.n = nc
        self.rate_hz = as_finite_float(rate_hz, "rate_hz", unit="Hz", positive=True)
        if self.rate_hz > 20e3:
            raise SoftshapeError(f"rate_hz = {rate_hz} Hz: expected at most 20 kHz")
        self.period_s = 1.0 / self.rate_hz
        if method not in METHODS:
            raise SoftshapeError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
        self.method = method
        self.loads = resolve_loads(robot, loads)
        self._spec = rod_spec(robot)
        if sensor is not None and not (
            hasattr(sensor, "read") and hasattr(sensor, "arc_lengths_m")
        ):
            raise SoftshapeError(
                f"sensor = {type(sensor).__name__}: not a ShapeSensor (needs read() and "
                "arc_lengths_m)"
            )
        self.sensor = sensor
        sl = as_array(slew_pa_s, "slew_pa_s", unit="Pa/s")
        sl = np.full(nc, float(sl)) if sl.ndim == 0 else np.array(sl, dtype=np.float64)
        if sl.shape != (nc,) or np.any(sl <= 0):
            raise SoftshapeError(
                f"slew_pa_s [Pa/s] = {slew_pa_s!r}: expected positive value(s), scalar or ({nc},)"
            )
        self.slew_pa_s = sl
        self._slew_step = sl / self.rate_hz
        self.ki = as_finite_float(ki, "ki", unit="1/s", nonnegative=True)
        self.watchdog_s = as_finite_float(watchdog_s, "watchdog_s", unit="s", positive=True)
        if self.watchdog_s < 2.0 * self.period_s:
            raise SoftshapeError(
                f"watchdog_s = {watchdog_s} s: expected at least two control periods "
                f"({2e3 * self.period_s:.3g} ms at {self.rate_hz:g} Hz)"
            )
        if isinstance(ff_substeps, bool) or not isinstance(ff_substeps, int) or ff_substeps < 0:
            raise SoftshapeError(f"ff_substeps = {ff_substeps!r}: expected an integer >= 0")
        self.ff_substeps = ff_substeps
        self.damping = as_finite_float(damping, "damping", nonnegative=True)
        self.residual_tolerance_pa = as_finite_float(
            residual_tolerance_pa, "residual_tolerance_pa", unit="Pa", nonnegative=True
        )
        if target_fit not in ("poses", "fit"):
            raise SoftshapeError(f"target_fit = {target_fit!r}: expected 'poses' or 'fit'")
        self.target_fit = target_fit
        self.clock = make_clock(clock if clock is not None else getattr(driver, "clock", None))
        if sensor is not None and hasattr(sensor, "bind_clock"):
            sensor.bind_clock(self.clock)
        bounds = np.array(robot.pressure_bounds_pa)
        dmax = np.asarray(driver.max_pressure_pa, dtype=np.float64)
        self.lo = bounds[:, 0].copy()
        self.hi = np.minimum(bounds[:, 1], dmax)
        if np.any(self.hi < self.lo):
            i = int(np.flatnonzero(self.hi < self.lo)[0])
            raise SoftshapeError(
                f"chamber {robot.chambers[i].name}: the driver's maximum {dmax[i]:.6g} Pa is "
                f"below the chamber's minimum {self.lo[i]:.6g} Pa"
            )
        self._span = np.maximum(self.hi - self.lo, 1.0)
        self._null = _null_directions(robot)
        self._has_truth = isinstance(driver, SimulatedRobot)
        # re-entrant: on a simulated clock the watchdog fires on the loop's thread, possibly
        # inside a driver call (a driver that moves the clock)
        self._lock = threading.RLock()
        self._stop_requested = False
        self._session = False
        self.last_plan: FeedForwardPlan | None = None

    # -------------------------------------------------------------------------- planning
    def plan(self, target: object) -> FeedForwardPlan:
        """Feed-forward pressures (and sensor Jacobians) of a target or trajectory.

        Parameters
        ----------
        target : Trajectory, FeedForwardPlan, PHSpline, Shape or array_like (N, 3)
            A trajectory, or one target shape (points in the world frame [m]).

        Returns
        -------
        FeedForwardPlan
            Invalid nodes are reported, never raised: non-finite, rejected or unreachable
            targets make the controller hold its last command there.
        """
        if isinstance(target, FeedForwardPlan):
            return target
        t_setup = time.perf_counter()
        traj = target if isinstance(target, Trajectory) else self._as_trajectory(target)
        from ..curves import CurveWarning
        from ..mechanics.rod import solve_statics
        from ..models.inverse import inverse

        robot = self.robot
        nc = self.n
        L = robot.length_m
        # nodes
        times: list[float] = []
        pts: list[np.ndarray] = []
        kf: list[int] = []
        T = traj.times_s
        for k in range(traj.n_keyframes):
            times.append(float(T[k]))
            pts.append(np.array(traj.points_m[k]))
            kf.append(k)
            if k + 1 < traj.n_keyframes and T[k + 1] > T[k]:
                for j in range(1, self.ff_substeps + 1):
                    f = j / (self.ff_substeps + 1)
                    times.append(float(T[k] + f * (T[k + 1] - T[k])))
                    pts.append(traj.blend(k, k + 1, f))
                    kf.append(k)
        G = len(times)
        P = np.full((G, nc), np.nan)
        valid = np.zeros(G, dtype=bool)
        sat = np.zeros((G, nc), dtype=bool)
        inv_t = np.zeros(G)
        messages: list[str] = []
        evaluate = self.method == "optimal"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CurveWarning)
            for g in range(G):
                where = f"keyframe {kf[g] + 1}" + (
                    f" at t = {times[g]:g} s"
                    if g == 0 or kf[g] != kf[g - 1] or times[g] == T[kf[g]]
                    else f" (interpolated, t = {times[g]:g} s)"
                )
                x = pts[g]
                if not np.all(np.isfinite(x)):
                    messages.append(f"{where}: target has non-finite values; held")
                    continue
                t0 = time.perf_counter()
                try:
                    tgt = self._pose_spline(x) if self.target_fit == "poses" else x
                    res = inverse(
                        robot,
                        tgt,
                        loads=self.loads,
                        method=self.method,
                        allow_short=True,
                        evaluate=evaluate,
                    )
                except (SoftshapeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                    inv_t[g] = time.perf_counter() - t0
                    messages.append(f"{where}: target rejected ({exc}); held")
                    continue
                inv_t[g] = time.perf_counter() - t0
                p = np.asarray(res.pressures_pa, dtype=np.float64)
                if p.shape != (nc,) or not np.all(np.isfinite(p)):
                    messages.append(f"{where}: the inverse gave no finite pressures; held")
                    continue
                if not res.success and res.status in (1, 2):
                    messages.append(f"{where}: {res.message}; held")
                    continue
                if not res.success:
                    messages.append(f"{where}: {res.message}")
                if np.any(p < self.lo - 1e-6) or np.any(p > self.hi + 1e-6):
                    messages.append(
                        f"{where}: feed-forward {np.round(p / 1e3, 3).tolist()} kPa outside the "
                        "driver's bounds; held"
                    )
                    continue
                P[g] = np.clip(p, self.lo, self.hi)
                sat[g] = np.asarray(res.saturated, dtype=bool)
                valid[g] = True
        # targets at the sensor markers and the SME points
        M = traj.n_points
        s_sme = np.linspace(0.0, L, _N_SME)
        W_sme = _index_weights(s_sme, L, M)
        sme_t = np.einsum("sm,gmd->gsd", W_sme, np.stack(pts))
        if self.sensor is not None:
            s_sen = np.asarray(self.sensor.arc_lengths_m, dtype=np.float64).reshape(-1)
        else:
            s_sen = np.zeros(0)
        W_sen = _index_weights(s_sen, L, M) if s_sen.size else np.zeros((0, M))
        sen_t = np.einsum("sm,gmd->gsd", W_sen, np.stack(pts))
        jac = gains = None
        if self.sensor is not None and s_sen.size:
            m3 = 3 * s_sen.size
            jac = np.full((G, m3, nc), np.nan)
            gains = np.zeros((G, nc, m3))
            prev = None
            for g in range(G):
                if not valid[g]:
                    continue
                sol = solve_statics(self._spec, P[g], self.loads, initial=prev, jacobian=True)
                if not sol.success:
                    messages.append(
                        f"node at t = {times[g]:g} s: rod solve for the Jacobian failed "
                        f"({sol.message}); no integral action there"
                    )
                    continue
                prev = sol
                J = np.asarray(sol.shape_jacobian(s_sen)).reshape(m3, nc)
                jac[g] = J
                gains[g] = _damped_pinv(J, self._span, self.damping)
        plan = FeedForwardPlan(
            trajectory=traj,
            times_s=_ro(np.asarray(times)),
            pressures_pa=_ro(P),
            valid=_ro_bool(valid),
            saturated=_ro_bool(sat),
            keyframe=np.asarray(kf, dtype=int),
            messages=tuple(messages),
            method=self.method,
            sensor_arc_lengths_m=_ro(s_sen),
            sensor_targets_m=_ro(sen_t),
            jacobians=None if jac is None else _ro(jac),
            gains=None if gains is None else _ro(gains),
            sme_arc_lengths_m=_ro(s_sme),
            sme_targets_m=_ro(sme_t),
            inverse_times_s=_ro(inv_t),
            setup_time_s=time.perf_counter() - t_setup,
            _times_list=list(times),
        )
        self.last_plan = plan
        return plan

    def _pose_spline(self, x: np.ndarray) -> Any:
        """PH spline of the robot's section lengths through the target's section end poses.

        ``x``: target points ``(M, 3)``, point ``i`` at arc length ``L i / (M - 1)``. At every
        section end the position and the tangent come from the quadratics through the three
        nearest points on each side (one-sided, so that the curvature jump at a section end
        does not bias them), averaged; at the tip from the last three points; the base pose is
        the robot's. Projected on the bending plane for planar robots. Raises
        ``SoftshapeError`` for a target that does not start at the base or whose poses no PH
        quintic of the section length can join.
        """
        from ..curves import PHSpline

        robot = self.robot
        L = robot.length_m
        M = x.shape[0]
        base = np.asarray(robot.base_position_m)
        gap = float(np.linalg.norm(x[0] - base))
        if gap > 0.05 * L:
            raise SoftshapeError(
                f"target starts {gap * 1e3:.3f} mm from the robot's base: expected points "
                "from the base towards the tip (world frame, m)"
            )
        if M < 7:
            raise SoftshapeError(f"target has {M} points: expected at least 7")
        h = L / (M - 1)
        br = np.asarray(robot.section_breaks_m)
        pos = np.empty((br.size, 3))
        tan = np.empty((br.size, 3))
        pos[0] = base
        tan[0] = robot.base_tangent
        for k in range(1, br.size):
            u = min(br[k] / h, M - 1.0)  # fractional index
            ests = []
            i_left = min(math.floor(u + 1e-9), M - 1)
            if i_left >= 2:
                ests.append(_quadratic_at(x[i_left - 2 : i_left + 1], u - (i_left - 2), h))
            if k < br.size - 1 and i_left + 3 <= M - 1:
                ests.append(_quadratic_at(x[i_left + 1 : i_left + 4], u - (i_left + 1), h))
            dn = [float(np.linalg.norm(e[1])) for e in ests]
            if not all(d > 1e-9 for d in dn):
                raise SoftshapeError(
                    f"target has no tangent at the end of section {k} (repeated points)"
                )
            pos[k] = np.mean([e[0] for e in ests], axis=0)
            tan[k] = np.mean([e[1] / d for e, d in zip(ests, dn, strict=True)], axis=0)
        nrm = robot.bending_plane_normal
        if nrm is not None:
            nv = np.asarray(nrm)
            pos = pos - np.outer((pos - base) @ nv, nv)
            tan = tan - np.outer(tan @ nv, nv)
        norms = np.linalg.norm(tan, axis=1)
        if not np.all(norms > 1e-9):
            raise SoftshapeError("target has a degenerate tangent (repeated points)")
        return PHSpline.g1_chain(
            pos,
            tan / norms[:, None],
            robot.section_lengths_m,
            angles="planar" if nrm is not None else "optimal",
            normal=nrm,
        )

    def _as_trajectory(self, target: object) -> Trajectory:
        try:
            return Trajectory.from_target(target)
        except SoftshapeError:
            raise
        except (TypeError, ValueError) as exc:
            raise SoftshapeError(f"target: {exc}") from None

    # -------------------------------------------------------------------------- session
    def start(self, target: object, *, log: str | Path | None = None) -> FeedForwardPlan:
        """Prepare a session: plan, open the log, read the residual pressure.

        For loops driven by the caller (:meth:`step` once per cycle, then :meth:`finish`);
        :meth:`run` does all of it with timing and safety. Returns the plan.
        """
        plan = self.plan(target)
        self._plan = plan
        self._pl_times = plan._times_list
        self._pl_P = plan.pressures_pa
        self._pl_valid = plan.valid.tolist()
        self._G = plan.n_nodes
        L, M = self.robot.length_m, plan.trajectory.n_points
        self._W_sme = _index_weights(plan.sme_arc_lengths_m, L, M)
        self._W_sen = (
            _index_weights(plan.sensor_arc_lengths_m, L, M)
            if plan.sensor_arc_lengths_m.size
            else np.zeros((0, M))
        )
        self._z = np.zeros(self.n)
        self._prev = np.zeros(self.n)
        self._meas = np.full(self.n, np.nan)
        self._phase = "control"
        self._t_run0 = self.clock.now()
        self._t_ctrl0: float | None = None
        self._duration = math.inf
        self._end = "ramp"
        self._cycle = 0
        self._latency: list[float] = []
        self._sme_hist_t: list[float] = []
        self._sme_hist: list[float] = []
        self._sme_sensor = math.nan
        self._sme_true = math.nan
        self._sme_final = math.nan
        self._sme_sensor_final = math.nan
        self._t_last_meas: float | None = None
        self._t_last_truth = -math.inf
        self._last_ack_t = self.clock.now()
        self._missed = 0
        self._n_sat = 0
        self._n_slew = 0
        self._n_hold = 0
        self._n_timeouts = 0
        self._n_meas = 0
        self._n_ramp = 0
        self._n_ctrl = 0
        self._vented = False
        self._tripped: str | None = None
        self._stop_reason: str | None = None
        self._signal: int | None = None
        self._stop_requested = False
        self._messages: list[str] = list(plan.messages)
        self._held_reported = False
        self._watchdog = Watchdog(self.watchdog_s, self._on_watchdog)
        self._watchdog.feed(self._t_run0)
        self._t_first_cycle: float | None = None
        self._slot_end: float | None = None
        self._t_last_cycle = self._t_run0
        self._log: _CsvLog | None = None
        self._log_path = None if log is None else str(log)
        if log is not None:
            names = [c.name or f"P{i + 1}" for i, c in enumerate(self.robot.chambers)]
            cols = (
                ["cycle", "time_s", "traj_s", "phase"]
                + [f"cmd_{nm}_pa" for nm in names]
                + [f"meas_{nm}_pa" for nm in names]
                + ["latency_s", "rtt_s", "sme_m", "sme_true_m", "flags"]
            )
            self._log = _CsvLog(log, cols, self.n)
        self._session = True
        # residual pressure
        try:
            with self._lock:
                residual = np.asarray(self.driver.read_pressures(), dtype=np.float64)
        except DriverError as exc:
            self._stop_reason = f"driver: cannot read the residual pressure ({exc})"
            self._emergency_vent()
            raise ControlStopped(self._stop_reason) from exc
        self._last_ack_t = self.clock.now()
        self._meas = residual.copy()
        if np.all(np.isfinite(residual)) and np.max(residual) > self.residual_tolerance_pa:
            self._prev = np.clip(residual, 0.0, self.hi)
            self._phase = "rampdown"
            self._messages.append(
                "residual pressure at start "
                f"{np.round(residual / 1e3, 3).tolist()} kPa: ramped down at the slew limit first"
            )
        return plan

    def request_stop(self) -> None:
        """Ask a running loop to stop at its next cycle (thread-safe); it vents."""
        self._stop_requested = True

    # -------------------------------------------------------------------------- the cycle
    def _shift(self, req: np.ndarray) -> np.ndarray:
        """Shift (in place) the chambers of a section along its null-space direction until
        none is below its lower bound (same moments)."""
        lo = self.lo
        for idx, v in self._null:
            t = float(np.max((lo[idx] - req[idx]) / v))
            if t > 0.0:
                req[idx] += t * v
        return req

    def _finalize(self, req: np.ndarray) -> tuple[np.ndarray, bool]:
        """Null-space shift of below-bound requests, then the bound clamp."""
        req = self._shift(req)
        out = np.minimum(np.maximum(req, self.lo), self.hi)
        return out, bool(np.any(out != req))

    def _ff(self, t: float) -> tuple[np.ndarray | None, int, int, float]:
        times = self._pl_times
        j = bisect_right(times, t) - 1
        G = self._G
        if j < 0:
            j0 = j1 = 0
            f = 0.0
        elif j >= G - 1:
            j0 = j1 = G - 1
            f = 0.0
        else:
            j0, j1 = j, j + 1
            f = (t - times[j0]) / (times[j1] - times[j0])
        if not (self._pl_valid[j0] and (f == 0.0 or self._pl_valid[j1])):
            return None, j0, j1, f
        P = self._pl_P
        if f == 0.0:
            return P[j0].copy(), j0, j1, f
        return P[j0] + f * (P[j1] - P[j0]), j0, j1, f

    def step(self) -> str:
        """One control cycle at the clock's current time (no waiting); returns the flags.

        Raises
        ------
        ControlStopped
            When the session ends (duration reached and ramped down, watchdog, driver failure,
            signal, :meth:`request_stop`); then call :meth:`finish` for the summary.
        """
        if not self._session:
            raise SoftshapeError("Controller.step: no session (call start() first)")
        now = self.clock.now()
        self._watchdog.feed(now)
        if self._t_first_cycle is None:
            self._t_first_cycle = now
        self._t_last_cycle = now
        flags: list[str] = []
        # stop requests
        if self._signal is not None:
            name = signal.Signals(self._signal).name
            self._stop_reason = f"signal {name}"
            self._emergency_vent()
            self._log_row(now, [*flags, "vent", "stop"], math.nan, math.nan)
            raise ControlStopped(self._stop_reason)
        if self._stop_requested:
            self._stop_reason = "stopped"
            self._emergency_vent()
            self._log_row(now, [*flags, "vent", "stop"], math.nan, math.nan)
            raise ControlStopped(self._stop_reason)
        phase = self._phase
        prev = self._prev
        if phase == "control":
            if self._t_ctrl0 is None:
                self._t_ctrl0 = now
            t = now - self._t_ctrl0
            if t >= self._duration:
                self._sme_final = self._current_sme()
                self._sme_sensor_final = self._sme_sensor
                if self._end == "hold":
                    self._stop_reason = "completed"
                    raise ControlStopped("completed")
                if self._end == "vent":
                    self._stop_reason = "completed"
                    self._emergency_vent()
                    self._log_row(now, ["vent", "stop"], math.nan, math.nan)
                    raise ControlStopped("completed")
                self._phase = phase = "rampend"
        if phase == "control":
            p_ff = self._ff(t)[0]
            if p_ff is None:
                want = prev
                flags.append("hold")
                self._n_hold += 1
                if not self._held_reported:
                    self._held_reported = True
                    self._messages.append(
                        f"holding the last safe command from t = {t:.3f} s (invalid target "
                        "in the plan)"
                    )
            else:
                want, clamped = self._finalize(p_ff + self._z)
                if clamped:
                    flags.append("sat")
                    self._n_sat += 1
            self._n_ctrl += 1
        else:
            p_ff = None
            want = np.zeros(self.n)
            if phase == "rampdown":
                self._n_ramp += 1
        # slew limit
        d = want - prev
        st = self._slew_step
        dl = np.minimum(np.maximum(d, -st), st)
        if np.any(dl != d):
            flags.append("slew")
            self._n_slew += 1
        cmd = np.minimum(np.maximum(prev + dl, 0.0), self.hi)
        if not np.all(np.isfinite(cmd)):  # defensive: never send a non-finite command
            cmd = prev.copy()
            flags.append("hold")
        # send
        rtt = math.nan
        with self._lock:
            if self._tripped is not None:
                self._stop_reason = self._tripped
                self._prev = np.zeros(self.n)
                self._log_row(now, ["vent", "stop"], math.nan, math.nan)
                raise ControlStopped(self._tripped)
            try:
                ack = self.driver.set_pressures(cmd)
            except DriverTimeout:
                ack = None
                self._n_timeouts += 1
                flags.append("timeout")
                waited = self.clock.now() - self._last_ack_t
                if waited > self.watchdog_s:
                    self._stop_reason = (
                        f"driver: no acknowledgement for {waited * 1e3:.0f} ms (deadline "
                        f"{self.watchdog_s * 1e3:.0f} ms)"
                    )
            except DriverError as exc:
                ack = None
                self._stop_reason = f"driver: {type(exc).__name__}: {exc}"
        t_sent = self.clock.now()
        self._watchdog.feed(t_sent)
        latency = t_sent - now
        if self._slot_end is not None and t_sent > self._slot_end:
            flags.append("miss")
        self._latency.append(latency)
        self._prev = cmd
        if self._tripped is not None and self._stop_reason is None:
            # the watchdog fired during the driver call (a simulated clock moved by it)
            self._stop_reason = self._tripped
        if self._stop_reason is not None:
            self._emergency_vent()
            self._log_row(now, [*flags, "vent", "stop"], latency, rtt, cmd=cmd)
            raise ControlStopped(self._stop_reason)
        if ack is not None:
            self._last_ack_t = self.clock.now()
            self._meas = np.asarray(ack.measured_pa, dtype=np.float64)
            rtt = float(ack.rtt_s)
        # sensor and integral action (after the command: not on the latency path)
        if phase == "control" and self._t_ctrl0 is not None:
            m = self.sensor.read() if self.sensor is not None else None
            if m is not None:
                flags.append("meas")
                self._n_meas += 1
                self._on_measurement(m, p_ff)
            elif self._has_truth and now - self._t_last_truth >= _SME_TRUE_EVERY_S - 1e-9:
                self._t_last_truth = now
                self._truth_sme(now - self._t_ctrl0)
        if phase == "rampend" and not np.any(cmd > 0.0):
            self._stop_reason = "completed"
            self._emergency_vent()
            self._log_row(now, [*flags, "vent", "stop"], latency, rtt)
            raise ControlStopped("completed")
        self._log_row(now, flags, latency, rtt)
        if phase == "rampdown" and not np.any(cmd > 0.0):
            self._phase = "control"
        self._cycle += 1
        return "|".join(flags)

    def _node_at(self, t: float) -> int:
        j = bisect_right(self._pl_times, t) - 1
        return min(max(j, 0), self._G - 1)

    def _on_measurement(self, m: Any, p_ff: np.ndarray | None) -> None:
        plan = self._plan
        assert self._t_ctrl0 is not None
        tm = float(m.time_s) - self._t_ctrl0
        pts = np.asarray(m.points_m, dtype=np.float64)
        vis = np.all(np.isfinite(pts), axis=1)
        tgt = self._W_sen @ plan.trajectory.points_at(tm)
        if np.any(vis):
            err = tgt - pts
            d = np.sqrt(np.sum(err[vis] ** 2, axis=1))
            self._sme_sensor = float(np.mean(d))
        if not self._has_truth:
            self._sme_hist_t.append(tm)
            self._sme_hist.append(self._sme_sensor)
        dt = (
            0.0
            if self._t_last_meas is None
            else min(max(tm - self._t_last_meas, 0.0), _DT_MEAS_MAX)
        )
        self._t_last_meas = tm
        if p_ff is None or self.ki == 0.0 or dt == 0.0 or plan.gains is None or not np.any(vis):
            return
        g = self._node_at(tm)
        if not self._pl_valid[g]:
            return
        J = plan.jacobians[g]  # type: ignore[index]
        if not np.all(np.isfinite(J)):
            return
        if np.all(vis):
            Gm = plan.gains[g]
            e = err.reshape(-1)
        else:
            rows = np.repeat(vis, 3)
            Gm = _damped_pinv(J[rows], self._span, self.damping)
            e = err[vis].reshape(-1)
        z = self._z + (self.ki * dt) * (Gm @ e)
        # anti-windup: remove what would push the command beyond a bound
        shifted = self._shift(p_ff + z)
        out = np.minimum(np.maximum(shifted, self.lo), self.hi)
        z = z + (out - shifted)
        if np.all(np.isfinite(z)):
            self._z = z

    def _truth_sme(self, t: float) -> None:
        # with a sensor the plant was just solved for its frame: reuse that solve (no cost)
        fresh = self.sensor is None
        try:
            x = np.asarray(self.driver.true_points(self._plan.sme_arc_lengths_m, fresh=fresh))
        except Exception:  # pragma: no cover - a plant failure must not stop the loop
            return
        if not fresh:
            assert self._t_ctrl0 is not None
            t = self.driver.plant_time_s - self._t_ctrl0
        tgt = self._W_sme @ self._plan.trajectory.points_at(t)
        self._sme_true = float(np.mean(np.sqrt(np.sum((x - tgt) ** 2, axis=1))))
        self._sme_hist_t.append(t)
        self._sme_hist.append(self._sme_true)

    def _current_sme(self) -> float:
        return self._sme_true if self._has_truth else self._sme_sensor

    def _log_row(
        self,
        now: float,
        flags: list[str],
        latency: float,
        rtt: float,
        *,
        cmd: np.ndarray | None = None,
    ) -> None:
        if self._log is None:
            return
        c = self._prev if cmd is None else cmd
        traj = math.nan if self._t_ctrl0 is None else now - self._t_ctrl0
        vals = (
            self._cycle,
            now - self._t_run0,
            traj,
            self._phase,
            *c.tolist(),
            *self._meas.tolist(),
            latency,
            rtt,
            self._sme_sensor,
            self._sme_true,
            "|".join(flags),
        )
        self._log.row(vals)

    # -------------------------------------------------------------------------- safety
    def _emergency_vent(self) -> bool:
        """Vent every chamber (best effort, never raises)."""
        ok = False
        got = self._lock.acquire(timeout=max(self.watchdog_s, 0.05))
        try:
            ok = bool(self.driver.vent())
        except Exception:  # pragma: no cover - best effort
            ok = False
        finally:
            if got:
                self._lock.release()
        self._vented = True
        self._prev = np.zeros(self.n)
        return ok

    def _on_watchdog(self, stalled_s: float) -> None:
        """The watchdog tripped: take the driver, vent, and make the loop stop."""
        reason = (
            f"watchdog: control loop stalled for {stalled_s * 1e3:.0f} ms (deadline "
            f"{self.watchdog_s * 1e3:.0f} ms)"
        )
        got = self._lock.acquire(timeout=self.watchdog_s)
        try:
            self._tripped = reason
            try:
                self.driver.vent()
            except Exception:  # pragma: no cover - best effort
                pass
            self._vented = True
        finally:
            if got:
                self._lock.release()

    def _on_signal(self, signum: int) -> None:
        self._signal = signum

    # -------------------------------------------------------------------------- run
    def run(
        self,
        target: object,
        *,
        duration_s: float | None = None,
        log: str | Path | None = None,
        end: str = "ramp",
        on_status: Callable[[LiveStatus], None] | None = None,
        status_hz: float = 4.0,
        on_cycle: Callable[[int], None] | None = None,
        realtime_priority: int | None = None,
    ) -> RunSummary:
        """Run the control loop: plan, ramp down residual pressure, control, end.

        Parameters
        ----------
        target : Trajectory, FeedForwardPlan, or one target shape
        duration_s : float, optional
            Control time [s] after the residual ramp-down; default the trajectory's last
            keyframe time if positive, else until stopped (signal or :meth:`request_stop`).
        log : str or Path, optional
            CSV log path (one row per cycle, flushed as written).
        end : {"ramp", "vent", "hold"}
            What to do at the end (module docstring).
        on_status : callable, optional
            Called with a :class:`LiveStatus` ``status_hz`` times per second, after the
            cycle's command was sent.
        on_cycle : callable, optional
            Called with the cycle index after every cycle (tests, custom monitoring).
        realtime_priority : int, optional
            Run the loop thread with the ``SCHED_FIFO`` real-time policy at this priority
            (1-99; Linux, needs root or ``CAP_SYS_NICE``) and restore its policy afterwards.
            A thread woken from ``time.sleep`` then preempts ordinary processes at once,
            instead of up to several milliseconds later on a busy machine. Refused: a message
            in the summary, the run goes on with the ordinary policy.

        Returns
        -------
        RunSummary
        """
        if end not in ("ramp", "vent", "hold"):
            raise SoftshapeError(f"end = {end!r}: expected 'ramp', 'vent' or 'hold'")
        plan = self.plan(target)
        if duration_s is None:
            dur = plan.trajectory.end_s if plan.trajectory.end_s > 0 else math.inf
        else:
            dur = float(duration_s)
            if not dur >= 0 or math.isnan(dur):
                raise SoftshapeError(f"duration_s = {duration_s}: expected a duration >= 0 s")
        sh = as_finite_float(status_hz, "status_hz", unit="Hz", positive=True)
        try:
            self.start(plan, log=log)
        except ControlStopped:
            self._close_log()
            return self._summary()
        self._duration = dur
        self._end = end
        old = install_stop_signals(self._on_signal)
        sched_old, note = set_realtime_priority(realtime_priority)
        if note is not None:
            self._messages.append(note)
        gc.collect()
        gc.freeze()
        clock = self.clock
        self._watchdog.feed(clock.now())
        armed = arm_watchdog(
            self._watchdog, clock, priority=realtime_priority if sched_old is not None else None
        )
        period = self.period_s
        status_every = 1.0 / sh
        st_next = clock.now() + status_every
        st_cycles = 0
        st_t = clock.now()
        st_worst = 0.0
        lat_max = 0.0
        try:
            t0 = clock.now()
            k = 0
            while True:
                clock.sleep_until(t0 + k * period)
                self._slot_end = t0 + (k + 1) * period
                try:
                    flags = self.step()
                except ControlStopped:
                    break
                j = int((clock.now() - t0) / period + 1e-9)
                if j > k:
                    self._missed += j - k
                    k = j
                k += 1
                lat = self._latency[-1]
                if lat > st_worst:
                    st_worst = lat
                if lat > lat_max:
                    lat_max = lat
                st_cycles += 1
                if on_cycle is not None:
                    on_cycle(self._cycle - 1)
                if on_status is not None:
                    now = clock.now()
                    if now >= st_next:
                        dt = now - st_t
                        on_status(
                            LiveStatus(
                                time_s=now - self._t_run0,
                                phase=self._phase,
                                cycles=self._cycle,
                                rate_hz=st_cycles / dt if dt > 0 else math.nan,
                                worst_latency_s=st_worst,
                                latency_max_s=lat_max,
                                missed_deadlines=self._missed,
                                sme_m=self._current_sme(),
                                saturations=self._n_sat,
                            )
                        )
                        st_next = now + status_every
                        st_t, st_cycles, st_worst = now, 0, 0.0
                del flags
        except BaseException as exc:
            self._stop_reason = f"exception: {type(exc).__name__}: {exc}"
            self._emergency_vent()
            try:
                self._log_row(clock.now(), ["error", "vent", "stop"], math.nan, math.nan)
            except Exception:  # pragma: no cover
                pass
            raise
        finally:
            armed.disarm()
            restore_signals(old)
            restore_scheduler(sched_old)
            gc.unfreeze()
            self._close_log()
            self._session_end = clock.now()
        return self._summary()

    def finish(self, *, vent: bool = True) -> RunSummary:
        """End a session started with :meth:`start` (vent unless ``vent=False``)."""
        if vent and not self._vented:
            self._emergency_vent()
        if self._stop_reason is None:
            self._stop_reason = "completed"
        if self._sme_final != self._sme_final:
            self._sme_final = self._current_sme()
            self._sme_sensor_final = self._sme_sensor
        self._close_log()
        return self._summary()

    def _close_log(self) -> None:
        if getattr(self, "_log", None) is not None:
            self._log.close()  # type: ignore[union-attr]
        self._session = False

    @property
    def running(self) -> bool:
        """Whether a session is open."""
        return self._session

    @property
    def integral_pa(self) -> np.ndarray:
        """The integral correction ``z`` now, shape ``(n_chambers,)`` [Pa]."""
        return np.array(getattr(self, "_z", np.zeros(self.n)))

    def _summary(self) -> RunSummary:
        lat = np.asarray(self._latency, dtype=np.float64)
        n = max(len(lat), int(self._cycle))
        if self._t_first_cycle is not None and self._t_last_cycle > self._t_first_cycle:
            rate = (n - 1) / (self._t_last_cycle - self._t_first_cycle) if n > 1 else math.nan
        else:
            rate = math.nan
        if self._sme_final != self._sme_final:
            self._sme_final = self._current_sme()
            self._sme_sensor_final = self._sme_sensor
        reason = self._stop_reason or "completed"
        src = "plant" if self._has_truth else ("sensor" if self.sensor is not None else "none")
        return RunSummary(
            rate_hz=float(rate),
            latency_p50_s=float(np.percentile(lat, 50)) if lat.size else math.nan,
            latency_p99_s=float(np.percentile(lat, 99)) if lat.size else math.nan,
            latency_max_s=float(lat.max()) if lat.size else math.nan,
            missed_deadlines=int(self._missed),
            sme_m=float(self._sme_final),
            saturations=int(self._n_sat),
            vented=bool(self._vented),
            n_cycles=n,
            sme_times_s=_ro(np.asarray(self._sme_hist_t)),
            sme_history_m=_ro(np.asarray(self._sme_hist)),
            sme_source=src,
            sme_sensor_m=float(self._sme_sensor_final),
            n_control_cycles=int(self._n_ctrl),
            rampdown_cycles=int(self._n_ramp),
            slew_limited=int(self._n_slew),
            held_cycles=int(self._n_hold),
            driver_timeouts=int(self._n_timeouts),
            measurements=int(self._n_meas),
            duration_s=float(self._t_last_cycle - self._t_run0),
            stop_reason=reason,
            success=reason == "completed",
            messages=tuple(dict.fromkeys(self._messages)),
            log_path=self._log_path,
            final_command_pa=_ro(np.array(self._prev)),
        )


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _ro_bool(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=bool)
    a.setflags(write=False)
    return a
