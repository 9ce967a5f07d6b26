"""Touching holds into separate handholds: one marker per hold, then a watershed of the relief.

Holds on a real field touch at their bases, so the mask of "proud of the wall" pixels joins them.
Each hold is a dome of relief above the local wall; its marker is the cap of the dome within
cap_mm of its top, kept only when the dome rises at least dynamic_mm above the saddle to any
higher one (h-maxima by morphological reconstruction) and stands min_height_mm proud. A watershed
of the relief from those markers then cuts the mask along the valleys between the domes.

All on the coarse grid of local_wall (a few mm per cell): the reconstruction is a few dozen
3x3 dilations of a small image, the watershed is cv2.watershed on an 8-bit image of the relief.
The labels go back to full resolution cell by cell, and each full-resolution region of the
mask is cut by them. Pure: arrays in, regions out.
"""

from __future__ import annotations

import math
from functools import lru_cache
from operator import attrgetter

import cv2
import numpy as np

from suregrip.perception.mask import Region, filled_region

_K3 = np.ones((3, 3), np.uint8)
_STEPS = 4          # reconstruction: dilations between two stability checks


def reconstruct_by_dilation(marker: np.ndarray, mask: np.ndarray, max_iter: int = 500) -> np.ndarray:
    """Geodesic reconstruction of marker under mask (marker <= mask), by repeated 3x3 dilation.

    Checks for stability every few steps; the number of steps is the geodesic size of the domes
    in cells (tens on the coarse grid). A cell can only change in a step if a neighbour changed in
    the one before, and a neighbour that did not change has nothing new to give it, so each round
    of steps runs only on the box of the last step's changes grown by the round's steps: the same
    iterates as on the whole image (within a few rounds only the flanks of the largest domes move).
    """
    rec = np.minimum(marker, mask).astype(np.float32, copy=False)   # a fresh array either way
    mask = mask.astype(np.float32, copy=False)
    grown = np.empty_like(rec)
    before = np.empty_like(rec)
    if math.isnan(cv2.sumElems(rec)[0]):     # NaN (np.minimum passes on either's): unordered, no boxes
        return _reconstruct_whole(rec, mask, grown, before, max_iter)
    height, width = rec.shape
    x0, y0, x1, y1 = 0, 0, width, height
    for _ in range(0, max_iter, _STEPS):
        r, g, m, b = rec[y0:y1, x0:x1], grown[y0:y1, x0:x1], mask[y0:y1, x0:x1], before[y0:y1, x0:x1]
        for _ in range(_STEPS - 1):      # into two buffers: no frame-sized allocation per step
            cv2.dilate(r, _K3, dst=g)
            cv2.min(g, m, dst=r)
        np.copyto(b, r)
        cv2.dilate(r, _K3, dst=g)
        cv2.min(g, m, dst=r)
        bx, by, bw, bh = cv2.boundingRect(cv2.compare(r, b, cv2.CMP_NE))
        if bw == 0:                      # the last step changed nothing: stable
            break
        x0, x1 = max(x0 + bx - _STEPS, 0), min(x0 + bx + bw + _STEPS, width)
        y0, y1 = max(y0 + by - _STEPS, 0), min(y0 + by + bh + _STEPS, height)
    return rec


def _reconstruct_whole(rec: np.ndarray, mask: np.ndarray, grown: np.ndarray, prev: np.ndarray,
                       max_iter: int) -> np.ndarray:
    """reconstruct_by_dilation's rounds on the whole image (rec is updated in place)."""
    for _ in range(0, max_iter, _STEPS):
        np.copyto(prev, rec)
        for _ in range(_STEPS):
            cv2.dilate(rec, _K3, dst=grown)
            cv2.min(grown, mask, dst=rec)
        if cv2.norm(rec, prev, cv2.NORM_INF) == 0:
            break
    return rec


