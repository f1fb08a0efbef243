"""The real-time shape controller: feed-forward plan, integral correction from a shape
sensor, pressure limits, and the loop with its safety machinery (design in
``docs/control.md``, section 2).
"""

from __future__ import annotations

import gc
import math
import signal
import threading
from bisect import bisect_right
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._status import RunStatus
from .._validation import SoftshapeError, as_array, as_finite_float, as_int, readonly
from ..models.forward import resolve_loads
from ..models.inverse import METHODS
from .clock import make_clock
from .drivers import DriverError, DriverTimeout, check_driver
from .gates import PlausibilityGate
from .integral import IntegralAction
from .log import LOG_FLAGS, CsvLog, read_log
from .observe import Observation
from .plan import (
    FeedForwardPlan,
    PlanSettings,
    as_trajectory,
    build_plan,
    index_weights,
)
from .safety import (
    Watchdog,
    arm_watchdog,
    install_stop_signals,
    restore_scheduler,
    restore_signals,
    set_realtime_priority,
)
from .summary import ControlStopped, LiveStatus, RunCounters, RunSummary, StatusTicker

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..models.robot import Robot

__all__ = [
    "LOG_FLAGS",
    "ControlStopped",
    "Controller",
    "FeedForwardPlan",
    "LiveStatus",
    "RunStatus",
    "RunSummary",
    "read_log",
]


