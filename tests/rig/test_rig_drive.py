"""Tests of ``rig drive`` (real-time loop, safety, log) against ``rig emulate``.

The end-to-end and fault tests run the emulator as a subprocess on a pseudo-terminal
(POSIX only) and the drive in this process.  They assert behaviour, never timing: CI
machines are shared, so the loop's jitter is printed and written to the summary only.
Every subprocess is stopped in a ``finally``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.io.riglog import read_rig_log
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params import load_preset
from finrocket_sim.rig.drive import RigFault, drive
from finrocket_sim.rig.drive.host_link import open_link
from finrocket_sim.rig.drive.log import LINK_COLUMNS, NOT_SENT
from finrocket_sim.rig.drive.options import DriveConfigError, DriveOptions
from finrocket_sim.rig.drive.summary import summary_path
from finrocket_sim.rig.emulator import EmulatorOptions, RigEmulator, open_emulator_link
from finrocket_sim.rig.limiter import CommandLimiter
from finrocket_sim.rig.link import FinrocketCodecV1, SerialTransport, close_pty_pair, open_pty_pair
from finrocket_sim.rig.model_bank import ModelBank, replay_inputs, replay_models
from finrocket_sim.rig.protocol import WATCHDOG_S, CommandFlags, TelemetryStatus
from finrocket_sim.rig.schedule import CommandSchedule, paper_step_schedule, resolve_schedule

posix_only = pytest.mark.skipif(os.name != "posix", reason="the pty link is POSIX only")
REPO = Path(__file__).resolve().parents[2]
NEUTRAL = int(CommandFlags.NEUTRAL)
STARTUP_S = 120.0  # first line of the emulator; imports are slow on a loaded machine
# On a loaded CI machine either process can be descheduled for a while: the tests widen
# the host's telemetry timeout and, where the rig watchdog is not what they test, do not
# end the run on it (the emulator's watchdog would trip if *it* was starved for 0.25 s).
ROBUST = {"telemetry_timeout_s": 1.0, "rig_watchdog_fault": False}
ROBUST_ARGS = ("--telemetry-timeout", "1.0", "--no-rig-watchdog-fault")


@pytest.fixture(scope="module")
def params():
    return load_preset("paper")


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------
class EmulatorProcess:
    """``python -m finrocket_sim rig emulate ...`` with its stdout collected by a thread."""

    def __init__(self, args: list[str], stderr_path: Path) -> None:
        cmd = [
            sys.executable,
            "-m",
            "finrocket_sim",
            "rig",
            "emulate",
            "--duration",
            "120",
            "--quiet",
            *args,
        ]
        self._err = open(stderr_path, "w")  # closed in stop()
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=self._err, text=True, cwd=REPO
        )
        self.lines: list[str] = []
        self._first = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.record: dict | None = None
        self.returncode: int | None = None

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            self._first.set()
        self._first.set()

    def device(self) -> str:
        if not self._first.wait(STARTUP_S) or not self.lines:
            raise AssertionError(f"emulator printed no device (rc {self.proc.poll()})")
        return self.lines[0]

    def stop(self, wait_s: float = 0.0) -> dict:
        """Wait up to wait_s for it to exit by itself, else SIGTERM; parse the exit record."""
        try:
            self.proc.wait(timeout=wait_s) if wait_s > 0 else None
        except subprocess.TimeoutExpired:
            pass
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.returncode = self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.returncode = self.proc.wait(timeout=30)
        self._reader.join(timeout=10)
        self._err.close()
        for line in reversed(self.lines):
            if line.startswith("{"):
                self.record = json.loads(line)
                break
        return self.record or {}


@contextlib.contextmanager
def emulator_process(tmp_path: Path, *args: str):
    emu = EmulatorProcess(list(args), tmp_path / "emulator.stderr")
    try:
        yield emu
    finally:
        emu.stop()


class EmulatorThread:
    """The emulator in a thread of this process (for the cheaper link tests)."""

    def __init__(self, params, options: EmulatorOptions, link: str = "pty") -> None:
        transport, self.device, datagrams = open_emulator_link(link)
        self.emu = RigEmulator(params, transport, options, datagrams=datagrams, log=lambda s: None)
        self._stop = False
        self.record: dict | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        self.record = self.emu.run(lambda: self._stop)

    def stop(self) -> dict:
        self._stop = True
        self._thread.join(timeout=30)
        assert not self._thread.is_alive()
        return self.record or {}


def _check_log(path: Path, nonlinear: bool = True) -> tuple[dict, dict, dict]:
    """Read a drive log back; return (data, meta, summary) after the common checks."""
    data, meta = read_rig_log(path)
    t = data["t_s"]
    assert t.size > 0 and np.all(np.diff(t) > 0)
    cols = ["linear_theta_deg", "linear_q_deg_s", "delta1_meas_deg", "seq", "flags", *LINK_COLUMNS]
    if nonlinear:
        cols += ["nonlinear_theta_deg", "nonlinear_q_deg_s", "nonlinear_delta1_meas_deg"]
    for col in cols:
        assert col in data, col
    assert ("nonlinear_theta_deg" in data) == nonlinear
    summary = json.loads(summary_path(path).read_text())
    assert summary["rows"] == t.size
    return data, meta, summary


def _last_row_neutral(data: dict) -> None:
    fins = [data[f"delta{i}_cmd_deg"][-1] for i in range(1, 5)]
    assert fins == [0.0, 0.0, 0.0, 0.0]
    assert int(data["cmd_flags"][-1]) & NEUTRAL


def _print_timing(summary: dict, label: str) -> None:
    tm = summary["timing"]
    p, late, w = tm["period_ms"], tm["start_late_ms"], tm["work_ms"]
    print(
        f"\n[{label}] {summary['rows']} cycles at {summary['rate_hz']:g} Hz: period p50 "
        f"{p['p50']:.3f} ms p99 {p['p99']:.3f} ms; start jitter p50 {late['p50']:.3f} ms "
        f"p99 {late['p99']:.3f} ms max {late['max']:.3f} ms; missed deadlines "
        f"{tm['missed_deadlines']}; work p99 {w['p99']:.3f} ms"
    )


# ---------------------------------------------------------------------------------------
# units: schedules, limits, models
# ---------------------------------------------------------------------------------------
def test_paper_step_schedules() -> None:
    s = paper_step_schedule("pitch", hold_s=2.0)
    assert s.duration_s == 2.0
    np.testing.assert_allclose(np.degrees(s.command_at(0.5)), [8, 0, -8, 0])
    s = paper_step_schedule("roll", t_step=1.0)
    assert s.duration_s == pytest.approx(14.0)
    np.testing.assert_array_equal(s.command_at(0.5), np.zeros(4))
    np.testing.assert_allclose(np.degrees(s.command_at(1.0)), [-20] * 4)
    assert resolve_schedule("paper:yaw").name == "paper:yaw"
    with pytest.raises(DriveConfigError, match="pitch"):
        resolve_schedule("paper:sideways")


def test_schedule_from_scenario_file() -> None:
    pytest.importorskip("finrocket_sim.runs.scenario")
    path = REPO / "scenarios" / "paper_pitch_step.yaml"
    if not path.is_file():
        pytest.skip("no scenarios/paper_pitch_step.yaml")
    s = resolve_schedule(str(path))
    assert s.duration_s == pytest.approx(13.0)
    np.testing.assert_allclose(np.degrees(s.command_at(1.0)), [8, 0, -8, 0], atol=1e-12)
    from finrocket_sim.runs.scenario import load_scenario

    assert s.params is not None and s.config == load_scenario(path).config
    with pytest.raises(DriveConfigError):
        resolve_schedule(str(REPO / "scenarios" / "no_such_file.yaml"))


def test_a_command_within_the_slew_limit_is_sent_exactly_and_not_counted() -> None:
    lim = CommandLimiter(math.radians(35), math.radians(600), 0.005)  # 3 deg per cycle
    t = np.arange(400) * 0.005
    # a 2 Hz sine of 10 deg moves at most 126 deg/s, 0.63 deg per cycle: never limited
    asked = np.radians(10) * np.sin(2 * np.pi * 2 * t)[:, None] * np.array([1, -0.3, 0.7, 0.1])
    sent = np.array([lim(u) for u in asked])
    np.testing.assert_array_equal(sent, asked)  # the same bits: rounding is no limit
    assert lim.slewed == 0 and lim.clipped == 0


def test_command_limiter_clips_and_slews() -> None:
    lim = CommandLimiter(math.radians(35), math.radians(600), 0.005)  # 3 deg per cycle
    out = [np.degrees(lim(np.radians([8, 0, -40, 1]))) for _ in range(4)]
    np.testing.assert_allclose(out[0], [3, 0, -3, 1])
    np.testing.assert_allclose(out[1], [6, 0, -6, 1])
    np.testing.assert_allclose(out[2], [8, 0, -9, 1])
    np.testing.assert_allclose(out[3], [8, 0, -12, 1])
    for _ in range(20):
        last = np.degrees(lim(np.radians([8, 0, -40, 1])))
    np.testing.assert_allclose(last, [8, 0, -35, 1])  # clipped to the deflection range
    # all 24 calls asked for -40 deg, beyond the 35 deg range: each one clipped; the third
    # fin needs 11 calls of 3 deg to reach -33 deg (the 12th moves 2 deg): 11 slewed
    assert lim.clipped == 24 and lim.slewed == 11
    np.testing.assert_array_equal(lim.neutral(), np.zeros(4))
    for bad in ([math.nan, 0, 0, 0], [0, 0, 0]):
        with pytest.raises(ValueError):
            lim(np.array(bad))
    with pytest.raises(DriveConfigError):
        CommandLimiter(math.radians(120), 1.0, 0.005)


def test_model_bank_linear_is_the_zoh_model(params) -> None:
    """On an even 5 ms grid the bank's linear model is LinearModel.discrete(0.005)."""

    bank = ModelBank(params, nonlinear_config=None)
    d = linear_model(params).discrete(0.005)
    u = np.radians([8.0, 0.0, -8.0, 0.0])
    x = np.zeros(12)
    bank.set_input(u)
    for k in range(1, 201):
        bank.advance_to(k * 0.005)
        x = d.A @ x + d.B @ u
    np.testing.assert_allclose(bank.x, x, rtol=1e-9, atol=1e-12)
    out = dict(zip(bank.columns(), bank.outputs(), strict=True))
    assert out["linear_theta_deg"] == pytest.approx(math.degrees(x[7]))
    assert out["linear_q_deg_s"] == pytest.approx(math.degrees(x[10]))