def hold_markers(relief_mm: np.ndarray, seen: np.ndarray, dynamic_mm: float, cap_mm: float,
                 min_height_mm: float, smooth_cells: int = 3) -> tuple[int, np.ndarray]:
    """(count, int32 labels 1..count) of the hold markers on a coarse relief above the local wall.

    The relief is box-smoothed over smooth_cells first (noise makes false maxima); unseen cells
    are treated as wall (0).
    """
    # max(nan_to_num(relief), 0) where seen, else 0: fmax drops NaN (and -inf) for 0, fmin caps +inf
    # at the input type's largest float as nan_to_num does (a double's largest is inf in float32)
    f = np.fmax(relief_mm, 0, dtype=np.float32)
    largest = np.finfo(relief_mm.dtype).max if relief_mm.dtype.kind == "f" else 0.0
    finite = largest <= np.finfo(np.float32).max
    if largest and finite:
        np.fmin(f, np.float32(largest), out=f)
    f = cv2.bitwise_and(f, f, mask=seen.astype(bool, copy=False).view(np.uint8))
    if smooth_cells > 1:
        f = cv2.blur(f, (smooth_cells, smooth_cells), borderType=cv2.BORDER_REPLICATE)
    # below min_height_mm - dynamic_mm nothing can become a marker: flatten it to 0, so the
    # reconstruction only has to flood the domes, not creep over the whole wall
    low, dynamic = np.float32(max(min_height_mm - dynamic_mm, 0.0)), np.float32(dynamic_mm)
    if finite:                           # f is finite (inf was capped): cv2's thresholds need no NaN care
        cv2.threshold(f, float(low), 0, cv2.THRESH_TOZERO, dst=f)
        marker = cv2.subtract(f, float(dynamic))
        cv2.threshold(marker, 0, 0, cv2.THRESH_TOZERO, dst=marker)
    else:                                # an inf of wider input can blur into NaN, which stays
        f[f <= low] = 0
        marker = np.maximum(f - dynamic, 0)
    rec = reconstruct_by_dilation(marker, f)
    cap = min(cap_mm, dynamic_mm)
    top = cv2.compare(cv2.subtract(f, rec, dst=rec), float(np.float32(dynamic_mm - cap)), cv2.CMP_GE)
    top &= cv2.compare(f, float(np.float32(min_height_mm)), cv2.CMP_GE)
    n, labels = cv2.connectedComponents(top, connectivity=8, ltype=cv2.CV_32S)
    return n - 1, labels


def watershed_labels(relief_mm: np.ndarray, inside: np.ndarray, markers: np.ndarray, n_markers: int,
                     scale_mm: float) -> np.ndarray:
    """int32 coarse labels: 1..n_markers for the basin of each hold within `inside`, 0 elsewhere.

    cv2.watershed floods an 8-bit image (relief inverted, scale_mm per grey level) from the
    markers; outside `inside` is one more marker so no basin leaks into the wall. Cells on the
    watershed lines (and any of `inside` no basin reached) take their nearest basin's label.
    """
    # 255 - clip(relief / scale_mm, 0, 255): fmax/fmin send NaN to 0 relief (white), as nan_to_num did
    h = np.divide(relief_mm, scale_mm)
    np.fmax(h, 0, out=h)
    np.fmin(h, 255, out=h)
    grey = np.subtract(255, h, out=h).astype(np.uint8)
    img = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)  # the grey in all three channels, as cv2.merge would
    inside = inside.astype(bool, copy=False)
    # holds 2..n+1; unmarked: 0 inside (to flood), 1 outside (the wall): markers + 1 - unmarked inside
    keep = markers == 0
    keep &= inside
    np.logical_not(keep, out=keep)
    seeds = np.add(markers, keep, dtype=np.int32)
    cv2.watershed(img, seeds)
    seeds -= 1                                    # holds 1..n, wall 0, lines -2
    basin = seeds > 0
    basin &= inside
    n_basin = np.count_nonzero(basin)
    if n_basin == 0 or n_basin == np.count_nonzero(inside):   # nothing labelled, or no gaps
        seeds *= basin
        return seeds
    # nearest basin for watershed lines: distance to the labelled cells, with their labels
    _, nearest = cv2.distanceTransformWithLabels(np.logical_not(basin).view(np.uint8), cv2.DIST_L2, 3,
                                                 labelType=cv2.DIST_LABEL_PIXEL)
    # DIST_LABEL_PIXEL numbers the zero pixels in row-major scan order, from 1, and a labelled
    # cell is its own nearest: one lookup labels the basins and fills the gaps
    table = np.empty(n_basin + 1, np.int32)
    table[0] = 0
    np.compress(basin.ravel(), seeds.ravel(), out=table[1:])
    lab = table.take(nearest)
    lab *= inside
    return lab


