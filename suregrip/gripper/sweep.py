"""A spine tip's closing sweep against the surface: where it first meets a section profile.

The tip path (GripperModel.tip_path) is sampled against the profile's bins once per gripper and bin
size (`Sweep`); `first_contact` then finds, per finger row, the first sample whose tip is in the
surface, ruling out whole blocks of samples that cannot reach the surface under them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from suregrip.gripper.model import GripperModel

_BLOCK = 10   # sweep samples per block of the first-contact search
_SPAN = 3     # blocks evaluated together in the first pass (nearly every row has its contact there) ...
_SPAN_MORE = 12  # ... and in later passes (the few rows left, which mostly leave and re-enter the surface)
_PREV = np.array([[1], [0]])  # the sample before the first contact, and the contact


@dataclass(frozen=True)
class Span:
    """The n_blocks blocks of sweep samples from each block on, led by the sample before the block
    (its gap refines the contact; it never touches, as the search only reaches a block when those
    before it are clear). Past the end of the sweep the last sample is repeated."""

    n_blocks: int
    j: np.ndarray          # (blocks, C) sample index
    at: np.ndarray         # (2, blocks, C) bin left of the tip, and right of it
    w: np.ndarray          # (2, blocks, C) their interpolation weights 1 - frac and frac (float32)
    v_tip: np.ndarray      # (blocks, C) downward tip position (float32)


@dataclass(frozen=True)
class Sweep:
    """The closing sweep of a tip sampled against profile bins: fixed per gripper, bin size and length.

    The sweep only reads bins bin0 .. bin0 + n_bins - 1 of the outward profile, so only those are
    sampled (bin indices below are relative to bin0). Samples are also grouped in blocks of _BLOCK:
    for each block the bins its samples interpolate between (lo .. lo + width - 1) and the lowest
    the tip gets (v_max), so a whole block can be ruled out against the surface at once.
    """

    phi_deg: np.ndarray    # (S,) sweep angle
    bin0: int              # first bin the sweep reads
    n_bins: int            # bins read from bin0 on
    block_lo: np.ndarray   # (n_blocks,) first bin touched by each block
    block_width: int       # bins touched by a block, at most (lo .. lo + width - 1)
    block_reach: np.ndarray  # (n_blocks,) the block may touch where the surface is <= this (float32)
    spans: tuple[Span, Span]  # of _SPAN blocks (first pass) and _SPAN_MORE blocks (later passes)
    # the contact angle between sample j - 1 and j is phi_from[j] + phi_step[j] * t
    phi_from: np.ndarray   # (2, S): phi_deg[max(j - 1, 0)] and phi_deg[j] - that


def sweep(gripper: GripperModel, step_deg: float, du: float, half: int) -> Sweep:
    """The gripper's tip path (GripperModel.tip_path) and its interpolation weights against bins of du."""
    s_tip, v_tip, phi_deg = gripper.tip_path(step_deg)
    pos = np.clip(s_tip / du, 0, half)
    i0 = np.minimum(np.floor(pos).astype(np.int64), half - 1)
    frac = pos - i0
    f32 = np.float32
    n = len(phi_deg)
    bin0 = int(i0.min())
    i0 = i0 - bin0
    starts = np.arange(0, n, _BLOCK)
    lo = np.minimum.reduceat(i0, starts)
    hi = np.maximum.reduceat(i0, starts) + 1
    width = int((hi - lo).max()) + 1
    v_max = np.maximum.reduceat(v_tip.astype(f32), starts)
    # A block may touch where v_max - surface >= -1e-3 in float32 (1e-3 mm of slack over float32
    # rounding keeps the test conservative): as the difference only falls with the surface, that is
    # surface <= the largest float32 passing the test, one comparison per block.
    def ok(x: np.ndarray) -> np.ndarray:
        return v_max - x >= f32(-1e-3)

    reach = v_max + f32(1e-3)
    while ok(up := np.nextafter(reach, f32(np.inf))).any():
        reach = np.where(ok(up), up, reach)
    while not ok(reach).all():
        reach = np.where(ok(reach), reach, np.nextafter(reach, f32(-np.inf)))
    rest = (1 - frac).astype(f32)
    frac = frac.astype(f32)
    v_tip = v_tip.astype(f32)
    spans = []
    for n_blocks in (_SPAN, _SPAN_MORE):
        j = np.clip(starts[:, None] + np.arange(-1, n_blocks * _BLOCK), 0, n - 1)
        w = np.stack([rest[j], frac[j]])
        w[:, 0, 0] = np.nan    # block 0 has no sample before it: its lead (sample 0 again) gets a NaN gap
        spans.append(Span(n_blocks, j, np.stack([i0[j], i0[j] + 1]), w, v_tip[j]))
    phi_prev = phi_deg[np.maximum(np.arange(n) - 1, 0)]
    sw = Sweep(phi_deg, bin0, int(i0.max()) + 2, lo, width, reach, (spans[0], spans[1]),
                np.stack([phi_prev, phi_deg - phi_prev]))
    for a in (*dataclasses.astuple(sw), *(x for sp in spans for x in dataclasses.astuple(sp))):
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return sw


