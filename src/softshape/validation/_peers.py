"""PyElastica as a peer: a SoRoSim rod case settled by a damped dynamic Cosserat simulation.

PyElastica (the optional ``peers`` extra, ``pip install 'softshape[peers]'``; imported only when
a simulation is built) has no static solver:
statics come from integrating the damped dynamics until the rod stops moving. This module sets up
one SoRoSim reference case (gravity, tip wrench and mid-span wrench, dead loads) on a
``n_elements`` Cosserat rod, integrates it with PyElastica's position-Verlet stepper and a
uniform analytical linear damper, and reports the wall time and the station error against the
SoRoSim data in percent of the rod length.

A table of settle times: ``python -m softshape.validation._peers [final_time_s ...]``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from .._validation import SoftshapeError
from ..io.sorosim import SOROSIM_RODS, SorosimCase, load_sorosim_statics

__all__ = ["PeerResult", "run_pyelastica_sorosim"]


@dataclass(frozen=True)
class PeerResult:
    """Outcome of one PyElastica settle.

    Attributes
    ----------
    wall_time_s : float
        Wall time of the integration (rod set-up and numba compilation excluded) [s].
    error_pct_length : float
        Largest station distance to the SoRoSim positions, in percent of the rod length.
    n_steps : int
        Time steps integrated.
    final_time_s : float
        Simulated time [s].
    max_speed_m_s : float
        Largest node speed at the end (how far from rest the rod still is) [m/s].
    """

    wall_time_s: float
    error_pct_length: float
    n_steps: int
    final_time_s: float
    max_speed_m_s: float


def _build(case: SorosimCase, rod_name: str, n_elements: int, dt: float, damping: float):
    import elastica as ea  # the optional peers extra

    rod_par = SOROSIM_RODS[rod_name]

    class _Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    class _Wrench(ea.NoForces):
        """Dead world-frame force on a node and moment spread over the adjacent elements."""

        def __init__(self, force, moment, node: int) -> None:
            super().__init__()
            self.force = np.asarray(force, float)
            self.moment = np.asarray(moment, float)
            self.node = node

        def apply_forces(self, system, time=0.0) -> None:
            system.external_forces[:, self.node] += self.force

        def apply_torques(self, system, time=0.0) -> None:
            n = self.node
            elems = [n - 1, n] if 0 < n < system.n_elems else [min(n, system.n_elems) - 1]
            for e in elems:  # external torques live in the material frame
                system.external_torques[:, e] += (
                    system.director_collection[:, :, e] @ self.moment
                ) / len(elems)

    sim = _Sim()
    rod = ea.CosseratRod.straight_rod(
        n_elements,
        np.zeros(3),
        np.array([1.0, 0.0, 0.0]),  # d3 = +x, as in the SoRoSim files
        np.array([0.0, 1.0, 0.0]),  # d1 = +y
        rod_par.length_m,
        rod_par.radius_m,
        rod_par.density_kg_m3,
        youngs_modulus=rod_par.youngs_modulus_pa,
        shear_modulus=rod_par.shear_modulus_pa,
    )
    sim.append(rod)
    sim.constrain(rod).using(
        ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
    )
    sim.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.asarray(case.gravity_m_s2))
    sim.add_forcing_to(rod).using(
        _Wrench, force=case.tip_force_n, moment=case.tip_moment_nm, node=n_elements
    )
    sim.add_forcing_to(rod).using(
        _Wrench, force=case.mid_force_n, moment=case.mid_moment_nm, node=n_elements // 2
    )
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping, time_step=dt)
    sim.finalize()
    return sim, rod, ea.PositionVerlet()


def _station_error(case: SorosimCase, rod, length: float) -> float:
    pos = np.asarray(rod.position_collection).T  # (n + 1, 3)
    if not np.all(np.isfinite(pos)):
        return float("inf")  # the integration blew up
    s_nodes = np.linspace(0.0, length, pos.shape[0])
    at = CubicSpline(s_nodes, pos, axis=0)(case.s_m)
    return float(np.abs(at - case.positions_m).max() / length * 100.0)


def run_pyelastica_sorosim(
    case_index: int = 0,
    *,
    rod_name: str = "TPURod",
    n_elements: int = 50,
    final_time_s: float = 1.0,
    dt_s: float | None = None,
    damping_1_s: float | None = None,
) -> PeerResult:
    """Settle one SoRoSim case with PyElastica and compare with the SoRoSim stations.

    Parameters
    ----------
    case_index : int
        0-based position of the case in the rod's file.
    rod_name : str
        Key of :data:`softshape.io.sorosim.SOROSIM_RODS`.
    n_elements : int
        Cosserat elements (even: the mid-span wrench acts on the node at ``L/2``).
    final_time_s : float
        Simulated time [s].
    dt_s : float, optional
        Time step [s]; default half the axial-wave CFL limit ``dx sqrt(rho / E)`` (the
        integration blows up at the limit itself).
    damping_1_s : float, optional
        Uniform damping rate [1/s]; default twice the first bending frequency of the
        cantilever, ``2 * 3.516 sqrt(EI / (mu L^4))`` (about critical for the slowest mode).

    Returns
    -------
    PeerResult
        Wall time of the integration and station error in percent of ``L``.
    """
    if (
        isinstance(n_elements, bool)
        or not isinstance(n_elements, int)
        or n_elements < 2
        or (n_elements % 2)
    ):
        raise SoftshapeError(
            f"n_elements = {n_elements!r}: expected an even integer >= 2 (the mid-span wrench "
            "acts on the node at L/2)"
        )
    rod_par = SOROSIM_RODS[rod_name]
    case = load_sorosim_statics(rod_par.path)[case_index]
    length = rod_par.length_m
    dx = length / n_elements
    if dt_s is None:
        dt_s = 0.5 * dx * np.sqrt(rod_par.density_kg_m3 / rod_par.youngs_modulus_pa)
    if damping_1_s is None:
        w1 = 3.516 * np.sqrt(
            rod_par.bending_stiffness_nm2 / (rod_par.linear_density_kg_m * length**4)
        )
        damping_1_s = 2.0 * w1
    n_steps = int(np.ceil(final_time_s / dt_s))
    # Warm-up (numba compilation of PyElastica's kernels) on a throw-away system.
    sim, rod, stepper = _build(case, rod_name, n_elements, dt_s, damping_1_s)
    t = np.float64(0.0)
    for _ in range(10):
        t = stepper.step(sim, t, np.float64(dt_s))
    sim, rod, stepper = _build(case, rod_name, n_elements, dt_s, damping_1_s)
    t = np.float64(0.0)
    dt = np.float64(dt_s)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        t = stepper.step(sim, t, dt)
    wall = time.perf_counter() - t0
    speed = float(np.linalg.norm(rod.velocity_collection, axis=0).max())
    return PeerResult(
        wall_time_s=wall,
        error_pct_length=_station_error(case, rod, length),
        n_steps=n_steps,
        final_time_s=float(t),
        max_speed_m_s=speed,
    )


if __name__ == "__main__":  # pragma: no cover - manual table
    times = [float(a) for a in sys.argv[1:]] or [0.25, 0.5, 1.0, 2.0]
    print("final_time_s  steps   wall_s  error_%L  max_speed_m_s")
    for ft in times:
        r = run_pyelastica_sorosim(0, final_time_s=ft)
        print(
            f"{ft:12.2f} {r.n_steps:6d} {r.wall_time_s:8.2f} {r.error_pct_length:9.3f} "
            f"{r.max_speed_m_s:14.2e}"
        )
