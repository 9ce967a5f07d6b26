"""A labrun child on a pseudo-terminal whose operator prompts are answered only when the test says so.

Without --yes the runner asks the operator before every trial and waits, so a child answered up to
trial k stands still at trial k+1's prompt: a kill or a Ctrl-C then lands at a trial boundary the
test waited for, however fast or slow the machine is. Nothing here measures time.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from tests.waiting import wait_until

PROMPT = b"Enter = done"          # what every confirmation shows beside its instruction


class PromptedRun:
    """`labrun ARGS` with its terminal on a pty; `answer_until` lets it go trial by trial."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        master, slave = os.openpty()
        exe = Path(sys.executable).with_name("labrun")
        env = dict(os.environ, COLUMNS="160", TERM="xterm")
        self.child = subprocess.Popen([str(exe), *args], stdin=slave, stdout=slave, stderr=slave, cwd=cwd, env=env)
        os.close(slave)
        self._master, self._output, self.answered = master, bytearray(), 0
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                chunk = os.read(self._master, 4096)
            except OSError:                          # the child closed its side
                return
            if not chunk:
                return
            self._output += chunk

    @property
    def output(self) -> str:
        return self._output.decode(errors="replace")

    def prompts(self) -> int:
        return self._output.count(PROMPT)

    def waiting(self) -> bool:
        """The child shows a prompt it has not been answered."""
        return self.prompts() > self.answered

    def answer_until(self, done: Callable[[], bool], what: str) -> None:
        """Answer prompts one at a time until done(); return once the child waits at its next prompt."""
        while True:
            wait_until(lambda: done() or self.waiting() or self.child.poll() is not None, what)
            assert self.child.poll() is None, f"labrun ended before {what}:\n{self.output[-2000:]}"
            if done():
                wait_until(self.waiting, f"the prompt after {what}")
                return
            os.write(self._master, b"\n")
            self.answered += 1

    def finish(self) -> int:
        """Answer every prompt until the child ends; its exit code."""
        while self.child.poll() is None:
            wait_until(lambda: self.waiting() or self.child.poll() is not None, "a prompt or the end of the run")
            if self.child.poll() is None:
                os.write(self._master, b"\n")
                self.answered += 1
        self._reader.join(timeout=10)
        self.close()
        return self.child.returncode

    def kill(self) -> None:
        self.child.send_signal(signal.SIGKILL)
        self.child.wait(timeout=60)
        self.close()

    def interrupt(self) -> int:
        """Ctrl-C at the prompt it waits at; the exit code."""
        self.child.send_signal(signal.SIGINT)
        code = self.child.wait(timeout=60)
        self._reader.join(timeout=10)
        self.close()
        return code

    def close(self) -> None:
        try:
            os.close(self._master)
        except OSError:
            pass


def trial_ends(out: Path) -> int:
    """trial_end events in the journal of the one run below `out` (0 before it exists)."""
    journals = list(out.glob("*/*/journal.jsonl"))
    return journals[0].read_text().count('"trial_end"') if journals else 0
