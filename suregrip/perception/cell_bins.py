"""Per-cell reduction of a wall map's samples: the median of each cell's top cluster, and its spread.

Samples come as a cell index and a height in whole quanta (integers, so both versions below agree
to the bit). A cell's top cluster is its samples within band_q of its highest one: on a steep flank
a cell's samples spread over cell * tan(slope) of height and are all one surface (all of them are
in the cluster); where the surface overhangs inside the cell, the gripper's tips approach from +z
and meet the top.

`cell_top_medians` is a compiled counting sort (one pass to count, one to scatter, a short sort per
cell); `cell_top_medians_numpy` is its plain numpy twin (one sort of composite keys), which the
tests hold it to.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def cell_top_medians_numpy(cell: np.ndarray, height_q: np.ndarray, n_cells: int,
                           band_q: int) -> tuple[np.ndarray, np.ndarray]:
    """(median of the top cluster, max - min), float64 in quanta per cell, NaN where a cell has no sample.

    cell: (N,) int64 in [0, n_cells); height_q: (N,) int64 >= 0.
    """
    median = np.full(n_cells, np.nan)
    spread = np.full(n_cells, np.nan)
    if cell.size == 0:
        return median, spread
    bits = max(int(height_q.max()).bit_length(), 1)
    keys = np.sort((cell.astype(np.int64) << bits) | height_q)
    cell_s, z_s = keys >> bits, keys & ((1 << bits) - 1)
    first = np.flatnonzero(np.r_[True, cell_s[1:] != cell_s[:-1]])
    last = np.r_[first[1:], keys.size] - 1
    cells = cell_s[first]
    z_max = z_s[last]
    # the first sample of the cell within band_q of its highest
    lo = np.searchsorted(keys, (cells << bits) | np.maximum(z_max - band_q, 0))
    n_top = last + 1 - lo
    median[cells] = 0.5 * (z_s[lo + (n_top - 1) // 2] + z_s[lo + n_top // 2])
    spread[cells] = z_max - z_s[first]
    return median, spread


@njit(cache=True, nogil=True)
def cell_top_medians(cell: np.ndarray, height_q: np.ndarray, n_cells: int,
                     band_q: int) -> tuple[np.ndarray, np.ndarray]:
    """cell_top_medians_numpy, compiled: the samples are bucketed by cell (a counting sort), then each
    cell's few heights are sorted in place (insertion sort)."""
    start = np.zeros(n_cells + 1, np.int64)
    for c in cell:
        start[c + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    bucket = np.empty(cell.size, np.int64)
    for i in range(cell.size):
        c = cell[i]
        bucket[fill[c]] = height_q[i]
        fill[c] += 1
    median = np.full(n_cells, np.nan)
    spread = np.full(n_cells, np.nan)
    for c in range(n_cells):
        s, e = start[c], start[c + 1]
        if e == s:
            continue
        if e == s + 1:                     # most cells of a single view: one sample
            median[c] = bucket[s]
            spread[c] = 0.0
            continue
        for j in range(s + 1, e):          # insertion sort of bucket[s:e]: a cell holds a few samples
            v, q = bucket[j], j - 1
            while q >= s and bucket[q] > v:
                bucket[q + 1] = bucket[q]
                q -= 1
            bucket[q + 1] = v
        top = bucket[e - 1]
        lo = s
        while bucket[lo] < top - band_q:
            lo += 1
        k = e - lo
        median[c] = 0.5 * (bucket[lo + (k - 1) // 2] + bucket[lo + k // 2])
        spread[c] = top - bucket[s]
    return median, spread
