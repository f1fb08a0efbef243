"""Speed of the shape controller: one control cycle, and sustained real-time runs at 500 Hz.

- ``test_bench_controller_step``: one cycle of :meth:`Controller.step` (PH-EB feed-forward,
  no load, simulated robot on the simulated clock; every fourth cycle or so a simulated
  motion-capture frame at 120 Hz with its plant solve and the integral update), for fea-2 and
  cbha. ``extra_info`` holds the latency (cycle start to command sent) percentiles.
- ``test_realtime_500hz``: 500 Hz in real time for a few seconds with the simulated robot
  (regulators on the wall clock) and the simulated sensor; slow, runs only with
  ``SOFTSHAPE_LONG=1``.

The 60 s sustained test of the documentation (docs/control.md) is this file run as a script::

    python benchmarks/test_bench_control.py --robot fea-2 --duration 60 [--rt-priority 50]

which prints the summary as JSON (achieved rate, latency p50/p99/max, missed deadlines); it is
the same as ``softshape run --robot fea-2 --driver sim --no-gravity --duration 60 --json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np
import pytest

from softshape import load_robot
from softshape.control.controller import Controller
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import Trajectory, demo_trajectory
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))
LONG = os.environ.get("SOFTSHAPE_LONG") == "1"


def sustained(
    robot_name: str,
    duration_s: float,
    *,
    rate_hz: float = 500.0,
    sensor: bool = True,
    mismatch: float = 0.2,
    realtime_priority: int | None = None,
):
    """Run the demonstration trajectory in real time; returns the RunSummary."""
    robot = load_robot(robot_name)
    traj = demo_trajectory(robot, loads=NO_LOAD)
    sim = SimulatedRobot(robot, loads=NO_LOAD, stiffness_scale=1.0 + mismatch)
    ctl = Controller(
        robot,
        sim,
        rate_hz=rate_hz,
        loads=NO_LOAD,
        sensor=SimulatedShapeSensor(sim) if sensor else None,
    )
    plan = ctl.plan(traj)
    # a trajectory longer than the demonstration: repeat it
    if duration_s > traj.end_s:
        reps = int(np.ceil(duration_s / traj.end_s))
        times = np.concatenate([traj.times_s + k * (traj.end_s + 1e-3) for k in range(reps)])
        pts = np.concatenate([traj.points_m] * reps)
        plan = ctl.plan(Trajectory(times, pts, source="demo, repeated"))
    return ctl.run(plan, duration_s=duration_s, realtime_priority=realtime_priority)


@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_bench_controller_step(benchmark, name):
    robot = load_robot(name)
    traj = demo_trajectory(robot, loads=NO_LOAD)
    sim = SimulatedRobot(robot, loads=NO_LOAD, stiffness_scale=1.2, clock="sim")
    ctl = Controller(robot, sim, loads=NO_LOAD, sensor=SimulatedShapeSensor(sim))
    ctl.start(traj)
    period = ctl.period_s

    def cycle():
        sim.clock.advance(period)
        ctl.step()

    for _ in range(200):  # warm-up (and the first sensor frames)
        cycle()
    benchmark.pedantic(cycle, rounds=2000, iterations=1)
    while len(ctl._count.latency_s) < 2200:  # with --benchmark-disable pedantic runs once
        cycle()
    s = ctl.finish()
    lat = np.asarray(ctl._count.latency_s[200:])
    stats = {
        "latency_p50_s": float(np.median(lat)),
        "latency_p99_s": float(np.percentile(lat, 99)),
        "latency_max_s": float(lat.max()),
        "cycles": int(lat.size),
    }
    benchmark.extra_info.update(stats)
    print(
        f"\n{name}: cycle latency p50 {stats['latency_p50_s'] * 1e6:.0f} us, p99 "
        f"{stats['latency_p99_s'] * 1e6:.0f} us, max {stats['latency_max_s'] * 1e6:.0f} us "
        f"({stats['cycles']} cycles, simulated clock)"
    )
    assert s.n_cycles >= 2200 and s.stop_reason == "completed"


@pytest.mark.skipif(not LONG, reason="real-time run; set SOFTSHAPE_LONG=1")
@pytest.mark.parametrize("name", ["fea-2", "cbha"])
def test_realtime_500hz(name):
    s = sustained(name, 5.0)
    print(
        f"\n{name} 500 Hz, 5 s real time: rate {s.rate_hz:.2f} Hz, latency p50 "
        f"{s.latency_p50_s * 1e6:.0f} us, p99 {s.latency_p99_s * 1e6:.0f} us, max "
        f"{s.latency_max_s * 1e6:.0f} us, missed deadlines {s.missed_deadlines}"
    )
    assert s.stop_reason == "completed"
    assert abs(s.rate_hz - 500.0) < 5.0
    assert s.latency_p99_s < 1e-3


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="sustained real-time run of the controller")
    p.add_argument("--robot", default="fea-2")
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--rate", type=float, default=500.0)
    p.add_argument("--no-sensor", action="store_true")
    p.add_argument("--mismatch", type=float, default=0.2)
    p.add_argument("--rt-priority", type=int, default=None)
    a = p.parse_args(argv)
    s = sustained(
        a.robot,
        a.duration,
        rate_hz=a.rate,
        sensor=not a.no_sensor,
        mismatch=a.mismatch,
        realtime_priority=a.rt_priority,
    )
    d = s.to_dict()
    d.pop("sme_over_time")
    print(json.dumps({"robot": a.robot, "duration_s": a.duration, **d}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
