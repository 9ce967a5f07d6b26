"""The slope at each contact: a weighted line fit of the section over the fit window around it.

A kink (the top edge of a hold, or where its flank meets the wall) inside the window bends a
straight fit; then the half of the window on the far side of the kink, which still holds the
contact, fits better and is used instead. Per contact three weighted least-squares lines of v
against s (the whole window, its leading and its trailing half) and their residuals decide.

`window_slopes` is compiled, one row (contact) at a time; `window_slopes_numpy` is its plain numpy
twin (all rows and all three fits as whole-array passes), which the tests hold it to. Both sum over
the window's bins in bin order, so their sums are the same.
"""

from __future__ import annotations

import numpy as np
from numba import njit

KINK_OVERLAP_MM = 1.0       # each half-window reaches this far past the contact
KINK_RMS_RATIO = 1.5        # the full window is bent when its residual exceeds a half's by this much ...
KINK_RMS_FLOOR_MM = 0.4     # ... plus this (1 mm depth steps and noise leave ~0.3 mm on a straight flank)
MIN_FIT_POINTS = 4          # bins with points a line needs


def _wls(buf: np.ndarray, sv: np.ndarray) -> np.ndarray:
    """Weighted least-squares slope dv/ds and residual RMS of several fits over the window axis (-2).

    buf is (4, fits, window, rows) with the weights of each fit in buf[0], the rest scratch; sv is
    (s, v) (2, window, rows). Returns (slope, rms) (2, fits, rows), NaN where fewer than
    MIN_FIT_POINTS bins hold points.
    """
    w = buf[0]
    np.multiply(w, sv[:, None], out=buf[1:3])                         # w s, w v
    np.greater(w, 0, out=buf[3])                                      # 1.0 where a bin holds points
    sums = np.add.reduce(buf, axis=2)                                 # (4, fits, rows)
    mean = sums[1:3] / sums[0]                                        # (2, fits, rows): of s and v
    d = np.subtract(sv[:, None], mean[:, :, None, :], out=buf[1:3])   # (ds, dv)
    ds, dv = d
    wds = np.multiply(w, ds, out=buf[3])
    den = np.add.reduce(np.multiply(ds, wds, out=ds), axis=1)         # sum of (w ds) ds
    num = np.add.reduce(np.multiply(wds, dv, out=wds), axis=1)        # sum of (w ds) dv
    out = np.empty((2, *w.shape[::2]))
    slope = np.divide(num, den, out=out[0])
    ds = np.subtract(sv[0], mean[0][:, None, :], out=ds)              # ds again (its buffer was reused)
    tmp = buf[3]
    res = np.subtract(dv, np.multiply(slope[:, None, :], ds, out=tmp), out=dv)
    res2 = np.multiply(w, res, out=tmp)
    res2 *= res
    rms = np.add.reduce(res2, axis=1, out=out[1])
    rms /= sums[0]
    np.sqrt(rms, out=rms)
    np.copyto(out, np.nan, where=sums[3] < MIN_FIT_POINTS)
    return out


def window_slopes_numpy(weights: np.ndarray, s_mm: np.ndarray, v_mm: np.ndarray,
                        contact_s_mm: np.ndarray) -> np.ndarray:
    """window_slopes in whole-array numpy passes."""
    n_band, n_rows = weights.shape
    buf = np.empty((4, 3, n_band, n_rows))
    buf[0, 0] = weights
    buf[0, 1] = weights * (s_mm <= contact_s_mm + KINK_OVERLAP_MM)
    buf[0, 2] = weights * (s_mm >= contact_s_mm - KINK_OVERLAP_MM)
    with np.errstate(invalid="ignore", divide="ignore"):
        (slope, slope_in, slope_out), (rms, rms_in, rms_out) = _wls(buf, np.stack([s_mm, v_mm]))
    # the better half, by its residual (a half without a fit loses); used only where one half has a fit
    best_rms = np.fmin(rms_in, rms_out)
    best_half = np.where(rms_in == best_rms, slope_in, slope_out)
    bound = best_rms * KINK_RMS_RATIO + KINK_RMS_FLOOR_MM
    # bent: the whole window's residual (none counts as infinite) above the bound of a half that has one
    bent = np.fmin(rms, np.inf) > bound
    return np.where(bent, best_half, slope)


@njit(cache=True, nogil=True, error_model="numpy")
def _line(weights: np.ndarray, s: np.ndarray, v: np.ndarray, r: int, lo: float, hi: float) -> tuple[float, float]:
    """(slope, rms) of row r's weighted line over the bins with lo <= s <= hi (NaN: too few points),
    with _wls's arithmetic."""
    n_band = weights.shape[0]
    total = sum_s = sum_v = 0.0
    n = 0
    for k in range(n_band):
        w = weights[k, r] * (lo <= s[k, r] <= hi)
        total += w
        sum_s += w * s[k, r]
        sum_v += w * v[k, r]
        n += w > 0
    if n < MIN_FIT_POINTS:
        return np.nan, np.nan
    mean_s, mean_v = sum_s / total, sum_v / total
    den = num = 0.0
    for k in range(n_band):
        w = weights[k, r] * (lo <= s[k, r] <= hi)
        ds = s[k, r] - mean_s
        wds = w * ds
        den += ds * wds
        num += wds * (v[k, r] - mean_v)
    slope = num / den
    res2 = 0.0
    for k in range(n_band):
        w = weights[k, r] * (lo <= s[k, r] <= hi)
        res = (v[k, r] - mean_v) - slope * (s[k, r] - mean_s)
        res2 += w * res * res
    return slope, np.sqrt(res2 / total)


@njit(cache=True, nogil=True, error_model="numpy")
def window_slopes(weights: np.ndarray, s_mm: np.ndarray, v_mm: np.ndarray, contact_s_mm: np.ndarray) -> np.ndarray:
    """Per contact (column) the slope dv/ds of its window: the whole window's line, unless that line
    is bent by a kink and a half (reaching KINK_OVERLAP_MM past the contact) fits better.

    weights, s_mm, v_mm: (bins, contacts) float64, the weight of each window bin (0: left out), its
    outward position and its downward height; contact_s_mm: (contacts,). NaN where no line fits.
    """
    n_rows = weights.shape[1]
    out = np.empty(n_rows)
    for r in range(n_rows):
        slope, rms = _line(weights, s_mm, v_mm, r, -np.inf, np.inf)
        slope_in, rms_in = _line(weights, s_mm, v_mm, r, -np.inf, contact_s_mm[r] + KINK_OVERLAP_MM)
        slope_out, rms_out = _line(weights, s_mm, v_mm, r, contact_s_mm[r] - KINK_OVERLAP_MM, np.inf)
        best_rms = rms_out if np.isnan(rms_in) or rms_out < rms_in else rms_in       # np.fmin
        best_half = slope_in if rms_in == best_rms else slope_out
        whole = np.inf if np.isnan(rms) else rms
        bent = whole > best_rms * KINK_RMS_RATIO + KINK_RMS_FLOOR_MM
        out[r] = best_half if bent else slope
    return out
