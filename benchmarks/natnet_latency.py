"""The latency the NatNet sensor adds (a script, not a test): a server simulator in another
process streams a recorded take on loopback at 240 Hz and notes when it sent each frame; the
sensor is polled as fast as possible and notes when :meth:`NatNetSensor.read` returned each
frame. The difference (same monotonic clock in both processes) is the transport plus the
client's receive and parse; the cost of one ``read()`` is on the control loop's path. The
figures are in docs/hardware.md, section 6::

    python benchmarks/natnet_latency.py [--frames 2400] [--version 4.1]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _support.natnet_server import NatNetServer
from softshape import load_robot
from softshape.control.clock import RealClock
from softshape.control.natnet import NatNetSensor
from softshape.io.motive import read_motive_csv

TAKE = Path(__file__).resolve().parents[1] / "tests" / "data" / "motive" / "finger_mm_v123.csv"


def _serve(positions, version, n, port_q, sent_q) -> None:
    srv = NatNetServer(positions[:n], version=version, rate_hz=240.0)
    times: dict[int, float] = {}

    class Noting:  # the server's sending socket, noting the send time of every frame
        def __init__(self, sock) -> None:
            self.sock = sock

        def sendto(self, pkt, dest):
            frame = int.from_bytes(pkt[4:8], "little", signed=True)
            times.setdefault(frame, time.perf_counter())
            return self.sock.sendto(pkt, dest)

        def close(self) -> None:
            self.sock.close()

    srv.out = Noting(srv.out)
    port_q.put(srv.port)
    with srv:
        srv.done.wait(120.0)
        time.sleep(0.2)
    sent_q.put(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2400)
    ap.add_argument("--version", default="3.1")
    args = ap.parse_args(argv)
    version = tuple(int(v) for v in args.version.split("."))
    take = read_motive_csv(TAKE, markers=["M1", "M2", "M3", "M4"])
    # frame numbers must be unique: repeat the take with increasing numbers
    pos = np.concatenate([take.positions_m] * (args.frames // take.n_frames + 1))[: args.frames]
    ctx = mp.get_context("fork")
    port_q, sent_q = ctx.Queue(), ctx.Queue()
    proc = ctx.Process(target=_serve, args=(pos, version, args.frames, port_q, sent_q))
    proc.start()
    port = port_q.get(timeout=30)
    robot = load_robot("fea-2")
    got: dict[int, float] = {}
    costs = []
    with NatNetSensor(f"natnet://127.0.0.1:{port}", robot, clock=RealClock()) as sen:
        t_end = time.perf_counter() + args.frames / 240.0 + 5.0
        while time.perf_counter() < t_end:
            t0 = time.perf_counter()
            m = sen.read()
            t1 = time.perf_counter()
            if m is not None:
                got[m.frame] = t1
                costs.append(t1 - t0)
            if sen.finished:
                break
        late, lost = sen.n_late, sen.n_lost
    sent = sent_q.get(timeout=60)
    proc.join(10)
    lat = np.array([got[f] - sent[f] for f in got if f in sent and f != min(got)])
    c = np.array(costs[1:])
    print(
        f"bitstream {args.version}, {len(got)} of {args.frames} frames read, late {late}, "
        f"lost {lost}; load {os.getloadavg()}"
    )
    print(
        f"send to read() returned: p50 {np.percentile(lat, 50) * 1e6:.0f} us, p99 "
        f"{np.percentile(lat, 99) * 1e6:.0f} us, max {lat.max() * 1e6:.0f} us"
    )
    print(
        f"read() with a frame: p50 {np.percentile(c, 50) * 1e6:.0f} us, p99 "
        f"{np.percentile(c, 99) * 1e6:.0f} us"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
