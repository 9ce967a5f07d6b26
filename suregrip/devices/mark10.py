"""Mark-10 Series 5 / 7 force gauges over GCL2 (hardware.md A1), so a pull is read as positive tension in newtons.

Polls `?C` / `?PT`, or streams with `AOUTn`; every fault (no reply, error code, overload, pulled cable)
is a DeviceError naming gauge, port and cause, and a lost port is reopened once on the next call.

Assumptions beyond the manuals [unverified]:
- Set commands (`FULL`, `N`, `Z`, `CLR`, ...) have no documented reply; the driver follows each one with
  `?C` and takes the reading as the acknowledgement (an error code before it is the command's error), so
  it works whether a gauge answers a set command with nothing, a blank line or an error code.
- An overloaded gauge is taken to send a line containing `OVER` (the peer sends `OVERLOAD`) instead of a
  value; the manuals document only the overload output pins.
- A bare gauge starts auto output as soon as it gets `AOUTn` (A1 open item 3).

`SerialLine` (the port, line splitting, loss and lazy reopen) is shared with the IMADA driver.
"""

from __future__ import annotations

import re
import termios
import time
from collections import deque
from collections.abc import Callable, Iterator

import serial

from suregrip.devices.interfaces import DeviceError, GaugeReading
from suregrip.devices.units import tension_N

POLL_S = 0.05               # longest one pyserial read blocks; the drivers keep their own deadlines
MAX_LINE = 4096             # bytes without a terminator before the buffer is dropped as garbage

#: GCL2 error codes (M5I §9.7; the Series 5 manual prints "invalid specifier" as *12)
ERROR_CODES: dict[str, str] = {
    "*10": "illegal command",
    "*11": "not applicable",
    "*12": "invalid specifier",
    "*21": "invalid specifier",
    "*22": "value too large",
    "*51": "command string too long (more than 25 characters)",
}

#: unit as a rig file may name it -> GCL2 unit command
UNIT_COMMANDS: dict[str, str] = {
    "N": "N", "LB": "LB", "LBF": "LB", "OZ": "OZ", "OZF": "OZ", "KG": "KG", "KGF": "KG",
    "G": "G", "GF": "G", "MN": "MN", "KN": "KN",
}
UNIT_STRINGS = ("lbF", "ozF", "gF", "kgF", "N", "kN", "mN")     # as the gauge prints them (M5I §4.1)

#: AOUTn -> lines per second; AOUT1 is 50/s (legacy BGI compatibility, A1), so it is never chosen
AOUT_LINES_PER_S: dict[int, float] = {2: 2.0, 5: 5.0, 10: 10.0, 25: 25.0, 50: 50.0, 125: 125.0, 250: 250.0}

#: what an `RM` reply of a Mark-10 looks like: a model name such as M5-100, M7-500, M5I, 7i or "Series 5",
#: i.e. printable text with a letter and a digit (A1 gives only "model"; the exact form is [unverified], so
#: the check is loose); a reading (another gauge's stream) or plain words are not one
MODEL_RE = re.compile(r"(?=[^\d]*\d)(?=[^A-Za-z]*[A-Za-z])[ -~]{2,25}")
READING_RE = re.compile(r"\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+))\s?(lbF|ozF|gF|kgF|N|kN|mN)?\s*")
ERROR_RE = re.compile(r"\s*(\*\d\d)\s*")


def aout_for(rate_hz: float) -> tuple[int, float]:
    """The AOUTn with the lowest line rate >= rate_hz, capped at AOUT250: (n, lines per second)."""
    for n, lines_hz in AOUT_LINES_PER_S.items():
        if lines_hz >= rate_hz:
            return n, lines_hz
    return 250, 250.0


def unit_command(unit: str, device: str = "Mark-10 gauge", port: str | None = None) -> str:
    """The GCL2 command that selects a force unit ("N", "lbF", "LB", "kgF", ...)."""
    try:
        return UNIT_COMMANDS[unit.strip().upper()]
    except KeyError:
        known = ", ".join(sorted(set(UNIT_COMMANDS.values())))
        raise DeviceError(device, port, f"unit {unit!r} is not a Mark-10 force unit (use one of {known})") from None


