"""Live motion capture from OptiTrack Motive over NatNet, its real-time UDP protocol.

A small client of the published protocol (bitstream versions 3.0 to 4.x, the packet layout of
the NatNet SDK's ``PacketClient`` sample and its ``NatNetClient.py``; design notes and the
choice of writing it in ``docs/hardware.md``), and :class:`NatNetSensor`, a shape sensor on
it. The sensor owns no thread: every :meth:`NatNetSensor.read` drains the datagrams waiting
on a non-blocking socket and keeps the newest frame.

Packets are little-endian: ``uint16`` message id, ``uint16`` payload size, payload. A frame
of data (id 7) starts with the frame number, the marker sets (name, then ``x y z`` float32 per
marker, metres), the legacy unlabelled markers and the rigid bodies (id, position, quaternion
``qx qy qz qw``, mean error, tracking flags); from bitstream 4.1 every section count is
followed by the section's size in bytes. The sections after the rigid bodies are not read.
"""

from __future__ import annotations

import math
import re
import socket
import struct
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float
from ..io.motive import rotation_matrix
from .clock import RealClock
from .sensors import ShapeMeasurement, _as_arc_lengths, motive_rotation_for

if TYPE_CHECKING:  # pragma: no cover
    from ..models.robot import Robot

__all__ = [
    "NAT_CONNECT",
    "NAT_FRAMEOFDATA",
    "NAT_KEEPALIVE",
    "NAT_SERVERINFO",
    "NatNetError",
    "NatNetFrame",
    "NatNetSensor",
    "NatNetSource",
    "parse_frame",
    "parse_natnet_spec",
    "parse_server_info",
]

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_FRAMEOFDATA = 7
NAT_KEEPALIVE = 10
DEFAULT_COMMAND_PORT = 1510
DEFAULT_DATA_PORT = 1511
DEFAULT_MULTICAST = "239.255.42.99"
_MAX_PACKET = 65507  # largest UDP payload [bytes]
_I32 = struct.Struct("<i")
_I16 = struct.Struct("<h")
_KEEPALIVE_S = 1.0  # interval of the unicast keep-alive [s]


class NatNetError(SoftshapeError):
    """A NatNet packet that does not follow the protocol, or a server that does not answer."""


@dataclass(frozen=True)
class NatNetFrame:
    """The parts of a NatNet frame of data a shape sensor needs.

    Attributes
    ----------
    frame : int
        Frame number of the server.
    marker_sets : dict of str to ndarray, shape (M, 3)
        Marker positions of every marker set, in stream order [m] (Motive frame; float32,
        read-only views of the packet).
    rigid_bodies : dict of int to ndarray, shape (3,)
        Position of every rigid body by streaming id [m]; NaN when not tracked.
    """

    frame: int
    marker_sets: dict[str, np.ndarray]
    rigid_bodies: dict[int, np.ndarray]


class _Reader:
    """Bounds-checked little-endian reads from one packet."""

    def __init__(self, data: bytes, offset: int = 0) -> None:
        self.data, self.pos = data, offset

    def _need(self, n: int) -> int:
        pos = self.pos
        if n < 0 or pos + n > len(self.data):
            raise NatNetError(
                f"NatNet packet of {len(self.data)} bytes ends at byte {pos}: {n} more needed"
            )
        self.pos = pos + n
        return pos

    def take(self, n: int) -> bytes:
        pos = self._need(n)
        return self.data[pos : pos + n]

    def skip(self, n: int) -> None:
        self._need(n)

    def i32(self) -> int:
        return _I32.unpack_from(self.data, self._need(4))[0]

    def count(self, what: str, item_bytes: int) -> int:
        n = self.i32()
        if n < 0 or n * item_bytes > len(self.data) - self.pos:
            raise NatNetError(f"NatNet frame: {n} {what} cannot fit in the packet")
        return n

    def floats(self, n: int) -> np.ndarray:
        """``n`` float32 values (a read-only view of the packet)."""
        return np.frombuffer(self.data, dtype="<f4", count=n, offset=self._need(4 * n))

    def cstring(self) -> str:
        end = self.data.find(b"\0", self.pos)
        if end < 0:
            raise NatNetError("NatNet frame: a name without its terminating NUL byte")
        s = self.data[self.pos : end].decode("utf-8", errors="replace")
        self.pos = end + 1
        return s


def _sized(version: tuple[int, int]) -> bool:
    return version >= (4, 1)