@lru_cache(maxsize=8)
def _index_images(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """uint8 images of each cell's row and column (mod 256: read in bands of 256), cached per grid."""
    rows = np.ascontiguousarray(np.broadcast_to((np.arange(height) % 256).astype(np.uint8)[:, None], (height, width)))
    cols = np.ascontiguousarray(np.broadcast_to((np.arange(width) % 256).astype(np.uint8)[None, :], (height, width)))
    rows.flags.writeable = cols.flags.writeable = False
    return rows, cols


def _presence(lab_u8: np.ndarray, m: int) -> np.ndarray:
    """(m, width) bool: in which columns each label occurs.

    A 2-D histogram of (label, column index): one pass of cv2.calcHist per band of 256 columns,
    label-major so each label's columns are one contiguous row for the argmax. Along a row the
    column bins change from pixel to pixel; counting rows this way (of the transposed image) avoids
    adding to one bin many times in a row, which is twice as slow.
    """
    width = lab_u8.shape[1]
    cols = _index_images(*lab_u8.shape)[1]
    out = np.empty((m, width), bool)
    for a in range(0, width, 256):
        b = min(a + 256, width)
        hist = cv2.calcHist([lab_u8[:, a:b], cols[:, a:b]], [0, 1], None, [m, b - a], [0, m, 0, b - a])
        np.greater(hist, 0, out=out[:, a:b])
    return out


def _label_boxes(labels: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, 4) cell bounding boxes x0, y0, x1, y1 (exclusive) of labels 1..n; empty: x0 >= x1."""
    boxes = np.zeros((n + 1, 4), np.int64)
    m = n + 1
    height, width = labels.shape
    if n <= 255:
        # which labels occur in each row and in each column: two 2-D histograms of 8-bit images
        lab = labels.astype(np.uint8, copy=False)
        rows = _presence(cv2.transpose(lab), m)
        cols = _presence(lab, m)
    else:
        lab = labels.astype(np.intp, copy=False)
        rows = np.bincount((lab * height + np.arange(height, dtype=np.intp)[:, None]).ravel(),
                           minlength=m * height).reshape(m, height) > 0
        cols = np.bincount((lab * width + np.arange(width, dtype=np.intp)[None, :]).ravel(),
                           minlength=m * width).reshape(m, width) > 0
    ids = np.flatnonzero(rows[1:].any(axis=1)) + 1
    if ids.size == 0:
        return boxes
    r, c = rows[ids], cols[ids]
    boxes[ids, 0] = c.argmax(axis=1)
    boxes[ids, 1] = r.argmax(axis=1)
    boxes[ids, 2] = width - c[:, ::-1].argmax(axis=1)
    boxes[ids, 3] = height - r[:, ::-1].argmax(axis=1)
    return boxes


def upsample_cells(small: np.ndarray, cell_px: int, width: int, height: int) -> np.ndarray:
    """Each pixel (x, y) takes cell (x // cell_px, y // cell_px) of a coarse_mean grid (contiguous)."""
    hc, wc = small.shape
    cols = np.full(wc, cell_px, np.intp)
    cols[-1] = width - cell_px * (wc - 1)
    rows = np.full(hc, cell_px, np.intp)
    rows[-1] = height - cell_px * (hc - 1)
    return np.repeat(np.repeat(small, rows, axis=0), cols, axis=1)


def regions_from_labels(mask_u8: np.ndarray, labels_coarse: np.ndarray, n: int, min_area_px: int,
                        cell_px: int) -> list[Region]:
    """One region per basin: the mask's pixels whose coarse cell carries that basin's label.

    Each full-resolution pixel takes the label of the coarse cell it lies in (local_wall.coarse_mean's
    grid of cell_px cells). A basin's region is its largest outer
    contour, filled (as mask.find_regions makes them), with at least min_area_px pixels; largest
    first. Pixels of the mask in no basin (rims finer than the grid, holds without a marker)
    belong to no region.
    """
    height, width = mask_u8.shape
    hc, wc = labels_coarse.shape
    # labels of the mask's pixels (0 off the mask), 8-bit when they fit: one frame-sized pass, then
    # each basin's part is a single compare in its box
    if (hc, wc) != (-(-height // cell_px), -(-width // cell_px)):
        raise ValueError(f"labels of {wc}x{hc} cells are not the grid of {cell_px} px cells on {width}x{height}")
    small = labels_coarse.astype(np.uint8) if n <= 255 else labels_coarse.astype(np.int32, copy=False)
    boxes = _label_boxes(small, n)
    full = upsample_cells(small, cell_px, width, height)
    if small.dtype == np.uint8:
        on = cv2.bitwise_and(full, full, mask=mask_u8)
    else:
        on = full
        on[mask_u8 == 0] = 0
    # each basin's cells in pixels (all boxes at once); a box smaller than min_area_px cannot hold a
    # region's bounding rectangle of that size
    ids = np.arange(1, n + 1)
    b = boxes[1:]
    x0 = b[:, 0] * cell_px
    x1 = np.minimum(b[:, 2] * cell_px, width)
    y0 = b[:, 1] * cell_px
    y1 = np.minimum(b[:, 3] * cell_px, height)
    keep = (b[:, 0] < b[:, 2]) & ((x1 - x0) * (y1 - y0) >= min_area_px)
    ids, x0, y0, x1, y1 = ids[keep], x0[keep], y0[keep], x1[keep], y1[keep]
    out: list[Region] = []
    external, simple = cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
    for k, xa, ya, xb, yb in zip(ids.tolist(), x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist(), strict=True):
        part = cv2.compare(on[ya:yb, xa:xb], k, cv2.CMP_EQ)
        contours, _ = cv2.findContours(part, external, simple, offset=(xa, ya))
        if not contours:
            continue
        region = filled_region(contours[0] if len(contours) == 1 else max(contours, key=cv2.contourArea),
                               min_area_px)
        if region is not None:
            out.append(region)
    out.sort(key=attrgetter("area_px"), reverse=True)    # stable, as sorting by -area
    return out
