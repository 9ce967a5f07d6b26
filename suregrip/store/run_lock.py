"""One writer per run folder: an OS lock (flock) held for the whole run or resume.

The kernel releases a flock when its process dies, however it dies, so a crashed run never leaves a
stale lock: the next resume simply takes it. The lock file also says who holds it, for the message
a second process gets.
"""

from __future__ import annotations

import fcntl
import json
import os
import platform
import time
from pathlib import Path

from suregrip.errors import InputError

LOCK = "run.lock"


class RunBusy(InputError):
    """Another process is writing this run."""


class RunLock:
    """`with RunLock(folder):` the only writer of that run folder, or RunBusy at once."""

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise RunBusy(f"{self.path.parent}: another labrun ({holder}) is writing this run; wait for it to end "
                          "or stop it, then labrun resume it") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(writer()).encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def writer() -> dict:
    """Who is writing: pid, host and when it started (also kept in the manifest, with a heartbeat)."""
    return {"pid": os.getpid(), "host": platform.node(), "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
        return f"pid {int(info['pid'])} on {info['host']}, since {info['since']}"
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        return "pid unknown"