def parse_frame(packet: bytes, version: tuple[int, int]) -> NatNetFrame:
    """Parse a NatNet frame-of-data packet (message id 7).

    Parameters
    ----------
    packet : bytes
        The whole datagram (header included).
    version : (int, int)
        The server's bitstream version ``(major, minor)``, at least ``(3, 0)``.

    Raises
    ------
    NatNetError
        Not a frame of data, a truncated or inconsistent packet, an unsupported version.
    """
    if version < (3, 0):
        raise NatNetError(f"NatNet bitstream {version[0]}.{version[1]}: expected 3.0 or later")
    r = _Reader(packet)
    msg, size = struct.unpack("<HH", r.take(4))
    if msg != NAT_FRAMEOFDATA:
        raise NatNetError(f"NatNet message {msg}: not a frame of data ({NAT_FRAMEOFDATA})")
    if size + 4 > len(packet):
        raise NatNetError(f"NatNet frame: header says {size} bytes, datagram has {len(packet) - 4}")
    frame = r.i32()
    sized = _sized(version)
    sets: dict[str, np.ndarray] = {}
    n_sets = r.count("marker sets", 5)
    if sized:
        r.i32()
    for _ in range(n_sets):
        name = r.cstring()
        n = r.count(f"markers in set {name!r}", 12)
        sets[name] = r.floats(3 * n).reshape(n, 3)
    n_other = r.count("unlabelled markers", 12)
    if sized:
        r.i32()
    r.skip(12 * n_other)
    bodies: dict[int, np.ndarray] = {}
    n_bodies = r.count("rigid bodies", 38)
    if sized:
        r.i32()
    for _ in range(n_bodies):
        rb_id = r.i32()
        pos = r.floats(3)
        r.skip(16 + 4)  # quaternion, mean marker error
        (params,) = _I16.unpack_from(packet, r._need(2))
        bodies[rb_id] = pos if params & 0x01 else np.full(3, np.nan)
    return NatNetFrame(frame=frame, marker_sets=sets, rigid_bodies=bodies)


def parse_server_info(packet: bytes) -> tuple[str, tuple[int, int]]:
    """The application name and bitstream version ``(major, minor)`` of a server-info
    packet (message id 1: name, 256 bytes; version, 4 bytes; NatNet version, 4 bytes)."""
    r = _Reader(packet)
    msg, _ = struct.unpack("<HH", r.take(4))
    if msg != NAT_SERVERINFO:
        raise NatNetError(f"NatNet message {msg}: not a server info ({NAT_SERVERINFO})")
    name = r.take(256).split(b"\0", 1)[0].decode("utf-8", errors="replace")
    r.take(4)
    nn = r.take(4)
    return name, (nn[0], nn[1])


def _packet(msg: int, payload: bytes = b"") -> bytes:
    return struct.pack("<HH", msg, len(payload)) + payload


@dataclass(frozen=True)
class NatNetSource:
    """Where a NatNet stream comes from: ``natnet://HOST[:PORT][?multicast=GROUP&data_port=N
    &version=M.m&timeout_ms=T&connect_ms=C]`` (``PORT``: the command port, default 1510;
    ``multicast``: join this group (default 239.255.42.99) on ``data_port`` (default 1511)
    instead of unicast; ``version``: the bitstream version, default asked from the server;
    ``timeout_ms``: silence after which the stream counts as stopped, default 500;
    ``connect_ms``: wait for the server's answer and first frame, default 2000)."""

    host: str
    command_port: int = DEFAULT_COMMAND_PORT
    data_port: int = DEFAULT_DATA_PORT
    multicast: str | None = None
    version: tuple[int, int] | None = None
    timeout_s: float = 0.5
    connect_timeout_s: float = 2.0


