"""Tests for the rig wire protocol (codec) and the byte transports."""

from __future__ import annotations

import os
import struct
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from finrocket_sim.rig.link import (
    Codec,
    FdTransport,
    FinrocketCodecV1,
    LinkDown,
    SerialTransport,
    UdpTransport,
    close_pty_pair,
    load_codec,
    open_pty_pair,
)
from finrocket_sim.rig.protocol import (
    CRC_SIZE,
    FIN_ANGLE_LIMIT_DEG,
    HEADER_SIZE,
    MAX_IDENT_LEN,
    PROTOCOL_VERSION,
    START_BYTE,
    WATCHDOG_S,
    Ack,
    AckStatus,
    Command,
    CommandFlags,
    DecoderStats,
    Frame,
    Heartbeat,
    Hello,
    MsgType,
    Telemetry,
    TelemetryStatus,
    crc16_ccitt_false,
    seq_delta,
    seq_is_newer,
)

codec = FinrocketCodecV1()

TEL = Telemetry(
    t_s=12.345678901234,
    attitude_deg=(1.5, -2.25, 179.0),
    rates_deg_s=(10.0, -20.5, 0.125),
    fins_meas_deg=(3.0, -3.0, 0.5, -0.5),
    status=TelemetryStatus.WATCHDOG | TelemetryStatus.EMULATED,
    cmd_seq=65535,
)


