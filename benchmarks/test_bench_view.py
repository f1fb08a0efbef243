"""What the Rerun view costs the control loop.

- ``test_bench_view_on_cycle``: the loop-side work of a live view per cycle
  (:meth:`RunView.on_cycle`: the controller's snapshot and a store into the shared-memory
  ring), with the logging process reading behind it.
- ``test_bench_transport_*``: the loop side of the transports considered for the view (the
  ring's store, an ``os.write`` of the same record to a non-blocking pipe, a
  ``multiprocessing.Queue.put_nowait`` of the snapshot), each with a reader process.
- ``test_realtime_500hz_view``: fea-2 at 500 Hz in real time for a few seconds, without and
  with a recording; slow, runs only with ``SOFTSHAPE_LONG=1``.

The comparison of ``docs/views.md`` is this file run as a script::

    python benchmarks/test_bench_view.py --robot fea-2 --duration 20 --repeat 3

which runs without and with a recording, alternately, ``--repeat`` times, and prints each
run's summary (achieved rate, latency percentiles, missed deadlines), the loop thread's
time waiting on a run queue and its involuntary context switches, the view's counts
(cycles logged, dropped, 3D frames), the logging process's scheduling (its autogroup, its
threads' niceness), the loop-side cost of each ``on_cycle`` (timed in the run) and the
load average before and after, as JSON, with a summary per kind of run at the end.
``--placements`` adds two runs per repeat with the logger placed otherwise (in the loop's
session; in a session of its own at the autogroup's niceness 0, as before),
``--realtime-priority 50`` runs the loop at ``SCHED_FIFO``, and ``--share`` only measures
the CPU shares of a niceness-19 process against this one on one CPU in each placement.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import multiprocessing
import os
import platform
import queue
import resource
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

if importlib.util.find_spec("rerun") is None:  # not imported: the loop's process is without it
    pytest.skip("the 'view' extra (rerun-sdk) is not installed", allow_module_level=True)

from softshape import load_robot
from softshape.control import view as view_mod
from softshape.control._view_ring import Ring
from softshape.control.controller import Controller
from softshape.control.sensors import SimulatedShapeSensor
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import demo_trajectory
from softshape.control.view import RunView
from softshape.mechanics.loads import Loads

NO_LOAD = Loads(gravity=(0.0, 0.0, 0.0))
LONG = os.environ.get("SOFTSHAPE_LONG") == "1"


class _TimedView:
    """``on_cycle`` of a view, timed: the loop-side cost of each call [s]."""

    def __init__(self, view: RunView) -> None:
        self.view = view
        self.times: list[float] = []

    def on_cycle(self, cycle: int) -> None:
        t0 = time.perf_counter()
        self.view.on_cycle(cycle)
        self.times.append(time.perf_counter() - t0)


def _sched_now() -> dict[str, float]:
    """The calling thread's scheduler counts (Linux; empty elsewhere): its time waiting on
    a run queue [ms] (runnable, not running), its involuntary context switches and its
    page faults."""
    try:
        wait_ns = int(Path("/proc/thread-self/schedstat").read_text().split()[1])
        status = Path("/proc/thread-self/status").read_text()
    except OSError:
        return {}
    nvcsw = next(ln for ln in status.splitlines() if ln.startswith("nonvoluntary_ctxt"))
    use = resource.getrusage(resource.RUSAGE_THREAD)
    return {
        "loop_wait_ms": wait_ns / 1e6,
        "loop_nonvoluntary_switches": int(nvcsw.split()[1]),
        "loop_page_faults": use.ru_minflt + use.ru_majflt,
    }


def _logger_sched(pid: int) -> dict:
    """The logging process's scheduling (Linux): whether it shares the loop's autogroup,
    that autogroup's niceness, its threads and their niceness values."""
    try:
        group = Path(f"/proc/{pid}/autogroup").read_text().split()
        same = group[0] == Path("/proc/self/autogroup").read_text().split()[0]
        group_nice = int(group[-1])
    except (OSError, IndexError, ValueError):
        same = group_nice = None
    nice = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:  # the fields after the command's ")": nice is the 17th
            nice.append(int(task.joinpath("stat").read_text().rsplit(")", 1)[1].split()[16]))
        except (OSError, IndexError, ValueError):
            pass
    return {
        "logger_same_autogroup": same,
        "logger_autogroup_nice": group_nice,
        "logger_threads": len(nice),
        "logger_nice": sorted(set(nice)),
    }