def test_replay_inputs_and_open_link_errors() -> None:
    data = {
        "t_s": np.array([0.0, 0.005]),
        **{f"delta{i}_cmd_deg": np.array([0.0, 9.0 * i]) for i in range(1, 5)},
    }
    t, fins = replay_inputs(data)
    np.testing.assert_array_equal(t, [0.0, 0.005])
    np.testing.assert_allclose(np.degrees(fins[1]), [9, 18, 27, 36])
    for bad in ("udp://127.0.0.1", "udp://:5", "udp://h:0", "udp://h:x"):
        with pytest.raises(DriveConfigError):
            open_link(bad)


def test_drive_refuses_an_existing_log(tmp_path) -> None:
    log = tmp_path / "run.csv"
    log.write_text("keep me\n")
    with pytest.raises(DriveConfigError, match="exists"):
        drive(paper_step_schedule("pitch", hold_s=1.0), "/dev/null", log)
    assert log.read_text() == "keep me\n"


# ---------------------------------------------------------------------------------------
# end to end over a pty, emulator as a subprocess
# ---------------------------------------------------------------------------------------
@posix_only
def test_drive_paper_pitch_against_emulator(tmp_path, params, record_property) -> None:
    log = tmp_path / "pitch.csv"
    lines: list[str] = []
    with emulator_process(tmp_path, "--config", "rig", "--seed", "3") as emu:
        result = drive(
            paper_step_schedule("pitch", hold_s=2.0),
            emu.device(),
            log,
            params=params,
            options=DriveOptions(rate_hz=200.0, seed=5, **ROBUST),
            out=lines.append,
        )
        rec = emu.stop()
    assert result.outcome == "completed" and result.rows > 0
    data, meta, summary = _check_log(log)
    assert data["t_s"].size == result.rows == summary["cycles"]
    assert data["t_s"][0] >= 0.0 and data["t_s"][-1] >= 2.0
    assert meta["synthetic"] is True and meta["scenario"] == "paper:pitch"
    assert meta["rig_id"] == "finrocket-sim emulator"
    # every row is one cycle: models and rig answered all along
    assert np.all(data["flags"] & int(TelemetryStatus.EMULATED))
    mid = data["t_s"] > 1.0
    assert np.all(data["delta1_cmd_deg"][mid & (data["t_s"] < 2.0)] == 8.0)
    for col in ("theta_deg", "linear_theta_deg", "nonlinear_theta_deg"):
        assert np.all(np.isfinite(data[col]))
        assert data[col][mid].mean() < -2.0, col  # pitch responds against the input
    # the rig applied our commands: its cmd_seq echo follows ours
    assert data["rig_cmd_seq"][-1] > 0
    # normal end: NEUTRAL, on the wire and in the last row
    _last_row_neutral(data)
    assert summary["commands"]["neutral_sent"] >= 1
    assert emu.returncode == 143 and rec["reason"] == "signal"  # 128 + SIGTERM
    assert rec["last_command"]["neutral"] is True
    assert rec["last_command"]["fins_deg"] == [0.0, 0.0, 0.0, 0.0]
    assert rec["counts"]["commands_applied"] >= result.rows - 1
    # the models' columns are reproducible from the log alone (replay)
    t, fins = replay_inputs(data)
    again = replay_models(
        t,
        fins,
        params,
        nonlinear_config=meta["nonlinear_config"],
        seed=int(meta["model_seed"]),
        air_speed_m_s=float(meta["model_air_speed_m_s"]),
    )
    for col, v in again.items():
        np.testing.assert_array_equal(v, data[col], err_msg=col)
    # ... and `rig replay` turns the log into the comparison report, the log as reference

    assert main(["rig", "replay", str(log), "--out", str(tmp_path / "replay"),
                 "--no-plots"]) == 0
    table = json.loads((tmp_path / "replay" / "table.json").read_text())
    assert table["synthetic"] is True and table["reference"]["kind"] == "rig-log"
    models = table["axes"]["pitch"]["models"]
    assert set(models) == {"linear", "nonlinear"}
    assert all(np.isfinite(m["nrmse_fit_pct"]) for m in models.values())
    # timing: reported, not asserted
    _print_timing(summary, "pty 200 Hz")
    record_property("rig_drive_timing", json.dumps(summary["timing"]))
    assert any("start jitter" in s for s in lines)


