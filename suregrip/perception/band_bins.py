"""The section band test, binning and profile smoothing as compiled loops (numba).

In numpy the band test was a pass per (hold, plane) rectangle, then a list of hits, gathers of a,
b, z and the wall at each, a bin index per hit, three bincounts and the gap bridging and smoothing
in a dozen more passes: at 30-60 holds a frame, most of the sections' time was spent on calls and
on pixels far off the line (a band at 54° fills a twentieth of its bounding rectangle).

On a wall square to the camera a pixel's wall point is its depth z times a linear function of its
ray, so along an image row a point's distance across the line is z * L(x) - K with L linear in x
(and its position along the line z * A(x) - K' alike). For the depths of the hold's window that
bounds x in closed form; the exact test (numpy's float32 arithmetic, no fused multiply-add) runs
branch-free on the pixels left, and each point in the band adds to its bin at once. Off a square
wall every pixel of the rectangle is tested.

`bin_bands_numpy` is bin_bands' plain numpy twin (every pixel of each rectangle, bincounts), which
the tests hold it to bit for bit; `finish_profiles_numpy` is finish_profiles' (np.interp, cumulative
sums).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, uint64


class BandPoints(NamedTuple):
    """The frame's points in the wall frame: (H, W) float32 a (right), b (up), h (relief; hole-filled
    pixels too), and (H, W) bool measured (the camera saw the pixel, not the hole fill)."""

    a_mm: np.ndarray
    b_mm: np.ndarray
    h_mm: np.ndarray
    measured: np.ndarray


class Bands(NamedTuple):
    """The section bands of n holds and P planes: where to look and how to bin.

    rects: (n * P, 4) int64 pixel rectangles x0, y0, x1, y1 (exclusive) that hold band (i, p);
    z_range: (n, 2) float64 depths of hold i's window; centres: (n, 2) float32 wall (a, b) of each
    hold; cos, sin: (P,) float32 of each plane's angle; half_band_mm: float32; reach_mm: a point
    counts within reach_mm of the centre; bin_mm: float32; n_half: bins each side of the centre;
    stride: bins a plane takes in the output (2 n_half + 1 and a spare).
    """

    rects: np.ndarray
    z_range: np.ndarray
    centres: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    half_band_mm: np.float32
    reach_mm: float
    bin_mm: np.float32
    n_half: int
    stride: int


class Bins(NamedTuple):
    """Flat (n * P * stride,) outputs, added to in place: points, measured points, summed relief."""

    count: np.ndarray
    count_observed: np.ndarray
    sums: np.ndarray


class RowCuts(NamedTuple):
    """On a wall square to the camera, how a row's band pixels are bounded in closed form: camera =
    m00, m01, m10, m11, k_a, k_b, fx, fy, ppx, ppy (wall axes and offsets); enabled False elsewhere."""

    camera: np.ndarray
    enabled: bool


def bin_bands_numpy(points: BandPoints, bands: Bands, bins: Bins) -> None:
    """bin_bands in plain numpy: every pixel of every rectangle tested in float32, the band points
    bincounted (no row cuts)."""
    n_planes = len(bands.cos)
    reach_sq = np.float32(bands.reach_mm * bands.reach_mm)
    size = bins.count.size
    for r, (x0, y0, x1, y1) in enumerate(bands.rects.tolist()):
        if x1 <= x0 or y1 <= y0:
            continue
        i, p = divmod(r, n_planes)
        c, s = bands.cos[p], bands.sin[p]
        x = points.a_mm[y0:y1, x0:x1] - bands.centres[i, 0]
        y = points.b_mm[y0:y1, x0:x1] - bands.centres[i, 1]
        within = (np.abs(c * y - s * x) <= bands.half_band_mm) & (x * x + y * y <= reach_sq)
        along = (c * x + s * y)[within]
        k = np.rint(along / bands.bin_mm).astype(np.int64) + r * bands.stride + bands.n_half
        k[k < 0] = size - 1
        bins.count[:] += np.bincount(k, minlength=size)
        bins.count_observed[:] += np.bincount(k, weights=points.measured[y0:y1, x0:x1][within], minlength=size)
        bins.sums[:] += np.bincount(k, weights=points.h_mm[y0:y1, x0:x1][within].astype(np.float64),
                                    minlength=size)


# the bounds are exact in float64; a float32 wall coordinate is off by ~1e-4 mm: widen by far more
_SLACK_MM = 1e-2
_RINT = np.float32(1.5 * 2**23)   # adding and taking off 1.5 * 2^23 rounds a float32 below 2^22 to even


@njit(cache=True, nogil=True, boundscheck=False)
def _span(p0: float, p1: float, inv_p1: float, lo: float, hi: float, xs: int, xe: int) -> tuple[int, int]:
    """The integers x in [xs, xe) with lo <= p0 + p1 * x <= hi, as [start, end) (inv_p1 = 1 / p1)."""
    if p1 == 0.0:
        return (xs, xe) if lo <= p0 <= hi else (xs, xs)
    a, b = (lo - p0) * inv_p1, (hi - p0) * inv_p1
    if p1 < 0.0:
        a, b = b, a
    return max(xs, int(np.ceil(a))), min(xe, int(np.floor(b)) + 1)


@njit(cache=True, nogil=True, boundscheck=False)
def _ray_bounds(z_lo: float, z_hi: float, k: float, h: float) -> tuple[float, float]:
    """The values L with z * L - k within +-h for some z in [z_lo, z_hi] (z_lo > 0): between the
    extremes of (k +- h) / z. A line's test on a row, z * L(x) - k, then bounds x in closed form."""
    inv_lo, inv_hi = 1.0 / z_lo, 1.0 / z_hi
    lo = min((k - h) * inv_lo, (k - h) * inv_hi)
    hi = max((k + h) * inv_lo, (k + h) * inv_hi)
    return lo, hi