def run_with_view(
    robot_name: str,
    duration_s: float,
    *,
    record: Path | None,
    clock: str | None = None,
    timed: bool = False,
    shape_hz: float = 10.0,
    placement: str = "own",
    realtime_priority: int | None = None,
) -> tuple:
    """A run of the demonstration trajectory (real time unless ``clock="sim"``), with a
    recording to ``record`` or none; returns the summary, the view's counts (or None), the
    times of its ``on_cycle`` calls [s] (with ``timed``) and the scheduler's counts.

    ``placement`` of the logging process: ``"own"`` (as :class:`RunView` starts it: a
    session of its own whose autogroup is at niceness 19), ``"loop"`` (in the loop's
    session), ``"earlier"`` (a session of its own, its autogroup at niceness 0: the
    niceness of its threads then does not count against the loop). ``realtime_priority``:
    the loop's thread at ``SCHED_FIFO`` (:meth:`Controller.run`)."""
    view_mod._LOGGER_OWN_SESSION = placement != "loop"
    robot = load_robot(robot_name)
    traj = demo_trajectory(robot, loads=NO_LOAD)
    kw = {} if clock is None else {"clock": clock}
    sim = SimulatedRobot(robot, loads=NO_LOAD, stiffness_scale=1.2, **kw)
    sensor = SimulatedShapeSensor(sim)
    view = (
        None if record is None else RunView(robot, record=record, loads=NO_LOAD, shape_hz=shape_hz)
    )
    if view is not None:
        sensor = view.tap(sensor)
    ctl = Controller(robot, sim, loads=NO_LOAD, sensor=sensor)
    plan = ctl.plan(traj)
    if view is not None:
        view.attach(ctl, traj)
        view_mod._LOGGER_OWN_SESSION = True
        if placement == "earlier":
            Path(f"/proc/{view._link.worker.pid}/autogroup").write_text("0")
    hook = None if view is None else (_TimedView(view) if timed else view)
    sched0 = _sched_now()
    s = ctl.run(
        plan,
        duration_s=duration_s,
        on_cycle=None if hook is None else hook.on_cycle,
        realtime_priority=realtime_priority,
    )
    sched = {k: v - sched0[k] for k, v in _sched_now().items()}
    if view is not None:
        sched.update(_logger_sched(view._link.worker.pid))
    times = hook.times if isinstance(hook, _TimedView) else []
    return s, None if view is None else view.close(), times, sched


@pytest.mark.slow  # a logging process is started, 4-5 s
def test_bench_view_on_cycle(benchmark, tmp_path):
    robot = load_robot("fea-2")
    sim = SimulatedRobot(robot, loads=NO_LOAD, clock="sim")
    ctl = Controller(robot, sim, loads=NO_LOAD)
    view = RunView(robot, record=tmp_path / "b.rrd", loads=NO_LOAD)
    view.attach(ctl, demo_trajectory(robot, loads=NO_LOAD))
    ctl.start(demo_trajectory(robot, loads=NO_LOAD))
    for _ in range(5):
        sim.clock.advance(ctl.period_s)
        ctl.step()
    benchmark.pedantic(view.on_cycle, args=(0,), rounds=2000, iterations=1)
    ctl.finish()
    st = view.close()
    assert st.frames + st.dropped >= 1 and st.error is None


# the transports: one record of fea-2 (time, 2 commands, 2 measurements, latency, SME)
_CMD, _MEAS = np.array([1e4, 2e4]), np.array([1.1e4, 1.9e4])
_RECORD = struct.Struct("<7d")


def _drain_ring(capacity: int, width: int, fd: int, stop) -> None:
    ring = Ring(capacity, width, fd)
    while not stop.is_set():
        time.sleep(0.05)
        ring.take()


def _drain_pipe(fd: int, stop) -> None:
    os.set_blocking(fd, False)
    while not stop.is_set():
        time.sleep(0.05)
        try:
            os.read(fd, 1 << 20)
        except BlockingIOError:
            pass