@posix_only
def test_sigint_stops_the_emulator_after_its_exit_record(tmp_path, params) -> None:
    """Ctrl-C (SIGINT) on ``rig emulate``: the exit record printed and written to
    --record, then exit code 130 (SIGTERM's 143: the test above)."""
    record = tmp_path / "record.json"
    with emulator_process(tmp_path, "--config", "ideal", "--record", str(record)) as emu:
        result = drive(
            paper_step_schedule("pitch", hold_s=0.5),
            emu.device(),
            tmp_path / "pitch.csv",
            params=params,
            options=DriveOptions(nonlinear_config=None, **ROBUST),
            out=lambda s: None,
        )
        emu.proc.send_signal(signal.SIGINT)
        rec = emu.stop(wait_s=30)  # it exits by itself: stop() sends no SIGTERM
    assert result.outcome == "completed"
    assert emu.returncode == 130 and rec["reason"] == "signal"  # 128 + SIGINT
    assert json.loads(record.read_text()) == rec
    assert rec["last_command"]["neutral"] is True
    assert rec["counts"]["commands_applied"] >= result.rows - 1


# ---------------------------------------------------------------------------------------
# faults
# ---------------------------------------------------------------------------------------
def _cli_drive(tmp_path: Path, device: str, *extra: str) -> tuple[int, Path]:

    log = tmp_path / "fault.csv"
    rc = main(
        [
            "rig",
            "drive",
            "paper:pitch",
            "--device",
            device,
            "--log",
            str(log),
            "--duration",
            "6",
            "--quiet",
            *ROBUST_ARGS,
            *extra,
        ]
    )
    return rc, log


