"""``softshape app``: the browser app (forward and inverse shapes, grasps) on this machine."""

from __future__ import annotations

import argparse
import threading

from ..app.server import serve
from ._common import add_robot_option


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "app",
        help="serve the interactive browser app (sliders, drag the target, grasps)",
        description=(
            "A local web page with the robot in 3D: chamber-pressure and payload sliders give "
            "the forward shapes (rod and PH-EB); dragging the target's tip or control points "
            "gives the inverse pressures, the predicted shape and its errors; grasps of "
            "built-in, CSV or photographed objects with the planned fingers. Needs the 'app' "
            "extra (pip install 'softshape[app]'). Stop it with Ctrl-C."
        ),
    )
    add_robot_option(p, default="fea-1")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (0.0.0.0: every network interface, visible to others)",
    )
    p.add_argument("--port", type=int, default=8080, help="TCP port (the next free one if taken)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(f"softshape app: preparing {args.robot} (the first start compiles the solvers)...")
    app = serve(args.robot, host=args.host, port=args.port)
    print(f"softshape app: serving on {app.url} (Ctrl-C to stop)", flush=True)
    try:
        threading.Event().wait()
    finally:
        app.stop()
    return 0  # pragma: no cover - only Ctrl-C ends the wait
