"""The validation report: ``report.md``, ``results.json`` and PNG figures from :func:`run_all`.

:func:`write_report` takes the dict of :func:`softshape.validation.experiments.run_all` and
writes into a folder:

- ``results.json``: every number of the report (the experiments' dicts without their
  ``"figure"`` arrays; SI units, non-finite numbers as ``null``), the machine, versions and
  date, and the accuracy checks (:func:`accuracy_checks`);
- ``report.md``: one section per experiment with its tables in mm, % L and ms, the checks,
  the figures and how to reproduce;
- PNG figures (matplotlib, Agg, axes in mm; legends as the paper's: desired shape, PH
  modeling, PH-EB modeling, control points), see :data:`FIGURES`;
- ``cbha_interactive.html`` when plotly is installed (:mod:`softshape.validation.interactive`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FIGURES", "SECTIONS", "accuracy_checks", "json_ready", "write_report"]

#: report sections (headings of report.md), in order
SECTIONS = (
    "1. CBHA, free case (Fig. 10)",
    "2. CBHA with a 200 g payload (Table IV, Fig. 11)",
    "3. Fingers (Figs. 8-9)",
    "4. Rod solver vs SoRoSim",
    "5. Speed",
    "6. Sensitivity to E and Psi",
)

#: figure file -> what it shows
FIGURES = {
    "fig10_cbha_free.png": "CBHA free case, paper-like bend: desired shape, PH modeling, PH-EB "
    "modeling with its control points (3D), and the error along the length",
    "fig11_cbha_payload.png": "CBHA with 200 g at the tip, paper-like bend: desired shape, PH "
    "modeling (loads ignored), PH-EB modeling (load-aware) with control points, error along "
    "the length",
    "fig_cbha_errors.png": "distribution over the targets of the shape mean error of every "
    "method, free case and payload",
    "fig8_grasps.png": "grasp shapes of the ball and the mango with fea-1 and fea-2",
    "fig9_finger_errors.png": "error along the finger length of every grasp",
    "fig_rod_sorosim.png": "histogram of the rod solver's station errors against SoRoSim",
    "fig_speed.png": "median time of every model and method",
    "fig_sensitivity.png": "shape mean error with E or Psi off by 20 %",
}

#: the PH-EB issue's accuracy targets, fraction of L
TARGETS = {
    "ph_eb_free_sme": 0.002,
    "ph_eb_loaded_sme": 0.005,
    "ph_eb_loaded_mte": 0.005,
    "optimal_sme": 0.0005,
    "optimal_mte": 0.001,
    "rod_sorosim": 0.001,
}


# ------------------------------------------------------------------------------------------
# numbers
# ------------------------------------------------------------------------------------------
def json_ready(obj: Any) -> Any:
    """``obj`` without ``"figure"`` entries, numpy converted, non-finite floats as ``None``."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items() if k != "figure"}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        return json_ready(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    return str(obj)


def _worst(values: list[float]) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.max(v)) if v.size else float("nan")


def accuracy_checks(results: dict[str, Any]) -> list[dict[str, Any]]:
    """The PH-EB issue's accuracy targets evaluated on the results (worst over the targets).

    Returns
    -------
    list of dict
        ``name``, ``value`` (fraction of L, or a mean error ratio), ``limit``, ``passed``.
    """
    out: list[dict[str, Any]] = []

    def add(name: str, value: float, limit: float, passed: bool | None = None) -> None:
        ok = bool(value <= limit) if passed is None else bool(passed)
        out.append({"name": name, "value": value, "limit": limit, "passed": ok and value == value})

    fr = results.get("cbha_free")
    if fr:
        L = fr["length_m"]
        m = fr["methods"]
        add(
            "cbha free: PH-EB round trip, worst SME / L",
            _worst(m["ph_eb_inverse"]["sme_m"]) / L,
            TARGETS["ph_eb_free_sme"],
        )
        add(
            "cbha free: optimal, worst SME / L",
            _worst(m["optimal"]["sme_m"]) / L,
            TARGETS["optimal_sme"],
        )
        add(
            "cbha free: optimal, worst tip error / L",
            _worst(m["optimal"]["mte_m"]) / L,
            TARGETS["optimal_mte"],
        )
        ph = float(np.mean(m["ph"]["sme_m"]))
        eb = float(np.mean(m["ph_eb"]["sme_m"]))
        add("cbha free: mean SME of PH-EB modeling / PH baseline", eb / ph, 1.0, eb < ph)
    py = results.get("cbha_payload")
    if py:
        L = py["length_m"]
        m = py["methods"]
        aw = m["ph_eb_load_aware"]
        add(
            "cbha 200 g: PH-EB load-aware, worst SME / L",
            _worst(aw["sme_m"]) / L,
            TARGETS["ph_eb_loaded_sme"],
        )
        add(
            "cbha 200 g: PH-EB load-aware, worst tip error / L",
            _worst(aw["mte_m"]) / L,
            TARGETS["ph_eb_loaded_mte"],
        )
        add(
            "cbha 200 g: optimal, worst SME / L",
            _worst(m["optimal"]["sme_m"]) / L,
            TARGETS["optimal_sme"],
        )
        add(
            "cbha 200 g: optimal, worst tip error / L",
            _worst(m["optimal"]["mte_m"]) / L,
            TARGETS["optimal_mte"],
        )
        ig = float(np.mean(m["ph_loads_ignored"]["sme_m"]))
        a = float(np.mean(aw["sme_m"]))
        add("cbha 200 g: mean SME of load-aware / loads ignored", a / ig, 1.0, a < ig)
    rs = results.get("rod_vs_sorosim")
    if rs:
        for name, r in rs["rods"].items():
            add(
                f"rod vs SoRoSim {name}: worst station error / L",
                r["worst"]["error_rel_L"],
                TARGETS["rod_sorosim"],
            )
    return out


