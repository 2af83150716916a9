"""``finrocket-sim rig drive``: a scenario on the rig in real time, with the models alongside.

A closed-loop scenario puts its controller in the real-time loop
(`finrocket_sim.rig.drive.closed_loop`); a non-finite or out-of-range controller output is a
rig fault (exit 1).

Exit codes: 0 completed; 1 a rig fault (the rig's IMU_FAULT or SERVO_FAULT, telemetry out
of range, a rig time that goes back, jumps ahead, is replayed or frozen, IMU stalled, link
lost, bad frames, rig watchdog; the fins were commanded to neutral where the link allowed,
the log and its summary are complete up to the fault); 2 a user mistake (bad scenario,
option, existing log); 130 Ctrl-C or SIGTERM: while driving, SIGTERM is turned into
KeyboardInterrupt so that it takes the same neutral-and-close path as Ctrl-C.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from pathlib import Path

from finrocket_sim.cli.common import AIR_SPEED_M_S, SEED_MAX, in_range, with_examples, writable_file
from finrocket_sim.core.errors import CheckFailed, UserError
from finrocket_sim.core.names import CONFIGS
from finrocket_sim.core.outputs import safe_name
from finrocket_sim.rig.link.device import check_device


def register(subparsers):
    sp = subparsers.add_parser(
        "drive",
        help="run a scenario on the rig in real time and log it",
        description="Send a scenario's fin commands to the rig at a fixed rate, read its IMU, "
        "run the linear and nonlinear models on the same input, log every cycle. A "
        "closed-loop scenario (controller:, references:) runs its controller in the loop on "
        "the rig's telemetry, the models fly their own copies of it.",
    )
    sp.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="scenario YAML file, or paper:pitch / paper:yaw / paper:roll",
    )
    sp.add_argument(
        "--device",
        required=True,
        help="serial port (/dev/ttyACM0, COM3, a pty path) or udp://HOST:PORT",
    )
    sp.add_argument(
        "--log",
        default=None,
        metavar="FILE",
        help="rig log to write (default out/rig-drive/<scenario name>-YYYYmmdd-HHMMSS.csv); "
        "FILE.summary.json and its page FILE.report.html are written beside it",
    )
    sp.add_argument("--overwrite", action="store_true", help="replace an existing log")
    sp.add_argument(
        "--rate",
        # DriveOptions.validate's range: well above 1/WATCHDOG_S = 4 Hz, below what a
        # serial link carries
        type=in_range(16, 2000, unit="Hz"),
        default=200.0,
        metavar="HZ",
        help="control loop rate (16 to 2000 Hz, default 200 Hz)",
    )
    sp.add_argument(
        "--duration",
        type=in_range(0, 86400, lo_open=True, unit="s"),
        default=None,
        metavar="S",
        help="stop after S s (default: the scenario's duration)",
    )
    sp.add_argument(
        "--codec", default="finrocket-v1", help="framing: finrocket-v1 (default) or module:Class"
    )
    sp.add_argument("--baud", type=in_range(50, 16_000_000, integer=True), default=921600,
                    help="serial baud rate (50 to 16000000, default 921600)")
    sp.add_argument(
        "--preset",
        default=None,
        help="preset for limits and models (default: the scenario's, else paper)",
    )
    sp.add_argument(
        "--config",
        choices=CONFIGS,
        default=None,
        help="nonlinear model configuration (default: the scenario's, else ideal)",
    )
    sp.add_argument("--no-nonlinear", action="store_true", help="do not run the nonlinear model")
    sp.add_argument("--no-linear", action="store_true", help="do not run the linear model")
    sp.add_argument(
        "--seed",
        type=in_range(0, SEED_MAX, integer=True),
        default=None,
        help="IMU noise seed of the nonlinear rig model (default: scenario's, 0)",
    )
    sp.add_argument(
        "--air-speed",
        type=in_range(*AIR_SPEED_M_S, lo_open=True, unit="m/s"),
        default=None,
        metavar="M_S",
        help="tunnel air speed for the models and the log (default: scenario's)",
    )
    sp.add_argument(
        "--telemetry-timeout",
        type=in_range(0, 60, lo_open=True, unit="s"),
        default=0.2,
        metavar="S",
        help="fault when no valid TELEMETRY for S s (default 0.2)",
    )
    sp.add_argument(
        "--max-bad-frames",
        type=in_range(1, 10**6, integer=True),
        default=10,
        metavar="N",
        help="fault when N of the last 10 N frames received are bad (default 10)",
    )
    sp.add_argument(
        "--max-deflection-deg",
        type=in_range(0, 90, lo_open=True, unit="deg"),
        default=None,
        help="deflection limit (default: the preset's servo.deflection_range)",
    )
    sp.add_argument(
        "--max-rate-deg-s",
        type=in_range(0, 100_000, lo_open=True, unit="deg/s"),
        default=None,
        help="fin slew limit (default: the preset's servo.rate_limit)",
    )
    sp.add_argument(
        "--no-rig-watchdog-fault",
        action="store_true",
        help="do not end the run when the rig reports its watchdog",
    )
    sp.add_argument(
        "--no-handshake", action="store_true", help="skip HELLO/ACK (a rig that streams from boot)"
    )
    sp.add_argument("--rig-id", default=None, help="log rig_id (default: the rig's ACK ident)")
    sp.add_argument("--quiet", action="store_true", help="no progress lines")
    return with_examples(
        sp,
        "finrocket-sim rig drive scenarios/paper_pitch_step.yaml --device /dev/ttyUSB0",
        "finrocket-sim rig drive scenarios/lqr_pitch_step.yaml --device "
        "udp://127.0.0.1:9000 --rate 200")


def run(args) -> int:
    # the device and an explicit --log are checked first, before the scenario, the models
    # and the engine load: a wrong path fails at once and no byte goes to the rig
    try:
        check_device(args.device)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.log:
        _check_log(Path(args.log), args.overwrite)
    # the drive loop, its models (mujoco, scipy) and the preset reader: not at start-up
    from finrocket_sim.params import ParamError, load_preset
    from finrocket_sim.rig.drive import DriveConfigError, DriveOptions, RigFault, drive
    from finrocket_sim.rig.schedule import resolve_schedule

    try:
        schedule = resolve_schedule(args.scenario)
        params = load_preset(args.preset) if args.preset else schedule.params
        config = None if args.no_nonlinear else (args.config or schedule.config or "ideal")
        seed = args.seed if args.seed is not None else (schedule.seed or 0)
        options = DriveOptions(
            rate_hz=args.rate,
            duration_s=args.duration,
            telemetry_timeout_s=args.telemetry_timeout,
            max_bad_frames=args.max_bad_frames,
            rig_watchdog_fault=not args.no_rig_watchdog_fault,
            handshake=not args.no_handshake,
            max_deflection_rad=(
                math.radians(args.max_deflection_deg)
                if args.max_deflection_deg is not None
                else None
            ),
            max_rate_rad_s=(
                math.radians(args.max_rate_deg_s) if args.max_rate_deg_s is not None else None
            ),
            linear=not args.no_linear,
            nonlinear_config=config,
            seed=seed,
            air_speed_m_s=args.air_speed,
            codec=args.codec,
            baud=args.baud,
            rig_id=args.rig_id,
            overwrite=args.overwrite,
            progress_s=0.0 if args.quiet else 1.0,
        )
        if args.log:
            log = Path(args.log)
        else:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            log = Path("out") / "rig-drive" / f"{safe_name(schedule.name)}-{stamp}.csv"
            _check_log(log, args.overwrite)
    except (DriveConfigError, ParamError) as exc:
        raise UserError(str(exc)) from exc

    def _on_term(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, _on_term)
    try:
        drive(schedule, args.device, log, params=params, options=options)
    except DriveConfigError as exc:
        raise UserError(str(exc)) from exc
    except RigFault as exc:
        raise CheckFailed(f"rig fault: {exc}") from exc
    finally:
        signal.signal(signal.SIGTERM, old)
        _write_page(log)  # a run that ended on a fault or Ctrl-C gets its page too
    return 0


def _write_page(log: Path) -> None:
    """LOG.report.html beside a finished drive's log and summary. A page that cannot be
    built costs the run nothing: one warning line (`finrocket-sim report` builds it)."""
    from finrocket_sim.rig.drive.summary import summary_path

    summary = summary_path(log)
    if not summary.is_file():  # stopped before the loop ran: nothing to show
        return
    from finrocket_sim.report.html import write_drive_page

    try:
        print(f"wrote {write_drive_page(summary)}")
    except Exception as exc:  # noqa: BLE001 - the log matters more than its page
        print(f"finrocket-sim: warning: {log.name}.report.html not written "
              f"({type(exc).__name__}: {exc}); `finrocket-sim report` builds it",
              file=sys.stderr)


def _check_log(log: Path, overwrite: bool) -> None:
    """UserError unless the rig log can be created (before the rig is touched)."""
    writable_file(log, "--log")
    if log.exists() and not overwrite:
        raise UserError(f"--log {log} exists; choose another --log or pass --overwrite")
