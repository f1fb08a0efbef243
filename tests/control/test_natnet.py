"""The NatNet client and sensor against a server simulator streaming recorded takes on
loopback: exact positions, dropped and reordered datagrams, a server that stops, one that
never answers, multicast where the kernel allows it; the packet parser on hand-built and
truncated packets. The sensor's clock is simulated; real waits are bounded polls."""

from __future__ import annotations

import json
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest

import softshape.cli.main as cli_main
from _support.natnet_server import NatNetServer, encode_frame
from softshape._status import RunStatus
from softshape._validation import SoftshapeError
from softshape.control.clock import SimClock
from softshape.control.natnet import (
    NatNetError,
    NatNetSensor,
    parse_frame,
    parse_natnet_spec,
)
from softshape.io.motive import read_motive_csv

DATA = Path(__file__).resolve().parents[1] / "data"
FINGER = read_motive_csv(DATA / "motive" / "finger_mm_v123.csv", markers=["M1", "M2", "M3", "M4"])
WING = read_motive_csv(DATA / "motive_real" / "pathviewr_wing_markers_excerpt.csv")
F32 = 1e-6  # float32 of positions below 1 m [m]


@pytest.fixture(autouse=True)
def _run_registered(monkeypatch):
    if "run" not in cli_main._COMMANDS:
        monkeypatch.setattr(cli_main, "_COMMANDS", (*cli_main._COMMANDS, "run"))


def _poll(sensor, until, timeout_s: float = 10.0) -> list:
    """Read (bounded real time) until ``until()`` is true and nothing more arrives."""
    out = []
    t_end = time.monotonic() + timeout_s
    quiet = 0
    while time.monotonic() < t_end:
        m = sensor.read()
        if m is not None:
            out.append(m)
            quiet = 0
        elif until():
            quiet += 1
            if quiet > 20:
                break
        time.sleep(0.001)
    return out


# ------------------------------------------------------------------------------ packets


def test_hand_built_bitstream_3_packet():
    # frame 77: marker set "A" with two markers, one legacy marker, rigid bodies 4 (tracked)
    # and 9 (not), then the rest of a 3.x frame
    body = struct.pack("<i", 77) + struct.pack("<i", 1) + b"A\0" + struct.pack("<i", 2)
    body += struct.pack("<6f", 0.1, 0.2, 0.3, -0.4, 0.5, 0.25)
    body += struct.pack("<i", 1) + struct.pack("<3f", 9.0, 9.0, 9.0)
    body += struct.pack("<i", 2)
    body += struct.pack("<i3f4ffh", 4, 1.0, 2.0, 3.0, 0, 0, 0, 1, 0.001, 1)
    body += struct.pack("<i3f4ffh", 9, 5.0, 6.0, 7.0, 0, 0, 0, 1, 0.001, 0)
    body += struct.pack("<iiii", 0, 0, 0, 0) + struct.pack("<IIdQQQhi", 0, 0, 0.5, 0, 0, 0, 0, 0)
    f = parse_frame(struct.pack("<HH", 7, len(body)) + body, (3, 0))
    assert f.frame == 77 and list(f.marker_sets) == ["A"]
    np.testing.assert_allclose(f.marker_sets["A"], [[0.1, 0.2, 0.3], [-0.4, 0.5, 0.25]], atol=F32)
    np.testing.assert_allclose(f.rigid_bodies[4], [1.0, 2.0, 3.0])
    assert np.all(np.isnan(f.rigid_bodies[9]))


