"""A NatNet server simulator on loopback: streams a recorded Motive take as OptiTrack Motive
would (frames of data with marker sets and rigid bodies), unicast to every client that sent a
connect or keep-alive, or to a multicast group; with dropped, reordered frames and a stop.

Packet layout as in ``softshape.control.natnet`` (bitstream 3.x, or 4.1 with section sizes).
"""

from __future__ import annotations

import select
import socket
import struct
import threading
import time
from collections.abc import Sequence

import numpy as np

NAT_CONNECT, NAT_SERVERINFO, NAT_FRAMEOFDATA, NAT_KEEPALIVE = 0, 1, 7, 10


def _section(version: tuple[int, int], count: int, body: bytes) -> bytes:
    head = struct.pack("<i", count)
    if version >= (4, 1):
        head += struct.pack("<i", len(body))
    return head + body


def encode_frame(
    frame: int,
    marker_sets: dict[str, np.ndarray],
    rigid_bodies: dict[int, np.ndarray],
    version: tuple[int, int],
    *,
    tracked: dict[int, bool] | None = None,
) -> bytes:
    """A frame-of-data packet: marker sets, no unlabelled markers, rigid bodies (identity
    rotation), no skeletons, labelled markers, force plates or devices, a zero timecode."""
    sets = b"".join(
        name.encode() + b"\0" + struct.pack("<i", len(p)) + np.asarray(p, "<f4").tobytes()
        for name, p in marker_sets.items()
    )
    bodies = b""
    for rb_id, pos in rigid_bodies.items():
        ok = True if tracked is None else tracked.get(rb_id, True)
        bodies += struct.pack("<i", rb_id) + np.asarray(pos, "<f4").tobytes()
        bodies += struct.pack("<4f", 0.0, 0.0, 0.0, 1.0) + struct.pack("<f", 1e-4)
        bodies += struct.pack("<h", 1 if ok else 0)
    payload = struct.pack("<i", frame)
    payload += _section(version, len(marker_sets), sets)
    payload += _section(version, 0, b"")  # legacy unlabelled markers
    payload += _section(version, len(rigid_bodies), bodies)
    payload += _section(version, 0, b"")  # skeletons
    if version >= (4, 1):
        payload += _section(version, 0, b"")  # assets
    payload += _section(version, 0, b"")  # labelled markers
    payload += _section(version, 0, b"") + _section(version, 0, b"")  # force plates, devices
    payload += struct.pack("<IIdQQQhi", 0, 0, frame / 120.0, 0, 0, 0, 0, 0)
    return struct.pack("<HH", NAT_FRAMEOFDATA, len(payload)) + payload


def encode_server_info(version: tuple[int, int], name: str = "Motive") -> bytes:
    body = name.encode().ljust(256, b"\0") + bytes([3, 1, 0, 0]) + bytes([*version, 0, 0])
    body += struct.pack("<QH?4B", 1_000_000, 1511, False, 239, 255, 42, 99)
    return struct.pack("<HH", NAT_SERVERINFO, len(body)) + body


class NatNetServer:
    """Streams ``positions_m`` (F, M, 3) [m, Motive frame] as marker set ``set_name`` (and as
    rigid body 1 the first marker), from a background thread.

    Parameters
    ----------
    positions_m : ndarray, shape (F, M, 3)
        NaN (occluded) markers are sent as (0, 0, 0), as Motive does.
    version : (int, int)
    rate_hz : float
        Frames per second of real time.
    order : sequence of int, optional
        Frame indices in the order sent (default every frame once); leave some out to drop
        them, swap neighbours to reorder. The server goes silent after the last one.
    multicast : str, optional
        Send to this group on ``data_port`` (interface 127.0.0.1) instead of unicast.
    first_frame : int
        Frame number of index 0.
    """

    def __init__(
        self,
        positions_m: np.ndarray,
        *,
        version: tuple[int, int] = (3, 1),
        rate_hz: float = 240.0,
        order: Sequence[int] | None = None,
        set_name: str = "Finger",
        multicast: str | None = None,
        data_port: int = 0,
        first_frame: int = 1000,
        answer: bool = True,
    ) -> None:
        self.positions = np.asarray(positions_m, dtype=np.float64)
        self.version = version
        self.period = 1.0 / rate_hz
        self.order = list(range(self.positions.shape[0])) if order is None else list(order)
        self.set_name = set_name
        self.multicast = multicast
        self.data_port = data_port
        self.first_frame = first_frame
        self.answer = answer
        self.cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.cmd.bind(("127.0.0.1", 0))
        self.port = self.cmd.getsockname()[1]
        self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if multicast is not None:
            self.out.setsockopt(
                socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1")
            )
            self.out.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        self.clients: set[tuple[str, int]] = set()
        self.sent: list[int] = []  # frame numbers, in the order sent
        self._stop = threading.Event()
        self.done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="natnet-server-sim", daemon=True)

    def packet(self, index: int) -> bytes:
        p = np.nan_to_num(self.positions[index], nan=0.0)
        return encode_frame(
            self.first_frame + index, {self.set_name: p, "all": p}, {1: p[0]}, self.version
        )

    def __enter__(self) -> NatNetServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.cmd.close()
        self.out.close()

    def _serve_commands(self, wait_s: float) -> None:
        r, _, _ = select.select([self.cmd], [], [], wait_s)
        if not r:
            return
        try:
            data, addr = self.cmd.recvfrom(65535)
        except OSError:
            return
        msg = struct.unpack("<H", data[:2])[0] if len(data) >= 2 else -1
        if msg == NAT_CONNECT and self.answer:
            self.cmd.sendto(encode_server_info(self.version), addr)
        elif msg == NAT_KEEPALIVE:
            self.clients.add(addr)

    def _run(self) -> None:
        todo = list(self.order)
        t_next: float | None = None
        while not self._stop.is_set():
            ready = bool(todo) and (self.multicast is not None or bool(self.clients))
            now = time.monotonic()
            if ready and t_next is None:
                t_next = now
            wait = 0.005 if not ready or t_next is None else min(max(t_next - now, 0.0), 0.005)
            self._serve_commands(wait)
            if not todo:
                self.done.set()
                continue
            if not ready or t_next is None or time.monotonic() < t_next:
                continue
            i = todo.pop(0)
            pkt = self.packet(i)
            dests = (
                [(self.multicast, self.data_port)]
                if self.multicast is not None
                else list(self.clients)
            )
            for d in dests:
                self.out.sendto(pkt, d)
            self.sent.append(self.first_frame + i)
            t_next += self.period
