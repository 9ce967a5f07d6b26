"""A Mark-10 Series 5 gauge on a pty, speaking GCL2 byte for byte as hardware.md A1 gives it, with fault switches.

What it emulates [doc, A1]: commands end in CR or CR LF (LF ignored), replies end in CR LF; readings
`-18.78 lbF` (tension negative, compression unsigned) or `-18.78` (NUM); units LB OZ KG G N MN KN; modes
CUR / PT / PC and `?`, `?C`, `?PT`, `?PC` (peaks since CLR or Z); `AOUTn` auto output at n lines/s
(AOUT1 = 50/s); RN / RM / RV / RS, LIST; `*10` unknown command, `*51` longer than 25 characters, `*11`
for torque-only commands, `*21` (or `*12`, Series 5) for an invalid AOUT / IPOL specifier, `*22` for a
filter or auto-off value too large.

Assumed [unverified]: set commands are answered with nothing; an overloaded gauge sends `OVERLOAD` in
place of a value; `AOUTn` starts the output at once; decimals per unit are those of an M5-100
(100 lbF / 500 N capacity); the peaks are sampled from the load at about sample_hz (the gauge's own
7 kHz capture, coarser) and at every output line; `Z` restarts the load (the load models give force
since zero) instead of subtracting a tare.

Identity [doc, A1 "Identity": `RN RM RV RS` = product name, model, firmware version, serial number, free
text]: the peer says it is a peer in the serial number, which the GCL2 table leaves free: `RS` answers
`suregrip-peer` (ASSUMED: no real gauge's serial number contains that token), so a run on this peer is
marked `source: peer` (suregrip.devices.interfaces.is_peer_identity). `RM` answers a Mark-10 model name
(`M5-100`); that a real gauge answers `RM` with its model name in this form is [unverified].
"""

from __future__ import annotations

import re
from pathlib import Path

from suregrip.devices.units import newtons_per
from suregrip.sim.peers.line_peer import LinePeer
from suregrip.sim.peers.load import PullCycle

UNIT_BY_COMMAND = {"LB": "lbF", "OZ": "ozF", "KG": "kgF", "G": "gF", "N": "N", "MN": "mN", "KN": "kN"}
TORQUE_COMMANDS = {"LBFT", "LBIN", "OZIN", "KGM", "KGMM", "GCM", "NM", "NCM", "NMM", "PCW", "PCCW",
                   "?CW", "?CCW", "?ET", "?A", "?P1"}
M5_100_DECIMALS = {"lbF": 2, "ozF": 1, "kgF": 2, "gF": 0, "N": 1, "kN": 4, "mN": 0}
AOUT_LINES_PER_S = {0: 0.0, 1: 50.0, 2: 2.0, 5: 5.0, 10: 10.0, 25: 25.0, 50: 50.0, 125: 125.0, 250: 250.0}
MAX_COMMAND = 25
PEER_SERIAL = "suregrip-peer"        # the RS reply: the identity token of every SureGrip peer
GARBAGE = b"\x00\xfe#~?\xff\x13\r\n"
OVERLOAD = b"OVERLOAD\r\n"

_NUMBERED = re.compile(r"(AOUT|IPOL|OPOL|FLTC|FLTP|AOFF)(\d+)")


