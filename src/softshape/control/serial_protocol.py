"""The softshape serial line protocol, version 1 (pure functions, no I/O).

A small ASCII line protocol between a host (softshape's :class:`SerialDriver`) and a
microcontroller that drives proportional pressure regulators. The full specification, for
firmware writers, is ``docs/hardware.md``; in short:

Framing
    Every line, in both directions, is ``<body>*<CC>`` followed by ``\\n`` (a device may send
    ``\\r\\n``). ``<body>`` is printable ASCII (0x20-0x7E) without ``*``, at most
    :data:`MAX_LINE_BYTES` bytes with the checksum; ``<CC>`` is the CRC-8 of the body's bytes
    as two hexadecimal digits (upper case when sent, either case accepted). Tokens are
    separated by exactly one space.

Checksum
    CRC-8 with polynomial 0x07, initial value 0x00, no reflection, no final XOR (the
    "CRC-8/SMBUS" of the CRC catalogues; check value ``crc8(b"123456789") == 0xF4``).

Messages (host to device)
    ``HELLO softshape <protocol>``, ``SET <seq> <p1> ... <pn>``, ``READ <seq>``,
    ``VENT <seq>``.

Messages (device to host)
    ``OK softshape-fw <fw_version> proto=<protocol> channels=<n> max_kpa=<m>[,<m>...]
    [watchdog_ms=<ms>] [<key>=<value> ...]`` (answer to HELLO), ``ACK <seq> <m1> ... <mn>``
    (answer to SET, READ and VENT, with the measured pressures), ``FAULT <code> [<text>]``.

Numbers
    Pressures are integer pascals (gauge), at most 7 digits; commands are non-negative,
    measured values may be negative (sensor offset). ``seq`` is an integer in
    ``[0, 65535]`` that the host increments modulo 65536 with every command.

:func:`parse_line` is strict: anything that does not follow this grammar raises
:class:`~softshape.control.drivers.DriverProtocolError` naming what was wrong.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from softshape._validation import SoftshapeError, as_int
from softshape.control.drivers import DriverProtocolError

__all__ = [
    "FAULT_CODES",
    "MAX_CHANNELS",
    "MAX_LINE_BYTES",
    "MAX_PRESSURE_VALUE",
    "PROTOCOL_NAME",
    "PROTOCOL_VERSION",
    "SEQ_MODULO",
    "AckMessage",
    "FaultMessage",
    "HelloMessage",
    "LineSplitter",
    "Message",
    "OkMessage",
    "ReadMessage",
    "SetMessage",
    "VentMessage",
    "crc8",
    "encode",
    "encode_ack",
    "encode_fault",
    "encode_hello",
    "encode_ok",
    "encode_read",
    "encode_set",
    "encode_vent",
    "frame",
    "parse_line",
    "unframe",
]

PROTOCOL_NAME = "softshape"
"""Protocol name sent in ``HELLO``."""

FIRMWARE_TAG = "softshape-fw"
"""Second token of the device's ``OK`` reply."""

PROTOCOL_VERSION = 1
"""Version of the protocol implemented here."""

MAX_LINE_BYTES = 255
"""Longest line (body, ``*`` and checksum, without the line terminator) [bytes]."""

MAX_CHANNELS = 24
"""Most pressure channels in one message."""

MAX_PRESSURE_VALUE = 9_999_999
"""Largest magnitude of a pressure value [Pa] (7 digits)."""

SEQ_MODULO = 65536
"""Sequence numbers live in ``[0, SEQ_MODULO)``."""

FAULT_CODES = {
    "OVERPRESSURE": "a measured pressure exceeds its channel's maximum",
    "SENSOR": "a pressure sensor failed or reads out of range",
    "SUPPLY": "the supply pressure is too low to reach the command",
    "WATCHDOG": "no valid command within the watchdog period; the device vented",
    "RANGE": "a commanded pressure is outside [0, max]",
    "CHANNELS": "a command has the wrong number of pressures",
    "CHECKSUM": "the device received a line with a bad checksum",
    "SYNTAX": "the device received a line it cannot parse",
    "VERSION": "the device does not speak the requested protocol version",
    "STATE": "a command not allowed in the device's state (for example SET before HELLO)",
    "INTERNAL": "any other firmware error",
}
"""Fault codes defined by version 1 (a device may send others: ``[A-Z][A-Z0-9_]{0,31}``)."""


