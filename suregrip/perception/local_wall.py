"""The wall behind each hold on natural terrain: a grey-level opening of the relief on a coarse grid.

On a flat board one wall depth (the paper's mode) is the wall everywhere. A bouldering field is
folded and tilted, so relief has to be measured above the wall *behind each hold*. The local wall
is the largest surface a flat square of side `window_mm` can be pushed up to from below (a grey
opening): it keeps planes, tilts and concave folds exactly and removes every bump narrower than the
square, i.e. every hold. A convex fold (a ridge of the wall) is cut flat and reads as a little relief.

Everything runs on a coarse grid of about cell_mm cells (block means of the measured pixels, so
sensor noise averages out and the morphology is cheap), then the wall is interpolated back to
full resolution. Pure: arrays in, arrays out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit, uint64

_FAR = np.float32(1e6)   # stands for "no data" in the erosion: never the minimum
#: a window of the erosion that sees less than this share of its cells gives no wall: in an occlusion
#: shadow it would see only the lit side of a hold, whose lowest point is part-way up the hold, and the
#: dilation would spread that over the whole window (the wall climbing the holds of an oblique view)
MIN_SEEN_SHARE = 0.25


@dataclass(frozen=True)
class LocalWall:
    """The local wall of a frame, in relief mm above the frame's reference wall plane."""

    cell_px: int                 # coarse cell side in image pixels
    wall_mm: np.ndarray          # (H, W) float32: height of the local wall (reference-plane relief)
    relief_coarse_mm: np.ndarray  # (h, w) float32: relief above the local wall per cell, NaN where unseen
    seen_coarse: np.ndarray      # (h, w) bool: the cell holds measured pixels

    @property
    def coarse_shape(self) -> tuple[int, int]:
        return self.relief_coarse_mm.shape


def cell_px_for(depth_mm: float, fx: float, cell_mm: float) -> int:
    """Image pixels per coarse cell so a cell is about cell_mm on the wall (at least 1)."""
    return max(int(round(cell_mm * fx / max(depth_mm, 1.0))), 1)


