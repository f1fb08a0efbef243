"""The real-time budget of ``softshape run`` on this machine (a script, not a test).

For each robot and plant placement, a 500 Hz run of the demonstration trajectory with the
simulated driver and sensor (20 % stiffness mismatch, no gravity) while another process keeps
a core busy; before and after them, a bare loop with the controller's sleep-and-spin schedule
and deadline count that does no work: its missed deadlines are the machine's floor. Prints
one JSON object per run and a table; the figures are in docs/hardware.md, section 7::

    python benchmarks/realtime_budget.py --duration 60 [--rt-priority 50] [--json out.json]
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

from softshape import load_robot
from softshape.control.clock import RealClock
from softshape.control.controller import Controller
from softshape.control.plant_process import ProcessPlantRobot
from softshape.control.safety import restore_scheduler, set_realtime_priority
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import Trajectory, demo_trajectory
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))


def bare_loop(duration_s: float, rate_hz: float, priority: int | None) -> dict:
    """The controller's schedule (``RealClock.sleep_until`` of ``t0 + k / rate``, a period
    that ends without its cycle counts as missed, no catch-up) doing no work."""
    old, note = set_realtime_priority(priority)
    clock, period = RealClock(), 1.0 / rate_hz
    gc.collect()
    gc.freeze()
    try:
        t0 = clock.now()
        end = t0 + duration_s
        k = n = missed = 0
        late: list[float] = []
        while True:
            clock.sleep_until(t0 + k * period)
            now = clock.now()
            if now >= end:
                break
            late.append(now - (t0 + k * period))
            n += 1
            j = int((now - t0) / period + 1e-9)
            if j > k:
                missed += j - k
                k = j
            k += 1
    finally:
        gc.unfreeze()
        restore_scheduler(old)
    w = np.asarray(late)
    return {
        "run": "bare loop",
        "cycles": n,
        "missed_deadlines": missed,
        "missed_percent": 100.0 * missed / max(n + missed, 1),  # of the periods elapsed
        "wake_late_p99_s": float(np.percentile(w, 99)),
        "sched_fifo": old is not None,
        "note": note,
    }


def controller_run(
    name: str, plant: str, duration_s: float, rate_hz: float, priority: int | None
) -> dict:
    robot = load_robot(name)
    cls = ProcessPlantRobot if plant == "process" else SimulatedRobot
    sim = cls(robot, loads=NO_LOAD, stiffness_scale=1.2)
    try:
        ctl = Controller(
            robot, sim, rate_hz=rate_hz, loads=NO_LOAD, sensor=SimulatedShapeSensor(sim)
        )
        traj = demo_trajectory(robot, loads=NO_LOAD)
        reps = math.ceil(duration_s / traj.end_s) + 1
        times = np.concatenate([traj.times_s + k * (traj.end_s + 1e-3) for k in range(reps)])
        plan = ctl.plan(Trajectory(times, np.concatenate([traj.points_m] * reps)))
        s = ctl.run(plan, duration_s=duration_s, realtime_priority=priority)
    finally:
        sim.close()
    return {
        "run": f"{name}, plant {plant}",
        "cycles": s.n_cycles,
        "missed_deadlines": s.missed_deadlines,
        "missed_percent": 100.0 * s.missed_deadlines / max(s.n_cycles + s.missed_deadlines, 1),
        "rate_hz": s.rate_hz,
        "latency_p50_s": s.latency_p50_s,
        "latency_p99_s": s.latency_p99_s,
        "latency_max_s": s.latency_max_s,
        "measurements": s.measurements,
        "sme_m": s.sme_m,
        "stop": s.stop_reason,
        "messages": list(s.messages),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--robots", default="fea-2,cbha")
    ap.add_argument("--plants", default="process,inline")
    ap.add_argument("--rt-priority", type=int, default=None)
    ap.add_argument("--no-busy", action="store_true", help="no busy process")
    ap.add_argument("--json", default=None, help="write the results to this file")
    args = ap.parse_args(argv)
    busy = None
    if not args.no_busy:
        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    results = []
    try:
        time.sleep(0.5)
        results.append(bare_loop(args.duration, args.rate, args.rt_priority))
        print(json.dumps(results[-1]), flush=True)
        for name in args.robots.split(","):
            for plant in args.plants.split(","):
                results.append(
                    controller_run(name, plant, args.duration, args.rate, args.rt_priority)
                )
                print(json.dumps(results[-1]), flush=True)
        results.append(bare_loop(args.duration, args.rate, args.rt_priority))
        print(json.dumps(results[-1]), flush=True)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    floor = max(r["missed_percent"] for r in results if r["run"] == "bare loop")
    print(f"\nload: {os.getloadavg()}; floor (worst bare loop): {floor:.3f} % of cycles")
    for r in results:
        extra = (
            f"  p99 {r['latency_p99_s'] * 1e3:.3f} ms  over floor "
            f"{r['missed_percent'] - floor:+.3f} %"
            if "latency_p99_s" in r
            else f"  wake-up p99 {r['wake_late_p99_s'] * 1e3:.3f} ms"
        )
        print(
            f"{r['run']:<22} missed {r['missed_deadlines']:>6} ({r['missed_percent']:.3f} %){extra}"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"floor_percent": floor, "runs": results}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
