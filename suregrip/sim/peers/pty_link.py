"""A serial line without hardware: a pty pair whose far end a peer thread answers.

The driver opens `link.path`, a symlink to the pty's slave side, the way a lab opens
/dev/serial/by-id/...: `unplug()` closes the pty (the driver's next read fails as on a pulled USB
cable) and `replug()` makes a new one behind the same path, so reconnects can be tested.
"""

from __future__ import annotations

import os
import select
import tempfile
import threading
import time
import tty
from pathlib import Path


class PtyLink:
    """The two fds of a pty pair, the slave side reachable through a stable symlink."""

    stall_s = 0.25          # how long write() waits for a full pty to drain before dropping bytes

    def __init__(self, name: str, directory: str | Path | None = None) -> None:
        self._own_dir = directory is None
        self._dir = Path(directory) if directory else Path(tempfile.mkdtemp(prefix="suregrip-pty-"))
        self.path = str(self._dir / name)
        self.master = -1
        self._slave = -1
        self.plugged = False
        self.dropped_bytes = 0
        self.replug()

    def replug(self) -> None:
        """A fresh pty behind the same path (a cable plugged back in)."""
        self._close_fds()
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)          # no echo or CR/LF translation before the driver opens it
        os.set_blocking(self.master, False)
        tmp = self.path + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(self._slave), tmp)
        os.replace(tmp, self.path)
        self.plugged = True

    def unplug(self) -> None:
        """Close the pty: a driver reading it gets an error, as when the gauge's cable is pulled.

        The symlink goes too, as a /dev/serial/by-id link does: left dangling, it would point at a
        /dev/pts number that the next pty opened anywhere on the machine may reuse.
        """
        self.plugged = False
        self._close_fds()
        if os.path.lexists(self.path):
            os.unlink(self.path)

    def read(self, timeout_s: float) -> bytes:
        """Whatever the driver wrote, waiting at most timeout_s; b'' when nothing came or unplugged."""
        if not self.plugged:
            time.sleep(timeout_s)
            return b""
        try:
            ready, _, _ = select.select([self.master], [], [], timeout_s)
            if not ready:
                return b""
            return os.read(self.master, 65536)
        except (OSError, ValueError):
            return b""

    def write(self, data: bytes) -> None:
        """Send to the driver, whole, unless the line is unplugged (then the bytes are lost, as on a wire).

        When nobody drains the pty (no driver has it open) its buffer fills; after `stall_s` the rest is
        dropped and counted in `dropped_bytes`, as bytes are lost on a wire, instead of hanging the peer.
        """
        view = memoryview(data)
        stalled_since: float | None = None
        while view and self.plugged:
            try:
                n = os.write(self.master, view)
                view = view[n:]
                stalled_since = None
            except BlockingIOError:
                now = time.monotonic()
                stalled_since = now if stalled_since is None else stalled_since
                if now - stalled_since > self.stall_s:
                    break
                try:
                    select.select([], [self.master], [], 0.01)
                except (OSError, ValueError):      # unplugged by another thread meanwhile
                    break
            except (OSError, ValueError):
                return
        self.dropped_bytes += len(view)

    def close(self) -> None:
        self.unplug()
        if os.path.lexists(self.path):
            os.unlink(self.path)
        if self._own_dir:
            try:
                self._dir.rmdir()
            except OSError:
                pass              # something else was put there; leave it

    def _close_fds(self) -> None:
        for fd in (self.master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self._slave = -1


class PtyPeer:
    """A device on the far side of a PtyLink, answering in a thread.

    Subclasses implement `on_bytes(data)` (what the driver sent) and may implement `on_idle(now_s)`
    (streaming output); `send(data)` writes to the driver.
    """

    name = "peer"
    poll_s = 0.001

    def __init__(self, directory: str | Path | None = None) -> None:
        self.link = PtyLink(self.name, directory)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.received = bytearray()     # everything the driver sent, for byte-level assertions

    @property
    def port(self) -> str:
        return self.link.path

    def start(self) -> PtyPeer:
        self._thread = threading.Thread(target=self._loop, name=f"{self.name}-peer", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.link.close()

    def __enter__(self) -> PtyPeer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def send(self, data: bytes) -> None:
        self.link.write(data)

    def on_bytes(self, data: bytes) -> None:  # pragma: no cover - every peer overrides it
        raise NotImplementedError

    def on_idle(self, now_s: float) -> None:
        """Called between reads, about every poll_s: streaming peers emit their lines here."""

    def _loop(self) -> None:
        while not self._stop.is_set():
            data = self.link.read(self.poll_s)
            if data:
                self.received += data
                self.on_bytes(data)
            self.on_idle(time.monotonic())
