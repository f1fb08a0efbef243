"""Stage 5 of the control cycle (``docs/control.md``, section 2), after the command is sent:
a new sensor measurement through the plausibility gate into the integral action, the shape
error, or the plant's truth with a simulated driver; the end of a sensor is reported.

:class:`Observation` is a part of :class:`~softshape.control.controller.Controller` (its
methods use the controller's session state).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import Any

import numpy as np

from .._status import RunStatus
from .integral import marker_error, measurement_dt

__all__ = ["Observation"]

_SME_TRUE_EVERY_S = 0.05  # interval of the plant-truth SME (simulated drivers) [s]


class Observation:
    """The measurement stage of the controller (mixed into ``Controller``)."""

    def _observe(self, now: float, p_ff: np.ndarray | None, flags: list[str]) -> None:
        """Stage 5: a new sensor measurement updates the integral; else the plant truth."""
        assert self._t_ctrl0 is not None
        m = self.sensor.read() if self.sensor is not None else None
        if m is not None:
            flags.append("meas")
            self._count.measurements += 1
            self._on_measurement(m, p_ff, flags)
        elif self._has_truth and now - self._t_last_truth >= _SME_TRUE_EVERY_S - 1e-9:
            self._t_last_truth = now
            self._truth_sme(now - self._t_ctrl0)
        if self.sensor is not None and not self._sensor_end_reported:
            self._report_sensor_end(now - self._t_ctrl0)

    def _report_sensor_end(self, t: float) -> None:
        """A sensor that ended (a take shorter than the run, a stream that stopped) is said
        once in the summary's messages; the loop goes on with the feed-forward."""
        if not getattr(self.sensor, "finished", False):
            return
        self._sensor_end_reported = True
        why = getattr(self.sensor, "finish_reason", None) or "the sensor ended"
        self._messages.append(
            f"sensor: {why}; no measurement from t = {t:.3f} s of the trajectory on (of "
            f"{self._duration:.3g} s): the rest ran on the feed-forward, the integral held"
        )

    def _node_at(self, t: float) -> int:
        j = bisect_right(self._pl_times, t) - 1
        return min(max(j, 0), self._G - 1)

    def _on_measurement(self, m: Any, p_ff: np.ndarray | None, flags: list[str]) -> None:
        """A new measurement: the plausibility gate, the marker error, then the integral (with
        a feed-forward, a gain and a valid plan node at the measurement's time)."""
        plan = self._plan
        assert self._t_ctrl0 is not None
        tm = float(m.time_s) - self._t_ctrl0
        err = marker_error(m.points_m, self._W_sen @ plan.trajectory.points_at(tm))
        if self.gate is not None:
            # the target is the model's prediction where the plan reached it (valid nodes)
            g = self._node_at(tm)
            valid = self._pl_valid[g] and self._pl_valid[min(g + 1, self._G - 1)]
            verdict = self.gate.check(
                m.points_m,
                m.arc_lengths_m,
                time_s=tm,
                visible=err.visible,
                model_distance_m=err.sme_m if valid else math.nan,
            )
            if not verdict.accepted:
                flags.append("reject")
                if self.gate.tripped:
                    self._set_stop(RunStatus.IMPLAUSIBLE_MEASUREMENT, self.gate.stop_message())
                return
        if err.any_visible:
            self._sme_sensor = err.sme_m
        if not self._has_truth:
            self._count.sme_times_s.append(tm)
            self._count.sme_m.append(self._sme_sensor)
        dt = measurement_dt(tm, self._t_last_meas)
        self._t_last_meas = tm
        if p_ff is None or self.ki == 0.0 or dt == 0.0 or plan.gains is None:
            return
        g = self._node_at(tm)
        if not (err.any_visible and self._pl_valid[g]):
            return
        J = plan.jacobians[g]  # type: ignore[index]
        if np.all(np.isfinite(J)):
            self._z = self._integral.update(
                self._z, p_ff, err, jacobian=J, gain=plan.gains[g], dt_s=dt
            )

    def _truth_sme(self, t: float) -> None:
        # a sensor that observes this plant just solved it for its frame: reuse that solve
        fresh = getattr(self.sensor, "sim", None) is not self.driver
        try:
            x = np.asarray(self.driver.true_points(self._plan.sme_arc_lengths_m, fresh=fresh))
        except Exception:  # pragma: no cover - a plant failure must not stop the loop
            return
        if not fresh:
            assert self._t_ctrl0 is not None
            t = self.driver.plant_time_s - self._t_ctrl0
        tgt = self._W_sme @ self._plan.trajectory.points_at(t)
        self._sme_true = float(np.mean(np.sqrt(np.sum((x - tgt) ** 2, axis=1))))
        self._count.sme_times_s.append(t)
        self._count.sme_m.append(self._sme_true)
