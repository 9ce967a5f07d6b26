"""A line-oriented serial gauge port, shared by the Mark-10 and IMADA drivers: line splitting, faults as
DeviceError naming device and port, a lost port reopened once per call, polled and streamed readings."""

from __future__ import annotations

import os
import stat
import termios
import time
from collections import deque
from collections.abc import Callable, Iterator

import serial

from suregrip.devices.interfaces import DeviceError, GaugeReading

POLL_S = 0.05               # longest one pyserial read blocks; the drivers keep their own deadlines
MAX_LINE = 4096             # bytes without a terminator before the buffer is dropped as garbage


def split_lines(buf: bytearray) -> list[str]:
    """Take the complete lines (ended by CR, LF or CR LF) out of buf; a partial last line stays for the next read."""
    end = max(buf.rfind(b"\r"), buf.rfind(b"\n"))
    if end < 0:
        if len(buf) > MAX_LINE:
            buf.clear()
            return ["\x00"]                # one garbage line: a run of bytes with no terminator at all
        return []
    head = buf[: end + 1].decode("latin-1")
    del buf[: end + 1]
    return [line for line in head.replace("\n", "\r").split("\r") if line]



def not_a_serial_port(port: str) -> str | None:
    """Why `port` cannot be a serial port (a folder, a regular file, /dev/null), or None when it may be one.

    Asked after an open failed, so the error can say the rig file names the wrong thing instead of
    blaming the cable or the permissions; pyserial URLs and missing paths are left to the caller.
    """
    if "://" in port:
        return None
    try:
        mode = os.stat(port).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISDIR(mode):
        return f"{port} is a folder, not a serial port"
    if stat.S_ISREG(mode):
        return f"{port} is a regular file, not a serial port"
    if not stat.S_ISCHR(mode):
        return f"{port} is not a serial port (not a character device)"
    try:
        fd = os.open(port, os.O_RDWR | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError:
        return None                        # busy or not permitted: the caller's own message says so
    try:
        return None if os.isatty(fd) else f"{port} is not a serial port (a character device, but no terminal line)"
    finally:
        os.close(fd)


WRONG_PORT_HINT = "set port: in the rig file to the device's serial port (ls /dev/serial/by-id)"


#: what a pulled cable can raise from pyserial: its own exception, OSError (EIO on read or write), and
#: termios.error (EIO from tcflush in reset_input_buffer, which is not an OSError)
PORT_ERRORS = (serial.SerialException, OSError, termios.error)

class SerialLine:
    """A line-oriented serial port: faults become DeviceError, and a lost port is reopened once per call."""

    def __init__(self, device: str, port: str, baudrate: int, timeout_s: float, rtscts: bool = False,
                 on_reopen: Callable[[], None] | None = None) -> None:
        self.device, self.port, self.baudrate, self.rtscts = device, port, baudrate, rtscts
        self.timeout_s = timeout_s
        self.on_reopen = on_reopen
        self._buf = bytearray()
        self._lines: deque[str] = deque()
        self._ser: serial.Serial | None = self._open(first=True)

    @property
    def is_open(self) -> bool:
        return self._ser is not None

    def _open(self, first: bool) -> serial.Serial:
        try:
            return serial.Serial(self.port, self.baudrate, timeout=min(self.timeout_s, POLL_S), rtscts=self.rtscts)
        except (serial.SerialException, OSError, ValueError) as exc:
            what = "cannot open the port" if first else "disconnected, and reopening the port failed"
            wrong = not_a_serial_port(self.port)
            if wrong:
                raise DeviceError(self.device, self.port, f"{what}: {wrong}; {WRONG_PORT_HINT}") from None
            raise DeviceError(self.device, self.port, f"{what} ({exc}); check the cable and the port name "
                              "(ls /dev/serial/by-id)") from None

    def ensure_open(self) -> serial.Serial:
        """The open port; after a loss, one attempt to reopen the same path (and redo the driver's setup)."""
        if self._ser is None:
            self._ser = self._open(first=False)
            self._buf.clear()
            self._lines.clear()
            if self.on_reopen is not None:
                try:
                    self.on_reopen()
                except DeviceError:
                    self.close()           # setup did not finish: the next call starts over
                    raise
        assert self._ser is not None
        return self._ser

    def lost(self, exc: BaseException) -> DeviceError:
        """The port failed (cable pulled, gauge off): close it and describe the loss."""
        self.close()
        return DeviceError(self.device, self.port, f"disconnected ({exc}); the next call reopens {self.port}")

    def write(self, data: bytes) -> None:
        ser = self.ensure_open()
        try:
            ser.write(data)
        except PORT_ERRORS as exc:
            raise self.lost(exc) from None

    def read_chunk(self) -> bytes:
        """Whatever has arrived, waiting at most POLL_S for the first byte."""
        ser = self.ensure_open()
        try:
            data = ser.read(1)
            if data:
                waiting = ser.in_waiting
                if waiting:
                    data += ser.read(waiting)
        except PORT_ERRORS as exc:
            raise self.lost(exc) from None
        return data

    def next_lines(self, deadline_s: float) -> list[str]:
        """All complete lines available, waiting until deadline_s (time.monotonic) for one; [] on timeout."""
        while True:
            if self._lines:
                out = list(self._lines)
                self._lines.clear()
                return out
            lines = split_lines(self._buf)
            if lines:
                return lines
            if time.monotonic() >= deadline_s:
                return []
            data = self.read_chunk()
            if data:
                self._buf += data

    def next_line(self, deadline_s: float) -> str | None:
        """One line, the rest kept for the next call; None on timeout."""
        if not self._lines:
            self._lines.extend(self.next_lines(deadline_s))
        return self._lines.popleft() if self._lines else None

    def flush(self) -> None:
        """Drop everything received so far (a late reply must not pass for the answer to the next query)."""
        ser = self.ensure_open()
        self._buf.clear()
        self._lines.clear()
        try:
            ser.reset_input_buffer()
        except PORT_ERRORS as exc:
            raise self.lost(exc) from None

    def drain(self, limit_s: float | None = None) -> None:
        """Read and drop input until the line is quiet for POLL_S (at most limit_s), then flush."""
        end = time.monotonic() + (self.timeout_s if limit_s is None else limit_s)
        while time.monotonic() < end and self.read_chunk():
            pass
        self.flush()

    def close(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except PORT_ERRORS:
                pass


def poll_stream(query: Callable[[], float], duration_s: float, rate_hz: float) -> Iterator[GaugeReading]:
    """Readings by polling at rate_hz for duration_s; late polls are skipped, not bunched up."""
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    last_t = -1e-6
    i = 0
    while i * period < duration_s:
        now = time.monotonic()
        due = t0 + i * period
        if due > now:
            time.sleep(due - now)
        elif now - due > period:
            i = int((now - t0) / period)
        force = query()
        last_t = max(time.monotonic() - t0, last_t + 1e-6)
        yield GaugeReading(last_t, force)
        i += 1


def stream_lines(line: SerialLine, force: Callable[[str], float | None], lines_hz: float, duration_s: float,
                 timeout_s: float, started_by: str) -> Iterator[GaugeReading]:
    """Parse a gauge's auto output for duration_s; t_s from now, strictly increasing.

    Lines that arrive together are back-dated at the nominal line period from their arrival, never to
    before the previous reading. `force` gives N of tension, None for a line to skip, or raises.
    """
    period = 1.0 / lines_hz
    silent_s = timeout_s + period
    t0 = last_data = time.monotonic()
    last_t = -1e-6
    while True:
        lines = line.next_lines(min(t0 + duration_s, last_data + silent_s))
        now = time.monotonic()
        if not lines:
            if now - t0 >= duration_s:
                return
            raise DeviceError(line.device, line.port, f"no reply within timeout_s ({timeout_s} s) after "
                              f"{started_by}: is the gauge on and in its measuring screen (not a menu)?")
        last_data = now
        forces = [f for f in map(force, lines) if f is not None]
        back = len(forces) - 1
        for j, f in enumerate(forces):
            last_t = max(now - t0 - (back - j) * period, last_t + 1e-6)
            yield GaugeReading(last_t, f)
        if now - t0 >= duration_s:
            return