@posix_only
def test_disconnect_mid_run(tmp_path, capsys) -> None:
    with emulator_process(tmp_path, "--config", "ideal", "--disconnect-after", "1") as emu:
        rc, log = _cli_drive(tmp_path, emu.device())
        rec = emu.stop(wait_s=30.0)  # it exits by itself after the disconnect
    assert rc == 1
    assert "link lost" in capsys.readouterr().err
    data, _, summary = _check_log(log)
    assert 0.9 < data["t_s"][-1] < 5.0  # rows up to the fault, not the full 6 s
    _last_row_neutral(data)
    assert int(data["cmd_flags"][-1]) & NOT_SENT  # a dead link cannot carry it
    assert summary["outcome"] == "fault" and summary["commands"]["neutral_sent"] == 0
    assert rec["reason"] == "disconnect" and emu.returncode == 0


@posix_only
@pytest.mark.parametrize(
    "fault, message",
    [
        (("--corrupt", "1.0", "--corrupt-after", "1"), "bad frames among the last"),
        (("--garbage-after", "1"), "garbage bytes"),
        (("--stall-imu-after", "1"), "IMU stalled"),
    ],
    ids=["corrupt", "garbage", "stall"],
)
def test_link_faults_end_with_neutral(tmp_path, capsys, fault, message) -> None:
    with emulator_process(tmp_path, "--config", "ideal", *fault) as emu:
        rc, log = _cli_drive(tmp_path, emu.device(), "--no-nonlinear")
        time.sleep(0.1)
        rec = emu.stop()
    assert rc == 1
    assert message in capsys.readouterr().err
    data, _, summary = _check_log(log, nonlinear=False)
    assert 0.9 < data["t_s"][-1] < 5.0
    _last_row_neutral(data)
    assert not int(data["cmd_flags"][-1]) & NOT_SENT
    assert summary["outcome"] == "fault" and summary["commands"]["neutral_sent"] >= 1
    # the link still carried commands: the rig's last one is NEUTRAL with zero fins
    assert rec["last_command"]["neutral"] is True
    assert rec["last_command"]["fins_deg"] == [0.0, 0.0, 0.0, 0.0]
    assert rec["fins_cmd_deg"] == [0.0, 0.0, 0.0, 0.0]


