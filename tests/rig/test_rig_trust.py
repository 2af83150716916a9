"""Trust at the rig's edges: what ``rig drive`` does when the rig's frames cannot be taken
at face value (PROTOCOL.md section 5.1).

The rig's own alarms (IMU_FAULT, SERVO_FAULT), a clock that goes back, a frozen stream and
replayed frames end the run neutral with exit code 1 and one line on stderr, the log intact;
a rig that streamed from boot while the host got ready, and a second UDP session without
the handshake, pass. Those run ``rig drive`` (its CLI in this process, or the drive API)
against the emulator in a thread, on a pty or UDP, as tests/rig/test_rig_drive.py does. The
per-frame rules (the bad-frame window, rig time, ranges, what a failed handshake says) are
checked on the host's link fed scripted bytes.
"""

from __future__ import annotations

import os
import re
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from test_rig_drive import ROBUST, ROBUST_ARGS, EmulatorThread, _check_log, _last_row_neutral

from finrocket_sim.cli import main
from finrocket_sim.params import load_preset
from finrocket_sim.rig.drive import RigFault, drive
from finrocket_sim.rig.drive.checks import FORWARD_JUMP_S, LATE_WINDOW_S
from finrocket_sim.rig.drive.host_link import DriveFault, HostLink
from finrocket_sim.rig.drive.log import NOT_SENT
from finrocket_sim.rig.drive.options import DriveOptions
from finrocket_sim.rig.emulator import EmulatorOptions
from finrocket_sim.rig.emulator.firmware import CLOCK_BACK_S
from finrocket_sim.rig.link import FinrocketCodecV1, SerialTransport
from finrocket_sim.rig.link.transport import Transport
from finrocket_sim.rig.protocol import (
    CRC_SIZE,
    HEADER_SIZE,
    START_BYTE,
    Frame,
    MsgType,
    Rejected,
    Telemetry,
    TelemetryStatus,
    crc16_ccitt_false,
    telemetry_range_error,
)
from finrocket_sim.rig.schedule import paper_step_schedule

# each case within the time and memory every bad input or fault may take
pytestmark = pytest.mark.usefixtures("within_trust_bounds")

posix_only = pytest.mark.skipif(os.name != "posix", reason="the pty link is POSIX only")
P = load_preset("paper")
CODEC = FinrocketCodecV1()
IMU_FAULT, SERVO_FAULT = int(TelemetryStatus.IMU_FAULT), int(TelemetryStatus.SERVO_FAULT)


# ---------------------------------------------------------------------------------------
# the rig's faults end the run: CLI, emulator in a thread on a pty
# ---------------------------------------------------------------------------------------
def _cli_fault_run(tmp_path: Path, capsys, emulator: EmulatorOptions, *extra: str):
    """`rig drive paper:pitch` (6 s) against the emulator: (rc, stderr, log, record)."""
    emu = EmulatorThread(P, emulator)
    log = tmp_path / "fault.csv"
    try:
        rc = main(["rig", "drive", "paper:pitch", "--device", emu.device, "--log", str(log),
                   "--duration", "6", "--quiet", "--no-nonlinear", *ROBUST_ARGS, *extra])
        time.sleep(0.1)  # the last NEUTRALs reach the rig
    finally:
        rec = emu.stop()
    return rc, capsys.readouterr().err, log, rec


def _ended_neutral(rc: int, err: str, log: Path, rec: dict, message: str) -> tuple[dict, dict]:
    """Exit 1, one line on stderr naming the fault, no traceback, the log intact up to
    the fault and closed by a NEUTRAL row that went out, the rig's last command NEUTRAL."""
    assert rc == 1, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("finrocket-sim: check failed: rig fault: ")
    assert message in lines[0], lines[0]
    data, _, summary = _check_log(log, nonlinear=False)
    # every fault is set to come 0.5 to 1.5 s after the first COMMAND; the run would go on
    # to 6 s: 5 s leaves the loaded machine's start-up and the 1 s telemetry timeout room
    assert 0.4 < data["t_s"][-1] < 5.0
    _last_row_neutral(data)
    assert not int(data["cmd_flags"][-1]) & NOT_SENT
    assert summary["outcome"] == "fault" and summary["commands"]["neutral_sent"] >= 1
    assert rec["last_command"]["neutral"] is True
    assert rec["fins_cmd_deg"] == [0.0, 0.0, 0.0, 0.0]
    # the run's page beside its log, its scripts beside it (the log lies in no out/ tree),
    # saying how it ended
    page = log.with_name(log.name + ".report.html").read_text(encoding="utf-8")
    assert "fault" in page and (log.parent / "bokeh.min.js").is_file()
    return data, summary


