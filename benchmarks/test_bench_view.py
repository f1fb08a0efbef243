"""What the Rerun view costs the control loop.

- ``test_bench_view_on_cycle``: the loop-side work of a live view per cycle
  (:meth:`RunView.on_cycle`: the controller's snapshot and a non-blocking put), with the
  logging thread running behind it.
- ``test_realtime_500hz_view``: fea-2 at 500 Hz in real time for a few seconds, without and
  with a recording (logging thread, 3D frames at 10 Hz); slow, runs only with
  ``SOFTSHAPE_LONG=1``.

The comparison of ``docs/views.md`` is this file run as a script::

    python benchmarks/test_bench_view.py --robot fea-2 --duration 20

which prints both runs' summaries (achieved rate, latency percentiles, missed deadlines) and
the view's counts (cycles logged, dropped, 3D frames) as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rerun", reason="the 'view' extra (rerun-sdk) is not installed")

from softshape import load_robot
from softshape.control.controller import Controller
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import demo_trajectory
from softshape.control.view import RunView
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))
LONG = os.environ.get("SOFTSHAPE_LONG") == "1"


def run_with_view(
    robot_name: str, duration_s: float, *, record: Path | None, clock: str | None = None
) -> tuple:
    """A run of the demonstration trajectory (real time unless ``clock="sim"``), with a
    recording to ``record`` or none; returns the summary and the view's counts (or None)."""
    robot = load_robot(robot_name)
    traj = demo_trajectory(robot, loads=NO_LOAD)
    kw = {} if clock is None else {"clock": clock}
    sim = SimulatedRobot(robot, loads=NO_LOAD, stiffness_scale=1.2, **kw)
    sensor = SimulatedShapeSensor(sim)
    view = None if record is None else RunView(robot, record=record, loads=NO_LOAD)
    if view is not None:
        sensor = view.tap(sensor)
    ctl = Controller(robot, sim, loads=NO_LOAD, sensor=sensor)
    if view is not None:
        view.attach(ctl, traj)
    plan = ctl.plan(traj)
    s = ctl.run(plan, duration_s=duration_s, on_cycle=None if view is None else view.on_cycle)
    return s, None if view is None else view.close()


def test_bench_view_on_cycle(benchmark, tmp_path):
    robot = load_robot("fea-2")
    sim = SimulatedRobot(robot, loads=NO_LOAD, clock="sim")
    ctl = Controller(robot, sim, loads=NO_LOAD)
    view = RunView(robot, record=tmp_path / "b.rrd", loads=NO_LOAD, helper_process=False)
    view.attach(ctl, demo_trajectory(robot, loads=NO_LOAD))
    ctl.start(demo_trajectory(robot, loads=NO_LOAD))
    for _ in range(5):
        sim.clock.advance(ctl.period_s)
        ctl.step()
    benchmark.pedantic(view.on_cycle, args=(0,), rounds=2000, iterations=1)
    ctl.finish()
    st = view.close()
    assert st.frames + st.dropped >= 1


@pytest.mark.skipif(not LONG, reason="real-time runs; set SOFTSHAPE_LONG=1")
def test_realtime_500hz_view(tmp_path):
    base, _ = run_with_view("fea-2", 3.0, record=None)
    s, st = run_with_view("fea-2", 3.0, record=tmp_path / "v.rrd")
    print(
        f"\nfea-2 500 Hz, 3 s: p99 latency {base.latency_p99_s * 1e6:.0f} us without the view, "
        f"{s.latency_p99_s * 1e6:.0f} us with it; missed {base.missed_deadlines} / "
        f"{s.missed_deadlines}; view {st.frames} cycles, {st.dropped} dropped, "
        f"{st.shapes} 3D frames"
    )
    assert s.stop_reason == "completed" and st.frames + st.dropped == s.n_cycles - 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="control loop timing without and with the view")
    p.add_argument("--robot", default="fea-2")
    p.add_argument("--duration", type=float, default=20.0)
    a = p.parse_args(argv)
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for name, rec in (("without view", None), ("with view", Path(d) / "v.rrd")):
            s, st = run_with_view(a.robot, a.duration, record=rec)
            row = {
                k: getattr(s, k)
                for k in (
                    "rate_hz",
                    "latency_p50_s",
                    "latency_p99_s",
                    "latency_max_s",
                    "missed_deadlines",
                    "n_cycles",
                )
            }
            if st is not None:
                row.update(view_cycles=st.frames, view_dropped=st.dropped, view_3d=st.shapes)
                row["view_thread_cpu_s"] = st.cpu_s
                row["recording_bytes"] = rec.stat().st_size
            out[name] = {k: float(v) if isinstance(v, np.floating) else v for k, v in row.items()}
    print(json.dumps({"robot": a.robot, "duration_s": a.duration, **out}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
