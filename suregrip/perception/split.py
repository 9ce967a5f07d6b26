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
    mask = mask.astype(np.float32, copy=False)
    prev = np.empty_like(rec)
    grown = np.empty_like(rec)
    for _ in range(0, max_iter, 4):
        np.copyto(prev, rec)
        for _ in range(4):       # into two buffers: no frame-sized allocation per step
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
        labelled = lab > 0
        if not labelled.any():
            return lab
        src = cv2.compare(lab, 0, cv2.CMP_LE)
        _, nearest = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
        # DIST_LABEL_PIXEL numbers the zero pixels in row-major scan order, from 1
        table = np.concatenate(([0], lab[labelled])).astype(np.int32, copy=False)
        lab[gaps] = table[nearest[gaps]]
    return lab


def _label_boxes(labels: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, 4) cell bounding boxes x0, y0, x1, y1 (exclusive) of labels 1..n; empty: x0 >= x1."""
    boxes = np.zeros((n + 1, 4), np.int64)
    lab = labels.astype(np.intp, copy=False)
    m = n + 1
    # which labels occur in each row and in each column (two bincounts instead of a sort of the cells)
    rows = np.bincount((np.arange(lab.shape[0], dtype=np.intp)[:, None] * m + lab).ravel(),
                       minlength=lab.shape[0] * m).reshape(lab.shape[0], m) > 0
    cols = np.bincount((lab + np.arange(lab.shape[1], dtype=np.intp)[None, :] * m).ravel(),
                       minlength=lab.shape[1] * m).reshape(lab.shape[1], m) > 0
    ids = np.flatnonzero(rows[:, 1:].any(axis=0)) + 1
    if ids.size == 0:
        return boxes
    r, c = rows[:, ids], cols[:, ids]
    boxes[ids, 0] = c.argmax(axis=0)
    boxes[ids, 1] = r.argmax(axis=0)
    boxes[ids, 2] = lab.shape[1] - c[::-1].argmax(axis=0)
    boxes[ids, 3] = lab.shape[0] - r[::-1].argmax(axis=0)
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
    boxes = _label_boxes(labels_coarse, n).tolist()
    # labels of the mask's pixels (0 off the mask), 8-bit when they fit: one frame-sized pass, then
    # each basin's part is a single compare in its box
    small = labels_coarse.astype(np.uint8) if n <= 255 else labels_coarse.astype(np.int32, copy=False)
    full = cv2.resize(small, (width, height), interpolation=cv2.INTER_NEAREST)
    if small.dtype == np.uint8:
        on = cv2.bitwise_and(full, full, mask=mask_u8)
    else:
        on = full
        on[mask_u8 == 0] = 0
    sx, sy = width / wc, height / hc
    out: list[Region] = []
    external, simple, filled = cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE, cv2.FILLED
    for k in range(1, n + 1):
        cx0, cy0, cx1, cy1 = boxes[k]
        if cx0 >= cx1:
            continue
        # the cells' pixels, one pixel of slack for cv2's rounding
        x0, x1 = max(int(cx0 * sx) - 1, 0), min(int(np.ceil(cx1 * sx)) + 1, width)
        y0, y1 = max(int(cy0 * sy) - 1, 0), min(int(np.ceil(cy1 * sy)) + 1, height)
        part = cv2.compare(on[y0:y1, x0:x1], k, cv2.CMP_EQ)
        contours, _ = cv2.findContours(part, external, simple, offset=(x0, y0))
        if not contours:
            continue
        c = contours[0] if len(contours) == 1 else max(contours, key=cv2.contourArea)
        bx, by, bw, bh = cv2.boundingRect(c)
        if bw * bh < min_area_px:
            continue
        local = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(local, [c], -1, 1, thickness=filled, offset=(-bx, -by))
        area = cv2.countNonZero(local)
        if area < min_area_px:
            continue
        out.append(Region(c, (bx, by, bw, bh), local.view(bool), area))
    out.sort(key=lambda r: -r.area_px)
    return out