@pytest.mark.parametrize("version", [(3, 0), (3, 1), (4, 0), (4, 1), (4, 2)])
def test_frames_round_trip_and_every_truncation_is_refused(version):
    p = FINGER.positions_m[0]
    pkt = encode_frame(5, {"Finger": p, "all": p}, {1: p[0]}, version)
    f = parse_frame(pkt, version)
    assert f.frame == 5
    np.testing.assert_allclose(f.marker_sets["Finger"], p, atol=F32)
    for n in range(len(pkt) - 1):  # the fields read end before the timecode
        try:
            parse_frame(pkt[:n], version)
        except NatNetError:
            continue
        assert n >= 4 + 4 + 4 + 2 * (7 + 4 + 48) + 4 + 4 + 38  # everything read was there
    rng = np.random.default_rng(0)
    for _ in range(300):  # random bytes: a NatNetError or a frame, nothing else
        junk = bytes(rng.integers(0, 256, int(rng.integers(4, 200)), dtype=np.uint8))
        junk = struct.pack("<HH", 7, len(junk)) + junk
        try:
            parse_frame(junk, version)
        except NatNetError:
            pass


def test_spec_parsing():
    s = parse_natnet_spec("natnet://10.0.0.5:1600?multicast=239.1.2.3&data_port=1700&version=4.1")
    assert (s.host, s.command_port, s.data_port, s.multicast, s.version) == (
        "10.0.0.5",
        1600,
        1700,
        "239.1.2.3",
        (4, 1),
    )
    assert parse_natnet_spec("natnet://h?multicast=").multicast == "239.255.42.99"
    assert parse_natnet_spec("natnet://h").multicast is None
    for bad in ("natnet://", "natnet://h:99999", "natnet://h?version=2.9", "natnet://h?x=1"):
        with pytest.raises(SoftshapeError, match="--sensor"):
            parse_natnet_spec(bad)


# ------------------------------------------------------------------------------ streaming


@pytest.mark.parametrize("version", [(3, 1), (4, 1)])
def test_unicast_stream_with_drops_reordering_and_a_stop(fea2, version):
    order = [0, 1, 2, 4, 6, 5, 7, 8, 9, 10, 11]  # frame 3 dropped, 5 and 6 swapped
    with NatNetServer(FINGER.positions_m, version=version, order=order) as srv:
        clock = SimClock()
        with NatNetSensor(
            f"natnet://127.0.0.1:{srv.port}",
            fea2,
            rotation=np.eye(3),
            translation_m=np.zeros(3),
            arc_lengths_m=[0.0, 0.03, 0.06, 0.09],
            clock=clock,
        ) as sen:
            got = _poll(sen, srv.done.is_set)
            frames = [m.frame for m in got]
            # frames that arrived together: only the newest is delivered (the first may be
            # superseded on a loaded machine); the last is always delivered
            assert frames[0] >= 1000 and frames[-1] == 1011
            assert np.all(np.diff(frames) > 0)  # never backwards
            for m in got:
                want = FINGER.positions_m[m.frame - 1000]
                np.testing.assert_allclose(m.points_m, want, atol=F32)  # NaN where occluded
            assert 1003 not in frames and sen.n_late == 1 and sen.n_lost == 2
            assert not sen.finished
            clock.advance(0.4)
            assert sen.read() is None and not sen.finished
            clock.advance(0.2)  # 0.6 s of silence > 0.5 s
            assert sen.read() is None and sen.finished
            assert "server stopped" in sen.finish_reason and "1011" in sen.finish_reason


def test_marker_and_rigid_body_selection(fea2):
    with NatNetServer(FINGER.positions_m, order=[0] * 2000) as srv:
        spec = f"natnet://127.0.0.1:{srv.port}?version=3.1"
        with NatNetSensor(
            spec, fea2, markers=["rb:1", "Finger#4"], rotation=np.eye(3), translation_m=np.zeros(3)
        ) as sen:
            m = sen.read()
            np.testing.assert_allclose(m.points_m, FINGER.positions_m[0][[0, 3]], atol=F32)
        with pytest.raises(
            NatNetError, match=r"no marker set 'Hand' \(sets: \['Finger', 'all'\]\)"
        ):
            NatNetSensor(spec, fea2, markers=["Hand"])
        with pytest.raises(NatNetError, match="has 4 markers, not 5"):
            NatNetSensor(spec, fea2, markers=["Finger#5"])