# ---------------------------------------------------------------------------------------
# cheaper link tests: the emulator in a thread
# ---------------------------------------------------------------------------------------
def test_drive_over_udp(tmp_path, params) -> None:
    emu = EmulatorThread(
        params,
        EmulatorOptions(config="ideal", latency_s=0.002, jitter_s=0.002, drop=0.02),
        link="udp",
    )
    try:
        assert emu.device.startswith("udp://127.0.0.1:")
        result = drive(
            paper_step_schedule("yaw", hold_s=1.0),
            emu.device,
            tmp_path / "udp.csv",
            params=params,
            options=DriveOptions(nonlinear_config=None, **ROBUST),
            out=lambda s: None,
        )
    finally:
        rec = emu.stop()
    assert result.outcome == "completed"
    data, _, summary = _check_log(tmp_path / "udp.csv", nonlinear=False)
    assert data["t_s"].size == result.rows and data["t_s"][-1] >= 1.0
    assert data["linear_psi_deg"][data["t_s"] > 0.5].mean() < -1.0
    _last_row_neutral(data)
    assert rec["last_command"]["neutral"] is True
    assert summary["telemetry"]["frames"] > 0


def test_a_second_udp_session_is_not_taken_for_stale_commands(tmp_path, params) -> None:
    """Two drives, one after the other, against one UDP rig: the second host's counter
    starts at 0 again, below the first session's last COMMAND; its HELLO starts a new
    session, so none of its COMMANDs is dropped as stale and its step is flown."""
    emu = EmulatorThread(params, EmulatorOptions(config="ideal"), link="udp")
    try:
        for k in range(2):
            result = drive(paper_step_schedule("yaw", hold_s=1.0), emu.device,
                           tmp_path / f"udp_{k}.csv", params=params,
                           options=DriveOptions(nonlinear_config=None, **ROBUST),
                           out=lambda s: None)
            assert result.outcome == "completed"
    finally:
        rec = emu.stop()
    assert rec["counts"]["hellos"] >= 2
    assert rec["counts"]["commands_stale"] == 0  # no latency or jitter: nothing reorders
    data, _, _ = _check_log(tmp_path / "udp_1.csv", nonlinear=False)
    assert data["linear_psi_deg"][data["t_s"] > 0.5].mean() < -1.0
    assert rec["last_command"]["neutral"] is True


