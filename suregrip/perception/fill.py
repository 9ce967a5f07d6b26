"""Fill depth holes by linear interpolation between the nearest measured pixels of their row and column.

A stereo camera loses the wall in the shadow beside a protrusion; along a row that shadow would be
bridged by a ramp from wall to hold, along a column by the wall itself. Each hole takes the farther
(larger) of its row's and its column's value, so occlusion shadows are filled with the background
and random speckle, where both agree, is unchanged. A hole with a measurement on only one side of
a line takes that one; with none on either side of either line it is NaN.

`hole_fill_values` is compiled: it fills only the holes it is given (the pipeline asks for those
inside its candidate windows), looking past unlisted holes to the nearest measured pixel, so its
values are those of the whole image's fill whichever holes are asked for. Holes of one run of a
row, or of a column, share their two bounds, so the cost is per hole, not per run length.
`fill_holes_numpy` is its plain numpy twin (running maxima of the measured pixels' positions),
which the tests hold it to bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def _measured(d: np.ndarray) -> np.ndarray:
    """Which depths are measurements: positive, and finite for float images."""
    return d > 0 if d.dtype.kind in "iu" else np.isfinite(d) & (d > 0)


@njit(cache=True, nogil=True)
def _between(z_before: np.float32, z_after: np.float32, before: int, after: int, at: int, n: int) -> float:
    """The value at position `at` of a line of n pixels whose nearest measurements are at `before`
    (-1: none) and `after` (n: none), of depths z_before, z_after: linear between them (the float32
    difference over the float64 distance), the one there is, or NaN."""
    has_before, has_after = before >= 0, after < n
    if has_before and has_after:
        slope = np.float64(np.float32(z_after - z_before)) / np.float64(after - before)
        return np.float64(z_before) + slope * np.float64(at - before)
    if has_before:
        return np.float64(z_before)
    if has_after:
        return np.float64(z_after)
    return np.nan


@njit(cache=True, nogil=True)
def _depth(depth: np.ndarray, i: int, scale: np.float32) -> np.float32:
    """A pixel's depth in float32, times scale (as the pipeline converts a frame)."""
    z = np.float32(depth[i])
    return z * scale if scale != np.float32(1.0) else z


@njit(cache=True, nogil=True)
def _run_bounds(measured: np.ndarray, origin: int, step: int, at: int, n: int) -> tuple[int, int]:
    """On the line of n pixels origin + k * step (flat), the nearest measured pixels before and after
    position `at`: (-1 when none before, n when none after)."""
    before = at - 1
    while before >= 0 and not measured[origin + before * step]:
        before -= 1
    after = at + 1
    while after < n and not measured[origin + after * step]:
        after += 1
    return before, after


@njit(cache=True, nogil=True)
def _fill_listed(depth: np.ndarray, measured: np.ndarray, holes: np.ndarray, h: int, w: int,
                 scale: np.float32, out: np.ndarray) -> None:
    """out[i]: the fill of hole holes[i] (flat, ascending). The run a hole lies in is known from the
    previous hole of its row (and, per column, of its column) when that one's far bound lies past it;
    else its bounds are scanned for."""
    left, right, run_row = -1, -1, -1
    up = np.full(w, -1, np.int64)          # per column: the bounds of the last run met in it
    down = np.full(w, -1, np.int64)
    for i in range(holes.size):
        f = holes[i]
        y, x = f // w, f % w
        if y != run_row or right <= x:     # a new run of this row
            left, right = _run_bounds(measured, y * w, 1, x, w)
            run_row = y
        if down[x] <= y:                   # a new run of this column
            up[x], down[x] = _run_bounds(measured, x, w, y, h)
        z_l = _depth(depth, y * w + left, scale) if left >= 0 else np.float32(0.0)
        z_r = _depth(depth, y * w + right, scale) if right < w else np.float32(0.0)
        z_u = _depth(depth, up[x] * w + x, scale) if up[x] >= 0 else np.float32(0.0)
        z_d = _depth(depth, down[x] * w + x, scale) if down[x] < h else np.float32(0.0)
        along_row = _between(z_l, z_r, left, right, x, w)
        along_col = _between(z_u, z_d, up[x], down[x], y, h)
        out[i] = along_col if np.isnan(along_row) or along_col > along_row else along_row


def hole_fill_values(depth_flat: np.ndarray, holes: np.ndarray, shape: tuple[int, int],
                     scale: float = 1.0, valid_flat: np.ndarray | None = None) -> np.ndarray:
    """The fill (float64, NaN if none) at the listed holes (flat indices, ascending; any subset of
    the image's holes). depth_flat: the flat image in any dtype, depth = depth_flat * scale in
    float32; valid_flat: which pixels are measured (default: positive finite depth)."""
    h, w = shape
    holes = np.ascontiguousarray(holes, dtype=np.int64)
    out = np.empty(holes.size)
    if holes.size:
        measured = _measured(depth_flat) if valid_flat is None else np.asarray(valid_flat, dtype=bool)
        _fill_listed(depth_flat, measured, holes, h, w, np.float32(scale), out)
    return out


def fill_holes_inplace(z_mm: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """fill_holes on a C-contiguous float32 image, writing into it; returns the flat hole indices."""
    valid_flat = np.asarray(valid, dtype=bool).reshape(-1)
    holes = np.flatnonzero(~valid_flat)
    if holes.size:
        z_flat = z_mm.reshape(-1)
        z_flat[holes] = hole_fill_values(z_flat, holes, z_mm.shape, 1.0, valid_flat)
    return holes


def fill_holes(z_mm: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """A float32 copy of the image with every hole (not valid) filled; NaN where a hole has no
    measured pixel in its row or its column."""
    z = np.array(z_mm, dtype=np.float32, order="C")
    fill_holes_inplace(z, np.asarray(valid, dtype=bool))
    return z


def _line_fill_numpy(z: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """Along each row of (h, w) float32 z: every pixel's value between the row's nearest measured
    pixels before and after it (as _between), float64."""
    h, w = z.shape
    pos = np.broadcast_to(np.arange(w), (h, w))
    before = np.maximum.accumulate(np.where(measured, pos, -1), axis=1)
    after = np.minimum.accumulate(np.where(measured, pos, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    z_before = np.where(before >= 0, z[rows, np.clip(before, 0, w - 1)], np.float32(0.0))
    z_after = np.where(after < w, z[rows, np.clip(after, 0, w - 1)], np.float32(0.0))
    has_before, has_after = before >= 0, after < w
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (z_after - z_before).astype(np.float32).astype(np.float64) / (after - before)
        ramp = z_before.astype(np.float64) + slope * (pos - before)
    one = np.where(has_before, z_before, np.where(has_after, z_after, np.float32(np.nan))).astype(np.float64)
    return np.where(has_before & has_after, ramp, one)


def fill_holes_numpy(depth: np.ndarray, valid: np.ndarray | None = None, scale: float = 1.0) -> np.ndarray:
    """hole_fill_values' twin on a whole (h, w) image: every pixel's fill (float64; measured pixels
    too, which the caller ignores), the larger of its row's and its column's (NaN if neither)."""
    measured = _measured(depth) if valid is None else np.asarray(valid, dtype=bool)
    z = depth.astype(np.float32)
    if np.float32(scale) != np.float32(1.0):
        z *= np.float32(scale)
    along_row = _line_fill_numpy(z, measured)
    along_col = _line_fill_numpy(z.T, measured.T).T
    return np.where(np.isnan(along_row) | (along_col > along_row), along_col, along_row)