@posix_only
@pytest.mark.parametrize("flag, name, option", [
    (IMU_FAULT, "IMU_FAULT", "imu_fault_after_s"),
    (SERVO_FAULT, "SERVO_FAULT", "servo_fault_after_s"),
], ids=["imu", "servo"])
def test_the_rigs_own_fault_flag_ends_the_run_neutral(tmp_path, capsys, flag, name,
                                                      option) -> None:
    rc, err, log, rec = _cli_fault_run(
        tmp_path, capsys, EmulatorOptions(config="ideal", **{option: 0.5}))
    data, summary = _ended_neutral(rc, err, log, rec, f"the rig reports {name} at rig time")
    flags = data["flags"].astype(int)
    # the cycles flew on frames without the flag; the stop row shows the frame that had it
    assert not np.any(flags[:-1] & flag) and flags[-1] & flag
    t_fault = float(re.search(r"at rig time ([0-9.]+) s", err).group(1))
    assert data["rig_t_s"][-2] < t_fault <= data["rig_t_s"][-1]
    assert name in summary["telemetry"]["flags_seen"]


@posix_only
@pytest.mark.parametrize("option, after_s, message", [
    ("clock_back_after_s", 0.5, "rig time went back"),
    ("freeze_telemetry_after_s", 0.5, "frozen telemetry"),
    ("replay_after_s", 1.5, "replayed TELEMETRY"),
], ids=["clock-back", "frozen", "replay"])
def test_a_rig_clock_that_does_not_move_on_ends_the_run(tmp_path, capsys, option, after_s,
                                                        message) -> None:
    rc, err, log, rec = _cli_fault_run(
        tmp_path, capsys, EmulatorOptions(config="ideal", **{option: after_s}))
    data, summary = _ended_neutral(rc, err, log, rec, message)
    rig_t = data["rig_t_s"]
    assert np.all(np.diff(rig_t) >= 0)  # what the cycles took never went back
    if option == "clock_back_after_s":
        assert rec["counts"]["clock_jumps_back"] == 1
        back = re.search(r"went back from ([0-9.]+) s to ([0-9.]+) s", err)
        # the jump less the 5 ms between two frames, give or take the 1 ms physics steps
        # and a skipped tick: 20 ms
        assert float(back.group(1)) - float(back.group(2)) == pytest.approx(CLOCK_BACK_S,
                                                                           abs=0.02)
    elif option == "freeze_telemetry_after_s":
        # the repeated frames were not fresh: they did not hold off the stalled-IMU timer
        assert rec["counts"]["telemetry_frozen"] > 0 and summary["telemetry"]["repeated"] > 0
    else:
        assert rec["counts"]["telemetry_replayed"] > 0


# ---------------------------------------------------------------------------------------
# runs that must pass
# ---------------------------------------------------------------------------------------
@posix_only
def test_a_rig_streaming_from_boot_gives_no_stale_start(tmp_path) -> None:
    """The host opens the port, then takes 1.5 s to get ready while a rig that streams
    from boot fills the link: none of those frames is taken; t = 0 is a fresh frame and
    the frame rate comes from the rig's own clock."""
    emu = EmulatorThread(P, EmulatorOptions(config="ideal", stream_from_boot=True))
    host = SerialTransport(emu.device)
    log = tmp_path / "boot.csv"
    wait_s = 1.5
    try:
        codec, rig_t_open = FinrocketCodecV1(), None
        end = time.monotonic() + 10.0
        while rig_t_open is None and time.monotonic() < end:
            for f in codec.feed(host.read(0.05)):
                if f.msg_type == MsgType.TELEMETRY:
                    rig_t_open = f.message.t_s
        assert rig_t_open is not None
        time.sleep(wait_s)  # the models being built
        result = drive(paper_step_schedule("pitch", hold_s=1.0), emu.device, log, params=P,
                       transport=host,
                       options=DriveOptions(handshake=False, nonlinear_config=None, **ROBUST),
                       out=lambda s: None)
    finally:
        rec = emu.stop()
    assert result.outcome == "completed"
    data, _, summary = _check_log(log, nonlinear=False)
    tel = summary["telemetry"]
    # the first row's frame was sent after the wait, not at its start
    assert data["rig_t_s"][0] >= rig_t_open + wait_s
    # at 200 Hz the wait left about 300 frames behind; half of them is a safe floor (the
    # pty holds 19 KB, about 320 frames; the emulator skips ticks when starved)
    assert tel["before_start"] >= 0.5 * 200 * wait_s
    # 200 Hz on the rig's clock; the backlog counted over the run's time would give 500.
    # The lower bound leaves room for ticks the emulator skipped on a loaded machine
    assert 150.0 < tel["rate_hz"] < 210.0
    _last_row_neutral(data)
    assert rec["last_command"]["neutral"] is True