# ------------------------------------------------------------------------------------------
# markdown helpers
# ------------------------------------------------------------------------------------------
def _f(x: Any, digits: int = 3) -> str:
    """A number with ``digits`` significant digits (plain notation for ordinary sizes)."""
    if x is None:
        return "n/a"
    x = float(x)
    if not math.isfinite(x):
        return "n/a"
    if x == 0:
        return "0"
    mag = abs(x)
    if 1e-3 <= mag < 1e5:
        dec = max(0, digits - 1 - math.floor(math.log10(mag)))
        return f"{x:.{dec}f}"
    return f"{x:.{digits - 1}e}"


def _mm(x_m: float, L: float, digits: int = 3) -> str:
    """``x`` in mm and % L: ``1.23 mm (0.41 %)``."""
    return f"{_f(1e3 * x_m, digits)} mm ({_f(100 * x_m / L, digits)} %)"


def _ms(x_s: float) -> str:
    return f"{_f(1e3 * x_s)} ms"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# sections
# ------------------------------------------------------------------------------------------
def _sec_free(r: dict[str, Any]) -> str:
    L = r["length_m"]
    m = r["methods"]
    rows = []
    for k in ("ph", "ph_length_speed", "ph_eb", "ph_eb_inverse", "optimal"):
        b = m[k]
        le = ""
        if "length_error_m" in b:
            le = f"{_f(1e3 * float(np.mean(np.abs(b['length_error_m']))))} mm"
        ok = f"{b['n_success']}/{r['n_targets']}" if "n_success" in b else ""
        rows.append(
            [
                b["label"],
                _mm(b["sme_stats"]["mean_m"], L),
                _mm(b["sme_stats"]["max_m"], L),
                _mm(b["mte_stats"]["mean_m"], L),
                le,
                ok,
            ]
        )
    p = r["paper"]
    pl = r["paper_like"]
    ph_mean = float(m["ph"]["sme_stats"]["mean_m"])
    eb_mean = float(m["ph_eb"]["sme_stats"]["mean_m"])
    kpa = ", ".join(_f(x / 1e3) for x in pl["pressures_pa"])
    return "\n".join(
        [
            f"CBHA ({_f(L * 1e3)} mm), no loads. {r['n_targets']} targets: "
            f"{r['n_targets'] - 1} rod-model shapes at seeded random pressures (seed "
            f"{r['seed']}) and the paper-like bend P = [{kpa}] kPa. Errors over 400 points "
            "uniform in arc length, paired by index; mean over the targets (the max is the "
            "worst target). PH: one C1 Hermite PH quintic per section through the rod's "
            f"section end poses, end speeds {r['ph_speed_rule']}; PH-EB modeling: PH quintics "
            "of the prescribed section lengths through the same poses; the two round trips "
            "solve the inverse and predict the shape with the rod model.",
            "",
            _table(
                [
                    "method",
                    "SME mean",
                    "SME worst",
                    "tip error mean",
                    "mean abs(arc length - L)",
                    "reached",
                ],
                rows,
            ),
            "",
            f"Paper (real robot, motion capture): PH {p['ph_sme_mm']} mm ({p['ph_sme_pct_L']} %),"
            f" PH-EB {p['ph_eb_sme_mm']} mm ({p['ph_eb_sme_pct_L']} %), a ratio of "
            f"{_f(p['ph_sme_mm'] / p['ph_eb_sme_mm'])}. Here PH-EB modeling is better than PH "
            f"on {r['ph_eb_better_count']} of {r['n_targets']} targets, mean SME ratio PH / "
            f"PH-EB {_f(ph_mean / max(eb_mean, 1e-300))}. Both are far below the paper's "
            "absolute errors: without loads the rod model's sections are exact circular arcs, "
            "which a C1 PH quintic through the exact end poses follows closely even without the "
            "length constraint (its arc length is off by "
            f"{_f(1e3 * float(np.mean(np.abs(m['ph']['length_error_m']))))} mm on average). The "
            "paper's numbers also contain the real robot's departures from any model and the "
            "motion-capture error, which a model-against-model comparison cannot show.",
            "",
            f"Paper-like bend: PH {_mm(pl['ph_sme_m'], L)}, PH-EB modeling "
            f"{_mm(pl['ph_eb_sme_m'], L)}, PH-EB round trip {_mm(pl['ph_eb_inverse_sme_m'], L)},"
            f" optimal {_mm(pl['optimal_sme_m'], L)}.",
            "",
            "![Fig. 10](fig10_cbha_free.png)",
        ]
    )


