"""Compile softshape's numba kernels ahead of their first use, in parallel processes.

The kernels compile on first call and are cached on disk (``cache=True``). A process that
needs many of them at once (the test suite, a lab machine's first session) spends minutes
compiling them one after the other on one core. :func:`precompile` instead runs a few
representative calls in separate processes, one per group of kernels, so that the groups
compile side by side and every later process loads them from the cache. The groups are
ordered so that each compiles its own heavy kernels first: what one group also needs from the
other is usually in the cache by the time it gets there.

``python -m softshape.models._precompile [--jobs N]`` runs it from a shell. The test suite's
``conftest.py`` runs it before starting its worker processes when the cache is cold (else two
workers would compile the same kernels at the same time), and ``softshape demo`` runs the
groups it needs on its first run. docs/speed.md has the measurements.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DEFAULT_GROUPS",
    "DEMO_GROUPS",
    "GROUPS",
    "PrecompileReport",
    "cache_is_warm",
    "precompile",
    "run_group",
]


def _curves() -> None:
    """PH quintic construction (G1 and C1, single and batch), evaluation and ``fit_ph``."""
    from ..curves import PHQuintic, PHSpline, fit_ph

    p0, p1 = np.zeros(3), np.array([0.02, 0.0, 0.08])
    t0, t1 = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 0.8])
    for angles in ("optimal", "planar", (1.0, 2.0)):
        q = PHQuintic.g1(p0, t0, p1, t1, 0.1, angles=angles)
        PHQuintic.g1(np.stack([p0, p0]), t0, p1, t1, [0.1, 0.11], angles=angles)
    q.points(20)
    q.bending_energy()
    q.mean_curvature()
    PHQuintic.c1(p0, 0.1 * t0, p1, 0.1 * t1)
    PHQuintic.c1(np.stack([p0, p0]), 0.1 * t0, p1, 0.1 * t1)
    P = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.06], [0.04, 0.0, 0.1]])
    T = np.array([[0.0, 0.0, 1.0], [0.4, 0.0, 0.9165], [0.9165, 0.0, 0.4]])
    for normal in (None, [0.0, 1.0, 0.0]):
        spline = PHSpline.g1_chain(P, T, [0.07, 0.06], normal=normal)
        spline.points(30)
        spline.mean_curvature()
    spatial = PHSpline.g1_chain(
        P + np.array([[0, 0, 0], [0, 0.01, 0], [0, 0.02, 0]]), T, [0.07, 0.06]
    )
    for target in (spline, spatial):
        fit_ph(target.points(60), [0.07, 0.06], base_position=p0, base_tangent=t0)


def _beyond_free_tip(robot, P, gap_m: float) -> np.ndarray:
    """A point ``gap_m`` beyond the free tip of ``robot`` at ``P``, along its bending."""
    tip = robot.forward(P).points(2)[-1]
    bend = (tip - robot.base_position_m) * np.array([1.0, 1.0, 0.0])
    return tip + gap_m * bend / np.linalg.norm(bend)


def _models() -> None:
    """Rod statics (free, loaded, with its Jacobian), then the PH-EB models."""
    from .robot import load_robot

    robots = [load_robot(name) for name in ("fea-1", "fea-2", "cbha")]
    for r in robots:  # the rod kernels first: the other group does the curves meanwhile
        P = 0.4 * r.pressure_bounds_pa[:, 1]
        loads = r.loads(scenario="payload-200g") if r.scenarios else r.default_loads()
        r.forward(P, loads=loads)
        r.forward(P, loads=loads, jacobian=True)
    targets = []
    for r in robots:  # PH-EB from the model's own spline (no fit_ph: the other group's last)
        P = 0.4 * r.pressure_bounds_pa[:, 1]
        loads = r.loads(scenario="payload-200g") if r.scenarios else r.default_loads()
        r.forward(P, model="ph-eb", loads=r.loads(gravity=False))  # closed-form arcs
        shape = r.forward(P, model="ph-eb", loads=loads)
        targets.append((r, shape.points(200), loads))
        for method in ("ph-eb", "optimal"):
            r.inverse(shape, loads=loads, method=method)
    for r, points, loads in targets:  # from points: fit_ph, cached by the other group by now
        for method in ("ph-eb", "optimal"):
            r.inverse(points, loads=loads, method=method)


def _contact() -> None:
    """Contact statics: cylinders (with friction), a prism, a sphere (after the rod kernels)."""
    from ..mechanics.obstacles import Cylinder, Prism, Sphere
    from .robot import load_robot

    fea1, fea2, cbha = (load_robot(name) for name in ("fea-1", "fea-2", "cbha"))
    fea1.forward([40e3], obstacles=[Cylinder((0.0, -0.045, 0.0), 0.045)])
    fea1.forward([30e3], obstacles=[Cylinder((0.0614, -0.0818, 0.0), 0.03)], friction=0.8)
    c = _beyond_free_tip(fea2, [30e3, 30e3], 0.02)
    t = np.linspace(0.0, 2 * np.pi, 91)[:-1]
    fea2.forward([30e3, 30e3], obstacles=[Prism(c[:2] + 0.03 * np.c_[np.cos(t), np.sin(t)])])
    P = [0.0, 60e3, 0.0, 0.0, 60e3, 0.0]
    cbha.forward(P, obstacles=[Sphere(_beyond_free_tip(cbha, P, 0.02), 0.025)])


def _curves_then_contact() -> None:
    """The curves, then contact (whose rod kernels the other group has cached by then)."""
    _curves()
    _contact()


# group name -> its calls; each group runs in its own process (balanced: docs/speed.md)
GROUPS: dict[str, Callable[[], None]] = {
    "models": _models,
    "curves": _curves_then_contact,
    "curves-only": _curves,
}
#: What :func:`precompile` runs by default: every kernel the test suite calls.
DEFAULT_GROUPS = ("models", "curves")
#: What ``softshape demo`` needs (no contact): its first run compiles these side by side.
DEMO_GROUPS = ("models", "curves-only")


def run_group(name: str) -> int:
    """Run one group's calls in this process; returns the number of kernels it compiled."""
    from .._jit_notice import CompileWatch

    watch = CompileWatch(stream=open(os.devnull, "w")).install()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the sample calls may warn (near-cusp curves...)
            GROUPS[name]()
    finally:
        watch.uninstall()
    return watch.count


