"""Tests of the softshape serial line protocol (pure functions)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softshape._validation import SoftshapeError
from softshape.control import serial_protocol as sp
from softshape.control.drivers import DriverProtocolError


def crc8_bitwise(data: bytes) -> int:
    """Reference CRC-8 (poly 0x07, init 0, MSB first), bit by bit, independent of the table."""
    crc = 0
    for byte in data:
        for bit in range(7, -1, -1):
            top = (crc >> 7) & 1
            crc = (crc << 1) & 0xFF
            if top ^ ((byte >> bit) & 1):
                crc ^= 0x07
    return crc


# ---------------------------------------------------------------------------------- checksum


def test_crc8_catalogue_check_value():
    # CRC-8/SMBUS in the CRC catalogues: check = 0xF4 for the ASCII string "123456789"
    assert sp.crc8(b"123456789") == 0xF4
    assert sp.crc8(b"") == 0


@given(st.binary(max_size=300))
def test_crc8_table_matches_bitwise_reference(data):
    assert sp.crc8(data) == crc8_bitwise(data)


@given(st.binary(min_size=1, max_size=64), st.data())
def test_crc8_is_linear_over_xor(a, data):
    # init 0 and no final XOR: the CRC is linear over GF(2) for equal-length messages
    b = data.draw(st.binary(min_size=len(a), max_size=len(a)))
    x = bytes(p ^ q for p, q in zip(a, b, strict=True))
    assert sp.crc8(x) == sp.crc8(a) ^ sp.crc8(b)


@given(st.binary(min_size=1, max_size=200), st.data())
def test_crc8_detects_every_burst_up_to_8_bits(msg, data):
    nbits = 8 * len(msg)
    length = data.draw(st.integers(1, min(8, nbits)))
    start = data.draw(st.integers(0, nbits - length))
    pattern = data.draw(st.integers(1, (1 << length) - 1)) | 1 | (1 << (length - 1))
    as_int = int.from_bytes(msg, "big") ^ (pattern << (nbits - start - length))
    corrupted = as_int.to_bytes(len(msg), "big")
    assert corrupted != msg
    assert sp.crc8(corrupted) != sp.crc8(msg)


# ---------------------------------------------------------------------------------- framing


def test_encode_set_wire_format():
    line = sp.encode_set(7, [1000, 0, 149999.6])
    body = b"SET 7 1000 0 150000"
    assert line == body + b"*%02X\n" % crc8_bitwise(body)


def test_encode_hello_and_commands_wire_format():
    for line, body in [
        (sp.encode_hello(), b"HELLO softshape 1"),
        (sp.encode_read(65535), b"READ 65535"),
        (sp.encode_vent(0), b"VENT 0"),
        (sp.encode_ack(3, [-12, 5]), b"ACK 3 -12 5"),
        (
            sp.encode_fault("OVERPRESSURE", "ch 1  at 200 kPa"),
            b"FAULT OVERPRESSURE ch 1 at 200 kPa",
        ),
        (sp.encode_fault("SENSOR"), b"FAULT SENSOR"),
    ]:
        assert line == body + b"*%02X\n" % crc8_bitwise(body)


def test_parse_accepts_crlf_and_lower_case_hex():
    body = b"ACK 12 100 -3"
    cc = b"%02x" % crc8_bitwise(body)
    for line in (body + b"*" + cc + b"\r\n", body + b"*" + cc.upper() + b"\n", body + b"*" + cc):
        assert sp.parse_line(line) == sp.AckMessage(seq=12, measured_pa=(100, -3))


MESSAGES = [
    sp.HelloMessage(1),
    sp.SetMessage(0, (0,)),
    sp.SetMessage(65535, (1, 2, 3, 9_999_999)),
    sp.ReadMessage(17),
    sp.VentMessage(18),
    sp.AckMessage(19, (-9_999_999, 0, 150_000)),
    sp.FaultMessage("OVERPRESSURE", "channel 2 at 171000 Pa"),
    sp.FaultMessage("WATCHDOG", ""),
    sp.OkMessage("1.2.3-rc1", 1, 3, (150e3, 150e3, 150e3)),
    sp.OkMessage("v2", 1, 2, (55e3, 82.5e3), watchdog_s=0.1, extra=(("board", "teensy41"),)),
]


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_encode_parse_round_trip(msg):
    assert sp.parse_line(sp.encode(msg)) == msg


@settings(max_examples=200)
@given(
    st.integers(0, 65535),
    st.lists(st.integers(0, sp.MAX_PRESSURE_VALUE), min_size=1, max_size=sp.MAX_CHANNELS),
)
def test_set_and_ack_round_trip_property(seq, values):
    assert sp.parse_line(sp.encode_set(seq, values)) == sp.SetMessage(seq, tuple(values))
    neg = [-v for v in values]
    assert sp.parse_line(sp.encode_ack(seq, neg)) == sp.AckMessage(seq, tuple(neg))
    assert len(sp.encode_ack(seq, neg)) - 1 <= sp.MAX_LINE_BYTES


def test_ok_single_max_expanded_and_watchdog_zero_means_none():
    body = "OK softshape-fw 0.9 proto=1 channels=4 max_kpa=82.5 watchdog_ms=0 future_key=abc"
    msg = sp.parse_line(sp.frame(body))
    assert isinstance(msg, sp.OkMessage)
    assert msg.max_pressure_pa == (82500.0,) * 4
    assert msg.watchdog_s is None
    assert msg.extra == (("future_key", "abc"),)


def test_every_single_bit_error_is_rejected_or_harmless():
    line = sp.encode_set(4242, [123456, 0, 7])
    original = sp.parse_line(line)
    n_rejected = 0
    for pos in range(len(line) - 1):  # every byte but the terminator
        for bit in range(8):
            bad = bytearray(line)
            bad[pos] ^= 1 << bit
            try:
                msg = sp.parse_line(bytes(bad))
            except DriverProtocolError:
                n_rejected += 1
                continue
            # only a letter case change of a hex digit of the checksum is accepted
            assert msg == original
            assert pos >= len(line) - 3 and bit == 5 and chr(line[pos]).isalpha()
    assert n_rejected >= 8 * (len(line) - 1) - 2


# ---------------------------------------------------------------------------------- strictness


def _cc(body: bytes) -> bytes:
    return body + b"*%02X" % crc8_bitwise(body)


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        (b"", "empty line"),
        (b"\n", "empty line"),
        (b"ACK 1 100\n", "no '*<checksum>'"),
        (b"ACK 1 100*1*22\n", "more than one '*'"),
        (b"ACK 1 100*G1\n", "not two hexadecimal digits"),
        (b"ACK 1 100*1\n", "not two hexadecimal digits"),
        (b"ACK 1 100*%02X\n" % (crc8_bitwise(b"ACK 1 100") ^ 0x01), "bad checksum"),
        (b"ACK 1 1\x0000*00\n", "non-printable byte 0x00"),
        (b"ACK 1 \xff*00\n", "non-printable byte 0xFF"),
        (_cc(b"ACK 1 " + b"1" * 300), "longer than the limit"),
        (_cc(b"PING 1"), "unknown message type 'PING'"),
        (_cc(b"ack 1 100"), "unknown message type 'ack'"),
        (_cc(b"ACK  1 100"), "exactly one space"),
        (_cc(b" ACK 1 100"), "exactly one space"),
        (_cc(b"ACK 1 100 "), "exactly one space"),
        (_cc(b"ACK 1"), "at least one pressure"),
        (_cc(b"ACK 65536 1"), "sequence number '65536'"),
        (_cc(b"ACK -1 1"), "sequence number '-1'"),
        (_cc(b"ACK 1 1.5"), "measured pressure value 1 is '1.5'"),
        (_cc(b"ACK 1 12345678"), "at most 7 digits"),
        (_cc(b"ACK 1 0 0x10"), "measured pressure value 2 is '0x10'"),
        (_cc(b"SET 1 -5"), "expected a non-negative integer"),
        (_cc(b"SET 1 " + b"1 " * 24 + b"1"), "at most 24 channels"),
        (_cc(b"READ"), "READ takes 1 field(s), got 0"),
        (_cc(b"VENT 1 2"), "VENT takes 1 field(s), got 2"),
        (_cc(b"HELLO other 1"), "expected 'softshape'"),
        (_cc(b"HELLO softshape x"), "not a positive integer"),
        (_cc(b"FAULT overpressure x"), "fault code 'overpressure'"),
        (_cc(b"FAULT"), "fault code ''"),
        (_cc(b"OK other-fw 1 proto=1 channels=1 max_kpa=1"), "must start with"),
        (_cc(b"OK softshape-fw 1 channels=1 max_kpa=1"), "required field 'proto='"),
        (_cc(b"OK softshape-fw 1 proto=1 max_kpa=1"), "required field 'channels='"),
        (_cc(b"OK softshape-fw 1 proto=1 channels=2"), "required field 'max_kpa='"),
        (_cc(b"OK softshape-fw 1 proto=1 channels=3 max_kpa=1,2"), "2 entries for channels=3"),
        (_cc(b"OK softshape-fw 1 proto=1 channels=0 max_kpa=1"), "channels='0'"),
        (_cc(b"OK softshape-fw 1 proto=1 channels=2 max_kpa=0"), "max_kpa entry '0'"),
        (_cc(b"OK softshape-fw 1 proto=1 proto=1 channels=2 max_kpa=1"), "appears twice"),
        (_cc(b"OK softshape-fw 1 proto=1 channels=2 max_kpa=1 junk"), "not 'key=value'"),
        (_cc(b"OK softshape-fw 1 proto=1 channels=2 max_kpa=1 watchdog_ms=-1"), "watchdog_ms"),
    ],
)
def test_parser_rejects_garbage_naming_the_problem(line, reason):
    with pytest.raises(DriverProtocolError) as info:
        sp.parse_line(line)
    assert reason in str(info.value)
    assert info.value.line == line


def test_parse_rejects_non_bytes():
    with pytest.raises(DriverProtocolError, match="expected bytes"):
        sp.parse_line("ACK 1 1*00")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: sp.encode_set(65536, [1]), "seq = 65536"),
        (lambda: sp.encode_set(-1, [1]), "seq = -1"),
        (lambda: sp.encode_set(1.0, [1]), r"seq = 1.0: expected an integer in \[0, 65535\]"),
        (lambda: sp.encode_hello(0), r"protocol_version = 0: expected an integer >= 1"),
        (lambda: sp.encode_hello(True), r"protocol_version = True: expected an integer"),
        (lambda: sp.encode_set(1, [np.nan]), "non-finite"),
        (lambda: sp.encode_set(1, [-1.0]), r"pressures_pa\[0\] = -1 Pa"),
        (lambda: sp.encode_set(1, [0, 1e7]), r"pressures_pa\[1\] = 1e\+07 Pa"),
        (lambda: sp.encode_set(1, []), "expected \\(n,\\)"),
        (lambda: sp.encode_set(1, np.zeros(25)), "expected \\(n,\\)"),
        (lambda: sp.encode_set(1, [[1, 2]]), "expected \\(n,\\)"),
        (lambda: sp.encode_fault("bad code"), "code = 'bad code'"),
        (lambda: sp.frame("A*B"), "byte 0x2A"),
        (lambda: sp.frame("A\nB"), "byte 0x0A"),
        (lambda: sp.encode_ok("1", n_channels=0, max_pressure_pa=1.0), "n_channels = 0"),
        (
            lambda: sp.encode_ok("1", n_channels=2.0, max_pressure_pa=1.0),
            rf"n_channels = 2.0: expected an integer in \[1, {sp.MAX_CHANNELS}\]",
        ),
        (lambda: sp.encode_ok("1 2", n_channels=1, max_pressure_pa=1.0), "firmware_version"),
        (lambda: sp.encode_ok("1", n_channels=2, max_pressure_pa=[1.0]), "max_pressure_pa"),
    ],
)
def test_encoders_reject_bad_input(call, match):
    with pytest.raises(SoftshapeError, match=match):
        call()


def test_encode_set_rounds_to_whole_pascals():
    assert sp.parse_line(sp.encode_set(1, [0.4, 1000.6, 2.5])) == sp.SetMessage(1, (0, 1001, 2))


# ---------------------------------------------------------------------------------- splitter


@given(
    st.lists(st.sampled_from(MESSAGES), min_size=1, max_size=8),
    st.lists(st.integers(1, 40), min_size=1, max_size=30),
)
def test_line_splitter_is_independent_of_chunking(msgs, cuts):
    stream = b"".join(sp.encode(m) for m in msgs)
    splitter = sp.LineSplitter()
    lines: list[bytes] = []
    pos = 0
    for c in cuts:
        lines += splitter.feed(stream[pos : pos + c])
        pos += c
    lines += splitter.feed(stream[pos:])
    assert [sp.parse_line(x) for x in lines] == msgs
    assert splitter.pending == 0


def test_line_splitter_bounds_a_line_without_terminator():
    splitter = sp.LineSplitter()
    out = splitter.feed(b"x" * 1000)
    assert len(out) == 1 and len(out[0]) == 1000
    with pytest.raises(DriverProtocolError, match="longer than the limit"):
        sp.parse_line(out[0])
    assert splitter.feed(sp.encode_read(1)) == [sp.encode_read(1)]


def test_ok_bounds_are_rounded_down_to_whole_pascals():
    line = sp.encode_ok("1", n_channels=3, max_pressure_pa=[1000.6, 82500.0, 150e3])
    assert b"max_kpa=1,82.5,150 " in line or line.split(b"*")[0].endswith(b"max_kpa=1,82.5,150")
    msg = sp.parse_line(line)
    assert msg.max_pressure_pa == (1000.0, 82500.0, 150000.0)
    assert all(a <= b for a, b in zip(msg.max_pressure_pa, [1000.6, 82500.0, 150e3], strict=True))