class Controller(Observation):
    """Shape controller of a pressure-driven soft robot (design in ``docs/control.md``).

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
    gate : PlausibilityGate, bool
        Plausibility gate of the sensor's measurements (:mod:`softshape.control.gates`):
        ``True`` (default) a gate with its default limits, ``False`` none.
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
        gate: PlausibilityGate | bool = True,
    ) -> None:
        self.robot = robot
        self.driver = driver
        check_driver(driver, n_channels=robot.n_chambers, robot_name=robot.name)
        self.n = nc = robot.n_chambers
        self.rate_hz = as_finite_float(rate_hz, "rate_hz", unit="Hz", positive=True)
        if self.rate_hz > 20e3:
            raise SoftshapeError(f"rate_hz = {rate_hz} Hz: expected at most 20 kHz")
        self.period_s = 1.0 / self.rate_hz
        if method not in METHODS:
            raise SoftshapeError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
        self.method = method
        self.loads = resolve_loads(robot, loads)
        self._spec = robot.rod_spec()
        if sensor is not None and not (
            hasattr(sensor, "read") and hasattr(sensor, "arc_lengths_m")
        ):
            raise SoftshapeError(
                f"sensor = {type(sensor).__name__}: not a ShapeSensor (needs read() and "
                "arc_lengths_m)"
            )
        self.sensor = sensor
        if gate is True:
            gate = PlausibilityGate(robot)
        elif gate is False or gate is None:
            gate = None
        elif not isinstance(gate, PlausibilityGate):
            raise SoftshapeError(
                f"gate = {type(gate).__name__}: expected a PlausibilityGate, True or False"
            )
        self.gate: PlausibilityGate | None = gate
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
        self.ff_substeps = as_int(ff_substeps, "ff_substeps", minimum=0)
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
        self._integral = IntegralAction.of(
            robot, driver.max_pressure_pa, ki=self.ki, damping=self.damping
        )
        self.lo, self.hi = self._integral.lo_pa, self._integral.hi_pa
        self._span, self._null = self._integral.span_pa, self._integral.null
        # a driver that knows the plant's true shape (a simulated robot): the SME from the truth
        self._has_truth = callable(getattr(driver, "true_points", None)) and hasattr(
            driver, "plant_time_s"
        )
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
        s_sen = (
            np.zeros(0)
            if self.sensor is None
            else np.asarray(self.sensor.arc_lengths_m, dtype=np.float64).reshape(-1)
        )
        cfg = PlanSettings(
            robot=self.robot,
            spec=self._spec,
            loads=self.loads,
            method=self.method,
            target_fit=self.target_fit,
            ff_substeps=self.ff_substeps,
            lo_pa=self.lo,
            hi_pa=self.hi,
            span_pa=self._span,
            damping=self.damping,
            sensor_arc_lengths_m=s_sen,
        )
        plan = build_plan(cfg, as_trajectory(target))
        self.last_plan = plan
        return plan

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
        self._W_sme = index_weights(plan.sme_arc_lengths_m, L, M)
        self._W_sen = (
            index_weights(plan.sensor_arc_lengths_m, L, M)
            if plan.sensor_arc_lengths_m.size
            else np.zeros((0, M))
        )
        self._z = np.zeros(self.n)
        self._prev = np.zeros(self.n)
        self._meas = np.full(self.n, np.nan)
        self._phase = "control"
        self._t_run0 = self.clock.now()
        self._count = RunCounters(t_last_s=self._t_run0)
        self._t_ctrl0: float | None = None
        self._duration = math.inf
        self._end = "ramp"
        self._sme_sensor = math.nan
        self._sme_true = math.nan
        self._sme_final = math.nan
        self._sme_sensor_final = math.nan
        self._t_last_meas: float | None = None
        self._t_last_truth = -math.inf
        self._last_ack_t = self.clock.now()
        self._vented = False
        self._tripped: str | None = None
        self._stop_reason: str | None = None
        self._status = RunStatus.COMPLETED
        self._signal: int | None = None
        self._stop_requested = False
        self._messages: list[str] = list(plan.messages)
        self._held_reported = False
        self._sensor_end_reported = False
        if self.gate is not None:
            self.gate.reset()
        self._watchdog = Watchdog(self.watchdog_s, self._on_watchdog)
        self._watchdog.feed(self._t_run0)
        self._slot_end: float | None = None
        self._log: CsvLog | None = None
        self._log_path = None if log is None else str(log)
        if log is not None:
            names = [c.name or f"P{i + 1}" for i, c in enumerate(self.robot.chambers)]
            self._log = CsvLog(log, names)
        self._session = True
        # residual pressure
        try:
            with self._lock:
                residual = np.asarray(self.driver.read_pressures(), dtype=np.float64)
        except DriverError as exc:
            self._set_stop(
                RunStatus.DRIVER_FAILURE, f"driver: cannot read the residual pressure ({exc})"
            )
            self._emergency_vent()
            raise ControlStopped(self._stop_reason, self._status) from exc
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

    def _set_stop(self, status: RunStatus, reason: str) -> None:
        self._status = status
        self._stop_reason = reason

    def request_stop(self) -> None:
        """Ask a running loop to stop at its next cycle (thread-safe); it vents."""
        self._stop_requested = True

    # -------------------------------------------------------------------------- the cycle
    def _finalize(self, req: np.ndarray) -> tuple[np.ndarray, bool]:
        """Null-space shift of below-bound requests, then the bound clamp."""
        shifted, out = self._integral.bounded(req)
        return out, bool(np.any(out != shifted))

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
        if self._count.t_first_s is None:
            self._count.t_first_s = now
        self._count.t_last_s = now
        flags: list[str] = []
        self._stop_if_requested(now)
        want, p_ff = self._wanted(now, flags)
        phase = self._phase
        cmd = self._slew_limited(want, flags)
        ack, latency = self._send(now, cmd, flags)
        rtt = math.nan
        if ack is not None:
            self._last_ack_t = self.clock.now()
            self._meas = np.asarray(ack.measured_pa, dtype=np.float64)
            rtt = float(ack.rtt_s)
        if phase == "control" and self._t_ctrl0 is not None:
            self._observe(now, p_ff, flags)  # after the command: not on the latency path
            if self._stop_reason is not None:  # the plausibility gate tripped
                self._emergency_vent()
                self._log_row(now, [*flags, "vent", "stop"], latency, rtt)
                raise ControlStopped(self._stop_reason, self._status)
        if phase == "rampend" and not np.any(cmd > 0.0):
            self._set_stop(RunStatus.COMPLETED, "completed")
            self._emergency_vent()
            self._log_row(now, [*flags, "vent", "stop"], latency, rtt)
            raise ControlStopped("completed")
        self._log_row(now, flags, latency, rtt)
        if phase == "rampdown" and not np.any(cmd > 0.0):
            self._phase = "control"
        self._count.cycle += 1
        return "|".join(flags)

    def _stop_if_requested(self, now: float) -> None:
        """Stage 1: a signal or :meth:`request_stop` vents and ends the session."""
        if self._signal is not None:
            self._set_stop(RunStatus.STOPPED, f"signal {signal.Signals(self._signal).name}")
        elif self._stop_requested:
            self._set_stop(RunStatus.STOPPED, "stopped")
        else:
            return
        self._emergency_vent()
        self._log_row(now, ["vent", "stop"], math.nan, math.nan)
        raise ControlStopped(self._stop_reason or "stopped", self._status)

    def _wanted(self, now: float, flags: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
        """Stage 2: the command wanted now (feed-forward + integral, held, or 0 in the ramps)
        and the feed-forward; ends the session at the end of the duration."""
        if self._phase == "control":
            if self._t_ctrl0 is None:
                self._t_ctrl0 = now
            t = now - self._t_ctrl0
            if t >= self._duration:
                self._end_of_duration(now)
            else:
                return self._control_command(t, flags)
        if self._phase == "rampdown":
            self._count.rampdown += 1
        elif self._phase == "rampend":
            self._count.rampend += 1
        return np.zeros(self.n), None

    def _end_of_duration(self, now: float) -> None:
        self._sme_final = self._current_sme()
        self._sme_sensor_final = self._sme_sensor
        if self._end == "ramp":
            self._phase = "rampend"
            return
        self._set_stop(RunStatus.COMPLETED, "completed")
        if self._end == "vent":
            self._emergency_vent()
            self._log_row(now, ["vent", "stop"], math.nan, math.nan)
        raise ControlStopped("completed")

    def _control_command(self, t: float, flags: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
        p_ff = self._ff(t)[0]
        self._count.control += 1
        if p_ff is None:
            flags.append("hold")
            self._count.held += 1
            if not self._held_reported:
                self._held_reported = True
                self._messages.append(
                    f"holding the last safe command from t = {t:.3f} s (invalid target in the plan)"
                )
            return self._prev, None
        want, clamped = self._finalize(p_ff + self._z)
        if clamped:
            flags.append("sat")
            self._count.saturations += 1
        return want, p_ff

    def _slew_limited(self, want: np.ndarray, flags: list[str]) -> np.ndarray:
        """Stage 3: the slew limit from the previous command, within ``[0, hi]``."""
        prev = self._prev
        d = want - prev
        st = self._slew_step
        dl = np.minimum(np.maximum(d, -st), st)
        if np.any(dl != d):
            flags.append("slew")
            self._count.slew_limited += 1
        cmd = np.minimum(np.maximum(prev + dl, 0.0), self.hi)
        if not np.all(np.isfinite(cmd)):  # defensive: never send a non-finite command
            cmd = prev.copy()
            flags.append("hold")
        return cmd

    def _send(self, now: float, cmd: np.ndarray, flags: list[str]) -> tuple[Any, float]:
        """Stage 4: send the command (unless the watchdog tripped); ends the session on a
        driver failure. Returns the acknowledgement (or None) and the cycle latency [s]."""
        ack = None
        with self._lock:
            if self._tripped is not None:
                self._set_stop(RunStatus.WATCHDOG, self._tripped)
                self._prev = np.zeros(self.n)
                self._log_row(now, ["vent", "stop"], math.nan, math.nan)
                raise ControlStopped(self._tripped, self._status)
            try:
                ack = self.driver.set_pressures(cmd)
            except DriverTimeout:
                self._count.timeouts += 1
                flags.append("timeout")
                waited = self.clock.now() - self._last_ack_t
                if waited > self.watchdog_s:
                    self._set_stop(
                        RunStatus.DRIVER_FAILURE,
                        f"driver: no acknowledgement for {waited * 1e3:.0f} ms (deadline "
                        f"{self.watchdog_s * 1e3:.0f} ms)",
                    )
            except DriverError as exc:
                self._set_stop(RunStatus.DRIVER_FAILURE, f"driver: {type(exc).__name__}: {exc}")
        t_sent = self.clock.now()
        self._watchdog.feed(t_sent)
        latency = t_sent - now
        if self._slot_end is not None and t_sent > self._slot_end:
            flags.append("miss")
        self._count.latency_s.append(latency)
        self._prev = cmd
        if self._tripped is not None and self._stop_reason is None:
            # the watchdog fired during the driver call (a simulated clock moved by it)
            self._set_stop(RunStatus.WATCHDOG, self._tripped)
        if self._stop_reason is not None:
            self._emergency_vent()
            self._log_row(now, [*flags, "vent", "stop"], latency, math.nan, cmd=cmd)
            raise ControlStopped(self._stop_reason, self._status)
        return ack, latency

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
            self._count.cycle,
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
        ticker = StatusTicker(on_status, sh, clock.now())
        try:
            self._loop(ticker, on_cycle)
        except BaseException as exc:
            self._set_stop(RunStatus.EXCEPTION, f"exception: {type(exc).__name__}: {exc}")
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

    def _loop(self, ticker: StatusTicker, on_cycle: Callable[[int], None] | None) -> None:
        """Cycles at the clock's period until the session stops; a period that ends without
        a command sent in it is a missed deadline (the loop resynchronises, no catch-up)."""
        clock, period = self.clock, self.period_s
        t0 = clock.now()
        k = 0
        while True:
            clock.sleep_until(t0 + k * period)
            self._slot_end = t0 + (k + 1) * period
            try:
                self.step()
            except ControlStopped:
                return
            now = clock.now()
            j = int((now - t0) / period + 1e-9)
            if j > k:
                self._count.missed += j - k
                k = j
            k += 1
            if on_cycle is not None:
                on_cycle(self._count.cycle - 1)
            ticker.cycle(clock.now(), self._count.latency_s[-1], self._live_fields)

    def _live_fields(self) -> dict[str, Any]:
        return {
            "time_s": self.clock.now() - self._t_run0,
            "phase": self._phase,
            "cycles": self._count.cycle,
            "missed_deadlines": self._count.missed,
            "sme_m": self._current_sme(),
            "saturations": self._count.saturations,
        }

    def finish(self, *, vent: bool = True) -> RunSummary:
        """End a session started with :meth:`start` (vent unless ``vent=False``)."""
        if vent and not self._vented:
            self._emergency_vent()
        if self._stop_reason is None:
            self._set_stop(RunStatus.COMPLETED, "completed")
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

    def live_frame(self) -> tuple:
        """The last cycle, for live views (a few microseconds; the arrays are copies).

        Returns
        -------
        tuple
            ``(time_s, traj_s, phase, command_pa, measured_pa, latency_s, sme_m)``: the
            cycle's start as the log's ``time_s`` and ``traj_s`` [s] (``nan`` before control),
            its phase, the command and the measured pressures, shape ``(n_chambers,)`` [Pa],
            its latency [s] and the current SME [m].
        """
        t = self._count.t_last_s
        traj = math.nan if self._t_ctrl0 is None else t - self._t_ctrl0
        lat = self._count.latency_s[-1] if self._count.latency_s else math.nan
        cmd, meas = self._prev.copy(), self._meas.copy()
        return (t - self._t_run0, traj, self._phase, cmd, meas, lat, self._current_sme())

    @property
    def integral_pa(self) -> np.ndarray:
        """The integral correction ``z`` now, shape ``(n_chambers,)`` [Pa]."""
        return np.array(getattr(self, "_z", np.zeros(self.n)))

    def _summary(self) -> RunSummary:
        if self._sme_final != self._sme_final:
            self._sme_final = self._current_sme()
            self._sme_sensor_final = self._sme_sensor
        reason = self._stop_reason or "completed"
        messages = list(self._messages)
        if self.gate is not None and self.gate.n_rejected:
            messages.append(
                f"{self.gate.n_rejected} measurement(s) rejected as implausible (the first: "
                f"{self.gate.first_reason})"
            )
        src = "plant" if self._has_truth else ("sensor" if self.sensor is not None else "none")
        status, message = self._count.outcome(self._status, reason, self._plan)
        return RunSummary(
            **self._count.summary_fields(),
            sme_m=float(self._sme_final),
            vented=bool(self._vented),
            sme_source=src,
            sme_sensor_m=float(self._sme_sensor_final),
            duration_s=float(self._count.t_last_s - self._t_run0),
            stop_reason=reason,
            success=status == RunStatus.COMPLETED,
            messages=tuple(dict.fromkeys(messages)),
            log_path=self._log_path,
            final_command_pa=readonly(self._prev),
            status=status,
            message=message,
        )
