"""Fill depth holes by linear interpolation between the nearest valid pixels (vectorised).

Holes are sparse (speckle, stereo shadows), so the work is done per hole, not per pixel: each
maximal run of holes in a row (or column) shares its two bounding valid pixels, found from the
sorted hole indices alone. One pass over the image finds the holes; everything after is O(holes).
"""

from __future__ import annotations

import numpy as np


def _interp_runs(z_flat: np.ndarray, pos: np.ndarray, line: np.ndarray, length: int,
                 stride_pos: int, stride_line: int) -> np.ndarray:
    """Linear interpolation at holes listed in line-major order (pos along the line, line index).

    Consecutive holes in one line form a run; the valid pixels bounding it are pos_start - 1 and
    pos_end + 1 when inside the line. One-sided runs take the one neighbour, runs with none NaN.
    """
    n = pos.size
    new = np.empty(n, bool)
    new[0] = True
    np.not_equal(pos[1:], pos[:-1] + 1, out=new[1:])
    new[1:] |= line[1:] != line[:-1]
    starts = np.flatnonzero(new)
    run = np.cumsum(new) - 1
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:] - 1
    ends[-1] = n - 1
    prev = (pos[starts] - 1)[run]
    nxt = (pos[ends] + 1)[run]
    has_p, has_n = prev >= 0, nxt < length
    base = line * stride_line
    zp = z_flat[base + np.maximum(prev, 0) * stride_pos]
    zn = z_flat[base + np.minimum(nxt, length - 1) * stride_pos]
    t = (pos - prev) / np.maximum(nxt - prev, 1)
    out = np.where(has_p & has_n, zp + (zn - zp) * t, np.where(has_p, zp, zn))
    out[~(has_p | has_n)] = np.nan
    return out


def fill_holes_inplace(z_mm: np.ndarray, valid: np.ndarray | None = None,
                       holes: np.ndarray | None = None) -> np.ndarray:
    """fill_holes on a C-contiguous float32 image, writing into it; returns the flat hole indices.

    Give either the valid mask or the sorted flat indices of the holes (if already known).
    """
    h, w = z_mm.shape
    if holes is None:
        holes = np.flatnonzero(~np.asarray(valid, dtype=bool))
    if holes.size == 0:
        return holes
    rows, cols = np.divmod(holes, w)
    z_flat = z_mm.reshape(-1)
    by_row = _interp_runs(z_flat, cols, rows, w, 1, w)
    order = np.argsort(cols.astype(np.uint16) if w <= 65536 else cols, kind="stable")  # column-major
    by_col = np.empty_like(by_row)
    by_col[order] = _interp_runs(z_flat, rows[order], cols[order], h, w, 1)
    z_flat[holes] = np.fmax(by_row, by_col)
    return holes


def fill_holes(z_mm: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Interpolate along the row and along the column of each hole and keep the farther value.

    A stereo camera loses the wall in the shadow beside a protrusion; along a row that shadow
    would be bridged by a ramp from wall to hold, along a column by the wall itself. Keeping the
    farther value fills occlusion shadows with the background and leaves random speckle, where
    both agree, unchanged. Only the holes are computed; NaN where a hole has no valid pixel in its
    row or column.
    """
    z = np.array(z_mm, dtype=np.float32, order="C")
    fill_holes_inplace(z, np.asarray(valid, dtype=bool))
    return z
