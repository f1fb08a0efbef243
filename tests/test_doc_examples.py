"""The examples of docs/control.md and docs/sweeps.md run as written.

Each fenced ``python`` block runs (in a fresh folder), each ``softshape`` command of a ``bash``
block runs through the real entry point and must exit 0. The few that need hardware or a
cluster are listed in ``NOT_RUN`` with the reason, and each of those must match exactly one
example (so the list cannot hide more). Slow: real-time runs and a 2-process sweep.
"""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import softshape
from softshape.cli.main import main

DOCS = Path(__file__).resolve().parents[1] / "docs"

#: examples not run here: (doc, "command" or "block", a string of it, why)
NOT_RUN = (
    ("control.md", "command", "serial:/dev/ttyACM0", "needs the microcontroller, a Motive take"),
    ("sweeps.md", "block", "dask scheduler", "sets up a Dask cluster of machines"),
)


def fenced(doc: str) -> list[tuple[str, str]]:
    """The fenced blocks of a doc: (language, text), in order."""
    text = (DOCS / doc).read_text()
    return re.findall(r"^```(\w*)\n(.*?)^```", text, flags=re.M | re.S)


def shell_commands(block: str) -> list[str]:
    """The commands of a bash block: continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", block)
    cmds = []
    for line in joined.splitlines():
        line = re.sub(r"(^|\s)#.*$", "", line).strip()
        if line:
            cmds.append(line)
    return cmds


def examples(doc: str) -> tuple[list[str], list[str], list[str]]:
    """(python blocks, softshape commands, csv blocks) of a doc, the ``NOT_RUN`` ones left out;
    checks that every ``NOT_RUN`` entry of the doc matches exactly one example."""
    skips = [(kind, s) for d, kind, s, _ in NOT_RUN if d == doc]
    hits = dict.fromkeys((s for _, s in skips), 0)

    def skipped(kind: str, text: str) -> bool:
        found = [s for k, s in skips if k == kind and s in text]
        for s in found:
            hits[s] += 1
        return bool(found)

    py, sh, csv = [], [], []
    for lang, text in fenced(doc):
        if skipped("block", text):
            continue
        if lang == "python":
            py.append(text)
        elif lang == "csv":
            csv.append(text)
        elif lang == "bash":
            sh += [c for c in shell_commands(text) if not skipped("command", c)]
    assert all(n == 1 for n in hits.values()), hits
    for c in sh:
        assert c.startswith("softshape "), c
    return py, sh, csv


def run_commands(cmds: list[str]) -> None:
    for c in cmds:
        argv = shlex.split(c)[1:]
        if argv[0] == "run" and "--quiet" not in argv:
            argv.append("--quiet")  # no live status line in the test log
        assert main(argv) == 0, c


@pytest.mark.slow
def test_control_examples_run(tmp_path, capsys):
    py, sh, csv = examples("control.md")
    assert len(py) == 2 and len(csv) == 1 and len(sh) == 5
    assert "`straight.csv`" in (DOCS / "control.md").read_text()
    with contextlib.chdir(tmp_path):
        Path("straight.csv").write_text(csv[0])
        for block in py:  # the controller in Python, then the trajectory file traj.csv
            exec(compile(block, "control.md", "exec"), {"__name__": "__doc_example__"})
        assert Path("traj.csv").is_file() and Path("run.csv").is_file()
        run_commands(sh)
        assert Path("run.csv").stat().st_size > 0
    capsys.readouterr()


@pytest.mark.slow
def test_sweeps_examples_run(tmp_path):
    pytest.importorskip("pyarrow")
    py, sh, csv = examples("sweeps.md")
    assert len(py) == 2 and not sh and not csv
    # the first runs a process pool: a script of its own (spawned workers import it)
    script = tmp_path / "sweep_example.py"
    script.write_text(py[0])
    src = str(Path(softshape.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "768 samples in sweep.parquet (768 evaluated" in done.stdout
    assert "768 samples in sweep-2w.parquet (768 evaluated" in done.stdout
    assert (tmp_path / "sweep.png").is_file()
    with contextlib.chdir(tmp_path):  # reading the file without softshape
        exec(compile(py[1], "sweeps.md", "exec"), {"__name__": "__doc_example__"})