def _sec_payload(r: dict[str, Any]) -> str:
    L = r["length_m"]
    m = r["methods"]
    p = r["paper"]
    paper = {
        "ph_loads_ignored": (
            f"{p['ph']['sme_mm']} mm ({p['ph']['sme_pct_L']} %) / {p['ph']['mte_mm']} mm "
            f"({p['ph']['mte_pct_L']} %) / {_ms(p['ph']['time_s'])}"
        ),
        "ph_eb_load_aware": (
            f"{p['ph_eb']['sme_mm']} mm ({p['ph_eb']['sme_pct_L']} %) / {p['ph_eb']['mte_mm']} "
            f"mm ({p['ph_eb']['mte_pct_L']} %) / {_ms(p['ph_eb']['time_s'])}"
        ),
        "optimal": "(not in the paper)",
    }
    rows = []
    for k in ("ph_loads_ignored", "ph_eb_load_aware", "optimal"):
        b = m[k]
        rows.append(
            [
                b["label"],
                _mm(b["sme_stats"]["mean_m"], L),
                _mm(b["mte_stats"]["mean_m"], L),
                _ms(b["time_median_s"]),
                _ms(b["time_full_median_s"]),
                _mm(b["sme_stats"]["max_m"], L),
                f"{b['n_success']}/{r['n_targets']}",
                paper[k],
            ]
        )
    pl = r["paper_like"]
    return "\n".join(
        [
            f"CBHA under {r['loads']}. {r['n_targets']} targets: rod shapes under these loads "
            f"at seeded random pressures (seed {r['seed']}) and the paper-like bend (last). "
            "*PH, loads ignored* is the paper's PH modeling read as a load-blind model used for "
            "control: the pressures that give the target to the unloaded robot (the PH-EB "
            "inverse solved without loads), applied to the loaded robot. *PH-EB load-aware* adds "
            "the loads' mean moments along the target shape (corrected Eq. 41). *Optimal*: "
            "bounded least squares on the rod model started from PH-EB. Time per solve: median "
            "wall time of the pressures alone (`evaluate=False`, what a controller calls; the "
            "paper's time cost) over every call; *with prediction* adds the rod solve of the "
            "predicted shape (optimal always includes it).",
            "",
            _table(
                [
                    "method",
                    "SME (mean)",
                    "MTE (mean)",
                    "time per solve",
                    "with prediction",
                    "SME worst",
                    "reached (SME <= 1 % L)",
                    "paper: SME / MTE / time",
                ],
                rows,
            ),
            "",
            f"Paper-like bend: loads ignored SME {_mm(pl['ph_loads_ignored_sme_m'], L)}, tip "
            f"{_mm(pl['ph_loads_ignored_mte_m'], L)}; load-aware SME "
            f"{_mm(pl['ph_eb_load_aware_sme_m'], L)}, tip {_mm(pl['ph_eb_load_aware_mte_m'], L)};"
            f" optimal SME {_mm(pl['optimal_sme_m'], L)}. Load-aware is better than loads "
            f"ignored on {r['aware_better_count']} of {r['n_targets']} targets.",
            "",
            "![Fig. 11](fig11_cbha_payload.png)",
            "",
            "![errors](fig_cbha_errors.png)",
        ]
    )


def _sec_fingers(r: dict[str, Any]) -> str:
    rows = []
    for key, c in r["cases"].items():
        L = c["length_m"]
        for f in c["fingers"]:
            rows.append(
                [
                    key,
                    f"{f['side']:+d}",
                    " / ".join(_f(x / 1e3) for x in f["pressures_pa"]),
                    _mm(f["sme_m"], L),
                    _mm(f["max_error_m"], L),
                    _mm(f["tip_error_m"], L),
                    "yes" if f["success"] else "no",
                ]
            )
    notes = [
        f"- {k}: {f['message']}"
        for k, c in r["cases"].items()
        for f in c["fingers"]
        if not f["success"]
    ]
    paper = "; ".join(f"{k}: {v}" for k, v in r["paper"].items())
    compare = []
    for obj in sorted({c["object"] for c in r["cases"].values()}):
        per = {c["robot"]: c for c in r["cases"].values() if c["object"] == obj}
        if len(per) > 1:
            text = ", ".join(
                f"{rb} {_mm(c['sme_m'], c['length_m'])} "
                f"(max {_mm(c['max_error_m'], c['length_m'])})"
                for rb, c in sorted(per.items())
            )
            compare.append(f"- {obj}, mean error over both fingers: {text}")
    if compare:
        compare = [
            "A single-input finger (fea-1) bends at constant curvature only; two phalanges "
            "(fea-2) can follow a varying curvature, within the chambers' curvature limit. "
            "Mean errors by robot:",
            "",
            *compare,
            "",
        ]
    return "\n".join(
        [
            "Two-finger enclosure grasps of the built-in objects (ball 90 mm, mango 105 x 75 "
            "mm) by `plan_grasp` (default width and approach, no gravity: the grasp plane is "
            "horizontal). The desired shape of each finger is the contour arc of its length; "
            "PH-EB gives the pressures, the rod model the finger's shape; errors along the "
            "length (200 points).",
            "",
            _table(
                [
                    "robot/object",
                    "finger",
                    "P [kPa]",
                    "mean error",
                    "max error",
                    "tip error",
                    "reached (1 % L)",
                ],
                rows,
            ),
            "",
            *(["Not reached:", *notes, ""] if notes else []),
            f"Paper (real fingers vs desired shapes): {paper}.",
            "",
            *compare,
            "![Fig. 8](fig8_grasps.png)",
            "",
            "![Fig. 9](fig9_finger_errors.png)",
        ]
    )