def parse_natnet_spec(spec: str) -> NatNetSource:
    """A :class:`NatNetSource` from ``natnet://HOST[:PORT][?...]``.

    Raises
    ------
    SoftshapeError
        Not such a specification, a bad port, version or option.
    """
    u = urlsplit(spec)
    if u.scheme != "natnet" or not u.hostname:
        raise SoftshapeError(
            f"--sensor = {spec!r}: expected natnet://HOST[:PORT] (e.g. natnet://192.168.1.5)"
        )
    try:
        port = u.port or DEFAULT_COMMAND_PORT
    except ValueError:
        raise SoftshapeError(
            f"--sensor = {spec!r}: the port is not an integer in [1, 65535]"
        ) from None
    q = {k: v[-1] for k, v in parse_qs(u.query, keep_blank_values=True).items()}
    unknown = set(q) - {"multicast", "data_port", "version", "timeout_ms", "connect_ms"}
    if unknown:
        raise SoftshapeError(
            f"--sensor = {spec!r}: unknown option(s) {sorted(unknown)}; expected multicast, "
            "data_port, version, timeout_ms, connect_ms"
        )
    version = None
    if "version" in q:
        m = re.fullmatch(r"([0-9]+)\.([0-9]+)", q["version"])
        if not m or (int(m[1]), int(m[2])) < (3, 0):
            raise SoftshapeError(
                f"--sensor = {spec!r}: version={q['version']!r}: expected 3.0 or later, e.g. 4.1"
            )
        version = (int(m[1]), int(m[2]))
    try:
        data_port = int(q.get("data_port", DEFAULT_DATA_PORT))
        timeout_s = float(q.get("timeout_ms", 500)) * 1e-3
        connect_s = float(q.get("connect_ms", 2000)) * 1e-3
    except ValueError:
        raise SoftshapeError(
            f"--sensor = {spec!r}: data_port and timeout_ms must be numbers"
        ) from None
    if not 0 < data_port < 65536 or not timeout_s > 0 or not connect_s > 0:
        raise SoftshapeError(
            f"--sensor = {spec!r}: expected a data_port in [1, 65535], a timeout_ms > 0"
        )
    group = q.get("multicast")
    return NatNetSource(
        host=u.hostname,
        command_port=port,
        data_port=data_port,
        multicast=(DEFAULT_MULTICAST if group == "" else group),
        version=version,
        timeout_s=timeout_s,
        connect_timeout_s=connect_s,
    )


_SELECTOR = re.compile(r"(?:rb:(?P<rb>-?[0-9]+))|(?P<set>[^#]+?)(?:#(?P<k>[1-9][0-9]*))?")