def test_default_transform_puts_the_base_marker_on_the_base(fea2):
    with NatNetServer(FINGER.positions_m, order=[0, 1]) as srv:
        with NatNetSensor(f"natnet://127.0.0.1:{srv.port}", fea2) as sen:
            m = sen.read()
            np.testing.assert_allclose(m.points_m[0], fea2.base_position_m, atol=F32)
            assert m.points_m.shape == (4, 3) and sen.server_name == "Motive"


def test_a_server_that_never_answers(fea2):
    quiet = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    quiet.bind(("127.0.0.1", 0))
    port = quiet.getsockname()[1]
    try:
        with pytest.raises(NatNetError, match="no answer to the connect request"):
            NatNetSensor(f"natnet://127.0.0.1:{port}", fea2, connect_timeout_s=0.1)
        with pytest.raises(NatNetError, match="no frame of data within"):
            NatNetSensor(f"natnet://127.0.0.1:{port}?version=3.1", fea2, connect_timeout_s=0.1)
    finally:
        quiet.close()


def test_multicast_on_loopback(fea2):
    group, port = "239.255.42.99", 0
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(("", 0))
        port = probe.getsockname()[1]
        mreq = socket.inet_aton(group) + socket.inet_aton("127.0.0.1")
        probe.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
    except OSError as exc:
        pytest.skip(f"the kernel refuses multicast on 127.0.0.1 ({exc})")
    finally:
        probe.close()
    order = list(range(12)) * 20  # frames repeat: the client joins at any time
    with NatNetServer(
        FINGER.positions_m, order=order, multicast=group, data_port=port, rate_hz=500.0
    ) as srv:
        spec = f"natnet://127.0.0.1:{srv.port}?multicast={group}&data_port={port}"
        with NatNetSensor(spec, fea2, rotation=np.eye(3), translation_m=np.zeros(3)) as sen:
            got = _poll(sen, lambda: len(srv.sent) > 24)
            assert got
            for m in got:
                want = FINGER.positions_m[m.frame - 1000]
                np.testing.assert_allclose(m.points_m, want, atol=F32)


# ------------------------------------------------------------------------------ softshape run


def _run(capsys, port: int, *extra: str) -> tuple[int, dict]:
    argv = ["run", "--robot", "fea-2", "--sim-clock", "--quiet", "--json", "--duration", "0.5"]
    code = cli_main.main([*argv, "--sensor", f"natnet://127.0.0.1:{port}", *extra])
    return code, json.loads(capsys.readouterr().out)


def test_run_with_a_live_stream(capsys):
    with NatNetServer(FINGER.positions_m) as srv:
        code, d = _run(capsys, srv.port, "--marker-s-mm", "0,30,60,90", "--no-gravity")
    assert code == 0 and d["success"] and d["measurements"] >= 1
    assert d["sme_source"] == "plant"


def test_run_with_a_stream_that_is_not_the_robot_stops_vented(capsys):
    wing = WING.positions_m
    with NatNetServer(wing, set_name="Ard_her_20-317L_4jt7wing") as srv:
        code, d = _run(capsys, srv.port, "--gate-rejections", "1")
    assert code == 1 and d["vented"] and d["status"] == int(RunStatus.IMPLAUSIBLE_MEASUREMENT)
    assert "Motive transform" in d["stop_reason"]


def test_run_without_a_server_exits_2(capsys):
    quiet = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    quiet.bind(("127.0.0.1", 0))
    try:
        argv = ["run", "--robot", "fea-2", "--sim-clock", "--quiet", "--sensor"]
        spec = f"natnet://127.0.0.1:{quiet.getsockname()[1]}?connect_ms=100"
        code = cli_main.main([*argv, spec])
    finally:
        quiet.close()
    err = capsys.readouterr().err
    assert code == 2 and "no answer to the connect request" in err and "Traceback" not in err