def parse_reading(line: str) -> tuple[float, str | None] | None:
    """`-18.78 lbF` -> (-18.78, "lbF"); `-18.78` (NUM format) -> (-18.78, None); anything else -> None."""
    m = READING_RE.fullmatch(line)
    if m is None:
        return None
    return float(m[1]), m[2]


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


class Mark10Gauge:
    """A Mark-10 gauge on a serial port (USB virtual COM or RS-232); readings are positive tension in N.

    read() and peak() poll `?C` and `?PT`; stream() uses AOUTn (or polls `?C` when stream=False).
    `garbage_lines` counts the lines that were neither a reading nor an error code (line noise).
    """

    device = "Mark-10 gauge"

    def __init__(self, port: str, baudrate: int = 115200, timeout_s: float = 1.0, stream: bool = True,
                 unit: str | None = "N", tension_sign: int = -1) -> None:
        self.port, self.timeout_s, self.stream_enabled = port, timeout_s, stream
        self._unit_cmd = unit_command(unit, self.device, port) if unit else None
        self.unit: str | None = None         # as the gauge prints it; learned from its replies
        self.garbage_lines = 0
        self.model: str | None = None
        self.serial_number: str | None = None
        self.firmware: str | None = None
        self._last_garbage: str | None = None
        self.rate_hz: float | None = None    # lines (or polls) per second of the last stream()
        self._per_unit = {u: tension_N(1.0, u, tension_sign) for u in UNIT_STRINGS}
        self._line = SerialLine(self.device, port, baudrate, timeout_s, on_reopen=self._setup)
        try:
            self._setup()
        except DeviceError:
            self._line.close()
            raise

    # --- the Gauge role -------------------------------------------------------------------------------

    def identify(self) -> str:
        """`Mark-10 M5-100 s/n 3456789 fw 1.07`, from RM, RS and RV; what the gauge does not report is `?`.

        A port whose answer to RM is not a Mark-10 model name (a reading streamed by some other
        device, other text) is a DeviceError naming the port and what answered.
        """
        model, serial_no, firmware = (self._text(cmd) for cmd in ("RM", "RS", "RV"))
        if model is None and serial_no is None and firmware is None:
            return f"Mark-10 gauge on {self.port} (model, serial and firmware not reported)"
        streamed = model is not None and model == serial_no == firmware     # one line answering every query
        if model is not None and (parse_reading(model) is not None or MODEL_RE.fullmatch(model) is None or streamed):
            raise DeviceError(self.device, self.port, f"not a Mark-10: RM (model) was answered with {model!r}, "
                              "not a Mark-10 model name; check that this port is the gauge's (ls /dev/serial/by-id)")
        self.model, self.serial_number, self.firmware = model, serial_no, firmware
        return f"Mark-10 {model or '?'} s/n {serial_no or '?'} fw {firmware or '?'}"

    def settings(self) -> dict:
        """What the driver knows of the gauge's set-up, without asking it (model after identify())."""
        return {"driver": "mark10", "port": self.port, "baudrate": self._line.baudrate, "model": self.model,
                "serial_number": self.serial_number, "firmware": self.firmware,
                "unit": self.unit, "format": "FULL", "stream": self.stream_enabled,
                "rate_hz": self.rate_hz, "timeout_s": self.timeout_s}

    def zero(self) -> None:
        """Zero the display and clear the peaks (`Z`, then `CLR`)."""
        self._set("Z")
        self._set("CLR")

    def read(self) -> GaugeReading:
        """The current reading (`?C`); t_s is time.monotonic() when the reply came."""
        force = self._query("?C")
        return GaugeReading(time.monotonic(), force)

    def peak(self) -> float:
        """Peak tension since the last zero (`?PT`), captured by the gauge at its internal rate."""
        return self._query("?PT")

    def stream(self, duration_s: float, rate_hz: float) -> Iterator[GaugeReading]:
        """Readings for duration_s, t_s from the start; AOUTn at the lowest rate >= rate_hz (at most 250/s).

        The gauge's output is stopped (`AOUT0`, input flushed) however the loop ends, also when the
        consumer breaks early. Lines that arrive together are back-dated at the line period from their
        arrival, never before the previous reading, so t_s is strictly increasing.
        """
        if not self.stream_enabled:
            self.rate_hz = rate_hz
            yield from poll_stream(lambda: self._query("?C"), duration_s, rate_hz)
            return
        n, lines_hz = aout_for(rate_hz)
        self.rate_hz = lines_hz
        self._line.flush()
        self._line.write(f"AOUT{n}\r".encode())
        try:
            yield from stream_lines(self._line, lambda line: self._force(line, f"AOUT{n}"), lines_hz,
                                    duration_s, self.timeout_s, f"AOUT{n}")
        finally:
            self._stop_stream()

    def close(self) -> None:
        self._line.close()

    # --- GCL2 -------------------------------------------------------------------------------------------

    def _setup(self) -> None:
        """On (re)connect: stop auto output left running, ask for units on every reading, set the unit."""
        self._line.write(b"AOUT0\r")
        self._line.drain()
        self._set("FULL")
        if self._unit_cmd:
            self._set(self._unit_cmd)

    def _stop_stream(self) -> None:
        if not self._line.is_open:
            return                  # lost mid-stream: the reconnect's setup sends AOUT0
        try:
            self._line.write(b"AOUT0\r")
            self._line.drain()
        except DeviceError:
            pass                    # lost while stopping: closed, and the next call reopens

    def _set(self, cmd: str) -> None:
        """A set command, acknowledged by the reading of a `?C` sent after it (see the module docstring)."""
        self._line.flush()
        self._line.write(f"{cmd}\r?C\r".encode())
        self._reply(cmd, accept_overload=True)

    def _query(self, cmd: str) -> float:
        self._line.flush()
        self._line.write(f"{cmd}\r".encode())
        force = self._reply(cmd)
        assert force is not None
        return force

    def _reply(self, cmd: str, accept_overload: bool = False) -> float | None:
        """The first reading that comes back, in N of tension; garbage is skipped and counted."""
        deadline = time.monotonic() + self.timeout_s
        self._last_garbage = None
        while True:
            line = self._line.next_line(deadline)
            if line is None:
                if self._last_garbage is not None:
                    raise DeviceError(self.device, self.port, f"no reading in reply to {cmd} within timeout_s "
                                      f"({self.timeout_s} s), only lines such as {self._last_garbage!r}: not a "
                                      "Mark-10? check that this port is the gauge's (ls /dev/serial/by-id)")
                raise DeviceError(self.device, self.port, f"no reply to {cmd} within timeout_s ({self.timeout_s} s); "
                                  "is the gauge on, at this baud rate, and in its main screen (not a menu)?")
            if accept_overload and "OVER" in line.upper():
                return None
            force = self._force(line, cmd)
            if force is not None:
                return force

    def _force(self, line: str, cmd: str) -> float | None:
        """Tension in N from one reply line; error codes and overload raise, garbage counts and gives None."""
        parsed = parse_reading(line)
        if parsed is not None:
            self._last_garbage = None
            value, unit = parsed
            unit = unit or self.unit
            if unit is None:
                raise DeviceError(self.device, self.port, f"reply {line!r} to {cmd} has no unit and none is known; "
                                  "set the gauge's output format to FULL")
            self.unit = unit
            return value * self._per_unit[unit]
        self._fault(line, cmd)
        self.garbage_lines += 1
        self._last_garbage = line.strip()[:40]
        return None

    def _fault(self, line: str, cmd: str) -> None:
        """Raise for a GCL2 error code or an overload; return for anything else."""
        m = ERROR_RE.fullmatch(line)
        if m is not None:
            code = m[1]
            meaning = ERROR_CODES.get(code, "unknown error code")
            raise DeviceError(self.device, self.port, f"gauge answered {code} ({meaning}) to {cmd}")
        if "OVER" in line.upper():
            raise DeviceError(self.device, self.port, f"overload ({line.strip()!r} in reply to {cmd}): the load "
                              "exceeds the gauge's capacity; unload it and check the load cell")

    def _text(self, cmd: str) -> str | None:
        """A free-text reply (identity); None when the gauge answers with an error code (e.g. *10)."""
        self._line.flush()
        self._line.write(f"{cmd}\r".encode())
        deadline = time.monotonic() + self.timeout_s
        while True:
            line = self._line.next_line(deadline)
            if line is None:
                raise DeviceError(self.device, self.port, f"no reply to {cmd} within timeout_s ({self.timeout_s} s)")
            text = line.strip()
            if ERROR_RE.fullmatch(text):
                return None
            if text and text.isascii() and text.isprintable():
                return text
            self.garbage_lines += 1