def cache_is_warm() -> bool:
    """Whether the on-disk cache holds the kernels that open and close each demo group for
    these sources.

    Reads numba's cache index of five kernels (missing or stale: cold): the PH quintic
    construction and ``fit_ph``'s Jacobian (the curves group's first and last), the rod
    integration, the loaded PH-EB step and the redundancy step (the models group's first and
    last). Any failure to read it counts as cold.
    """
    try:
        from ..curves._fit_kernels import _nb_jac
        from ..curves._ph_kernels import _nb_g1
        from ..mechanics._rod_kernels import integrate_nb
        from ._ph_eb_kernels import section_curvatures_nb
        from ._redundancy_kernels import smallest_step_kernel

        kernels = (_nb_g1, _nb_jac, integrate_nb, section_curvatures_nb, smallest_step_kernel)
        return all(len(k._cache._cache_file._load_index()) > 0 for k in kernels)
    except Exception:  # private numba API: when in doubt, compile
        return False


@dataclass(frozen=True)
class PrecompileReport:
    """What :func:`precompile` did.

    Attributes
    ----------
    groups : tuple of str
        The groups run.
    wall_s : float
        Wall time [s].
    returncodes : tuple of int
        Exit status of each group's process (0: done).
    """

    groups: tuple[str, ...]
    wall_s: float
    returncodes: tuple[int, ...]

    @property
    def success(self) -> bool:
        return all(c == 0 for c in self.returncodes)


def precompile(groups: Sequence[str] | None = None, *, jobs: int = 2) -> PrecompileReport:
    """Compile the kernels of ``groups`` in up to ``jobs`` processes at once.

    Parameters
    ----------
    groups : sequence of str, optional
        Names from :data:`GROUPS`; default :data:`DEFAULT_GROUPS`.
    jobs : int, optional
        Processes run at the same time (default 2, the cores of a small machine).

    Returns
    -------
    PrecompileReport
    """
    names = tuple(DEFAULT_GROUPS if groups is None else groups)
    unknown = [g for g in names if g not in GROUPS]
    if unknown:
        raise ValueError(f"groups = {unknown}: expected names from {sorted(GROUPS)}")
    if jobs < 1:
        raise ValueError(f"jobs = {jobs}: expected at least 1 process")
    t0 = time.perf_counter()
    codes: list[int] = []
    pending = list(names)
    running: list[subprocess.Popen] = []
    while pending or running:
        while pending and len(running) < jobs:
            name = pending.pop(0)
            cmd = [sys.executable, "-m", "softshape.models._precompile", "--group", name]
            running.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL))
        running[0].wait()
        codes.append(running.pop(0).returncode)
    return PrecompileReport(names, time.perf_counter() - t0, tuple(codes))


def _main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m softshape.models._precompile", description=__doc__)
    ap.add_argument("--group", choices=sorted(GROUPS), help="run one group in this process")
    ap.add_argument("--jobs", type=int, default=2, help="processes at once")
    args = ap.parse_args(argv)
    if args.group:
        run_group(args.group)
        return 0
    rep = precompile(jobs=args.jobs)
    print(f"compiled softshape's kernels in {rep.wall_s:.1f} s ({len(rep.groups)} groups)")
    return 0 if rep.success else 1


if __name__ == "__main__":
    sys.exit(_main())