def test_a_second_udp_session_without_the_handshake(tmp_path) -> None:
    """Two --no-handshake drives in a row against one UDP rig that streams from boot: the
    second host's counter starts at 0 again, below the first's last COMMAND; its first
    frame (a HEARTBEAT) from a new address starts a new session, so its COMMANDs are
    applied, none discarded as old."""
    emu = EmulatorThread(P, EmulatorOptions(config="ideal", stream_from_boot=True), link="udp")
    try:
        for k in range(2):
            result = drive(paper_step_schedule("yaw", hold_s=1.0), emu.device,
                           tmp_path / f"udp_{k}.csv", params=P,
                           options=DriveOptions(handshake=False, nonlinear_config=None,
                                                **ROBUST),
                           out=lambda s: None)
            assert result.outcome == "completed"
    finally:
        rec = emu.stop()
    assert rec["counts"]["hellos"] == 0
    assert rec["counts"]["commands_stale"] == 0  # no latency or jitter: nothing reorders
    data, _, _ = _check_log(tmp_path / "udp_1.csv", nonlinear=False)
    assert data["rig_cmd_seq"][-1] > 0
    assert data["linear_psi_deg"][data["t_s"] > 0.5].mean() < -1.0
    # the second session's rig flew its step: its fin 2 reached the 8 deg command within
    # 0.05 s (slew and servo limits); half of it from 0.5 s on leaves any lag room
    assert np.all(data["delta2_meas_deg"][(data["t_s"] > 0.5) & (data["t_s"] < 1.0)] > 4.0)
    assert rec["last_command"]["neutral"] is True


# ---------------------------------------------------------------------------------------
# the host's link fed scripted bytes
# ---------------------------------------------------------------------------------------
class ScriptedRig(Transport):
    """A transport whose reads hand out scripted chunks (b"" once they are used up); a
    HELLO written to it is answered with ``reply(hello_seq)`` if given."""

    def __init__(self, chunks=(), reply=None) -> None:
        super().__init__()
        self.chunks = deque(chunks)
        self.reply = reply
        self._closed = False
        self._decoder = FinrocketCodecV1()

    def write(self, data: bytes) -> None:
        for f in self._decoder.feed(data):
            if f.msg_type == MsgType.HELLO and self.reply is not None:
                self.chunks.append(self.reply(f.seq))

    def read(self, timeout_s: float) -> bytes:
        if self.chunks:
            return self.chunks.popleft()
        time.sleep(min(timeout_s, 0.005))
        return b""

    def close(self) -> None:
        self._closed = True

    @property
    def closed(self) -> bool:
        return self._closed


def tel(seq: int, t_s: float, status: int = 0, *, att=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0),
        fins=(0.0, 0.0, 0.0, 0.0)) -> bytes:
    return CODEC.encode_telemetry(seq, Telemetry(t_s, att, rates, fins,
                                                 TelemetryStatus(status), 0))


def corrupted(frame: bytes) -> bytes:
    """The frame with one payload byte changed: a CRC failure."""
    b = bytearray(frame)
    b[HEADER_SIZE + 1] ^= 0x5A
    return bytes(b)


def resigned(frame: bytes, payload: bytes) -> bytes:
    """The frame with another payload (and its length) and a valid CRC."""
    body = frame[1:3] + bytes([len(payload)]) + frame[4:HEADER_SIZE] + payload
    return bytes([START_BYTE]) + body + crc16_ccitt_false(body).to_bytes(CRC_SIZE, "little")


