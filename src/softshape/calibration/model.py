"""The rod model of a set of calibration experiments: marker positions, residuals, Jacobian."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..mechanics.rod import RodSolution, RodSpec, solve_statics
from ..robots.robot import Robot
from .experiments import Experiment
from .params import Param, factors, scaled_robot

__all__ = ["FAILED_RESIDUAL_M", "FD_STEP", "ExperimentModel", "model_marker_positions"]

#: Finite-difference step of the Jacobian, in log-scale (0.1 %).
FD_STEP = 1e-3
#: Residual [m] of a marker whose rod solve gave no finite position.
FAILED_RESIDUAL_M = 1.0


class ExperimentModel:
    """Rod solves of a set of experiments, warm-started from the last solution of each."""

    def __init__(
        self, robot: Robot, experiments: Sequence[Experiment], params: list[Param], tol_m: float
    ) -> None:
        self.robot = robot
        self.exps = list(experiments)
        self.params = params
        self.tol = tol_m
        self.loads = [robot.loads(payload_kg=e.payload_kg) for e in self.exps]
        self.vis = [e.visible for e in self.exps]
        self.s = [e.marker_s_m[v] for e, v in zip(self.exps, self.vis, strict=True)]
        self.meas = [e.marker_positions_m[v] for e, v in zip(self.exps, self.vis, strict=True)]
        self.warm: list[RodSolution | None] = [None] * len(self.exps)
        self.n_solves = 0
        self.failed: set[int] = set()

    def spec(self, theta: np.ndarray) -> RodSpec:
        """Rod description of the robot at log-scale parameters ``theta``."""
        return scaled_robot(self.robot, factors(self.robot, self.params, theta)).rod_spec()

    def solve(self, spec: RodSpec, i: int, initial: RodSolution | None) -> RodSolution:
        e = self.exps[i]
        self.n_solves += 1
        sol = solve_statics(spec, e.pressures_pa, self.loads[i], tol_m=self.tol, initial=initial)
        if not sol.success and initial is not None:
            self.n_solves += 1
            sol = solve_statics(spec, e.pressures_pa, self.loads[i], tol_m=self.tol)
        return sol

    def positions(
        self,
        theta: np.ndarray,
        idx: Sequence[int],
        *,
        update: bool = True,
        all_markers: bool = False,
    ) -> list[np.ndarray]:
        """Model positions of the (visible) markers of experiments ``idx`` at ``theta``."""
        spec = self.spec(theta)
        out = []
        for i in idx:
            sol = self.solve(spec, i, self.warm[i])
            if sol.success:
                self.failed.discard(i)
                if update:
                    self.warm[i] = sol
            else:
                self.failed.add(i)
            s = self.exps[i].marker_s_m if all_markers else self.s[i]
            out.append(sol.at(s))
        return out

    def residuals(self, theta: np.ndarray, idx: Sequence[int]) -> np.ndarray:
        pos = self.positions(theta, idx)
        r = np.concatenate([(p - self.meas[i]).ravel() for p, i in zip(pos, idx, strict=True)])
        # a failed solve far from the data must not stop the optimiser: a large finite
        # residual makes it reject the step
        return np.where(np.isfinite(r), r, FAILED_RESIDUAL_M)

    def jacobian(
        self, theta: np.ndarray, idx: Sequence[int], ub: np.ndarray, *, r0: np.ndarray | None = None
    ) -> np.ndarray:
        """Finite-difference Jacobian of the residuals [m per unit log-scale].

        Forward differences from the residuals ``r0`` at ``theta`` [m] when given, else
        central differences. Perturbed solves start from the current warm starts.
        """
        base_sols = list(self.warm)
        cols = []
        central = r0 is None
        for j in range(theta.size):
            h = FD_STEP
            if central:
                tp, tm = theta.copy(), theta.copy()
                tp[j] += h
                tm[j] -= h
                rp = self._perturbed(tp, idx, base_sols)
                rm = self._perturbed(tm, idx, base_sols)
                cols.append((rp - rm) / (2 * h))
            else:
                if theta[j] + h > ub[j]:
                    h = -h
                tp = theta.copy()
                tp[j] += h
                cols.append((self._perturbed(tp, idx, base_sols) - r0) / h)
        self.warm = base_sols
        return np.column_stack(cols) if cols else np.zeros((0, 0))

    def _perturbed(
        self, theta: np.ndarray, idx: Sequence[int], base_sols: list[RodSolution | None]
    ) -> np.ndarray:
        spec = self.spec(theta)
        parts = []
        for i in idx:
            sol = self.solve(spec, i, base_sols[i])
            parts.append((sol.at(self.s[i]) - self.meas[i]).ravel())
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, FAILED_RESIDUAL_M)


def model_marker_positions(
    robot: Robot, experiment: Experiment, *, tol_m: float = 1e-9
) -> np.ndarray:
    """Rod-model positions of an experiment's markers (all of them, occluded included).

    Parameters
    ----------
    robot : Robot
    experiment : Experiment
        Its pressures, payload and marker arc lengths.
    tol_m : float, optional
        Accuracy of the rod solve [m].

    Returns
    -------
    ndarray, shape (M, 3)
        World-frame positions [m] at ``experiment.marker_s_m``.
    """
    sol = solve_statics(
        robot.rod_spec(),
        robot.check_pressures(experiment.pressures_pa),
        robot.loads(payload_kg=experiment.payload_kg),
        tol_m=tol_m,
    )
    return sol.at(experiment.marker_s_m)