def _sec_sorosim(r: dict[str, Any]) -> str:
    rows = []
    for name, e in r["rods"].items():
        w = e["worst"]
        b = e.get("bvp_check")
        rows.append(
            [
                name,
                f"{e['n_success']}/{e['n_cases']}",
                str(e["n_stations"]),
                f"{_f(100 * e['median_rel_L'])} %",
                f"{_f(100 * e['p95_rel_L'])} %",
                f"{_f(100 * w['error_rel_L'])} % ({_f(1e3 * w['error_m'])} mm), shape "
                f"{w['case']}, s = {_f(1e3 * w['station_s_m'])} mm",
                _ms(e["median_time_s"]),
                (
                    f"{_f(100 * b['bvp_worst_rel_L'])} % / {_f(100 * b['rod_vs_bvp_max_rel_L'])} %"
                    if b
                    else "(full run)"
                ),
            ]
        )
    return "\n".join(
        [
            "Every shipped SoRoSim shape (a geometric-variable-strain Cosserat code, published "
            "data, 100 shapes per rod: gravity, mid-span and tip wrenches in 3D) solved by "
            "`solve_statics` at its default tolerance; distances at the 13 published stations "
            "beyond the clamp, "
            "in % of the rod length. The file rounds positions to 0.1 mm. Target: worst < 0.1 % "
            "L. The last column solves the first shapes with the independent `solve_bvp` "
            "reference: its own worst error against SoRoSim, and its largest distance to "
            "`solve_statics` (the two solvers agree; the residual is the data's).",
            "",
            _table(
                [
                    "rod",
                    "solved",
                    "stations",
                    "median",
                    "95th pct",
                    "worst",
                    "time per solve",
                    "solve_bvp vs SoRoSim / vs rod",
                ],
                rows,
            ),
            "",
            "![SoRoSim](fig_rod_sorosim.png)",
        ]
    )


def _sec_speed(r: dict[str, Any]) -> str:
    rows = [[x["name"], _ms(x["median_s"]), str(x["n_calls"])] for x in r["rows"]]
    b = r["bvp_ratio"]
    brow = [
        [
            f"{c['rod']} shape {c['case']}",
            _f(c["bvp_tol"]) if c["bvp_tol"] else "n/a",
            _f(c["rod_tol_rel"]) if c["rod_tol_rel"] else "n/a",
            _ms(c["bvp_s"]),
            _ms(c["rod_s"]),
            _f(c["ratio"]),
        ]
        for c in b["cases"]
    ]
    pe = r["pyelastica"]
    if "skipped" in pe:
        pes = f"PyElastica: skipped ({pe['skipped']})."
    else:
        pes = (
            f"PyElastica ({pe['case']}, {pe['n_elements']} elements, damped dynamics settled "
            f"for {_f(pe['final_time_s'])} s simulated in {pe['n_steps']} steps): "
            f"{_f(pe['wall_time_s'])} s wall, station error {_f(pe['error_pct_L'])} % L against "
            f"SoRoSim; softshape on the same case: {_ms(pe['softshape_time_s'])}, "
            f"{_f(pe['softshape_error_pct_L'])} % L."
        )
    return "\n".join(
        [
            "Median wall time of repeated calls (a warm-up call first; numba kernels "
            "compiled and cached), cycling through seeded reachable targets for the inverse "
            "methods.",
            "",
            _table(["operation", "median", "calls"], rows),
            "",
            f"Against `scipy.integrate.solve_bvp` (the independent reference solver) on SoRoSim "
            "rods (gravity, mid-span and tip wrenches in 3D), each solver at its fastest "
            "tolerance (of the three loosest on its ladder) that puts every station within "
            f"{_f(b['accuracy'])} L of a very fine `solve_bvp` solve: median ratio "
            f"**{_f(b['ratio'])}**.",
            "",
            _table(
                [
                    "case",
                    "solve_bvp tol",
                    "solve_statics tol_m / L",
                    "solve_bvp",
                    "solve_statics",
                    "ratio",
                ],
                brow,
            ),
            "",
            pes,
            "",
            "![speed](fig_speed.png)",
        ]
    )


def _sec_sensitivity(r: dict[str, Any]) -> str:
    rows = []
    for rb, v in r["robots"].items():
        L = v["length_m"]
        for case, per in v["cases"].items():
            rows.append(
                [
                    rb,
                    case,
                    _mm(per["ph-eb"]["sme_stats"]["mean_m"], L),
                    _mm(per["ph-eb"]["sme_stats"]["max_m"], L),
                    _mm(per["optimal"]["sme_stats"]["mean_m"], L),
                    _mm(per["optimal"]["mte_stats"]["mean_m"], L),
                ]
            )
    loads = "; ".join(f"{k}: {v['loads']}" for k, v in r["robots"].items())
    summary = []
    for rb, v in r["robots"].items():
        L = v["length_m"]
        pert = {k: c for k, c in v["cases"].items() if k != "nominal"}
        if not pert:
            continue
        eb = [c["ph-eb"]["sme_stats"]["mean_m"] for c in pert.values()]
        op = [c["optimal"]["sme_stats"]["mean_m"] for c in pert.values()]
        nom = v["cases"].get("nominal", {}).get("ph-eb", {}).get("sme_stats", {}).get("mean_m")
        summary.append(
            f"- {rb}: with a parameter off by 20 %, the mean SME is {_mm(min(eb), L)} to "
            f"{_mm(max(eb), L)} with PH-EB (nominal {_mm(nom, L) if nom is not None else 'n/a'})"
            f" and {_mm(min(op), L)} to {_mm(max(op), L)} with optimal: the optimal method "
            "fits the wrong model exactly and does not recover the error."
        )
    summary.append("")
    summary.append(
        "Calibrate E and Psi (`softshape.calibrate`) before relying on millimetre numbers."
    )
    return "\n".join(
        [
            f"{r['n_targets']} targets per robot from the nominal rod model (seed {r['seed']}; "
            f"{loads}). The inverse is solved with a robot whose E (every section) or Psi "
            "(every chamber) is scaled; its pressures are applied to the nominal robot, whose "
            "shape is compared with the target. This is what a user without calibration should "
            "expect from a parameter known to +-20 %.",
            "",
            _table(
                [
                    "robot",
                    "model used by the inverse",
                    "PH-EB SME mean",
                    "PH-EB SME worst",
                    "optimal SME mean",
                    "optimal tip error mean",
                ],
                rows,
            ),
            "",
            *summary,
            "",
            "![sensitivity](fig_sensitivity.png)",
        ]
    )


