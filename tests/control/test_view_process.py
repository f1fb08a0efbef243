"""The view's logging process: it never stops the loop when it dies, and it flushes the
recording however the run ends (an exception, Ctrl-C, the loop's process gone).

Every recording is read back with Rerun's own chunk reader (``tests/_support/rrd.py``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rerun", reason="the 'view' extra (rerun-sdk) is not installed")

from _support.rrd import FakeController, entity_rows, series
from softshape.control._view_logger import set_autogroup_nice
from softshape.control.controller import Controller, read_log
from softshape.control.simulated import SimulatedRobot
from softshape.control.trajectory import demo_trajectory
from softshape.control.view import RunView, ViewWarning

TESTS = Path(__file__).resolve().parents[1]
CMD = "/pressure/command_kpa/P1"


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    return env


@pytest.mark.slow  # a logging process: a few seconds to start
def test_a_dead_logger_never_stops_the_loop(fea1, tmp_path):
    view = RunView(fea1, record=tmp_path / "k.rrd")
    view.attach(FakeController())
    for k in range(100):
        view.on_cycle(k)
    logger = view._link.worker
    logger.kill()
    logger.wait(30)
    with pytest.warns(ViewWarning, match="ended") as caught:
        for k in range(100, 3000):  # the loop goes on; the view notices within 256 cycles
            view.on_cycle(k)
    assert len([w for w in caught if w.category is ViewWarning]) == 1  # said once
    st = view.close()
    assert st.error is not None and "ended early (exit code -9)" in st.error
    assert st.frames + st.dropped == 3000 and st.dropped >= 2900 - 256
    assert st.frames == view._series.taken_by_reader()


@pytest.mark.parametrize("process", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_an_exception_in_the_run_still_flushes_the_recording(fea1, tmp_path, process):
    sim = SimulatedRobot(fea1, clock="sim")
    traj = demo_trajectory(fea1, loads=fea1.loads())
    rrd, log = tmp_path / "e.rrd", tmp_path / "e.csv"
    with pytest.raises(RuntimeError, match="a bug in a callback"):
        with RunView(fea1, record=rrd, process=process) as view:
            ctl = Controller(fea1, sim)
            view.attach(ctl, traj)

            def on_cycle(k: int) -> None:
                view.on_cycle(k)
                if k == 40:
                    raise RuntimeError("a bug in a callback")

            ctl.run(traj, duration_s=1.0, log=log, on_cycle=on_cycle)
    t, cmd_kpa = series(entity_rows(rrd), CMD)
    assert t.size == 41 and view.close().frames == 41
    logged = read_log(log)
    k = np.searchsorted(logged["time_s"], t - 5e-7)
    np.testing.assert_allclose(cmd_kpa * 1e3, logged["cmd_P1_pa"][k], atol=0.051)


def _stat_fields(path: Path) -> list[str]:
    """The fields of a /proc stat file after the command's ")": state is [0], the
    session [3], the niceness [16]."""
    return path.read_text().rsplit(")", 1)[1].split()


@pytest.mark.slow  # a logging process: a few seconds to start
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_logger_and_every_thread_of_it_run_below_the_loop(fea1, tmp_path):
    view = RunView(fea1, record=tmp_path / "n.rrd")
    view.attach(FakeController())  # the logger is ready: the Rerun SDK's threads run
    pid = view._link.worker.pid
    try:
        # a session of its own (Ctrl-C is not for it) ...
        assert int(_stat_fields(Path(f"/proc/{pid}/stat"))[3]) == pid != os.getsid(0)
        # ... whose autogroup, which the scheduler weighs against the loop's, is at 19
        group = Path(f"/proc/{pid}/autogroup")
        if group.exists():  # a kernel with autogroups
            logger_group = group.read_text().split()  # "/autogroup-N nice 19"
            assert len(logger_group) == 3 and logger_group[-1] == "19", logger_group
            # the loop's own: another one, or empty where the loop is in the default
            # autogroup (a process no session leader started: the kernel does not name it)
            loop_group = Path("/proc/self/autogroup").read_text().split()
            assert not loop_group or loop_group[0] != logger_group[0], loop_group
        threads = [
            (t.joinpath("comm").read_text().strip(), int(_stat_fields(t / "stat")[16]))
            for t in Path(f"/proc/{pid}/task").iterdir()
        ]
        assert len(threads) > 1 and {nice for _, nice in threads} == {19}, threads
        if group.exists():  # what close() does first, so that the logger gets to its end
            assert set_autogroup_nice(0, pid) and group.read_text().split()[-1] == "0"
    finally:
        view.close()


def _gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")  # a zombie: it has ended


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_logger_flushes_when_the_loops_process_is_gone(tmp_path):
    # a script without a __main__ guard: the logger does not run it again
    script = tmp_path / "gone.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import os, sys
            sys.path.insert(0, {str(TESTS)!r})
            from _support.rrd import FakeController
            from softshape import load_robot
            from softshape.control.view import RunView

            view = RunView(load_robot("fea-1"), record=sys.argv[1])
            view.attach(FakeController())
            for k in range(50):
                view.on_cycle(k)
            print(view._link.worker.pid, flush=True)
            os._exit(0)  # no close: the logger finds its socket closed
            """
        )
    )
    rrd = tmp_path / "g.rrd"
    out = subprocess.run(
        [sys.executable, str(script), str(rrd)],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
        check=True,
    )
    pid = int(out.stdout.split()[-1])
    end = time.monotonic() + 120
    while not _gone(pid):
        assert time.monotonic() < end, "the logger did not end after its loop's process"
        time.sleep(0.2)
    t, _ = series(entity_rows(rrd), CMD)
    np.testing.assert_allclose(t, np.arange(1.0, 51.0), atol=1e-9)


@pytest.mark.slow  # a real-time run until Ctrl-C
def test_ctrl_c_ends_the_run_and_the_recording_holds_it(tmp_path):
    log, rrd = tmp_path / "c.csv", tmp_path / "c.rrd"
    cmd = [sys.executable, "-m", "softshape", "run", "--robot", "fea-1", "--duration", "600"]
    cmd += ["--log", str(log), "--record", str(rrd), "--quiet"]
    p = subprocess.Popen(
        cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        end = time.monotonic() + 300
        while not (log.is_file() and log.read_text().count("\n") > 200):
            assert p.poll() is None and time.monotonic() < end, "the run did not start"
            time.sleep(0.2)
        p.send_signal(signal.SIGINT)  # what Ctrl-C sends to the loop's process
        _, err = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    rows = read_log(log)
    t, cmd_kpa = series(entity_rows(rrd), CMD)
    assert t.size > 200 and f"view: {t.size} cycles" in err and "0 dropped" in err, err
    k = np.searchsorted(rows["time_s"], t - 5e-7)
    np.testing.assert_allclose(rows["time_s"][k], t, atol=1e-6)
    np.testing.assert_allclose(cmd_kpa * 1e3, rows["cmd_P1_pa"][k], atol=0.051)