class NatNetSensor:
    """The markers of a live NatNet stream as a shape sensor.

    Parameters
    ----------
    source : str or NatNetSource
        ``natnet://HOST[:PORT][?...]`` (:func:`parse_natnet_spec`).
    robot : Robot
    markers : sequence of str, optional
        The robot's markers, base to tip: ``"SET"`` (every marker of a marker set, in stream
        order), ``"SET#k"`` (its k-th marker, from 1) or ``"rb:ID"`` (a rigid body's position
        by streaming id). Default: the first marker set of the first frame other than
        Motive's ``"all"``.
    arc_lengths_m, rotation, translation_m
        As for :class:`~softshape.control.sensors.MotiveCsvSensor` (the default translation
        puts a marker at arc length 0 on the robot's base in the first frame it is seen).
    clock : clock, optional
        Time base (default: bound by the controller to its own, else a real clock).
    connect_timeout_s : float, optional
        How long to wait for the server's first answer and the first frame [s]; default the
        source's (2 s).

    Notes
    -----
    Frames older than the newest one received (reordered datagrams) are dropped and counted
    (``n_late``), gaps in the frame numbers are counted (``n_lost``). A marker at exactly
    ``(0, 0, 0)`` in the Motive frame (how an occluded marker of a marker set is streamed)
    and a rigid body not tracked are NaN. After ``timeout_s`` of silence the stream counts as
    stopped: ``finished`` is true and ``finish_reason`` says so (it resumes if frames come).
    """

    def __init__(
        self,
        source: str | NatNetSource,
        robot: Robot,
        *,
        markers: Any = None,
        arc_lengths_m: object = None,
        rotation: object = None,
        translation_m: object = None,
        clock: object = None,
        connect_timeout_s: float | None = None,
    ) -> None:
        self.source = parse_natnet_spec(source) if isinstance(source, str) else source
        self.robot = robot
        self._wait = as_finite_float(
            self.source.connect_timeout_s if connect_timeout_s is None else connect_timeout_s,
            "connect_timeout_s",
            unit="s",
            positive=True,
        )
        self._selectors = None if markers is None else [self._selector(m) for m in markers]
        self.rotation = (
            motive_rotation_for(robot) if rotation is None else rotation_matrix(rotation)
        )
        self._rot_t = np.ascontiguousarray(self.rotation.T)
        self._given_t = (
            None
            if translation_m is None
            else as_array(translation_m, "translation_m", shape=(3,), unit="m")
        )
        self._clock = clock
        self.n_frames = self.n_late = self.n_lost = self.n_bad = 0
        self.finished = False
        self.finish_reason: str | None = None
        self._last_frame: int | None = None
        self._t_last: float | None = None
        self._t_keepalive = -math.inf
        self.server_name = ""
        self._open_sockets()
        try:
            self.version = self.source.version or self._ask_version()
            first = self._first_frame()
        except BaseException:
            self.close()
            raise
        M = self._resolve(first)
        if arc_lengths_m is None:
            L = robot.length_m
            arc_lengths_m = np.linspace(0.0, L, M) if M > 1 else np.array([L])
        self._s = _as_arc_lengths(arc_lengths_m, robot)
        if self._s.size != M:
            self.close()
            raise SoftshapeError(
                f"arc_lengths_m has {self._s.size} value(s) for {M} NatNet marker(s): "
                "expected one per marker"
            )
        self.translation_m = self._given_t
        self._pending: tuple[int, np.ndarray] | None = (first.frame, self._select(first))

    # ------------------------------------------------------------------ sockets
    def _open_sockets(self) -> None:
        src = self.source
        self._cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._cmd.bind(("", 0))
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._data.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self._server = (socket.gethostbyname(src.host), src.command_port)
            if src.multicast is None:
                self._data.bind(("", 0))
            else:
                self._data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self._data.bind(("", src.data_port))
                iface = "127.0.0.1" if self._server[0].startswith("127.") else "0.0.0.0"
                mreq = socket.inet_aton(src.multicast) + socket.inet_aton(iface)
                self._data.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        except OSError as exc:
            self.close()
            raise NatNetError(
                f"NatNet {src.host}:{src.command_port}: cannot open the stream ({exc})"
            ) from None
        self._data.setblocking(False)

    def close(self) -> None:
        """Close the sockets (idempotent)."""
        for name in ("_cmd", "_data"):
            s = getattr(self, name, None)
            if s is not None:
                s.close()
                setattr(self, name, None)

    def __enter__(self) -> NatNetSensor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _where(self) -> str:
        return f"NatNet server {self.source.host}:{self.source.command_port}"

    def _ask_version(self) -> tuple[int, int]:
        self._cmd.settimeout(self._wait)
        try:
            self._cmd.sendto(_packet(NAT_CONNECT), self._server)
            while True:
                data, _ = self._cmd.recvfrom(_MAX_PACKET)
                if len(data) >= 4 and struct.unpack("<H", data[:2])[0] == NAT_SERVERINFO:
                    break
        except (TimeoutError, OSError) as exc:
            raise NatNetError(
                f"{self._where()}: no answer to the connect request within {self._wait:g} s "
                f"({exc}); "
                "is Motive streaming, with this address and command port?"
            ) from None
        self.server_name, version = parse_server_info(data)
        if version < (3, 0):
            raise NatNetError(
                f"{self._where()}: bitstream {version[0]}.{version[1]}; expected 3.0 or later "
                "(Motive 2 or 3)"
            )
        return version

    def _keepalive(self, now: float) -> None:
        if self.source.multicast is None and now - self._t_keepalive >= _KEEPALIVE_S:
            self._t_keepalive = now
            try:
                self._data.sendto(_packet(NAT_KEEPALIVE), self._server)
            except OSError:
                pass

    def _first_frame(self) -> NatNetFrame:
        t_end = time.monotonic() + self._wait
        while time.monotonic() < t_end:
            self._keepalive(time.monotonic())
            f = self._drain()
            if f is not None:
                return f
            time.sleep(0.002)
        raise NatNetError(f"{self._where()}: no frame of data within {self._wait:g} s")

    def _drain(self) -> NatNetFrame | None:
        """Parse every waiting datagram; the newest frame newer than the last one, or None."""
        best = None
        while True:
            try:
                data = self._data.recv(_MAX_PACKET)
            except (BlockingIOError, InterruptedError):
                return best
            if len(data) < 4 or struct.unpack("<H", data[:2])[0] != NAT_FRAMEOFDATA:
                continue
            try:
                f = parse_frame(data, self.version)
            except NatNetError:
                self.n_bad += 1
                continue
            newest = best.frame if best is not None else self._last_frame
            if newest is not None and f.frame <= newest:
                self.n_late += 1
                continue
            if newest is not None:
                self.n_lost += f.frame - newest - 1
            best = f
            self._last_frame = f.frame

    # ------------------------------------------------------------------ selection
    @staticmethod
    def _selector(text: str) -> tuple[str, Any, int | None]:
        m = _SELECTOR.fullmatch(str(text).strip())
        if not m:
            raise SoftshapeError(f"--markers entry {text!r}: expected SET, SET#k or rb:ID")
        if m["rb"] is not None:
            return ("rb", int(m["rb"]), None)
        return ("set", m["set"], None if m["k"] is None else int(m["k"]) - 1)

    def _resolve(self, f: NatNetFrame) -> int:
        if self._selectors is None:
            names = [n for n in f.marker_sets if n.lower() != "all"]
            if not names:
                raise NatNetError(
                    f"{self._where()}: the stream has no marker set; give --markers (SET, SET#k "
                    "or rb:ID)"
                )
            self._selectors = [("set", names[0], None)]
        n = 0
        for kind, key, k in self._selectors:
            if kind == "rb":
                if key not in f.rigid_bodies:
                    raise NatNetError(
                        f"{self._where()}: no rigid body with id {key} (ids: "
                        f"{sorted(f.rigid_bodies)})"
                    )
                n += 1
            elif key not in f.marker_sets:
                raise NatNetError(
                    f"{self._where()}: no marker set {key!r} (sets: {sorted(f.marker_sets)})"
                )
            elif k is None:
                n += f.marker_sets[key].shape[0]
            elif k >= f.marker_sets[key].shape[0]:
                raise NatNetError(
                    f"{self._where()}: marker set {key!r} has "
                    f"{f.marker_sets[key].shape[0]} markers, not {k + 1}"
                )
            else:
                n += 1
        self._n = n
        return n

    def _select(self, f: NatNetFrame) -> np.ndarray:
        sel = self._selectors
        if len(sel) == 1 and sel[0][0] == "set" and sel[0][2] is None:  # the common case
            q = f.marker_sets.get(sel[0][1])
            if q is None or q.shape[0] != self._n:
                return np.full((self._n, 3), np.nan)
            p = q.astype(np.float64)
            zero = ~p.any(axis=1)
            if zero.any():
                p[zero] = np.nan
            return p
        rows = []
        for kind, key, k in self._selectors:  # type: ignore[union-attr]
            if kind == "rb":
                rows.append(f.rigid_bodies.get(key, np.full(3, np.nan)).reshape(1, 3))
                continue
            p = f.marker_sets.get(key)
            if p is None:
                p = np.full((1 if k is not None else self._n, 3), np.nan)
            rows.append(p[k : k + 1] if k is not None else p)
        p = np.concatenate(rows, axis=0).astype(np.float64)
        if p.shape[0] != self._n:  # a marker set changed size: not this robot any more
            return np.full((self._n, 3), np.nan)
        p[~p.any(axis=1)] = np.nan  # (0, 0, 0): occluded
        return p

    def _world(self, p: np.ndarray) -> np.ndarray:
        w = p @ self._rot_t  # motive_to_world, the rotation checked once
        if self.translation_m is None:
            base = np.flatnonzero(self._s <= 1e-9 * self.robot.length_m)
            if base.size == 0:
                self.translation_m = np.zeros(3)
            elif np.all(np.isfinite(w[base[0]])):
                self.translation_m = np.asarray(self.robot.base_position_m) - w[base[0]]
            else:
                return np.full_like(w, np.nan)
        return w + self.translation_m

    # ------------------------------------------------------------------ sensor
    @property
    def arc_lengths_m(self) -> np.ndarray:
        """Arc lengths of the markers [m] (read-only)."""
        return self._s

    @property
    def clock(self) -> Any:
        return self._clock

    def bind_clock(self, clock: Any) -> None:
        """Use ``clock`` unless one was given (called by the controller)."""
        if self._clock is None:
            self._clock = clock

    def read(self) -> ShapeMeasurement | None:
        """The newest frame received since the last call, or ``None`` (never blocks)."""
        if self._clock is None:
            self._clock = RealClock()
        now = self._clock.now()
        if self._data is None:
            return None
        self._keepalive(now)
        if self._pending is not None:
            frame, p = self._pending
            self._pending = None
        else:
            f = self._drain()
            if f is None:
                if (
                    self._t_last is not None
                    and now - self._t_last > self.source.timeout_s
                    and not self.finished
                ):
                    self.finished = True
                    self.finish_reason = (
                        f"no frame from {self._where()} for {self.source.timeout_s * 1e3:.0f} ms "
                        f"after frame {self._last_frame} (the server stopped?)"
                    )
                return None
            frame, p = f.frame, self._select(f)
        self._t_last = now
        self.finished = False
        self.n_frames += 1
        return ShapeMeasurement(
            time_s=now,
            points_m=self._world(p),
            arc_lengths_m=self._s,
            frame=frame,
            robot=self.robot,
        )