def _drain_queue(q, stop) -> None:
    while not stop.is_set():
        time.sleep(0.05)
        try:
            while True:
                q.get_nowait()
        except queue.Empty:
            pass


def _with_reader(target, args: tuple, pass_fds: tuple = ()):
    """Start a reader process (fork: this test process has no threads of ours that matter,
    and fork passes the descriptors); returns a stop function."""
    ctx = multiprocessing.get_context("fork")
    stop = ctx.Event()
    p = ctx.Process(target=target, args=(*args, stop), daemon=True)
    p.start()

    def finish() -> None:
        stop.set()
        p.join(10)

    return finish


def test_bench_transport_ring(benchmark):
    ring = Ring(4096, 7)
    finish = _with_reader(_drain_ring, ring.handle())
    benchmark.pedantic(
        lambda: ring.push(0.1, *_CMD.tolist(), *_MEAS.tolist(), 1e-4, 1e-3),
        rounds=5000,
        iterations=1,
    )
    finish()


def test_bench_transport_pipe(benchmark):
    r, w = os.pipe()
    os.set_blocking(w, False)
    finish = _with_reader(_drain_pipe, (r,))

    def push() -> None:
        try:
            os.write(w, _RECORD.pack(0.1, *_CMD.tolist(), *_MEAS.tolist(), 1e-4, 1e-3))
        except BlockingIOError:
            pass

    benchmark.pedantic(push, rounds=5000, iterations=1)
    finish()
    os.close(w)
    os.close(r)


def test_bench_transport_queue(benchmark):
    q = multiprocessing.get_context("fork").Queue(100_000)
    finish = _with_reader(_drain_queue, (q,))

    def push() -> None:
        try:
            q.put_nowait((0.1, _CMD.copy(), _MEAS.copy(), 1e-4, 1e-3))
        except queue.Full:
            pass

    benchmark.pedantic(push, rounds=5000, iterations=1)  # its feeder thread: not counted
    finish()


@pytest.mark.skipif(not LONG, reason="real-time runs; set SOFTSHAPE_LONG=1")
def test_realtime_500hz_view(tmp_path):
    base, _, _, _ = run_with_view("fea-2", 3.0, record=None)
    s, st, _, _ = run_with_view("fea-2", 3.0, record=tmp_path / "v.rrd")
    print(
        f"\nfea-2 500 Hz, 3 s: p99 latency {base.latency_p99_s * 1e6:.0f} us without the view, "
        f"{s.latency_p99_s * 1e6:.0f} us with it; missed {base.missed_deadlines} / "
        f"{s.missed_deadlines}; view {st.frames} cycles, {st.dropped} dropped, "
        f"{st.shapes} 3D frames"
    )
    assert s.stop_reason == "completed" and st.frames + st.dropped == s.n_cycles - 1


_SPIN = (
    "import os, time\nos.nice(19)\n"
    "if {group}: open('/proc/self/autogroup', 'w').write('19')\n"
    "end = time.monotonic() + {s}\nwhile time.monotonic() < end: pass\n"
)
SHARE_CASES = {
    "in this session": (False, False),
    "own session": (True, False),
    "own session, its autogroup at niceness 19": (True, True),
}


def nice19_share(case: str, *, seconds: float = 3.0, cpu: int = 0) -> dict[str, float]:
    """CPU time [s] of a busy loop here (niceness 0) and of a busy process at niceness 19,
    both held on one CPU for ``seconds``, the process placed as ``case`` of
    :data:`SHARE_CASES` says (Linux, with autogroups on, as by default)."""
    own, group = SHARE_CASES[case]
    keep = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})  # the child inherits it
    try:
        child = subprocess.Popen(
            [sys.executable, "-c", _SPIN.format(s=seconds, group=group)],
            **({"start_new_session": True} if own else {"process_group": 0}),
        )
        t0 = time.thread_time()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pass
        mine = time.thread_time() - t0
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)
    finally:
        os.sched_setaffinity(0, keep)
    return {"loop_cpu_s": mine, "nice19_cpu_s": usage.ru_utime + usage.ru_stime}


