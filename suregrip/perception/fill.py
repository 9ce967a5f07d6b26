"""Fill depth holes by linear interpolation between the nearest valid pixels (vectorised)."""

from __future__ import annotations

import numpy as np


def _interp_rows(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Row-wise linear interpolation across invalid runs; NaN where a row has no valid pixel."""
    h, w = z.shape
    cols = np.broadcast_to(np.arange(w), (h, w))
    prev = np.maximum.accumulate(np.where(valid, cols, -1), axis=1)
    nxt = np.minimum.accumulate(np.where(valid, cols, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    zp = np.where(prev >= 0, z[rows, np.clip(prev, 0, w - 1)], np.nan)
    zn = np.where(nxt < w, z[rows, np.clip(nxt, 0, w - 1)], np.nan)
    span = np.maximum(nxt - prev, 1)
    t = (cols - prev) / span
    both = zp + (zn - zp) * t
    out = np.where(np.isnan(zp), zn, np.where(np.isnan(zn), zp, both))
    return np.where(valid, z, out)


def fill_holes(z_mm: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Interpolate along rows and along columns and keep the farther of the two.

    A stereo camera loses the wall in the shadow beside a protrusion; along a row that shadow
    would be bridged by a ramp from wall to hold, along a column by the wall itself. Keeping the
    farther value fills occlusion shadows with the background and leaves random speckle, where
    both agree, unchanged.
    """
    z = np.asarray(z_mm, dtype=np.float32)
    by_row = _interp_rows(z, valid)
    by_col = _interp_rows(z.T, valid.T).T
    filled = np.fmax(by_row, by_col)
    return np.where(valid, z, filled)
