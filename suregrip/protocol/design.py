"""Expand a protocol into its trials: full factorial x repetitions, in the order the protocol asks.

The expansion depends only on the protocol and the seed, so a resumed run re-derives the same list.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from suregrip.errors import InputError
from suregrip.protocol.schema import MAX_SEED, Protocol


@dataclass(frozen=True)
class Trial:
    trial: int                   # 1-based position in the run
    rep: int                     # 1-based repetition of its condition
    factors: dict = field(default_factory=dict)

    def condition(self, protocol: Protocol) -> dict:
        return {**protocol.fixed, **self.factors}


def check_seed(seed: object, where: str = "--seed") -> int | None:
    """A seed is a whole number from 0 to 2**63 - 1 (what numpy's generators take), or None."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise InputError(f"{where} must be a whole number from 0 to {MAX_SEED}, got {seed!r}")
    return seed


def expand(protocol: Protocol, seed: int | None = None) -> list[Trial]:
    """The trials in run order; a protocol's model has already bounded their number (max_trials)."""
    names = list(protocol.factors)
    combos = [dict(zip(names, levels, strict=True)) for levels in itertools.product(*protocol.factors.values())]
    if not combos:
        combos = [{}]
    cells = [(c, rep) for c in combos for rep in range(1, protocol.repetitions + 1)]
    s = protocol.order.seed if seed is None else seed
    rng = np.random.default_rng(0 if s is None else s)
    kind = protocol.order.kind
    if kind == "randomised":
        cells = [cells[i] for i in rng.permutation(len(cells))]
    elif kind == "blocked":
        by = protocol.order.by
        ordered = []
        for level in protocol.factors[by]:
            block = [cell for cell in cells if cell[0][by] == level]
            ordered.extend(block[i] for i in rng.permutation(len(block)))
        cells = ordered
    return [Trial(i + 1, rep, dict(c)) for i, (c, rep) in enumerate(cells)]
