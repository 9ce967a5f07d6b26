"""Waiting for an event in tests: a condition polled until it holds, with a generous timeout.

The timeout is a bound on a hang, not a speed requirement: a busy machine only makes the wait longer.
"""

from __future__ import annotations

import time
from collections.abc import Callable

GENEROUS_S = 60.0


def wait_until(condition: Callable[[], object], what: str, timeout_s: float = GENEROUS_S,
               poll_s: float = 0.005) -> None:
    """Return once condition() is truthy; fail the test naming `what` if it never is."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)
