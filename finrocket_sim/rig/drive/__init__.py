"""``rig drive``: a schedule on the rig in real time, the models alongside, a log of it.

The public face is :func:`drive` with its :class:`DriveOptions`; the modules:

=================  =========================================================================
``run``            :func:`drive`: the checks, the link, the models, the handshake and the
                   log, then the cycles; how a run ends (:class:`RigFault`,
                   :class:`DriveResult`, the summary)
``cycles``         one run's cycles: the real-time loop, the log rows it queues and writes
                   between cycles, and the stop cycle that commands NEUTRAL
``clock``          the loop's clock: deadlines, SCHED_FIFO, one BLAS thread, a quiet GC
``options``        the settings (:class:`DriveOptions`), their checks, the error a bad one
                   raises (:class:`DriveConfigError`)
``host_link``      the host's end of the link: handshake, the run's start, commands out,
                   telemetry in, the checks that end a run (:class:`DriveFault`)
``checks``         the per-frame rules of those checks: the bad-frame window, the rig
                   clock (back, replayed, frozen, late)
``log``            a drive log's columns, metadata and rows
``summary``        the run's timing and link statistics (``LOG.summary.json``)
``closed_loop``    a scenario's controller in the loop, the models flying their own copies
=================  =========================================================================

The names below are imported on first use, so that importing one light module of the
sub-package (the options, say, for the schedule reader) does not load the loop, numpy and
the log writer with it.
"""

from finrocket_sim.core.lazy import lazy_exports

_EXPORTS = {
    "DriveResult": "finrocket_sim.rig.drive.run",
    "RigFault": "finrocket_sim.rig.drive.run",
    "drive": "finrocket_sim.rig.drive.run",
    "DriveConfigError": "finrocket_sim.rig.drive.options",
    "DriveOptions": "finrocket_sim.rig.drive.options",
    "DriveFault": "finrocket_sim.rig.drive.host_link",
    "HostLink": "finrocket_sim.rig.drive.host_link",
    "LinkSnapshot": "finrocket_sim.rig.drive.host_link",
    "open_link": "finrocket_sim.rig.drive.host_link",
    "LINK_COLUMNS": "finrocket_sim.rig.drive.log",
    "NOT_SENT": "finrocket_sim.rig.drive.log",
    "SUMMARY_FORMAT": "finrocket_sim.rig.drive.summary",
    "summary_path": "finrocket_sim.rig.drive.summary",
    "ClosedLoopBank": "finrocket_sim.rig.drive.closed_loop",
    "RigLoop": "finrocket_sim.rig.drive.closed_loop",
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_exports(__name__, globals(), _EXPORTS)