def _crc_reference(data: bytes) -> int:
    """Bit-by-bit CRC-16/CCITT-FALSE, straight from its definition."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def _reframe(frame: bytes, *, version=None, msg_type=None, length=None, payload=None) -> bytes:
    """Rebuild a frame with some fields changed and a *valid* CRC."""
    v = frame[1] if version is None else version
    t = frame[2] if msg_type is None else msg_type
    p = frame[HEADER_SIZE:-CRC_SIZE] if payload is None else payload
    n = len(p) if length is None else length
    body = bytes([v, t, n]) + frame[4:6] + p
    return bytes([START_BYTE]) + body + struct.pack("<H", crc16_ccitt_false(body))


# -- CRC and constants -------------------------------------------------------------


def test_crc_known_answer() -> None:
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert _crc_reference(b"123456789") == 0x29B1
    assert crc16_ccitt_false(b"") == 0xFFFF


@given(st.binary(max_size=300))
def test_crc_matches_bitwise_reference(data: bytes) -> None:
    assert crc16_ccitt_false(data) == _crc_reference(data)


def test_constants() -> None:
    assert WATCHDOG_S == 0.25
    assert START_BYTE == 0xA5 and PROTOCOL_VERSION == 1


# -- frame layout (golden bytes; a change here breaks deployed firmware) -----------


def test_command_frame_layout_golden() -> None:
    frame = codec.encode_command(0x1234, [1.0, -2.0, 0.5, 0.0], CommandFlags.NEUTRAL)
    payload = struct.pack("<4fH", 1.0, -2.0, 0.5, 0.0, 1)
    assert len(payload) == 18
    body = bytes([0x01, 0x10, 18, 0x34, 0x12]) + payload
    assert frame == b"\xa5" + body + struct.pack("<H", _crc_reference(body))
    # start ver type len seq(LE)   fins float32 LE x4                  flags  crc(LE)
    assert frame.hex() == "a501101234120000803f000000c00000003f0000000001007775"
    assert frame[:6].hex() == "a50110123412"
    assert len(frame) == HEADER_SIZE + 18 + CRC_SIZE == 26


def test_telemetry_frame_layout() -> None:
    frame = codec.encode_telemetry(7, TEL)
    assert frame[:4] == bytes([0xA5, 0x01, 0x20, 52]) and len(frame) == 60
    fields = struct.unpack("<d3f3f4fHH", frame[6:-2])
    assert fields[0] == TEL.t_s  # float64 keeps the rig clock exact
    assert fields[11] == int(TEL.status) and fields[12] == 65535
    assert struct.unpack("<H", frame[-2:])[0] == _crc_reference(frame[1:-2])


def test_other_frame_sizes() -> None:
    assert len(codec.encode_heartbeat(1, 3.0)) == 16
    assert len(codec.encode_hello(1, "")) == 9
    assert len(codec.encode_hello(1, "x" * MAX_IDENT_LEN)) == 9 + MAX_IDENT_LEN
    assert len(codec.encode_ack(1, 0)) == 13


# -- round trips -------------------------------------------------------------------


def _decode_one(frame: bytes) -> Frame:
    dec = FinrocketCodecV1()
    frames = dec.feed(frame)
    assert len(frames) == 1, dec.stats
    assert dec.pending_bytes == 0
    return frames[0]


def test_round_trip_all_message_types() -> None:
    cases = [
        (MsgType.COMMAND, codec.encode_command(1, (1.5, -2.5, 90.0, -90.0), 0)),
        (MsgType.TELEMETRY, codec.encode_telemetry(2, TEL)),
        (MsgType.HEARTBEAT, codec.encode_heartbeat(3, 1e6 + 0.25)),
        (MsgType.HELLO, codec.encode_hello(4, "finrocket-sim 0.1.0")),
        (
            MsgType.ACK,
            codec.encode_ack(5, 4, MsgType.HELLO, AckStatus.UNSUPPORTED_VERSION, "rig-A fw 2"),
        ),
    ]
    expected = [
        Command((1.5, -2.5, 90.0, -90.0), CommandFlags.NONE),
        TEL,
        Heartbeat(1e6 + 0.25),
        Hello(PROTOCOL_VERSION, "finrocket-sim 0.1.0"),
        Ack(4, MsgType.HELLO, AckStatus.UNSUPPORTED_VERSION, PROTOCOL_VERSION, "rig-A fw 2"),
    ]
    for seq, ((mtype, frame), msg) in enumerate(zip(cases, expected, strict=True), start=1):
        f = _decode_one(frame)
        assert f.msg_type == mtype and f.seq == seq and f.message == msg and f.raw == frame
        assert codec.encode(seq, msg) == frame  # generic dispatch


def test_command_float32_rounding_and_flags() -> None:
    f = _decode_one(codec.encode_command(9, np.array([0.1, 0.2, 0.3, 0.4]), CommandFlags.NEUTRAL))
    assert f.message.fins_deg == tuple(float(np.float32(v)) for v in (0.1, 0.2, 0.3, 0.4))
    assert f.message.flags & CommandFlags.NEUTRAL


def test_seq_wraps_mod_65536() -> None:
    dec = FinrocketCodecV1()
    frames = dec.feed(b"".join(codec.encode_heartbeat(s, 0.0) for s in (65534, 65535, 65536, 3)))
    assert [f.seq for f in frames] == [65534, 65535, 0, 3]
    assert dec.stats.missed_seq == 2  # seq 1 and 2 never arrived
    assert seq_delta(65535, 0) == 1 and seq_is_newer(65535, 0) and not seq_is_newer(5, 5)


@pytest.mark.parametrize(
    "call",
    [
        lambda: codec.encode_command(1, [0, 0, 0]),
        lambda: codec.encode_command(1, [0, 0, 0, float("nan")]),
        lambda: codec.encode_command(1, [0, 0, FIN_ANGLE_LIMIT_DEG + 0.1, 0]),
        lambda: codec.encode_command(1, [0, 0, 0, 0], flags=1 << 16),
        lambda: codec.encode_command(-1, [0, 0, 0, 0]),
        lambda: codec.encode_telemetry(1, Telemetry(float("inf"), (0, 0, 0), (0, 0, 0), (0,) * 4)),
        lambda: codec.encode_telemetry(1, Telemetry(0.0, (0, 0), (0, 0, 0), (0,) * 4)),
        lambda: codec.encode_telemetry(1, Telemetry(0.0, (1e39, 0, 0), (0, 0, 0), (0,) * 4)),
        lambda: codec.encode_hello(1, "x" * (MAX_IDENT_LEN + 1)),
        lambda: codec.encode_hello(1, "caf\u00e9"),
        lambda: codec.encode_ack(1, 70000),
        lambda: codec.encode_ack(1, 0, status=3),
        lambda: codec.encode_hello(1, "", protocol_version=300),
    ],
)
def test_encoder_rejects_invalid_values(call) -> None:
    with pytest.raises(ValueError):
        call()


# -- decoder robustness ------------------------------------------------------------


def test_feed_byte_by_byte() -> None:
    frames = [codec.encode_command(i, [i, -i, 0, 1], 0) for i in range(5)]
    frames.append(codec.encode_telemetry(5, TEL))
    stream = b"\x00\xa5junk".join(frames)
    dec = FinrocketCodecV1()
    got = []
    for b in stream:
        got += dec.feed(bytes([b]))
    assert [f.seq for f in got] == list(range(6))
    assert got[-1].message == TEL
    assert dec.stats.frames == 6 and dec.stats.bad_frames == 0


def test_crc_failures_are_counted_and_decoding_continues() -> None:
    good = [codec.encode_command(i, [1, 2, 3, 4], 0) for i in range(4)]
    bad = bytearray(good[1])
    bad[10] ^= 0x01  # one flipped payload bit
    bad2 = bytearray(good[2])
    bad2[-1] ^= 0xFF  # corrupted CRC
    dec = FinrocketCodecV1()
    got = dec.feed(good[0] + bytes(bad) + bytes(bad2) + good[3])
    assert [f.seq for f in got] == [0, 3]
    assert dec.stats.crc_failures == 2
    assert dec.stats.bad_frames == 2
    assert dec.stats.missed_seq == 2


def test_wrong_version_length_type_payload_are_skipped_and_counted() -> None:
    cmd = codec.encode_command(1, [1, 2, 3, 4], 0)
    nan_payload = struct.pack("<4fH", 0.0, float("nan"), 0.0, 0.0, 0)
    big_payload = struct.pack("<4fH", 0.0, 91.0, 0.0, 0.0, 0)
    stream = b"".join(
        [
            _reframe(cmd, version=2),
            _reframe(cmd, payload=cmd[HEADER_SIZE:-CRC_SIZE] + b"\x00"),  # 19 bytes
            _reframe(cmd, msg_type=0x7E),
            _reframe(cmd, payload=nan_payload),
            _reframe(cmd, payload=big_payload),
            _reframe(codec.encode_hello(1, "ok"), payload=b"\x01\xa5\x00"),  # non-ASCII ident
            codec.encode_command(2, [0, 0, 0, 0], 0),
        ]
    )
    dec = FinrocketCodecV1()
    got = dec.feed(stream)
    assert [f.seq for f in got] == [2]
    s = dec.stats
    assert (s.bad_version, s.bad_length, s.unknown_type, s.bad_payload) == (1, 1, 1, 3)
    assert s.crc_failures == 0


def test_truncated_frame_then_valid_frame() -> None:
    tel = codec.encode_telemetry(1, TEL)
    nxt = codec.encode_heartbeat(2, 5.0)
    dec = FinrocketCodecV1()
    got = dec.feed(tel[:30] + nxt)  # rest of the telemetry never came
    assert [f.seq for f in got] == [2]
    assert dec.stats.bad_frames >= 1


def test_false_long_header_does_not_delay_a_real_frame() -> None:
    # Garbage that looks like the start of a 255-byte frame must not hold back
    # the real frame behind it until 255 more bytes have arrived.
    hb = codec.encode_heartbeat(1, 1.0)
    dec = FinrocketCodecV1()
    assert [f.seq for f in dec.feed(b"\xa5\x01\x7e\xff" + hb)] == [1]
    assert dec.stats.truncated == 0  # unknown type: noise, not a damaged frame
    assert [f.seq for f in dec.feed(b"\xa5\x01\x20\x34" + hb)] == [1]
    assert dec.stats.truncated == 1  # looked like a TELEMETRY header
    assert dec.pending_bytes == 0


def test_partial_frame_is_kept_until_complete() -> None:
    tel = codec.encode_telemetry(1, TEL)
    dec = FinrocketCodecV1()
    assert dec.feed(tel[:-1]) == []
    assert dec.pending_bytes == len(tel) - 1
    assert [f.message for f in dec.feed(tel[-1:])] == [TEL]
    dec.feed(tel[:10])
    dec.reset()
    assert dec.pending_bytes == 0 and dec.feed(tel)[0].message == TEL


finite32 = st.floats(allow_nan=False, allow_infinity=False, width=32)
fin32 = st.floats(-FIN_ANGLE_LIMIT_DEG, FIN_ANGLE_LIMIT_DEG, width=32)
u16 = st.integers(0, 0xFFFF)
ident = st.text(st.characters(min_codepoint=0x20, max_codepoint=0x7E), max_size=MAX_IDENT_LEN)

messages = st.one_of(
    st.builds(Command, st.tuples(fin32, fin32, fin32, fin32), u16.map(CommandFlags)),
    st.builds(
        Telemetry,
        st.floats(allow_nan=False, allow_infinity=False),
        st.tuples(finite32, finite32, finite32),
        st.tuples(finite32, finite32, finite32),
        st.tuples(finite32, finite32, finite32, finite32),
        u16.map(TelemetryStatus),
        u16,
    ),
    st.builds(Heartbeat, st.floats(allow_nan=False, allow_infinity=False)),
    st.builds(Hello, st.integers(0, 255), ident),
    st.builds(
        Ack, u16, st.integers(0, 255), st.sampled_from(AckStatus), st.integers(0, 255), ident
    ),
)


@st.composite
def garbage(draw) -> bytes:
    """Noise, plus the nasty cases: false headers and truncated real frames."""
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return draw(st.binary(max_size=40))
    if kind == 1:  # plausible header of a known type/length, or a long one
        t, n = draw(st.sampled_from([(0x10, 18), (0x20, 52), (0x30, 8), (0x01, 3), (0x7E, 255)]))
        return bytes([START_BYTE, PROTOCOL_VERSION, t, n]) + draw(st.binary(max_size=8))
    if kind == 2:  # a real frame cut short
        frame = codec.encode(draw(u16), draw(messages))
        return frame[: draw(st.integers(0, len(frame) - 1))]
    return draw(st.binary(max_size=6)).replace(b"", b"\xa5")[:12]  # start-byte storm


@settings(
    max_examples=200,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    items=st.lists(st.tuples(st.lists(garbage(), max_size=3), messages), max_size=8),
    tail=st.lists(garbage(), max_size=3),
    data=st.data(),
)
def test_fuzz_garbage_interleaved_with_valid_frames(items, tail, data) -> None:
    stream = b""
    expected = []
    for seq, (junk, msg) in enumerate(items):
        stream += b"".join(junk) + codec.encode(seq, msg)
        expected.append((seq, msg))
    stream += b"".join(tail)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=12)))
    chunks = [stream[a:b] for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True)]
    dec = FinrocketCodecV1()
    got = []
    for chunk in chunks:
        got += dec.feed(chunk)  # must never raise
    assert [(f.seq, f.message) for f in got] == expected
    assert dec.pending_bytes <= HEADER_SIZE + 255 + CRC_SIZE


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.lists(st.binary(max_size=200), max_size=10))
def test_fuzz_pure_garbage_never_raises(chunks) -> None:
    dec = FinrocketCodecV1()
    delivered = 0
    for c in chunks:
        delivered += sum(len(f.raw) for f in dec.feed(c))
    assert dec.pending_bytes <= HEADER_SIZE + 255 + CRC_SIZE
    # every byte is accounted for: in a delivered frame, discarded as garbage, or pending
    assert delivered + dec.stats.garbage_bytes + dec.pending_bytes == sum(map(len, chunks))


# -- codec interface -----------------------------------------------------------------


class _TextCodec(Codec):
    """A toy user codec: 'C,seq,a,b,c,d\\n' lines (shows the interface is enough)."""

    name = "text"

    def __init__(self) -> None:
        self._buf = b""
        self._stats = DecoderStats()

    def encode_command(self, seq, fins_deg, flags=0):
        return f"C,{seq},{','.join(repr(float(v)) for v in fins_deg)}\n".encode()

    def encode_telemetry(self, seq, telemetry):
        raise NotImplementedError

    def feed(self, data):
        self._buf += data
        *lines, self._buf = self._buf.split(b"\n")
        out = []
        for line in lines:
            parts = line.decode().split(",")
            fins = tuple(float(x) for x in parts[2:6])
            out.append(Frame(MsgType.COMMAND, int(parts[1]), Command(fins)))
            self._stats.frames += 1
        return out

    @property
    def stats(self):
        return self._stats


def test_custom_codec_and_load_codec() -> None:
    c = _TextCodec()
    frames = c.feed(c.encode_command(3, [1, 2, 3, 4]))
    assert frames[0].message == Command((1.0, 2.0, 3.0, 4.0))
    with pytest.raises(NotImplementedError):
        c.encode_hello(1)
    assert isinstance(load_codec("finrocket-v1"), FinrocketCodecV1)
    assert isinstance(load_codec(f"{__name__}:_TextCodec"), _TextCodec)
    for bad in ("nope", "os:path", "no_such_module_xyz:Thing"):
        with pytest.raises(ValueError):
            load_codec(bad)


# -- transports ----------------------------------------------------------------------

posix_only = pytest.mark.skipif(
    not hasattr(os, "openpty") or sys.platform == "win32", reason="ptys are POSIX only"
)


def _read_frames(tr, dec, n, timeout_s=2.0):
    got = []
    deadline = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < deadline:
        got += dec.feed(tr.read(0.05))
    return got


@posix_only
def test_pty_master_to_serial_transport() -> None:
    master, slave_path = open_pty_pair()
    try:
        with SerialTransport(slave_path) as ser:
            assert ser.read(0.0) == b""  # timeout: nothing yet
            t0 = time.monotonic()
            assert ser.read(0.05) == b""
            assert time.monotonic() - t0 >= 0.04
            frames = [codec.encode_telemetry(i, TEL) for i in range(20)]
            stream = b"".join(frames)
            os.write(master, stream[:100])
            os.write(master, stream[100:])  # split across writes and reads
            got = _read_frames(ser, FinrocketCodecV1(), 20)
            assert [f.seq for f in got] == list(range(20))
            assert all(f.message == TEL for f in got)
            # includes 0x0D/0x0A/0x11/0x13 bytes: the pty must be raw
            raw = bytes(range(256))
            os.write(master, raw)
            buf = b""
            while len(buf) < 256:
                chunk = ser.read(1.0)
                assert chunk
                buf += chunk
            assert buf == raw
    finally:
        close_pty_pair(master)


@posix_only
def test_serial_transport_to_pty_master() -> None:
    master, slave_path = open_pty_pair()
    emu = FdTransport(master, drop_when_full=True)
    try:
        with SerialTransport(slave_path) as host:
            for i in range(10):
                host.write(codec.encode_command(i, [i, 0, 0, -i], 0))
            got = _read_frames(emu, FinrocketCodecV1(), 10)
            assert [f.message.fins_deg for f in got] == [(i, 0, 0, -i) for i in range(10)]
            assert emu.read(0.0) == b""
    finally:
        emu.close()
    assert emu.closed


@posix_only
def test_closing_master_raises_link_down() -> None:
    master, slave_path = open_pty_pair()
    ser = SerialTransport(slave_path)
    try:
        os.write(master, codec.encode_heartbeat(1, 0.0))
        assert _read_frames(ser, FinrocketCodecV1(), 1)
        close_pty_pair(master)
        # Linux: the slave then reads EOF (pyserial: "readiness to read but
        # returned no data") -> LinkDown at once; allow a few b"" on other OSes.
        deadline = time.monotonic() + 2.0
        with pytest.raises(LinkDown):
            while time.monotonic() < deadline:
                assert ser.read(0.05) == b""
        with pytest.raises(LinkDown):
            ser.write(b"x")
    finally:
        ser.close()
    with pytest.raises(LinkDown):
        ser.read(0.0)


@posix_only
def test_host_can_reconnect_and_emulator_never_blocks() -> None:
    master, slave_path = open_pty_pair()  # holds the slave: no EIO on the master
    emu = FdTransport(master, drop_when_full=True)
    try:
        with SerialTransport(slave_path) as host:
            host.write(codec.encode_heartbeat(1, 0.0))
            assert _read_frames(emu, FinrocketCodecV1(), 1)
        assert emu.read(0.02) == b""  # host gone: a timeout, not LinkDown
        t0 = time.monotonic()
        for i in range(2000):  # ~120 kB, far more than the pty buffer
            emu.write(codec.encode_telemetry(i, TEL))
        assert time.monotonic() - t0 < 2.0 and emu.bytes_dropped > 0
        with SerialTransport(slave_path) as host:  # reconnect: stale bytes flushed
            assert host.read(0.05) == b""
            emu.write(codec.encode_telemetry(7, TEL))
            assert [f.seq for f in _read_frames(host, FinrocketCodecV1(), 1)] == [7]
    finally:
        emu.close()


def test_serial_open_failure_is_link_down() -> None:
    with pytest.raises(LinkDown):
        SerialTransport("/dev/definitely-not-a-port-xyz")


def test_udp_loopback_round_trip() -> None:
    rig = UdpTransport(("127.0.0.1", 0))  # learns its peer from the first datagram
    host = UdpTransport(("127.0.0.1", 0), rig.local_address)
    stranger = UdpTransport(("127.0.0.1", 0), rig.local_address)
    try:
        rig.write(b"dropped: no peer yet")
        assert rig.datagrams_dropped == 1
        assert host.read(0.0) == b""
        for i in range(5):
            host.write(codec.encode_command(i, [0, 0, 0, i], 0))
        got = _read_frames(rig, FinrocketCodecV1(), 5)
        assert [f.seq for f in got] == list(range(5))
        assert rig.remote == host.local_address
        stranger.write(codec.encode_command(99, [0, 0, 0, 0], 0))
        rig.write(codec.encode_telemetry(1, TEL))
        assert _read_frames(host, FinrocketCodecV1(), 1)[0].message == TEL
        assert rig.read(0.05) == b"" and rig.datagrams_ignored == 1
    finally:
        for t in (rig, host, stranger):
            t.close()
            t.close()
    with pytest.raises(LinkDown):
        host.write(b"x")
    with pytest.raises(LinkDown):
        rig.read(0.0)


def test_read_rejects_negative_timeout() -> None:
    with UdpTransport() as t, pytest.raises(ValueError):
        t.read(-1.0)


# ---------------------------------------------------------------------------
# PROTOCOL.md is a contract: its example frames and its sign table are checked here

PROTOCOL_MD = os.path.join(os.path.dirname(__file__), "..", "..", "finrocket_sim", "rig",
                           "PROTOCOL.md")


def _doc_frames() -> list[tuple[dict[str, str], bytes]]:
    """(named fields, bytes) of every ```frame block of PROTOCOL.md."""
    import re

    text = open(PROTOCOL_MD, encoding="utf-8").read()
    out = []
    for block in re.findall(r"```frame\n(.*?)```", text, flags=re.S):
        first, *rest = block.strip().splitlines()
        assert first.startswith("# "), first
        kind, *pairs = first[2:].split()
        fields = dict(p.split("=", 1) for p in pairs)
        fields["type"] = kind
        out.append((fields, bytes.fromhex(" ".join(rest))))
    return out


def _crc_bitwise(data: bytes) -> int:
    # the loop PROTOCOL.md section 8 gives a firmware writer, written out independently
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def test_the_document_has_an_example_of_every_message_type():
    kinds = {f["type"] for f, _ in _doc_frames()}
    assert kinds == {t.name for t in MsgType}


def test_the_documents_crc_loop_gives_its_check_value():
    assert _crc_bitwise(b"123456789") == 0x29B1 == crc16_ccitt_false(b"123456789")


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


@pytest.mark.parametrize("fields, raw", _doc_frames(),
                         ids=lambda v: v.get("type", "") if isinstance(v, dict) else "")
def test_the_documents_example_frames_decode_as_they_say(fields, raw):
    # the CRC by the document's own loop, over bytes 1 .. 5+N, sent low byte first
    assert raw[0] == START_BYTE and len(raw) == raw[3] + HEADER_SIZE + CRC_SIZE
    assert struct.unpack("<H", raw[-2:])[0] == _crc_bitwise(raw[1:-2])
    codec = FinrocketCodecV1()
    frames = codec.feed(raw)
    assert len(frames) == 1 and codec.stats.bad_frames == 0 and codec.stats.garbage_bytes == 0
    fr = frames[0]
    assert fr.msg_type.name == fields["type"] and fr.seq == int(fields["seq"])
    m = fr.message
    if isinstance(m, Command):
        # float32 on the wire: the document's values are exactly representable
        assert m.fins_deg == _floats(fields["fins_deg"])
        assert int(m.flags) == int(fields["flags"])
    elif isinstance(m, Telemetry):
        assert m.t_s == float(fields["t_s"])
        assert m.attitude_deg == _floats(fields["attitude_deg"])
        assert m.rates_deg_s == _floats(fields["rates_deg_s"])
        assert m.fins_meas_deg == _floats(fields["fins_meas_deg"])
        assert int(m.status) == int(fields["status"])
        assert m.cmd_seq == int(fields["cmd_seq"])
    elif isinstance(m, Hello):
        assert m.protocol_version == int(fields["version"]) and m.ident == fields["ident"]
    elif isinstance(m, Ack):
        assert (m.acked_seq, m.acked_type, int(m.status), m.protocol_version) == (
            int(fields["acked_seq"]), int(fields["acked_type"]), int(fields["status"]),
            int(fields["version"]))
        assert m.ident == fields["ident"]
    else:
        assert isinstance(m, Heartbeat) and m.t_s == float(fields["t_s"])
    assert codec.encode(fr.seq, m) == raw  # and the codec writes the same bytes


@pytest.mark.parametrize("fins, axis", [((-1, -1, -1, -1), 0), ((-1, 0, 1, 0), 1),
                                        ((0, -1, 0, 1), 2)])
def test_the_documents_sign_table_matches_the_simulator(fins, axis):
    # PROTOCOL.md section 2.4: these fin patterns give positive p, q, r. A rig built from
    # the document must turn the way the models do; 0.1 s from rest in the ideal rig
    # (linear range), the commanded axis has moved and the others not at all (symmetry)
    from finrocket_sim.nonlinear.batch import RigBatch
    from finrocket_sim.params import load_preset

    sim = RigBatch(load_preset("paper"), "ideal", nthread=1)
    sim.command(np.radians(fins))
    sim.advance(100)
    rates = sim.outputs().body_rates[0]
    assert rates[axis] > 0
    others = np.delete(rates, axis)
    assert np.all(np.abs(others) < 1e-9 * abs(rates[axis]))  # round-off only