def started(*chunks: bytes, device: str = "/dev/ttyTEST", **options) -> HostLink:
    """A link whose run has started on the first chunk's first frame; then every chunk read."""
    rig = ScriptedRig([b"", *chunks])  # b"": nothing buffered before the start
    link = HostLink(rig, device, DriveOptions(**options))
    link.start_run()
    while rig.chunks:
        link.read(0.0)
    return link


def test_bad_frames_are_counted_by_the_bytes_not_by_the_reads() -> None:
    """20 bad frames then a good one: the same fault, at the same frame, however the bytes
    were split into reads (one read, one per frame, one per byte)."""
    stream = [tel(0, 1.0)] + [corrupted(tel(k, 1.0 + 0.005 * k)) for k in range(1, 21)]
    stream.append(tel(21, 1.105))
    raw = b"".join(stream)
    faults = []
    for chunks in ([raw], stream, [raw[i:i + 1] for i in range(len(raw))]):
        link = started(*chunks)
        assert link.fault is not None
        faults.append(link.fault)
        with pytest.raises(DriveFault, match="bad frames among the last"):
            link.check_health(time.monotonic(), 0.1)
    assert faults[0] == faults[1] == faults[2]
    assert faults[0].startswith("10 bad frames among the last 11 frames")


@pytest.mark.parametrize("every, faults", [(10, True), (12, False)])
def test_bad_frames_in_a_sliding_window(every, faults) -> None:
    """--max-bad-frames 10 counts in any 100 frames: one bad frame in every 10 is 10 in
    the window (a fault), one in every 12 at most 9 (none), however long it goes on."""
    frames = []
    for k in range(600):
        f = tel(k, 1.0 + 0.005 * k)
        frames.append(corrupted(f) if k % every == every - 1 else f)
    link = started(*frames)
    assert (link.fault is not None) == faults
    if not faults:
        # the last 100 frames end on a bad one: 9 of them are bad, the most any 100 hold
        assert link.window.bad == 9 and link.tel_frames == 600 - 600 // every


def test_rig_time_must_move_on() -> None:
    base = [tel(k, 2.0 + 0.005 * k) for k in range(10)]
    t9 = 2.0 + 0.005 * 9
    # a step back of a microsecond, with the sequence going on: the clock went back
    link = started(*base, tel(10, t9 - 1e-6))
    assert link.fault.startswith("rig time went back from 2.045 s to 2.044999 s")
    # a copy of a frame taken before: replayed
    link = started(*base, base[3])
    assert link.fault.startswith("replayed TELEMETRY: frame seq 3 of rig time 2.015 s")
    # the newest frame again, or its rig time with a new number: a repeat, not fresh
    link = started(*base, base[-1], tel(10, t9))
    assert link.fault is None and link.repeated == 2 and link.tel_frames == 10
    with pytest.raises(DriveFault, match="frozen telemetry: 2 frames repeated rig time 2.045"):
        link.check_health(link.latest_rx + 1.0, 1.0)  # 1 s later: past the timeout
    # fresh again: the stall timer runs from the newest fresh frame
    link = started(*base, tel(10, t9), tel(11, t9 + 0.005))
    link.check_health(link.latest_rx + 0.1, 0.1)
    with pytest.raises(DriveFault, match="IMU stalled"):
        link.check_health(link.latest_rx + 1.0, 1.0)
    # a clock that jumps ahead of the host's by more than FORWARD_JUMP_S
    link = started(*base, tel(10, t9 + FORWARD_JUMP_S + 0.1))
    assert link.fault.startswith("rig time jumped forward")


