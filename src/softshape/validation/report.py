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
from pathlib import Path
from typing import Any

from ._checks import TARGETS, accuracy_checks, json_ready
from ._figures import write_figures
from ._markdown import FIGURES, SECTIONS, markdown
from .interactive import write_interactive

__all__ = ["FIGURES", "SECTIONS", "TARGETS", "accuracy_checks", "json_ready", "write_report"]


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
    figs = write_figures(results, out) if figures else []
    html, note = None, "not requested"
    if interactive:
        html, note = write_interactive(results, out / "cbha_interactive.html")
    html_name = None if html is None else Path(html).name
    data = json_ready(results)
    data["checks"] = json_ready(checks)
    data["figures"] = figs
    data["interactive"] = html_name
    (out / "results.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    md = markdown(results, checks, interactive=html_name, figures=figs)
    (out / "report.md").write_text(md, encoding="utf-8")
    return {
        "report": out / "report.md",
        "results": out / "results.json",
        "figures": figs,
        "interactive": html,
        "interactive_note": note,
        "checks": checks,
    }
