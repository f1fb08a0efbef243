"""The paper's experiments (Section V, Figs. 8-11, Table IV), reproduced against the rod model.

The paper validates PH-EB against motion capture, Ansys and a length-free PH baseline on real
robots. softshape has no rig: the "real robot" here is the Kirchhoff rod model
(:func:`softshape.mechanics.solve_statics`, itself checked against SoRoSim's independent data in
:func:`rod_vs_sorosim`), and every target shape is a rod-model shape at seeded random pressures
within the chambers' bounds (reachable by construction). Each function returns a plain dict of
numbers (SI units, plus the same in % of the robot length ``L`` where useful) and, under the key
``"figure"``, the arrays (and grasp plans) the report's figures need; the report writes
everything but ``"figure"`` to ``results.json``.

Experiments
-----------
1. :func:`cbha_free` (Fig. 10): "PH" (a C1 Hermite PH quintic per section through the rod's
   section end poses, no length constraint) against "PH-EB modeling" (PH quintics of the
   prescribed section lengths through the same poses), plus the PH-EB and optimal inverse round
   trips.
2. :func:`cbha_payload` (Table IV): 200 g at the tip; "PH, loads ignored", "PH-EB load-aware",
   "optimal".
3. :func:`fingers` (Figs. 8-9): grasp shapes of the ball and the mango with fea-1 and fea-2.
4. :func:`rod_vs_sorosim`: the rod solver against SoRoSim's published statics.
5. :func:`speed`: the speed table (:func:`softshape.validation.bench.run_bench`).
6. :func:`sensitivity`: the inverse solved with E or Psi off by +-20 %, applied to the nominal
   robot.

Error measure (as :func:`softshape.models.inverse.shape_errors` and the paper's "400 points"):
the model shape and the target are both sampled at 400 points uniform in *their own* arc length
and paired by index; the shape mean error (SME) is the mean distance, the tip error (MTE) the
distance of the last pair. A curve of the wrong length (the PH baseline) is penalised by this
pairing even when it passes close to the target, which is the paper's point.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

__all__ = [
    "N_POINTS",
    "PAPER",
    "PAPER_LIKE_KPA",
    "SEEDS",
    "cbha_free",
    "cbha_payload",
    "fingers",
    "paired_errors",
    "ph_baseline",
    "rod_vs_sorosim",
    "run_all",
    "scaled_robot",
    "sensitivity",
    "speed",
    "stats",
]

#: points of every shape comparison (the paper's 400)
N_POINTS = 400

#: seeds of the random targets
SEEDS = {"cbha_free": 2021, "cbha_payload": 2022, "sensitivity": 2023}

#: the "paper-like" CBHA bend of Figs. 10-11 [kPa]: section 1 towards +x (P1 : P2 = 1 : 2),
#: section 2 by its third bellows (towards -x +y), a spatial S-bend with the tip ~58 mm off axis
PAPER_LIKE_KPA = (30.0, 60.0, 0.0, 0.0, 0.0, 60.0)

#: the paper's published numbers (Section V), for side-by-side tables
PAPER: dict[str, Any] = {
    "cbha_free": {
        "ph_sme_mm": 4.4,
        "ph_sme_pct_L": 1.5,
        "ph_eb_sme_mm": 2.3,
        "ph_eb_sme_pct_L": 0.7,
    },
    "cbha_payload": {
        "ph": {
            "sme_mm": 12.3,
            "sme_pct_L": 4.1,
            "mte_mm": 11.2,
            "mte_pct_L": 3.7,
            "time_s": 0.00031,
        },
        "ph_eb": {
            "sme_mm": 7.1,
            "sme_pct_L": 2.4,
            "mte_mm": 3.8,
            "mte_pct_L": 1.26,
            "time_s": 0.0004,
        },
    },
    "fingers": {
        "fea-1/mango": "max error 8 mm (9.2 % L), experiment vs desired shape (Fig. 9a)",
        "fea-2/mango": "mean error up to 5 mm (4.2 % L), max 7 mm (5.83 % L) (Fig. 9b)",
    },
}

#: the heuristic end speed of the PH baseline (see :func:`ph_baseline`)
PH_SPEED_RULE = "chord"


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------
def stats(values: object, length_m: float) -> dict[str, float]:
    """Mean, median and max of distances [m], also in % of ``length_m``; ``n``; nan-safe."""
    v = np.asarray(values, dtype=float).reshape(-1)
    out: dict[str, float] = {"n": int(v.size)}
    for name, fn in (("mean", np.nanmean), ("median", np.nanmedian), ("max", np.nanmax)):
        x = float(fn(v)) if v.size and np.any(np.isfinite(v)) else float("nan")
        out[f"{name}_m"] = x
        out[f"{name}_pct_L"] = 100.0 * x / length_m
    return out


def paired_errors(points: np.ndarray, target: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """SME, tip error, max error [m] and the distances of index-paired point lists (N, 3)."""
    d = np.linalg.norm(np.asarray(points) - np.asarray(target), axis=1)
    return float(d.mean()), float(d[-1]), float(d.max()), d


@contextlib.contextmanager
def _no_curve_warnings() -> Iterator[None]:
    """Silence :class:`softshape.curves.CurveWarning` (near-cusp members while fitting)."""
    from ..curves import CurveWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        yield


def _timed(fn: Callable[[], Any], repeats: int) -> tuple[Any, list[float]]:
    """``fn()`` called ``repeats`` times: the first result and every wall time [s]."""
    times, out = [], None
    for i in range(max(int(repeats), 1)):
        t0 = time.perf_counter()
        r = fn()
        times.append(time.perf_counter() - t0)
        if i == 0:
            out = r
    return out, times


def _random_pressures(robot: Any, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.pressure_bounds_pa.T
    return [rng.uniform(lo, hi) for _ in range(int(n))]


def _no_loads() -> Any:
    from ..mechanics.loads import Loads

    return Loads(gravity=(0.0, 0.0, 0.0))


def ph_baseline(robot: Any, shape: Any, *, speed_rule: str = PH_SPEED_RULE) -> Any:
    """The length-free "PH" baseline: one C1 Hermite PH quintic per section (Farouki).

    Each section ``k`` is :meth:`softshape.PHQuintic.c1` through the shape's section end
    points with end derivative vectors ``d = lambda_k l_k t`` (``t`` the unit tangents of the
    shape there) and the BV phases. Heuristic for the speed: ``speed_rule="chord"`` (default)
    takes ``lambda_k l_k = |p_{k+1} - p_k|``, the section's chord (the classical choice for
    Hermite interpolation, which gives a near-circular arc of roughly the right speed);
    ``"length"`` takes ``lambda_k = 1``, ``|d| = l_k``. Neither constrains the arc length:
    the curve's length differs from ``l_k``, which is the difference the paper measures.

    Parameters
    ----------
    robot : Robot
    shape : Shape
        Source of the section end poses (the rod model's shape).
    speed_rule : {"chord", "length"}

    Returns
    -------
    PHSpline
    """
    from ..curves import PHQuintic, PHSpline

    br = robot.section_breaks_m
    pos = np.asarray(shape.at(br))
    tan = np.asarray(shape.tangents(br))
    tan = tan / np.linalg.norm(tan, axis=1, keepdims=True)
    qs = []
    for k, lk in enumerate(robot.section_lengths_m):
        if speed_rule == "chord":
            sp = float(np.linalg.norm(pos[k + 1] - pos[k]))
        elif speed_rule == "length":
            sp = float(lk)
        else:
            from .._validation import SoftshapeError

            raise SoftshapeError(f"speed_rule = {speed_rule!r}: expected 'chord' or 'length'")
        qs.append(PHQuintic.c1(pos[k], sp * tan[k], pos[k + 1], sp * tan[k + 1]))
    return PHSpline.from_quintics(qs)


def _method_block(label: str, L: float, **lists: list[float]) -> dict[str, Any]:
    out: dict[str, Any] = {"label": label}
    for name, vals in lists.items():
        out[name] = [float(v) for v in vals]
        if name.endswith("_m"):
            out[f"{name[:-2]}_stats"] = stats(vals, L)
        elif name.endswith("_s"):
            v = np.asarray(vals, dtype=float)
            out[f"{name[:-2]}_median_s"] = float(np.median(v)) if v.size else float("nan")
    return out


# ------------------------------------------------------------------------------------------
# 1. CBHA, free case (Fig. 10)
# ------------------------------------------------------------------------------------------
def cbha_free(
    *, n_targets: int = 20, seed: int = SEEDS["cbha_free"], repeats: int = 3
) -> dict[str, Any]:
    """CBHA without loads: the length-free PH baseline against PH-EB (the paper's Fig. 10).

    Targets: the rod shapes (no gravity, no payload) at ``n_targets`` seeded uniform random
    pressure vectors within the bounds, plus the paper-like bend :data:`PAPER_LIKE_KPA` (last).
    For each target (400 points uniform in arc length):

    - ``ph``: :func:`ph_baseline` through the rod's section end poses (chord speed rule);
      ``ph_length_speed`` the same with ``|d| = l_k``;
    - ``ph_eb``: the PH-EB forward model (``robot.forward(P, model="ph-eb")``: PH quintics of
      the prescribed section lengths through the same poses);
    - ``ph_eb_inverse``, ``optimal``: the inverse round trips (pressures from the target, shape
      predicted by the rod model), as the PH-EB issue's accuracy targets measure them.

    Parameters
    ----------
    n_targets : int
        Random targets (the paper-like bend is added).
    seed : int
    repeats : int
        Calls per target of the inverse methods for their median times.

    Returns
    -------
    dict
        ``methods`` (per method the per-target ``sme_m``, ``mte_m``, ``max_m`` lists, their
        ``*_stats``; the PH baselines also ``length_m`` and ``length_error_m``; the inverses
        ``success`` and ``time_s``), ``targets`` (pressures), ``paper``, ``ph_eb_beats_ph``,
        ``figure`` (the paper-like case's arrays).
    """
    import softshape

    robot = softshape.load_robot("cbha")
    L = robot.length_m
    no = _no_loads()
    press = [*_random_pressures(robot, n_targets, seed), np.asarray(PAPER_LIKE_KPA) * 1e3]
    names = [f"random {i + 1}" for i in range(int(n_targets))] + ["paper-like bend"]
    acc: dict[str, dict[str, list]] = {
        k: {"sme_m": [], "mte_m": [], "max_m": []}
        for k in ("ph", "ph_length_speed", "ph_eb", "ph_eb_inverse", "optimal")
    }
    for k in ("ph", "ph_length_speed"):
        acc[k]["length_m"], acc[k]["length_error_m"] = [], []
    for k in ("ph_eb_inverse", "optimal"):
        acc[k]["success"], acc[k]["time_s"] = [], []
    fig: dict[str, Any] = {}
    with _no_curve_warnings():
        # warm-up (numba kernels load from the cache on first use)
        warm = robot.forward(press[-1], loads=no).points(N_POINTS)
        robot.inverse(warm, loads=no, method="optimal")
        for P, name in zip(press, names, strict=True):
            rod = robot.forward(P, loads=no)
            tgt = rod.points(N_POINTS)
            for key, rule in (("ph", "chord"), ("ph_length_speed", "length")):
                ph = ph_baseline(robot, rod, speed_rule=rule)
                e = paired_errors(ph.points(N_POINTS), tgt)
                for f, v in zip(("sme_m", "mte_m", "max_m"), e[:3], strict=True):
                    acc[key][f].append(v)
                acc[key]["length_m"].append(float(ph.length))
                acc[key]["length_error_m"].append(float(ph.length) - L)
                if key == "ph":
                    ph_curve, e_ph = ph, e
            eb = robot.forward(P, loads=no, model="ph-eb")
            e_eb = paired_errors(eb.points(N_POINTS), tgt)
            for f, v in zip(("sme_m", "mte_m", "max_m"), e_eb[:3], strict=True):
                acc["ph_eb"][f].append(v)
            results = {}
            for key, method in (("ph_eb_inverse", "ph-eb"), ("optimal", "optimal")):
                res, ts = _timed(
                    lambda m=method, t=tgt: robot.inverse(t, loads=no, method=m), repeats
                )
                results[key] = res
                acc[key]["sme_m"].append(res.sme_m)
                acc[key]["mte_m"].append(res.mte_m)
                acc[key]["max_m"].append(res.max_error_m)
                acc[key]["success"].append(bool(res.success))
                acc[key]["time_s"].extend(ts)
            if name == "paper-like bend":
                s = np.linspace(0.0, L, N_POINTS)
                inv = results["ph_eb_inverse"]
                fig = {
                    "s_m": s,
                    "target": tgt,
                    "ph": ph_curve.points(N_POINTS),
                    "ph_eb": eb.points(N_POINTS),
                    "control_points": np.asarray(eb.control_points),
                    "ph_control_points": np.asarray(ph_curve.control_points),
                    "inverse": inv.shape.points(N_POINTS),
                    "err_ph": e_ph[3],
                    "err_ph_eb": e_eb[3],
                    "err_inverse": np.asarray(inv.errors_m),
                    "pressures_pa": P,
                    "inverse_pressures_pa": inv.pressures_pa,
                }
    labels = {
        "ph": "PH (C1 Hermite, no length constraint, end speed = chord)",
        "ph_length_speed": "PH (C1 Hermite, end speed = l_k)",
        "ph_eb": "PH-EB modeling (prescribed section lengths)",
        "ph_eb_inverse": "PH-EB inverse -> rod (round trip)",
        "optimal": "optimal inverse -> rod (round trip)",
    }
    methods = {
        k: _method_block(labels[k], L, **{f: v for f, v in d.items() if f != "success"})
        for k, d in acc.items()
    }
    for k in ("ph_eb_inverse", "optimal"):
        methods[k]["success"] = acc[k]["success"]
        methods[k]["n_success"] = int(sum(acc[k]["success"]))
    sme_ph = np.asarray(acc["ph"]["sme_m"])
    sme_eb = np.asarray(acc["ph_eb"]["sme_m"])
    i_pl = len(press) - 1
    return {
        "robot": "cbha",
        "length_m": L,
        "loads": "none (no gravity, no payload)",
        "n_targets": len(press),
        "seed": int(seed),
        "repeats": int(repeats),
        "ph_speed_rule": (
            "norm(d_k) = chord norm(p_{k+1} - p_k) (lambda_k = chord / l_k), BV phases"
        ),
        "targets": [
            {"name": n, "pressures_pa": [float(x) for x in p]}
            for n, p in zip(names, press, strict=True)
        ],
        "methods": methods,
        "paper_like": {
            "pressures_pa": [float(x) for x in press[-1]],
            **{
                f"{k}_sme_m": float(acc[k]["sme_m"][i_pl])
                for k in ("ph", "ph_eb", "ph_eb_inverse", "optimal")
            },
            **{
                f"{k}_mte_m": float(acc[k]["mte_m"][i_pl])
                for k in ("ph", "ph_eb", "ph_eb_inverse", "optimal")
            },
        },
        "ph_eb_beats_ph": bool(sme_eb.mean() < sme_ph.mean()),
        "ph_eb_better_count": int(np.sum(sme_eb < sme_ph)),
        "paper": PAPER["cbha_free"],
        "figure": fig,
    }


# ------------------------------------------------------------------------------------------
# 2. CBHA with a 200 g payload (Table IV, Fig. 11)
# ------------------------------------------------------------------------------------------
def cbha_payload(
    *, n_targets: int = 20, seed: int = SEEDS["cbha_payload"], repeats: int = 3
) -> dict[str, Any]:
    """CBHA under gravity and a 200 g tip payload: the paper's Table IV.

    Targets: rod shapes under ``robot.loads(scenario="payload-200g")`` at ``n_targets`` seeded
    random pressures, plus the paper-like bend under the same loads (last). Methods:

    - ``ph_loads_ignored`` ("PH modeling" of the paper: a kinematic model that knows nothing of
      the loads): the PH-EB inverse solved as if there were no loads (the pressures that give
      the target shape to the unloaded robot), applied to the loaded robot;
    - ``ph_eb_load_aware``: the PH-EB inverse with the loads' moments along the target;
    - ``optimal``: bounded least squares on the rod model, started from PH-EB.

    Errors are those of the loaded robot's rod shape under the method's pressures against the
    target. Times per solve: the pressures alone (``evaluate=False``) for the two PH methods,
    as a controller calls them (the paper's "time cost"); the whole solve for ``optimal``
    (``time_full_s``: the PH methods including the rod prediction of the shape).

    Returns
    -------
    dict
        ``methods`` with per-target ``sme_m``, ``mte_m``, ``max_m``, ``time_s``, ``success``
        and stats; ``aware_beats_ignored``; ``paper`` (Table IV); ``figure``.
    """
    import softshape

    from ..models.inverse import shape_errors

    robot = softshape.load_robot("cbha")
    L = robot.length_m
    no = _no_loads()
    pay = robot.loads(scenario="payload-200g")
    press = [*_random_pressures(robot, n_targets, seed), np.asarray(PAPER_LIKE_KPA) * 1e3]
    names = [f"random {i + 1}" for i in range(int(n_targets))] + ["paper-like bend"]
    keys = ("ph_loads_ignored", "ph_eb_load_aware", "optimal")
    acc = {
        k: {"sme_m": [], "mte_m": [], "max_m": [], "time_s": [], "time_full_s": [], "success": []}
        for k in keys
    }
    fig: dict[str, Any] = {}
    tol = 0.01 * L
    with _no_curve_warnings():
        warm = robot.forward(press[-1], loads=pay).points(N_POINTS)
        robot.inverse(warm, loads=pay, method="optimal")
        for P, name in zip(press, names, strict=True):
            tgt = robot.forward(P, loads=pay).points(N_POINTS)
            shapes = {}
            for key, ld in (("ph_loads_ignored", no), ("ph_eb_load_aware", pay)):
                res, ts = _timed(
                    lambda t=tgt, ld=ld: robot.inverse(t, loads=ld, evaluate=False), repeats
                )
                t0 = time.perf_counter()
                shp = robot.forward(res.pressures_pa, loads=pay)
                t_eval = time.perf_counter() - t0
                sme, mte, mx, d = shape_errors(shp, tgt)
                acc[key]["sme_m"].append(sme)
                acc[key]["mte_m"].append(mte)
                acc[key]["max_m"].append(mx)
                acc[key]["time_s"].extend(ts)
                acc[key]["time_full_s"].extend([t + t_eval for t in ts])
                acc[key]["success"].append(bool(shp.success and res.success and sme <= tol))
                shapes[key] = (shp, d, res)
            res, ts = _timed(lambda t=tgt: robot.inverse(t, loads=pay, method="optimal"), repeats)
            acc["optimal"]["sme_m"].append(res.sme_m)
            acc["optimal"]["mte_m"].append(res.mte_m)
            acc["optimal"]["max_m"].append(res.max_error_m)
            acc["optimal"]["time_s"].extend(ts)
            acc["optimal"]["time_full_s"].extend(ts)
            acc["optimal"]["success"].append(bool(res.success))
            shapes["optimal"] = (res.shape, np.asarray(res.errors_m), res)
            if name == "paper-like bend":
                ign, aw, opt = (shapes[k] for k in keys)
                fig = {
                    "s_m": np.linspace(0.0, L, N_POINTS),
                    "target": tgt,
                    "ph_loads_ignored": ign[0].points(N_POINTS),
                    "ph_eb_load_aware": aw[0].points(N_POINTS),
                    "optimal": opt[0].points(N_POINTS),
                    "control_points": np.asarray(aw[2].target_fit.control_points),
                    "err_ph_loads_ignored": ign[1],
                    "err_ph_eb_load_aware": aw[1],
                    "err_optimal": opt[1],
                    "pressures_pa": P,
                }
    labels = {
        "ph_loads_ignored": "PH, loads ignored",
        "ph_eb_load_aware": "PH-EB load-aware",
        "optimal": "optimal (rod least squares)",
    }
    methods = {}
    for k in keys:
        d = {f: v for f, v in acc[k].items() if f != "success"}
        methods[k] = _method_block(labels[k], L, **d)
        methods[k]["success"] = acc[k]["success"]
        methods[k]["n_success"] = int(sum(acc[k]["success"]))
    ign = np.asarray(acc["ph_loads_ignored"]["sme_m"])
    aw = np.asarray(acc["ph_eb_load_aware"]["sme_m"])
    i_pl = len(press) - 1
    return {
        "robot": "cbha",
        "length_m": L,
        "loads": "gravity (0, 0, -9.81) m/s^2 + 200 g at the tip",
        "n_targets": len(press),
        "seed": int(seed),
        "repeats": int(repeats),
        "targets": [
            {"name": n, "pressures_pa": [float(x) for x in p]}
            for n, p in zip(names, press, strict=True)
        ],
        "methods": methods,
        "paper_like": {
            "pressures_pa": [float(x) for x in press[-1]],
            **{f"{k}_sme_m": float(acc[k]["sme_m"][i_pl]) for k in keys},
            **{f"{k}_mte_m": float(acc[k]["mte_m"][i_pl]) for k in keys},
        },
        "aware_beats_ignored": bool(aw.mean() < ign.mean()),
        "aware_better_count": int(np.sum(aw < ign)),
        "paper": PAPER["cbha_payload"],
        "figure": fig,
    }


# ------------------------------------------------------------------------------------------
# 3. Fingers (Figs. 8-9)
# ------------------------------------------------------------------------------------------
def fingers(
    *, objects: tuple[str, ...] = ("ball", "mango"), robots: tuple[str, ...] = ("fea-1", "fea-2")
) -> dict[str, Any]:
    """Grasp shapes of the built-in objects with the fingers (the paper's Figs. 8-9).

    :func:`softshape.planning.grasp.plan_grasp` (default width and approach, no gravity, the
    grasp in the horizontal plane as in the paper): per finger the desired shape (the contour
    arc, offset by the half thickness), the PH-EB pressures and the rod model's shape under
    them; the error along the length (200 points), its mean and max.

    Returns
    -------
    dict
        ``cases``: ``"<robot>/<object>"`` -> per-finger ``sme_m``, ``max_error_m``,
        ``pressures_pa``, ``success``, ``message`` and the case's ``sme_m`` / ``max_error_m``
        (mean / max over both fingers), in m and % L; ``paper``; ``figure`` (the plans and the
        errors along the length).
    """
    import softshape
    from softshape.planning.grasp import plan_grasp

    cases: dict[str, Any] = {}
    fig: dict[str, Any] = {"plans": {}, "errors": {}}
    with _no_curve_warnings():
        for rb in robots:
            robot = softshape.load_robot(rb)
            L = robot.length_m
            for obj in objects:
                t0 = time.perf_counter()
                plan = plan_grasp(obj, robot)
                dt = time.perf_counter() - t0
                key = f"{rb}/{obj}"
                fl = []
                for f in plan.fingers:
                    fl.append(
                        {
                            "side": int(f.side),
                            "sme_m": float(f.sme_m),
                            "sme_pct_L": 100.0 * f.sme_m / L,
                            "max_error_m": float(f.max_error_m),
                            "max_error_pct_L": 100.0 * f.max_error_m / L,
                            "tip_error_m": float(f.errors_m[-1]),
                            "pressures_pa": [float(x) for x in f.pressures_pa],
                            "success": bool(f.success),
                            "message": str(f.message),
                        }
                    )
                sme = float(np.mean([f["sme_m"] for f in fl]))
                mx = float(np.max([f["max_error_m"] for f in fl]))
                cases[key] = {
                    "robot": rb,
                    "object": obj,
                    "length_m": L,
                    "width_m": float(plan.width_m),
                    "fingers": fl,
                    "sme_m": sme,
                    "sme_pct_L": 100.0 * sme / L,
                    "max_error_m": mx,
                    "max_error_pct_L": 100.0 * mx / L,
                    "success": bool(plan.success),
                    "time_s": dt,
                }
                fig["plans"][key] = plan
                fig["errors"][key] = [
                    (np.linspace(0.0, L, f.errors_m.size), np.asarray(f.errors_m))
                    for f in plan.fingers
                ]
    return {"cases": cases, "paper": PAPER["fingers"], "figure": fig}


# ------------------------------------------------------------------------------------------
# 4. Rod solver vs SoRoSim
# ------------------------------------------------------------------------------------------
def rod_vs_sorosim(*, bvp_cases: int = 0) -> dict[str, Any]:
    """The rod solver on every shipped SoRoSim shape (both rods): station errors.

    Every shape of both files (TPU rod 0.4 m, spring-steel rod 0.6 m; gravity, a mid-span and a
    tip wrench in 3D): :func:`softshape.mechanics.solve_statics` at its default tolerance, the
    distance at each of the 14 published stations but the clamp (exact), divided by ``L``. The
    file rounds positions to 0.1 mm. With ``bvp_cases > 0``, the first ``bvp_cases`` shapes of
    each rod are also solved by the independent
    :func:`~softshape.mechanics.bvp_reference.solve_statics_bvp` (``tol = 1e-8``): its own
    error against SoRoSim and its distance to the rod solver, which separates solver error from
    the data's rounding and model differences.

    Returns
    -------
    dict
        ``rods``: per rod ``n_cases``, ``n_success``, ``worst`` (case, station arc length,
        error in m and fraction of L), percentiles, histogram (``bins_pct_L``, ``counts``),
        per-case max errors, median solve time, and the ``solve_bvp`` cross-check;
        ``figure``: all station errors per rod.
    """
    from ..io.sorosim import SOROSIM_RODS, load_sorosim_statics, sorosim_loads, sorosim_rod_spec
    from ..mechanics.bvp_reference import solve_statics_bvp
    from ..mechanics.rod import solve_statics

    rods: dict[str, Any] = {}
    fig: dict[str, Any] = {}
    bins = np.logspace(-4, 0, 17)  # % L
    for name, rod in SOROSIM_RODS.items():
        cases = load_sorosim_statics(rod.path)
        spec = sorosim_rod_spec(rod)
        L = rod.length_m
        solve_statics(spec, [], sorosim_loads(cases[0]))  # warm-up
        errs, per_case, ok, times = [], [], 0, []
        for c in cases:
            ld = sorosim_loads(c)
            t0 = time.perf_counter()
            sol = solve_statics(spec, [], ld)
            times.append(time.perf_counter() - t0)
            ok += bool(sol.success)
            e = np.linalg.norm(sol.at(c.s_m) - c.positions_m, axis=1)
            errs.append(e)
            per_case.append(float(e.max()))
        keep = np.asarray(cases[0].s_m) > 0  # the clamp station is exact by construction
        E = np.asarray(errs)[:, keep]  # (n_cases, 13) [m]
        i, j = np.unravel_index(int(np.argmax(E)), E.shape)
        counts, _ = np.histogram(np.clip(100.0 * E.ravel() / L, bins[0], bins[-1]), bins=bins)
        entry: dict[str, Any] = {
            "length_m": L,
            "n_cases": len(cases),
            "n_stations": int(E.size),
            "n_success": int(ok),
            "worst": {
                "case": int(cases[i].index),
                "station_s_m": float(np.asarray(cases[i].s_m)[keep][j]),
                "error_m": float(E[i, j]),
                "error_rel_L": float(E[i, j] / L),
            },
            "median_rel_L": float(np.median(E) / L),
            "p95_rel_L": float(np.percentile(E, 95) / L),
            "mean_rel_L": float(np.mean(E) / L),
            "histogram": {"bins_pct_L": bins.tolist(), "counts": counts.tolist()},
            "per_case_max_rel_L": [float(x / L) for x in per_case],
            "median_time_s": float(np.median(times)),
        }
        if bvp_cases > 0:
            eb, diff = [], []
            for c in cases[: int(bvp_cases)]:
                ld = sorosim_loads(c)
                b = solve_statics_bvp(spec, [], ld, tol=1e-8)
                sol = solve_statics(spec, [], ld)
                s = np.linspace(0.0, L, 41)
                eb.append(float(np.linalg.norm(b.at(c.s_m) - c.positions_m, axis=1).max() / L))
                diff.append(float(np.linalg.norm(b.at(s) - sol.at(s), axis=1).max() / L))
            entry["bvp_check"] = {
                "n_cases": len(eb),
                "bvp_worst_rel_L": float(max(eb)),
                "rod_vs_bvp_max_rel_L": float(max(diff)),
            }
        rods[name] = entry
        fig[name] = E / L
    return {"rods": rods, "figure": fig}


# ------------------------------------------------------------------------------------------
# 5. Speed
# ------------------------------------------------------------------------------------------
def speed(*, quick: bool = False, peers: bool = False) -> dict[str, Any]:
    """The speed table (:func:`softshape.validation.bench.run_bench`)."""
    from .bench import run_bench

    return run_bench(quick=quick, peers=peers)


# ------------------------------------------------------------------------------------------
# 6. Sensitivity to E and Psi
# ------------------------------------------------------------------------------------------
def scaled_robot(robot: Any, *, youngs_factor: float = 1.0, psi_factor: float = 1.0) -> Any:
    """A copy of ``robot`` with every section's E and every chamber's Psi scaled."""
    secs = tuple(
        dataclasses.replace(s, youngs_modulus_pa=s.youngs_modulus_pa * youngs_factor)
        for s in robot.sections
    )
    chs = tuple(dataclasses.replace(c, psi_m3=c.psi_m3 * psi_factor) for c in robot.chambers)
    return dataclasses.replace(robot, sections=secs, chambers=chs)


def _sens_loads(robot: Any) -> tuple[Any, str]:
    if robot.name == "cbha":
        return robot.loads(scenario="payload-200g"), "gravity + 200 g at the tip"
    return robot.loads(), "own weight (default gravity)"


def sensitivity(
    *,
    n_targets: int = 8,
    seed: int = SEEDS["sensitivity"],
    factors: tuple[float, ...] = (0.8, 1.2),
    robots: tuple[str, ...] = ("cbha", "fea-2"),
) -> dict[str, Any]:
    """Effect of a wrong E or Psi (uncalibrated robot) on the inverse methods.

    Targets: rod shapes of the *nominal* robot under its loads (cbha: gravity + 200 g; fea-2:
    its weight) at ``n_targets`` seeded random pressures. The inverse (``ph-eb`` and
    ``optimal``) is solved with a robot whose E (all sections) or, separately, Psi (all
    chambers) is multiplied by each factor; the pressures are applied to the nominal (true)
    robot and its shape is compared with the target (SME, tip error). ``nominal`` is the
    unperturbed inverse.

    Returns
    -------
    dict
        ``robots``: per robot the loads, ``cases`` (``"nominal"``, ``"E x0.8"``, ...) with per
        method the per-target ``sme_m``, ``mte_m`` and their stats.
    """
    import softshape

    out: dict[str, Any] = {"factors": list(factors), "n_targets": int(n_targets), "seed": int(seed)}
    rob_out: dict[str, Any] = {}
    with _no_curve_warnings():
        for rb in robots:
            nominal = softshape.load_robot(rb)
            L = nominal.length_m
            loads, desc = _sens_loads(nominal)
            targets = [
                nominal.forward(P, loads=loads).points(N_POINTS)
                for P in _random_pressures(nominal, n_targets, seed)
            ]
            variants = [("nominal", nominal)]
            for f in factors:
                variants.append((f"E x{f:g}", scaled_robot(nominal, youngs_factor=f)))
            for f in factors:
                variants.append((f"Psi x{f:g}", scaled_robot(nominal, psi_factor=f)))
            cases: dict[str, Any] = {}
            for vname, model in variants:
                per: dict[str, Any] = {}
                for method in ("ph-eb", "optimal"):
                    sme, mte = [], []
                    for tgt in targets:
                        res = model.inverse(tgt, loads=loads, method=method)
                        if model is nominal:
                            shp = res.shape
                        else:
                            shp = nominal.forward(res.pressures_pa, loads=loads)
                        e = paired_errors(shp.points(N_POINTS), tgt)
                        sme.append(e[0])
                        mte.append(e[1])
                    per[method] = {
                        "sme_m": sme,
                        "mte_m": mte,
                        "sme_stats": stats(sme, L),
                        "mte_stats": stats(mte, L),
                    }
                cases[vname] = per
            rob_out[rb] = {"length_m": L, "loads": desc, "cases": cases}
    out["robots"] = rob_out
    return out


# ------------------------------------------------------------------------------------------
# all
# ------------------------------------------------------------------------------------------
#: experiment parameters of the full and the quick run
SETTINGS = {
    "full": {
        "cbha_free": {"n_targets": 100, "repeats": 3},
        "cbha_payload": {"n_targets": 100, "repeats": 3},
        "rod_vs_sorosim": {"bvp_cases": 20},
        "speed": {"quick": False},
        "sensitivity": {"n_targets": 20},
    },
    "quick": {
        "cbha_free": {"n_targets": 10, "repeats": 1},
        "cbha_payload": {"n_targets": 10, "repeats": 1},
        "rod_vs_sorosim": {"bvp_cases": 0},
        "speed": {"quick": True},
        "sensitivity": {"n_targets": 4},
    },
}

EXPERIMENTS = ("cbha_free", "cbha_payload", "fingers", "rod_vs_sorosim", "speed", "sensitivity")


def run_all(
    *,
    quick: bool = False,
    peers: bool | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, Any]:
    """Run the six experiments (:data:`SETTINGS` ``"quick"`` or ``"full"``).

    Parameters
    ----------
    quick : bool
        Fewer targets and repeats (CI; under 2 minutes).
    peers : bool, optional
        Run PyElastica in the speed experiment; default: in the full run when it is installed.
    progress : callable, optional
        Called as ``progress(experiment_name, seconds)`` after each experiment.

    Returns
    -------
    dict
        ``meta`` (machine, versions, date, mode, settings, wall times) and one entry per
        experiment (:data:`EXPERIMENTS`).
    """
    import importlib.util

    from .bench import machine_info

    mode = "quick" if quick else "full"
    cfg = {k: dict(v) for k, v in SETTINGS[mode].items()}
    if peers is None:
        peers = (not quick) and importlib.util.find_spec("elastica") is not None
    cfg["speed"]["peers"] = bool(peers)
    funcs: dict[str, Callable[..., dict]] = {
        "cbha_free": cbha_free,
        "cbha_payload": cbha_payload,
        "fingers": fingers,
        "rod_vs_sorosim": rod_vs_sorosim,
        "speed": speed,
        "sensitivity": sensitivity,
    }
    out: dict[str, Any] = {}
    walls: dict[str, float] = {}
    t_all = time.perf_counter()
    for name in EXPERIMENTS:
        t0 = time.perf_counter()
        out[name] = funcs[name](**cfg.get(name, {}))
        walls[name] = time.perf_counter() - t0
        if progress is not None:
            progress(name, walls[name])
    out["meta"] = {
        **machine_info(),
        "mode": mode,
        "settings": cfg,
        "wall_time_s": {**walls, "total": time.perf_counter() - t_all},
    }
    return out
