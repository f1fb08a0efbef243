"""A simulated robot whose plant (the rod statics) is solved in another process, so that a
real-time control loop driving it does only its own work in its interpreter.

:class:`ProcessPlantRobot` is a :class:`~softshape.control.simulated.SimulatedRobot` (the
regulators stay in the loop's process: they are a closed-form lag); each time a shape is
asked for, the chamber pressures of that moment go to a worker process (one request in
flight, the newest pending one replaces older ones) and the shape returned is the plant's
latest equilibrium received: the shape lags the pressures by the worker's solve time, as a
motion-capture system's frames lag the robot. Nothing in a control cycle waits for the worker.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import SoftshapeError
from ..mechanics.rod import solve_statics
from .simulated import SimulatedRobot

if TYPE_CHECKING:  # pragma: no cover
    from ..models.robot import Robot

__all__ = ["ProcessPlantRobot"]

_N_GRID = 401  # centreline samples sent back per solve


def _worker(conn: Any, spec: Any, loads: Any, s_grid: np.ndarray) -> None:
    """Solve the plant for every request ``(t, pressures)``; answer ``(t, points)``."""
    sol = None
    while True:
        try:
            req = conn.recv()
        except (EOFError, OSError):
            return
        if req is None:
            return
        t, p = req
        new = solve_statics(spec, p, loads, initial=sol)
        if new.success or sol is None:
            sol = new
        conn.send((t, np.asarray(sol.at(s_grid), dtype=np.float64), bool(new.success)))


def _context() -> Any:
    # fork: the worker inherits the compiled kernels; elsewhere a fresh interpreter
    return mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")


class ProcessPlantRobot(SimulatedRobot):
    """A :class:`SimulatedRobot` with its plant solved in a worker process.

    Parameters
    ----------
    robot : Robot
    **options
        As for :class:`SimulatedRobot`; the clock must be a real one (a simulated clock
        would make the run depend on the worker's speed: use :class:`SimulatedRobot`).

    Attributes
    ----------
    n_requests, n_replies : int
        Solves asked for and received.
    """

    def __init__(self, robot: Robot, **options: Any) -> None:
        super().__init__(robot, **options)  # solves once here: the start shape
        if getattr(self.clock, "simulated", False):
            raise SoftshapeError(
                "ProcessPlantRobot runs in real time: use SimulatedRobot with a simulated clock"
            )
        L = self.robot.length_m
        self._grid = np.linspace(0.0, L, _N_GRID)
        self._pts = np.asarray(self._sol.at(self._grid), dtype=np.float64)
        self._pts_t = self._sol_t
        self._in_flight = False
        self._pending: tuple[float, np.ndarray] | None = None
        self.n_requests = self.n_replies = 0
        ctx = _context()
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(
            target=_worker,
            args=(child, self._spec, self.loads, self._grid),
            name="softshape-plant",
            daemon=True,
        )
        self._proc.start()
        child.close()

    # -- the worker --------------------------------------------------------------------------
    def _pump(self) -> None:
        """Take the replies that arrived; send the pending request when the worker is free."""
        conn = self._conn
        if conn is None:
            return
        while self._in_flight and conn.poll(0):
            t, pts, ok = conn.recv()
            self.n_replies += 1
            self._in_flight = False
            self._pts, self._pts_t = pts, t
            if not ok:  # pragma: no cover - the built-in robots converge
                self.n_plant_failures += 1
        if not self._in_flight and self._pending is not None:
            conn.send(self._pending)
            self.n_requests += 1
            self._in_flight = True
            self._pending = None

    def _request(self) -> None:
        self._advance()
        if self._sol_p is not None and (
            float(np.max(np.abs(self._pressure - self._sol_p))) <= self.solve_tolerance_pa
        ):
            self._pump()
            return
        self._sol_p = self._pressure.copy()
        self._pending = (self._t_state, self._sol_p)
        self._pump()

    # -- plant (overrides) -------------------------------------------------------------------
    @property
    def plant_time_s(self) -> float:
        """Clock time of the pressures of the latest shape received [s]."""
        self._pump()
        return self._pts_t

    @property
    def shape_time_s(self) -> float:
        """The same as :attr:`plant_time_s` (the capture time of a sensor frame)."""
        return self.plant_time_s

    def true_points(self, arc_lengths_m: object, *, fresh: bool = True) -> np.ndarray:
        """The latest plant centreline received, at arc lengths ``s`` [m] (never waits);
        ``fresh=True`` also asks the worker for the shape under the pressures now."""
        if fresh:
            self._request()
        else:
            self._pump()
        s = np.clip(np.asarray(arc_lengths_m, dtype=np.float64), 0.0, self.robot.length_m)
        g, p = self._grid, self._pts
        return np.stack([np.interp(s, g, p[:, j]) for j in range(3)], axis=-1)

    def plant_solution(self) -> Any:
        """Not available: the plant's solution lives in the worker (use :meth:`true_points`)."""
        raise SoftshapeError(
            "ProcessPlantRobot.plant_solution: the plant is solved in another process; use "
            "true_points (or SimulatedRobot for the rod solution)"
        )

    def close(self) -> None:
        """Vent, close, stop the worker (idempotent)."""
        super().close()
        if self._conn is not None:
            try:
                self._conn.send(None)
            except (OSError, BrokenPipeError):  # pragma: no cover
                pass
            self._proc.join(5.0)
            if self._proc.is_alive():  # pragma: no cover - defensive
                self._proc.terminate()
                self._proc.join(5.0)
            self._conn.close()
            self._conn = None