def _meta(meta: dict[str, Any]) -> str:
    w = meta.get("wall_time_s", {})
    quick = " --quick" if meta["mode"] == "quick" else ""
    return "\n".join(
        [
            f"- date (UTC): {meta['date_utc']}",
            f"- machine: {meta['platform']}, {meta['cpu_model']}, {meta['cores']} cores "
            f"({meta['cores_available']} available)",
            f"- Python {meta['python']}, numpy {meta['numpy']}, scipy {meta['scipy']}, numba "
            f"{meta['numba']}, matplotlib {meta['matplotlib']}, softshape {meta['softshape']}"
            + (f", pyelastica {meta['pyelastica']}" if meta.get("pyelastica") else "")
            + (f", plotly {meta['plotly']}" if meta.get("plotly") else ""),
            f"- mode: {meta['mode']} (`softshape validate{quick}`), "
            f"wall time {_f(w.get('total', float('nan')))} s",
        ]
    )


def _headline(results: dict[str, Any]) -> str:
    rows = []
    fr = results.get("cbha_free")
    if fr:
        L = fr["length_m"]
        m = fr["methods"]
        rows.append(
            [
                "CBHA free: PH (no length constraint)",
                _mm(m["ph"]["sme_stats"]["mean_m"], L),
                "",
                "",
                "4.4 mm (1.5 %)",
            ]
        )
        rows.append(
            [
                "CBHA free: PH-EB modeling",
                _mm(m["ph_eb"]["sme_stats"]["mean_m"], L),
                "",
                "",
                "2.3 mm (0.7 %)",
            ]
        )
        rows.append(
            [
                "CBHA free: PH-EB inverse (rod)",
                _mm(m["ph_eb_inverse"]["sme_stats"]["mean_m"], L),
                _mm(m["ph_eb_inverse"]["mte_stats"]["mean_m"], L),
                _ms(m["ph_eb_inverse"]["time_median_s"]),
                "",
            ]
        )
    py = results.get("cbha_payload")
    if py:
        L = py["length_m"]
        m = py["methods"]
        paper = {
            "ph_loads_ignored": "12.3 / 11.2 mm, 0.31 ms",
            "ph_eb_load_aware": "7.1 / 3.8 mm, 0.4 ms",
            "optimal": "",
        }
        for k in ("ph_loads_ignored", "ph_eb_load_aware", "optimal"):
            b = m[k]
            rows.append(
                [
                    f"CBHA 200 g: {b['label']}",
                    _mm(b["sme_stats"]["mean_m"], L),
                    _mm(b["mte_stats"]["mean_m"], L),
                    _ms(b["time_median_s"]),
                    paper[k],
                ]
            )
    fi = results.get("fingers")
    if fi:
        for key in ("fea-1/mango", "fea-2/mango"):
            c = fi["cases"].get(key)
            if c:
                L = c["length_m"]
                rows.append(
                    [
                        f"grasp {key}, both fingers",
                        _mm(c["sme_m"], L),
                        f"max {_mm(c['max_error_m'], L)}",
                        "",
                        "max 8 mm (9.2 %)" if key.startswith("fea-1") else "5 mm, max 7 mm",
                    ]
                )
    rs = results.get("rod_vs_sorosim")
    if rs:
        for name, e in rs["rods"].items():
            rows.append(
                [
                    f"rod vs SoRoSim {name}, worst station",
                    f"{_f(100 * e['worst']['error_rel_L'])} % L",
                    "",
                    _ms(e["median_time_s"]),
                    "",
                ]
            )
    sp = results.get("speed")
    if sp:
        rows.append(
            [
                "rod solver vs scipy solve_bvp, same accuracy",
                f"{_f(sp['bvp_ratio']['ratio'])}x faster",
                "",
                "",
                "",
            ]
        )
    return _table(
        ["case", "shape mean error", "tip (or max) error", "time per solve", "paper"], rows
    )


def _markdown(
    results: dict[str, Any], checks: list[dict[str, Any]], interactive: str | None
) -> str:
    meta = results["meta"]
    ck_rows = [
        [c["name"], _f(c["value"]), _f(c["limit"]), "pass" if c["passed"] else "**FAIL**"]
        for c in checks
    ]
    parts = [
        "# softshape validation report",
        "",
        "The paper's experiments (Mbakop et al., RA-L 2021, Section V) reproduced with "
        'softshape. There is no rig: the "real robot" is softshape\'s Kirchhoff rod model '
        "(checked against SoRoSim's independent data in section 4), and targets are rod "
        "shapes at seeded random pressures. Every number below was computed by this run.",
        "",
        _meta(meta),
        "",
        "## Headline",
        "",
        _headline(results),
        "",
        "## Accuracy targets (PH-EB issue)",
        "",
        "Worst case over the targets, as a fraction of the robot length (ratios for the "
        "comparisons).",
        "",
        _table(["check", "value", "limit", ""], ck_rows),
        "",
    ]
    secs = {
        SECTIONS[0]: ("cbha_free", _sec_free),
        SECTIONS[1]: ("cbha_payload", _sec_payload),
        SECTIONS[2]: ("fingers", _sec_fingers),
        SECTIONS[3]: ("rod_vs_sorosim", _sec_sorosim),
        SECTIONS[4]: ("speed", _sec_speed),
        SECTIONS[5]: ("sensitivity", _sec_sensitivity),
    }
    for title, (key, fn) in secs.items():
        parts += [f"## {title}", ""]
        parts += [fn(results[key]) if key in results else "(not run)", ""]
    parts += ["## Figures", ""]
    parts += [f"- `{name}`: {desc}" for name, desc in FIGURES.items()]
    if interactive:
        parts += [f"- `{interactive}`: interactive 3D view of the CBHA cases (plotly)"]
    parts += [
        "",
        "## Reproduce",
        "",
        "```",
        f"softshape validate --out DIR{' --quick' if meta['mode'] == 'quick' else ''}",
        "softshape bench            # the speed table alone",
        "```",
        "",
        "Settings of this run: `" + json.dumps(json_ready(meta.get("settings", {}))) + "`.",
        "",
    ]
    return "\n".join(parts)


