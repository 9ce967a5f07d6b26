"""IMADA gauges on a pty (hardware.md A2): DS2 / DST by `D`, ZTA / ZTS by `XAR` / `XAG` at 2000 lines/s, with faults.

DS2 / DST [doc, code]: commands and replies end in CR (an LF is ignored); `D` -> `-12.34NTO` (tension
negative, unit N / K / O, mode T / P, judgement L / O / H / E, the judgement left out with
judgement=False as on old DS2 firmware); `Z`, `T`, `P`, `N`, `K`, `O`, `EHHHHLLLL`, `OM`, `OC0`, `OC1` ->
`R`; `E` -> the limits; `Q` powers off (the peer goes mute); anything else -> `E`. A DST sends
`Gauge Started.` when it connects: the peer sends it before its first reply after start or a replug.

ZTA / ZTS [code only; ASSUMED layout, the same as the driver's, see suregrip.devices.imada]:
`r+12.34,T,O,0001` CR, the value 6 characters, the unit index (char 15) pointing into the `XFC`
list; `XAR` one line, `XAG` 2000 lines/s and `XAg` 10 lines/s until `XAS`, `XFC` the unit list,
`XFZ` zero (no reply, assumed), anything else `E` (assumed). A value too wide for its 6 characters
is sent with judgement E (overload).

Identity: IMADA gauges have no identity command (A2: no model or serial number is reported); the only
free text one sends is the DST's connect banner `Gauge Started.` [code: fdmysterious/dstdsv, which reads
and discards it]. The peer says it is a peer there: its banner is `Gauge Started. suregrip-peer`, and
it sends it for every series (ASSUMED: a real DS2 / ZTA / ZTS sends no banner, and no real banner
carries that token), before its first reply after start or a replug; banner=False leaves it out.

Streams run on an absolute schedule and go out in batches from on_idle, so the average rate holds.
"""

from __future__ import annotations

import re
from pathlib import Path

from suregrip.devices.units import newtons_per
from suregrip.sim.peers.line_peer import LinePeer
from suregrip.sim.peers.load import PullCycle

D_UNIT_NAMES = {"N": "N", "K": "kgf", "O": "lbf"}
D_SMALL_UNIT_NAMES = {"N": "N", "K": "gf", "O": "ozf"}
ZT_CODES = {"none": "00", "mN": "01", "N": "02", "kN": "03", "g": "04", "kg": "05", "gf": "07", "kgf": "08",
            "ozf": "10", "lbf": "11", "klbf": "12"}
ZT_LINES_PER_S = {"XAG": 2000.0, "XAg": 10.0}
BANNER = b"Gauge Started. suregrip-peer\r"        # the DST banner, plus the peer token
GARBAGE = b"\x00\xfe#~?\xff\x13\r"
_LIMITS = re.compile(r"E(\d{4})(\d{4})")


