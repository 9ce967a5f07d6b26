"""Fill depth holes by linear interpolation between the nearest valid pixels (vectorised)."""

from __future__ import annotations

import numpy as np


def _interp_along_rows(z: np.ndarray, valid: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """At the holes (rows, cols): linear interpolation between the valid pixels left and right of each."""
    h, w = z.shape
    idx = np.arange(w, dtype=np.int32)
    prev = np.maximum.accumulate(np.where(valid, idx, -1), axis=1)[rows, cols]
    nxt = np.minimum.accumulate(np.where(valid, idx, w)[:, ::-1], axis=1)[:, ::-1][rows, cols]
    has_p, has_n = prev >= 0, nxt < w
    zp = z[rows, np.clip(prev, 0, w - 1)]
    zn = z[rows, np.clip(nxt, 0, w - 1)]
    t = (cols - prev) / np.maximum(nxt - prev, 1)
    out = np.where(has_p & has_n, zp + (zn - zp) * t, np.where(has_p, zp, zn))
    return np.where(has_p | has_n, out, np.nan)


def fill_holes(z_mm: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Interpolate along the row and along the column of each hole and keep the farther value.

    A stereo camera loses the wall in the shadow beside a protrusion; along a row that shadow
    would be bridged by a ramp from wall to hold, along a column by the wall itself. Keeping the
    farther value fills occlusion shadows with the background and leaves random speckle, where
    both agree, unchanged. Only the holes are computed; NaN where a hole has no valid pixel in its
    row or column.
    """
    z = np.array(z_mm, dtype=np.float32)
    rows, cols = np.nonzero(~valid)
    if rows.size == 0:
        return z
    by_row = _interp_along_rows(z, valid, rows, cols)
    by_col = _interp_along_rows(z.T, valid.T, cols, rows)
    z[rows, cols] = np.fmax(by_row, by_col)
    return z