class _SilentUdp:
    """A datagram link that carries nothing, with the rig side's count of host peers."""

    peers = 1

    def write(self, data: bytes) -> None:
        pass

    def read(self, timeout_s: float) -> bytes:
        return b""

    def close(self) -> None:
        pass


def test_only_a_new_udp_host_resets_the_stale_command_reference(params) -> None:
    """A late copy of the serving host's HELLO leaves the ordering alone (an older COMMAND
    after it is still stale); a HELLO from a new host address starts its counter anew."""
    codec, link = FinrocketCodecV1(), _SilentUdp()
    emu = RigEmulator(params, link, EmulatorOptions(config="ideal"), datagrams=True,
                      log=lambda s: None)
    emu._boot = 0.0  # booted at t = 0; frames are handed in below instead of by run()

    def arrives(frame: bytes, t: float) -> None:
        emu._receive(frame, t)
        emu._apply_due(t)

    arrives(codec.encode_hello(0), 0.00)
    arrives(codec.encode_command(5, [1.0, 0.0, -1.0, 0.0]), 0.01)
    arrives(codec.encode_hello(1), 0.02)  # the host's retried HELLO, delivered late
    arrives(codec.encode_command(4, [2.0, 0.0, -2.0, 0.0]), 0.03)  # older than 5
    assert emu.counts["commands_stale"] == 1
    link.peers = 2  # another host process, on another port
    arrives(codec.encode_hello(0), 0.04)
    arrives(codec.encode_command(0, [3.0, 0.0, -3.0, 0.0]), 0.05)
    assert emu.counts["commands_stale"] == 1
    assert emu.counts["commands_applied"] == 2
    assert emu.last_command["fins_deg"] == [3.0, 0.0, -3.0, 0.0]


@posix_only
def test_ctrl_c_commands_neutral_and_closes_the_log(tmp_path, params) -> None:
    step = paper_step_schedule("pitch", hold_s=10.0)

    def command_at(t: float) -> np.ndarray:
        if t > 0.5:
            raise KeyboardInterrupt  # as if Ctrl-C arrived in the middle of a cycle
        return step.command_at(t)

    emu = EmulatorThread(params, EmulatorOptions(config="ideal"))
    log = tmp_path / "ctrl_c.csv"
    try:
        with pytest.raises(KeyboardInterrupt):
            drive(
                CommandSchedule("interrupted", 10.0, command_at),
                emu.device,
                log,
                params=params,
                options=DriveOptions(nonlinear_config=None, **ROBUST),
                out=lambda s: None,
            )
        time.sleep(0.1)
    finally:
        rec = emu.stop()
    data, _, summary = _check_log(log, nonlinear=False)
    assert summary["outcome"] == "interrupted"
    assert 0.5 < data["t_s"][-1] < 5.0
    _last_row_neutral(data)
    assert rec["last_command"]["neutral"] is True