# ------------------------------------------------------------------------------------------
# figures
# ------------------------------------------------------------------------------------------
def _plt() -> Any:
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the report's figures need matplotlib: pip install 'softshape[plot]'"
        ) from None
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


_STYLE = {
    "desired": {"color": "tab:red", "lw": 3.0, "alpha": 0.55, "label": "desired shape"},
    "ph": {"color": "tab:blue", "lw": 1.3, "label": "PH modeling"},
    "ph_eb": {"color": "tab:green", "lw": 1.3, "ls": "--", "label": "PH-EB modeling"},
}


def _floor(e_m: np.ndarray) -> np.ndarray:
    return np.maximum(np.asarray(e_m) * 1e3, 1e-7)


def _axes3d_tight(ax: Any, arrays: list[np.ndarray]) -> None:
    """Per-axis limits around the data (mm), not to scale, as the paper's Figs. 10-11."""
    allp = np.concatenate([np.asarray(a).reshape(-1, 3) for a in arrays]) * 1e3
    lo, hi = allp.min(0), allp.max(0)
    half = np.maximum(hi - lo, 0.2 * float(np.max(hi - lo))) / 2 * 1.08
    c = (lo + hi) / 2
    ax.set_xlim(c[0] - half[0], c[0] + half[0])
    ax.set_ylim(c[1] - half[1], c[1] + half[1])
    ax.set_zlim(c[2] - half[2], c[2] + half[2])
    ax.set_box_aspect((1.0, 1.0, 1.5))


