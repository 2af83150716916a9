"""What a ``--device`` string may name: a serial port path or ``udp://HOST:PORT``.

Checked without opening anything (opening a USB serial port can reset the board
behind it), so the command line can refuse a wrong device before the run starts.
"""

from __future__ import annotations

import os
import stat

__all__ = ["check_device"]


def check_device(device: str) -> None:
    """Raise ValueError (a usage mistake) for a ``--device`` that cannot be a rig link,
    without opening it (opening a USB serial port can reset the board behind it).

    ``udp://HOST:PORT`` needs a port 1..65535. On POSIX a path must be a character
    device; on Linux one that sysfs places in another class than ``tty`` (``/dev/null``
    and the other memory devices) is refused too. A pseudo-terminal has no sysfs entry
    and is accepted.
    """
    if device.startswith("udp://"):
        host, sep, port = device[len("udp://"):].rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--device {device}: allowed udp://HOST:PORT with a port from 1 "
                             "to 65535 (e.g. udp://127.0.0.1:9000)")
        return
    if os.name != "posix":
        return  # COM3 and friends: only opening them tells
    what = "a serial port path (/dev/ttyACM0, a pty from `rig emulate`) or udp://HOST:PORT"
    try:
        st = os.stat(device)
    except FileNotFoundError:
        raise ValueError(f"--device {device}: no such device; give {what}") from None
    except OSError as exc:
        raise ValueError(f"--device {device}: {exc.strerror}; give {what}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"--device {device} is a directory, not a serial port; give {what}")
    if not stat.S_ISCHR(st.st_mode):
        raise ValueError(f"--device {device} is a regular file (or another non-device), not "
                         f"a serial port; give {what}")
    sysfs = f"/sys/dev/char/{os.major(st.st_rdev)}:{os.minor(st.st_rdev)}/subsystem"
    if os.path.exists(sysfs):
        subsystem = os.path.basename(os.path.realpath(sysfs))
        if subsystem != "tty":
            raise ValueError(f"--device {device} is a {subsystem} device, not a serial "
                             f"port; give {what}")