def _loadavg() -> str:
    try:
        return Path("/proc/loadavg").read_text().strip()
    except OSError:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="control loop timing without and with the view")
    p.add_argument("--robot", default="fea-2")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--repeat", type=int, default=1, help="pairs of runs (without, with)")
    p.add_argument("--shape-hz", type=float, default=10.0, help="the view's 3D frames per second")
    p.add_argument(
        "--placements",
        action="store_true",
        help="two more runs per repeat: the logger in the loop's session, and in a session "
        "of its own at the autogroup's niceness 0 (the earlier design)",
    )
    p.add_argument(
        "--realtime-priority",
        type=int,
        default=None,
        help="the loop's thread at SCHED_FIFO with this priority (root or CAP_SYS_NICE)",
    )
    p.add_argument(
        "--share",
        action="store_true",
        help="only the CPU shares of a niceness-19 busy process against a busy loop here, "
        "on one CPU, in this session and in one of its own",
    )
    a = p.parse_args(argv)
    if a.share:
        shares = [{"case": c, **nice19_share(c)} for _ in range(a.repeat) for c in SHARE_CASES]
        print(json.dumps({"loadavg": _loadavg(), "shares": shares}, indent=2))
        return 0
    arms = [("without view", "own"), ("with view", "own")]
    if a.placements:
        arms.append(("with view, logger in the loop's session", "loop"))
        arms.append(("with view, logger's autogroup at niceness 0 (earlier)", "earlier"))
    runs = []
    with tempfile.TemporaryDirectory() as d:
        for k in range(a.repeat):
            for name, placement in arms:
                rec = None if name == "without view" else Path(d) / f"v{k}.rrd"
                load0 = _loadavg()
                s, st, times, sched = run_with_view(
                    a.robot,
                    a.duration,
                    record=rec,
                    timed=True,
                    shape_hz=a.shape_hz,
                    placement=placement,
                    realtime_priority=a.realtime_priority,
                )
                row = {"run": name, "pair": k, "loadavg_before": load0, "loadavg_after": _loadavg()}
                row.update(sched)
                row.update(
                    {
                        key: getattr(s, key)
                        for key in (
                            "rate_hz",
                            "latency_p50_s",
                            "latency_p99_s",
                            "latency_max_s",
                            "missed_deadlines",
                            "n_cycles",
                        )
                    }
                )
                row["missed_share_pct"] = 100.0 * s.missed_deadlines / max(s.n_cycles, 1)
                row["messages"] = list(s.messages)
                if st is not None:
                    row.update(view_cycles=st.frames, view_dropped=st.dropped, view_3d=st.shapes)
                    row.update(view_3d_dropped=st.shapes_dropped, view_error=st.error)
                    row["logger_cpu_s"] = st.cpu_s  # from its ready, its start not counted
                    row["recording_bytes"] = rec.stat().st_size
                    t_us = np.array(times) * 1e6
                    row["on_cycle_us"] = {
                        "median": float(np.median(t_us)),
                        "p99": float(np.percentile(t_us, 99)),
                        "max": float(t_us.max()),
                    }
                runs.append(
                    {k2: float(v) if isinstance(v, np.floating) else v for k2, v in row.items()}
                )
                print(
                    f"{name}, pair {k}: missed {row['missed_share_pct']:.2f} %, p99 "
                    f"{s.latency_p99_s * 1e3:.2f} ms, load {load0.split()[0]}",
                    file=sys.stderr,
                )
    summary = {}
    for name, _ in arms:
        mine = [r for r in runs if r["run"] == name]
        summary[name] = {
            key: [round(r[key] * scale, 3) for r in mine]
            for key, scale in (
                ("missed_share_pct", 1.0),
                ("latency_p99_s", 1e3),
                ("loop_wait_ms", 1.0),
            )
            if key in mine[0]
        }
    head = {"robot": a.robot, "duration_s": a.duration, "shape_hz": a.shape_hz}
    head["realtime_priority"] = a.realtime_priority
    head["machine"] = f"{platform.machine()} {os.cpu_count()} CPUs, {platform.platform()}"
    print(
        json.dumps(
            {**head, "runs": runs, "summary (missed %, p99 ms, loop wait ms)": summary}, indent=2
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
