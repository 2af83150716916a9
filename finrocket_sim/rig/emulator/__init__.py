"""``rig emulate``: a software rig, the nonlinear simulator behind the rig protocol.

``finrocket-sim rig emulate`` (`finrocket_sim.cli.rig_emulate`) runs
:class:`~finrocket_sim.nonlinear.batch.RigBatch` (one rig, ``rig`` configuration by
default) in real time behind the finrocket protocol v1 (``PROTOCOL.md``) on a pty or UDP,
so a user can dry-run ``rig drive`` without hardware and the tests can exercise the host
adapter over a real serial device.  It behaves like the firmware:

* it answers every HELLO with an ACK and, after the first ACK, streams TELEMETRY
  (with the ``EMULATED`` flag) at its own rate (default 200 Hz), advancing the
  physics with the wall clock;
* it applies each valid COMMAND as soon as it has received it (the physics is
  first brought up to that instant), clips it to the preset's deflection range
  (``SATURATED``) and honours ``NEUTRAL``; over UDP it ignores commands whose
  sequence number is not newer than the last one this host sent;
* it implements the rig-side watchdog of ``PROTOCOL.md`` section 6: without a
  valid COMMAND for ``WATCHDOG_S`` = 0.25 s (and from boot) the fins are
  commanded to 0 deg and every TELEMETRY frame carries ``WATCHDOG``.

Faults can be injected (all off by default; times count from the first valid COMMAND,
i.e. the host's start, so they do not depend on how long the host took to start up):
latency and jitter (one way, both directions, order preserved), dropped and corrupted
outgoing frames, corrupted incoming commands, garbage instead of frames, a disconnect
(the pty master is closed: the host's reads fail; over UDP the socket is closed: the
host sees silence) and an IMU stall (no more TELEMETRY, commands still applied); and the
rig's own faults: ``IMU_FAULT`` or ``SERVO_FAULT`` raised from a given time, a clock that
jumps back, a frozen TELEMETRY stream and replayed old frames.  It can stream from boot,
without a handshake (``stream_from_boot``).  The pty link is POSIX only (``os.openpty``);
the UDP link is portable.

=============  ============================================================================
``options``    the settings (:class:`EmulatorOptions`) and the ident of the ACK
``physics``    the simulated rig in wall-clock time, its servo command and its watchdog
``firmware``   the protocol state machine: HELLO/ACK, COMMAND, HEARTBEAT, TELEMETRY flags,
               the rig's own faults
``faults``     the injected link faults and the delay lines both ways
``run``        :class:`RigEmulator`: the parts wired together, the real-time loop, the
               exit record
``rig_end``    the rig end of the link, pty or UDP (:func:`open_emulator_link`)
=============  ============================================================================

The names below are imported on first use.
"""

from finrocket_sim.core.lazy import lazy_exports

_EXPORTS = {
    "EMULATOR_IDENT": "finrocket_sim.rig.emulator.options",
    "EmulatorOptions": "finrocket_sim.rig.emulator.options",
    "RigEmulator": "finrocket_sim.rig.emulator.run",
    "open_emulator_link": "finrocket_sim.rig.emulator.rig_end",
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_exports(__name__, globals(), _EXPORTS)