# --------------------------------------------------------------------------------------------
# checksum and framing


def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


_CRC8_TABLE = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS of ``data`` (polynomial 0x07, init 0x00, no reflection, no final XOR).

    Parameters
    ----------
    data : bytes
        Bytes to check.

    Returns
    -------
    int
        The checksum in ``[0, 255]``; ``crc8(b"123456789") == 0xF4``.
    """
    c = 0
    table = _CRC8_TABLE
    for b in bytes(data):
        c = table[c ^ b]
    return c


def frame(body: str | bytes) -> bytes:
    """Frame a message body: ``<body>*<CC>\\n`` with the CRC-8 as two upper-case hex digits.

    Raises
    ------
    SoftshapeError
        The body contains ``*``, a non-printable byte, or the line would be too long.
    """
    b = body.encode("ascii") if isinstance(body, str) else bytes(body)
    for i, ch in enumerate(b):
        if ch < 0x20 or ch > 0x7E or ch == 0x2A:
            raise SoftshapeError(
                f"message body {b!r}: byte 0x{ch:02X} at position {i} is not allowed "
                "(printable ASCII without '*')"
            )
    if len(b) + 3 > MAX_LINE_BYTES:
        raise SoftshapeError(
            f"message body of {len(b)} bytes: the framed line would exceed {MAX_LINE_BYTES} bytes"
        )
    return b + b"*%02X\n" % crc8(b)


_HEX = frozenset(b"0123456789ABCDEFabcdef")


def unframe(line: bytes) -> str:
    """Check the framing and checksum of one received line and return its body.

    Parameters
    ----------
    line : bytes
        One line, with or without its terminator (``\\n`` or ``\\r\\n``).

    Returns
    -------
    str
        The body (the text before ``*``).

    Raises
    ------
    DriverProtocolError
        Naming what is wrong: empty, too long, non-printable byte, no or several ``*``,
        malformed checksum, checksum mismatch.
    """
    if not isinstance(line, bytes | bytearray | memoryview):
        raise DriverProtocolError(f"expected bytes, got {type(line).__name__}")
    raw = bytes(line)
    b = raw
    if b.endswith(b"\n"):
        b = b[:-1]
        if b.endswith(b"\r"):
            b = b[:-1]
    if not b:
        raise DriverProtocolError("empty line", line=raw)
    if len(b) > MAX_LINE_BYTES:
        raise DriverProtocolError(
            f"line of {len(b)} bytes is longer than the limit of {MAX_LINE_BYTES}", line=raw
        )
    for i, ch in enumerate(b):
        if ch < 0x20 or ch > 0x7E:
            raise DriverProtocolError(f"non-printable byte 0x{ch:02X} at position {i}", line=raw)
    star = b.find(b"*")
    if star < 0:
        raise DriverProtocolError("no '*<checksum>' at the end of the line", line=raw)
    if b.count(b"*") > 1:
        raise DriverProtocolError("more than one '*' in the line", line=raw)
    cc = b[star + 1 :]
    if len(cc) != 2 or not all(ch in _HEX for ch in cc):
        raise DriverProtocolError(
            f"checksum {cc.decode('ascii')!r} is not two hexadecimal digits", line=raw
        )
    body = b[:star]
    got = int(cc, 16)
    want = crc8(body)
    if got != want:
        raise DriverProtocolError(
            f"bad checksum: received {got:02X}, computed {want:02X} over {body.decode('ascii')!r}",
            line=raw,
        )
    return body.decode("ascii")


class LineSplitter:
    """Incremental splitter of a byte stream into lines (terminator ``\\n`` kept).

    A run of more than :data:`MAX_LINE_BYTES` + 2 bytes without a terminator is emitted as a
    line on its own (so that :func:`parse_line` rejects it as too long) instead of growing
    without bound.
    """

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        """Add received bytes; return the complete lines now available, oldest first."""
        self._buf += data
        out: list[bytes] = []
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                if len(self._buf) > MAX_LINE_BYTES + 2:
                    out.append(bytes(self._buf))
                    self._buf.clear()
                return out
            out.append(bytes(self._buf[: i + 1]))
            del self._buf[: i + 1]

    @property
    def pending(self) -> int:
        """Bytes received after the last terminator."""
        return len(self._buf)

    def clear(self) -> None:
        """Drop any partial line."""
        self._buf.clear()


# --------------------------------------------------------------------------------------------
# messages


@dataclass(frozen=True)
class HelloMessage:
    """``HELLO softshape <protocol_version>``: the host opens a session."""

    protocol_version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class OkMessage:
    """The device's answer to ``HELLO``.

    Attributes
    ----------
    firmware_version : str
        Free-form firmware version token.
    protocol_version : int
        Protocol version the device will speak.
    n_channels : int
        Number of pressure channels.
    max_pressure_pa : tuple of float, length n_channels
        Upper bound of every channel [Pa] (sent as ``max_kpa`` in kPa).
    watchdog_s : float or None
        The device vents when no valid command arrives for this long [s]; ``None`` if the
        device has no watchdog (``watchdog_ms`` absent or 0).
    extra : tuple of (str, str)
        Any other ``key=value`` fields, in order (hosts ignore unknown keys).
    """

    firmware_version: str
    protocol_version: int
    n_channels: int
    max_pressure_pa: tuple[float, ...]
    watchdog_s: float | None = None
    extra: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class SetMessage:
    """``SET <seq> <p1> ... <pn>``: one pressure command [integer Pa]."""

    seq: int
    pressures_pa: tuple[int, ...]


@dataclass(frozen=True)
class ReadMessage:
    """``READ <seq>``: ask for the measured pressures without commanding anything."""

    seq: int


@dataclass(frozen=True)
class VentMessage:
    """``VENT <seq>``: vent every channel to atmosphere."""

    seq: int


@dataclass(frozen=True)
class AckMessage:
    """``ACK <seq> <m1> ... <mn>``: acknowledgement with the measured pressures [Pa]."""

    seq: int
    measured_pa: tuple[int, ...]


@dataclass(frozen=True)
class FaultMessage:
    """``FAULT <code> [<text>]``: the device has vented and reports why."""

    code: str
    text: str = ""


Message = (
    HelloMessage | OkMessage | SetMessage | ReadMessage | VentMessage | AckMessage | FaultMessage
)
"""Any message of the protocol."""


# --------------------------------------------------------------------------------------------
# encoding


def _check_seq(seq: object) -> int:
    return as_int(seq, "seq", minimum=0, maximum=SEQ_MODULO - 1)


def _pressure_ints(values: object, name: str, *, signed: bool) -> tuple[int, ...]:
    try:
        a = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise SoftshapeError(f"{name} [Pa] = {values!r}: expected numbers") from None
    if a.ndim != 1 or not 1 <= a.size <= MAX_CHANNELS:
        raise SoftshapeError(
            f"{name} [Pa] has shape {a.shape}: expected (n,) with 1 <= n <= {MAX_CHANNELS}"
        )
    if not np.all(np.isfinite(a)):
        raise SoftshapeError(f"{name} [Pa] = {a}: contains non-finite values (NaN or inf)")
    r = np.rint(a)
    low = -MAX_PRESSURE_VALUE if signed else 0
    bad = np.flatnonzero((r < low) | (r > MAX_PRESSURE_VALUE))
    if bad.size:
        i = int(bad[0])
        raise SoftshapeError(
            f"{name}[{i}] = {a[i]:.6g} Pa: expected an integer number of pascals in "
            f"[{low}, {MAX_PRESSURE_VALUE}]"
        )
    return tuple(int(v) for v in r)


def _ints(values: Iterable[int]) -> str:
    return " ".join(str(int(v)) for v in values)


def encode_hello(protocol_version: int = PROTOCOL_VERSION) -> bytes:
    """``HELLO softshape <protocol_version>`` as a framed line."""
    protocol_version = as_int(protocol_version, "protocol_version", minimum=1)
    return frame(f"HELLO {PROTOCOL_NAME} {protocol_version}")


def encode_set(seq: int, pressures_pa: object) -> bytes:
    """``SET <seq> <p1> ... <pn>`` as a framed line.

    Parameters
    ----------
    seq : int
        Sequence number in ``[0, 65535]``.
    pressures_pa : array_like, shape (n,)
        Commanded gauge pressures [Pa], rounded to the nearest integer pascal; each must be in
        ``[0, MAX_PRESSURE_VALUE]`` after rounding.

    Raises
    ------
    SoftshapeError
        Bad sequence number, shape, non-finite or out-of-range pressure (naming it).
    """
    s = _check_seq(seq)
    p = _pressure_ints(pressures_pa, "pressures_pa", signed=False)
    return frame(f"SET {s} {_ints(p)}")


def encode_read(seq: int) -> bytes:
    """``READ <seq>`` as a framed line."""
    return frame(f"READ {_check_seq(seq)}")


def encode_vent(seq: int) -> bytes:
    """``VENT <seq>`` as a framed line."""
    return frame(f"VENT {_check_seq(seq)}")


def encode_ack(seq: int, measured_pa: object) -> bytes:
    """``ACK <seq> <m1> ... <mn>`` as a framed line (measured values rounded, may be < 0)."""
    s = _check_seq(seq)
    m = _pressure_ints(measured_pa, "measured_pa", signed=True)
    return frame(f"ACK {s} {_ints(m)}")


_CODE_RE = re.compile(r"[A-Z][A-Z0-9_]{0,31}")


def encode_fault(code: str, text: str = "") -> bytes:
    """``FAULT <code> [<text>]`` as a framed line."""
    if not isinstance(code, str) or not _CODE_RE.fullmatch(code):
        raise SoftshapeError(f"code = {code!r}: expected [A-Z][A-Z0-9_]{{0,31}}")
    text = " ".join(str(text).split())
    return frame(f"FAULT {code} {text}" if text else f"FAULT {code}")


def _format_kpa(p_pa: float) -> str:
    # whole pascals, rounded down so that the advertised bound never exceeds the real one
    whole = math.floor(p_pa)
    t = f"{whole // 1000}.{whole % 1000:03d}".rstrip("0").rstrip(".")
    return t or "0"


_FW_RE = re.compile(r"[0-9A-Za-z._+-]{1,32}")
_KEY_RE = re.compile(r"[a-z][a-z0-9_]{0,31}")
_VALUE_RE = re.compile(r"[!-~]{1,64}")  # printable, no space


def encode_ok(
    firmware_version: str,
    *,
    n_channels: int,
    max_pressure_pa: object,
    watchdog_s: float | None = None,
    protocol_version: int = PROTOCOL_VERSION,
    extra: Sequence[tuple[str, str]] = (),
) -> bytes:
    """The device's ``OK`` reply to ``HELLO`` as a framed line.

    Parameters
    ----------
    firmware_version : str
        Version token, ``[0-9A-Za-z._+-]{1,32}``.
    n_channels : int
        Number of channels, ``1 <= n <= MAX_CHANNELS``.
    max_pressure_pa : float or array_like, shape (n_channels,)
        Upper bound per channel [Pa]; sent in kPa with up to three decimals, rounded down to
        whole pascals (one value when all channels agree). At least 1 Pa.
    watchdog_s : float, optional
        Device watchdog period [s] (sent as whole milliseconds).
    protocol_version : int, optional
        Protocol version spoken.
    extra : sequence of (key, value), optional
        Additional fields (``key`` lower case ``[a-z][a-z0-9_]*``, ``value`` without spaces).
    """
    if not isinstance(firmware_version, str) or not _FW_RE.fullmatch(firmware_version):
        raise SoftshapeError(
            f"firmware_version = {firmware_version!r}: expected [0-9A-Za-z._+-]{{1,32}}"
        )
    n = as_int(n_channels, "n_channels", minimum=1, maximum=MAX_CHANNELS)
    m = np.asarray(max_pressure_pa, dtype=np.float64)
    m = np.full(n, float(m)) if m.ndim == 0 else m
    if m.shape != (n,) or not np.all(np.isfinite(m)) or np.any(m < 1.0):
        raise SoftshapeError(
            f"max_pressure_pa [Pa] = {max_pressure_pa!r}: expected finite value(s) >= 1 Pa, "
            f"scalar or ({n},)"
        )
    kpa = [_format_kpa(v) for v in m]
    kpa_field = kpa[0] if len(set(kpa)) == 1 else ",".join(kpa)
    fields = [f"proto={int(protocol_version)}", f"channels={n}", f"max_kpa={kpa_field}"]
    if watchdog_s is not None:
        w = float(watchdog_s)
        if not np.isfinite(w) or w < 0:
            raise SoftshapeError(f"watchdog_s = {watchdog_s!r} s: expected a non-negative number")
        fields.append(f"watchdog_ms={round(w * 1000.0)}")
    for key, value in extra:
        if not _KEY_RE.fullmatch(key) or not _VALUE_RE.fullmatch(value) or "*" in value:
            raise SoftshapeError(f"extra field {key!r}={value!r}: malformed key or value")
        fields.append(f"{key}={value}")
    return frame(f"OK {FIRMWARE_TAG} {firmware_version} " + " ".join(fields))


def encode(message: Message) -> bytes:
    """Encode any :data:`Message` as a framed line."""
    if isinstance(message, HelloMessage):
        return encode_hello(message.protocol_version)
    if isinstance(message, SetMessage):
        return encode_set(message.seq, message.pressures_pa)
    if isinstance(message, ReadMessage):
        return encode_read(message.seq)
    if isinstance(message, VentMessage):
        return encode_vent(message.seq)
    if isinstance(message, AckMessage):
        return encode_ack(message.seq, message.measured_pa)
    if isinstance(message, FaultMessage):
        return encode_fault(message.code, message.text)
    if isinstance(message, OkMessage):
        return encode_ok(
            message.firmware_version,
            n_channels=message.n_channels,
            max_pressure_pa=np.asarray(message.max_pressure_pa),
            watchdog_s=message.watchdog_s,
            protocol_version=message.protocol_version,
            extra=message.extra,
        )
    raise SoftshapeError(f"message = {message!r}: not a protocol message")


# --------------------------------------------------------------------------------------------
# parsing

_UINT_RE = re.compile(r"[0-9]{1,7}")
_INT_RE = re.compile(r"-?[0-9]{1,7}")
_SEQ_RE = re.compile(r"[0-9]{1,5}")
_KPA_RE = re.compile(r"[0-9]{1,5}(\.[0-9]{1,3})?")


def _err(reason: str, line: bytes) -> DriverProtocolError:
    return DriverProtocolError(reason, line=line)


def _parse_seq(tok: str, line: bytes) -> int:
    if not _SEQ_RE.fullmatch(tok) or int(tok) >= SEQ_MODULO:
        raise _err(f"sequence number {tok!r} is not an integer in [0, {SEQ_MODULO - 1}]", line)
    return int(tok)


def _parse_values(tokens: list[str], line: bytes, *, signed: bool, what: str) -> tuple[int, ...]:
    if not tokens:
        raise _err(f"no {what} values", line)
    if len(tokens) > MAX_CHANNELS:
        raise _err(f"{len(tokens)} {what} values: at most {MAX_CHANNELS} channels", line)
    pattern = _INT_RE if signed else _UINT_RE
    for i, tok in enumerate(tokens):
        if not pattern.fullmatch(tok):
            kind = "an integer" if signed else "a non-negative integer"
            raise _err(
                f"{what} value {i + 1} is {tok!r}: expected {kind} number of pascals "
                "(at most 7 digits)",
                line,
            )
    return tuple(int(t) for t in tokens)


def _expect_count(tokens: list[str], n: int, name: str, line: bytes) -> None:
    if len(tokens) != n:
        raise _err(f"{name} takes {n - 1} field(s), got {len(tokens) - 1}", line)


def _parse_ok(tokens: list[str], line: bytes) -> OkMessage:
    if len(tokens) < 3 or tokens[1] != FIRMWARE_TAG:
        raise _err(f"OK must start with 'OK {FIRMWARE_TAG} <firmware_version>'", line)
    fw = tokens[2]
    if not _FW_RE.fullmatch(fw):
        raise _err(f"firmware version {fw!r} is not [0-9A-Za-z._+-]{{1,32}}", line)
    fields: dict[str, str] = {}
    order: list[str] = []
    for tok in tokens[3:]:
        key, eq, value = tok.partition("=")
        if not eq or not _KEY_RE.fullmatch(key) or not value:
            raise _err(f"OK field {tok!r} is not 'key=value'", line)
        if key in fields:
            raise _err(f"OK field {key!r} appears twice", line)
        fields[key] = value
        order.append(key)
    for req in ("proto", "channels", "max_kpa"):
        if req not in fields:
            raise _err(f"OK lacks the required field '{req}='", line)
    if not re.fullmatch(r"[1-9][0-9]{0,3}", fields["proto"]):
        raise _err(f"proto={fields['proto']!r} is not a positive integer", line)
    if not re.fullmatch(r"[1-9][0-9]?", fields["channels"]) or not (
        1 <= int(fields["channels"]) <= MAX_CHANNELS
    ):
        raise _err(
            f"channels={fields['channels']!r} is not an integer in [1, {MAX_CHANNELS}]", line
        )
    n = int(fields["channels"])
    parts = fields["max_kpa"].split(",")
    for p in parts:
        if not _KPA_RE.fullmatch(p) or float(p) <= 0:
            raise _err(f"max_kpa entry {p!r} is not a positive decimal number of kPa", line)
    if len(parts) == 1:
        parts = parts * n
    if len(parts) != n:
        raise _err(f"max_kpa has {len(parts)} entries for channels={n}: expected 1 or {n}", line)
    max_pa = tuple(float(p) * 1000.0 for p in parts)
    watchdog_s = None
    if "watchdog_ms" in fields:
        w = fields["watchdog_ms"]
        if not re.fullmatch(r"[0-9]{1,6}", w):
            raise _err(f"watchdog_ms={w!r} is not a non-negative integer", line)
        watchdog_s = int(w) / 1000.0 if int(w) > 0 else None
    extra = tuple(
        (k, fields[k]) for k in order if k not in ("proto", "channels", "max_kpa", "watchdog_ms")
    )
    return OkMessage(
        firmware_version=fw,
        protocol_version=int(fields["proto"]),
        n_channels=n,
        max_pressure_pa=max_pa,
        watchdog_s=watchdog_s,
        extra=extra,
    )


def parse_line(line: bytes) -> Message:
    """Parse one received line into a typed message.

    Parameters
    ----------
    line : bytes
        One line, with or without its terminator.

    Returns
    -------
    Message
        A :class:`HelloMessage`, :class:`OkMessage`, :class:`SetMessage`,
        :class:`ReadMessage`, :class:`VentMessage`, :class:`AckMessage` or
        :class:`FaultMessage`.

    Raises
    ------
    DriverProtocolError
        The line is not a valid message; the message says what was wrong (framing, checksum,
        unknown message, wrong field count, malformed number...).
    """
    body = unframe(line)
    raw = bytes(line)
    if body != body.strip(" ") or "  " in body:
        raise _err("tokens must be separated by exactly one space", raw)
    head, _, rest = body.partition(" ")
    if head == "FAULT":
        code, _, text = rest.partition(" ")
        if not _CODE_RE.fullmatch(code):
            raise _err(f"fault code {code!r} is not [A-Z][A-Z0-9_]{{0,31}}", raw)
        return FaultMessage(code=code, text=text)
    tokens = body.split(" ")
    if head == "ACK":
        if len(tokens) < 3:
            raise _err("ACK needs a sequence number and at least one pressure", raw)
        return AckMessage(
            seq=_parse_seq(tokens[1], raw),
            measured_pa=_parse_values(tokens[2:], raw, signed=True, what="measured pressure"),
        )
    if head == "SET":
        if len(tokens) < 3:
            raise _err("SET needs a sequence number and at least one pressure", raw)
        return SetMessage(
            seq=_parse_seq(tokens[1], raw),
            pressures_pa=_parse_values(tokens[2:], raw, signed=False, what="pressure"),
        )
    if head == "READ":
        _expect_count(tokens, 2, "READ", raw)
        return ReadMessage(seq=_parse_seq(tokens[1], raw))
    if head == "VENT":
        _expect_count(tokens, 2, "VENT", raw)
        return VentMessage(seq=_parse_seq(tokens[1], raw))
    if head == "HELLO":
        _expect_count(tokens, 3, "HELLO", raw)
        if tokens[1] != PROTOCOL_NAME:
            raise _err(f"HELLO names protocol {tokens[1]!r}, expected {PROTOCOL_NAME!r}", raw)
        if not re.fullmatch(r"[1-9][0-9]{0,3}", tokens[2]):
            raise _err(f"HELLO protocol version {tokens[2]!r} is not a positive integer", raw)
        return HelloMessage(protocol_version=int(tokens[2]))
    if head == "OK":
        return _parse_ok(tokens, raw)
    raise _err(
        f"unknown message type {head!r} (expected HELLO, OK, SET, READ, VENT, ACK or FAULT)",
        raw,
    )