class Mark10Peer(LinePeer):
    """A Mark-10 gauge reading `load` (tension in N), on the far side of a pty.

    Fault switches (attributes, may be changed while running): `mute` (answers nothing, streams nothing),
    `garbage_every` (a garbage line before every n-th output line), `overload_above_N`, `split_replies`
    (each write in two parts, `split_gap_s` apart), `fail_with` (an error code answering every reading
    request), `identity` (False: RN/RM/RV/RS are unknown commands).
    """

    garbage = GARBAGE
    name = "mark10"

    def __init__(self, load=None, model: str = "M5-100", serial_number: str = PEER_SERIAL, firmware: str = "1.07",
                 unit: str = "lbF", decimals: int | dict[str, int] | None = None, fmt: str = "FULL",
                 invalid_specifier: str = "*21", sample_hz: float = 1000.0, garbage_every: int = 0,
                 overload_above_N: float | None = None, mute: bool = False, split_replies: bool = False,
                 split_gap_s: float = 0.02, fail_with: str | None = None, identity: bool = True,
                 directory: str | Path | None = None, name: str | None = None) -> None:
        if name:
            self.name = name
        super().__init__(directory)
        self.load = load if load is not None else PullCycle()
        self.model, self.serial_number, self.firmware = model, serial_number, firmware
        self.unit, self.fmt, self.mode = unit, fmt, "CUR"
        self.decimals = decimals
        self.invalid_specifier = invalid_specifier
        self.sample_hz = sample_hz
        self.garbage_every, self.overload_above_N = garbage_every, overload_above_N
        self.mute, self.split_replies, self.split_gap_s = mute, split_replies, split_gap_s
        self.fail_with, self.identity = fail_with, identity
        self.ipol = self.opol = False
        self.aout = 0
        self.peak_tension_N = self.peak_compression_N = 0.0
        self.lines_out = 0              # reply and stream lines sent (garbage lines not counted)
        self.lines_streamed = 0
        self.skipped_lines = 0          # stream lines dropped because the peer thread stalled
        self._cmd = bytearray()
        self._t0: float | None = None
        self._k = 0
        self._next_sample = 0.0
        self._master = self.link.master

    # --- PtyPeer ---------------------------------------------------------------------------------------


    def on_idle(self, now_s: float) -> None:
        if self.link.master != self._master:          # replugged: a half-received command is gone
            self._master = self.link.master
            self._cmd.clear()
        if self.mute:
            self._t0 = None
            return
        if self.aout:
            self._emit_due(now_s)
        elif self.sample_hz and now_s >= self._next_sample:
            self._sample(now_s)
            self._next_sample = max(self._next_sample + 1.0 / self.sample_hz, now_s)

    # --- GCL2 -------------------------------------------------------------------------------------------

    def _command(self, cmd: str, now: float) -> None:
        if len(cmd) > MAX_COMMAND:
            return self._reply(b"*51\r\n")
        if cmd in ("?", "?C", "?PT", "?PC"):
            return self._reading(cmd, now)
        if cmd in UNIT_BY_COMMAND:
            self.unit = UNIT_BY_COMMAND[cmd]
        elif cmd in TORQUE_COMMANDS:
            return self._reply(b"*11\r\n")
        elif cmd in ("CUR", "PT", "PC"):
            self.mode = cmd
        elif cmd == "CLR":
            self.peak_tension_N = self.peak_compression_N = 0.0
        elif cmd == "Z":
            self.load.restart(now)
            self.peak_tension_N = self.peak_compression_N = 0.0
            self._zeroed()
        elif cmd in ("FULL", "NUM"):
            self.fmt = cmd
        elif cmd == "SAVE":
            pass
        elif cmd in ("RN", "RM", "RV", "RS") and self.identity:
            text = {"RN": f"Series {self.model[1:2] or '5'}", "RM": self.model, "RV": self.firmware,
                    "RS": self.serial_number}[cmd]
            return self._reply(f"{text}\r\n".encode())
        elif cmd == "LIST":
            return self._reply(self._list().encode())
        elif (m := _NUMBERED.fullmatch(cmd)) is not None:
            return self._numbered(m[1], int(m[2]), now)
        else:
            return self._reply(b"*10\r\n")
        return None

    def _numbered(self, what: str, n: int, now: float) -> None:
        if what == "AOUT":
            if n not in AOUT_LINES_PER_S:
                return self._reply(f"{self.invalid_specifier}\r\n".encode())
            self.aout, self._t0 = n, None
            if n:
                self._emit_due(now)     # the first line goes out at once
        elif what in ("IPOL", "OPOL"):
            if n not in (0, 1):
                return self._reply(f"{self.invalid_specifier}\r\n".encode())
            setattr(self, what.lower(), bool(n))
        elif (what in ("FLTC", "FLTP") and n > 10) or (what == "AOFF" and n > 30):
            return self._reply(b"*22\r\n")
        return None

    def _list(self) -> str:
        return (f"V{self.firmware};{self.unit.upper()};{self.mode};FLTC8;FLTP9;AOUT{self.aout:02d};AOFF5;"
                f"{self.fmt};IPOL{int(self.ipol)};OPOL{int(self.opol)};MIT;POL;B0\r\n")

    def _reading(self, cmd: str, now: float) -> None:
        if self.fail_with:
            return self._reply(f"{self.fail_with}\r\n".encode())
        tension = self._sample(now)
        which = {"?": {"CUR": "?C", "PT": "?PT", "PC": "?PC"}[self.mode]}.get(cmd, cmd)
        gauge_N = {"?C": -tension, "?PT": -self.peak_tension_N, "?PC": self.peak_compression_N}[which]
        return self._reply(self._line(gauge_N))

    def _sample(self, now: float) -> float:
        """The load now, in N of tension; the peaks follow it."""
        tension = float(self.load.force_N(now))
        if tension > self.peak_tension_N:
            self.peak_tension_N = tension
        if -tension > self.peak_compression_N:
            self.peak_compression_N = -tension
        return tension

    def _line(self, gauge_N: float) -> bytes:
        """One reading line; gauge_N is signed as the gauge shows it (tension negative)."""
        if self.overload_above_N is not None and abs(gauge_N) > self.overload_above_N:
            return OVERLOAD
        value = gauge_N / newtons_per(self.unit)
        if self.ipol:
            value = -value
        text = f"{value:.{self.decimals_for(self.unit)}f}"
        if text.startswith("-") and float(text) == 0.0:
            text = text[1:]                             # no "-0.0"
        if self.opol:
            text = text.lstrip("-")
        if self.fmt == "FULL":
            text += " " + self.unit
        return f"{text}\r\n".encode()

    def decimals_for(self, unit: str) -> int:
        """Decimal places the gauge prints in a unit (its resolution there)."""
        if isinstance(self.decimals, int):
            return self.decimals
        return (self.decimals or M5_100_DECIMALS).get(unit, 2)

    def _emit_due(self, now: float) -> None:
        """Stream lines on an absolute schedule from the AOUT command, so the rate does not drift."""
        lines_hz = AOUT_LINES_PER_S[self.aout]
        self._stream_due(now, lines_hz, lambda t: self._line(-self._sample(t)))

    def _reply(self, line: bytes) -> None:
        self._write(self._with_garbage(line))