@njit(cache=True, nogil=True, boundscheck=False)
def bin_bands(points: BandPoints, bands: Bands, cuts: RowCuts, bins: Bins) -> None:
    """Add every band point of rectangle r = (i * P + p) to bins row r of bins (bin_bands_numpy,
    compiled; with cuts enabled each row's pixels are first bounded in closed form)."""
    a, b, rel, measured = points.a_mm, points.b_mm, points.h_mm, points.measured
    rects, z_range, centres, cos, sin = bands.rects, bands.z_range, bands.centres, bands.cos, bands.sin
    half_band, reach, bin_mm, n_half, stride = bands.half_band_mm, bands.reach_mm, bands.bin_mm, bands.n_half, \
        bands.stride
    reach_sq = np.float32(reach * reach)
    count, count_obs, sums = bins.count, bins.count_observed, bins.sums
    camera, square = cuts.camera, cuts.enabled
    n_planes = cos.shape[0]
    m00, m01, m10, m11, k_a, k_b, fx, fy, ppx, ppy = (camera[0], camera[1], camera[2], camera[3], camera[4],
                                                      camera[5], camera[6], camera[7], camera[8], camera[9])
    flags = np.empty(a.shape[1], np.bool_)
    for r in range(rects.shape[0]):
        x0, y0, x1, y1 = rects[r, 0], rects[r, 1], rects[r, 2], rects[r, 3]
        if x1 <= x0 or y1 <= y0:
            continue
        i, p = r // n_planes, r % n_planes
        ca, cb = centres[i, 0], centres[i, 1]
        c, s = cos[p], sin[p]
        base = r * stride + n_half
        # on row y, across(x) = z * (ly ry - lx ppx + lx x) - k_l and along(x) = z * (ay ry - ax ppx
        # + ax x) - k_al (ry: the row's normalised ray); the bounds on the bracket hold for the whole
        # rectangle, so a row only moves them by its own offset
        cut = square and z_range[i, 0] > 0.0
        lx, ly, ax, ay, inv_lx, inv_ax = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        l_lo, l_hi, a_lo, a_hi = 0.0, 0.0, 0.0, 0.0
        if cut:
            cd, sd = np.float64(c), np.float64(s)
            lx, ly = (cd * m10 - sd * m00) / fx, cd * m11 - sd * m01
            ax, ay = (cd * m00 + sd * m10) / fx, cd * m01 + sd * m11
            inv_lx = 1.0 / lx if lx != 0.0 else 0.0
            inv_ax = 1.0 / ax if ax != 0.0 else 0.0
            k_l = cd * (k_b + cb) - sd * (k_a + ca)
            k_al = cd * (k_a + ca) + sd * (k_b + cb)
            l_lo, l_hi = _ray_bounds(z_range[i, 0], z_range[i, 1], k_l, half_band + _SLACK_MM)
            a_lo, a_hi = _ray_bounds(z_range[i, 0], z_range[i, 1], k_al, reach + _SLACK_MM)
        for y in range(y0, y1):
            xs, xe = x0, x1
            if cut:
                ry = (y - ppy) / fy
                xs, xe = _span(ly * ry - lx * ppx, lx, inv_lx, l_lo, l_hi, xs, xe)
                xs, xe = _span(ay * ry - ax * ppx, ax, inv_ax, a_lo, a_hi, xs, xe)
            n = xe - xs
            # the band test of the row's pixels in one branch-free loop (SIMD), then the points
            uy = uint64(y)
            for j in range(n):          # unsigned indices: no wraparound test, so the loop vectorises
                ux = uint64(xs + j)
                dx = a[uy, ux] - ca
                dy = b[uy, ux] - cb
                across = c * dy - s * dx
                flags[uint64(j)] = (abs(across) <= half_band) & (dx * dx + dy * dy <= reach_sq)
            for j in range(n):
                if not flags[uint64(j)]:
                    continue
                x = uint64(xs + j)
                dx = a[uy, x] - ca
                dy = b[uy, x] - cb
                along = c * dx + s * dy
                # |along / bin| < 2^22: np.rint. At most half a bin past the last one, which is a
                # plane's spare bin (or, before the first plane, the last one's, as numpy's -1 would)
                k = base + np.int64((along / bin_mm + _RINT) - _RINT)
                k = uint64(k if k >= 0 else count.shape[0] - 1)
                count[k] += 1
                if measured[uy, x]:
                    count_obs[k] += 1.0
                sums[k] += np.float64(rel[uy, x])