@posix_only
def test_rig_watchdog_centres_the_fins_when_commands_stop(params) -> None:
    """The emulator's own watchdog: no COMMAND for WATCHDOG_S -> fins 0, WATCHDOG flag."""

    emu = EmulatorThread(params, EmulatorOptions(config="ideal", stream_from_boot=True))
    codec = FinrocketCodecV1()
    host = SerialTransport(emu.device)
    try:
        frames = []

        def pump(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                frames.extend(
                    f
                    for f in codec.feed(host.read(0.01))
                    if f.message.__class__.__name__ == "Telemetry"
                )

        pump(0.1)
        assert frames and frames[-1].message.status & TelemetryStatus.WATCHDOG  # from boot
        for seq in range(1, 41):  # 0.4 s of commands at 100 Hz
            host.write(codec.encode_command(seq, [10.0, 0.0, -10.0, 0.0]))
            pump(0.01)
        tel = frames[-1].message
        assert not tel.status & TelemetryStatus.WATCHDOG and tel.cmd_seq > 0
        assert tel.fins_meas_deg[0] == pytest.approx(10.0, abs=1e-4)
        frames.clear()
        pump(WATCHDOG_S + 0.3)  # commands stop
        tel = frames[-1].message
        assert tel.status & TelemetryStatus.WATCHDOG
        assert tel.fins_meas_deg == (0.0, 0.0, 0.0, 0.0)
    finally:
        host.close()
        rec = emu.stop()
    assert rec["counts"]["watchdog_trips"] == 1


@posix_only
def test_silent_rig_is_a_fault_before_any_log(tmp_path) -> None:
    """Nobody answers HELLO: RigFault (exit 1 in the CLI), and no log is left behind."""

    master, path = open_pty_pair()
    log = tmp_path / "never.csv"
    try:
        with pytest.raises(RigFault, match="no ACK"):
            drive(
                paper_step_schedule("pitch", hold_s=1.0),
                path,
                log,
                options=DriveOptions(hello_tries=2, nonlinear_config=None),
                out=lambda s: None,
            )
    finally:
        close_pty_pair(master)
    assert not log.exists()


def test_no_handshake_with_a_rig_that_streams_from_boot(tmp_path, params) -> None:
    """--no-handshake: HEARTBEATs make a UDP rig find the host; then the usual run."""
    emu = EmulatorThread(params, EmulatorOptions(config="ideal", stream_from_boot=True), link="udp")
    try:
        result = drive(
            paper_step_schedule("roll", hold_s=0.5),
            emu.device,
            tmp_path / "nohello.csv",
            params=params,
            options=DriveOptions(handshake=False, nonlinear_config=None, rig_id="bench", **ROBUST),
            out=lambda s: None,
        )
    finally:
        rec = emu.stop()
    data, meta, _ = _check_log(tmp_path / "nohello.csv", nonlinear=False)
    assert result.outcome == "completed" and meta["rig_id"] == "bench"
    assert rec["counts"]["hellos"] == 0 and rec["counts"]["heartbeats"] >= 1
    assert abs(data["linear_p_deg_s"][-1]) > 100.0  # -20 deg of roll input spins it up
    _last_row_neutral(data)


@posix_only
def test_unknown_device_is_a_user_error(tmp_path, capsys) -> None:

    rc = main(
        [
            "rig",
            "drive",
            "paper:pitch",
            "--device",
            str(tmp_path / "ttyNONE"),
            "--log",
            str(tmp_path / "x.csv"),
        ]
    )
    assert rc == 2 and "no such device" in capsys.readouterr().err
    rc = main(["rig", "drive", "paper:nothing", "--device", "udp://127.0.0.1:9"])
    assert rc == 2
    rc = main(
        [
            "rig",
            "drive",
            "paper:pitch",
            "--device",
            "udp://127.0.0.1",
            "--log",
            str(tmp_path / "y.csv"),
        ]
    )
    assert rc == 2 and "udp://HOST:PORT" in capsys.readouterr().err
    assert not (tmp_path / "y.csv").exists()
    rc = main(["rig", "emulate", "--drop", "2"])
    assert rc == 2


@posix_only
def test_sigterm_stops_the_cli_drive_cleanly(tmp_path, params) -> None:
    """SIGTERM (like Ctrl-C) -> NEUTRAL, the log closed and readable, exit code 130."""

    emu = EmulatorThread(params, EmulatorOptions(config="ideal"))
    log = tmp_path / "term.csv"
    drv = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "finrocket_sim",
            "rig",
            "drive",
            "paper:pitch",
            "--device",
            emu.device,
            "--log",
            str(log),
            "--no-nonlinear",
            "--quiet",
            *ROBUST_ARGS,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=REPO,
    )
    try:
        end = time.monotonic() + STARTUP_S
        while time.monotonic() < end and drv.poll() is None:
            if log.exists() and log.read_text().count("\n") > 150:
                break
            time.sleep(0.05)
        assert drv.poll() is None, drv.communicate()[0]
        drv.send_signal(signal.SIGTERM)
        out, _ = drv.communicate(timeout=60)
    finally:
        if drv.poll() is None:
            drv.kill()
            drv.wait(timeout=30)
        rec = emu.stop()
    assert drv.returncode == 130, out
    assert "interrupted" in out
    data, _, summary = _check_log(log, nonlinear=False)
    assert summary["outcome"] == "interrupted"
    _last_row_neutral(data)
    assert rec["last_command"]["neutral"] is True