def _block_means(x: np.ndarray, cell_px: int, hc: int, wc: int) -> np.ndarray:
    """(hc, wc) means of x over the cells of coarse_mean's grid, each over its part inside the frame.

    The whole cells go through cv2.resize's integer-factor area path on a view (exact, and faster
    than its fractional weights); the cells cut by the right and bottom edges are averaged apart.
    """
    height, width = x.shape
    h0, w0 = (height // cell_px) * cell_px, (width // cell_px) * cell_px
    out = np.empty((hc, wc), np.float32)
    for ys, yc in ((slice(0, h0), slice(0, h0 // cell_px)), (slice(h0, height), slice(h0 // cell_px, hc))):
        for xs, xc in ((slice(0, w0), slice(0, w0 // cell_px)), (slice(w0, width), slice(w0 // cell_px, wc))):
            part = x[ys, xs]
            if part.size:
                rows, cols = out[yc, xc].shape
                out[yc, xc] = cv2.resize(part, (cols, rows), interpolation=cv2.INTER_AREA)
    return out


def coarse_mean(values: np.ndarray, valid: np.ndarray, cell_px: int,
                zero_where_invalid: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Block means of the valid pixels over cells of cell_px x cell_px pixels, and which cells saw enough.

    Cell (i, j) holds pixels [i c, (i + 1) c) x [j c, (j + 1) c), the last row and column of cells
    cut by the image edge (a ceil-sized grid); a cell is seen when a twentieth of its pixels inside
    the frame were measured. zero_where_invalid: values is already 0 off the valid pixels (a depth
    image in mm, say), which saves the masked copy.
    """
    height, width = values.shape
    if cell_px == 1:
        return np.where(valid, values, np.nan).astype(np.float32), valid.copy()
    hc, wc = -(-height // cell_px), -(-width // cell_px)
    valid_u8 = (valid if valid.dtype == np.bool_ else valid.astype(bool)).view(np.uint8)
    v = values if values.dtype == np.float32 else values.astype(np.float32)
    if not zero_where_invalid:
        # the valid pixels' values, 0 elsewhere (a masked copy into a zeroed frame, one pass)
        v = cv2.bitwise_and(v, v, mask=valid_u8)
    s = _block_means(v, cell_px, hc, wc)
    n = _block_means(valid_u8.astype(np.float32), cell_px, hc, wc)
    seen = n > 0.05
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(s, np.maximum(n, np.float32(1e-6), out=n), out=s)
    s[~seen] = np.nan
    return s, seen


def cells_to_pixels_linear(coarse: np.ndarray, cell_px: int, width: int, height: int) -> np.ndarray:
    """Bilinear interpolation of a coarse_mean grid back to (height, width) pixels (float32, contiguous).

    Cell centres sit at pixel (j + 1/2) c - 1/2, as for an integer-factor resize of the padded frame.
    """
    if cell_px == 1:
        return np.ascontiguousarray(coarse, dtype=np.float32)
    hc, wc = coarse.shape
    full = cv2.resize(coarse, (wc * cell_px, hc * cell_px), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(full[:height, :width], dtype=np.float32)


def opening_wall(relief_coarse: np.ndarray, seen: np.ndarray, window_cells: int,
                 fallback_mm: float = 0.0, min_seen_share: float = MIN_SEEN_SHARE) -> np.ndarray:
    """Grey opening (erode then dilate, flat square of window_cells) of a coarse relief with gaps.

    Unseen cells never win the erosion; a window seen on less than min_seen_share of its cells
    erodes to nothing, which the dilation ignores, and what is still unknown afterwards (no window
    around a cell saw enough) takes fallback_mm.
    A square flat element reproduces any plane exactly (its minimum and maximum sit in opposite
    corners), so a tilted wall has no relief of its own.
    """
    wall = _opening(relief_coarse, seen, window_cells, min_seen_share)
    wall[wall <= -_FAR / 2] = fallback_mm
    return wall


def _opening(relief_coarse: np.ndarray, seen: np.ndarray, window_cells: int, min_seen_share: float) -> np.ndarray:
    """opening_wall before the fallback: cells with no data in their window hold -_FAR (a fresh array)."""
    return _opening_nan(np.where(seen, relief_coarse, np.nan).astype(np.float32, copy=False), window_cells,
                        min_seen_share)


def _opening_nan(f0: np.ndarray, window_cells: int, min_seen_share: float) -> np.ndarray:
    """_opening of a float32 relief that is already NaN where unseen (f0 is not modified)."""
    k = max(int(window_cells) | 1, 3)
    # past the image edge the wall is continued by point reflection (2 f(edge) - f(mirror)), which
    # continues a tilt; a flat element clipped by the edge would cut a tilted wall short there
    r = k // 2
    f = cv2.copyMakeBorder(f0, r, r, r, r, cv2.BORDER_REPLICATE)
    mirror = cv2.copyMakeBorder(f0, r, r, r, r, cv2.BORDER_REFLECT_101)
    f *= np.float32(2)
    f -= mirror
    f[r:-r, r:-r] = f0
    seen = np.isfinite(f)
    f[~seen] = _FAR
    # the erosion's windows (one centred on each cell of f) that see too little give no wall
    n_seen = cv2.boxFilter(seen.view(np.uint8).astype(np.float32), -1, (k, k), normalize=False,
                           borderType=cv2.BORDER_CONSTANT)
    thin = n_seen < np.float32(min_seen_share * k * k)
    if np.any(f.view(np.int32) == np.int32(-(2**31))):
        # a -0.0: the sign of a zero wall could then depend on the order the zeros are met in;
        # keep cv2's order (erode and dilate with the square)
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        low = cv2.erode(f, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=float(_FAR))
        low[(low >= _FAR / 2) | thin] = -_FAR
        wall = cv2.dilate(low, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=float(-_FAR))[r:-r, r:-r]
        return np.ascontiguousarray(wall)
    # the same erosion (_FAR beyond the border) and the part of the dilation that is kept (it never
    # reaches past the eroded image) as sliding windows, the erosion's over a further r of _FAR
    low = cv2.copyMakeBorder(f, r, r, r, r, cv2.BORDER_CONSTANT, value=float(_FAR))
    low = _sliding(_sliding(low, k, 1, cv2.min), k, 0, cv2.min)
    low[(low >= _FAR / 2) | thin] = -_FAR
    return _sliding(_sliding(low, k, 1, cv2.max), k, 0, cv2.max)


def _sliding(a: np.ndarray, k: int, axis: int, op: Callable[..., np.ndarray]) -> np.ndarray:
    """op (cv2.min or cv2.max) over each run of k along axis, the runs that fit (a fresh array).

    By doubling: runs of 2, 4, ... p <= k from two shifted runs of half the length, then k from
    two overlapping runs of p. A minimum or maximum picks one of the values, whatever the
    grouping, so this is the erosion / dilation by a flat segment of k in log2(k) cv2 calls rather
    than cv2's k comparisons a pixel (only the sign of a zero can depend on the order).
    """
    def part(x: np.ndarray, start: int, length: int) -> np.ndarray:
        return x[start : start + length] if axis == 0 else x[:, start : start + length]

    p = 1
    while 2 * p <= k:
        n = a.shape[axis] - p
        a = op(part(a, 0, n), part(a, p, n))
        p *= 2
    if p < k:
        n = a.shape[axis] - (k - p)
        a = op(part(a, 0, n), part(a, k - p, n))
    return a


def _smooth_seen(values: np.ndarray, seen: np.ndarray, k: int) -> np.ndarray:
    """Box mean over k x k cells of the seen cells only (NaN stays where nothing is seen)."""
    if k <= 1:
        return values
    # the seen values over zeros by a masked copy, and the division in place: fewer passes than where()
    seen_u8 = seen.astype(bool, copy=False).view(np.uint8)
    v = values if values.dtype == np.float32 else values.astype(np.float32)
    num = cv2.blur(cv2.bitwise_and(v, v, mask=seen_u8), (k, k), borderType=cv2.BORDER_REFLECT)
    den = cv2.blur(seen_u8.astype(np.float32), (k, k), borderType=cv2.BORDER_REFLECT)
    np.divide(num, np.maximum(den, np.float32(1e-6), out=den), out=num)
    num[seen_u8 == 0] = np.nan
    return num


def _nanmedian(values: np.ndarray) -> float:
    """float(np.nanmedian(values)), by one partition at the middle of the non-NaN values.

    np.nanmedian moves the NaNs out and np.median then partitions at the end as well, to look for
    any left: several times the work for the same middle values and the same mean of them.
    """
    v = values[~np.isnan(values)]
    if v.size == 0:
        return float(np.nanmedian(values))
    k = v.size // 2
    if v.size % 2:           # np.median's arithmetic: the mean of the middle one or two
        return float(np.mean(np.partition(v, k)[k : k + 1]))
    return float(np.mean(np.partition(v, (k - 1, k))[k - 1 : k + 1]))


def estimate_local_wall(relief_mm: np.ndarray, valid: np.ndarray, cell_px: int, window_mm: float,
                        cell_wall_mm: float, smooth_cells: int = 3, wall_band_mm: float = 3.0,
                        coarse: tuple[np.ndarray, np.ndarray] | None = None,
                        min_seen_share: float = MIN_SEEN_SHARE) -> LocalWall:
    """Local wall of a full-resolution relief image (mm above a reference plane, valid = measured).

    cell_wall_mm: how many mm of wall one coarse cell spans (to size the window in cells).
    The wall is box-smoothed over smooth_cells before it goes back to full resolution, which
    softens the flat element's terraces; the opening stays below the relief, the smoothing
    barely moves it. wall_band_mm: cells within this of the opening count as wall when its
    noise bias is corrected. coarse: coarse_mean(relief_mm, valid, cell_px), if the caller has it.
    min_seen_share: see opening_wall.
    """
    coarse, seen = coarse_mean(relief_mm, valid, cell_px) if coarse is None else coarse
    window_cells = int(round(window_mm / max(cell_wall_mm, 1e-6)))
    # the erosion takes a minimum over thousands of cells, so noise biases it low by a few sigma:
    # open a smoothed copy, then lift the result by the mean residual of the wall cells near it
    base = _smooth_seen(coarse, seen, smooth_cells)
    # coarse, and so base, are NaN wherever unseen: the opening needs no masking of its own
    wall_c = _opening_nan(base, window_cells, min_seen_share)
    unknown = wall_c <= -_FAR / 2
    if unknown.any():      # a window with no data at all: the median of the frame (rare, so only then)
        wall_c[unknown] = _nanmedian(coarse) if seen.any() else 0.0
    # residuals of the seen cells (a masked copy puts the zeros), weighted in place
    seen_b = seen.astype(bool, copy=False)
    resid = cv2.subtract(coarse, wall_c)
    resid = cv2.bitwise_and(resid, resid, mask=seen_b.view(np.uint8))     # 0 where unseen
    on = np.less(resid, np.float32(wall_band_mm))
    on &= seen_b
    on_wall = on.astype(np.float32)
    resid *= on_wall
    k = (max(window_cells // 2, 3) | 1,) * 2
    lift = cv2.boxFilter(resid, -1, k, borderType=cv2.BORDER_REFLECT)
    den = cv2.boxFilter(on_wall, -1, k, borderType=cv2.BORDER_REFLECT)
    none = den <= np.float32(1e-3)
    np.divide(lift, np.maximum(den, np.float32(1e-3), out=den), out=lift)
    lift[none] = 0
    wall_c += lift
    if smooth_cells > 1:
        wall_c = cv2.blur(wall_c, (smooth_cells, smooth_cells), borderType=cv2.BORDER_REPLICATE)
    height, width = valid.shape
    wall = cells_to_pixels_linear(wall_c, cell_px, width, height)
    rel_c = np.subtract(coarse, wall_c, dtype=np.float32)
    return LocalWall(cell_px, wall, rel_c, seen)


@njit(cache=True, nogil=True, boundscheck=False)
def above_wall(z_mm: np.ndarray, valid: np.ndarray, depth_mm: np.float32, wall_mm: np.ndarray,
               margin_mm: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """(above, mask) of a frame square to the wall: above = (depth_mm - z) - wall in float32, -inf
    where unmeasured; mask 255 where above > margin_mm, else 0. One pass instead of five (its twin:
    above_wall_numpy)."""
    height, width = z_mm.shape
    above = np.empty((height, width), np.float32)
    mask = np.empty((height, width), np.uint8)
    for y in range(height):
        uy = uint64(y)
        for x in range(width):          # unsigned indices: no wraparound test, so the loop vectorises
            ux = uint64(x)
            v = (depth_mm - z_mm[uy, ux]) - wall_mm[uy, ux]
            v = v if valid[uy, ux] else np.float32(-np.inf)
            above[uy, ux] = v
            mask[uy, ux] = 255 if v > margin_mm else 0
    return above, mask


def above_wall_numpy(z_mm: np.ndarray, valid: np.ndarray, depth_mm: np.float32, wall_mm: np.ndarray,
                     margin_mm: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """above_wall in plain numpy (the same float32 arithmetic, so the same bits)."""
    above = (np.float32(depth_mm) - z_mm.astype(np.float32, copy=False)) - wall_mm
    above[~valid] = -np.inf
    return above, np.where(above > np.float32(margin_mm), 255, 0).astype(np.uint8)


def flat_share(hist: np.ndarray, mode_bin: int, tol_bins: int) -> float:
    """Share of the histogram's counts within tol_bins of mode_bin: how much of the frame is one plane."""
    total = hist.sum()
    if total <= 0:
        return 0.0
    lo, hi = max(mode_bin - tol_bins, 0), min(mode_bin + tol_bins + 1, len(hist))
    return float(hist[lo:hi].sum() / total)