def _window_min(x: np.ndarray, n: int) -> np.ndarray:
    """fmin over the n elements from each of x (1-D; the last n - 1 entries are left undefined), by
    doubling windows: a few contiguous passes instead of a gather of every window."""
    out = np.empty_like(x)
    cur, done = x, 1
    while done < n:
        step = min(done, n - done)
        size = len(cur) - step
        cur = np.fmin(cur[:size], cur[step:], out=out[:size] if done + step >= n else None)
        done += step
    if cur is x:
        return x
    return out


@lru_cache(maxsize=64)
def _row_index(n_rows: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """arange(n_rows), and each row's flat offset in (n_rows, width) as a column (read-only, cached)."""
    rows = np.arange(n_rows)
    offset = (rows * width)[:, None]
    rows.flags.writeable = offset.flags.writeable = False
    return rows, offset


def _no_contact(n_rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """first_contact's result before any row is searched."""
    return np.zeros(n_rows, np.int64), np.zeros(n_rows, bool), np.zeros((2, n_rows), np.float32)


def first_contact(v_surf: np.ndarray, sw: Sweep) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per finger row, the first sweep sample whose tip is in the surface, whether there is one, and
    the tip's height above the surface (>= 0: in it) at that sample and the one before, (2, rows).

    The same samples and arithmetic as testing all of them (np.argmax over the whole sweep), but a
    block of _BLOCK samples is only evaluated when the deepest its tip gets could reach the
    highest surface under it; most of the sweep stays well clear of the hold. Rows without a
    contact get arbitrary sample and gaps.
    """
    n_rows, width = v_surf.shape
    flat = v_surf.reshape(-1)
    # the lowest surface over block_width bins from each bin (v_surf rows end in block_width - 1 NaN
    # bins, so no window reaches into the next row): at least as low as under the block itself
    low = _window_min(flat, sw.block_width).reshape(n_rows, width)[:, sw.block_lo]  # (rows, blocks), NaN: no data
    maybe = low <= sw.block_reach
    block = maybe.argmax(axis=1)
    todo = maybe.any(axis=1).nonzero()[0]
    all_rows, row_offset = _row_index(n_rows, width)
    if todo.size < n_rows:
        block = block.take(todo)
        row_offset = (todo * width)[:, None]
    first = contact = gaps = None
    # from each row's first candidate block on, a span of blocks at a time: a block in between that
    # the bound rules out holds no contact anyway, and the contact is nearly always in the first span;
    # the samples of a span, and what they read, come as whole rows of the span tables
    span = sw.spans[0]
    while todo.size:
        at = span.at.take(block, axis=1)
        at += row_offset                                             # flat index of the bins about the tip
        vs = flat.take(at)
        vs *= span.w.take(block, axis=1)
        vs = np.add(vs[0], vs[1], out=vs[0])                         # the surface under the tip
        gap = np.subtract(span.v_tip.take(block, axis=0), vs, out=vs)
        below = gap >= 0
        at_first = below.argmax(axis=1)
        rows = all_rows[: todo.size]
        hit = below[rows, at_first]                                   # any sample below
        j = span.j[block, at_first]
        g = gap[rows, at_first - _PREV]          # the span's lead sample when the first is its own
        if first is None and todo.size == n_rows:                    # the first pass, over every row
            first, contact, gaps = j, hit, g
        else:
            if first is None:
                first, contact, gaps = _no_contact(n_rows)
            first[todo] = j
            contact[todo] = hit
            gaps[:, todo] = g
        if hit.all():
            break
        miss, start = todo[~hit], block[~hit]
        cleared = np.arange(maybe.shape[1]) < (start + span.n_blocks)[:, None]
        span = sw.spans[1]
        left = maybe[miss]
        left &= ~cleared
        more = left.any(axis=1)
        todo = miss[more]
        block = left[more].argmax(axis=1)
        row_offset = (todo * width)[:, None]
    if first is None:                                                # no row can touch
        first, contact, gaps = _no_contact(n_rows)
    return first, contact, gaps
