"""Test loads for the gauge peers, and readers of what a streaming peer sent (shared by the gauge tests).

Each load makes a streamed line say something checkable at any machine speed: which sample it is
(Counting), when on the peer's own schedule it was sampled (Ramp), or the next value of a pull (Scripted).
"""

from __future__ import annotations

from collections.abc import Callable

import serial

from suregrip.sim.peers.load import Counting
from tests.waiting import wait_until


class Ramp:
    """Tension rising at slope_N_s from the last zero (or the first sample): a streamed line carries the time
    on the peer's schedule at which it was sampled, so the line period shows in the values at any speed."""

    def __init__(self, slope_N_s: float) -> None:
        self.slope_N_s = slope_N_s
        self.t0: float | None = None

    def restart(self, now_s: float | None = None) -> None:
        self.t0 = now_s

    def force_N(self, now_s: float | None = None) -> float:
        assert now_s is not None                # the peers sample at a time they give
        if self.t0 is None:
            self.t0 = now_s
        return self.slope_N_s * (now_s - self.t0)


class Scripted:
    """A pull given reading by reading: each sample the gauge takes is the next value (the last one held);
    a zero starts the pull again."""

    def __init__(self, values: list[float]) -> None:
        self.values, self.i = list(values), 0

    def restart(self, now_s: float | None = None) -> None:
        self.i = 0

    def force_N(self, now_s: float | None = None) -> float:
        value = self.values[min(self.i, len(self.values) - 1)]
        self.i += 1
        return value


def assert_every_line(forces: list[float], load: Counting, first: int, skipped: int = 0) -> None:
    """The readings are the peer's samples first, first + 1, ... in order: none lost, doubled or mangled. A gap
    is allowed only for lines the peer itself skipped (its thread stalled past its output buffer), counted."""
    ks = [f / load.step_N for f in forces]
    off_grid = [(i, f) for i, (f, k) in enumerate(zip(forces, ks, strict=True)) if abs(k - round(k)) > 1e-6]
    assert not off_grid, off_grid[:5]
    ks = [round(k) for k in ks]
    gaps = [(b - a - 1) % load.modulo for a, b in zip([first - 1, *ks], ks, strict=False)]
    assert sum(gaps) <= skipped, [(i, g) for i, g in enumerate(gaps) if g][:5]


def collect(port: serial.Serial, data: bytearray, enough: Callable[[bytearray], bool], what: str) -> bytearray:
    """Read from port into data until enough(data) holds (an event, with a generous timeout)."""
    def arrived() -> bool:
        data.extend(port.read(max(1, port.in_waiting)))
        return enough(data)

    wait_until(arrived, what)
    return data
