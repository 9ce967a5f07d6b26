"""What the line-oriented gauge peers (Mark-10, IMADA) share: scheduled streaming and the fault switches.

Streaming runs on an absolute schedule from the start command, so 250 or 2000 lines/s hold for a
minute without drift; a peer thread that stalls catches up at most MAX_BACKLOG_S of output and
counts the rest as skipped, as a gauge's output buffer would overflow.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from suregrip.sim.peers.pty_link import PtyPeer

MAX_BACKLOG_S = 1.0


class LinePeer(PtyPeer):
    """A PtyPeer answering and streaming whole lines; subclasses set `garbage` (a line of junk)."""

    garbage = b"\x00\xfe#~?\xff\x13\r\n"
    garbage_every = 0            # a garbage line before every n-th output line (0: never)
    split_replies = False        # each write in two parts, split_gap_s apart (partial lines)
    split_gap_s = 0.02

    mute = False                 # answers nothing, streams nothing
    #: (n, lines): the peer pulls its own cable once `lines` stream lines have gone out since the n-th zero,
    #: so a test lands a fault mid-pull by the line count, at any machine speed; cleared when it fires
    unplug_mid_pull: tuple[int, int] | None = None
    zeros = 0                    # zero commands received (each starts a pull)
    last_command_s: float | None = None      # time.monotonic() when the latest whole command came in
    _lines_at_zero = 0
    _cmd: bytearray

    def on_bytes(self, data: bytes) -> None:
        """Commands end in CR (a LF is ignored); each whole one goes to `_command(text, now)`."""
        if self.mute:
            self._cmd.clear()
            return
        for byte in data:
            if byte == 0x0A:
                continue
            if byte == 0x0D:
                cmd = self._cmd.decode("latin-1")
                self._cmd.clear()
                if cmd:
                    now = self.last_command_s = time.monotonic()
                    self._command(cmd, now)
            else:
                self._cmd.append(byte)

    def _command(self, cmd: str, now: float) -> None:  # pragma: no cover - every peer overrides it
        raise NotImplementedError

    def _zeroed(self) -> None:
        """Count a zero command (subclasses call it): the pull that unplug_mid_pull counts lines of starts here."""
        self.zeros += 1
        self._lines_at_zero = self.lines_streamed

    def _stream_due(self, now: float, lines_hz: float, line_at: Callable[[float], bytes]) -> None:
        """Write every line the schedule says is due by `now`; line_at(t) makes the line sampled at t."""
        if getattr(self, "_t0", None) is None:
            self._t0, self._k = now, 0
        due = int((now - self._t0) * lines_hz) + 1
        if due <= self._k:
            return
        if due - self._k > lines_hz * MAX_BACKLOG_S + 1:
            self.skipped_lines += due - self._k - 1
            self._k = due - 1
        out = [self._with_garbage(line_at(self._t0 + k / lines_hz)) for k in range(self._k, due)]
        self.lines_streamed += due - self._k
        self._k = due
        self._write(b"".join(out))
        fault = self.unplug_mid_pull
        if fault and self.zeros == fault[0] and self.lines_streamed - self._lines_at_zero >= fault[1]:
            self.unplug_mid_pull = None
            self.link.unplug()

    def _with_garbage(self, line: bytes) -> bytes:
        self.lines_out += 1
        if self.garbage_every and self.lines_out % self.garbage_every == 0:
            return self.garbage + line
        return line

    def _write(self, data: bytes) -> None:
        if self.split_replies and len(data) > 1:
            half = len(data) // 2
            self.send(data[:half])
            time.sleep(self.split_gap_s)
            self.send(data[half:])
        else:
            self.send(data)
