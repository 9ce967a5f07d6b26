"""Per-cell reduction of a wall map's samples: the median of each cell's top cluster, and its spread.

Samples come as a cell index and a height in whole quanta (integers, so both versions below agree
to the bit). A cell's top cluster is its samples within band_q of its highest one: on a steep flank
a cell's samples spread over cell * tan(slope) of height and are all one surface (all of them are
in the cluster); where the surface overhangs inside the cell, the gripper's tips approach from +z
and meet the top.

`cell_top_medians` is a compiled counting sort (one pass to count, one to scatter, a short sort per
cell); `cell_top_medians_numpy` is its plain numpy twin (one sort of composite keys), which the
tests hold it to.

`bin_cells` is the whole binning of a map's world points, compiled: each sample's cell and height
quantum, the views per cell and the reduction, in one pass over the samples (in numpy these were a
dozen whole-array passes and temporaries); `bin_cells_numpy` is its twin, the same steps as array
arithmetic.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


class Grid(NamedTuple):
    """Where a map's samples fall: on the world's grid of cells centred on multiples of the cell, a
    sample is in column rint(x / cell) - origin_col and row origin_row - rint(y / cell) (so a map of
    part of a view has the whole's cells there, whatever its bounds); its height quantum is
    rint((z - z_lo) / quantum). clip: a sample off the grid goes to the nearest edge cell (the grid
    spans every sample; rounding may step one cell out), else it is dropped. band_q: the top
    cluster's depth in quanta (cell_top_medians)."""

    origin_col: int                  # rint(x / cell) of column 0
    origin_row: int                  # rint(y / cell) of row 0 (the top)
    inv_cell: np.float32             # 1 / cell_mm
    rows: int
    cols: int
    z_lo_mm: np.float32
    inv_quantum: np.float32          # 1 / the height quantum in mm
    band_q: int
    clip: bool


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
def _bucket_medians(cell: np.ndarray, height_q: np.ndarray, count: np.ndarray,
                    band_q: int) -> tuple[np.ndarray, np.ndarray]:
    """cell_top_medians given each cell's number of samples (cells < 0 are left out): the samples
    are bucketed by cell (a counting sort, int32: heights below 2^31 quanta, 33 km at 1/64 mm),
    then each cell's few heights sorted in place."""
    n_cells = count.size
    end = np.empty(n_cells, np.int32)        # first the start of each cell's bucket, after the scatter its end
    total = 0
    for c in range(n_cells):
        end[c] = total
        total += count[c]
    bucket = np.empty(total, np.int32)
    for i in range(cell.size):
        c = cell[i]
        if c >= 0:
            bucket[end[c]] = height_q[i]
            end[c] += 1
    median = np.empty(n_cells)
    spread = np.empty(n_cells)
    s = 0
    for c in range(n_cells):
        e = end[c]
        if e == s:
            median[c] = spread[c] = np.nan
            continue
        if e - s > 16:                     # a coarse cell can hold dozens: quicksort
            bucket[s:e] = np.sort(bucket[s:e])
        for j in range(s + 1, e):          # insertion sort of bucket[s:e] (a no-op once sorted): a few samples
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
        s = e
    return median, spread


@njit(cache=True, nogil=True)
def cell_top_medians(cell: np.ndarray, height_q: np.ndarray, n_cells: int,
                     band_q: int) -> tuple[np.ndarray, np.ndarray]:
    """cell_top_medians_numpy, compiled: a count per cell, then _bucket_medians."""
    count = np.zeros(n_cells, np.int32)
    for c in cell:
        count[c] += 1
    return _bucket_medians(cell, height_q, count, band_q)


def _cells_numpy(x: np.ndarray, y: np.ndarray, z: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """One view's samples as (flat cell index, height quantum), int64, off-grid samples dropped or clipped."""
    col = np.rint(x * grid.inv_cell).astype(np.int32) - np.int32(grid.origin_col)
    row = np.int32(grid.origin_row) - np.rint(y * grid.inv_cell).astype(np.int32)
    if grid.clip:
        np.clip(col, 0, grid.cols - 1, out=col)
        np.clip(row, 0, grid.rows - 1, out=row)
    else:
        keep = (col >= 0) & (col < grid.cols) & (row >= 0) & (row < grid.rows)
        col, row, z = col[keep], row[keep], z[keep]
    cell = row.astype(np.int64) * grid.cols + col
    return cell, np.rint((z - grid.z_lo_mm) * grid.inv_quantum).astype(np.int64)


def bin_cells_numpy(x: np.ndarray, y: np.ndarray, z: np.ndarray, view_starts: np.ndarray,
                    grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(top-cluster median, spread) in quanta (float64, NaN: no sample) and views (uint16) per flat cell.

    x, y, z: (N,) float32 world samples of all views one after the other; view v's are
    view_starts[v]:view_starts[v + 1]. A view counts once in each cell it put a sample in.
    """
    n_cells = grid.rows * grid.cols
    views = np.zeros(n_cells, np.uint16)
    cells, heights = [], []
    for v in range(len(view_starts) - 1):
        s, e = view_starts[v], view_starts[v + 1]
        cell, height_q = _cells_numpy(x[s:e], y[s:e], z[s:e], grid)
        hit = np.zeros(n_cells, bool)
        hit[cell] = True
        views += hit
        cells.append(cell)
        heights.append(height_q)
    median, spread = cell_top_medians_numpy(np.concatenate(cells), np.concatenate(heights), n_cells, grid.band_q)
    return median, spread, views


@njit(cache=True, nogil=True)
def bin_cells(x: np.ndarray, y: np.ndarray, z: np.ndarray, view_starts: np.ndarray,
              grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """bin_cells_numpy, compiled: cell and quantum per sample in float32 as numpy computes them, the
    views counted by remembering each cell's last view, the samples per cell counted on the way, then
    cell_top_medians' buckets (off-grid samples are left out by their cell -1)."""
    n_cells = grid.rows * grid.cols
    views = np.zeros(n_cells, np.uint16)
    last_view = np.full(n_cells, -1, np.int32)
    count = np.zeros(n_cells, np.int32)
    cell = np.empty(x.size, np.int32)
    height_q = np.empty(x.size, np.int32)
    for v in range(view_starts.size - 1):
        for i in range(view_starts[v], view_starts[v + 1]):
            col = np.int32(np.rint(x[i] * grid.inv_cell)) - np.int32(grid.origin_col)
            row = np.int32(grid.origin_row) - np.int32(np.rint(y[i] * grid.inv_cell))
            if grid.clip:
                col = min(max(col, 0), grid.cols - 1)
                row = min(max(row, 0), grid.rows - 1)
            elif col < 0 or col >= grid.cols or row < 0 or row >= grid.rows:
                cell[i] = -1
                continue
            c = row * grid.cols + col
            cell[i] = c
            height_q[i] = np.int32(np.rint((z[i] - grid.z_lo_mm) * grid.inv_quantum))
            count[c] += 1
            views[c] += last_view[c] != v      # branch-free: a cell's samples of one view often follow each other
            last_view[c] = v
    median, spread = _bucket_medians(cell, height_q, count, grid.band_q)
    return median, spread, views
