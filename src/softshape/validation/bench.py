"""The speed table: median wall times of every model and method on this machine.

:func:`run_bench` times the forward models (rod, PH-EB), the inverse methods (PH-EB free and
load-aware, with and without the rod prediction, optimal), the PH curve building blocks
(``fit_ph``, ``PHQuintic.g1`` planar and optimal, ``PHQuintic.c1``), and compares the rod solver
with :func:`scipy.integrate.solve_bvp` (the independent reference solver
:mod:`softshape.mechanics.bvp_reference`) on SoRoSim reference rods **at matched accuracy**:
each solver at the loosest tolerance that puts every station within ``1e-6 L`` of a very fine
``solve_bvp`` solve. PyElastica (the optional ``peers`` extra) is timed only on request
(``peers=True``): it has no static solver and settles a damped dynamic simulation for seconds.

Times are medians of repeated calls (:func:`median_time`: a warm-up call, then at least
``min_repeats`` calls and as many more as fit in a small time budget), measured with
:func:`time.perf_counter`; numba compilation is excluded by the warm-up. The machine is
described by :func:`machine_info`.
"""

from __future__ import annotations

import datetime as _dt
import importlib.util
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from importlib.metadata import version
from typing import Any

import numba
import numpy as np
import scipy

from .. import __version__, load_robot
from ..curves import CurveWarning, PHQuintic, PHSpline, fit_ph
from ..io.sorosim import SOROSIM_RODS, load_sorosim_statics, sorosim_loads, sorosim_rod_spec
from ..mechanics import Loads, solve_statics
from ..mechanics.bvp_reference import solve_statics_bvp
from ._overhead import kernel_split
from ._peers import run_pyelastica_sorosim

__all__ = [
    "BENCH_ACCURACY",
    "bvp_ratio",
    "machine_info",
    "median_time",
    "pyelastica_peer",
    "run_bench",
]

#: matched accuracy of the solve_bvp comparison, fraction of the rod length
BENCH_ACCURACY = 1e-6

_BVP_TOLS = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7)
_ROD_TOLS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9)


# ------------------------------------------------------------------------------------------
# machine and timing
# ------------------------------------------------------------------------------------------
def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _version(module: str) -> str | None:
    try:
        return version(module)
    except Exception:  # not installed, or no metadata
        return None


def machine_info() -> dict[str, Any]:
    """Machine, versions and date of a run (plain dict of strings and numbers).

    Returns
    -------
    dict
        ``platform``, ``machine``, ``cpu_model`` (from ``/proc/cpuinfo``), ``cores``
        (``os.cpu_count()``), ``cores_available`` (the process's CPU affinity), ``python``,
        versions of numpy, scipy, numba, matplotlib, softshape (and pyelastica, plotly when
        installed; ``None`` otherwise), ``date_utc`` (ISO 8601), ``load_1min`` (the 1-minute
        load average at the time, ``None`` where the OS has none: other processes on the
        machine slow every timing).
    """
    try:
        available = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        available = os.cpu_count()
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": _cpu_model(),
        "cores": os.cpu_count(),
        "cores_available": available,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "matplotlib": _version("matplotlib"),
        "pyelastica": _version("pyelastica"),
        "plotly": _version("plotly"),
        "softshape": __version__,
        "date_utc": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        "load_1min": _load_average(),
    }


def _load_average() -> float | None:
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):  # pragma: no cover - not Unix
        return None


