"""A simulated robot as pressure driver: regulators + the rod model as plant; clocks.

:class:`SimulatedRobot` satisfies the :class:`~softshape.control.drivers.PressureDriver`
protocol, so a :class:`~softshape.control.controller.Controller` drives it exactly as it would
drive hardware:

- **regulators**: one first-order lag per chamber, time constant ``time_constant_s``
  (default 0.5 ms, the paper's Festo regulators), with a static gain error per channel drawn
  uniformly (seeded) from ``[-accuracy, +accuracy]`` (default 2 %): the chamber pressure tends
  to ``command * (1 + e_i)``. Between two events the exact solution of the lag is used
  (:func:`~softshape.control.fake_device.regulator_step`);
- **plant**: the Kirchhoff rod statics (:func:`~softshape.mechanics.rod.solve_statics`) of the
  robot under the chamber pressures and the loads, warm-started from the previous solution
  and solved only when a shape is asked for (the plant is quasi-static, so the shape at a time
  is the equilibrium under the pressures at that time);
- **model mismatch**: the plant's robot may differ from the model the controller uses:
  ``stiffness_scale`` multiplies every section's Young's modulus ``E``, ``psi_scale`` every
  chamber's pressure-to-moment gain ``Psi`` (see :func:`mismatched_robot`);
- **measurement noise**: Gaussian noise on the pressures it reports (``pressure_noise_pa``)
  and on the shape points of :meth:`SimulatedRobot.measured_shape` (``shape_noise_m``).

Time comes from a **clock**: :class:`RealClock` (``time.perf_counter``, the default: the
regulators evolve in real time) or :class:`SimClock`, a simulated clock that only moves when
the controller waits for its next cycle (it then jumps to the deadline), which makes closed
loop runs deterministic and as fast as the computer allows.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float
from ..mechanics.rod import solve_statics
from ..models.forward import resolve_loads
from ..models.shape import Shape
from .clock import RealClock, SimClock, make_clock
from .drivers import Ack, DriverBase, check_pressures
from .fake_device import regulator_step

if TYPE_CHECKING:  # pragma: no cover
    from ..mechanics.loads import Loads
    from ..models.robot import Robot

__all__ = ["RealClock", "SimClock", "SimulatedRobot", "make_clock", "mismatched_robot"]


# ------------------------------------------------------------------------------------------
# plant
# ------------------------------------------------------------------------------------------
def mismatched_robot(robot: Robot, *, stiffness_scale: float = 1.0, psi_scale: float = 1.0):
    """A copy of ``robot`` with every ``E`` times ``stiffness_scale`` and ``Psi`` times
    ``psi_scale`` (a plant that differs from the model).

    Parameters
    ----------
    robot : Robot
    stiffness_scale, psi_scale : float
        Positive factors (1: the robot itself).

    Returns
    -------
    Robot
    """
    ks = as_finite_float(stiffness_scale, "stiffness_scale", positive=True)
    ps = as_finite_float(psi_scale, "psi_scale", positive=True)
    if ks == 1.0 and ps == 1.0:
        return robot
    return robot.scaled(E=ks, psi=ps, name=f"{robot.name} (E x {ks:g}, Psi x {ps:g})")


class SimulatedRobot(DriverBase):
    """A simulated robot behind the :class:`~softshape.control.drivers.PressureDriver` API.

    Parameters
    ----------
    robot : Robot
        The robot (the controller's model).
    loads : Loads, optional
        Loads on the plant; ``None``: the robot's default (its own weight).
    time_constant_s : float
        Regulator time constant [s] (default 0.5 ms); 0 for ideal regulators.
    accuracy : float
        Relative static accuracy of the regulators (default 0.02): gain errors are drawn from
        ``[-accuracy, +accuracy]``.
    stiffness_scale, psi_scale : float
        Model mismatch of the plant: its ``E`` and ``Psi`` are the robot's times these factors
        (default 1).
    shape_noise_m : float
        Standard deviation of the Gaussian noise, per coordinate, of the points returned by
        :meth:`measured_shape` [m] (default 0).
    pressure_noise_pa : float
        Standard deviation of the noise of the measured pressures [Pa] (default 0).
    residual_pa : float or array_like, shape (n_chambers,)
        Chamber pressures at start [Pa] (default 0), as after a crash without a watchdog.
    max_pressure_pa : float or array_like, optional
        Bound per channel [Pa]; default the chambers' maximum pressures.
    clock : {"real", "sim"} or clock object
        Time base (default ``"real"``, :class:`RealClock`); ``"sim"`` makes a :class:`SimClock`.
    seed : int
        Seed of the gain errors and the noise.
    record : bool
        Keep every command (:attr:`commands_pa`, :attr:`command_times_s`).
    solve_tolerance_pa : float
        The plant is solved again only when a chamber pressure moved by more than this since
        the last solve [Pa] (default 1 Pa: a shape change of order 1e-5 of a bending; 0 solves
        at every change).

    Attributes
    ----------
    plant_robot : Robot
        The robot of the plant (with the mismatch).
    gains : ndarray, shape (n_chambers,)
        Static gains ``1 + e_i`` of the regulators.
    clock
        The time base; a controller driving this robot uses it too.
    n_commands, n_vents, n_solves, n_plant_failures : int
        Counters.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        loads: Loads | None = None,
        time_constant_s: float = 0.5e-3,
        accuracy: float = 0.02,
        stiffness_scale: float = 1.0,
        psi_scale: float = 1.0,
        shape_noise_m: float = 0.0,
        pressure_noise_pa: float = 0.0,
        residual_pa: object = 0.0,
        max_pressure_pa: object = None,
        clock: object = "real",
        seed: int = 0,
        record: bool = False,
        solve_tolerance_pa: float = 1.0,
    ) -> None:

        self.robot = robot
        self.plant_robot = mismatched_robot(
            robot, stiffness_scale=stiffness_scale, psi_scale=psi_scale
        )
        self.stiffness_scale = float(stiffness_scale)
        self.psi_scale = float(psi_scale)
        self.loads = resolve_loads(self.plant_robot, loads)
        self._spec = self.plant_robot.rod_spec()
        n = robot.n_chambers
        if n < 1:
            raise SoftshapeError(f"robot {robot.name!r} has no chambers: nothing to drive")
        self._n = n
        bounds = robot.pressure_bounds_pa
        if max_pressure_pa is None:
            mx = np.array(bounds[:, 1])
        else:
            mx = as_array(max_pressure_pa, "max_pressure_pa", unit="Pa")
            mx = np.full(n, float(mx)) if mx.ndim == 0 else np.array(mx)
            if mx.shape != (n,) or np.any(mx <= 0):
                raise SoftshapeError(
                    f"max_pressure_pa [Pa] = {max_pressure_pa!r}: expected positive value(s), "
                    f"scalar or ({n},)"
                )
        mx.setflags(write=False)
        self._max = mx
        self.time_constant_s = as_finite_float(
            time_constant_s, "time_constant_s", unit="s", nonnegative=True
        )
        self.accuracy = as_finite_float(accuracy, "accuracy", nonnegative=True)
        if self.accuracy >= 1.0:
            raise SoftshapeError(f"accuracy = {accuracy}: expected a fraction in [0, 1)")
        self.shape_noise_m = as_finite_float(
            shape_noise_m, "shape_noise_m", unit="m", nonnegative=True
        )
        self.pressure_noise_pa = as_finite_float(
            pressure_noise_pa, "pressure_noise_pa", unit="Pa", nonnegative=True
        )
        r = as_array(residual_pa, "residual_pa", unit="Pa")
        r = np.full(n, float(r)) if r.ndim == 0 else np.array(r)
        if r.shape != (n,) or np.any(r < 0):
            raise SoftshapeError(
                f"residual_pa [Pa] = {residual_pa!r}: expected non-negative value(s), scalar "
                f"or ({n},)"
            )
        self.clock = make_clock(clock)
        self.solve_tolerance_pa = as_finite_float(
            solve_tolerance_pa, "solve_tolerance_pa", unit="Pa", nonnegative=True
        )
        self._rng = np.random.default_rng(seed)
        self.gains = 1.0 + self._rng.uniform(-self.accuracy, self.accuracy, n)
        self.gains.setflags(write=False)
        self._pressure = r.astype(np.float64)
        self._setpoint = r.astype(np.float64)
        self._t_state = self.clock.now()
        self._seq = 0
        self._closed = False
        self._record = bool(record)
        self._commands: list[np.ndarray] = []
        self._command_times: list[float] = []
        self.n_commands = 0
        self.n_vents = 0
        self.n_solves = 0
        self.n_plant_failures = 0
        self._sol: Any = None
        self._sol_p: np.ndarray | None = None
        self._sol_t = self.clock.now()
        self._solve(self._pressure)  # compiles the kernels now, not in a control cycle

    # -- PressureDriver -----------------------------------------------------------------------

    def _advance(self) -> float:
        now = self.clock.now()
        dt = now - self._t_state
        if dt > 0.0:
            self._pressure = regulator_step(
                self._pressure, self._setpoint, dt, self.time_constant_s
            )
            self._t_state = now
        return now

    def _measured(self) -> np.ndarray:
        m = self._pressure.copy()
        if self.pressure_noise_pa > 0:
            m += self._rng.normal(0.0, self.pressure_noise_pa, self._n)
        return m

    def set_pressures(self, pressures_pa: object) -> Ack:
        """Command the regulators; returns the pressures measured at the command time.

        Raises
        ------
        PressureRangeError
            A value outside ``[0, max_pressure_pa]`` (nothing is applied).
        DriverClosedError
            After :meth:`close`.
        """
        self._check_open()
        p = check_pressures(pressures_pa, n_channels=self._n, max_pressure_pa=self._max)
        now = self._advance()
        self._setpoint = p * self.gains
        if self.time_constant_s == 0.0:  # ideal regulators follow at once
            self._pressure = self._setpoint.copy()
        self._seq = (self._seq + 1) % 65536
        self.n_commands += 1
        if self._record:
            self._commands.append(p)
            self._command_times.append(now)
        return Ack(seq=self._seq, measured_pa=self._measured(), rtt_s=0.0)

    def read_pressures(self) -> np.ndarray:
        """Measured chamber pressures now, shape ``(n_channels,)`` [Pa]."""
        self._check_open()
        self._advance()
        return self._measured()

    def vent(self) -> bool:
        """Every setpoint to 0 Pa (the chambers then empty with the regulators' lag)."""
        if self._closed:
            return False
        self._advance()
        self._setpoint = np.zeros(self._n)
        if self.time_constant_s == 0.0:
            self._pressure = self._setpoint.copy()
        self.n_vents += 1
        if self._record:
            self._commands.append(np.full(self._n, np.nan))  # marks the vent in the record
            self._command_times.append(self.clock.now())
        return True

    def close(self) -> None:
        """Vent and close (idempotent)."""
        if self._closed:
            return
        self.vent()
        self._closed = True

    # -- inspection ---------------------------------------------------------------------------
    def pressures_pa(self) -> np.ndarray:
        """True chamber pressures now (no noise), shape ``(n_channels,)`` [Pa]."""
        self._advance()
        return self._pressure.copy()

    @property
    def setpoints_pa(self) -> np.ndarray:
        """Regulator setpoints (gain error included), shape ``(n_channels,)`` [Pa]."""
        return self._setpoint.copy()

    @property
    def vented(self) -> bool:
        """Whether :meth:`vent` was called at least once."""
        return self.n_vents > 0

    @property
    def commands_pa(self) -> np.ndarray:
        """Recorded commands ``(n, n_channels)`` [Pa] (``record=True``); a vent is a NaN row."""
        if not self._commands:
            return np.zeros((0, self._n))
        return np.stack(self._commands)

    @property
    def command_times_s(self) -> np.ndarray:
        """Clock times of the recorded commands [s] (``record=True``)."""
        return np.asarray(self._command_times, dtype=np.float64)

    # -- plant --------------------------------------------------------------------------------
    def _solve(self, pressures: np.ndarray) -> Any:

        if self._sol_p is not None and (
            float(np.max(np.abs(pressures - self._sol_p))) <= self.solve_tolerance_pa
        ):
            return self._sol
        sol = solve_statics(self._spec, pressures, self.loads, initial=self._sol)
        self.n_solves += 1
        if sol.success or self._sol is None:
            self._sol = sol
            self._sol_p = pressures.copy()
            self._sol_t = self._t_state
            if not sol.success:  # pragma: no cover - the built-in robots converge
                self.n_plant_failures += 1
        else:  # pragma: no cover - keep the last good equilibrium
            self.n_plant_failures += 1
        return self._sol

    def plant_solution(self) -> Any:
        """The rod solution of the plant under the pressures now (a ``RodSolution``)."""
        self._advance()
        return self._solve(self._pressure)

    def plant_shape(self) -> Any:
        """The plant's current shape (:class:`~softshape.models.shape.Shape`, rod model)."""

        return Shape.from_rod_solution(self.plant_solution())

    @property
    def plant_time_s(self) -> float:
        """Clock time of the pressures of the last plant solve [s]."""
        return self._sol_t

    def true_points(self, arc_lengths_m: object, *, fresh: bool = True) -> np.ndarray:
        """Plant centreline at arc lengths ``s``, without noise, shape ``(..., 3)`` [m].

        ``fresh=True``: now (solving the plant if the pressures moved); ``False``: at the last
        solve (:attr:`plant_time_s`), at no solving cost.
        """
        sol = self.plant_solution() if fresh or self._sol is None else self._sol
        return sol.at(arc_lengths_m)

    def measured_shape(self, arc_lengths_m: object = None) -> np.ndarray:
        """The plant's current shape points, with ``shape_noise_m`` noise, ``(N, 3)`` [m].

        Parameters
        ----------
        arc_lengths_m : array_like, shape (N,), optional
            Arc lengths of the points [m]; default 51 points uniform in arc length.
        """
        if arc_lengths_m is None:
            arc_lengths_m = np.linspace(0.0, self.robot.length_m, 51)
        pts = np.array(self.true_points(arc_lengths_m))
        if self.shape_noise_m > 0:
            pts += self._rng.normal(0.0, self.shape_noise_m, pts.shape)
        return pts

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return (
            f"SimulatedRobot({self.robot.name!r}, E x {self.stiffness_scale:g}, "
            f"Psi x {self.psi_scale:g}, tau={self.time_constant_s:g} s, "
            f"accuracy={self.accuracy:g}, {type(self.clock).__name__}, {state})"
        )
