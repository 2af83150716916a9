"""``finrocket-sim rig emulate``: the software rig (`finrocket_sim.rig.emulator`) on a
pseudo-terminal or UDP, for dry runs of ``rig drive`` without hardware.

Output: the first line on stdout is the device to open (a pty slave path such as
``/dev/pts/7``, or ``udp://127.0.0.1:PORT``), flushed at once; human messages go to
stderr. On exit (``--duration``, SIGTERM, SIGINT, an injected disconnect) it prints one
JSON line on stdout, the exit record (`RigEmulator.record`; also written to ``--record
FILE``), and exits 0; 130 after SIGINT and 143 after SIGTERM (128 + the signal, as every
command); 1 (`CheckFailed`) if the physics diverged or the link failed unexpectedly; 2 for
a bad option, preset or codec. The pty link is POSIX only.
"""

from __future__ import annotations

import signal
import sys

from finrocket_sim.cli.common import SEED_MAX, check_range, in_range, with_examples, writable_file
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import CheckFailed, UserError
from finrocket_sim.core.names import CONFIGS
from finrocket_sim.core.outputs import replace_file, staging_file

#: option -> (lowest, highest, unit): EmulatorOptions.validate's ranges, checked here with
#: the option's own name and unit before anything starts (a time: 0 to one day)
RANGES = {"rate": (1, 5000, "Hz"), "latency_ms": (0, 10_000, "ms"),
          "jitter_ms": (0, 10_000, "ms"), "drop": (0, 1, ""), "corrupt": (0, 1, ""),
          "corrupt_commands": (0, 1, ""), "corrupt_after": (0, 86_400, "s"),
          "garbage_after": (0, 86_400, "s"), "disconnect_after": (0, 86_400, "s"),
          "stall_imu_after": (0, 86_400, "s"), "imu_fault_after": (0, 86_400, "s"),
          "servo_fault_after": (0, 86_400, "s"), "clock_back_after": (0, 86_400, "s"),
          "freeze_telemetry_after": (0, 86_400, "s"), "replay_after": (0, 86_400, "s"),
          "duration": (0, 86_400, "s")}


def register(subparsers):
    sp = subparsers.add_parser(
        "emulate",
        help="software rig on a pseudo-terminal (or UDP) for dry runs",
        description="Run the nonlinear rig in real time behind the rig protocol; the first "
        "line on stdout is the device to pass to 'rig drive --device'. "
        "The pty link is POSIX only.",
    )
    sp.add_argument("--link", choices=("pty", "udp"), default="pty",
                    help="pseudo-terminal (POSIX, default) or UDP")
    sp.add_argument("--host", default="127.0.0.1", help="UDP address to bind")
    sp.add_argument("--port", type=in_range(0, 65535, integer=True), default=0,
                    help="UDP port to bind (1 to 65535; 0, the default: any free port)")
    sp.add_argument("--config", choices=CONFIGS, default="rig",
                    help="simulator configuration (default rig)")
    sp.add_argument("--preset", default="paper", help="preset name or .yaml path")
    # the ranges of EmulatorOptions.validate, checked here before anything starts
    sp.add_argument("--rate", type=float, default=200.0,
                    help="TELEMETRY rate, Hz (1 to 5000, default 200; at most one frame "
                         "per physics step)")
    sp.add_argument("--latency-ms", type=float, default=0.0,
                    help="one-way delay, ms (0 to 10000)")
    sp.add_argument("--jitter-ms", type=float, default=0.0,
                    help="extra one-way delay, uniform 0..X ms (X from 0 to 10000)")
    sp.add_argument("--drop", type=float, default=0.0,
                    help="probability that an outgoing frame is lost (0 to 1)")
    sp.add_argument("--corrupt", type=float, default=0.0,
                    help="probability that an outgoing frame fails its CRC (0 to 1)")
    sp.add_argument("--corrupt-after", type=float, default=None, metavar="S",
                    help="corrupt only from S s after the first COMMAND")
    sp.add_argument("--corrupt-commands", type=float, default=0.0, metavar="P",
                    help="probability that an incoming COMMAND is treated as corrupted")
    sp.add_argument("--garbage-after", type=float, default=None, metavar="S",
                    help="send random bytes instead of frames from S s after the first "
                         "COMMAND")
    sp.add_argument("--disconnect-after", type=float, default=None, metavar="S",
                    help="close the link S s after the first COMMAND and exit")
    sp.add_argument("--stall-imu-after", type=float, default=None, metavar="S",
                    help="stop TELEMETRY S s after the first COMMAND")
    sp.add_argument("--imu-fault-after", type=float, default=None, metavar="S",
                    help="set IMU_FAULT in every TELEMETRY from S s after the first COMMAND")
    sp.add_argument("--servo-fault-after", type=float, default=None, metavar="S",
                    help="set SERVO_FAULT in every TELEMETRY from S s after the first "
                         "COMMAND")
    sp.add_argument("--clock-back-after", type=float, default=None, metavar="S",
                    help="the rig's clock jumps back by 0.5 s at S s after the first "
                         "COMMAND")
    sp.add_argument("--freeze-telemetry-after", type=float, default=None, metavar="S",
                    help="repeat one TELEMETRY frame from S s after the first COMMAND")
    sp.add_argument("--replay-after", type=float, default=None, metavar="S",
                    help="from S s after the first COMMAND, send the TELEMETRY of the "
                         "second before again, in a loop")
    sp.add_argument("--duration", type=float, default=None, metavar="S",
                    help="exit by itself after S s")
    sp.add_argument("--stream-from-boot", action="store_true",
                    help="stream TELEMETRY before any HELLO")
    sp.add_argument("--seed", type=in_range(0, SEED_MAX, integer=True), default=0,
                    help=f"seed of IMU noise and faults (0 to {SEED_MAX})")
    sp.add_argument("--codec", default="finrocket-v1", help="'finrocket-v1' or module:Class")
    sp.add_argument("--record", default=None, metavar="FILE",
                    help="also write the JSON exit record to FILE")
    sp.add_argument("--quiet", action="store_true", help="no messages on stderr")
    return with_examples(
        sp,
        "finrocket-sim rig emulate",
        "finrocket-sim rig emulate --link udp --port 9000 --drop 0.01 --imu-fault-after 5")


