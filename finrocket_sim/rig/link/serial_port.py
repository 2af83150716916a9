"""A serial port as the rig link's transport (pyserial); also a pty slave path.

pyserial is imported when a port is opened, so the module imports without it.
"""

from __future__ import annotations

from finrocket_sim.rig.link.transport import LinkDown, Transport

__all__ = ["SerialTransport"]


class SerialTransport(Transport):
    """Serial port through pyserial; also works on a pty slave path.

    Opening flushes the port's input buffer (pyserial does), so bytes the rig
    sent before are discarded.  The port is put in raw 8N1 mode.

    Args:
        path: Device path, e.g. ``/dev/ttyACM0``, ``COM3`` or a pty slave.
        baud: Baud rate, bit/s (ignored by USB-CDC devices and ptys).
        write_timeout_s: Longest a write may block (s) before ``LinkDown``.
        exclusive: Ask pyserial for an exclusive lock (POSIX ``flock``), so a
            second program cannot open the same port by mistake.

    Raises:
        LinkDown: If the port cannot be opened.
    """

    def __init__(
        self,
        path: str,
        baud: int = 921600,
        *,
        write_timeout_s: float = 1.0,
        exclusive: bool = True,
    ) -> None:
        super().__init__()
        import serial  # pyserial; imported here so the module imports without it

        self._serial_mod = serial
        self.path = path
        self.baud = baud
        self._timeout: float | None = 0.0
        try:
            self._ser = serial.Serial(
                path,
                baud,
                timeout=self._timeout,
                write_timeout=write_timeout_s,
                exclusive=exclusive,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkDown(f"cannot open serial port {path!r}: {exc}") from exc

    @property
    def closed(self) -> bool:
        return not self._ser.is_open

    def close(self) -> None:
        if self._ser.is_open:
            try:
                self._ser.close()
            except (self._serial_mod.SerialException, OSError):
                pass

    def write(self, data: bytes) -> None:
        self._check_open()
        try:
            n = self._ser.write(data)
        except self._serial_mod.SerialTimeoutException as exc:
            raise LinkDown(f"{self.path}: write timed out: {exc}") from exc
        except (self._serial_mod.SerialException, OSError) as exc:
            raise LinkDown(f"{self.path}: write failed: {exc}") from exc
        self.bytes_written += len(data) if n is None else n

    def read(self, timeout_s: float) -> bytes:
        self._check_open()
        timeout_s = self._check_timeout(timeout_s)
        ser = self._ser
        try:
            if timeout_s != self._timeout:
                # Reconfigures the port (tcsetattr) - cheap, and only on change.
                ser.timeout = timeout_s
                self._timeout = timeout_s
            n = ser.in_waiting
            data = ser.read(n if n > 0 else 1)  # returns as soon as >= 1 byte
            if data:
                n = ser.in_waiting
                if n > 0:
                    data += ser.read(n)
        except (self._serial_mod.SerialException, OSError) as exc:
            raise LinkDown(f"{self.path}: read failed: {exc}") from exc
        self.bytes_read += len(data)
        return data