def test_over_udp_a_late_datagram_is_dropped_not_a_fault() -> None:
    base = [tel(k, 2.0 + 0.005 * k) for k in (0, 1, 2, 4, 5)]  # seq 3 overtaken on the way
    late = tel(3, 2.015)
    link = started(*base, late, tel(6, 2.03), device="udp://127.0.0.1:9")
    assert link.fault is None and link.late == 1 and link.tel_frames == 6
    # the same on a serial line: a rig whose clock went back
    link = started(*base, late, tel(6, 2.03))
    assert link.fault.startswith("rig time went back")
    # over UDP too: older than LATE_WINDOW_S, or a newer sequence number with an older time
    link = started(*base, tel(3, 2.025 - LATE_WINDOW_S - 0.01), device="udp://127.0.0.1:9")
    assert link.fault.startswith("rig time went back")
    link = started(*base, tel(6, 2.015), device="udp://127.0.0.1:9")
    assert link.fault.startswith("rig time went back")
    # and a copy of a datagram taken before is a replay
    link = started(*base, base[1], device="udp://127.0.0.1:9")
    assert link.fault.startswith("replayed TELEMETRY")


@pytest.mark.parametrize("field, value, message", [
    ("rates", (1e30, 0.0, 0.0), "p 1e+30 deg/s (allowed +-5000 deg/s)"),
    ("att", (0.0, 3e38, 0.0), "theta 3e+38 deg (allowed -90 to 90 deg)"),
    ("att", (181.5, 0.0, 0.0), "phi 181.5 deg"),
    ("fins", (0.0, 0.0, -95.0, 0.0), "measured fin 3 -95 deg (allowed +-90 deg)"),
    ("t", -0.5, "rig time -0.5 s"),
    ("t", 3e12, "rig time 3e+12 s (allowed 0 to 1e+09 s)"),
])
def test_telemetry_out_of_range_is_a_fault(field, value, message) -> None:
    kw = {} if field == "t" else {field: value}
    bad = tel(1, value if field == "t" else 1.005, **kw)
    link = started(tel(0, 1.0), bad)
    assert link.fault is not None and message in link.fault, link.fault
    assert link.fault.startswith("the rig sent TELEMETRY out of range (frame seq 1)")
    assert link.latest.t_s == 1.0  # the bad frame was not taken
    with pytest.raises(DriveFault):
        link.check_health(time.monotonic(), 0.1)


def test_telemetry_ranges_at_their_ends() -> None:
    def t(**kw):
        return Telemetry(kw.get("t_s", 1.0), kw.get("att", (0.0, 0.0, 0.0)),
                         kw.get("rates", (0.0, 0.0, 0.0)), kw.get("fins", (0.0,) * 4))

    # the extreme values of a working rig pass: wrapped roll and yaw, pitch at 90 deg plus
    # noise, a saturated or unsaturated gyro, fins at the protocol's 90 deg
    for ok in (t(att=(180.9, 90.5, -180.9)), t(rates=(-5000.0, 2224.3, 2000.0)),
               t(fins=(90.0, -90.0, 35.0, 0.0)), t(t_s=0.0)):
        assert telemetry_range_error(ok) is None
    for bad in (t(att=(0.0, 91.1, 0.0)), t(rates=(0.0, 0.0, -5000.5)),
                t(fins=(0.0, 90.01, 0.0, 0.0))):
        assert telemetry_range_error(bad) is not None


def test_the_pre_start_backlog_is_dropped_and_t0_is_fresh() -> None:
    """What the link holds at the start is read and dropped (flags, clock and all); the
    run's first frame is the next one."""
    backlog = b"".join(tel(k, 0.1 + 0.005 * k, IMU_FAULT if k == 3 else 0) for k in range(50))
    rig = ScriptedRig([backlog, b"", tel(50, 5.0), tel(51, 5.005)])
    link = HostLink(rig, "/dev/ttyTEST", DriveOptions())
    link.start_run()
    assert link.before_start == 50 and link.tel_frames == 1 and link.latest.t_s == 5.0
    link.read(0.0)
    assert link.fault is None and link.telemetry_rate_hz() == pytest.approx(200.0)


