"""IMADA force gauges (hardware.md A2): DS2 / DST / DSV by `D`, ZTA / ZTS by `XAR` and `XAG`, as positive tension in N.

DS2 / DST / DSV [doc, code]: `D\\r` -> `+12.34NTO\\r` (sign, value, unit N / K / O = N / kgf / lbf, or
gF / ozF on low-capacity models with small_units=True, mode T / P, judgement L / O / H / E, the last
optional on old DS2 firmware; E = overload); `Z\\r` -> `R\\r`; `E\\r` answers an invalid command. A DST
sends `Gauge Started.` when it connects: that line is dropped wherever it appears.

ZTA / ZTS [code only; the layout is an ASSUMPTION, A2 and open item 4]: `XFC\\r` -> `XFC` + six 2-digit
unit codes (ZTS_UNIT_CODE, akihikoy/ay_test); `XAR\\r` -> one value line; `XAG\\r` streams value lines at
2000 Hz (`XAg\\r` at 10 Hz) until `XAS\\r`; `XFZ\\r` zeroes (Solla), reply unknown, so it is followed by
`XAR` as its acknowledgement. The value line assumed here is 16 characters and CR, laid out to fit
both code sources (akihikoy: value = chars 1-6, unit index digit = char 15; Solla: the 6 characters
after an `r`)::

    r+12.34,T,O,0001\\r     0 'r' | 1-6 signed value | 8 mode T/P | 10 judgement L/O/H/E | 15 unit index 0-5

The parser is tolerant: anything before the `r` is ignored, the value may be shorter than 6 characters,
a missing unit index keeps the last one, and only judgement `E` at offset 10 is read (overload).

Peak: IMADA's own P mode is not used (switching modes changes what `D` reports, and when the gauge
resets its held peak is not documented); peak() is the highest tension this driver has read since
zero(), by read(), stream() or the fresh reading peak() itself takes.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from typing import Literal

from suregrip.devices.interfaces import DeviceError, GaugeReading
from suregrip.devices.serial_line import SerialLine, poll_stream, stream_lines
from suregrip.devices.units import NEWTONS_PER_UNIT, tension_N

BANNER = "Gauge Started."
D_RE = re.compile(r"\s*([+-]?)\s*(\d+(?:\.\d*)?|\.\d+)([NKO])([TP])([LOHE]?)\s*")
ZT_VALUE_RE = re.compile(r"\s*[+-]?\s*(?:\d+(?:\.\d*)?|\.\d+)")
D_UNITS = {"N": "N", "K": "kgf", "O": "lbf"}
D_SMALL_UNITS = {"N": "N", "K": "gf", "O": "ozf"}
ZTS_UNIT_CODE: dict[str, str] = {
    "00": "none", "01": "mN", "02": "N", "03": "kN", "04": "g", "05": "kg", "07": "gf", "08": "kgf",
    "10": "ozf", "11": "lbf", "12": "klbf", "13": "N-cm", "14": "N-m", "16": "kgf-cm", "17": "kgf-m",
    "22": "ozf-in", "23": "lbf-in",
}
ZT_LINES_PER_S = {"XAG": 2000.0, "XAg": 10.0}


def parse_d(line: str) -> tuple[float, str, str, str] | None:
    """`+12.34NTO` -> (12.34, "N", "T", "O"); judgement "" when the gauge sends none; else None."""
    m = D_RE.fullmatch(line)
    if m is None:
        return None
    value = float(m[2])
    return (-value if m[1] == "-" else value), m[3], m[4], m[5]


def parse_zt(line: str) -> tuple[float, int | None, bool] | None:
    """A ZT value line (layout in the module docstring) -> (value, unit index or None, overload); else None."""
    start = line.find("r")
    if start < 0:
        return None
    body = line[start + 1:]
    m = ZT_VALUE_RE.match(body)
    if m is None:
        return None
    value = float(m[0].replace(" ", ""))
    index = body[14] if len(body) > 14 else ""
    overload = len(body) > 9 and body[9] == "E"
    return value, (int(index) if index.isdigit() else None), overload


def parse_xfc(line: str) -> list[str] | None:
    """`XFC020811010710` -> ["N", "kgf", "lbf", "mN", "gf", "ozf"]; None if the line is not an XFC reply."""
    text = line.strip()
    if not text.startswith("XFC"):
        return None
    codes = [text[i:i + 2] for i in range(3, len(text) - 1, 2)][:6]
    return [ZTS_UNIT_CODE.get(code, f"code {code}") for code in codes] or None


class ImadaGauge:
    """An IMADA gauge on a serial port (RS-232C 19200, or DST/DSV over USB at 256000 with rtscts).

    `garbage_lines` counts lines that were neither a reading, an acknowledgement nor the DST banner.
    """

    def __init__(self, port: str, series: Literal["ds2", "dst", "zt"] = "dst", baudrate: int = 19200,
                 rtscts: bool = False, timeout_s: float = 1.0, tension_sign: int = -1,
                 small_units: bool = False) -> None:
        if series not in ("ds2", "dst", "zt"):
            raise DeviceError("IMADA gauge", port, f"series {series!r} is not one of ds2, dst, zt")
        self.device = f"IMADA {series.upper()} gauge"
        self.port, self.series, self.timeout_s, self.tension_sign = port, series, timeout_s, tension_sign
        self._d_units = D_SMALL_UNITS if small_units else D_UNITS
        self.garbage_lines = 0
        self.zt_units: list[str] = []        # the XFC list; the unit index of a value line points into it
        self._zt_index = 0
        self.unit: str | None = None
        self.mode: str | None = None
        self.rate_hz: float | None = None    # lines (or polls) per second of the last stream()
        self.banner: str | None = None       # the connect banner, when the gauge sent one (a DST does)
        self._peak_N = 0.0
        self._per_unit: dict[str, float] = {}
        self._line = SerialLine(self.device, port, baudrate, timeout_s, rtscts=rtscts, on_reopen=self._setup)
        try:
            self._setup()
        except DeviceError:
            self._line.close()
            raise

    # --- the Gauge role -------------------------------------------------------------------------------

    def identify(self) -> str:
        """IMADA gauges report no model or serial number: series, port, unit and mode, from one reading.

        A connect banner other than the plain `Gauge Started.` is quoted (a SureGrip peer's says so).
        """
        self.read()
        said = f"; banner {self.banner!r}" if self.banner and self.banner != BANNER else ""
        if self.series == "zt":
            units = ", ".join(self.zt_units)
            return f"IMADA ZT gauge on {self.port} (unit {self.unit}; units listed: {units}{said})"
        mode = {"T": "track", "P": "peak"}.get(self.mode or "", "?")
        return f"IMADA {self.series.upper()} gauge on {self.port} (unit {self.unit}, {mode} mode{said})"

    def settings(self) -> dict:
        """What the driver knows of the gauge's set-up, without asking it."""
        return {"driver": "imada", "series": self.series, "port": self.port, "baudrate": self._line.baudrate,
                "model": None, "unit": self.unit, "mode": {"T": "track", "P": "peak"}.get(self.mode or ""),
                "zt_units": list(self.zt_units) or None, "rate_hz": self.rate_hz, "banner": self.banner,
                "timeout_s": self.timeout_s}

    def zero(self) -> None:
        """Zero the gauge (`Z`, or `XFZ` on ZT) and restart the driver's peak."""
        if self.series == "zt":
            self._line.flush()
            self._line.write(b"XFZ\rXAR\r")
            self._value_reply("XFZ")
        else:
            self._command("Z")
        self._peak_N = 0.0

    def read(self) -> GaugeReading:
        """The displayed value (`D`; in P mode the gauge's held peak) or the ZT's current value (`XAR`)."""
        cmd = "XAR" if self.series == "zt" else "D"
        self._line.flush()
        self._line.write(f"{cmd}\r".encode())
        force = self._value_reply(cmd)
        return GaugeReading(time.monotonic(), force)

    def peak(self) -> float:
        """Highest tension read since zero(), including one fresh reading (see the module docstring)."""
        self.read()
        return self._peak_N

    def stream(self, duration_s: float, rate_hz: float) -> Iterator[GaugeReading]:
        """Readings for duration_s, t_s from the start, strictly increasing.

        ZT: `XAG` (2000 lines/s; `XAg`, 10/s, when rate_hz <= 10), stopped with `XAS` however the loop
        ends. DS2 / DST have no auto output command here: `D` is polled at rate_hz.
        """
        if self.series != "zt":
            self.rate_hz = rate_hz
            yield from poll_stream(lambda: self.read().force_N, duration_s, rate_hz)
            return
        cmd = "XAg" if rate_hz <= ZT_LINES_PER_S["XAg"] else "XAG"
        self.rate_hz = ZT_LINES_PER_S[cmd]
        self._line.flush()
        self._line.write(f"{cmd}\r".encode())
        try:
            yield from stream_lines(self._line, lambda line: self._force(line, cmd), ZT_LINES_PER_S[cmd],
                                    duration_s, self.timeout_s, cmd)
        finally:
            self._stop_stream()

    def close(self) -> None:
        self._line.close()

    # --- protocol -------------------------------------------------------------------------------------

    def _setup(self) -> None:
        """On (re)connect: ZT stops any stream and lists its units; DS2 / DST answer one `D`."""
        if self.series == "zt":
            self._line.write(b"XAS\r")
            self._line.drain()
            self._line.write(b"XFC\r")
            self.zt_units = self._xfc_reply()
        else:
            self._line.flush()
            self._line.write(b"D\r")
            self._value_reply("D")

    def _stop_stream(self) -> None:
        if not self._line.is_open:
            return                  # lost mid-stream: the reconnect's setup sends XAS
        try:
            self._line.write(b"XAS\r")
            self._line.drain()
        except DeviceError:
            pass

    def _lines(self, cmd: str) -> Iterator[str]:
        """The reply lines to cmd, without the DST banner; DeviceError when none comes within timeout_s."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            line = self._line.next_line(deadline)
            if line is None:
                raise DeviceError(self.device, self.port, f"no reply to {cmd} within timeout_s ({self.timeout_s} s); "
                                  "is the gauge on, at this baud rate and flow control, and in its measuring screen?")
            if line.strip().startswith(BANNER[:-1]):
                self.banner = line.strip()
                continue
            yield line

    def _command(self, cmd: str) -> None:
        """A DS2 / DST command answered `R` (accepted) or `E` (refused)."""
        self._line.flush()
        self._line.write(f"{cmd}\r".encode())
        for line in self._lines(cmd):
            text = line.strip()
            if text == "R":
                return
            if text == "E":
                raise DeviceError(self.device, self.port, f"gauge refused {cmd} (answered E)")
            self.garbage_lines += 1

    def _xfc_reply(self) -> list[str]:
        for line in self._lines("XFC"):
            units = parse_xfc(line)
            if units is not None:
                return units
            if line.strip() == "E":
                raise DeviceError(self.device, self.port, "gauge refused XFC (answered E): it does not list its "
                                  "units; is it a ZTA / ZTS (series zt)?")
            self.garbage_lines += 1
        raise AssertionError("unreachable")

    def _value_reply(self, cmd: str) -> float:
        for line in self._lines(cmd):
            force = self._force(line, cmd)
            if force is not None:
                return force
        raise AssertionError("unreachable")

    def _force(self, line: str, cmd: str) -> float | None:
        """Tension in N from one line; `E` and overload raise; acknowledgements, banner, garbage give None."""
        if self.series == "zt":
            parsed = parse_zt(line)
            if parsed is not None:
                value, index, overload = parsed
                if index is not None:
                    self._zt_index = index
                unit = self.zt_units[self._zt_index] if self._zt_index < len(self.zt_units) else None
                return self._tension(value, unit, overload, line, cmd)
        else:
            parsed_d = parse_d(line)
            if parsed_d is not None:
                value, letter, self.mode, judgement = parsed_d
                return self._tension(value, self._d_units[letter], judgement == "E", line, cmd)
        text = line.strip()
        if text == "E":
            raise DeviceError(self.device, self.port, f"gauge refused {cmd} (answered E)")
        if text.startswith(BANNER[:-1]):
            self.banner = text
        elif text != "R":
            self.garbage_lines += 1
        return None

    def _tension(self, value: float, unit: str | None, overload: bool, line: str, cmd: str) -> float:
        if overload:
            raise DeviceError(self.device, self.port, f"overload (judgement E in {line.strip()!r}, reply to {cmd}): "
                              "the load exceeds the gauge's capacity; unload it and check the load cell")
        per = self._per_unit.get(unit or "")
        if per is None:
            if unit is None or unit.lower() not in NEWTONS_PER_UNIT:
                raise DeviceError(self.device, self.port, f"reply {line.strip()!r} to {cmd} is in unit {unit!r}, "
                                  "not a force unit; set the gauge to N, kgf or lbf")
            per = self._per_unit[unit] = tension_N(1.0, unit, self.tension_sign)
        self.unit = unit
        force = value * per
        if force > self._peak_N:
            self._peak_N = force
        return force