def _window_sums(values: np.ndarray, half: int) -> np.ndarray:
    """Per row, the sum of values[q] with |q - j| <= half (inside the row), by cumulative sums."""
    n = values.shape[1]
    cum = np.zeros((values.shape[0], n + 1))
    np.cumsum(values, axis=1, out=cum[:, 1:])
    j = np.arange(n)
    return cum[:, np.minimum(j + half + 1, n)] - cum[:, np.maximum(j - half, 0)]


def finish_profiles_numpy(count: np.ndarray, sums: np.ndarray, count_obs: np.ndarray, n_rows: int, n_bins: int,
                          stride: int, smooth_half: int,
                          cover_half: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """finish_profiles in plain numpy: the bin means; np.interp between each row's filled bins (NaN
    beyond them, a row of fewer than two all NaN) and the mean of the finite bridged values within
    smooth_half bins, by cumulative sums (the kernel's running sums add in another order: equal
    within ~1e-9 mm); the measured bins grown by cover_half."""
    c = count.reshape(n_rows, stride)[:, :n_bins]
    mean = np.full((n_rows, n_bins), np.nan)
    np.divide(sums.reshape(n_rows, stride)[:, :n_bins], c, out=mean, where=c > 0)
    bridged = np.full_like(mean, np.nan)
    at = np.arange(n_bins)
    for r in range(n_rows):
        knots = np.flatnonzero(c[r] > 0)
        if knots.size >= 2:
            bridged[r] = np.interp(at, knots, mean[r, knots], left=np.nan, right=np.nan)
    finite = np.isfinite(bridged)
    if smooth_half <= 0:
        smooth = bridged
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            smooth = _window_sums(np.where(finite, bridged, 0.0), smooth_half) / _window_sums(finite, smooth_half)
        smooth[~finite] = np.nan
    measured = count_obs.reshape(n_rows, stride)[:, :n_bins] > 0
    covered = _window_sums(measured, cover_half) > 0
    return mean, smooth, covered


@njit(cache=True, nogil=True, boundscheck=False)
def _box_mean_finite(values: np.ndarray, half: int, out: np.ndarray, at: int) -> None:
    """out[at + j] = the mean of the finite values[q], |q - j| <= half (a running sum); NaN where
    values[j] is not finite and a number."""
    n = values.shape[0]
    total, k = 0.0, 0
    for q in range(min(half, n)):               # the window of bin -1: values[0 .. half - 1]
        v = values[uint64(q)]
        if np.isfinite(v):
            total += v
            k += 1
    for j in range(n):
        enter, leave = j + half, j - half - 1
        if enter < n:
            v = values[uint64(enter)]
            if np.isfinite(v):
                total += v
                k += 1
        if leave >= 0:
            v = values[uint64(leave)]
            if np.isfinite(v):
                total -= v
                k -= 1
        v = values[uint64(j)]
        out[uint64(at + j)] = total / k + v * 0.0 if k > 0 and np.isfinite(v) else np.nan


@njit(cache=True, nogil=True, boundscheck=False)
def _within(weights: np.ndarray, start: int, n: int, half: int, out: np.ndarray, at: int) -> None:
    """out[at + j] = some weights[start + q] > 0 with |q - j| <= half, 0 <= q < n (a running count)."""
    inside = 0
    for q in range(min(half, n)):
        inside += weights[uint64(start + q)] > 0
    for j in range(n):
        if j + half < n:
            inside += weights[uint64(start + j + half)] > 0
        if j - half - 1 >= 0:
            inside -= weights[uint64(start + j - half - 1)] > 0
        out[uint64(at + j)] = inside > 0


@njit(cache=True, nogil=True, boundscheck=False)
def finish_profiles(count: np.ndarray, sums: np.ndarray, count_obs: np.ndarray, n_rows: int, n_bins: int,
                    stride: int, smooth_half: int, cover_half: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, smooth, covered), each (n_rows, n_bins), of binned section points (bins_bands' layout).

    mean: the bin means, NaN where empty. smooth: the gaps between filled bins bridged linearly
    (np.interp's arithmetic), NaN before the first and after the last, a row with fewer than two
    filled bins all NaN; then the mean of the finite values within smooth_half bins (NaN where the
    bridged value is NaN). covered: a measured point lies within cover_half bins. Flat arrays and
    unsigned indices inside: no slices (each costs reference counting) and no wraparound tests.
    """
    mean = np.empty(n_rows * n_bins)
    smooth = np.full(n_rows * n_bins, np.nan)
    covered = np.zeros(n_rows * n_bins, np.bool_)
    filled = np.empty(n_bins)
    for r in range(n_rows):
        o, m = r * stride, r * n_bins
        knots = 0
        for j in range(n_bins):
            c = count[uint64(o + j)]
            mean[uint64(m + j)] = sums[uint64(o + j)] / c if c > 0 else np.nan
            knots += c > 0
        _within(count_obs, o, n_bins, cover_half, covered, m)
        if knots < 2:
            continue
        last = -1                              # the knot left of the current gap
        for j in range(n_bins):
            if count[uint64(o + j)] > 0:
                y1 = mean[uint64(m + j)]
                filled[uint64(j)] = y1
                if last >= 0 and j - last > 1:
                    y0 = mean[uint64(m + last)]
                    slope = (y1 - y0) / (j - last)
                    for g in range(last + 1, j):
                        v = slope * (g - last) + y0
                        if np.isnan(v):        # an infinite knot, as np.interp: from the right, then flat
                            alt = slope * (g - j) + y1
                            v = y0 if np.isnan(alt) and y0 == y1 else alt
                        filled[uint64(g)] = v
                elif last < 0:
                    for g in range(j):
                        filled[uint64(g)] = np.nan
                last = j
        for g in range(last + 1, n_bins):
            filled[uint64(g)] = np.nan
        if smooth_half <= 0:
            for j in range(n_bins):
                smooth[uint64(m + j)] = filled[uint64(j)]
        else:
            _box_mean_finite(filled, smooth_half, smooth, m)
    return mean.reshape(n_rows, n_bins), smooth.reshape(n_rows, n_bins), covered.reshape(n_rows, n_bins)