def median_time(
    fn: Callable[..., Any],
    args: Sequence[tuple] = ((),),
    *,
    min_repeats: int = 5,
    max_repeats: int = 1000,
    budget_s: float = 0.3,
    warmup: bool = True,
) -> tuple[float, int]:
    """Median wall time of ``fn(*a)`` over repeated calls, cycling through ``args``.

    Parameters
    ----------
    fn : callable
    args : sequence of tuples
        Argument tuples; call ``i`` uses ``args[i % len(args)]`` (e.g. several targets).
    min_repeats, max_repeats : int
        At least ``min_repeats`` timed calls (rounded up to a multiple of ``len(args)``), and
        more while the total stays within ``budget_s``, up to ``max_repeats``.
    budget_s : float
        Time budget of the timed calls [s].
    warmup : bool
        Call ``fn`` once on every argument tuple first (compilation, caches), untimed.

    Returns
    -------
    median_s : float
        Median time of one call [s].
    n : int
        Number of timed calls.
    """
    args = list(args) or [()]
    if warmup:
        for a in args:
            fn(*a)
    need = max(int(min_repeats), 1)
    need = -(-need // len(args)) * len(args)
    times: list[float] = []
    start = time.perf_counter()
    i = 0
    while i < max_repeats:
        a = args[i % len(args)]
        t0 = time.perf_counter()
        fn(*a)
        times.append(time.perf_counter() - t0)
        i += 1
        if i >= need and time.perf_counter() - start > budget_s:
            break
    return float(np.median(times)), len(times)


# ------------------------------------------------------------------------------------------
# solve_bvp at matched accuracy
# ------------------------------------------------------------------------------------------
def _fastest_matching(
    solve: Callable[[float], Any],
    ladder: Sequence[float],
    err: Callable[[Any], float],
    *,
    accuracy: float,
    repeats: int,
    n_settings: int = 3,
) -> tuple[float | None, float, float]:
    """The fastest of the first ``n_settings`` settings of ``ladder`` meeting ``accuracy``.

    Walks the ladder from loose to tight; every setting whose solve succeeds within
    ``accuracy`` is timed (median of ``repeats`` calls), up to ``n_settings`` of them (a looser
    setting is not always faster: ``solve_bvp`` may refine its mesh more). Returns the setting,
    its error and its median time, or ``(None, nan, nan)``.
    """
    best: tuple[float | None, float, float] = (None, float("nan"), float("nan"))
    found = 0
    for tol in ladder:
        sol = solve(tol)
        e = err(sol)
        if not (getattr(sol, "success", False) and e <= accuracy):
            continue
        t, _ = median_time(
            lambda tol=tol: solve(tol), min_repeats=repeats, max_repeats=repeats, warmup=False
        )
        if best[0] is None or t < best[2]:
            best = (tol, e, t)
        found += 1
        if found >= n_settings:
            break
    return best


def bvp_ratio(
    *, cases_per_rod: int = 3, repeats: int = 5, accuracy: float = BENCH_ACCURACY
) -> dict[str, Any]:
    """Rod solver against :func:`scipy.integrate.solve_bvp` on SoRoSim rods, same accuracy.

    For each of the first ``cases_per_rod`` shapes of both SoRoSim rods (TPU and spring
    steel: gravity, mid-span and tip wrenches in 3D): a very fine ``solve_bvp`` solve
    (``tol = 1e-10``) is the reference; each solver is run at the loosest tolerance of its
    ladder (``solve_bvp``: ``tol`` 1e-2 ... 3e-7; ``solve_statics``: ``tol_m / L`` 1e-4 ...
    3e-9): of the first three settings that put every one of 41 stations within
    ``accuracy * L`` of the reference, the fastest (median of ``repeats`` calls for
    ``solve_bvp``, ``4 * repeats`` for ``solve_statics``).

    Returns
    -------
    dict
        ``cases``: per case the rod, index, tolerances, errors (fraction of L) and times [s];
        ``median_bvp_s``, ``median_rod_s``, ``ratio`` (median of the per-case ratios),
        ``accuracy`` (fraction of L).
    """
    rows = []
    for name in ("TPURod", "SpringSteelRod"):
        rod = SOROSIM_RODS[name]
        cases = load_sorosim_statics(rod.path)[: max(int(cases_per_rod), 1)]
        spec = sorosim_rod_spec(rod)
        L = rod.length_m
        s = np.linspace(0.0, L, 41)
        for case in cases:
            loads = sorosim_loads(case)
            fine = solve_statics_bvp(spec, [], loads, tol=1e-10)
            ref = fine.at(s)

            def err(sol: Any, ref: np.ndarray = ref, s: np.ndarray = s, L: float = L) -> float:
                return float(np.abs(sol.at(s) - ref).max() / L)

            bvp = _fastest_matching(
                lambda tol, sp=spec, ld=loads: solve_statics_bvp(sp, [], ld, tol=tol),
                _BVP_TOLS,
                err,
                accuracy=accuracy,
                repeats=repeats,
            )
            rod_ = _fastest_matching(
                lambda rel, sp=spec, ld=loads, L=L: solve_statics(sp, [], ld, tol_m=rel * L),
                _ROD_TOLS,
                err,
                accuracy=accuracy,
                repeats=4 * repeats,
            )
            row: dict[str, Any] = {
                "rod": name,
                "case": int(case.index),
                "bvp_tol": bvp[0],
                "rod_tol_rel": rod_[0],
                "bvp_error_rel": bvp[1],
                "rod_error_rel": rod_[1],
                "bvp_s": bvp[2],
                "rod_s": rod_[2],
                "ratio": bvp[2] / rod_[2],
                "reference_success": bool(fine.success),
            }
            if bvp[0] is None or rod_[0] is None:
                row["note"] = "matched accuracy not reached"
            rows.append(row)
    ok = [r for r in rows if np.isfinite(r["ratio"])]
    return {
        "accuracy": accuracy,
        "cases": rows,
        "median_bvp_s": float(np.median([r["bvp_s"] for r in ok])) if ok else float("nan"),
        "median_rod_s": float(np.median([r["rod_s"] for r in ok])) if ok else float("nan"),
        "ratio": float(np.median([r["ratio"] for r in ok])) if ok else float("nan"),
    }


# ------------------------------------------------------------------------------------------
# PyElastica peer (optional)
# ------------------------------------------------------------------------------------------
def pyelastica_peer(*, final_time_s: float = 1.0, case_index: int = 0) -> dict[str, Any]:
    """PyElastica settling SoRoSim TPU case ``case_index`` (:mod:`softshape.validation._peers`).

    Needs the ``peers`` extra (``pyelastica``). Returns ``{"skipped": reason}`` when it is
    missing, else the wall time [s], the station error against SoRoSim [% L], the steps and the
    simulated time, and softshape's own time and error on the same case for comparison.
    """
    if importlib.util.find_spec("elastica") is None:
        return {"skipped": "pyelastica is not installed (pip install 'softshape[peers]')"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_pyelastica_sorosim(case_index, final_time_s=final_time_s)
    rod = SOROSIM_RODS["TPURod"]
    case = load_sorosim_statics(rod.path)[case_index]
    rspec, loads = sorosim_rod_spec(rod), sorosim_loads(case)
    t, _ = median_time(lambda: solve_statics(rspec, [], loads), min_repeats=10)
    sol = solve_statics(rspec, [], loads)
    err = float(np.linalg.norm(sol.at(case.s_m) - case.positions_m, axis=1).max() / rod.length_m)
    return {
        "case": f"TPURod shape {case.index}",
        "n_elements": 50,
        "wall_time_s": float(res.wall_time_s),
        "error_pct_L": float(res.error_pct_length),
        "n_steps": int(res.n_steps),
        "final_time_s": float(res.final_time_s),
        "max_speed_m_s": float(res.max_speed_m_s),
        "softshape_time_s": t,
        "softshape_error_pct_L": 100.0 * err,
    }


# ------------------------------------------------------------------------------------------
# the table
# ------------------------------------------------------------------------------------------
def _targets(robot: Any, loads: Any, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.pressure_bounds_pa.T
    return [robot.forward(rng.uniform(lo, hi), loads=loads).points(400) for _ in range(n)]


def _spline_targets(robot: Any, loads: Any, n: int, seed: int) -> list[Any]:
    """Desired shapes known by their control points (the paper's case): PH-EB splines."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.pressure_bounds_pa.T
    return [robot.forward(rng.uniform(lo, hi), loads=loads, model="ph-eb").curve for _ in range(n)]


#: a timed operation: (name, group, function, argument tuples cycled through)
_Job = tuple[str, str, Callable[..., Any], Sequence[tuple]]


def _forward_jobs(cbha: Any, fea2: Any, no: Loads, pay: Loads) -> list[_Job]:
    p_cbha = np.array([150e3, 0, 0, 0, 0, 0])
    p_paper = np.array([30e3, 60e3, 0, 0, 0, 60e3])
    warm = cbha.forward(p_cbha, loads=pay)
    p_near = p_cbha + np.array([-2e3, 0, 1e3, 0, 0, 0])
    return [
        (
            "forward rod, cbha, gravity + 200 g (cold)",
            "forward",
            lambda: cbha.forward(p_cbha, loads=pay),
            ((),),
        ),
        (
            "forward rod, cbha, gravity + 200 g (warm start, +2 kPa)",
            "forward",
            lambda: cbha.forward(p_near, loads=pay, initial=warm),
            ((),),
        ),
        ("forward rod, fea-2, gravity", "forward", lambda: fea2.forward([30e3, 30e3]), ((),)),
        (
            "forward ph-eb, cbha, no loads (closed-form arcs)",
            "forward",
            lambda: cbha.forward(p_paper, loads=no, model="ph-eb"),
            ((),),
        ),
        (
            "forward ph-eb, cbha, gravity + 200 g",
            "forward",
            lambda: cbha.forward(p_paper, loads=pay, model="ph-eb"),
            ((),),
        ),
    ]


def _inverse_jobs(cbha: Any, fea2: Any, no: Loads, pay: Loads, targets: dict) -> list[_Job]:
    """Inverse methods, cycling through seeded reachable targets."""
    free_t, pay_t, fea_t = targets["cbha free"], targets["cbha 200 g"], targets["fea-2"]
    n_t = len(free_t)
    jobs: list[_Job] = [
        (
            f"inverse ph-eb, {lab} free, PHSpline target, pressures only",
            "inverse",
            lambda t, rb=rb: rb.inverse(t, loads=no, evaluate=False),
            [(t,) for t in _spline_targets(rb, no, n_t, 104)],
        )
        for rb, lab in ((fea2, "fea-2"), (cbha, "cbha"))
    ]
    # the same targets as new spline objects made from their sections: such a spline copies
    # its sections into its kernel array on first use (ph_spline._kernel_block; one made by
    # g1_chain, as these targets and a control plan's are, is born with it, so the cycled rows
    # above also time new g1_chain targets); the wrapper's construction, ~0.6 us, is included
    jobs.append(
        (
            "inverse ph-eb, cbha free, a new PHSpline object each call, pressures only",
            "inverse",
            lambda t: cbha.inverse(PHSpline(t.sections), loads=no, evaluate=False),
            [(t,) for t in _spline_targets(cbha, no, n_t, 104)],
        )
    )
    cases = (
        ("cbha free, 400 points (fit_ph incl.), pressures only", no, False, free_t),
        ("cbha free, 400 points, with rod prediction", no, True, free_t),
        ("cbha load-aware (200 g), 400 points, pressures only", pay, False, pay_t),
        ("cbha load-aware (200 g), 400 points, with rod prediction", pay, True, pay_t),
    )
    jobs += [
        (
            f"inverse ph-eb, {what}",
            "inverse",
            lambda t, ld=ld, ev=ev: cbha.inverse(t, loads=ld, evaluate=ev),
            tgts,
        )
        for what, ld, ev, tgts in cases
    ]
    jobs += [
        (
            "inverse optimal, cbha load-aware (200 g), 400 points",
            "inverse",
            lambda t: cbha.inverse(t, loads=pay, method="optimal"),
            pay_t,
        ),
        (
            "inverse ph-eb, fea-2 gravity, 400 points, pressures only",
            "inverse",
            lambda t: fea2.inverse(t, evaluate=False),
            fea_t,
        ),
    ]
    return jobs


def _curve_jobs(
    cbha: Any, fea2: Any, fea1: Any, no: Loads, pay: Loads, targets: dict
) -> list[_Job]:
    """The PH building blocks on the robots' targets and section end poses."""
    free_t, fea_t = targets["cbha free"], targets["fea-2"]
    f1 = fea1.forward([30e3], loads=no)
    g1p = (f1.at(0.0), f1.tangents([0.0])[0], f1.tip_position, f1.tip_rotation[:, 2], fea1.length_m)
    sh = cbha.forward(np.array([30e3, 60e3, 0, 0, 0, 60e3]), loads=pay)
    br = cbha.section_breaks_m
    pos, tan = sh.at(br), sh.tangents(br)
    g1o = [(pos[k], tan[k], pos[k + 1], tan[k + 1], cbha.section_lengths_m[k]) for k in (0, 1)]
    chord = [float(np.linalg.norm(pos[k + 1] - pos[k])) for k in (0, 1)]
    c1a = [(pos[k], tan[k] * chord[k], pos[k + 1], tan[k + 1] * chord[k]) for k in (0, 1)]
    return [
        (
            "fit_ph, cbha target, 400 points (spatial)",
            "curves",
            lambda t: fit_ph(
                t,
                cbha.section_lengths_m,
                base_position=cbha.base_position_m,
                base_tangent=cbha.base_tangent,
            ),
            free_t,
        ),
        (
            "fit_ph, fea-2 target, 400 points (planar)",
            "curves",
            lambda t: fit_ph(
                t,
                fea2.section_lengths_m,
                base_position=fea2.base_position_m,
                base_tangent=fea2.base_tangent,
                planar=True,
                normal=fea2.bending_plane_normal,
            ),
            fea_t,
        ),
        (
            "PHQuintic.g1 planar (fea-1 section)",
            "curves",
            lambda: PHQuintic.g1(*g1p, angles="planar", normal=fea1.bending_plane_normal),
            ((),),
        ),
        (
            "PHQuintic.g1 optimal angles (cbha sections)",
            "curves",
            lambda *a: PHQuintic.g1(*a, angles="optimal"),
            g1o,
        ),
        ("PHQuintic.c1 (C1 Hermite, BV phases; the PH baseline)", "curves", PHQuintic.c1, c1a),
    ]


def _overhead_jobs(cbha: Any, fea2: Any, no: Loads, pay: Loads) -> list[_Job]:
    """Calls whose kernel and Python times are split (:func:`kernel_split`)."""
    spec = cbha.rod_spec()
    ld = pay.resolved(np.asarray(cbha.gravity_m_s2))
    P = np.array([150e3, 0, 0, 0, 0, 0])
    spl = {rb.name: _spline_targets(rb, no, 5, 104) for rb in (cbha, fea2)}
    return [
        (
            "solve_statics, cbha, gravity + 200 g",
            "overhead",
            lambda: solve_statics(spec, P, ld),
            ((),),
        ),
        (
            "forward rod, cbha, gravity + 200 g",
            "overhead",
            lambda: cbha.forward(P, loads=pay),
            ((),),
        ),
        *[
            (
                f"inverse ph-eb, {rb.name} free, PHSpline target, pressures only",
                "overhead",
                lambda t, rb=rb: rb.inverse(t, loads=no, evaluate=False),
                [(t,) for t in spl[rb.name]],
            )
            for rb in (fea2, cbha)
        ],
        (
            "inverse ph-eb, cbha free, a new PHSpline object each call, pressures only",
            "overhead",
            lambda t: cbha.inverse(PHSpline(t.sections), loads=no, evaluate=False),
            [(t,) for t in spl["cbha"]],
        ),
    ]


def run_bench(*, quick: bool = False, peers: bool = False) -> dict[str, Any]:
    """Median times of every model and method (the ``softshape bench`` table).

    Parameters
    ----------
    quick : bool
        Smaller time budgets and one SoRoSim case per rod for the ``solve_bvp`` ratio (about
        5 s instead of about 15 s on a 2-core machine).
    peers : bool
        Also run PyElastica (the ``peers`` extra; a few seconds).

    Returns
    -------
    dict
        ``machine`` (:func:`machine_info`), ``rows`` (list of ``{"name", "group",
        "median_s", "n_calls", "note"}``), ``overhead`` (list of ``{"name"}`` plus the keys
        of :func:`softshape.validation._overhead.kernel_split`: kernel and Python time of one
        call), ``bvp_ratio`` (:func:`bvp_ratio`), ``pyelastica`` (:func:`pyelastica_peer` or
        ``{"skipped": reason}``), ``quick``, ``wall_time_s``.
    """
    t_start = time.perf_counter()
    machine = machine_info()  # before the run: its load average is the one the timings met
    budget = 0.1 if quick else 0.4
    mr = 3 if quick else 7
    n_t = 3 if quick else 5
    no = Loads(gravity=(0.0, 0.0, 0.0))
    cbha, fea2, fea1 = load_robot("cbha"), load_robot("fea-2"), load_robot("fea-1")
    pay = cbha.loads(scenario="payload-200g")
    rows: list[dict[str, Any]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        targets = {
            "cbha free": [(t,) for t in _targets(cbha, no, n_t, 101)],
            "cbha 200 g": [(t,) for t in _targets(cbha, pay, n_t, 102)],
            "fea-2": [(t,) for t in _targets(fea2, None, n_t, 103)],
        }
        jobs = [
            *_forward_jobs(cbha, fea2, no, pay),
            *_inverse_jobs(cbha, fea2, no, pay, targets),
            *_curve_jobs(cbha, fea2, fea1, no, pay, targets),
        ]
        for name, group, fn, args in jobs:
            med, n = median_time(fn, args, min_repeats=mr, budget_s=budget)
            rows.append({"name": name, "group": group, "median_s": med, "n_calls": n, "note": ""})
        overhead = [
            {"name": name, **kernel_split(fn, args, calls=60 if quick else 300)}
            for name, _, fn, args in _overhead_jobs(cbha, fea2, no, pay)
        ]
        ratio = bvp_ratio(cases_per_rod=1 if quick else 3, repeats=3 if quick else 5)
        peer = pyelastica_peer() if peers else {"skipped": "not requested (use --peers)"}
    return {
        "machine": machine,
        "quick": bool(quick),
        "rows": rows,
        "overhead": overhead,
        "bvp_ratio": ratio,
        "pyelastica": peer,
        "wall_time_s": time.perf_counter() - t_start,
    }