def test_a_malformed_ack_is_named_in_the_fault() -> None:
    """An ACK with an undefined status is a bad frame: the fault says it came, not that
    nothing did."""
    def bad_ack(hello_seq: int) -> bytes:
        ok = CODEC.encode_ack(0, hello_seq, ident="rig-fw-1")
        payload = bytearray(ok[HEADER_SIZE:-CRC_SIZE])
        payload[3] = 7  # status 7: undefined
        return resigned(ok, bytes(payload))

    link = HostLink(ScriptedRig(reply=bad_ack), "/dev/ttyTEST",
                    DriveOptions(hello_tries=2, hello_timeout_s=0.05))
    with pytest.raises(DriveFault) as info:
        link.handshake()
    msg = str(info.value)
    assert msg.startswith("no ACK from the rig on /dev/ttyTEST after 2 HELLOs")
    assert "received 2 ACK (invalid payload: an undefined status or a non-ASCII ident)" in msg
    assert "not valid (PROTOCOL.md section 4.5)" in msg and "powered" not in msg
    # a rig that streams and ignores HELLO, and one that says nothing at all
    link = HostLink(ScriptedRig([tel(0, 1.0), tel(1, 1.005)]), "/dev/ttyTEST",
                    DriveOptions(hello_tries=2, hello_timeout_s=0.05))
    with pytest.raises(DriveFault, match="received 2 TELEMETRY: the rig streams but does "
                                         "not answer HELLO"):
        link.handshake()
    link = HostLink(ScriptedRig(), "/dev/ttyTEST", DriveOptions(hello_tries=2,
                                                                hello_timeout_s=0.05))
    with pytest.raises(DriveFault, match="and nothing received: is it powered"):
        link.handshake()


def test_the_drive_reports_a_malformed_ack_and_leaves_no_log(tmp_path) -> None:
    def bad_length_ack(hello_seq: int) -> bytes:
        ok = CODEC.encode_ack(0, hello_seq)
        return resigned(ok, ok[HEADER_SIZE:HEADER_SIZE + 3])  # 3 bytes: ACK needs 5 or more

    log = tmp_path / "never.csv"
    with pytest.raises(RigFault, match=r"received 3 ACK \(wrong length for its type\)"):
        drive(paper_step_schedule("pitch", hold_s=1.0), "/dev/ttyTEST", log, params=P,
              transport=ScriptedRig(reply=bad_length_ack),
              options=DriveOptions(hello_tries=3, hello_timeout_s=0.05,
                                   nonlinear_config=None),
              out=lambda s: None)
    assert not log.exists()


def test_the_decoder_names_each_rejected_frame_in_the_order_of_the_bytes() -> None:
    good = tel(0, 1.0)
    ack = CODEC.encode_ack(1, 0)
    v2 = resigned(bytes([START_BYTE, 2]) + ack[2:HEADER_SIZE], ack[HEADER_SIZE:-CRC_SIZE])
    stream = [corrupted(good), good, v2, resigned(ack, ack[HEADER_SIZE:-CRC_SIZE] + b"\x01"),
              good[:10]]
    # a frame shorter than the one cut off follows it: the cut one is truncated
    raw = b"".join(stream) + CODEC.encode_heartbeat(2, 1.01)
    dec = FinrocketCodecV1()
    items = dec.feed_with_rejects(raw)
    kinds = [i.reason if isinstance(i, Rejected) else i.msg_type.name for i in items]
    assert kinds == ["crc_failures", "TELEMETRY", "bad_version", "bad_payload", "truncated",
                     "HEARTBEAT"]
    assert [i.msg_type for i in items if isinstance(i, Rejected)] == [0x20, 0x02, 0x02, 0x20]
    assert dec.stats.bad_frames == 4
    # feed() gives the same frames, and its counters the same counts
    plain = FinrocketCodecV1()
    frames = plain.feed(raw)
    assert [f.raw for f in frames] == [i.raw for i in items if isinstance(i, Frame)]
    assert plain.stats == dec.stats


def test_the_emulator_never_sends_one_rig_time_twice() -> None:
    """Two ticks inside one physics step (a late tick catching up): one frame."""
    from finrocket_sim.rig.emulator import RigEmulator

    class Sink(ScriptedRig):
        def __init__(self):
            super().__init__()
            self.out = b""

        def write(self, data: bytes) -> None:
            self.out += data

    sink = Sink()
    emu = RigEmulator(P, sink, EmulatorOptions(config="ideal", stream_from_boot=True),
                      log=lambda s: None)
    emu._boot = 0.0
    for now in (0.0101, 0.0102, 0.0151, 0.0159, 0.0201):
        emu.physics.advance(now)
        emu.firmware.telemetry(now)
        emu.faults.flush(sink, now)
    times = [f.message.t_s for f in FinrocketCodecV1().feed(sink.out)]
    assert times == pytest.approx([0.010, 0.015, 0.020])
    assert emu.counts["telemetry_sent"] == 3
