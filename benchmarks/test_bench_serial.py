"""Round-trip latency of one SET/ACK cycle of SerialDriver over a pseudo-terminal.

The fake device (softshape.control.fake_device) answers from a thread of the same process, so
this measures the host side (encode, write, select, read, parse) plus the pty and one thread
hand-over each way: a lower bound for real hardware, whose USB CDC link adds its own latency
(typically 0.1-1 ms per direction for full-speed USB).

Median and p99 of the driver's own rtt measurements are stored in ``extra_info`` and printed.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pytest.importorskip("serial", reason="pyserial (extra 'hardware') not installed")
if not hasattr(os, "openpty"):  # pragma: no cover
    pytest.skip("pseudo-terminals needed", allow_module_level=True)

from softshape.control.fake_device import FakeDevice
from softshape.control.serial_driver import SerialDriver


@pytest.mark.parametrize("n_channels", [2, 6])
def test_bench_serial_set_ack_roundtrip(benchmark, n_channels):
    cmd = np.linspace(10e3, 60e3, n_channels)
    with FakeDevice(n_channels, time_constant_s=0.5e-3, accuracy=0.02) as dev:
        with SerialDriver(dev.port, timeout_s=0.5) as drv:
            for _ in range(50):  # warm-up
                drv.set_pressures(cmd)
            rtts: list[float] = []

            def cycle():
                rtts.append(drv.set_pressures(cmd).rtt_s)

            benchmark.pedantic(cycle, rounds=3000, iterations=1)
            # with --benchmark-disable pedantic runs once: collect a distribution anyway
            while len(rtts) < 3000:
                cycle()
            assert drv.n_timeouts == 0
    r = np.asarray(rtts)
    stats = {
        "rtt_median_s": float(np.median(r)),
        "rtt_p99_s": float(np.percentile(r, 99)),
        "rtt_max_s": float(r.max()),
        "cycles": int(r.size),
    }
    benchmark.extra_info.update(stats)
    print(
        f"\nSET/ACK over pty, {n_channels} channels: median {stats['rtt_median_s'] * 1e6:.0f} us,"
        f" p99 {stats['rtt_p99_s'] * 1e6:.0f} us, max {stats['rtt_max_s'] * 1e6:.0f} us "
        f"({stats['cycles']} cycles)"
    )
    assert np.all(r > 0)
