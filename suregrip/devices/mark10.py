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

`SerialLine` (the port, line splitting, loss and lazy reopen) is in serial_line.py, shared with the IMADA driver.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator

from suregrip.devices.interfaces import DeviceError, GaugeReading
from suregrip.devices.serial_line import SerialLine, poll_stream, stream_lines
from suregrip.devices.units import tension_N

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