def _fig_free(r: dict[str, Any], out: Path) -> None:
    import softshape
    from softshape.plotting.shapes import plot_shapes

    plt = _plt()
    f = r["figure"]
    robot = softshape.load_robot("cbha")
    fig = plt.figure(figsize=(11.5, 5.0))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    plot_shapes(
        robot,
        [(f["target"], _STYLE["desired"]), (f["ph"], _STYLE["ph"]), (f["ph_eb"], _STYLE["ph_eb"])],
        control_points=f["control_points"],
        title="(a) CBHA free case, paper-like bend (axes not to scale)",
        ax=ax,
    )
    _axes3d_tight(ax, [f["target"], f["ph"], f["control_points"]])
    ax.view_init(elev=18, azim=-60)
    L = r["length_m"]
    pl = r["paper_like"]
    ax.set_title(
        "(a) CBHA free case, paper-like bend (axes not to scale)\n"
        f"SME: PH {_mm(pl['ph_sme_m'], L)}, PH-EB {_mm(pl['ph_eb_sme_m'], L)}",
        fontsize=9,
    )
    ax2 = fig.add_subplot(1, 2, 2)
    s = f["s_m"] * 1e3
    ax2.semilogy(s, _floor(f["err_ph"]), color="tab:blue", label="PH modeling")
    ax2.semilogy(s, _floor(f["err_ph_eb"]), color="tab:green", ls="--", label="PH-EB modeling")
    ax2.semilogy(
        s, _floor(f["err_inverse"]), color="k", lw=0.9, ls=":", label="PH-EB inverse, rod shape"
    )
    ax2.set_xlabel("arc length s [mm]")
    ax2.set_ylabel("distance to the desired shape [mm]")
    ax2.set_title("(b) error along the length (400 points)", fontsize=10)
    ax2.grid(True, which="both", lw=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _fig_payload(r: dict[str, Any], out: Path) -> None:
    import softshape
    from softshape.plotting.shapes import plot_shapes

    plt = _plt()
    f = r["figure"]
    robot = softshape.load_robot("cbha")
    fig = plt.figure(figsize=(11.5, 5.0))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    plot_shapes(
        robot,
        [
            (f["target"], _STYLE["desired"]),
            (f["ph_loads_ignored"], {**_STYLE["ph"], "label": "PH modeling (loads ignored)"}),
            (f["ph_eb_load_aware"], {**_STYLE["ph_eb"], "label": "PH-EB modeling (load-aware)"}),
        ],
        control_points=f["control_points"],
        title="(a) CBHA, m = 200 g at the tip (axes not to scale)",
        ax=ax,
    )
    _axes3d_tight(ax, [f["target"], f["ph_loads_ignored"], f["control_points"]])
    L = r["length_m"]
    pl = r["paper_like"]
    ax.set_title(
        "(a) CBHA, m = 200 g at the tip (axes not to scale)\n"
        f"SME / tip: PH {_mm(pl['ph_loads_ignored_sme_m'], L)} / "
        f"{_mm(pl['ph_loads_ignored_mte_m'], L)}\nPH-EB {_mm(pl['ph_eb_load_aware_sme_m'], L)} / "
        f"{_mm(pl['ph_eb_load_aware_mte_m'], L)}",
        fontsize=9,
    )
    tip = f["target"][-1] * 1e3
    ax.scatter([tip[0]], [tip[1]], [tip[2]], color="k", s=30, marker="v")
    ax.text(tip[0], tip[1], tip[2], "  m = 200 g", fontsize=8)
    ax.view_init(elev=18, azim=-60)
    ax2 = fig.add_subplot(1, 2, 2)
    s = f["s_m"] * 1e3
    ax2.semilogy(
        s, _floor(f["err_ph_loads_ignored"]), color="tab:blue", label="PH modeling (loads ignored)"
    )
    ax2.semilogy(
        s,
        _floor(f["err_ph_eb_load_aware"]),
        color="tab:green",
        ls="--",
        label="PH-EB modeling (load-aware)",
    )
    ax2.semilogy(s, _floor(f["err_optimal"]), color="k", lw=0.9, ls=":", label="optimal")
    ax2.set_xlabel("arc length s [mm]")
    ax2.set_ylabel("distance to the desired shape [mm]")
    ax2.set_title("(b) error along the length (rod shapes under the loads)", fontsize=10)
    ax2.grid(True, which="both", lw=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _fig_cbha_errors(results: dict[str, Any], out: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.2))
    panels = [
        (
            "cbha_free",
            ("ph", "ph_length_speed", "ph_eb", "ph_eb_inverse", "optimal"),
            ["PH\n|d|=chord", "PH\n|d|=l_k", "PH-EB\nmodeling", "PH-EB\ninverse", "optimal"],
            "(a) free case",
        ),
        (
            "cbha_payload",
            ("ph_loads_ignored", "ph_eb_load_aware", "optimal"),
            ["PH,\nloads ignored", "PH-EB\nload-aware", "optimal"],
            "(b) 200 g payload",
        ),
    ]
    for ax, (key, methods, labels, title) in zip(axes, panels, strict=True):
        r = results.get(key)
        if not r:
            ax.set_visible(False)
            continue
        data = [np.maximum(np.asarray(r["methods"][k]["sme_m"]) * 1e3, 1e-7) for k in methods]
        ax.boxplot(data, tick_labels=labels, showmeans=True)
        for i, d in enumerate(data, start=1):
            ax.plot(
                np.full(d.size, i) + np.linspace(-0.12, 0.12, d.size), d, ".", ms=3, color="0.4"
            )
        ax.set_yscale("log")
        ax.set_ylabel("shape mean error [mm]")
        ax.set_title(f"{title}: {r['n_targets']} targets", fontsize=10)
        ax.grid(True, axis="y", which="both", lw=0.3)
        ax.tick_params(axis="x", labelsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _fig_grasps(r: dict[str, Any], out: Path) -> None:
    from softshape.plotting.shapes import plot_grasp

    plt = _plt()
    plans = r["figure"]["plans"]
    n = len(plans)
    cols = 2
    rows = max(1, -(-n // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(11.5, 5.4 * rows), squeeze=False)
    for ax, plan in zip(axes.ravel(), plans.values(), strict=False):
        plot_grasp(plan, ax=ax)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _fig_finger_errors(r: dict[str, Any], out: Path) -> None:
    plt = _plt()
    objs = sorted({c["object"] for c in r["cases"].values()})
    fig, axes = plt.subplots(1, len(objs), figsize=(5.8 * len(objs), 4.2), squeeze=False)
    colors = {"fea-1": "tab:orange", "fea-2": "tab:purple"}
    for ax, obj in zip(axes.ravel(), objs, strict=True):
        for key, c in r["cases"].items():
            if c["object"] != obj:
                continue
            for (s, e), f in zip(r["figure"]["errors"][key], c["fingers"], strict=True):
                ax.plot(
                    s * 1e3,
                    e * 1e3,
                    color=colors.get(c["robot"], "k"),
                    ls="-" if f["side"] > 0 else "--",
                    label=f"{c['robot']}, finger {f['side']:+d}",
                )
        ax.set_xlabel("arc length s [mm]")
        ax.set_ylabel("distance to the desired shape [mm]")
        ax.set_title(f"{obj}: error along the finger", fontsize=10)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _fig_sorosim(r: dict[str, Any], out: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    colors = {"TPURod": "tab:blue", "SpringSteelRod": "tab:gray"}
    bins = None
    for name, e in r["rods"].items():
        bins = np.asarray(e["histogram"]["bins_pct_L"])
        vals = np.clip(100.0 * np.asarray(r["figure"][name]).ravel(), bins[0], bins[-1])
        ax.hist(
            vals,
            bins=bins,
            histtype="step",
            lw=1.6,
            color=colors.get(name),
            label=f"{name} ({e['n_stations']} stations of {e['n_cases']} shapes), worst "
            f"{100 * e['worst']['error_rel_L']:.3f} % L",
        )
    ax.axvline(0.1, color="tab:red", ls="--", lw=1.0, label="target 0.1 % L")
    ax.set_xscale("log")
    ax.set_xlabel("station error vs SoRoSim [% of L]")
    ax.set_ylabel("stations")
    ax.set_title("rod solver vs SoRoSim (positions rounded to 0.1 mm)", fontsize=10)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _fig_speed(r: dict[str, Any], out: Path) -> None:
    plt = _plt()
    rows = list(r["rows"])
    b = r["bvp_ratio"]
    if np.isfinite(b["median_bvp_s"]):
        rows.append(
            {
                "name": "solve_statics, SoRoSim rods (1e-6 L)",
                "group": "rod",
                "median_s": b["median_rod_s"],
            }
        )
        rows.append(
            {
                "name": "scipy solve_bvp, SoRoSim rods (1e-6 L)",
                "group": "rod",
                "median_s": b["median_bvp_s"],
            }
        )
    pe = r["pyelastica"]
    if "wall_time_s" in pe:
        rows.append(
            {
                "name": "PyElastica, SoRoSim TPU (settle)",
                "group": "rod",
                "median_s": pe["wall_time_s"],
            }
        )
    colors = {
        "forward": "tab:blue",
        "inverse": "tab:green",
        "curves": "tab:orange",
        "rod": "tab:gray",
    }
    fig, ax = plt.subplots(figsize=(9.0, 0.32 * len(rows) + 1.2))
    y = np.arange(len(rows))[::-1]
    ax.barh(
        y, [x["median_s"] * 1e3 for x in rows], color=[colors.get(x["group"], "k") for x in rows]
    )
    ax.set_yticks(y, [x["name"] for x in rows], fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("median time per call [ms]")
    ax.grid(True, axis="x", which="both", lw=0.3)
    ax.set_title("speed (this machine)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _fig_sensitivity(r: dict[str, Any], out: Path) -> None:
    plt = _plt()
    robots = list(r["robots"])
    fig, axes = plt.subplots(1, len(robots), figsize=(5.8 * len(robots), 4.0), squeeze=False)
    for ax, rb in zip(axes.ravel(), robots, strict=True):
        v = r["robots"][rb]
        cases = list(v["cases"])
        x = np.arange(len(cases))
        for j, (m, col) in enumerate((("ph-eb", "tab:green"), ("optimal", "0.3"))):
            mean = [v["cases"][c][m]["sme_stats"]["mean_pct_L"] for c in cases]
            mx = [v["cases"][c][m]["sme_stats"]["max_pct_L"] for c in cases]
            ax.bar(x + (j - 0.5) * 0.38, mean, width=0.36, color=col, label=f"{m} (mean)")
            ax.plot(x + (j - 0.5) * 0.38, mx, "v", color=col, ms=5, label=f"{m} (worst)")
        ax.set_xticks(x, cases, fontsize=8)
        ax.set_ylabel("shape mean error on the true robot [% of L]")
        ax.set_title(f"{rb} ({v['loads']})", fontsize=10)
        ax.grid(True, axis="y", lw=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _figures(results: dict[str, Any], out_dir: Path) -> list[str]:
    jobs = [
        ("fig10_cbha_free.png", "cbha_free", lambda p: _fig_free(results["cbha_free"], p)),
        (
            "fig11_cbha_payload.png",
            "cbha_payload",
            lambda p: _fig_payload(results["cbha_payload"], p),
        ),
        ("fig_cbha_errors.png", "cbha_free", lambda p: _fig_cbha_errors(results, p)),
        ("fig8_grasps.png", "fingers", lambda p: _fig_grasps(results["fingers"], p)),
        ("fig9_finger_errors.png", "fingers", lambda p: _fig_finger_errors(results["fingers"], p)),
        (
            "fig_rod_sorosim.png",
            "rod_vs_sorosim",
            lambda p: _fig_sorosim(results["rod_vs_sorosim"], p),
        ),
        ("fig_speed.png", "speed", lambda p: _fig_speed(results["speed"], p)),
        (
            "fig_sensitivity.png",
            "sensitivity",
            lambda p: _fig_sensitivity(results["sensitivity"], p),
        ),
    ]
    written = []
    for name, key, fn in jobs:
        if key in results:
            fn(out_dir / name)
            written.append(name)
    return written


# ------------------------------------------------------------------------------------------
# public
# ------------------------------------------------------------------------------------------
def write_report(
    results: dict[str, Any], out_dir: str | Path, *, figures: bool = True, interactive: bool = True
) -> dict[str, Any]:
    """Write ``report.md``, ``results.json``, the figures (and the HTML view) into ``out_dir``.

    Parameters
    ----------
    results : dict
        :func:`softshape.validation.experiments.run_all` output.
    out_dir : str or Path
        Created if missing; existing files of the same names are replaced.
    figures : bool
        Write the PNG figures (needs matplotlib, the ``plot`` extra).
    interactive : bool
        Write ``cbha_interactive.html`` when plotly is installed (silently skipped otherwise;
        the reason is in the returned dict).

    Returns
    -------
    dict
        ``report``, ``results`` (paths), ``figures`` (file names), ``interactive`` (path or
        ``None``), ``interactive_note``, ``checks`` (:func:`accuracy_checks`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    checks = accuracy_checks(results)
    figs = _figures(results, out) if figures else []
    html, note = None, "not requested"
    if interactive:
        from .interactive import write_interactive

        html, note = write_interactive(results, out / "cbha_interactive.html")
    data = json_ready(results)
    data["checks"] = json_ready(checks)
    data["figures"] = figs
    data["interactive"] = None if html is None else Path(html).name
    (out / "results.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    md = _markdown(results, checks, None if html is None else Path(html).name)
    # drop the links to figures that were not written (``figures=False``)
    keep = []
    for line in md.splitlines():
        if line.startswith("![") and line.rstrip(")").rsplit("(", 1)[-1] not in figs:
            continue
        if line.startswith("- `") and ".png`:" in line and line.split("`")[1] not in figs:
            continue
        keep.append(line)
    md = "\n".join(keep) + "\n"
    (out / "report.md").write_text(md, encoding="utf-8")
    return {
        "report": out / "report.md",
        "results": out / "results.json",
        "figures": figs,
        "interactive": html,
        "interactive_note": note,
        "checks": checks,
    }
