"""Small gaps of a wall map filled: a map cell is finer than the camera's pixel pitch, so seen cells
of a row or column are often one or two cells apart.

A run of at most max_gap unseen cells between two seen cells of one row (or column) is interpolated
linearly between them, unless the two ends are more than max_step_mm per cell apart: such a jump
is an occlusion edge (the wall seen past a hold's rim), and stays unseen. A cell in a run of its
row and of its column gets the mean of the two.

`fill_gaps` is one compiled sweep of the map, row by row; `fill_gaps_numpy` is its plain numpy
twin, which the tests hold it to.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _fill_run(z0: np.float32, z1: np.float32, span: int, max_step_mm: float, out: np.ndarray, at: int,
              step: int) -> None:
    """The span - 1 cells between two seen cells span apart (out[at + k * step], k = 1 .. span - 1)
    interpolated, unless the ends are more than max_step_mm a cell apart; averaged with a value the
    other direction already wrote there."""
    dz = z1 - z0
    if abs(dz) > np.float32(max_step_mm * span):
        return
    for k in range(1, span):
        v = z0 + np.float32(k / span) * dz
        o = out[at + k * step]
        out[at + k * step] = v if np.isnan(o) else np.float32(0.5) * (o + v)


@njit(cache=True, nogil=True)
def _fill_all(relief: np.ndarray, out: np.ndarray, max_gap: int, max_step_mm: float) -> None:
    """One sweep, row by row (a column read cell by cell strides the whole map through the cache):
    each seen cell closes its row's run since the row's last seen cell and its column's run since
    the column's last seen row (`last_row`). A cell's row run is written before any column run
    reaches it (that needs a seen cell in a later row), so the order is rows first, as the twin's."""
    rows, cols = relief.shape
    flat, flat_out = relief.reshape(-1), out.reshape(-1)
    last_row = np.full(cols, -1, np.int64)
    for r in range(rows):
        last_col = -1
        for c in range(cols):
            z = relief[r, c]
            if not np.isfinite(z):
                continue
            span = c - last_col
            if last_col >= 0 and 1 < span <= max_gap + 1:
                _fill_run(relief[r, last_col], z, span, max_step_mm, flat_out, r * cols + last_col, 1)
            top = last_row[c]
            span = r - top
            if top >= 0 and 1 < span <= max_gap + 1:
                _fill_run(flat[top * cols + c], z, span, max_step_mm, flat_out, top * cols + c, cols)
            last_col = c
            last_row[c] = r


def fill_gaps(relief: np.ndarray, max_gap: int, max_step_mm: float) -> np.ndarray:
    """The relief (float32, NaN unseen) with its small gaps filled (see the module's text)."""
    relief = np.ascontiguousarray(relief, np.float32)
    out = relief.copy()
    _fill_all(relief, out, max_gap, max_step_mm)
    return out


def _fill_gaps_axis(a: np.ndarray, seen: np.ndarray, axis: int, max_gap: int,
                    max_step_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation across runs of <= max_gap unseen cells between two seen cells of a line.

    The runs are found with shifted boolean slices over the grid (cheap byte arithmetic), values
    computed at those cells only. Returns (flat indices, values) of the filled cells.
    """
    size = a.shape[axis]
    cols = a.shape[1]
    stride = cols if axis == 0 else 1
    flat = a.reshape(-1)
    idx, val = [], []

    def part(arr: np.ndarray, start: int, stop: int) -> np.ndarray:
        return arr[start:stop] if axis == 0 else arr[:, start:stop]

    for n in range(1, max_gap + 1):          # a run of n unseen cells between lines i and i + n + 1
        w = size - n - 1
        if w <= 0:
            break
        run = part(seen, 0, w) & part(seen, n + 1, size)
        for k in range(1, n + 1):
            run &= ~part(seen, k, k + w)
        i, j = np.nonzero(run)
        if not i.size:
            continue
        start = i * cols + j                 # flat index of the seen cell before the run
        zl, zr = flat[start], flat[start + (n + 1) * stride]
        step = zr - zl
        good = np.abs(step) <= np.float32(max_step_mm * (n + 1))    # steeper: an occlusion edge, left unseen
        start, zl, step = start[good], zl[good], step[good]
        for k in range(1, n + 1):
            idx.append(start + k * stride)
            val.append(zl + np.float32(k / (n + 1)) * step)
    if not idx:
        return np.zeros(0, np.int64), np.zeros(0, np.float32)
    return np.concatenate(idx), np.concatenate(val)


def fill_gaps_numpy(relief: np.ndarray, max_gap: int, max_step_mm: float) -> np.ndarray:
    """fill_gaps in plain numpy: the runs found with shifted boolean slices over the grid."""
    seen = np.isfinite(relief)
    out = relief.copy()
    flat = out.reshape(-1)
    h_idx, h_val = _fill_gaps_axis(relief, seen, 1, max_gap, max_step_mm)
    v_idx, v_val = _fill_gaps_axis(relief, seen, 0, max_gap, max_step_mm)
    flat[h_idx] = h_val                       # a cell lies in at most one run per direction
    cur = flat[v_idx]
    flat[v_idx] = np.where(np.isnan(cur), v_val, np.float32(0.5) * (cur + v_val))
    return out