def run(args) -> int:
    """Serve the link until the duration, a signal or a disconnect; SIGINT and SIGTERM
    stop it cleanly (exit record printed and recorded) with exit code 130 / 143, as for
    every command."""
    # the emulator, its protocol and the preset reader: not needed to build the parser
    from finrocket_sim.params import ParamError, load_preset
    from finrocket_sim.rig.emulator import EmulatorOptions, RigEmulator, open_emulator_link
    from finrocket_sim.rig.link.codec import load_codec
    from finrocket_sim.rig.protocol import WATCHDOG_S

    for name, (lo, hi, unit) in RANGES.items():
        check_range(f"--{name.replace('_', '-')}", getattr(args, name), lo, hi, unit=unit)
    if args.record:
        writable_file(args.record, "--record")  # before the link opens, not at the exit
    try:
        options = EmulatorOptions(
            config=args.config, rate_hz=args.rate, latency_s=args.latency_ms / 1e3,
            jitter_s=args.jitter_ms / 1e3, drop=args.drop, corrupt=args.corrupt,
            corrupt_after_s=args.corrupt_after, corrupt_commands=args.corrupt_commands,
            garbage_after_s=args.garbage_after, disconnect_after_s=args.disconnect_after,
            stall_imu_after_s=args.stall_imu_after, imu_fault_after_s=args.imu_fault_after,
            servo_fault_after_s=args.servo_fault_after,
            clock_back_after_s=args.clock_back_after,
            freeze_telemetry_after_s=args.freeze_telemetry_after,
            replay_after_s=args.replay_after, duration_s=args.duration,
            stream_from_boot=args.stream_from_boot, seed=args.seed)
        options.validate()
        codec = load_codec(args.codec)
        params = load_preset(args.preset)
    except (ValueError, ParamError) as exc:
        raise UserError(str(exc)) from exc
    log = (lambda s: None) if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    stop = {"flag": False, "signal": None}

    def _on_signal(signum, _frame):
        stop["flag"], stop["signal"] = True, signum

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        try:
            transport, device, datagrams = open_emulator_link(
                args.link, host=args.host, port=args.port)
        except (OSError, ValueError) as exc:
            raise UserError(f"cannot open the {args.link} link: {exc}") from exc
        emu = RigEmulator(params, transport, options, codec=codec, datagrams=datagrams, log=log)

        def ready() -> None:
            print(device, flush=True)
            log(f"emulator: {options.config!r} rig of preset {params.name!r} on {device}, "
                f"TELEMETRY at {options.rate_hz:g} Hz, watchdog {WATCHDOG_S:g} s")

        rec = emu.run(lambda: stop["flag"], on_ready=ready)
        line = jsonio.dumps(rec)
        print(line, flush=True)
        if args.record:
            tmp = staging_file(args.record)  # never a half-written record under its name
            tmp.write_text(line + "\n", encoding="utf-8")
            replace_file(tmp, args.record)
        c = rec["counts"]
        log(f"emulator: stopped ({rec['reason']}) at rig time {rec['rig_time_s']:.3f} s; "
            f"{c['commands_applied']} commands applied, {c['telemetry_sent']} TELEMETRY "
            f"sent, {c['watchdog_trips']} watchdog trips")
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if rec["reason"] in ("link-down", "diverged"):
        raise CheckFailed(f"the emulator stopped: {rec['reason']}")
    if stop["signal"] is not None:
        return 128 + int(stop["signal"])  # 130 Ctrl-C, 143 SIGTERM
    return 0
