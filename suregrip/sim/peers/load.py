"""What a gauge peer measures: a hand pull that starts at each zero, peaks, and lets go.

Every peer gauge (Mark-10, IMADA, Modbus) reads its force from one of these, in newtons of
tension; the peer converts to its own unit and sign, as the real instrument does.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np


@dataclass
class PullCycle:
    """Tension rising to a random peak over rise_s after each `restart()`, then dropping to a rest value."""

    peak_N: float = 12.0
    scatter: float = 0.1
    rise_s: float = 0.4
    rest_N: float = 0.05
    noise_N: float = 0.01
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)
    _t0: float = field(init=False, repr=False)
    _peak: float = field(init=False, repr=False)
    _lock: threading.Lock = field(init=False, repr=False, default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self.restart()

    def restart(self, now_s: float | None = None) -> None:
        """A new pull begins (the gauge was zeroed): new peak, time from now."""
        with self._lock:
            self._t0 = time.monotonic() if now_s is None else now_s
            self._peak = self.peak_N * float(np.exp(self._rng.normal(0.0, self.scatter)))

    def force_N(self, now_s: float | None = None) -> float:
        now = time.monotonic() if now_s is None else now_s
        with self._lock:
            t = max(0.0, now - self._t0)
            if t <= self.rise_s:
                f = self._peak * (t / self.rise_s) ** 1.3
            else:
                f = self.rest_N
            return f + float(self._rng.normal(0.0, self.noise_N))


@dataclass
class Constant:
    """A fixed load (a dead weight on the hook); for byte-level tests that want a known value."""

    value_N: float = 0.0

    def restart(self, now_s: float | None = None) -> None:
        pass

    def force_N(self, now_s: float | None = None) -> float:
        return self.value_N


class Counting:
    """A load that numbers its samples: the k-th is (k mod modulo) x step_N, so each streamed line says which
    one it is, and a lost, doubled or mangled line is a break in the sequence (gauge tests, bench_gauge)."""

    def __init__(self, step_N: float, modulo: int) -> None:
        self.step_N, self.modulo, self.k = step_N, modulo, 0

    def restart(self, now_s: float | None = None) -> None:
        pass

    def force_N(self, now_s: float | None = None) -> float:
        value = (self.k % self.modulo) * self.step_N
        self.k += 1
        return value