@posix_only
def test_a_rig_that_never_applies_commands_is_a_fault(tmp_path, params) -> None:
    """Every COMMAND lost on the way to the rig: its WATCHDOG flag never clears -> fault."""
    emu = EmulatorThread(params, EmulatorOptions(config="ideal", corrupt_commands=1.0))
    log = tmp_path / "deaf.csv"
    try:
        with pytest.raises(RigFault, match="has not applied any COMMAND") as info:
            drive(
                paper_step_schedule("pitch", hold_s=5.0),
                emu.device,
                log,
                params=params,
                options=DriveOptions(nonlinear_config=None, telemetry_timeout_s=1.0),
                out=lambda s: None,
            )
    finally:
        rec = emu.stop()
    assert info.value.result is not None and info.value.result.summary["outcome"] == "fault"
    data, _, _ = _check_log(log, nonlinear=False)
    assert 0.9 < data["t_s"][-1] < 4.0
    _last_row_neutral(data)
    assert rec["counts"]["commands_applied"] == 0 and rec["watchdog_active"] is True
    assert np.all(data["flags"] & int(TelemetryStatus.WATCHDOG))


# ---------------------------------------------------------------------------------------
# the loop's clock
# ---------------------------------------------------------------------------------------
def test_wait_until_does_deferred_work_only_where_it_fits() -> None:
    from finrocket_sim.rig.drive.clock import SPIN_S, WorkCost, wait_until

    done: list[float] = []
    waits: list[float] = []

    def work() -> bool:
        done.append(time.monotonic())
        return len(done) < 3  # three units queued

    deadline = time.monotonic() + 0.05
    wait_until(deadline, waits.append, work, WorkCost(first_guess_s=1e-4))
    assert time.monotonic() >= deadline  # never early
    assert len(done) == 3 and all(t < deadline - SPIN_S for t in done)
    # a unit that would not end before the deadline is not started: the loop waits
    done.clear()
    deadline = time.monotonic() + 0.01
    wait_until(deadline, lambda s: time.sleep(s), work, WorkCost(first_guess_s=1.0))
    assert done == [] and time.monotonic() >= deadline


def test_work_cost_is_not_held_back_by_one_slow_unit() -> None:
    from finrocket_sim.rig.drive.clock import WorkCost

    c = WorkCost(first_guess_s=1e-3, margin=1.5)
    assert c.bound_s == 1e-3  # nothing measured yet: the guess
    c.add(0.5)  # a first call that imports something
    for _ in range(20):
        c.add(1e-4)
    assert c.bound_s == pytest.approx(1.5e-4)  # the 90th percentile, not the maximum


def test_realtime_scheduling_is_restored_or_refused_with_a_reason() -> None:
    from finrocket_sim.rig.drive.clock import realtime

    before = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    with realtime(True) as granted:
        assert granted.startswith("SCHED_FIFO") or granted.startswith("refused")
    if before is not None:
        assert os.sched_getscheduler(0) == before
    with realtime(False) as granted:
        assert granted == "not requested"


def test_blas_runs_on_one_thread_in_the_loop_and_as_before_after() -> None:
    from finrocket_sim.rig.drive.clock import _blas_libraries, single_threaded_blas

    libs = _blas_libraries()
    before = [get() for get, _ in libs]
    with single_threaded_blas():
        assert all(get() == 1 for get, _ in libs)
        np.linalg.solve(np.eye(64) * 2.0, np.ones(64))  # still computes
    assert [get() for get, _ in libs] == before
