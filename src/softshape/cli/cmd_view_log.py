"""``softshape view-log``: a run log (CSV) as a Rerun recording; the ``run --view`` options."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

from .._validation import SoftshapeError
from ..control.trajectory import Trajectory
from ..control.view import RunView, ViewStats, record_log, show_recording
from ..models.robot import load_robot
from ._common import add_load_options, add_robot_option, loads_from_args
from ._output import console, output_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view-log",
        help="turn a run log (CSV of `softshape run --log`) into a Rerun recording (.rrd)",
        description=(
            "Write a Rerun recording of a run log: commanded and measured pressures, SME and "
            "cycle latency as time series, and the model shapes of the commands in 3D (with "
            "--targets, the target shapes too). Open it with `rerun FILE.rrd`. Needs the "
            "'view' extra (pip install 'softshape[view]')."
        ),
    )
    p.add_argument("log", help="the run log (CSV)")
    add_robot_option(p)
    p.add_argument("--targets", default=None, help="the run's trajectory CSV (target shapes)")
    p.add_argument("--out", default=None, help="recording file (default: the log's name, .rrd)")
    p.add_argument("--shape-hz", type=float, default=10.0, help="3D frames per second of run time")
    p.add_argument("--view", action="store_true", help="also open the recording in the viewer")
    add_load_options(p)
    p.set_defaults(func=run)


def add_view_options(p: argparse.ArgumentParser) -> None:
    """``--view``, ``--view-url``, ``--record``, ``--view-shape-hz`` of ``softshape run``."""
    g = p.add_argument_group("live view (the 'view' extra: pip install 'softshape[view]')")
    g.add_argument(
        "--view", action="store_true", help="stream the run to a Rerun viewer (started here)"
    )
    g.add_argument(
        "--view-url",
        default=None,
        help="stream to a running Rerun viewer at this address (rerun+http://HOST:9876/proxy)",
    )
    g.add_argument("--record", default=None, help="save the run as a Rerun recording (.rrd)")
    g.add_argument(
        "--view-shape-hz", type=float, default=10.0, help="3D frames per second of run time"
    )


def open_view(
    args: argparse.Namespace, robot: Any, loads: Any, *, stack: contextlib.ExitStack
) -> RunView | None:
    """The run's :class:`RunView` from the options (``None`` without any), closed by
    ``stack``: a line on stderr then says what was logged."""
    if not (args.view or args.view_url or args.record):
        return None
    record = None if args.record is None else output_file(args.record, option="--record")
    view = RunView(
        robot,
        record=record,
        spawn=bool(args.view),
        url=args.view_url,
        loads=loads,
        shape_hz=args.view_shape_hz,
    )
    stack.callback(lambda: _report(view.close()))
    return view


def _report(st: ViewStats) -> None:
    where = f", recording {st.record_path}" if st.record_path else ""
    print(
        f"softshape run: view: {st.frames} cycles and {st.shapes} 3D frames logged, "
        f"{st.dropped} dropped{where}",
        file=sys.stderr,
    )
    if st.error:
        print(f"softshape run: warning: {st.error}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    loads = loads_from_args(robot, args)
    log = Path(args.log)
    if not log.is_file():
        raise SoftshapeError(f"log {args.log!r}: no such file")
    out = args.out if args.out is not None else str(log.with_suffix(".rrd"))
    traj = None if args.targets is None else Trajectory.read_csv(args.targets)
    st = record_log(
        log,
        robot,
        output_file(out, option="--out"),
        trajectory=traj,
        loads=loads,
        shape_hz=args.shape_hz,
    )
    console().print(f"wrote {out}: {st.frames} cycles, {st.shapes} 3D frames")
    if args.view:
        _spawn_viewer(out)
    return 0


def _spawn_viewer(path: str) -> None:
    show_recording(path)