class ImadaPeer(LinePeer):
    """An IMADA gauge of `series` ("ds2", "dst", "zt") reading `load` (tension in N), behind a pty.

    Fault switches (attributes): `mute`, `garbage_every` (a garbage line before every n-th output line),
    `overload_above_N` (judgement E), `split_replies` (each write in two parts), `refuse_reads` (`E` to
    `D` / `XAR`).
    """

    garbage = GARBAGE
    name = "imada"

    def __init__(self, series: str = "dst", load=None, unit: str | None = None, decimals: int = 2,
                 judgement: bool | None = None, banner: bool | None = None, small_units: bool = False,
                 zt_units: tuple[str, ...] = ("N", "kgf", "lbf", "mN", "gf", "ozf"), sample_hz: float = 1000.0,
                 garbage_every: int = 0, overload_above_N: float | None = None, mute: bool = False,
                 split_replies: bool = False, split_gap_s: float = 0.02, refuse_reads: bool = False,
                 directory: str | Path | None = None, name: str | None = None) -> None:
        if series not in ("ds2", "dst", "zt"):
            raise ValueError(f"series {series!r} is not one of ds2, dst, zt")
        self.name = name or ("imada-zt" if series == "zt" else "imada")
        super().__init__(directory)
        self.series = series
        self.load = load if load is not None else PullCycle()
        self.unit = unit or "N"                   # D series: N / K / O; ZT: a name from zt_units
        self.decimals = decimals
        self.judgement = series != "ds2" if judgement is None else judgement
        self.banner = True if banner is None else banner
        self._unit_names = D_SMALL_UNIT_NAMES if small_units else D_UNIT_NAMES
        self.zt_units = tuple(zt_units)
        self.sample_hz = sample_hz
        self.garbage_every, self.overload_above_N = garbage_every, overload_above_N
        self.mute, self.split_replies, self.split_gap_s = mute, split_replies, split_gap_s
        self.refuse_reads = refuse_reads
        self.mode = "T"
        self.high, self.low = 9999, 0
        self.peak_gauge_N = 0.0             # P mode: the reading of largest magnitude since zero, signed
        self.lines_out = self.lines_streamed = self.skipped_lines = 0
        self.stream_cmd: str | None = None
        self._cmd = bytearray()
        self._t0: float | None = None
        self._k = 0
        self._next_sample = 0.0
        self._master = self.link.master
        self._banner_due = self.banner

    # --- PtyPeer ---------------------------------------------------------------------------------------


    def on_idle(self, now_s: float) -> None:
        if self.link.master != self._master:      # replugged: the gauge re-enumerates, as after power-up
            self._master = self.link.master
            self._cmd.clear()
            self._banner_due = self.banner
            self.stream_cmd = None
        if self.mute:
            self._t0 = None
            return
        if self.stream_cmd:
            self._emit_due(now_s)
        elif self.sample_hz and now_s >= self._next_sample:
            self._sample(now_s)
            self._next_sample = max(self._next_sample + 1.0 / self.sample_hz, now_s)

    # --- commands -------------------------------------------------------------------------------------

    def _command(self, cmd: str, now: float) -> None:
        if self.series == "zt":
            self._zt_command(cmd, now)
        else:
            self._d_command(cmd, now)

    def _d_command(self, cmd: str, now: float) -> None:
        if cmd == "D":
            return self._reply(b"E\r" if self.refuse_reads else self._d_line(self._sample(now)))
        if cmd == "Z":
            self._zero(now)
        elif cmd in ("T", "P"):
            self.mode = cmd
            self.peak_gauge_N = 0.0
        elif cmd in self._unit_names:
            self.unit = cmd
        elif cmd == "E":
            return self._reply(f"E{self.high:04d}{self.low:04d}\r".encode())
        elif (m := _LIMITS.fullmatch(cmd)) is not None:
            self.high, self.low = int(m[1]), int(m[2])
        elif cmd in ("OM", "OC0", "OC1"):
            pass
        elif cmd == "Q":
            self.mute = True
            return None
        else:
            return self._reply(b"E\r")
        return self._reply(b"R\r")

    def _zt_command(self, cmd: str, now: float) -> None:
        if cmd == "XAR":
            self._reply(b"E\r" if self.refuse_reads else self._zt_line(self._sample(now)))
        elif cmd in ZT_LINES_PER_S:
            self.stream_cmd, self._t0 = cmd, None
            self._emit_due(now)
        elif cmd == "XAS":
            self.stream_cmd = None
        elif cmd == "XFC":
            codes = "".join(ZT_CODES.get(u, "00") for u in self.zt_units)
            self._reply(f"XFC{codes}\r".encode())
        elif cmd == "XFZ":
            self._zero(now)
        else:
            self._reply(b"E\r")

    def _zero(self, now: float) -> None:
        self.load.restart(now)
        self.peak_gauge_N = 0.0
        self._zeroed()

    # --- readings -------------------------------------------------------------------------------------

    def _sample(self, now: float) -> float:
        """The load now, in N of tension; the P-mode peak follows it."""
        tension = float(self.load.force_N(now))
        if abs(tension) > abs(self.peak_gauge_N):
            self.peak_gauge_N = -tension
        return tension

    def _overloaded(self, tension_N: float) -> bool:
        return self.overload_above_N is not None and abs(tension_N) > self.overload_above_N

    def _d_line(self, tension_N: float) -> bytes:
        gauge_N = self.peak_gauge_N if self.mode == "P" else -tension_N
        value = gauge_N / newtons_per(self._unit_names[self.unit])
        text = _signed(value, self.decimals)
        out = f"{text}{self.unit}{self.mode}"
        if self.judgement:
            if self._overloaded(gauge_N):
                out += "E"
            else:
                out += "H" if abs(value) > self.high else "L" if abs(value) < self.low else "O"
        elif self._overloaded(gauge_N):
            out = f"{text[0]}{'9' * 4}{self.unit}{self.mode}"       # [unverified] what an old DS2 sends
        return f"{out}\r".encode()

    def _zt_line(self, tension_N: float) -> bytes:
        unit = self.unit if self.unit in self.zt_units else self.zt_units[0]
        value = -tension_N / newtons_per(unit)
        text = f"{value:+06.{self.decimals}f}"             # sign, zero-padded: +01.50, -12.34
        if float(text) == 0.0:
            text = "+" + text[1:]
        judge = "E" if self._overloaded(tension_N) or len(text) > 6 else "O"
        text = text[:6]
        return f"r{text},{self.mode},{judge},000{self.zt_units.index(unit)}\r".encode()

    def _emit_due(self, now: float) -> None:
        lines_hz = ZT_LINES_PER_S[self.stream_cmd or "XAG"]
        self._stream_due(now, lines_hz, lambda t: self._zt_line(self._sample(t)))

    # --- output ---------------------------------------------------------------------------------------

    def _reply(self, line: bytes) -> None:
        data = self._with_garbage(line)
        if self._banner_due:
            self._banner_due = False
            data = BANNER + data
        self._write(data)



def _signed(value: float, decimals: int) -> str:
    """`+12.34` / `-0.50`; never `-0.00`."""
    text = f"{value:+.{decimals}f}"
    if float(text) == 0.0:
        text = "+" + text[1:]
    return text
