"""Touching holds into separate handholds: one marker per hold, then a watershed of the relief.

Holds on a real field touch at their bases, so the mask of "proud of the wall" pixels joins them.
Each hold is a dome of relief above the local wall; its marker is the cap of the dome within
cap_mm of its top, kept only when the dome rises at least dynamic_mm above the saddle to any
higher one (h-maxima by morphological reconstruction) and stands min_height_mm proud. A watershed
of the relief from those markers then cuts the mask along the valleys between the domes.

All on the coarse grid of local_wall (a few mm per cell): the reconstruction is a few dozen
3x3 dilations of a small image, the watershed is cv2.watershed on an 8-bit image of the relief.
The labels go back to full resolution by nearest cell, and each full-resolution region of the
mask is cut by them. Pure: arrays in, regions out.
"""

from __future__ import annotations

import cv2
import numpy as np

from suregrip.perception.mask import Region

_K3 = np.ones((3, 3), np.uint8)


def reconstruct_by_dilation(marker: np.ndarray, mask: np.ndarray, max_iter: int = 500) -> np.ndarray:
    """Geodesic reconstruction of marker under mask (marker <= mask), by repeated 3x3 dilation.

    Checks for stability every few steps; the number of steps is the geodesic size of the domes
    in cells (tens on the coarse grid).
    """
    rec = np.minimum(marker, mask).astype(np.float32)
    mask = mask.astype(np.float32)
    for _ in range(0, max_iter, 4):
        prev = rec
        for _ in range(4):
            rec = cv2.min(cv2.dilate(rec, _K3), mask)
        if cv2.norm(rec, prev, cv2.NORM_INF) == 0:
            break
    return rec


def hold_markers(relief_mm: np.ndarray, seen: np.ndarray, dynamic_mm: float, cap_mm: float,
                 min_height_mm: float, smooth_cells: int = 3) -> tuple[int, np.ndarray]:
    """(count, int32 labels 1..count) of the hold markers on a coarse relief above the local wall.

    The relief is box-smoothed over smooth_cells first (noise makes false maxima); unseen cells
    are treated as wall (0).
    """
    f = np.where(seen, np.nan_to_num(relief_mm, nan=0.0), 0).astype(np.float32)
    f = np.maximum(f, 0)
    if smooth_cells > 1:
        f = cv2.blur(f, (smooth_cells, smooth_cells), borderType=cv2.BORDER_REPLICATE)
    # below min_height_mm - dynamic_mm nothing can become a marker: flatten it to 0, so the
    # reconstruction only has to flood the domes, not creep over the whole wall
    low = np.float32(max(min_height_mm - dynamic_mm, 0.0))
    f[f <= low] = 0
    rec = reconstruct_by_dilation(np.maximum(f - np.float32(dynamic_mm), 0), f)
    cap = min(cap_mm, dynamic_mm)
    top = ((f - rec) >= np.float32(dynamic_mm - cap)) & (f >= np.float32(min_height_mm))
    n, labels = cv2.connectedComponents(top.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    return n - 1, labels


def watershed_labels(relief_mm: np.ndarray, inside: np.ndarray, markers: np.ndarray, n_markers: int,
                     scale_mm: float) -> np.ndarray:
    """int32 coarse labels: 1..n_markers for the basin of each hold within `inside`, 0 elsewhere.

    cv2.watershed floods an 8-bit image (relief inverted, scale_mm per grey level) from the
    markers; outside `inside` is one more marker so no basin leaks into the wall. Cells on the
    watershed lines (and any of `inside` no basin reached) take their nearest basin's label.
    """
    rel = np.nan_to_num(relief_mm, nan=0.0)
    grey = np.clip(255.0 - rel / scale_mm, 0, 255).astype(np.uint8)
    img = cv2.merge([grey, grey, grey])
    seeds = markers.astype(np.int32) + 1          # holds 2..n+1
    seeds[markers == 0] = 0
    seeds[~inside & (markers == 0)] = 1           # the wall
    cv2.watershed(img, seeds)
    lab = seeds - 1                               # holds 1..n, wall 0, lines -2
    lab[lab < 0] = 0
    lab[~inside] = 0
    gaps = inside & (lab == 0)
    if gaps.any():
        # nearest basin for watershed lines: distance to the labelled cells, with their labels
        src = np.where(lab > 0, 0, 255).astype(np.uint8)
        _, nearest = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
        ys, xs = np.nonzero(lab > 0)
        table = np.zeros(nearest.max() + 1, np.int32)
        # DIST_LABEL_PIXEL numbers the zero pixels in row-major scan order, from 1
        table[1 : len(ys) + 1] = lab[ys, xs]
        lab[gaps] = table[nearest[gaps]]
    return lab


def _label_boxes(labels: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, 4) cell bounding boxes x0, y0, x1, y1 (exclusive) of labels 1..n; empty: x0 >= x1."""
    ys, xs = np.nonzero(labels > 0)
    boxes = np.zeros((n + 1, 4), np.int64)
    if ys.size == 0:
        return boxes
    lab = labels[ys, xs]
    order = np.argsort(lab, kind="stable")
    lab, ys, xs = lab[order], ys[order], xs[order]
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    ids = lab[starts]
    boxes[ids, 0] = np.minimum.reduceat(xs, starts)
    boxes[ids, 1] = np.minimum.reduceat(ys, starts)
    boxes[ids, 2] = np.maximum.reduceat(xs, starts) + 1
    boxes[ids, 3] = np.maximum.reduceat(ys, starts) + 1
    return boxes


def regions_from_labels(mask_u8: np.ndarray, labels_coarse: np.ndarray, n: int,
                        min_area_px: int) -> list[Region]:
    """One region per basin: the mask's pixels whose coarse cell carries that basin's label.

    Each full-resolution pixel takes the label of its nearest coarse cell (cv2.resize, nearest:
    the inverse of local_wall.coarse_mean's ceil-sized grid). A basin's region is its largest outer
    contour, filled (as mask.find_regions makes them), with at least min_area_px pixels; largest
    first. Pixels of the mask in no basin (rims finer than the grid, holds without a marker)
    belong to no region.
    """
    height, width = mask_u8.shape
    hc, wc = labels_coarse.shape
    boxes = _label_boxes(labels_coarse, n)
    full = cv2.resize(labels_coarse, (width, height), interpolation=cv2.INTER_NEAREST)
    sx, sy = width / wc, height / hc
    out: list[Region] = []
    for k in range(1, n + 1):
        cx0, cy0, cx1, cy1 = boxes[k]
        if cx0 >= cx1:
            continue
        # the cells' pixels, one pixel of slack for cv2's rounding
        x0, x1 = max(int(cx0 * sx) - 1, 0), min(int(np.ceil(cx1 * sx)) + 1, width)
        y0, y1 = max(int(cy0 * sy) - 1, 0), min(int(np.ceil(cy1 * sy)) + 1, height)
        part = cv2.bitwise_and(mask_u8[y0:y1, x0:x1], cv2.compare(full[y0:y1, x0:x1], k, cv2.CMP_EQ))
        contours, _ = cv2.findContours(part, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            continue
        c = max(contours, key=cv2.contourArea)
        bx, by, bw, bh = cv2.boundingRect(c)
        if bw * bh < min_area_px:
            continue
        local = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(local, [c], -1, 1, thickness=cv2.FILLED, offset=(-bx, -by))
        area = cv2.countNonZero(local)
        if area < min_area_px:
            continue
        out.append(Region(c + np.array([x0, y0], np.int32), (x0 + bx, y0 + by, bw, bh), local.view(bool), area))
    out.sort(key=lambda r: -r.area_px)
    return out
